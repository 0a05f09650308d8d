"""Responses of one servo axis to a step, a ramp and sines: the nonlinear simulation
overlaid on the linear prediction.

The nonlinear axis is :class:`hydroservo.Simulation` following a command table along one
axis (the other holds still); the linear prediction is the same command through the linear
model of the machine's linear limit (:meth:`hydroservo.model.machine.Machine.linear_limit`:
no backlash, friction, flow, pressure or current limit), each kind of axis its own
(:mod:`hydroservo.studies.response_linear`): the paper's servo continuous, by
``scipy.signal.lsim`` of :func:`hydroservo.model.linear.axis_state_space` from the linear
limit's steady state; an SI drive axis (ball screw, linear motor) under its sampled
controller discrete, by :mod:`hydroservo.model.stability.drive_linear` cycle by cycle (its
time step a whole number of velocity cycles, by default the position cycle). On a machine
that is its own linear limit (the shipped ``linear``) the two agree; where they part is
where the backlash, the friction and the flow or current limit act. Frequency responses
are measured on the nonlinear model by stepped sines: at each frequency, after the
transient has settled, amplitude and phase come from a Fourier fit over whole periods; the
linear prediction is the closed loop x/xc of the linear model at that frequency.

Units: inches and seconds; frequencies in rad/s with Hz beside them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import limits
from hydroservo.io.files import json_ready
from hydroservo.model.design import Design, as_design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.studies.response_linear import (
    DriveLinearAxis,
    PaperLinearAxis,
    linear_axis,
    settling_time,
)

__all__ = [
    "RESPONSE_KINDS",
    "TimeResponse",
    "FrequencyResponse",
    "step_response",
    "ramp_response",
    "sine_sweep",
    "response",
    "settling_time",
]

RESPONSE_KINDS = ("step", "ramp", "frequency")
AXES = ("x", "y")

# Default amplitudes: a 10 mil step (five times the paper's half backlash KG*thetaD at
# the slide), and sines of 10 mil.
DEFAULT_STEP_IN = 0.01
DEFAULT_SINE_IN = 0.01
# The largest step or sine amplitude, in: the simulation stops a run whose tool is
# MAX_DEVIATION (1 in) off the command.
MAX_AMPLITUDE_IN = 0.5
# The command holds still this long before a step or a ramp starts, s.
LEAD_IN_S = 0.01
# A sine is fitted over this many whole periods after settling (and after at least
# SETTLE_PERIODS periods).
FIT_PERIODS = 4
SETTLE_PERIODS = 3
# Default sweep: this many frequencies, log-spaced from a tenth of the linear position
# loop's bandwidth to three times it.
SWEEP_POINTS = 7
SWEEP_SPAN = (0.1, 3.0)
# Command samples per period of a sine, at least (and at most dt apart).
SAMPLES_PER_PERIOD = 200
# The most frequencies a sweep takes (each is a run of its own).
MAX_FREQUENCIES = 100
MAX_DURATION_S = 3600.0  # the longest step or ramp response, s
MAX_DT = 0.01  # s: the coarsest time step of a response (its sines have 20 steps a period)
MAX_RAMP_SPEED = 1e3  # in/s


def _axis_index(axis: str) -> int:
    if axis not in AXES:
        raise InputError(f"axis must be x or y, got {axis!r}")
    return AXES.index(axis)


def _amplitude(value: float, name: str, largest: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and 0 < value <= largest):
        raise InputError(f"{name} must be > 0 and at most {largest:g}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class _Run:
    """One axis simulated on the nonlinear machine and predicted by the linear model."""

    t: np.ndarray
    command: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    completed: bool
    reason: str
    linear_stable: bool


def _simulate(
    design, machine: Machine, model, axis: str, t_rows, x_rows, t_end: float, dt: float
) -> _Run:
    """Follow the command table (t_rows, x_rows) on one axis of the nonlinear machine and
    through ``model``, the linear model of its linear limit (:func:`linear_axis`), sampled
    every dt up to t_end."""
    from hydroservo.motion.command import CommandTable
    from hydroservo.motion.contour import Contour
    from hydroservo.motion.segments import Line
    from hydroservo.simulation.run import Simulation

    a = _axis_index(axis)
    hold = np.zeros_like(x_rows)
    rows = (t_rows, x_rows, hold) if a == 0 else (t_rows, hold, x_rows)
    command = CommandTable(*rows)
    end = (1.0, 0.0) if a == 0 else (0.0, 1.0)
    line = Contour((Line((0.0, 0.0), end, 1.0),), name=f"{axis} axis")
    sim = Simulation(machine=machine, contour=line, dt=dt, time_limit=t_end)
    trace = sim.run(design, command, run_until=t_end).trace
    t = np.asarray(trace.t)
    commanded = np.asarray(trace.xc if a == 0 else trace.yc)
    nonlinear = np.asarray(trace.x if a == 0 else trace.y)
    completed = bool(t[-1] >= t_end - 0.5 * dt)
    reason = (
        "completed"
        if completed
        else f"stopped at t = {t[-1]:.4g} s: the tool went 1 in off the command (unstable "
        "or out of its limits)"
    )
    linear_stable = math.isfinite(model.settling_time())
    if not linear_stable:
        reason += "; the linear model is unstable (its prediction grows without bound)"
    linear = model.predict(t, commanded, t_rows, x_rows, command.start_velocity()[a])
    return _Run(t, commanded, nonlinear, linear, completed, reason, linear_stable)


# --- step and ramp --------------------------------------------------------------------------


def _step_metrics(t: np.ndarray, y: np.ndarray, amplitude: float, t0: float) -> dict:
    """Rise time 10-90 % (s), overshoot (% of the step) and 2 % settling time (s), from
    the step's start ``t0`` (nan where the response never gets there)."""
    after = t >= t0
    tt, yy = t[after] - t0, y[after] / amplitude
    if tt.size < 2 or not np.all(np.isfinite(yy)):
        return {"rise_time_s": math.nan, "overshoot_pct": math.nan, "settling_time_s": math.nan}

    def first(level):
        k = np.flatnonzero(yy >= level)
        return float(tt[k[0]]) if k.size else math.nan

    outside = np.flatnonzero(np.abs(yy - 1.0) > 0.02)
    settled = (
        math.nan
        if outside.size and outside[-1] == yy.size - 1
        else float(tt[outside[-1] + 1] if outside.size else 0.0)
    )
    return {
        "rise_time_s": first(0.9) - first(0.1),
        "overshoot_pct": max(0.0, 100.0 * (float(yy.max()) - 1.0)),
        "settling_time_s": settled,
    }


@dataclass(frozen=True)
class TimeResponse:
    """A step or ramp response of one axis, nonlinear and linear, on one time grid.

    Attributes
    ----------
    kind : {"step", "ramp"}
    axis : {"x", "y"}
    amplitude : float
        The step's height, in; or the ramp's speed, in/s.
    start_time : float
        When the step or the ramp starts, s (the command holds still before).
    design : Design
    machine_name : str
    t, command, nonlinear, linear : ndarray
        Time, s; command, the nonlinear machine's and the linear prediction's slide
        position, in.
    completed : bool
        False if the simulation stopped early (the tool 1 in off the command).
    reason : str
        Says so, and whether the linear model is unstable.
    steady_lag_linear : float
        The linear position loop's steady lag behind a ramp, in (nan for a step): v/Kv;
        on an SI drive axis the closed loop's with its feedforward (v (1 - ff_velocity)/Kv
        under the cascade).
    """

    kind: str
    axis: str
    amplitude: float
    start_time: float
    design: Design
    machine_name: str
    t: np.ndarray = field(repr=False)
    command: np.ndarray = field(repr=False)
    nonlinear: np.ndarray = field(repr=False)
    linear: np.ndarray = field(repr=False)
    completed: bool = True
    reason: str = "completed"
    steady_lag_linear: float = math.nan
    linear_stable: bool = True

    @property
    def departure_in(self) -> float:
        """Largest |nonlinear - linear| over the run, in."""
        return float(np.max(np.abs(self.nonlinear - self.linear)))

    @property
    def scale_in(self) -> float:
        """What the departure is measured against, in: the step's height, or the largest
        following error of the linear prediction (the ramp's lag)."""
        if self.kind == "step":
            return self.amplitude
        return float(np.max(np.abs(self.command - self.linear)))

    @property
    def relative_departure(self) -> float:
        """:attr:`departure_in` over :attr:`scale_in` (0: the linear model exactly)."""
        return self.departure_in / self.scale_in

    def metrics(self) -> dict[str, dict[str, float]]:
        """Per response (``nonlinear``, ``linear``): a step's rise time (10-90 %, s),
        overshoot (%) and 2 % settling time (s); a ramp's final following error
        (``final_lag_in``: command - position at the end, in)."""
        out = {}
        for name, y in (("nonlinear", self.nonlinear), ("linear", self.linear)):
            if self.kind == "step":
                out[name] = _step_metrics(
                    self.t, y - self.command[0], self.amplitude, self.start_time
                )
            else:
                out[name] = {"final_lag_in": float(self.command[-1] - y[-1])}
        return out

    def __repr__(self) -> str:
        unit = "in" if self.kind == "step" else "in/s"
        return (
            f"TimeResponse({self.kind} {self.amplitude:g} {unit} on {self.axis}, "
            f"machine={self.machine_name!r}, departure {1e3 * self.departure_in:.3g} mil "
            f"= {100 * self.relative_departure:.3g} % of {1e3 * self.scale_in:.3g} mil, "
            f"{self.reason})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: kind, axis, amplitude (``amplitude_in`` for a step,
        ``amplitude_in_per_s`` for a ramp), ``start_time_s``, design, machine, completed,
        reason, ``departure_in``, ``scale_in``, ``relative_departure``, ``metrics``,
        ``steady_lag_linear_in`` and the samples ``t_s``, ``command_in``,
        ``nonlinear_in``, ``linear_in``."""
        unit = "amplitude_in" if self.kind == "step" else "amplitude_in_per_s"
        return json_ready(
            {
                "kind": self.kind,
                "axis": self.axis,
                unit: self.amplitude,
                "start_time_s": self.start_time,
                "design": self.design.as_dict(),
                "machine": self.machine_name,
                "completed": self.completed,
                "reason": self.reason,
                "linear_stable": self.linear_stable,
                "departure_in": self.departure_in,
                "scale_in": self.scale_in,
                "relative_departure": self.relative_departure,
                "metrics": self.metrics(),
                "steady_lag_linear_in": self.steady_lag_linear,
                "t_s": self.t.tolist(),
                "command_in": self.command.tolist(),
                "nonlinear_in": self.nonlinear.tolist(),
                "linear_in": self.linear.tolist(),
            }
        )

    def plot(self, path: str | Path | None = None, *, ax=None):
        """Command, nonlinear and linear position against time (mil), and below: a step's
        departure nonlinear - linear, or a ramp's following error command - position of
        both (with the linear v/Kv).

        Returns
        -------
        hydroservo.io.plots.Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.io.units import current_report_units

        fig, (top, bottom) = figure_and_axes(ax, (2, 1), (8, 6), sharex=True)
        shown = current_report_units()  # mil, or um in a mm report
        mil, small = shown.small, shown.small_unit
        x0 = self.command[0]
        artists = []
        artists += top.plot(self.t, mil * (self.command - x0), color="0.5", lw=1, label="command")
        artists += top.plot(
            self.t, mil * (self.linear - x0), "--", color="C0", lw=1.6, label="linear model"
        )
        artists += top.plot(
            self.t,
            mil * (self.nonlinear - x0),
            color="C3",
            lw=1.2,
            label=f"simulated, machine {self.machine_name!r}",
        )
        top.set_ylabel(f"{self.axis} - {self.axis}(0) ({small})")
        unit = shown.length_label if self.kind == "step" else shown.speed_label()
        top.set_title(
            f"{self.kind} of {self.amplitude * shown.length:g} {unit} on the {self.axis} axis: "
            "machine "
            f"{self.machine_name!r} against its linear limit (departure "
            f"{100 * self.relative_departure:.3g} %)",
            fontsize=9,
        )
        if self.kind == "step":
            artists += bottom.plot(
                self.t,
                mil * (self.nonlinear - self.linear),
                color="C3",
                label="simulated - linear model",
            )
            bottom.set_ylabel(f"departure ({small})")
        else:
            artists += bottom.plot(
                self.t, mil * (self.command - self.linear), "--", color="C0", label="linear model"
            )
            artists += bottom.plot(
                self.t,
                mil * (self.command - self.nonlinear),
                color="C3",
                label=f"simulated, machine {self.machine_name!r}",
            )
            if math.isfinite(self.steady_lag_linear):
                bottom.axhline(
                    mil * self.steady_lag_linear,
                    color="0.4",
                    lw=0.8,
                    ls=":",
                    label=f"v/Kv = {mil * self.steady_lag_linear:.3g} {small}",
                )
            bottom.set_ylabel(f"following error ({small})")
        bottom.axhline(0, color="0.6", lw=0.6)
        bottom.set_xlabel("time (s)")
        for a in (top, bottom):
            a.grid(alpha=0.3)
            a.legend(fontsize=8)
        return finish(fig, (top, bottom), artists, path, own=ax is None)


def _time_grid_end(model, duration: float | None) -> float:
    if duration is not None:
        return _amplitude(duration, "duration", MAX_DURATION_S)
    settle = model.settling_time()
    return LEAD_IN_S + (1.0 if not math.isfinite(settle) else max(0.2, 1.5 * settle))


def _on_grid(t: float, dt: float) -> float:
    """The time step boundary at or after t (so the run ends on a whole step)."""
    return math.ceil(t / dt - 1e-9) * dt


def _resolve(design, machine, axis: str, dt: float | None):
    """The design and machine loaded, the axis's index, its linear model
    (:func:`linear_axis`) and the time step, each checked: by default the simulation's
    converged ``DEFAULT_DT``, on an SI drive axis its position cycle."""
    from hydroservo.model.axes import as_drive_design
    from hydroservo.simulation.timestep import DEFAULT_DT

    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    design = as_drive_design(machine, design) if machine.drive else as_design(design)
    a = _axis_index(axis)
    model = linear_axis(machine, design, a)
    if dt is None:
        controller = design.axes[a] if machine.drive else None  # its position cycle
        dt = controller.ratio * controller.cycle_velocity if controller else DEFAULT_DT
    return design, machine, a, model, model.check_dt(_amplitude(dt, "dt", MAX_DT))


def step_response(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    *,
    axis: str = "x",
    amplitude: float = DEFAULT_STEP_IN,
    duration: float | None = None,
    dt: float | None = None,
) -> TimeResponse:
    """The axis at rest, commanded a step (a ramp over one time step, after ``LEAD_IN_S``).

    Parameters
    ----------
    design : Design, mapping, name or path
    machine : Machine, name or path
    axis : {"x", "y"}
    amplitude : float
        Step height, in (at most ``MAX_AMPLITUDE_IN``).
    duration : float, optional
        Simulated time, s (default: the lead-in and 1.5 times :func:`settling_time`,
        at least 0.2 s).
    dt : float, optional
        Time step, s (default the simulation's converged ``DEFAULT_DT``).

    Returns
    -------
    TimeResponse
    """
    design, machine, _, model, dt = _resolve(design, machine, axis, dt)
    amplitude = _amplitude(amplitude, "step amplitude (in)", MAX_AMPLITUDE_IN)
    t_end = _on_grid(_time_grid_end(model, duration), dt)
    t0 = round(LEAD_IN_S / dt) * dt  # on the grid: both models see the same ramp
    t_rows = np.array([0.0, t0, t0 + dt, max(t_end, t0 + 2 * dt)])
    x_rows = np.array([0.0, 0.0, amplitude, amplitude])
    run = _simulate(design, machine, model, axis, t_rows, x_rows, float(t_rows[-1]), dt)
    return TimeResponse(
        "step",
        axis,
        amplitude,
        t0,
        design,
        machine.name,
        run.t,
        run.command,
        run.nonlinear,
        run.linear,
        run.completed,
        run.reason,
        linear_stable=run.linear_stable,
    )


def _feed_of(contour) -> float:
    from hydroservo.motion.loaders import load_contour

    contour = contour if hasattr(contour, "segments") else load_contour(contour or "paper")
    return contour.feed_in_per_s


def ramp_response(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    *,
    axis: str = "x",
    amplitude: float | None = None,
    contour=None,
    duration: float | None = None,
    dt: float | None = None,
) -> TimeResponse:
    """The axis at rest, commanded a ramp at ``amplitude`` in/s after ``LEAD_IN_S``.

    Parameters
    ----------
    design, machine, axis, duration, dt
        As for :func:`step_response`.
    amplitude : float, optional
        Speed, in/s (default: the contour's feed, its fastest feed move).
    contour : Contour, name or path, optional
        Whose feed is the default speed (default the paper's, 24 in/min).

    Returns
    -------
    TimeResponse
        With ``steady_lag_linear`` = v/Kv of the linear position loop (of an SI drive
        axis: its closed loop's, the feedforward on).
    """
    design, machine, _, model, dt = _resolve(design, machine, axis, dt)
    speed = _feed_of(contour) if amplitude is None else amplitude
    speed = _amplitude(speed, "ramp speed (in/s)", MAX_RAMP_SPEED)
    t_end = _on_grid(_time_grid_end(model, duration), dt)
    t0 = round(LEAD_IN_S / dt) * dt
    t_end = max(t_end, t0 + 2 * dt)
    t_rows = np.array([0.0, t0, t_end])
    x_rows = np.array([0.0, 0.0, speed * (t_end - t0)])
    run = _simulate(design, machine, model, axis, t_rows, x_rows, t_end, dt)
    lag = model.ramp_lag(speed)
    return TimeResponse(
        "ramp",
        axis,
        speed,
        t0,
        design,
        machine.name,
        run.t,
        run.command,
        run.nonlinear,
        run.linear,
        run.completed,
        run.reason,
        lag,
        run.linear_stable,
    )


# --- frequency response by stepped sines ----------------------------------------------------


def fourier_fit(t: np.ndarray, y: np.ndarray, omega: float) -> tuple[complex, float]:
    """Least-squares fit of y = a sin(wt) + b cos(wt) + c over the samples.

    Returns
    -------
    phasor : complex
        a + i b: the amplitude and phase of the fundamental (against sin(wt)).
    residual : float
        RMS of what the fit leaves, same unit as y (harmonics, noise).
    """
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    rest = y - basis @ coef
    return complex(coef[0], coef[1]), float(np.sqrt(np.mean(rest**2)))


@dataclass(frozen=True)
class FrequencyResponse:
    """The closed-loop frequency response x/xc of one axis, measured on the nonlinear
    machine by stepped sines, beside the linear model's.

    Attributes
    ----------
    axis : {"x", "y"}
    amplitude : float
        Sine amplitude of the command, in.
    design : Design
    machine_name : str
    frequencies : ndarray
        rad/s.
    nonlinear : ndarray of complex
        Measured x/xc of the fundamental at each frequency (nan where the run stopped).
    linear : ndarray of complex
        The linear limit's x/xc there (state-space model).
    distortion : ndarray
        RMS of what the fit leaves over the fundamental's RMS amplitude (0 for a linear
        axis: harmonics of backlash and friction, a limit cycle).
    completed : bool
        False if a run stopped early (the tool 1 in off the command).
    linear_stable : bool
        False if the linear model is unstable (its x/xc then describes no steady state).
    curve_frequencies, curve_linear : ndarray
        A dense linear curve for the plot (rad/s, complex x/xc).
    """

    axis: str
    amplitude: float
    design: Design
    machine_name: str
    frequencies: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    distortion: np.ndarray
    completed: bool = True
    linear_stable: bool = True
    curve_frequencies: np.ndarray = field(default=None, repr=False, compare=False)
    curve_linear: np.ndarray = field(default=None, repr=False, compare=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """The frequencies, Hz."""
        return self.frequencies / (2 * math.pi)

    def _branch(self, values: np.ndarray) -> np.ndarray:
        """Phases (deg) of the values, each on the branch of the linear curve's phase
        unwrapped from low frequency (-200 deg stays -200, not +160)."""
        phase = np.degrees(np.angle(values))
        if self.curve_frequencies is None:
            return phase
        curve = np.degrees(np.unwrap(np.angle(self.curve_linear)))
        near = np.interp(self.frequencies, self.curve_frequencies, curve)
        return phase + 360.0 * np.round((near - phase) / 360.0)

    @property
    def phase_deg(self) -> np.ndarray:
        """Measured phase of x/xc, deg (on the linear curve's branch)."""
        return self._branch(self.nonlinear)

    @property
    def linear_phase_deg(self) -> np.ndarray:
        """The linear model's phase of x/xc, deg (unwrapped from low frequency)."""
        return self._branch(self.linear)

    @property
    def relative_error(self) -> np.ndarray:
        """|G_nonlinear / G_linear - 1| at each frequency (gain and phase together)."""
        return np.abs(self.nonlinear / self.linear - 1.0)

    @property
    def relative_departure(self) -> float:
        """Largest :attr:`relative_error` over the frequencies measured (nan if none
        was: every run stopped early)."""
        errors = self.relative_error[np.isfinite(self.relative_error)]
        return float(errors.max()) if errors.size else math.nan

    def __repr__(self) -> str:
        return (
            f"FrequencyResponse({len(self.frequencies)} sines of {self.amplitude:g} in on "
            f"{self.axis}, machine={self.machine_name!r}, largest departure "
            f"{100 * self.relative_departure:.3g} %)"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: axis, ``amplitude_in``, design, machine, completed,
        ``relative_departure`` and per frequency ``frequencies_rad_s``,
        ``frequencies_hz``, ``gain_db``, ``phase_deg`` (measured), ``linear_gain_db``,
        ``linear_phase_deg``, ``relative_error``, ``distortion``."""

        def db(g):
            return (20 * np.log10(np.abs(g))).tolist()

        return json_ready(
            {
                "kind": "frequency",
                "axis": self.axis,
                "amplitude_in": self.amplitude,
                "design": self.design.as_dict(),
                "machine": self.machine_name,
                "completed": self.completed,
                "linear_stable": self.linear_stable,
                "relative_departure": self.relative_departure,
                "frequencies_rad_s": self.frequencies.tolist(),
                "frequencies_hz": self.frequencies_hz.tolist(),
                "gain_db": db(self.nonlinear),
                "phase_deg": self.phase_deg.tolist(),
                "linear_gain_db": db(self.linear),
                "linear_phase_deg": self.linear_phase_deg.tolist(),
                "relative_error": self.relative_error.tolist(),
                "distortion": self.distortion.tolist(),
            }
        )

    def plot(self, path: str | Path | None = None, *, ax=None, hz: bool = False):
        """Bode plot of the closed loop x/xc: the linear model's curve, the measured
        sines on the nonlinear machine as markers.

        Returns
        -------
        hydroservo.io.plots.Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.io.units import current_report_units

        fig, (mag, phase) = figure_and_axes(ax, (2, 1), (8, 6), sharex=True)
        scale = 1 / (2 * math.pi) if hz else 1.0
        artists = []
        if self.curve_frequencies is not None:
            w, g = self.curve_frequencies * scale, self.curve_linear
            artists += mag.semilogx(w, 20 * np.log10(np.abs(g)), color="C0", label="linear model")
            artists += phase.semilogx(w, np.degrees(np.unwrap(np.angle(g))), color="C0")
        w = self.frequencies * scale
        measured = self.phase_deg
        artists += mag.semilogx(
            w,
            20 * np.log10(np.abs(self.nonlinear)),
            "o",
            color="C3",
            label=f"simulated, machine {self.machine_name!r}, "
            f"sines of {current_report_units().small_text(self.amplitude, 'g')}",
        )
        artists += phase.semilogx(w, measured, "o", color="C3")
        mag.set_ylabel("gain x/xc (dB)")
        phase.set_ylabel("phase (deg)")
        phase.set_xlabel("frequency (Hz)" if hz else "frequency (rad/s)")
        mag.axhline(-3.0, color="0.6", lw=0.7, ls=":")
        mag.set_title(
            f"closed loop x/xc, {self.axis} axis: stepped sines on {self.machine_name!r} "
            f"against the linear model (largest departure {100 * self.relative_departure:.3g} %)",
            fontsize=9,
        )
        for a in (mag, phase):
            a.grid(alpha=0.3, which="both")
        mag.legend(fontsize=8)
        return finish(fig, (mag, phase), artists, path, own=ax is None)


def default_frequencies_hz(model: PaperLinearAxis | DriveLinearAxis) -> np.ndarray:
    """``SWEEP_POINTS`` frequencies, Hz, log-spaced over ``SWEEP_SPAN`` times the linear
    position loop's closed-loop bandwidth (1 to 30 Hz if it has none) of ``model``
    (:func:`linear_axis`)."""
    band = model.bandwidth_hz()
    band = band if math.isfinite(band) else 10.0
    low, high = SWEEP_SPAN
    return np.logspace(math.log10(low * band), math.log10(high * band), SWEEP_POINTS)


def sine_sweep(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    *,
    axis: str = "x",
    amplitude: float = DEFAULT_SINE_IN,
    frequencies_hz=None,
    dt: float | None = None,
) -> FrequencyResponse:
    """Measure x/xc of one axis of the nonlinear machine by stepped sines.

    At each frequency the command is ``amplitude * (1 - cos(w t))`` from t = 0, the axis
    starting at rest (the command's speed is 0 there: no step in speed, which the flow
    limit could not follow); after the linear
    :func:`settling_time` and at least ``SETTLE_PERIODS`` periods, the fundamental of
    the position is fitted over ``FIT_PERIODS`` whole periods (:func:`fourier_fit`).

    Parameters
    ----------
    design, machine, axis, dt
        As for :func:`step_response`.
    amplitude : float
        Sine amplitude, in (at most ``MAX_AMPLITUDE_IN``).
    frequencies_hz : sequence of float, optional
        Default :func:`default_frequencies_hz`.

    Returns
    -------
    FrequencyResponse
    """
    design, machine, _, model, dt = _resolve(design, machine, axis, dt)
    amplitude = _amplitude(amplitude, "sine amplitude (in)", MAX_AMPLITUDE_IN)
    if frequencies_hz is None:
        frequencies_hz = default_frequencies_hz(model)
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    nyquist = 1.0 / (2 * dt)
    if freqs.size == 0 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0):
        raise InputError("frequencies must be positive numbers (Hz)")
    if np.any(freqs > 0.05 * nyquist):
        raise InputError(
            f"frequencies must be at most {0.05 * nyquist:g} Hz (a twentieth of the "
            f"Nyquist frequency at dt = {dt:g} s), got {freqs.max():g}"
        )
    if freqs.size > MAX_FREQUENCIES:
        raise InputError(f"frequencies: at most {MAX_FREQUENCIES} (one run each), got {freqs.size}")
    settle = model.settling_time()
    omega = 2 * math.pi * freqs
    measured = np.full(freqs.size, np.nan + 0j)
    distortion = np.full(freqs.size, np.nan)
    completed = True
    runs = [_sine_run(f, settle, dt) for f in freqs]  # sized before anything is allocated
    lowest = float(freqs[np.argmin(freqs)])
    limits.check_motion_time(
        sum(t_end for _, t_end, _ in runs),
        f"the sine sweep from {lowest:g} Hz ({freqs.size} frequencies, "
        f"{SETTLE_PERIODS + FIT_PERIODS} periods or more each)",
        advice="give higher frequencies (--frequencies)",
    )
    for f, (_, t_end, h) in zip(freqs, runs):
        limits.check_samples(
            t_end / h, limits.BYTES_PER_STEP, f"a sine of {f:g} Hz", "use a larger time step (--dt)"
        )
    for k, (f, w, (start, t_end, h)) in enumerate(zip(freqs, omega, runs)):
        period = 1.0 / f
        t_rows = np.arange(0.0, t_end + 2 * h, h)
        x_rows = amplitude * (1.0 - np.cos(w * t_rows))
        x_rows[1] = 0.0  # the first interval at rest: the start is the axis at rest
        run = _simulate(design, machine, model, axis, t_rows, x_rows, t_end, dt)
        if not run.completed:
            completed = False
            continue
        window = (run.t >= start - 1e-9) & (run.t < start + FIT_PERIODS * period - 1e-9)
        phasor, rest = fourier_fit(run.t[window], run.nonlinear[window], w)
        measured[k] = phasor / (-1j * amplitude)  # the command -A cos(wt) = Im(-iA e^iwt)
        distortion[k] = rest / (abs(phasor) / math.sqrt(2)) if phasor else math.inf
    highest = min(omega.max() * 3, model.highest_frequency)
    curve = np.logspace(math.log10(omega.min() / 3), math.log10(highest), 300)
    return FrequencyResponse(
        axis,
        amplitude,
        design,
        machine.name,
        omega,
        measured,
        model.closed_loop(omega),
        distortion,
        completed,
        math.isfinite(settle),
        curve,
        model.closed_loop(curve),
    )


def _sine_run(f: float, settle: float, dt: float) -> tuple[float, float, float]:
    """A sine's run: the start of its fit and its end (s, whole periods after settling),
    and the command's row spacing (s)."""
    period = 1.0 / f
    start = (
        SETTLE_PERIODS * period
        if not math.isfinite(settle)
        else max(settle, SETTLE_PERIODS * period)
    )
    start = math.ceil(start / period) * period  # a whole number of periods
    return start, _on_grid(start + FIT_PERIODS * period, dt), min(dt, period / SAMPLES_PER_PERIOD)


def response(design, kind: str, machine="paper", **options) -> TimeResponse | FrequencyResponse:
    """One response by kind: ``"step"`` (:func:`step_response`), ``"ramp"``
    (:func:`ramp_response`) or ``"frequency"`` (:func:`sine_sweep`), options passed on."""
    functions = {"step": step_response, "ramp": ramp_response, "frequency": sine_sweep}
    if kind not in functions:
        raise InputError(f"kind must be one of {', '.join(RESPONSE_KINDS)}, got {kind!r}")
    return functions[kind](design, machine, **options)
