"""Command shaping against controller structure on one contour: the comparison table of a
design with none, optimal commands, learning, each compensation of the controller and
the best combination (docs/model.md sections 11 and 12).

On a machine of SI drive axes the rows are its own: none, the optimal and learning
commands, the cascade's velocity feedforward tuned (``anticipate --method feedforward``),
the loop's gains tuned for the largest |e_p| under the margins (the cascade's Kv, Kp,
Tn; the PID's P, I, D), and the drive's compensations (``DRIVE_COMPENSATION_ROWS``:
backlash and quadrant compensation, cross-coupling, the three together), each tuned with
the controller's values held.

Each compensation's gains are tuned by the optimizer (CMA-ES, objective the largest
|e_p|) with the design's five values held; feedforward, backlash and quadrant
compensation leave the loops alone, cross-coupling must keep the design's own margins
(at most the usual 6 dB and 45 deg). Every row is scored on the nominal machine and on
the perturbed machines of the anticipation robustness report.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hydroservo.errors import Notice
from hydroservo.io.files import json_ready
from hydroservo.io.plots import figure_and_axes, finish
from hydroservo.model.controllers.compensation import DriveCompensation
from hydroservo.model.design import DESIGN_KEYS, Design, as_design
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.margins import constraint_margins
from hydroservo.simulation.outcome import first_flag
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate import anticipate
from hydroservo.studies.anticipate.robustness import perturbations_of

__all__ = ["ComparisonRow", "Comparison", "acting_keys", "compare", "same_margins", "tuned"]

TUNER = "cma-es"  # the objective (largest |e_p|) has kinks: a local simplex stalls
FILES = ("comparison.md", "comparison.json", "comparison.png")  # what ``save`` writes
MARGIN_SLACK = (0.01, 0.1)  # dB, deg below the design's own margins still count as the same

# (label, compensations tuned, whether they change the loops)
COMPENSATION_ROWS = (
    ("FF1/FF2", ("ff",), False),
    ("backlash + quadrant compensation", ("backlash", "quadrant"), False),
    ("cross-coupled control", ("ccc",), True),
    ("all four compensations", ("ff", "backlash", "quadrant", "ccc"), True),
)
# (label, method, its options): the robust optimal commands trade the nominal cut for the
# perturbed machines' (docs/model.md section 11)
ANTICIPATION_ROWS = (
    ("optimal commands (`anticipate --method optimal`)", "optimal", {}),
    (
        "robust optimal commands (`--robust-machines 6`)",
        "optimal",
        {"robust_machines": 6},
    ),
    ("learning commands (`anticipate --method learning`)", "learning", {}),
)


# An SI drive's rows after the commands: the cascade's own feedforward, and the loop's
# gains tuned (of those that start above 0: the search is log-scaled).
DRIVE_FEEDFORWARD_LABEL = "velocity feedforward (`anticipate --method feedforward`)"
DRIVE_LOOP_LABEL = "loop gains tuned for max |e_p| (`optimize --parameters`)"
# An SI drive's compensation rows (model.controllers.compensation), tuned as the paper's;
# its margins do not see cross-coupling (model.stability's drive loops are each axis's),
# so no row is held to them beyond the default requirement.
DRIVE_COMPENSATION_ROWS = (
    ("backlash + quadrant compensation", ("backlash", "quadrant")),
    ("cross-coupled control", ("ccc",)),
    ("all three compensations", ("backlash", "quadrant", "ccc")),
)


@dataclass(frozen=True)
class ComparisonRow:
    """One way to contour better, scored.

    Attributes
    ----------
    label : str
    keys : dict
        The compensation keys that act, tuned (empty for none and the commands).
    index, max_error_in : float
        Index and largest |e_p| (in) on the nominal machine.
    worst_index, worst_max_error_in : float
        The worst of the perturbed machines.
    seconds : float
        Wall time of the row's tuning or anticipation, s.
    note : str
        Why a row has no numbers (tuning found no design within the margins), else "".
    flag : str
        Why a row's numbers are flagged: the first of its runs (nominal, then the
        perturbed machines) that did not complete or oscillates, and its reason; else "".
    """

    label: str
    keys: dict
    index: float
    max_error_in: float
    worst_index: float
    worst_max_error_in: float
    seconds: float
    note: str = ""
    flag: str = ""

    def to_dict(self) -> dict[str, Any]:
        return json_ready(
            {
                "label": self.label,
                "keys": self.keys,
                "index": self.index,
                "max_abs_error_in": self.max_error_in,
                "worst_perturbed_index": self.worst_index,
                "worst_perturbed_max_abs_error_in": self.worst_max_error_in,
                "seconds": self.seconds,
                "note": self.note,
                "flag": self.flag,
            }
        )


@dataclass(frozen=True)
class Comparison:
    """The comparison table (:func:`compare`); ``best`` is the row of least largest |e_p|."""

    design: str
    machine: str
    contour: str
    perturbations: tuple
    rows: tuple

    @property
    def best(self) -> ComparisonRow:
        scored = [r for r in self.rows if math.isfinite(r.max_error_in)]
        return min(scored, key=lambda r: r.max_error_in)

    def __repr__(self) -> str:
        b = self.best
        return (
            f"Comparison(design {self.design}, {len(self.rows)} rows; best: {b.label}, "
            f"I {b.index:.4g}, max |e_p| {b.max_error_in * 1e3:.3f} mil)"
        )

    def to_dict(self) -> dict[str, Any]:
        return json_ready(
            {
                "design": self.design,
                "machine": self.machine,
                "contour": self.contour,
                "perturbations": [{"key": k, "factor": f} for k, f in self.perturbations],
                "best": self.best.label,
                "rows": [r.to_dict() for r in self.rows],
            }
        )

    def markdown(self) -> str:
        """The table in Markdown (largest |e_p| in mils)."""
        lines = [
            f"| design {self.design} with | tuned keys | I | max \\|e_p\\| (mil) | "
            "perturbed: worst I | worst max \\|e_p\\| (mil) |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            if r.note:
                lines.append(f"| {r.label} | {r.note} | - | - | - | - |")
                continue
            keys = ", ".join(f"{k} {v:.3g}" for k, v in r.keys.items()) or "-"
            lines.append(
                f"| {r.label} | {keys} | {r.index:.4g} | {r.max_error_in * 1e3:.3f} | "
                f"{r.worst_index:.4g} | {r.worst_max_error_in * 1e3:.3f} |"
            )
        flags = [f"- {r.label}: flagged, {r.flag}" for r in self.rows if r.flag]
        return "\n".join(lines + (["", *flags] if flags else [])) + "\n"

    def plot(self, path=None, *, ax=None):
        """Bars of the largest |e_p| (mil; um in a mm report) and of the index, nominal and
        worst perturbed, one pair per row (two axes)."""
        from hydroservo.io.units import current_report_units

        shown = current_report_units()
        fig, axes = figure_and_axes(ax, (1, 2), (11.0, 0.55 * len(self.rows) + 1.8), sharey=True)
        rows = [r for r in self.rows if not r.note]
        y = list(range(len(rows)))
        artists = []
        for a, (what, scale, label) in zip(
            axes,
            (
                ("max_error_in", shown.small, f"largest |e_p| ({shown.small_unit})"),
                ("index", 1.0, "index I"),
            ),
        ):
            nominal = a.barh([i - 0.2 for i in y], [getattr(r, what) * scale for r in rows], 0.4)
            worst_of = "worst_max_error_in" if what == "max_error_in" else "worst_index"
            worst = a.barh([i + 0.2 for i in y], [getattr(r, worst_of) * scale for r in rows], 0.4)
            artists += [*nominal, *worst]
            a.set_xlabel(label)
            a.grid(axis="x", alpha=0.3)
        axes[0].set_yticks(y, [r.label.split(" (`")[0] for r in rows])
        axes[0].invert_yaxis()
        fig.suptitle(f"design {self.design} on the {self.contour} contour")
        axes[1].legend(
            [artists[0], artists[len(rows)]],
            ["nominal machine", f"worst of {len(self.perturbations)} perturbed"],
            loc="lower right",
            fontsize="small",
        )
        return finish(fig, axes, artists, path, own=ax is None)

    def save(self, folder) -> list:
        """Write ``comparison.md``, ``comparison.json`` and ``comparison.png`` into
        ``folder`` (all three put in place together, or none).

        Returns
        -------
        list of Path
        """
        import json
        from pathlib import Path

        from hydroservo.io.files import outputs, write_text

        folder = Path(folder)
        written = [folder / name for name in FILES]
        with outputs():
            write_text(written[0], self.markdown())
            write_text(written[1], json.dumps(self.to_dict(), indent=2) + "\n")
            self.plot(written[2])
        return written


def same_margins(design: Design, machine) -> StabilityRequirement:
    """The design's own worst gain and phase margins (velocity and position loops, both
    axes; on a cylinder over its stroke and directions, ``constraint_margins``), at most 6 dB
    and 45 deg: what a compensation that changes the loops must keep."""
    loops = [
        loop
        for result in constraint_margins(design, machine)
        for axis in result
        for loop in (axis.velocity, axis.position)
    ]
    gm = min(loop.gain_margin_db for loop in loops) - MARGIN_SLACK[0]
    pm = min(loop.phase_margin_deg for loop in loops) - MARGIN_SLACK[1]
    return StabilityRequirement(gain_margin_db=min(6.0, gm), phase_margin_deg=min(45.0, pm))


def _largest_error_mils(ev: Evaluation) -> float:
    return ev.max_abs_error * 1e3


def tuned(
    start: Design,
    options,
    machine="paper",
    contour="paper",
    stability: StabilityRequirement | None = None,
    evals: int = 400,
    seed: int = 0,
    hold: bool = True,
) -> Design | None:
    """``start`` with the compensations ``options`` tuned for the largest |e_p| (CMA-ES),
    its five values held (``hold``; False: tuned too, within the default bounds); None
    when no design met the margins ``stability``. An SI drive's design (``DriveDesign``)
    keeps its controller's values (``hold`` only)."""
    from hydroservo.studies.optimize import optimize

    drive = not isinstance(start, Design)
    # held within 1 ppm (CMA-ES needs a lower bound below the upper)
    five = {} if drive else start.as_dict()
    held = {k: (five[k] * (1 - 1e-6), five[k] * (1 + 1e-6)) for k in five if k in DESIGN_KEYS}
    result = optimize(
        start,
        TUNER,
        machine=machine,
        contour=contour,
        bounds=held if hold and not drive else None,
        compensations=options,
        parameters=() if drive else None,
        objective=_largest_error_mils,
        stability=stability,
        max_evals=evals,
        seed=seed,
    )
    if not result.success:
        return None
    return start.replace(**result.design) if drive else result.design


def acting_keys(design: Design) -> dict[str, float]:
    """The compensation keys that act (a pulse's shape without its gain, a ramp without a
    backlash, are left out); of an SI drive's design its compensations (its controller's
    values are what its other rows tune)."""
    values = design.compensation if not isinstance(design, Design) else design
    backlash = design.backlash_in if isinstance(design, Design) else values.backlash_m
    inert = {
        **dict.fromkeys(
            ("quadrant_tau_s", "quadrant_hold_s", "quadrant_max_in_per_s", "quadrant_max_m_per_s"),
            values.quadrant_gain_s == 0,
        ),
        "backlash_ramp_s": not backlash,
    }
    return {k: v for k, v in design.compensations.items() if not inert.get(k, False)}


def compare(
    design="B",
    machine="paper",
    contour="paper",
    evals: int = 400,
    seed: int = 0,
    anticipation: bool = True,
    perturbations=None,
    progress: Callable[[ComparisonRow], None] | None = None,
    name: str | None = None,
) -> Comparison:
    """Score a design with each way to contour better (the module's rows).

    Parameters
    ----------
    design, machine, contour
        As for :func:`hydroservo.evaluate`; of the design only its five values count (its
        compensations, if any, are left out with a notice: every row starts from none).
        On a machine of SI drive axes its controllers' values (None: the machine's own).
    evals : int
        Simulation budget of each compensation's tuning.
    seed : int
        Seed of the tunings.
    anticipation : bool
        Include the optimal and learning commands (False: the compensations only).
    perturbations : sequence of (key, factor), optional
        The perturbed machines (default: the robustness report's ten; an SI drive's
        plant's, ``robustness.perturbations_of``).
    progress : callable, optional
        Called with each row as it is done.
    name : str, optional
        The design's name in the table (default: the name given, else "given").

    Returns
    -------
    Comparison
    """
    sim = Simulation(machine, contour)
    given = sim.axes.design(design) if sim.machine.drive else as_design(design)
    if sim.machine.drive:
        start = dataclasses.replace(given, compensation=DriveCompensation())
    else:
        start = Design(**{k: getattr(given, k) for k in DESIGN_KEYS})
    if given.compensations:
        warnings.warn(
            f"compare: the design's compensations ({', '.join(given.compensations)}) are "
            "left out: 'none' is the design without them, and each row tunes its own",
            Notice,
            stacklevel=2,
        )
    if perturbations is None:
        perturbations = perturbations_of(sim.machine)
    perturbed = [sim.with_machine(sim.machine.scaled(k, f)) for k, f in perturbations]
    rows = []

    def add(label, scored_design, command, began, keys=None, note=""):
        if note:
            nan = math.nan
            row = ComparisonRow(label, {}, nan, nan, nan, nan, time.perf_counter() - began, note)
        else:
            nominal = sim.run(scored_design, command)
            others = [s.run(scored_design, command) for s in perturbed]
            names = ["nominal"] + [f"{k} x{f:g}" for k, f in perturbations]
            row = ComparisonRow(
                label,
                keys if keys is not None else acting_keys(scored_design),
                nominal.index,
                nominal.max_abs_error,
                max(ev.index for ev in others),
                max(ev.max_abs_error for ev in others),
                time.perf_counter() - began,
                flag=first_flag(zip(names, [nominal, *others])),
            )
        rows.append(row)
        if progress:
            progress(row)

    add("none", start, None, time.perf_counter())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)  # the tunings' notices are theirs
        if anticipation:
            for label, method, settings in ANTICIPATION_ROWS:
                began = time.perf_counter()
                result = anticipate(start, method, machine=machine, contour=contour, **settings)
                add(label, start, result.command, began)
        if sim.machine.drive:
            _drive_rows(start, machine, contour, evals, seed, add)
        else:
            _compensation_rows(start, sim.machine, machine, contour, evals, seed, add)
    name = name or (design if isinstance(design, str) else "given")

    return Comparison(
        name,
        str(machine) if not hasattr(machine, "axes") else "given",
        str(contour) if not hasattr(contour, "segments") else "given",
        tuple(perturbations),
        tuple(rows),
    )


def _compensation_rows(start, loaded, machine, contour, evals, seed, add) -> None:
    """The paper controller's compensation rows, each tuned (``COMPENSATION_ROWS``)."""
    margins_kept = same_margins(start, loaded)
    off = StabilityRequirement(enabled=False)
    for label, options, loops in COMPENSATION_ROWS:
        began = time.perf_counter()
        stability = margins_kept if loops else off
        design_tuned = tuned(start, options, machine, contour, stability, evals, seed)
        if design_tuned is None:
            add(label, None, None, began, note="tuning found no design within the margins")
        else:
            add(label, design_tuned, None, began)


def _drive_rows(start, machine, contour, evals, seed, add) -> None:
    """An SI drive's rows: its controller's velocity feedforward tuned, and its loop gains
    tuned for the largest |e_p| under the default margins (CMA-ES)."""
    from hydroservo.studies.optimize import optimize
    from hydroservo.studies.optimize.space import design_keys

    began = time.perf_counter()
    if type(start.x).FEEDFORWARD is not None:
        result = anticipate(start, "feedforward", machine=machine, contour=contour)
        gain = result.details["ff_velocity"]
        add(DRIVE_FEEDFORWARD_LABEL, result.design, None, began, keys={"ff_velocity": gain})
    else:
        add(DRIVE_FEEDFORWARD_LABEL, None, None, began, note="the cascade's (the PID's: FF1, FF2)")
    began = time.perf_counter()
    keys = design_keys(start)  # the loop gains the controller declares
    result = optimize(
        start,
        TUNER,
        machine=machine,
        contour=contour,
        parameters=keys,
        objective=_largest_error_mils,
        max_evals=evals,
        seed=seed,
    )
    if not result.success:
        add(DRIVE_LOOP_LABEL, None, None, began, note="tuning found no design within the margins")
    else:
        values = result.design
        add(DRIVE_LOOP_LABEL, start.replace(**values), None, began, keys=values)
    for label, options in DRIVE_COMPENSATION_ROWS:
        began = time.perf_counter()
        design_tuned = tuned(start, options, machine, contour, None, evals, seed)
        if design_tuned is None:
            add(label, None, None, began, note="tuning found no design within the margins")
        else:
            add(label, design_tuned, None, began)
