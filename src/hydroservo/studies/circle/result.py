"""The circular test's result, simulated (a design on a machine) or measured (files)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from hydroservo.errors import InputError, Notice
from hydroservo.io.files import json_ready
from hydroservo.motion.circle_command import DIRECTIONS, circle_contour, on_segments
from hydroservo.studies.circle.analysis import analyse_runs
from hydroservo.studies.circle.runs import CircleRun

__all__ = [
    "CircularTestResult",
    "simulate_circular_test",
    "measured_circular_test",
    "gear_gap_method",
]

# The figures and estimates, in the order the JSON lists them.
FIGURE_KEYS = (
    "F_max_ccw",
    "F_min_ccw",
    "F_max_cw",
    "F_min_cw",
    "G_ccw",
    "G_cw",
    "G_b",
    "H",
    "mean_radius_change",
    "resolution",
    "servo_mismatch_ms",
    "servo_mismatch_method",
    "reversal_spikes",
    "reversal_method",
    "backlash",
    "squareness",
    "scale_mismatch",
    "cyclic_error",
)


@dataclass(frozen=True, eq=False)
class CircularTestResult:
    """One circular test (ISO 230-4): its runs, figures and ballbar diagnostics.

    Attributes
    ----------
    radius_in, feed_in_per_min : float
        Nominal radius R (in) and feed F (in/min).
    runs : tuple of CircleRun
        The data arc of each direction.
    figures : dict
        F, G, G_b, H (in), mean radius change, reversal spikes and the estimates (keys
        as in ``to_dict``).
    source : str
        What was tested: ``design A on machine linear`` or the measured files.
    completed : bool
        Every simulated run completed without a sustained oscillation (True if measured).
    reasons : dict
        Per direction, why a simulated run ended (``completed`` or what went wrong).
    compare : CircularTestResult or None
        A second test overlaid on the plot (``--compare``).
    """

    radius_in: float
    feed_in_per_min: float
    runs: tuple
    figures: dict
    source: str
    completed: bool = True
    reasons: dict | None = None
    compare: CircularTestResult | None = None

    def __repr__(self) -> str:
        g = self.figures["G_b"]
        return (
            f"CircularTestResult({self.source}: R={self.radius_in:g} in, "
            f"F={self.feed_in_per_min:g} in/min, {'+'.join(r.direction for r in self.runs)}, "
            f"G_b={g * 25.4e3:.3g} um = {g * 1e3:.3g} mils)"
        )

    @property
    def directions(self) -> tuple[str, ...]:
        return tuple(run.direction for run in self.runs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: lengths in inches (keys as ISO 230-4 names them, the estimates with
        their unit and ``method``), the set-up, and a compared test's figures."""
        out: dict[str, Any] = {
            "source": self.source,
            "radius_in": self.radius_in,
            "feed_in_per_min": self.feed_in_per_min,
            "directions": list(self.directions),
            "units": "lengths in inches; servo_mismatch_ms in ms; ppm; urad; deg",
            "completed": self.completed,
        }
        if self.reasons is not None:
            out["reasons"] = dict(self.reasons)
        for key in FIGURE_KEYS:
            if key in self.figures:
                out[key] = self.figures[key]
        if self.compare is not None:
            out["compare"] = self.compare.to_dict()
        return json_ready(out)

    def plot(self, path: str | Path | None = None, *, scale_um: float | None = None, ax=None):
        """The polar plot (magnified radial deviation, nominal and least-squares circles,
        spikes annotated) and the deviation against angle; see :mod:`.plot`."""
        from hydroservo.studies.circle.plot import plot_circular_test

        return plot_circular_test(self, path, scale_um=scale_um, ax=ax)


def _directions(directions: Sequence[str] | str) -> tuple[str, ...]:
    if isinstance(directions, str):
        directions = [d for d in directions.split(",") if d.strip()]
    chosen = tuple(d.strip().lower() for d in directions)
    if not chosen or any(d not in DIRECTIONS for d in chosen) or len(set(chosen)) < len(chosen):
        raise InputError(f"directions: ccw, cw or ccw,cw, got {','.join(directions)!r}")
    return chosen


@lru_cache(maxsize=4)
def _simulation(machine, radius_in: float, feed_in_per_min: float, direction: str, dt: float):
    """The simulation of one direction's circle (kept: building it is a third of a run's
    time, and a tuner asks for the same circle on each slider move)."""
    from hydroservo.simulation.run import Simulation

    contour = circle_contour(radius_in, feed_in_per_min, direction)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)  # the index is not what is asked for
        return Simulation(machine, contour, "reversals", dt, keep_trace=True)


def simulate_circular_test(
    design,
    machine="paper",
    radius_in: float = 1.0,
    feed_in_per_min: float = 40.0,
    directions: Sequence[str] | str = DIRECTIONS,
    dt: float | None = None,
    name: str | None = None,
    diagnosis: bool = True,
) -> CircularTestResult:
    """Simulate the circular test of a design: one run per direction (docs/model.md section 10).

    Parameters
    ----------
    design : Design, mapping or str
    machine : Machine, str or Path
        With geometric errors, the tool positions carry them (what a ballbar sees).
    radius_in, feed_in_per_min : float
        R (in) and F (in/min).
    directions : sequence of {"ccw", "cw"} or str
    dt : float, optional
        Time step, s (default ``evaluate.DEFAULT_DT``).
    name : str, optional
        The design's name in ``source`` (default: the name or path given, else "given").
    diagnosis : bool
        False: the runs and the figures that need no fit (F, G, G_b, H, mean radius
        change), without the reversal spikes and the estimates: about a third of the time
        (the tuner's polar plot while a slider moves).

    Returns
    -------
    CircularTestResult
    """
    from hydroservo.model.design import as_design
    from hydroservo.model.machine import Machine, load_machine, lost_motion_in
    from hydroservo.simulation.timestep import DEFAULT_DT

    chosen = _directions(directions)
    label = name or (str(design) if isinstance(design, (str, Path)) else "given")
    design = as_design(design)
    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    runs, reasons, completed = [], {}, True
    for direction in chosen:
        sim = _simulation(
            machine,
            float(radius_in),
            float(feed_in_per_min),
            direction,
            DEFAULT_DT if dt is None else dt,
        )
        contour = sim.contour
        ev = sim.run(design)
        tr = ev.trace
        on = on_segments(tr, contour, [1])  # the data arc
        reasons[direction] = ev.reason
        completed = completed and ev.completed and not ev.oscillating
        if not on.any() or on[-1]:  # a design that diverges is a result: flagged, no figures
            reasons[direction] = (
                f"the run ended at t = {tr.t[-1]:.4g} s before the data arc did ({ev.reason})"
            )
            completed = False
            continue
        runs.append(CircleRun.from_xy(direction, radius_in, tr.x[on], tr.y[on], tr.t[on]))
    errors = machine.geometric_errors
    pitch = (errors.cyclic_x_pitch_in, errors.cyclic_y_pitch_in)
    figures = analyse_runs(runs, feed_in_per_min, pitch, diagnosis)[0] if runs else {}
    if "backlash" in figures:  # what the ballbar's step is to the drive's gap
        figures["backlash"].update(
            gear_gap_x_in=lost_motion_in(machine.x),
            gear_gap_y_in=lost_motion_in(machine.y),
            gear_gap_method=gear_gap_method(machine, design),
        )
    return CircularTestResult(
        radius_in=float(radius_in),
        feed_in_per_min=float(feed_in_per_min),
        runs=tuple(runs),
        figures=figures,
        source=f"design {label} on machine {machine.name}",
        completed=completed,
        reasons=reasons,
    )


def gear_gap_method(machine, design) -> str:
    """What the drive's gap (``gear_gap_x_in``, ``gear_gap_y_in``) is and what the
    ballbar's step is to it: the paper's gear gap 2 thetaD KG, taken up by the loop closed
    on the slide; an SI drive's own gap, its plant's ``backlash``, taken up by a loop that
    reads the table (a linear scale), not by one that reads the motor (an encoder through
    the screw: the step is then the gap and the screw's stretch, less any compensation)."""
    from hydroservo.model.axes import DriveAxis

    if not isinstance(machine.x, DriveAxis):
        return (
            "2 thetaD KG at the slide, the gear's backlash: the position loop, closed on the "
            f"slide, {_TAKEN_UP}"
        )
    plant = machine.x.plant_name
    if not hasattr(machine.x.plant, "backlash"):
        return (
            f"none: plant {plant} has no gap (its key backlash); the step (x, y) is "
            "what the tool loses at each reversal"
        )
    reads = [getattr(controller, "position_feedback", "table") for controller in design.axes]
    loops = {"table": f"the position loop, closed on the table (a linear scale), {_TAKEN_UP}"}
    loops["motor"] = (
        "the position loop, closed at the motor (an encoder through the screw), does not see "
        "it: the step (x, y) is the gap and the screw's stretch under the friction, "
        "less the backlash compensation (backlash_m)"
    )
    if reads[0] == reads[1]:
        how = loops[reads[0]]
    else:
        how = "; ".join(f"on the {axis} axis {loops[read]}" for axis, read in zip("xy", reads))
    return f"the drive's own gap, plant {plant}'s backlash (nut and bearings): {how}"


_TAKEN_UP = "takes it up at each reversal, and the step (x, y) is what the tool still loses"


def measured_circular_test(
    paths: Sequence[str | Path],
    radius_in: float,
    feed_in_per_min: float,
    units: str = "in",
    pitch_in: tuple[float | None, float | None] = (None, None),
    columns=None,
) -> CircularTestResult:
    """Analyse a measured circular test: one or two files (one per direction).

    Parameters
    ----------
    paths : sequence of path
        CSV files (see :mod:`hydroservo.studies.circle.data`).
    radius_in, feed_in_per_min : float
        R (in) and F (in/min) of the test.
    units : {"in", "mm"}
        Lengths of columns without a unit suffix.
    pitch_in : (float or None, float or None)
        The lead-screw pitches, in, if known (else scanned).
    columns : ColumnMap, optional
        Which column of the files is which of t, x, y, angle_deg, dr.
    """
    from hydroservo.studies.circle.data import read_circle_data

    circle_contour(radius_in, feed_in_per_min, "ccw")  # validates R and F
    if not 1 <= len(paths) <= 2:
        raise InputError(f"--data: one or two files (one per direction), got {len(paths)}")
    runs = [read_circle_data(p, radius_in, feed_in_per_min, units, columns) for p in paths]
    if len(runs) == 2 and runs[0].direction == runs[1].direction:
        raise InputError(
            f"--data {paths[0]} and {paths[1]}: both run {runs[0].direction}; "
            "give one run per direction"
        )
    runs.sort(key=lambda r: DIRECTIONS.index(r.direction))
    figures, _ = analyse_runs(runs, feed_in_per_min, pitch_in)
    return CircularTestResult(
        radius_in=float(radius_in),
        feed_in_per_min=float(feed_in_per_min),
        runs=tuple(runs),
        figures=figures,
        source="measured " + ", ".join(str(p) for p in paths),
    )


def with_compare(result: CircularTestResult, other: CircularTestResult) -> CircularTestResult:
    """``result`` with ``other`` to overlay on its plot and list in its JSON."""
    from dataclasses import replace

    return replace(result, compare=other)
