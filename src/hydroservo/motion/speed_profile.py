"""A jerk-limited speed profile along a path given by arc length (issue 25, a prototype).

The path is given as arc length s (in) with a speed limit at each point (in/s): the feed,
the centripetal limit sqrt(a_n R) and the per-axis velocities projected on the tangent
(:func:`speed_limits` builds it). :func:`speed_profile` computes the fastest rest-to-rest
speed profile v(s) within that limit and a path acceleration (in/s²) and jerk (in/s³):

1. The limit is cut into pieces of constant speed (consecutive points of one limit merged;
   a piece between two points takes the smaller of their limits).
2. A forward and a backward pass set the speed at each piece boundary: the largest the
   neighbours can reach or leave with a jerk-limited change of speed that starts and ends
   at zero acceleration (:func:`change_distance`).
3. Within each piece the speed rises from its entry speed to a peak (the piece's limit or
   the largest the piece's length allows), cruises and falls to its exit speed: ruckig's
   seven-phase profile between two speeds at rest acceleration.

On one straight move this is ruckig's time-optimal motion itself. Between pieces it holds
the acceleration to zero at each boundary, which costs time where pieces are shorter than
their speed ramps (a continuously varying limit, cut into many pieces): see
docs/design/planner-25.md. Not wired into the planner yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError

__all__ = ["SpeedProfile", "change_distance", "speed_limits", "speed_profile"]

# Bisection steps of the speed solves (2^-60 of the speed range: below float rounding).
_BISECTIONS = 60


def _change_phases(v0: float, v1: float, a: float, j: float) -> list[tuple[float, float]]:
    """The jerk phases (duration s, jerk in/s³) of the fastest change of speed from v0 to
    v1 (in/s) that starts and ends at zero acceleration, within a (in/s²) and j (in/s³)."""
    dv = abs(v1 - v0)
    if dv == 0.0:
        return []
    sign = 1.0 if v1 > v0 else -1.0
    if dv >= a * a / j:  # the acceleration limit is reached: jerk up, hold a, jerk down
        ramp = a / j
        return [(ramp, sign * j), (dv / a - ramp, 0.0), (ramp, -sign * j)]
    ramp = math.sqrt(dv / j)
    return [(ramp, sign * j), (ramp, -sign * j)]


def change_distance(v0: float, v1: float, a: float, j: float) -> float:
    """The distance (in) of the fastest jerk-limited change of speed from v0 to v1 (in/s)
    at zero acceleration at both ends, within a (in/s²) and j (in/s³).

    The profile is point-symmetric about its middle, so its mean speed is (v0 + v1) / 2.
    """
    duration = sum(d for d, _ in _change_phases(v0, v1, a, j))
    return 0.5 * (v0 + v1) * duration


def _largest_speed(fits, low: float, high: float) -> float:
    """The largest speed in [low, high] (in/s) for which ``fits`` holds (monotone: true
    at ``low``)."""
    if fits(high):
        return high
    for _ in range(_BISECTIONS):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if fits(mid) else (low, mid)
    return low


@dataclass(frozen=True)
class SpeedProfile:
    """A jerk-limited speed profile along a path, as jerk phases.

    Attributes
    ----------
    durations : numpy.ndarray
        Each phase's duration, s.
    jerks : numpy.ndarray
        Each phase's constant path jerk, in/s³.
    piece_starts : numpy.ndarray
        Arc length at each piece's start and the path's end, in.
    piece_limits : numpy.ndarray
        Each piece's speed limit, in/s.
    boundary_speeds : numpy.ndarray
        Speed at each piece boundary (first: the start, last: the end), in/s.
    """

    durations: np.ndarray
    jerks: np.ndarray
    piece_starts: np.ndarray
    piece_limits: np.ndarray
    boundary_speeds: np.ndarray

    @property
    def duration(self) -> float:
        """The profile's time, s."""
        return float(np.sum(self.durations))

    def _phase_starts(self) -> tuple[np.ndarray, ...]:
        """Time (s), arc length (in), speed (in/s), acceleration (in/s²) at each phase's
        start, exactly (each phase a cubic in time)."""
        n = self.durations.size
        t, s, v, a = (np.zeros(n + 1) for _ in range(4))
        for k, (d, j) in enumerate(zip(self.durations, self.jerks)):
            t[k + 1] = t[k] + d
            s[k + 1] = s[k] + v[k] * d + a[k] * d**2 / 2 + j * d**3 / 6
            v[k + 1] = v[k] + a[k] * d + j * d**2 / 2
            a[k + 1] = a[k] + j * d
        return t, s, v, a

    def sample(self, spacing: float) -> tuple[np.ndarray, ...]:
        """The profile on a uniform clock.

        Parameters
        ----------
        spacing : float
            Time step, s.

        Returns
        -------
        t, s, v, a : numpy.ndarray
            Time (s), arc length (in), speed (in/s) and acceleration (in/s²); the last
            sample at or just past the end (held there).
        """
        t0, s0, v0, a0 = self._phase_starts()
        t = np.arange(math.ceil(self.duration / spacing) + 1) * spacing
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, max(self.durations.size - 1, 0))
        if self.durations.size == 0:
            return t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
        tau = np.minimum(t - t0[k], self.durations[k])
        j = self.jerks[k]
        s = s0[k] + v0[k] * tau + a0[k] * tau**2 / 2 + j * tau**3 / 6
        v = v0[k] + a0[k] * tau + j * tau**2 / 2
        a = np.where(t <= t0[-1], a0[k] + j * tau, 0.0)
        return t, s, v, a


def _pieces(s: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The path cut into pieces of constant speed limit: their starts (and the end), in,
    and their limits, in/s."""
    step = np.minimum(limit[1:], limit[:-1])
    change = np.flatnonzero(step[1:] != step[:-1]) + 1
    first = np.concatenate([[0], change])
    return np.concatenate([s[first], [s[-1]]]), step[first]


def _reach(v_from: float, length: float, cap: float, a: float, j: float) -> float:
    """The largest speed up to ``cap`` (in/s) that a change from ``v_from`` (in/s) reaches
    within ``length`` (in); a change's distance is the same both ways."""
    return _largest_speed(
        lambda v: change_distance(v_from, v, a, j) <= length, min(v_from, cap), cap
    )


def _ramps(v0: float, peak: float, v1: float, a: float, j: float) -> float:
    """The distance (in) of the changes from v0 up to ``peak`` and down to v1 (in/s)."""
    return change_distance(v0, peak, a, j) + change_distance(peak, v1, a, j)


def _boundary_speeds(lengths, limits, a, j, v_start, v_end) -> np.ndarray:
    """The speed at each piece boundary: no more than either neighbour's limit and what a
    jerk-limited change (zero acceleration at both ends) reaches over each piece, forward
    and backward."""
    b = np.concatenate([[v_start], np.minimum(limits[1:], limits[:-1]), [v_end]])
    for k in range(lengths.size):  # forward: what the piece before reaches
        b[k + 1] = _reach(b[k], lengths[k], b[k + 1], a, j)
    for k in range(lengths.size - 1, -1, -1):  # backward: what the piece after leaves
        b[k] = _reach(b[k + 1], lengths[k], b[k], a, j)
    return b


def speed_profile(
    s, limit, acceleration: float, jerk: float, v_start: float = 0.0, v_end: float = 0.0
) -> SpeedProfile:
    """The fastest jerk-limited speed profile along a path within a speed limit per point.

    Parameters
    ----------
    s : array_like
        Arc length of the path's points, in, increasing.
    limit : array_like
        Speed limit at each point, in/s (positive).
    acceleration : float
        Largest path acceleration, in/s².
    jerk : float
        Largest path jerk, in/s³.
    v_start, v_end : float
        Speed at the start and the end, in/s (at zero acceleration).

    Returns
    -------
    SpeedProfile
        Its jerk phases, pieces and boundary speeds.

    Raises
    ------
    InputError
        The points do not increase, a limit is not positive, or the acceleration or jerk
        is not a positive number.
    """
    s, limit = np.asarray(s, dtype=float), np.asarray(limit, dtype=float)
    if s.ndim != 1 or s.size < 2 or s.shape != limit.shape or np.any(np.diff(s) <= 0):
        raise InputError("speed profile: s must increase over two or more points, one limit each")
    if not np.all(limit > 0) or not (acceleration > 0 and jerk > 0):
        raise InputError("speed profile: limits, acceleration and jerk must be positive")
    starts, limits = _pieces(s, limit)
    lengths = np.diff(starts)
    a, j = float(acceleration), float(jerk)
    b = _boundary_speeds(lengths, limits, a, j, min(v_start, limits[0]), min(v_end, limits[-1]))
    phases: list[tuple[float, float]] = []
    for k, length in enumerate(lengths):
        v0, v1 = b[k], b[k + 1]

        peak = _largest_speed(
            lambda p, v0=v0, v1=v1, length=length: _ramps(v0, p, v1, a, j) <= length,
            max(v0, v1),
            limits[k],
        )
        phases += _change_phases(v0, peak, a, j)
        cruise = length - _ramps(v0, peak, v1, a, j)
        if peak > 0 and cruise > 0:
            phases.append((cruise / peak, 0.0))
        phases += _change_phases(peak, v1, a, j)
    durations = np.array([d for d, _ in phases if d > 0])
    jerks = np.array([jj for d, jj in phases if d > 0])
    return SpeedProfile(durations, jerks, starts, limits, b)


def speed_limits(
    tangent, curvature, feed, velocity=(math.inf, math.inf), acceleration=(math.inf, math.inf)
) -> tuple[np.ndarray, np.ndarray]:
    """The speed limit at each point of a path and which limit binds there.

    Parameters
    ----------
    tangent : array_like, shape (n, 2)
        Unit tangent at each point.
    curvature : array_like, shape (n,)
        Curvature at each point, 1/in (0: straight).
    feed : float or array_like
        The programmed feed at each point, in/s.
    velocity : (float, float)
        Largest axis velocity, in/s.
    acceleration : (float, float)
        Largest axis acceleration, in/s²: the smaller holds the centripetal
        acceleration kappa v².

    Returns
    -------
    limit : numpy.ndarray
        The smallest of the limits at each point, in/s.
    binding : numpy.ndarray of int
        Which binds: 0 the feed, 1 an axis velocity, 2 the centripetal acceleration.
    """
    u = np.abs(np.asarray(tangent, dtype=float))
    kappa = np.abs(np.asarray(curvature, dtype=float))
    with np.errstate(divide="ignore"):
        axis = np.min(np.where(u > 0, np.asarray(velocity, dtype=float) / u, np.inf), axis=1)
        centripetal = np.where(kappa > 0, np.sqrt(min(acceleration) / kappa), np.inf)
    candidates = np.vstack(
        [np.broadcast_to(np.asarray(feed, dtype=float), kappa.shape), axis, centripetal]
    )
    return candidates.min(axis=0), candidates.argmin(axis=0)
