"""Sustained oscillation (limit cycle) detection on a simulated run.

A design can complete the contour while its axes swing in a limit cycle (typically
flow-limited: the valve saturates in alternating directions), and the index then only
says "very large". A limit cycle is told from ringing that dies out by where it is seen:

- Quiet stretches. After the end of the contour the command runs on along the last
  tangent at constant speed (or, for a command table, holds still), and at the end of
  every rapid it holds still for the settle time: nothing excites the servo there, so a
  stable design's velocity error decays and a limit cycle's does not.
- The signal is the velocity error of each axis against its own command,
  u = v - dxc/dt. A *reversal* is u crossing from above +a to below -a or back
  (a Schmitt trigger, so small wiggles do not count), with a = ``THRESHOLD_OF_FEED`` times
  the contour's fastest feed speed.

The check is cheap unless it is needed: only when the run still swings at its end (at
least ``TRIGGER_REVERSALS`` reversals, the last within two half-periods of the end) is
the run simulated on into the lead-out for ``EXTENSION_HALF_PERIODS`` half-periods
(at least ``MIN_EXTENSION`` s), and the oscillation counts as sustained if the second
half of that still holds ``CONFIRM_REVERSALS`` reversals, or the tool strays from the
command (diverges) meanwhile. At the end of a rapid's settle the run cannot be extended:
an oscillation counts as sustained there if it still reverses *during* the settle (while
the command holds still: a velocity error that only decays after the rapid's braking is
no oscillation), at the trigger's rate, and has a velocity error of at least a in the
last half of the settle time. The settle's reversals are counted short of its end, whose
velocity difference already sees the next segment's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hydroservo.io.units import current_report_units

__all__ = [
    "CONFIRM_REVERSALS",
    "EXTENSION_HALF_PERIODS",
    "MIN_EXTENSION",
    "THRESHOLD_OF_FEED",
    "TRIGGER_REVERSALS",
    "Oscillation",
    "reversals",
    "sustained_after",
    "swinging",
    "swinging_after",
    "swinging_at",
    "threshold",
    "velocity_errors",
]

THRESHOLD_OF_FEED = 0.1  # reversal threshold a, as a fraction of the fastest feed speed
TRIGGER_REVERSALS = 4  # reversals (two cycles) before a run's end is looked at closer
CONFIRM_REVERSALS = 2  # reversals (one cycle) in the last half of the extension
MIN_EXTENSION = 0.2  # s of lead-out simulated at least
EXTENSION_HALF_PERIODS = 6  # lead-out simulated: this many of the last half-periods
AXES = ("x", "y")


@dataclass(frozen=True)
class Oscillation:
    """A sustained oscillation found on a run.

    Attributes
    ----------
    axis : {"x", "y"}
    amplitude : float
        Largest velocity error |v - dxc/dt| where it was confirmed, in/s (the contour's
        length unit; :attr:`description` shows it in the report units in force).
    period : float
        Mean period over the reversals seen there, s (nan if it grew until it diverged).
    where : str
        Where it was confirmed, as words ("0.62 s after the end of the run").
    """

    axis: str
    amplitude: float
    period: float
    where: str

    @property
    def description(self) -> str:
        """What was found, as words that follow how the run ended ("in a sustained ...")."""
        if not math.isfinite(self.period):
            return (
                f"in a growing oscillation (limit cycle): the {self.axis} axis swings "
                f"until the tool is {self.where}"
            )
        return (
            f"in a sustained oscillation (limit cycle): the {self.axis}-axis velocity "
            f"still swings by {current_report_units().speed_text(self.amplitude)} "
            f"(period {self.period:.3g} s) "
            f"{self.where}"
        )

    @property
    def reason(self) -> str:
        """One line for ``Evaluation.reason`` of a run that completed the contour."""
        return f"completed {self.description}"


def threshold(contour) -> float:
    """Reversal threshold a, in/s: ``THRESHOLD_OF_FEED`` of the fastest feed speed."""
    return THRESHOLD_OF_FEED * contour.feed_in_per_s


def velocity_errors(
    t: np.ndarray, vx: np.ndarray, vy: np.ndarray, xc: np.ndarray, yc: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity error of each axis against its own command, v - dxc/dt (in/s)."""
    if t.size < 2:
        return np.zeros_like(vx), np.zeros_like(vy)
    return vx - np.gradient(xc, t), vy - np.gradient(yc, t)


def reversals(t: np.ndarray, u: np.ndarray, a: float) -> np.ndarray:
    """Times at which u reverses: it reaches -a after last reaching +a, or the other way."""
    state = np.where(u >= a, 1, np.where(u <= -a, -1, 0))
    k = np.flatnonzero(state)
    if k.size < 2:
        return np.empty(0)
    s = state[k]
    return t[k[1:][s[1:] != s[:-1]]]


@njit(cache=True)
def _last_reversals(t, v, c, a, t_end):
    """Number of reversals of u = v - dc/dt up to t_end and the times of the last two
    (the derivative as ``np.gradient`` takes it on the uniform grid)."""
    n = t.shape[0]
    count, t_last, t_prev = 0, math.nan, math.nan
    state = 0
    for k in range(n):
        if t[k] > t_end:
            break
        if n < 2:
            u = 0.0
        elif k == 0:
            u = v[0] - (c[1] - c[0]) / (t[1] - t[0])
        elif k == n - 1:
            u = v[k] - (c[k] - c[k - 1]) / (t[k] - t[k - 1])
        else:
            u = v[k] - (c[k + 1] - c[k - 1]) / (t[k + 1] - t[k - 1])
        side = 1 if u >= a else (-1 if u <= -a else 0)
        if side != 0 and side != state:
            if state != 0:
                count += 1
                t_prev, t_last = t_last, t[k]
            state = side
    return count, t_last, t_prev


def swinging(
    t: np.ndarray, v: np.ndarray, c: np.ndarray, a: float, t_end: float, since: float = -math.inf
) -> float | None:
    """The last half-period (s) if the velocity error of one axis (tool speed ``v``,
    command position ``c``) still reverses at t_end (see :func:`swinging_at`), else None.
    ``since``: the last reversal must be at or after this time, s (a settle's start).
    Compiled: it runs on every evaluation."""
    return swinging_after(*_last_reversals(t, v, c, a, t_end), t_end, since)


def swinging_after(
    count: int, t_last: float, t_prev: float, t_end: float, since: float = -math.inf
) -> float | None:
    """The last half-period (s) of ``count`` reversals whose last two were at ``t_prev``
    and ``t_last`` if they still go on at ``t_end`` (at least ``TRIGGER_REVERSALS``, the
    last within two half-periods of t_end and at or after ``since``), else None."""
    if count < TRIGGER_REVERSALS or t_last < since:
        return None
    half = t_last - t_prev
    return half if t_end - t_last <= 2.0 * half else None


def swinging_at(times: np.ndarray, t_end: float) -> float | None:
    """The last half-period if the reversals ``times`` (all <= t_end) still go on at
    t_end: at least ``TRIGGER_REVERSALS`` of them, the last within two half-periods."""
    if times.size < TRIGGER_REVERSALS:
        return None
    half = float(times[-1] - times[-2])
    return half if t_end - times[-1] <= 2.0 * half else None


def sustained_after(
    t: np.ndarray, u: np.ndarray, a: float, t_from: float, t_to: float
) -> tuple[float, float] | None:
    """Amplitude (in/s) and mean period (s) if u holds ``CONFIRM_REVERSALS`` reversals
    in [t_from, t_to]; None if it has settled there."""
    inside = (t >= t_from) & (t <= t_to)
    times = reversals(t[inside], u[inside], a)
    if times.size < CONFIRM_REVERSALS:
        return None
    return float(np.abs(u[inside]).max()), float(2.0 * np.mean(np.diff(times)))
