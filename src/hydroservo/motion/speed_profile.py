"""The fastest jerk-limited speed profile along a path cut into pieces (issue 25).

The path is a chain of pieces, each with its length (in), its speed limit (in/s), and the
path acceleration (in/s²) and jerk (in/s³) it allows (the planner derives them from the
per-axis limits on the piece: :mod:`hydroservo.motion.path_limits`). The profile:

1. A forward and a backward pass set the speed at each boundary between pieces: no more
   than the limits on either side, and what the neighbouring piece can reach or leave with
   the fastest jerk-limited change of speed that starts and ends at zero acceleration
   (:func:`change_distance`). A boundary may also be held at rest (an exact stop, a dwell,
   a rapid's end).
2. Within each piece the speed rises from its entry speed to a peak (the piece's limit,
   or the most its length allows), cruises, and falls to its exit speed: the seven-phase
   profile of ruckig's time-optimal motion between two speeds at zero acceleration.
3. Where the profile only passes a boundary (it touches neither side's limit there), the
   pieces between two touching boundaries are also planned as one, within the smallest
   of their limits; the faster of the two is kept. A boundary where the profile touches
   a limit is at zero acceleration in the time-optimal profile too (the speed has a
   minimum or a plateau there), so there is nothing to gain.

On a straight move from rest to rest this is ruckig's time-optimal motion itself. The
profile is exact: a chain of phases of constant jerk, sampled in closed form
(:meth:`SpeedProfile.sample`), so a table written from it keeps the limits up to rounding.
An infinite jerk gives the acceleration-limited (TOPP-RA's) profile of the same pieces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hydroservo.errors import InputError

__all__ = [
    "BINDING_NAMES",
    "SpeedProfile",
    "change_distance",
    "change_time",
    "reach_from_rest",
    "speed_profile",
]

# Bisection steps of the speed solves (2^-64 of the speed range: below float rounding).
_BISECTIONS = 64
# Most phases a piece takes: up (3), cruise, down (3), and a hold at its end.
_PHASES_PER_PIECE = 8
# A boundary's speed within this share of a neighbour's limit touches it.
_TOUCH = 1e-9
# What limits the speed, by code (``SpeedProfile.binding``; the piece's own limit, or the
# path's acceleration or jerk while the speed changes, or a stop).
BINDING_NAMES = (
    "feed",
    "axis velocity",
    "centripetal acceleration",
    "curvature rate (jerk)",
    "rapid",
    "acceleration",
    "jerk",
    "stop",
)
_ACCELERATION, _JERK, _STOP = 5, 6, 7


@njit(cache=True)
def _change_time(dv, a, j):
    """Time (s) of the fastest change of speed by dv (in/s) from zero to zero acceleration
    within a (in/s²) and j (in/s³; inf: no jerk limit)."""
    if dv <= 0.0:
        return 0.0
    if a <= 0.0:
        return np.inf
    if dv >= a * a / j:
        return dv / a + a / j
    return 2.0 * math.sqrt(dv / j)


@njit(cache=True)
def _distance(v0, v1, a, j):
    """Distance (in) of that change from v0 to v1 (in/s): its mean speed is (v0 + v1)/2."""
    if v0 == v1:
        return 0.0
    return 0.5 * (v0 + v1) * _change_time(abs(v1 - v0), a, j)


@njit(cache=True)
def _largest(v0, v1, length, cap, a, j, back):
    """The largest speed p up to ``cap`` (in/s) for which the change from v0 to p, and
    (``back``) on from p to v1, fit within ``length`` (in); at least v0 (and v1)."""
    low = max(v0, v1) if back else v0
    if cap <= low:
        return cap if not back else low
    high = cap
    for k in range(_BISECTIONS + 1):
        mid = cap if k == 0 else 0.5 * (low + high)
        used = _distance(v0, mid, a, j) + (_distance(mid, v1, a, j) if back else 0.0)
        if used <= length:
            if k == 0:
                return cap
            low = mid
        else:
            high = mid
    return low


@njit(cache=True)
def _reach(v_from, length, cap, a, j):
    """The largest speed up to ``cap`` (in/s) that a change from ``v_from`` reaches within
    ``length`` (in); a cap below ``v_from`` is returned as it is (the change's distance is
    the same both ways: the other pass checks it)."""
    return _largest(v_from, 0.0, length, cap, a, j, False)


@njit(cache=True)
def _peak(v0, v1, length, cap, a, j):
    """The highest speed (in/s, up to ``cap``) a piece of ``length`` (in) reaches between
    entry v0 and exit v1."""
    return _largest(v0, v1, length, cap, a, j, True)


@njit(cache=True)
def _piece_time(v0, v1, length, cap, a, j):
    """Time (s) a piece takes from entry v0 to exit v1 (in/s); inf if it cannot."""
    if _distance(v0, v1, a, j) > length * (1.0 + 1e-12) + 1e-15:
        return np.inf
    peak = _peak(v0, v1, length, cap, a, j)
    cruise = length - _distance(v0, peak, a, j) - _distance(peak, v1, a, j)
    time = _change_time(abs(peak - v0), a, j) + _change_time(abs(peak - v1), a, j)
    if cruise > 0.0:
        if peak <= 0.0:
            return np.inf
        time += cruise / peak
    return time


@njit(cache=True)
def _boundary_speeds(lengths, caps, accels, jerks, rest):
    """The speed at each boundary (n + 1): within both neighbours' limits, zero where
    ``rest``, and what a change over each piece reaches, forward and backward."""
    n = lengths.size
    b = np.empty(n + 1)
    b[0] = 0.0
    b[n] = 0.0
    for k in range(1, n):
        b[k] = 0.0 if rest[k] else min(caps[k - 1], caps[k])
    for k in range(n):
        b[k + 1] = _reach(b[k], lengths[k], b[k + 1], accels[k], jerks[k])
    for k in range(n - 1, -1, -1):
        b[k] = _reach(b[k + 1], lengths[k], b[k], accels[k], jerks[k])
    return b


@njit(cache=True)
def _spans(b, lengths, caps, accels, jerks, rest):
    """Which boundaries the profile touches, and per piece the span it is planned in:
    ``start[k]``, the first piece of its span, with the span's length, limit, acceleration
    and jerk where planning the span as one piece is faster."""
    n = lengths.size
    touch = np.zeros(n + 1, dtype=np.bool_)
    touch[0] = True
    touch[n] = True
    for k in range(1, n):
        limit = min(caps[k - 1], caps[k])
        touch[k] = rest[k] or b[k] >= (1.0 - _TOUCH) * limit or b[k] <= 0.0
    first = np.arange(n)
    low = np.arange(n)  # per piece: the piece whose limit its span cruises at
    span_len = lengths.copy()
    span_cap = caps.copy()
    span_acc = accels.copy()
    span_jerk = jerks.copy()
    p = 0
    for q in range(1, n + 1):
        if not touch[q]:
            continue
        if q - p >= 2:
            length = 0.0
            cap, acc, jerk, apart, lowest = np.inf, np.inf, np.inf, 0.0, p
            for k in range(p, q):
                length += lengths[k]
                if caps[k] < cap:
                    cap, lowest = caps[k], k
                acc = min(acc, accels[k])
                jerk = min(jerk, jerks[k])
                apart += _piece_time(b[k], b[k + 1], lengths[k], caps[k], accels[k], jerks[k])
            if cap >= max(b[p], b[q]):
                together = _piece_time(b[p], b[q], length, cap, acc, jerk)
                if together < apart:
                    for k in range(p, q):
                        first[k] = p
                        low[k] = lowest
                        span_len[k] = length
                        span_cap[k] = cap
                        span_acc[k] = acc
                        span_jerk[k] = jerk
        p = q
    return touch, first, low, span_len, span_cap, span_acc, span_jerk


@njit(cache=True)
def _add_change(out_d, out_j, out_a, m, v0, v1, a, j):
    """Append the phases of the change from v0 to v1 (duration s, jerk in/s³, acceleration
    at its start in/s²); returns the new count."""
    dv = abs(v1 - v0)
    if dv <= 0.0:
        return m
    sign = 1.0 if v1 > v0 else -1.0
    if dv >= a * a / j:  # the acceleration limit is reached: jerk up, hold a, jerk down
        ramp = a / j
        if ramp > 0.0:
            out_d[m], out_j[m], out_a[m] = ramp, sign * j, 0.0
            m += 1
        out_d[m], out_j[m], out_a[m] = dv / a - ramp, 0.0, sign * a
        m += 1
        if ramp > 0.0:
            out_d[m], out_j[m], out_a[m] = ramp, -sign * j, sign * a
            m += 1
        return m
    ramp = math.sqrt(dv / j)
    out_d[m], out_j[m], out_a[m] = ramp, sign * j, 0.0
    out_d[m + 1], out_j[m + 1], out_a[m + 1] = ramp, -sign * j, sign * j * ramp
    return m + 2


@njit(cache=True)
def _phases(b, first, low, span_len, span_cap, span_acc, span_jerk, holds, rest):
    """The profile's phases: duration (s), jerk (in/s³), acceleration at the start (in/s²),
    the piece each belongs to and whether it cruises (-1: a change, 1: a cruise, 2: a
    hold)."""
    n = first.size
    size = _PHASES_PER_PIECE * n + 1
    out_d, out_j, out_a = np.zeros(size), np.zeros(size), np.zeros(size)
    piece = np.zeros(size, dtype=np.int64)
    kind = np.zeros(size, dtype=np.int64)
    m = 0
    if holds[0] > 0.0:
        out_d[m], kind[m] = holds[0], 2
        m += 1
    k = 0
    while k < n:
        p = first[k]
        q = p + 1
        while q < n and first[q] == p:
            q += 1
        v0, v1 = b[p], b[q]
        length, cap, a, j = span_len[p], span_cap[p], span_acc[p], span_jerk[p]
        peak = _peak(v0, v1, length, cap, a, j)
        start = m
        m = _add_change(out_d, out_j, out_a, m, v0, peak, a, j)
        for i in range(start, m):
            piece[i], kind[i] = p, -1
        cruise = length - _distance(v0, peak, a, j) - _distance(peak, v1, a, j)
        if cruise > 0.0 and peak > 0.0:
            out_d[m], out_j[m], out_a[m], kind[m] = cruise / peak, 0.0, 0.0, 1
            piece[m] = low[p]  # the piece whose limit it cruises at
            m += 1
        start = m
        m = _add_change(out_d, out_j, out_a, m, peak, v1, a, j)
        for i in range(start, m):
            piece[i], kind[i] = q - 1, -1
        if holds[q] > 0.0 or (rest[q] and q < n):
            out_d[m], out_j[m], out_a[m], piece[m], kind[m] = holds[q], 0.0, 0.0, q - 1, 2
            m += 1
        k = q
    return out_d[:m], out_j[:m], out_a[:m], piece[:m], kind[:m]


def _align_stops(durations: np.ndarray, kind: np.ndarray, grid: float) -> None:
    """Lengthen each hold (``kind`` 2) in place so that it ends on a multiple of ``grid``."""
    ends = np.cumsum(durations)
    shift = 0.0
    for k in np.flatnonzero(kind == 2):
        end = ends[k] + shift
        aligned = math.ceil(end / grid - 1e-9) * grid
        durations[k] += aligned - end
        shift += aligned - end


def change_time(dv: float, acceleration: float, jerk: float) -> float:
    """The time of the fastest jerk-limited change of speed by dv.

    Parameters
    ----------
    dv : float
        The change of speed, in/s.
    acceleration : float
        Largest path acceleration, in/s².
    jerk : float
        Largest path jerk, in/s³ (inf: no jerk limit).

    Returns
    -------
    float
        The time, s, of the change that starts and ends at zero acceleration.
    """
    return float(_change_time(abs(float(dv)), float(acceleration), float(jerk)))


def reach_from_rest(length: float, cap: float, acceleration: float, jerk: float) -> float:
    """The largest speed (in/s, up to ``cap``) a change from rest reaches within ``length``
    (in), within ``acceleration`` (in/s²) and ``jerk`` (in/s³)."""
    return float(_reach(0.0, float(length), float(cap), float(acceleration), float(jerk)))


def change_distance(v0: float, v1: float, acceleration: float, jerk: float) -> float:
    """The distance of the fastest jerk-limited change of speed from v0 to v1.

    Parameters
    ----------
    v0, v1 : float
        Speeds, in/s.
    acceleration : float
        Largest path acceleration, in/s².
    jerk : float
        Largest path jerk, in/s³ (inf: no jerk limit).

    Returns
    -------
    float
        The distance, in, of the change that starts and ends at zero acceleration (it is
        point-symmetric about its middle, so its mean speed is (v0 + v1) / 2).
    """
    return float(_distance(float(v0), float(v1), float(acceleration), float(jerk)))


@dataclass(frozen=True)
class SpeedProfile:
    """A jerk-limited speed profile along a path of pieces, as phases of constant jerk.

    Attributes
    ----------
    durations : numpy.ndarray
        Each phase's duration, s.
    jerks : numpy.ndarray
        Each phase's path jerk, in/s³.
    accelerations : numpy.ndarray
        The path acceleration at each phase's start, in/s².
    piece : numpy.ndarray of int
        The piece each phase is planned in.
    binding : numpy.ndarray of int
        What limits each phase (a code of :data:`BINDING_NAMES`): a cruise, its piece's
        speed limit; a change, the acceleration (held at its limit) or the jerk; a hold,
        a stop.
    piece_starts : numpy.ndarray
        Arc length at each piece's start and the path's end, in.
    boundary_speeds : numpy.ndarray
        Speed at each piece boundary (the start first, the end last), in/s.
    """

    durations: np.ndarray
    jerks: np.ndarray
    accelerations: np.ndarray
    piece: np.ndarray
    binding: np.ndarray
    piece_starts: np.ndarray
    boundary_speeds: np.ndarray

    @property
    def duration(self) -> float:
        """The profile's time, s."""
        return float(np.sum(self.durations))

    def phase_starts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Time (s), arc length (in) and speed (in/s) at each phase's start and the end."""
        d, j, a = self.durations, self.jerks, self.accelerations
        n = d.size
        t, s, v = (np.zeros(n + 1) for _ in range(3))
        t[1:] = np.cumsum(d)
        dv = a * d + 0.5 * j * d**2
        v[1:] = np.cumsum(dv)
        s[1:] = np.cumsum(v[:-1] * d + 0.5 * a * d**2 + j * d**3 / 6.0)
        return t, s, v

    def sample(self, spacing: float, chunk: int = 1 << 16) -> tuple[np.ndarray, ...]:
        """The profile on a uniform clock, ``chunk`` points at a time.

        Parameters
        ----------
        spacing : float
            Time step, s.
        chunk : int
            Points computed at once (bounds the temporaries on long profiles).

        Returns
        -------
        t, s, v, a : numpy.ndarray
            Time (s), arc length (in), speed (in/s) and acceleration (in/s²); the last two
            samples at or past the end, held at the path's end (at rest).
        phase : numpy.ndarray of int
            The phase each sample is in.
        """
        t0, s0, v0 = self.phase_starts()
        count = math.ceil(self.duration / spacing - 1e-9) + 1  # and one held at the end
        t = np.arange(count + 1) * spacing
        s, v, a = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
        k = np.zeros(t.size, dtype=np.int64)
        if self.durations.size == 0:
            return t, s, v, a, k
        last = self.durations.size - 1
        for lo in range(0, t.size, chunk):
            hi = min(lo + chunk, t.size)
            here = t[lo:hi]
            kk = np.clip(np.searchsorted(t0, here, side="right") - 1, 0, last)
            tau = np.clip(here - t0[kk], 0.0, self.durations[kk])
            j, a0 = self.jerks[kk], self.accelerations[kk]
            s[lo:hi] = s0[kk] + v0[kk] * tau + 0.5 * a0 * tau**2 + j * tau**3 / 6.0
            v[lo:hi] = v0[kk] + a0 * tau + 0.5 * j * tau**2
            a[lo:hi] = np.where(here < t0[-1], a0 + j * tau, 0.0)
            k[lo:hi] = kk
        end = self.piece_starts[-1]
        np.maximum.accumulate(s, out=s)
        np.minimum(s, end, out=s)
        s[-1] = end
        return t, s, v, a, k


def speed_profile(
    lengths,
    caps,
    accelerations,
    jerks,
    *,
    cap_binding=None,
    rest=None,
    holds=None,
    grid=None,
) -> SpeedProfile:
    """The fastest jerk-limited speed profile along a chain of pieces, from rest to rest.

    Parameters
    ----------
    lengths : array_like
        Each piece's length, in (positive).
    caps : array_like
        Each piece's speed limit, in/s (positive).
    accelerations : array_like
        Each piece's largest path acceleration, in/s² (positive).
    jerks : array_like
        Each piece's largest path jerk, in/s³ (positive; inf: no jerk limit).
    cap_binding : array_like of int, optional
        What each piece's speed limit is (a code of :data:`BINDING_NAMES`; default: the
        feed).
    rest : array_like of bool, optional
        Per boundary (n + 1): the profile stops there (the start and the end always).
    holds : array_like, optional
        Per boundary (n + 1): time held at rest there, s (a dwell).
    grid : float, optional
        A time step, s: every hold at rest is lengthened (by less than a step) so that the
        motion moves off on the grid, and a table on it holds the stop's point exactly.

    Returns
    -------
    SpeedProfile

    Raises
    ------
    InputError
        A length, limit, acceleration or jerk is not a positive number, or the arrays
        do not match.
    """
    lengths = np.asarray(lengths, dtype=float)
    n = lengths.size
    caps, accels, jerks_ = (
        np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
        for x in (caps, accelerations, jerks)
    )
    if n == 0 or lengths.ndim != 1:
        raise InputError("speed profile: give one or more pieces")
    for name, values in (("lengths", lengths), ("limits", caps), ("accelerations", accels)):
        if not np.all((values > 0) & np.isfinite(values)):
            raise InputError(f"speed profile: {name} must be positive numbers")
    if not np.all(jerks_ > 0):
        raise InputError("speed profile: jerks must be positive (inf: no jerk limit)")
    rest_ = np.zeros(n + 1, dtype=bool) if rest is None else np.asarray(rest, dtype=bool)
    holds_ = np.zeros(n + 1) if holds is None else np.asarray(holds, dtype=float)
    binding = np.zeros(n, dtype=np.int64) if cap_binding is None else np.asarray(cap_binding)
    if rest_.shape != (n + 1,) or holds_.shape != (n + 1,) or binding.shape != (n,):
        raise InputError("speed profile: rest and holds need one value per boundary (n + 1)")
    rest_ = rest_ | (holds_ > 0)
    b = _boundary_speeds(lengths, caps, accels, jerks_, rest_)
    _, first, low, span_len, span_cap, span_acc, span_jerk = _spans(
        b, lengths, caps, accels, jerks_, rest_
    )
    d, j, a, piece, kind = _phases(
        b, first, low, span_len, span_cap, span_acc, span_jerk, holds_, rest_
    )
    if grid is not None:
        _align_stops(d, kind, float(grid))
    keep = (d > 0) | (kind == 2)
    d, j, a, piece, kind = d[keep], j[keep], a[keep], piece[keep], kind[keep]
    codes = np.where(j != 0.0, _JERK, _ACCELERATION)
    codes = np.where(kind == 1, binding[piece], codes)
    codes = np.where(kind == 2, _STOP, codes)
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    return SpeedProfile(d, j, a, piece, codes.astype(np.int64), starts, b)
