"""The state a measured experiment starts in, taken from its first samples.

A simulation of a measured experiment has to start where the machine was: a start on
the other side of the backlash offsets the simulated slide by the lost motion for the
whole run, which no fitted value can make up. Per axis:

- **moving**: an axis whose command moves at its first interval (faster than
  ``REST_FRACTION`` of its top speed) starts in the steady state of following that
  velocity (docs/model.md section 1): the backlash taken up in the direction of motion.
  So does an axis whose command only creeps but whose lag, to that side, needs more
  pressure than friction holds at rest: it is sliding (a circle or chirp sampled from
  its start).
- **at rest**: otherwise the load is stuck at its measured position (the first
  samples' lag behind the command, not the command itself), and the motor is somewhere
  in the backlash. At rest the servo's flow ``KQ K4 K3 K1 lag`` either leaks through
  ``Lm`` with the motor pressing on the load through the backlash (a settled rest,
  possible while that pressure is at most what friction holds, ``TF / dm``), or it
  turns the motor through the backlash towards the side of the lag (at the speed the
  tachometer loop sets), to press there later. Where the motor is in the backlash
  (``gap``, -1 .. +1 of ``thetaD``: taken up on the - side, centred, on the + side) the
  first samples do not show: the first motion does (the slide follows at once when the
  backlash was taken up that way, only after the lost motion when it was not), so it is
  the position whose simulation fits that axis's signals best
  (:meth:`Fit.choose_start_gaps`). A lag within its noise is none.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hydroservo.model import kernel
from hydroservo.motion.command import CommandTable
from hydroservo.studies.identify.measurement import Measurement

__all__ = [
    "AxisStart",
    "measured_starts",
    "rest_state",
    "rest_pressure",
    "start_velocity",
    "GAP_GRID",
    "GAP_SIDES",
    "PRESSING",
    "REST_FRACTION",
]

# An axis whose first interval moves at less than this fraction of its top command speed
# starts at rest.
REST_FRACTION = 0.01
GAP_SIDES = (-1.0, 0.0, 1.0)  # the motor's places in the backlash tried on a starting machine
GAP_GRID = (-1.0, -0.5, 0.0, 0.5, 1.0)  # ... and first tried on a fitted one
PRESSING = 2.0  # ``gap`` of a settled rest: the motor pressing on the side of the lag
SIGNIFICANT_LAG = 3.0  # noise levels of the mean lag of the first samples
FIRST_SAMPLES = 10  # at most this many samples make the starting lag


@dataclass(frozen=True)
class AxisStart:
    """How one axis starts.

    Attributes
    ----------
    axis : str
        "x" or "y".
    velocity : float
        The steady-state velocity it starts following, in/s (0: at rest).
    lag : float
        At rest: command minus measured position at the start, in (the mean of the
        first samples while the command has not moved off by more than their noise;
        0 if that is within its noise).
    lag_noise : float
        The noise of that mean, in.
    creep : float
        At rest: the command's own first-interval velocity, in/s (below
        ``REST_FRACTION`` of its top speed).
    gap : float
        At rest: where the motor is in the backlash, -1 .. +1 of ``thetaD``, turning at
        the speed the lag sets; or ``PRESSING``, a settled rest (chosen by
        :meth:`Fit.choose_start_gaps`; 0, centred, until then).
    how : str
        How the start was found, for the report.
    """

    axis: str
    velocity: float
    lag: float = 0.0
    lag_noise: float = 0.0
    creep: float = 0.0
    gap: float = 0.0
    how: str = ""

    @property
    def at_rest(self) -> bool:
        """Whether the command starts it at rest (it may still be sliding: :meth:`sliding`)."""
        return self.velocity == 0.0

    def with_gap(self, gap: float, how: str) -> AxisStart:
        """The same start with the motor's place in the backlash chosen (or
        ``PRESSING``)."""
        return replace(self, gap=gap if gap == PRESSING else float(np.clip(gap, -1, 1)), how=how)

    def sliding(self, p: np.ndarray) -> bool:
        """Whether this axis, set at rest by its command, slides at ``creep`` instead: its
        lag is to the side the command creeps and needs more pressure than friction can
        stick against (``TF / dm``)."""
        if not self.at_rest or self.creep == 0.0 or np.sign(self.lag) != np.sign(self.creep):
            return False
        return abs(rest_pressure(p, self.lag)) > p[kernel.TF] / p[kernel.DM]

    def pressing(self, p: np.ndarray) -> bool:
        """Whether the start is a settled rest: ``gap`` is ``PRESSING`` (the motor pressing
        on the side of the lag) and friction holds that pressure."""
        return (
            self.gap == PRESSING
            and self.lag != 0.0
            and abs(rest_pressure(p, self.lag)) <= p[kernel.TF] / p[kernel.DM]
        )

    def to_dict(self) -> dict:
        """JSON-ready: ``velocity_in_per_s``, ``lag_in``, ``gap`` (of ``thetaD``), ``how``."""
        return {
            "velocity_in_per_s": self.velocity,
            "lag_in": self.lag,
            "gap": None if not self.at_rest else "pressing" if self.gap == PRESSING else self.gap,
            "how": self.how,
        }


def start_velocity(command: CommandTable) -> tuple[float, float]:
    """The command's first interval's velocity per axis, 0 for an axis moving at less
    than ``REST_FRACTION`` of its top speed (a sampled circle starts one axis at its
    reversal: its first interval's tiny speed is not a steady slide)."""
    first, top = command.start_velocity(), command.max_axis_speed()
    return tuple(0.0 if abs(v) <= REST_FRACTION * t else float(v) for v, t in zip(first, top))


def measured_starts(
    measurement: Measurement, command: CommandTable, noise: dict[str, np.ndarray] | None = None
) -> tuple[AxisStart, AxisStart]:
    """Each axis's start, from the measurement's first samples.

    Parameters
    ----------
    measurement : Measurement
    command : CommandTable
        Its command (the rows that have one).
    noise : dict, optional
        Each signal's per-sample noise level (``Measurement.noise_per_sample``).

    Returns
    -------
    (AxisStart, AxisStart)
        x and y.
    """
    noise = measurement.noise_per_sample() if noise is None else noise
    velocity = start_velocity(command)
    creep = command.start_velocity()
    out = []
    for a, name in enumerate(("x", "y")):
        commanded = measurement.xc if name == "x" else measurement.yc
        lag = commanded - measurement.signals[name]
        sigma = noise[name]
        if velocity[a] != 0.0 and _slide_follows(measurement, name, velocity[a], sigma):
            out.append(AxisStart(name, velocity[a], how="moving (steady state)"))
            continue
        ok = np.flatnonzero(np.isfinite(lag))[:FIRST_SAMPLES]
        mean_lag, lag_noise = 0.0, np.inf
        if ok.size:
            still = np.abs(commanded[ok] - commanded[ok[0]]) <= sigma[ok]
            first = (
                ok[: int(np.argmin(still)) if not still.all() else ok.size] if still[0] else ok[:1]
            )
            mean_lag = float(np.mean(lag[first]))
            lag_noise = float(np.sqrt(np.mean(sigma[first] ** 2) / first.size))
        if not abs(mean_lag) > SIGNIFICANT_LAG * lag_noise:
            mean_lag = 0.0
        out.append(
            AxisStart(
                name,
                0.0,
                mean_lag,
                lag_noise,
                # a command that sets off at speed while the slide stays: no creep
                float(creep[a]) if velocity[a] == 0.0 else 0.0,
                how="at rest (the motor's place in the backlash not chosen yet)",
            )
        )
    return out[0], out[1]


def _slide_follows(measurement: Measurement, name: str, velocity: float, sigma) -> bool:
    """Whether the measured slide moves at its command's first velocity over the first
    samples (a steady start), not at rest while its command sets off. Undecided (too
    few samples, or a slope less certain than a quarter of the velocity): it follows."""
    x = measurement.signals[name]
    ok = np.flatnonzero(np.isfinite(x))[:FIRST_SAMPLES]
    if ok.size < 3:
        return True
    t = measurement.t[ok]
    spread = float(np.sum((t - t.mean()) ** 2))
    slope = float(np.polyfit(t, x[ok], 1)[0])
    uncertain = float(np.sqrt(np.mean(sigma[ok] ** 2) / spread)) if spread > 0 else np.inf
    if uncertain > 0.25 * abs(velocity):
        return True
    return abs(slope) >= 0.5 * abs(velocity)


def rest_pressure(p: np.ndarray, lag: float) -> float:
    """The pressure (psi) an axis at rest holds with a lag (in) and the motor pressing:
    the servo's flow ``KQ K4 K3 K1 lag`` (within the flow limit) leaking through ``Lm``;
    without leakage any flow drives it to the supply pressure."""
    valve = p[kernel.K4] * p[kernel.K3] * p[kernel.K1] * lag
    flow = p[kernel.KQ] * min(max(valve, -p[kernel.SQ]), p[kernel.SQ])
    if p[kernel.LM] > 0:
        return float(np.clip(flow / p[kernel.LM], -p[kernel.SH], p[kernel.SH]))
    return float(np.sign(flow) * p[kernel.SH])


def rest_state(p: np.ndarray, start: AxisStart, command_position: float):
    """The state of one axis with its load stuck (module description): pressing if the
    rest is settled, else the motor at ``gap`` in the backlash, turning at the speed the
    lag sets.

    Parameters
    ----------
    p : ndarray
        The axis's kernel parameter row (``kernel.parameter_rows``).
    start : AxisStart
        At rest.
    command_position : float
        The command at the start, in.

    Returns
    -------
    y : ndarray, shape (kernel.NSTATE,)
    mode : int
        0 (stuck).
    """
    lag = start.lag
    y = np.zeros(kernel.NSTATE)
    y[kernel.EF] = lag
    y[kernel.THL] = (command_position - lag) / p[kernel.KG]
    if start.pressing(p):
        pressure = rest_pressure(p, lag)
        ve = p[kernel.K1] * lag
        side = np.sign(lag)
        twist = p[kernel.DM] * pressure / p[kernel.KS]
        y[kernel.THM] = y[kernel.THL] + side * p[kernel.THETAD] + twist
    else:
        # the flow turns the free motor against its and the gearbox's viscous torque:
        # KQ K4 K3 (K1 lag - K5 wM) = dm wM + Lm P,  dm P = (alpha + alphaB) wM
        gain = p[kernel.KQ] * p[kernel.K4] * p[kernel.K3]
        drag = (p[kernel.ALPHA] + p[kernel.ALPHAB]) / p[kernel.DM]
        speed = (
            gain * p[kernel.K1] * lag / (p[kernel.DM] + p[kernel.LM] * drag + gain * p[kernel.K5])
        )
        ve = p[kernel.K1] * lag - p[kernel.K5] * speed
        pressure = drag * speed
        y[kernel.WM] = speed
        gap = float(np.sign(lag)) if start.gap == PRESSING else start.gap  # friction lets go
        y[kernel.THM] = y[kernel.THL] + gap * p[kernel.THETAD]
    y[kernel.Z] = ve
    y[kernel.IV] = p[kernel.K3] * ve
    y[kernel.P] = pressure
    return y, 0
