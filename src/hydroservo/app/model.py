"""The tuner's state: one design on one set-up, evaluated fast, and the data of every plot.

:class:`Tuner` holds what the page shows (the design, the machine, the slider bounds, a
design to compare with, an anticipated command) and turns it into a :class:`Frame`: the
nonlinear run (path error, index and its terms, magnified contour) beside the linear view
(Bode curves of both loops with their margins against the stability requirement, the
step response of the closed position loop). Nothing here needs a browser: the page
(:mod:`hydroservo.app.page`) only copies a frame into its plots.

On a machine of SI drive axes the sliders are its controller's values and its
compensations (:mod:`hydroservo.app.controls`), the Bode curves and the step response its discrete
loops' (:mod:`hydroservo.app.drive_curves`), the machine's values its plant's (SI).

>>> from hydroservo.app import Tuner
>>> tuner = Tuner("A")
>>> tuner.set("K1", "6.5")                     # a typed value; bad text raises InputError
>>> tuner.set("ccc_gain", 0.3)                 # a compensation (docs/model.md section 12)
>>> frame = tuner.frame()
>>> frame.evaluation.index, frame.margins.meets_requirement     # doctest: +SKIP
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.app import controls as ctl
from hydroservo.app.controls import BOUND_FACTOR, Control, frame_key, value_of
from hydroservo.app.workdir import WorkingFolder
from hydroservo.errors import InputError
from hydroservo.io.plots import auto_magnification
from hydroservo.io.units import (
    INCH,
    REPORTS,
    ReportUnits,
    check_report_units,
    system_report_units,
)
from hydroservo.model.design import (
    COMPENSATION_KEYS,
    COMPENSATION_OPTIONS,
    DESIGN_KEYS,
    Design,
    as_design,
    write_design,
)
from hydroservo.model.machine import Machine, load_machine
from hydroservo.model.stability.loops import loop_frequency_response, loop_polynomials
from hydroservo.model.stability.margins import LoopMargins, StabilityRequirement
from hydroservo.model.stability.result import MarginsResult
from hydroservo.progress import ProgressCallback
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.margins import margins
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.machine_values import axis_value, value_keys
from hydroservo.studies.optimize.space import COMPENSATION_RANGES, compensation_extra

__all__ = [
    "Tuner",
    "Frame",
    "BodeCurve",
    "StepCurve",
    "SLIDER_DIGITS",
    "parse_value",
    "slider_value",
    "linear_slider_value",
    "compensation_bounds",
    "magnified_path",
]

# A slider position is rounded to this many significant digits: the value shown is the
# value simulated.
SLIDER_DIGITS = 4
BODE_OMEGA = np.logspace(0, 4.5, 300)  # rad/s, as stability.bode.bode_plot
STEP_SAMPLES = 300
LOOP_NAMES = ("velocity", "position")


def parse_value(text: str | float, name: str) -> float:
    """A value typed into the page as a float; ``InputError`` naming ``name`` if it is
    not a finite number (its range is the design's or machine's to check)."""
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        try:
            value = float(str(text).strip())
        except ValueError:
            raise InputError(f"{name}: {str(text).strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{name}: must be a finite number, got {text!r}")
    return value


def slider_value(position: float) -> float:
    """The value at a logarithmic slider's position (log10 of the value), rounded to
    ``SLIDER_DIGITS`` significant digits."""
    return float(f"{10.0**position:.{SLIDER_DIGITS}g}")


def linear_slider_value(position: float, low: float, high: float, steps: int) -> float:
    """The value at a linear slider's position: on its grid of ``steps`` steps from
    ``low`` to ``high`` and rounded to ``SLIDER_DIGITS`` significant digits, so that the
    value shown is the value simulated (and the slider's end at 0 is exactly 0)."""
    step = (high - low) / steps
    value = low + round((position - low) / step) * step
    if abs(value) < 1e-9 * step:
        return 0.0
    return float(f"{value:.{SLIDER_DIGITS}g}")


def compensation_bounds(machine: Machine) -> dict[str, tuple[float, float]]:
    """``{key: (low, high)}`` of every compensation key: the optimizer's ranges
    (:data:`hydroservo.studies.optimize.space.COMPENSATION_RANGES`), ``backlash_in`` scaled by
    the machine's lost motion as :func:`~hydroservo.studies.optimize.space.compensation_extra`
    scales it."""
    off = Design(**dict.fromkeys(DESIGN_KEYS, 1.0))  # the ranges do not depend on it
    extra = compensation_extra(tuple(COMPENSATION_OPTIONS), off, machine)
    return {
        key: (extra[key][1], extra[key][2]) if key in extra else COMPENSATION_RANGES[key][1:]
        for key in COMPENSATION_KEYS
    }


def magnified_path(ev: Evaluation, magnification: float) -> tuple[np.ndarray, np.ndarray]:
    """The tool drawn at nearest point + magnification x (tool - nearest point), in, with
    NaN gaps where the error is not counted (rapids, after t_f) and where the nearest
    point jumps to the next segment at a corner (as :func:`hydroservo.io.plots.plot_evaluations`
    draws it)."""
    tr, contour = ev.trace, ev.contour
    gx = tr.xd + magnification * (tr.x - tr.xd)
    gy = tr.yd + magnification * (tr.y - tr.yd)
    times = contour.times if ev.segment_times is None else ev.segment_times
    seg = np.clip(np.searchsorted(times, tr.t, side="right") - 1, 0, len(contour.segments) - 1)
    hidden = (contour.counted[seg] == 0) | (tr.t > ev.t_end)
    hidden[1:] |= tr.seg[1:] != tr.seg[:-1]
    gx[hidden] = np.nan
    gy[hidden] = np.nan
    return gx, gy


@dataclass(frozen=True, eq=False)
class BodeCurve:
    """The open-loop frequency response of one loop of one axis, and its margins.

    Attributes
    ----------
    axis : str
        ``"x"`` or ``"y"`` (``"x"`` stands for both when the axes are the same machine).
    loop : str
        ``"velocity"`` or ``"position"``.
    omega_rad_s, magnitude_db, phase_deg : ndarray
    margins : LoopMargins
    met : bool
        Whether the loop meets the stability requirement.
    """

    axis: str
    loop: str
    omega_rad_s: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    margins: LoopMargins
    met: bool

    @property
    def label(self) -> str:
        """``"x position loop"``."""
        return f"{self.axis} {self.loop} loop"


@dataclass(frozen=True, eq=False)
class StepCurve:
    """Unit step response of one axis's closed position loop (linear: the paper's rigid
    shaft, a drive's discrete loop).

    Attributes
    ----------
    axis : str
    t_s : ndarray
        Time, s.
    position : ndarray
        Tool position per unit step of the command (dimensionless, in/in).
    """

    axis: str
    t_s: np.ndarray
    position: np.ndarray


@dataclass(frozen=True, eq=False)
class Frame:
    """Everything the page draws for one design (frozen).

    Attributes
    ----------
    design : Design
    evaluation : Evaluation
        The nonlinear run on the tuner's machine and contour.
    margins : MarginsResult
        The margins of every loop per axis (the paper's rigid shaft; a drive's discrete
        loops, a cylinder's at its operating point), against the tuner's requirement.
    bode : tuple of BodeCurve
        Velocity and position loop of every axis.
    step : tuple of StepCurve
    magnification : float
        The error magnification of the contour plot.
    seconds : float
        Wall time to compute this frame, s.
    """

    design: Design
    evaluation: Evaluation
    margins: MarginsResult
    bode: tuple
    step: tuple
    magnification: float
    seconds: float

    def __repr__(self) -> str:
        return (
            f"Frame(index={self.evaluation.index:.6g}, meets margins: "
            f"{self.margins.meets_requirement}, {1e3 * self.seconds:.1f} ms)"
        )

    def path_error(self, units: ReportUnits = INCH) -> dict[str, np.ndarray]:
        """``{"t_s", "e"}``: the path error against time, in the small length of ``units``
        (mils, or um in mm)."""
        tr = self.evaluation.trace
        return {"t_s": np.asarray(tr.t), "e": np.asarray(tr.path_error) * units.small}

    def peak_windows(self) -> dict[str, list]:
        """The contour's peak windows on the run's clock: ``left_s``, ``right_s``
        (``end=None`` windows end at t_f or the end of the run)."""
        ev = self.evaluation
        windows = ev.contour.peak_windows if ev.peak_windows is None else ev.peak_windows
        return {
            "left_s": [w.start for w in windows],
            "right_s": [ev.t_end if w.end is None else w.end for w in windows],
        }

    def peaks(self, units: ReportUnits = INCH) -> dict[str, list]:
        """The error peaks: ``t_s``, ``e`` in the small length of ``units`` (windows the
        run never reached left out)."""
        found = [(t, e) for t, e in self.evaluation.peaks() if math.isfinite(t)]
        return {"t_s": [t for t, _ in found], "e": [units.small * e for _, e in found]}

    def magnified(self, units: ReportUnits = INCH) -> dict[str, np.ndarray]:
        """``{"x", "y"}``: the tool path with the error magnified, in the length of
        ``units`` (in or mm)."""
        gx, gy = magnified_path(self.evaluation, self.magnification)
        return {"x": gx * units.length, "y": gy * units.length}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: the evaluation's summary, the margins, the frame time."""
        from hydroservo.io.files import json_ready

        return json_ready(
            {
                "evaluation": self.evaluation.to_dict(),
                "margins": self.margins.to_dict(),
                "magnification": self.magnification,
                "seconds": self.seconds,
            }
        )

    def plot(self, path: str | Path | None = None, reference: Frame | None = None, **options):
        """Path error and magnified contour (:func:`hydroservo.io.plots.plot_evaluations`),
        with ``reference`` overlaid."""
        from hydroservo.io.plots import plot_evaluations

        evaluations = [self.evaluation] + ([reference.evaluation] if reference else [])
        labels = [f"design, I={ev.index:.4g}" for ev in evaluations]
        if reference is not None:
            labels[1] = f"compared, I={reference.evaluation.index:.4g}"
        return plot_evaluations(evaluations, labels, path=path, **options)


def _axis_design(design, name: str):
    """The design of one axis: the paper's for both, a drive design's controller."""
    return design if isinstance(design, Design) else getattr(design, name)


def _bode_curves(design: Design, machine: Machine, result: MarginsResult) -> tuple:
    from hydroservo.app.drive_curves import loop_response

    curves = []
    for name, axis_margins in zip(result.axis_names, result.axes):
        axis, servo = getattr(machine, name), _axis_design(design, name)
        for loop_name in result.loops:  # the controller's own (a PID's: its one)
            if machine.drive:  # the discrete loop, up to its Nyquist frequency
                omega, response = loop_response(
                    axis, servo, BODE_OMEGA, loop_name, result.operating
                )
            else:
                omega = BODE_OMEGA
                response = loop_frequency_response(axis, design, BODE_OMEGA, loop_name)
            loop = getattr(axis_margins, loop_name)
            curves.append(
                BodeCurve(
                    name,
                    loop_name,
                    omega,
                    20.0 * np.log10(np.abs(response)),
                    np.unwrap(np.angle(response)) * 180.0 / np.pi,
                    loop,
                    result.requirement.loop_met(loop),
                )
            )
    return tuple(curves)


def step_response(num: np.ndarray, den: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit step response of num/den (a proper transfer function) at the times t, s.

    By partial fractions over the poles p_i (residues r_i = num(p_i) / den'(p_i)):
    y(t) = d + sum_i r_i (exp(p_i t) - 1) / p_i, d the direct term; microseconds, where
    python-control's ``step_response`` takes milliseconds (most of a frame). Poles too
    close together for partial fractions fall back to the exact zero-order-hold
    recursion on the grid t (uniform, from 0).
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    num, den = num / den[0], den / den[0]
    direct = 0.0
    if len(num) == len(den):
        direct = float(num[0])
        num = np.polysub(num, direct * den)
    poles = np.roots(den)
    scale = max(1.0, float(np.max(np.abs(poles), initial=0.0)))
    gaps = np.abs(poles[:, None] - poles[None, :]) + np.eye(len(poles)) * scale
    if len(poles) == 0:
        return np.full(t.shape, direct)
    if gaps.min() > 1e-6 * scale:
        residues = np.polyval(num, poles) / np.polyval(np.polyder(den), poles)
        small = np.abs(poles) < 1e-12 * scale
        safe = np.where(small, 1.0, poles)
        pt = np.outer(poles, t)
        rise = np.where(small[:, None], t[None, :], np.expm1(pt) / safe[:, None])
        return direct + np.real(residues @ rise)
    from scipy.linalg import expm
    from scipy.signal import tf2ss

    A, B, C, _ = tf2ss(num, den)
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = A, B
    held = expm(block * (t[1] - t[0]))
    Ad, Bd = held[:n, :n], held[:n, n]
    x, y = np.zeros(n), np.empty(t.size)
    for k in range(t.size):
        y[k] = C[0] @ x + direct
        x = Ad @ x + Bd
    return y


def _step_duration(poles) -> float:
    """Seconds of step response to show: five time constants of the slowest stable pole
    (settled), or, for an unstable loop, until its fastest-growing mode grew e^5 fold."""
    stable = [-p.real for p in poles if p.real < 0]
    growing = [p.real for p in poles if p.real >= 0]
    duration = 5.0 / min(stable) if stable else 1.0
    if growing:
        duration = min(duration, 5.0 / max(max(growing), 1e-3))
    return min(max(duration, 0.02), 5.0)


def _step_curves(design: Design, machine: Machine, result: MarginsResult) -> tuple:
    from hydroservo.app.drive_curves import closed_step

    curves = []
    for name, axis_margins in zip(result.axis_names, result.axes):
        duration = _step_duration(axis_margins.position.poles)
        if machine.drive:  # the discrete closed position loop, cycle by cycle
            axis, servo = getattr(machine, name), _axis_design(design, name)
            t, position = closed_step(axis, servo, duration, STEP_SAMPLES, result.operating)
            curves.append(StepCurve(name, t, np.where(np.isfinite(position), position, np.nan)))
            continue
        _, (num, den) = loop_polynomials(getattr(machine, name), design)
        closed_den = np.polyadd(den, num)  # unity feedback of the position loop
        t = np.linspace(0.0, duration, STEP_SAMPLES)
        with np.errstate(over="ignore", invalid="ignore"):
            position = step_response(num, closed_den, t)
        curves.append(StepCurve(name, t, np.where(np.isfinite(position), position, np.nan)))
    return tuple(curves)


@dataclass
class _Anticipated:
    method: str
    result: Any  # AnticipationResult
    design: Design


@dataclass
class Tuner:
    """The design being tuned on one machine and contour, and what the page compares.

    Parameters
    ----------
    design : Design, mapping, name or path
        The start (default ``"A"``; on a machine of SI drive axes its controller's values,
        default the machine's own); the five values' sliders span ``BOUND_FACTOR`` either
        way of it, the compensations' sliders :func:`compensation_bounds` (a drive
        controller's: :func:`hydroservo.app.controls.start_bounds`, its compensations'
        :func:`hydroservo.app.controls.drive_compensation_bounds`).
    machine, contour, index, dt
        As for :func:`hydroservo.evaluate`.
    requirement : StabilityRequirement, optional
        Minimum margins shown (default 6 dB, 45 deg), and the optimizer's constraint.
    workdir : WorkingFolder, str or Path, optional
        The one folder :meth:`save`, :meth:`load`, :meth:`compare` and :meth:`export`
        read and write in, by names relative to it (default: the current directory).
    units : {"mm", "in"} or ReportUnits, optional
        The units the page shows lengths and speeds in, its figures' and its fields'
        (``hydroservo tune --units``; default the machine's: mm for an SI machine, in for
        the paper's). The tuner's own values (:meth:`set`, :meth:`value`, the design
        files) stay in the model's units.

    Attributes
    ----------
    controls : tuple of Control
        The sliders (:func:`hydroservo.app.controls.controls_of`).
    bounds : dict
        ``{key: (low, high)}`` of every slider: the five design values (logarithmic
        sliders) and the compensation keys (linear; 0 = off), or a drive controller's
        and its compensations' (``controllers.compensation.DriveCompensation``).

    Raises
    ------
    InputError
        A bad design, machine, contour, index or dt (before anything is served).
    """

    design: Any = None
    machine: Any = "paper"
    contour: Any = "paper"
    index: Any = None
    dt: float = DEFAULT_DT
    requirement: StabilityRequirement = field(default_factory=StabilityRequirement)
    workdir: Any = None
    units: Any = None
    bounds: dict = field(init=False)
    controls: tuple = field(init=False, repr=False)
    simulation: Simulation = field(init=False, repr=False)
    reference: Frame | None = field(init=False, default=None, repr=False)
    reference_name: str = field(init=False, default="")
    anticipated: _Anticipated | None = field(init=False, default=None, repr=False)
    _cache: dict = field(init=False, default_factory=dict, repr=False)

    def __post_init__(self):
        if not isinstance(self.workdir, WorkingFolder):
            self.workdir = WorkingFolder(self.workdir)
        if not isinstance(self.machine, Machine):
            self.machine = load_machine(self.machine)
        if not isinstance(self.units, ReportUnits):
            default = system_report_units(getattr(self.machine, "units", None))
            self.units = REPORTS[check_report_units(self.units or default)]
        if self.design is None and not self.machine.drive:
            self.design = "A"
        self.design = self._design(self.design)
        self.simulation = Simulation(self.machine, self.contour, self.index, self.dt)
        self.contour = self.simulation.contour
        self.index = self.simulation.index
        self.controls = ctl.controls_of(self.design, self.machine)
        if self.machine.drive:
            self.bounds = ctl.start_bounds(self.design, self.machine, self.controls)
            return
        self.bounds = {
            key: (
                getattr(self.design, key) / BOUND_FACTOR,
                getattr(self.design, key) * BOUND_FACTOR,
            )
            for key in DESIGN_KEYS
        }
        self.bounds.update(compensation_bounds(self.machine))
        self._widen(self.design)

    def _design(self, design):
        """A design of the tuner's machine: the paper's (``as_design``) or its drive
        controllers' (``model.axes.as_drive_design``)."""
        if self.machine.drive:
            from hydroservo.model.axes import as_drive_design

            return as_drive_design(self.machine, design)
        return as_design(design)

    @property
    def slider_keys(self) -> tuple[str, ...]:
        """The keys of the sliders, in the page's order."""
        return tuple(c.key for c in self.controls)

    def control(self, key: str) -> Control:
        """The slider of ``key``."""
        return next(c for c in self.controls if c.key == key)

    def value(self, key: str) -> float:
        """The current design's value of a slider's key."""
        return value_of(self.design, key)

    def _widen(self, design: Design) -> None:
        """Widen the sliders' bounds to hold every value of ``design``."""
        for key in self.slider_keys:
            number = value_of(design, key)
            low, high = self.bounds[key]
            if number > 0 or self.control(key).linear:
                self.bounds[key] = (min(low, number), max(high, number))

    # --- the design and the machine ---------------------------------------------------

    def set(self, key: str, value: str | float) -> Design:
        """Set one design parameter or compensation (``design.COMPENSATION_KEYS``, linear
        values, 0 = off) from a number or the text typed for it; a value outside its
        slider's bounds widens them.

        Turning the quadrant pulse on (``quadrant_gain_s`` > 0) while its width
        ``quadrant_tau_s`` is 0 gives the width the optimizer's start, 0.05 s
        (``COMPENSATION_RANGES``; on a drive 0.01 s, ``DRIVE_COMPENSATION_RANGES``): a
        pulse needs one (:func:`hydroservo.app.controls.quadrant_width`).

        Raises
        ------
        InputError
            An unknown key, text that is not a number, a value the design refuses (a
            design value <= 0, a compensation < 0 where it must not be, a quadrant pulse
            without a width); the design is then unchanged.
        """
        if key not in self.slider_keys:
            raise InputError(
                f"unknown design parameter {key!r} (one of {', '.join(self.slider_keys)})"
            )
        number = parse_value(value, key)
        width = ctl.quadrant_width(self.design) if key == "quadrant_gain_s" and number > 0 else {}
        if self.machine.drive:
            if not self.control(key).linear and number <= 0:
                raise InputError(f"{key}: must be > 0 (a logarithmic slider), got {number:g}")
            return self.use(ctl.with_value(self.design, key, number, **width))
        values = {**self.design.as_dict(), key: number, **width}
        return self.use(Design.from_mapping(values, source=key))

    def compensations_off(self):
        """Switch every compensation off: the paper's controller (its five values kept),
        or a drive's controllers alone (their values, feedforward too, kept)."""
        return self.use(ctl.compensations_off(self.design))

    def use(self, design: Design | Mapping[str, float] | str | Path) -> Design:
        """Make ``design`` (its compensations too) the current one, widening the bounds
        to hold it."""
        design = self._design(design)
        self._widen(design)
        self.design = design
        return design

    def per_axis(self, key: str) -> bool:
        """Whether a machine value differs between the axes (the page then shows x and y)."""
        return axis_value(self.machine.x, key) != axis_value(self.machine.y, key)

    def machine_keys(self) -> tuple[str, ...]:
        """The machine's values the page shows: the paper's ``MACHINE_KEYS`` or its SI
        plant's."""
        return value_keys(self.machine)

    def set_machine(self, key: str, value: str | float, axis: str | None = None) -> Machine:
        """Set one machine value on both axes (``axis=None``) or on ``"x"`` or ``"y"``.

        Raises
        ------
        InputError
            An unknown key or axis, text that is not a number, a value the machine refuses.
        """
        if key not in value_keys(self.machine):
            known = ", ".join(value_keys(self.machine))
            raise InputError(f"unknown machine value {key!r} (its values: {known})")
        if axis not in (None, "x", "y"):
            raise InputError(f"axis must be 'x' or 'y', got {axis!r}")
        number = parse_value(value, key)
        where = "both axes" if axis is None else f"{axis} axis"
        try:
            changed = {
                name: getattr(self.machine, name).replace(**{key: number})
                if axis in (None, name)
                else getattr(self.machine, name)
                for name in ("x", "y")
            }
        except InputError as exc:
            raise InputError(f"{key} ({where}): {exc}") from None
        machine = self.machine.model_copy(update=changed)
        self.simulation = self.simulation.with_machine(machine)
        self.machine = machine
        # the backlash compensation's range follows the lost motion (held values kept)
        if machine.drive:
            gap = ctl.drive_compensation_bounds(self.design, machine)["backlash_m"]
            self.bounds["backlash_m"] = gap
        else:
            self.bounds["backlash_in"] = compensation_bounds(machine)["backlash_in"]
        self._widen(self.design)
        self._cache.clear()
        self.anticipated = None  # it was for the machine before
        if self.reference is not None:  # the comparison is on the same machine
            self.reference = self.evaluate(self.reference.design)
        return machine

    # --- frames -------------------------------------------------------------------------

    def evaluate(self, design: Design | None = None) -> Frame:
        """The frame of ``design`` (default the current one) on the tuner's set-up.

        A frame is remembered per design until the machine changes, so moving a slider
        back costs nothing.
        """
        design = self.design if design is None else self._design(design)
        key = frame_key(design)
        if key in self._cache:
            return self._cache[key]
        began = time.perf_counter()
        ev = self.simulation.run(design)
        result = margins(design, self.machine, requirement=self.requirement, contour=self.contour)
        bode = _bode_curves(design, self.machine, result)
        step = _step_curves(design, self.machine, result)
        magnification = auto_magnification([ev])
        frame = Frame(design, ev, result, bode, step, magnification, time.perf_counter() - began)
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[key] = frame
        return frame

    def frame(self) -> Frame:
        """The current design's frame."""
        return self.evaluate(self.design)

    # --- files --------------------------------------------------------------------------

    def save(self, file_name: str, overwrite: bool = False, name: str = "tuned") -> Path:
        """Write the current design as TOML (:func:`hydroservo.model.design.write_design`) to
        ``file_name`` in the working folder; returns its path.

        Raises
        ------
        WouldOverwrite
            The file exists and ``overwrite`` is False (nothing written).
        InputError
            A name outside the working folder, not ending in ``.toml``, a folder, or in a
            folder that does not exist (:meth:`WorkingFolder.file`).
        """
        path = self.workdir.file(file_name, "save", ".toml")
        design = self.design

        def write(partial: Path) -> None:
            write_design(design, partial, name=name, description="saved by hydroservo tune")

        self.workdir.write([(path, write)], "save", overwrite)
        return path

    def load(self, name: str) -> Design:
        """Load a design (a shipped name, or a ``.toml`` file in the working folder) and
        make it the current one (:meth:`WorkingFolder.read_design`)."""
        return self.use(self._read(name, "load"))

    def _read(self, name: str, action: str):
        """A design file of the working folder (or a shipped name) as a design of the
        tuner's machine."""
        if not self.machine.drive:
            return self.workdir.read_design(name, action)
        return self.workdir.read_design(name, action, self._design)

    def compare(self, name: str | None) -> Frame | None:
        """Overlay a design (a shipped name, or a ``.toml`` file in the working folder);
        None or ``""`` removes the comparison."""
        if name is None or not str(name).strip():
            self.reference, self.reference_name = None, ""
            return None
        design = self._read(name, "compare")
        self.reference = self.evaluate(design)
        self.reference_name = str(name).strip()
        return self.reference

    def export_folder(self, folder: str) -> tuple[Path, bool]:
        """The folder :meth:`export` writes to, and whether it makes it (one new folder
        in an existing one of the working folder; :meth:`WorkingFolder.folder`)."""
        return self.workdir.folder(folder, "export")

    def export(self, folder: str, overwrite: bool = False) -> list[Path]:
        """Write the figures of the current frame (and the comparison) as PNG files in
        ``folder`` of the working folder (``""``: the working folder itself):
        ``path-error.png`` (error against time and the magnified contour) and
        ``bode.png`` (both loops, shaft-spring variant dotted); returns the paths.

        Raises
        ------
        WouldOverwrite
            One of the files exists and ``overwrite`` is False (nothing written).
        InputError
            A folder outside the working folder, a file, or a new folder in one that
            does not exist.
        """
        from hydroservo.model.stability.bode import bode_plot

        path, _ = self.export_folder(folder)
        frame, reference, design, machine = self.frame(), self.reference, self.design, self.machine

        def bode(partial):
            if machine.drive:  # the discrete loops (``MarginsResult.plot``)
                return frame.margins.plot(partial)
            return bode_plot(design, machine, partial)

        files = [
            (path / "path-error.png", lambda partial: frame.plot(partial, reference=reference)),
            (path / "bode.png", bode),
        ]
        return self.workdir.write(files, "export", overwrite)

    # --- long operations (run them in a thread: they only read the tuner) ----------------

    def optimize(
        self,
        method: str = "hill-climb",
        max_evals: int = 200,
        progress: ProgressCallback | None = None,
        cancel: threading.Event | None = None,
        compensations: tuple[str, ...] = (),
    ):
        """Optimize from the current design (its compensations held, or tuned too)
        within the sliders' bounds, under the tuner's stability requirement (which, with
        cross-coupling on, is on the loop across the path). Does not change the tuner:
        apply the result with ``use(optimum(result))`` (:meth:`optimum`; the page moves
        the sliders so).

        Parameters
        ----------
        method : str
            A method of :data:`hydroservo.studies.optimize.METHODS`.
        max_evals : int
        compensations : tuple of str
            Options of ``design.COMPENSATION_OPTIONS`` (``ff``, ``backlash``,
            ``quadrant``, ``ccc``; on a drive ``backlash``, ``quadrant``, ``ccc``, its
            feedforward being its controller's) to tune too, over the optimizer's ranges
            (:func:`hydroservo.studies.optimize.optimize`'s ``compensations``); the others
            keep the current design's values.
        progress : callable, optional
            Receives a :class:`hydroservo.progress.Progress` per evaluation.
        cancel : threading.Event, optional
            Set it to stop after the evaluation running: the result is then the best
            design found so far that passes the margins and the time-step check.

        Returns
        -------
        OptimizationResult
        """
        from hydroservo.studies.optimize import optimize
        from hydroservo.studies.optimize.problem import Problem

        def notify(event) -> None:
            if progress is not None:
                progress(event)
            if cancel is not None and cancel.is_set():
                raise Problem.Budget()  # the optimizers stop on it and report the best

        # the design's logarithmic sliders, within them (a drive's: its controller's)
        keys = ctl.tuned_keys(self.controls) if self.machine.drive else DESIGN_KEYS
        return optimize(
            self.design,
            method,
            simulation=self.simulation,
            bounds={key: self.bounds[key] for key in keys},
            compensations=tuple(compensations),
            parameters=keys if self.machine.drive else None,
            stability=self.requirement,
            max_evals=max_evals,
            progress=notify,
        )

    def optimum(self, result, start=None):
        """The design at the optimum of :meth:`optimize` run from ``start`` (default the
        current design): the paper's ``result.design``; on a drive the values it tuned
        over ``start``, so that the controller's other values (its feedforward) and the
        compensations it held stay as they were (``result.design`` alone is a mapping
        the machine's start values would complete)."""
        if not self.machine.drive:
            return result.design
        return (self.design if start is None else start).replace(**result.design)

    def anticipate(self, method: str = "learning", progress: ProgressCallback | None = None):
        """Anticipate the contour for the current design (:func:`hydroservo.anticipate`)
        and keep the result for the page's overlay (until the design changes).

        Returns
        -------
        AnticipationResult
        """
        from hydroservo.studies.anticipate import anticipate

        design = self.design
        result = anticipate(
            design,
            method,
            machine=self.machine,
            contour=self.contour,
            index=self.index,
            dt=self.dt,
            progress=progress,
        )
        self.anticipated = _Anticipated(method, result, design)
        return result

    def anticipation(self) -> _Anticipated | None:
        """The anticipation of the current design on the current machine, if one was run."""
        kept = self.anticipated
        if kept is None or kept.design != self.design:
            return None
        return kept

    def copy(self) -> Tuner:
        """A fresh tuner on the same set-up and start design (one per page)."""
        other = Tuner.__new__(Tuner)
        other.__dict__.update(self.__dict__)
        other.bounds = dict(self.bounds)
        other._cache = {}
        other.reference, other.reference_name, other.anticipated = None, "", None
        return other
