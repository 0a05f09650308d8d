"""The predicted fix of a measured circular test (issue 24): for each servo fault the
recommended setting and the simulated test before and after it, on the identified
machine; for each mechanical fault its geometric correction.

The machine is the one given (identified or designed; default: the shipped machine the
units suggest, ``ballscrew`` for mm), identified from the measured circle itself
(:mod:`.circle_fit`: its plants' backlash and friction, each axis's position-loop gain)
unless ``identify`` is False. The paper's servo (a machine of the paper's axes) is
simulated as given under its Design (default ``PAPER_DESIGN``), not identified, and its
compensations take its own keys (``backlash_in``, ``quadrant_max_in_per_s``); its one
design for both axes has no per-axis gain, so it gets no servo mismatch fix. The servo
faults are fixed one after the other on it, each test after a fix the next one's before,
and a fix that does not lower the predicted G_b is not recommended:

1. **servo mismatch** (the axes lag differently: the ellipse that flips with the
   direction): the lagging axis's position-loop gain raised to the other's, in the
   controller's own key (``y.Kv``);
2. **backlash** (the step at the reversals): the drive's backlash compensation
   (``backlash_m``, the tool's key; LinuxCNC's ``BACKLASH`` of each joint, the whole
   backlash in machine units), from the measured step, corrected once by the step the
   identified machine still shows with it;
3. **reversal spikes** (quadrant glitches: the slide sticks, then catches up): the
   paper's quadrant pulse (``quadrant_gain_s``, ``quadrant_tau_s``, ``quadrant_hold_s``,
   ``quadrant_max_m_per_s``, docs/guides/drives.md "Compensations on drives"), its
   limit tuned for the smallest G_b of the identified machine's circle.

Squareness, scale mismatch and straightness are mechanical: their correction values (a
CNC's squareness compensation in urad, its scale compensation in ppm, a straightness
table's amplitude) are given, labelled mechanical, not simulated.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io.files import json_ready
from hydroservo.studies.accept.circle_fit import (
    SIMULATED,
    CircleFit,
    fit_machine_to_circle,
    lag_key,
    simulate_test,
    unsupported,
)

__all__ = [
    "FLOORS",
    "PULSE",
    "PredictedFix",
    "apply_settings",
    "fix_unavailable",
    "predict_fix",
]

UM_PER_IN = 25400.0
M_PER_IN = 0.0254
# The floors, by unit: below them a servo fault is not fixed and a mechanical
# one gets no correction (0.2 um for lengths, 0.02 ms, 1 urad, 5 ppm).
FLOORS = {"in": 0.2 / UM_PER_IN, "ms": 0.02, "urad": 1.0, "ppm": 5.0}
# The quadrant pulse's shape (docs/guides/drives.md): gain s, decay s, hold s; its limit,
# m/s, is tuned within ``PULSE_LIMITS_M_PER_S``.
PULSE = {"quadrant_gain_s": 0.5, "quadrant_tau_s": 0.02, "quadrant_hold_s": 0.01}
PULSE_LIMITS_M_PER_S = (1e-4, 5e-3)
PULSE_EVALUATIONS = 10
# The shipped machine a test's units suggest.
SHIPPED = {"mm": "ballscrew", "in": "paper"}
SERVO_ORDER = ("servo_mismatch", "backlash", "reversal_spikes")
# The paper's servo: simulated as given (not identified from the circle) under this design
# unless one is given (the examples' measurements are design A's), its compensations in
# its own keys (inches).
PAPER_DESIGN = "A"
PAPER_KEYS = {
    "backlash_m": ("backlash_in", 1 / M_PER_IN),
    "quadrant_max_m_per_s": ("quadrant_max_in_per_s", 1 / M_PER_IN),
}
PAPER_UNITS = {"backlash_in": "in", "quadrant_max_in_per_s": "in/s"}


@dataclass(frozen=True, eq=False)
class FixStep:
    """One servo fault's fix on the identified machine: its settings and the simulated
    test before and after (with its diagnosis)."""

    name: str
    settings: dict
    before: Any
    after: Any
    method: str
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready, lengths in inches (keys ``_in``), the settings in their keys' units."""
        return {
            "kind": "servo",
            "settings": dict(self.settings),
            **self.extra,
            "G_b_before_in": self.before.figures["G_b"],
            "G_b_after_in": self.after.figures["G_b"],
            "method": self.method,
        }


@dataclass(frozen=True, eq=False)
class PredictedFix:
    """The predicted fix of a measured circular test (module docstring).

    Attributes
    ----------
    measured : CircularTestResult
        The measured test.
    machine : str
        The machine the fix is based on (its name) and whether it was identified.
    identified : CircleFit or None
        The identification from the measured circle (None: the machine as given).
    before : CircularTestResult
        The identified machine's simulated test under the design in use.
    steps : tuple of FixStep
        The servo faults fixed, in order (each after the one before).
    mechanical : dict
        name -> correction values (``kind`` "mechanical").
    design : DriveDesign
        The design in use with every recommended setting.
    """

    measured: Any
    machine: str
    identified: CircleFit | None
    before: Any
    steps: tuple
    mechanical: dict
    design: Any

    @property
    def after(self):
        """The predicted test with every servo fix applied."""
        return self.steps[-1].after if self.steps else self.before

    @property
    def settings(self) -> dict:
        """Every recommended setting of the tool's design keys (``y.Kv``, ``backlash_m``...)."""
        out: dict = {}
        for step in self.steps:
            out.update(step.settings)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: lengths in inches (``_in``; a mm report renames them, see
        :func:`hydroservo.io.units.report_dict`), settings in their keys' SI units."""
        out = {
            "machine": self.machine,
            "identified": None if self.identified is None else self.identified.to_dict(),
            "G_b_measured_in": self.measured.figures["G_b"],
            "G_b_before_in": self.before.figures["G_b"],
            "G_b_predicted_in": self.after.figures["G_b"],
            "servo": {step.name: step.to_dict() for step in self.steps},
            "settings": self.settings,
            "settings_units": settings_units(self.design, self.settings),
            "mechanical": dict(self.mechanical),
            "units": "lengths in inches (_in); settings in SI (_m, _s, _m_per_s, Kv 1/s); "
            "urad; ppm",
        }
        return json_ready(out)

    def plot(self, path: str | Path | None = None, *, ax=None):
        """The polar plots before (measured) and after each fix (predicted), as
        :func:`~hydroservo.studies.circle.plot.plot_circular_test` draws them: one row
        each, polar view and deviation against angle, all at one radial scale."""
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.studies.circle.plot import RINGS, nice_step, plot_circular_test

        tests = [("measured", self.measured)]
        tests += [(f"after the {step.name.replace('_', ' ')} fix", step.after) for step in self]
        # one radial scale for all, so that before and after compare at a glance
        largest = max(float(np.abs(r.dr_in).max()) for _, test in tests for r in test.runs)
        scale_um = nice_step(largest * UM_PER_IN / RINGS)
        fig, axes = figure_and_axes(ax, (len(tests), 2), (13.0, 8.0 * len(tests)))
        artists = []
        for row, (label, test) in enumerate(tests):
            pair = axes[2 * row : 2 * row + 2]
            drawn = plot_circular_test(test, ax=pair, scale_um=scale_um)
            artists += drawn.artists
            g = test.figures["G_b"] * UM_PER_IN
            pair[1].set_title(f"{label}: G_b = {g:.3g} \u00b5m", fontsize=10)
        return finish(fig, axes, artists, path, own=ax is None)

    def __iter__(self):
        return iter(self.steps)


def apply_settings(design, settings: Mapping[str, float]):
    """``design`` (a DriveDesign) with a fix's settings: ``<axis>.<key>`` on that axis's
    controller, the others (compensations, both axes) together.

    Raises
    ------
    InputError
        A key the design does not know, or values out of their ranges.
    """
    from hydroservo.model import contracts

    shared = {k: v for k, v in settings.items() if "." not in k}
    axes: dict = {}
    for key, value in settings.items():
        if "." in key:
            axis, name = key.split(".", 1)
            if axis not in ("x", "y"):
                raise InputError(f"setting {key}: the axis is x or y")
            axes.setdefault(axis, {})[name] = value
    changed = {
        axis: contracts.replace_checked(getattr(design, axis), values, "setting", f"{axis} axis")
        for axis, values in axes.items()
    }
    design = replace(design, **changed) if changed else design
    return _with(design, shared) if shared else design


def _own_keys(design, settings: Mapping[str, float]) -> dict:
    """The compensation settings (the drive's keys, SI) in the design's own keys: the
    paper's Design takes ``backlash_in`` and ``quadrant_max_in_per_s`` (``PAPER_KEYS``)."""
    from hydroservo.model.axes import DriveDesign

    if isinstance(design, DriveDesign):
        return dict(settings)
    out = {}
    for key, value in settings.items():
        name, factor = PAPER_KEYS.get(key, (key, 1.0))
        out[name] = value * factor
    return out


def _with(design, settings: Mapping[str, float]):
    """``design`` with compensation settings in its own keys (a DriveDesign's or the
    paper's Design's)."""
    from hydroservo.model.axes import DriveDesign
    from hydroservo.model.design import Design

    if isinstance(design, DriveDesign):
        return design.replace(**settings)
    return Design.model_validate({**design.model_dump(), **settings})


def settings_units(design, settings: Mapping[str, float]) -> dict[str, str]:
    """The unit of each setting (``y.Kv`` -> ``1/s``), from its key's contract."""
    import dataclasses

    from hydroservo.model.axes import DriveDesign

    if not isinstance(design, DriveDesign):  # the paper's: inches and seconds
        return {key: PAPER_UNITS.get(key, "s") for key in settings}
    out = {}
    for key in settings:
        axis, _, name = key.rpartition(".")
        owner = getattr(design, axis) if axis else design.compensation
        known = {f.name: f for f in dataclasses.fields(owner)}
        out[key] = known[name].metadata.get("unit", "") if name in known else ""
    return out


def _diagnosed(test):
    """A simulated test with its full figures (the diagnosis: steps, spikes, mismatch)."""
    from hydroservo.studies.circle.analysis import analyse_runs

    figures, _ = analyse_runs(test.runs, test.feed_in_per_min)
    return replace(test, figures=figures)


def _simulate(machine, design, measured):
    test = simulate_test(
        machine, design, measured.radius_in, measured.feed_in_per_min, measured.directions
    )
    if len(test.runs) < len(measured.runs):
        raise InputError(
            f"machine {machine.name}: its simulated circle did not complete "
            f"({'; '.join(str(r) for r in (test.reasons or {}).values())})"
        )
    return test


def _mean_step_in(test) -> float:
    """The mean radial step at the reversals of a test's runs, in (:mod:`reversals`,
    without the diagnostics' baseline: its local baseline takes the rest)."""
    from hydroservo.studies.circle.figures import reversal_spikes

    steps = [s["step_in"] for run in test.runs for s in reversal_spikes(run)]
    return float(np.nanmean(steps))


def _largest_spike_in(figures) -> float:
    """The largest resolved-or-not spike height above the noise (width > 0), in."""
    heights = [abs(s["height_in"]) for s in figures.get("reversal_spikes", []) if s["width_deg"]]
    return max(heights, default=0.0)


def _mismatch_step(machine, design, before, measured):
    """The servo mismatch's fix: the lagging axis's gain raised to the other's."""
    key = lag_key(machine)
    gains = {axis: float(getattr(getattr(design, axis), key)) for axis in "xy"}
    lagging = min(gains, key=gains.get)
    leading = "y" if lagging == "x" else "x"
    changed = replace(
        design, **{lagging: replace(getattr(design, lagging), **{key: gains[leading]})}
    )
    after = _diagnosed(_simulate(machine, changed, measured))
    step = FixStep(
        "servo_mismatch",
        {f"{lagging}.{key}": gains[leading]},
        before,
        after,
        f"the lagging axis's position-loop gain ({lagging} {key} {gains[lagging]:.4g} 1/s, "
        f"identified) raised to the {leading} axis's ({gains[leading]:.4g} 1/s), so both "
        "lag alike (the lag of a position loop is 1/Kv at the test's w = F/R)",
        {
            "servo_mismatch_measured_ms": measured.figures.get("servo_mismatch_ms", math.nan),
            "servo_mismatch_identified_ms": 1e3 * (1 / gains["x"] - 1 / gains["y"]),
            "servo_mismatch_predicted_ms": after.figures.get("servo_mismatch_ms"),
            f"{key}_{lagging}_before_per_s": gains[lagging],
        },
    )
    return step, changed


def _backlash_step(machine, design, before, measured):
    """The backlash compensation: the measured step, then corrected once by the step the
    identified machine still shows with it."""
    steps = measured.figures["backlash"]
    per_axis = {axis: float(steps[f"{axis}_in"]) for axis in "xy"}
    first = max(0.5 * (per_axis["x"] + per_axis["y"]), 0.0)
    trial = _with(design, _own_keys(design, {"backlash_m": first * M_PER_IN}))
    left = _mean_step_in(_simulate(machine, trial, measured))
    value = max(first + left, 0.0)
    settings = _own_keys(design, {"backlash_m": value * M_PER_IN})
    changed = _with(design, settings)
    after = _diagnosed(_simulate(machine, changed, measured))
    if after.figures["G_b"] >= before.figures["G_b"]:  # it does not help: none
        return None, design
    correction = value - first
    joints = {
        f"JOINT_{i}_BACKLASH_in": max(per_axis[axis] + correction, 0.0)
        for i, axis in enumerate("xy")
    }
    step = FixStep(
        "backlash",
        settings,
        before,
        after,
        "the drive's backlash compensation, the whole backlash (an offset of +-value/2 at "
        "each reversal of the command): the mean measured step of the axes, corrected by "
        "the step the identified machine still shows with it; LinuxCNC's BACKLASH per "
        "joint (JOINT_0 x, JOINT_1 y; the INI file's machine units: a mm report gives mm) "
        "each axis's own step with the same correction; the paper's controller takes the "
        "same value as its backlash_in",
        {
            "linuxcnc": joints,
            "paper_design": {"backlash_in": value},
            "step_measured_x_in": per_axis["x"],
            "step_measured_y_in": per_axis["y"],
            "step_predicted_x_in": after.figures["backlash"]["x_in"],
            "step_predicted_y_in": after.figures["backlash"]["y_in"],
        },
    )
    return step, changed


def _spike_step(machine, design, before, measured):
    """The quadrant pulse, its limit tuned for the smallest G_b (``PULSE``)."""
    from scipy.optimize import minimize_scalar

    def g_b(log_limit):
        limit = {"quadrant_max_m_per_s": math.exp(log_limit)}
        trial = _with(design, _own_keys(design, {**PULSE, **limit}))
        return _simulate(machine, trial, measured).figures["G_b"]

    lo, hi = (math.log(v) for v in PULSE_LIMITS_M_PER_S)
    found = minimize_scalar(
        g_b, bounds=(lo, hi), method="bounded", options={"maxiter": PULSE_EVALUATIONS}
    )
    limit_m_per_s = float(math.exp(found.x))
    settings = _own_keys(design, {**PULSE, "quadrant_max_m_per_s": limit_m_per_s})
    changed = _with(design, settings)
    after = _diagnosed(_simulate(machine, changed, measured))
    if after.figures["G_b"] >= before.figures["G_b"]:  # the pulse does not help: none
        return None, design
    step = FixStep(
        "reversal_spikes",
        settings,
        before,
        after,
        "the paper's quadrant pulse on the speed set point (gain times the command's "
        "filtered acceleration, held, then decaying: docs/guides/drives.md), its shape "
        f"fixed, its limit tuned ({PULSE_LIMITS_M_PER_S[0]:g}..{PULSE_LIMITS_M_PER_S[1]:g} "
        "m/s, bounded scalar search) for the smallest G_b of the identified machine's "
        "circle with the fixes before it",
        {
            "paper_design": {
                **PULSE,
                "quadrant_max_in_per_s": limit_m_per_s / M_PER_IN,
            },
            "spike_measured_in": _largest_spike_in(measured.figures),
            "spike_before_in": _largest_spike_in(before.figures),
            "spike_predicted_in": _largest_spike_in(after.figures),
        },
    )
    return step, changed


def _servo_faults(measured, fit: CircleFit | None = None) -> list[str]:
    """The servo faults the measured test shows above their floors, in fix order. With
    one direction the test has no servo mismatch: the identified machine's lags (``fit``)
    tell it then."""
    f = measured.figures
    found = []
    mismatch = f.get("servo_mismatch_ms", math.nan)
    if not math.isfinite(mismatch) and fit is not None:
        key = lag_key(fit.machine)
        gains = [getattr(controller, key) for controller in fit.design.axes]
        mismatch = 1e3 * (1 / gains[0] - 1 / gains[1])
    if abs(mismatch) > FLOORS["ms"]:
        found.append("servo_mismatch")
    b = f.get("backlash", {})
    if max(abs(b.get("x_in", 0.0)), abs(b.get("y_in", 0.0))) > FLOORS["in"]:
        found.append("backlash")
    if _largest_spike_in(f) > FLOORS["in"]:
        found.append("reversal_spikes")
    return found


_LENGTHS_IN = {"in": 1.0, "mm": 1 / 25.4, "um": 1 / UM_PER_IN, "m": 1 / M_PER_IN}


def _diagnosed_value(diagnosis, name: str, unit: str):
    """A value of a fault analysis's ``diagnosis`` (name -> {value, unit}) in ``unit``
    (``in`` for lengths), None where it has none."""
    entry = (diagnosis or {}).get(name)
    if not entry or entry.get("value") is None:
        return None
    given = entry.get("unit", unit)
    if given == unit:
        return float(entry["value"])
    if given in _LENGTHS_IN and unit == "in":
        return float(entry["value"]) * _LENGTHS_IN[given]
    raise InputError(f"diagnosis {name}: unit {given!r}, expected {unit}")


def mechanical_corrections(measured, servo=None, diagnosis: Mapping | None = None) -> dict:
    """The geometric correction of each mechanical fault, labelled mechanical.

    Parameters
    ----------
    measured : CircularTestResult
    servo : CircularTestResult, optional
        The simulated test of the machine without geometric errors (the identified
        machine's): its squareness and scale mismatch are the servo's share of the
        ellipses (the axes' different dynamic gains read as scale), taken off.
    diagnosis : mapping, optional
        A fault analysis's ``diagnosis`` (name -> {value, unit, ...}); its squareness
        (urad), scale_mismatch (ppm) and straightness (a length) are taken over the
        test's own estimates (the test has no straightness).

    Returns
    -------
    dict
        Per fault: ``kind`` "mechanical", ``measured_<unit>`` (as diagnosed),
        ``servo_share_<unit>`` (the simulated machine's), ``mechanical_<unit>`` (the
        difference) and the correction: ``squareness``'s ``compensation_urad`` (the angle
        to enter in a CNC's squareness compensation), ``scale_mismatch``'s
        ``x_compensation_ppm`` (x's scale relative to y's, as a pitch/scale compensation
        takes it; ``y_compensation_ppm`` 0), ``straightness``'s ``compensation_in`` (a
        straightness table's amplitude; only when diagnosed). Each is minus the
        mechanical value where ``needed`` (the mechanical value above the issue's floor,
        :data:`FLOORS`), else 0.
    """
    own = {} if servo is None else servo.figures
    rows = {
        "squareness": ("urad", "squareness compensation of the axes (or re-aligning them)"),
        "scale_mismatch": (
            "ppm",
            "x's scale (pitch) compensation relative to y's: a circle sees only their "
            "difference; a laser measurement of one axis tells which is off (or split it, "
            "half on each). The axes' different dynamic gains at w = F/R read as scale: "
            "the simulated machine's share is taken off",
        ),
    }
    out = {}
    for name, (unit, how) in rows.items():
        value = _diagnosed_value(diagnosis, name, unit)
        value = measured.figures.get(name, {}).get(unit, math.nan) if value is None else value
        share = float(own.get(name, {}).get(unit, 0.0))
        out[name] = {
            "kind": "mechanical",
            f"measured_{unit}": value,
            f"servo_share_{unit}": share,
            f"mechanical_{unit}": value - share,
            "method": f"{how}: minus the mechanical value, the measured less the servo's share "
            "(the simulated machine's, without geometric errors)",
        }
    straight = _diagnosed_value(diagnosis, "straightness", "in")
    if straight is not None:
        out["straightness"] = {
            "kind": "mechanical",
            "measured_in": straight,
            "mechanical_in": straight,
            "method": "a straightness compensation table's amplitude (or re-scraping the "
            "guide): minus the measured",
        }
    for name, key in (
        ("squareness", "compensation_urad"),
        ("scale_mismatch", "x_compensation_ppm"),
        ("straightness", "compensation_in"),
    ):
        if name not in out:
            continue
        unit = key.rsplit("_", 1)[1]
        value = out[name][f"mechanical_{unit}"]
        needed = bool(abs(value) > FLOORS[unit])  # nan: not needed
        out[name]["needed"] = needed
        out[name][key] = -value if needed else 0.0
    out["scale_mismatch"]["y_compensation_ppm"] = 0.0
    return json_ready(out)


def _machine(machine, units: str):
    """The machine the fix is based on: the one given, else the shipped one of ``units``."""
    from hydroservo.model.machine import Machine, load_machine

    if machine is None:
        if units not in SHIPPED:
            raise InputError(f"units: mm or in, got {units!r}")
        machine = SHIPPED[units]
    return machine if isinstance(machine, Machine) else load_machine(machine)


def fix_unavailable(machine=None, units: str = "mm") -> str | None:
    """Why :func:`predict_fix` cannot simulate this machine (one line), None if it can: a
    report leaves its predicted fix out with this reason rather than fail.

    Raises
    ------
    InputError
        A machine file that cannot be read, or ``units`` not mm or in.
    """
    machine = _machine(machine, units)
    return unsupported(machine) if machine.drive else None


def _machine_and_design(machine, design, units: str):
    """The machine (without geometric errors: the mechanical faults are the measured
    test's, the simulated machine's ellipses the servo's share) and the design in use."""
    from hydroservo.model.axes import as_drive_design
    from hydroservo.model.design import as_design
    from hydroservo.model.machine import GeometricErrors

    machine = _machine(machine, units)
    if machine.drive:
        lag_key(machine)  # refuses what the fix cannot simulate
        design = as_drive_design(machine, design)
    else:  # the paper's servo, under its Design
        design = as_design(PAPER_DESIGN if design is None else design)
    return machine.model_copy(update={"geometric_errors": GeometricErrors()}), design


def predict_fix(
    measured,
    machine=None,
    design=None,
    *,
    diagnosis: Mapping | None = None,
    identify: bool = True,
    units: str = "mm",
    progress=None,
) -> PredictedFix:
    """Predict the fix of a measured circular test (module docstring).

    Parameters
    ----------
    measured : CircularTestResult
        The measured test, with its diagnosis (``measured_circular_test``).
    machine : Machine, str or Path, optional
        The machine (identified or designed; SI drive axes). Default: the shipped machine
        ``units`` suggest (``SHIPPED``).
    design : DriveDesign, mapping or str, optional
        The controller in use (default: the machine's start values).
    diagnosis : mapping, optional
        A fault analysis's ``diagnosis`` for the mechanical faults
        (:func:`mechanical_corrections`).
    identify : bool
        Fit the machine to the measured circle first (:mod:`.circle_fit`); False: take
        it as given.
    units : {"mm", "in"}
        The test's units (only for the default machine).
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after each simulated test
        (stage ``"predicted fix"``, about 40 to 70 of them; no total).

    Returns
    -------
    PredictedFix

    Raises
    ------
    InputError
        A machine the fix cannot simulate (a drive controller without one position-loop
        gain, the PID), or one whose circle does not complete.
    """
    from hydroservo.progress import Reporter

    machine, design = _machine_and_design(machine, design, units)
    token = SIMULATED.set(Reporter(progress, stage="predicted fix") if progress else None)
    try:
        return _predicted(measured, machine, design, diagnosis, identify)
    finally:
        SIMULATED.reset(token)


def _predicted(measured, machine, design, diagnosis, identify: bool) -> PredictedFix:
    """:func:`predict_fix` on a machine and design it can simulate."""
    fit = fit_machine_to_circle(measured, machine, design) if identify and machine.drive else None
    if fit is not None:
        machine, design = fit.machine, fit.design
    before = _diagnosed(_simulate(machine, design, measured))
    faults = _servo_faults(measured, fit)
    how = "identified from the measured circle" if fit else "as given"
    if not machine.drive:  # one design for both axes: no gain of one axis to change
        faults = [name for name in faults if name != "servo_mismatch"]
        how = "as given (the paper's servo: not identified, no servo mismatch fix)"
    makers = {"servo_mismatch": _mismatch_step, "backlash": _backlash_step}
    makers["reversal_spikes"] = _spike_step
    steps, current = [], before
    for name in SERVO_ORDER:
        if name not in faults:
            continue
        step, design = makers[name](machine, design, current, measured)
        if step is not None:
            steps.append(step)
            current = step.after
    return PredictedFix(
        measured=measured,
        machine=f"{machine.name}, {how}",
        identified=fit,
        before=before,
        steps=tuple(steps),
        mechanical=mechanical_corrections(measured, before, diagnosis),
        design=design,
    )
