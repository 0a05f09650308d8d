"""Error peaks in time windows (the paper's Table 1), located between samples.

Peaks of e_p at corners are cusps (the nearest point switches segment), so the largest
sample misses the peak by O(dt). Each peak is therefore refined by a golden-section
search on the tool path interpolated by cubic Hermite polynomials through the sampled
positions and velocities, which converges at the integrator's order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from hydroservo.model.typed_arrays import inputs
from hydroservo.motion.contour import PeakWindow
from hydroservo.scoring.path_error import REACH_MIN, nearest_point

__all__ = ["window_peaks", "window_peaks_reference", "held_span"]

# e_p within this of a peak value (in) counts as the peak value being held.
HOLD_TOLERANCE = 1e-9

GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)
PEAK_TIME_TOLERANCE = 1e-9  # s


@njit(cache=True)
def _hermite(t0, t1, p0, p1, v0, v1, tau):
    h = t1 - t0
    s = (tau - t0) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    return h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1


@njit(cache=True)
def _error_at(tau, t, x, y, vx, vy, seg, geo):
    n = t.shape[0]
    j = min(max(int(np.searchsorted(t, tau)) - 1, 0), n - 2)
    px = _hermite(t[j], t[j + 1], x[j], x[j + 1], vx[j], vx[j + 1], tau)
    py = _hermite(t[j], t[j + 1], y[j], y[j + 1], vy[j], vy[j + 1], tau)
    return nearest_point(px, py, geo, seg[j], REACH_MIN)[0]


@njit(cache=True)
def refine_peak(t, x, y, vx, vy, seg, geo, lo, hi, sign):
    """Time and value of the extremum of sign*e_p on [lo, hi] (golden-section search)."""
    a, b = lo, hi
    c = b - GOLDEN * (b - a)
    d = a + GOLDEN * (b - a)
    fc = sign * _error_at(c, t, x, y, vx, vy, seg, geo)
    fd = sign * _error_at(d, t, x, y, vx, vy, seg, geo)
    while b - a > PEAK_TIME_TOLERANCE:
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = sign * _error_at(c, t, x, y, vx, vy, seg, geo)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = sign * _error_at(d, t, x, y, vx, vy, seg, geo)
    tm = 0.5 * (a + b)
    return tm, _error_at(tm, t, x, y, vx, vy, seg, geo)


# ``PeakWindow.kind`` as the compiled search takes it: the sign of the e_p it maximises
# (0: |e_p|).
KIND_SIGNS = {"max": 1.0, "min": -1.0, "abs": 0.0}


@njit(cache=True)
def _extremes(t, x, y, vx, vy, err, seg, geo, starts, ends, closed, kinds, out):
    """The extreme e_p of each window (rows of ``out``: t, e_p), as ``window_peaks``.

    Each window sees only its samples and one either side (found by bisection), so a
    program with a corner per segment costs the length of the trace once.
    """
    n = t.shape[0]
    for w in range(starts.shape[0]):
        start, end, kind = starts[w], ends[w], kinds[w]
        a = max(np.searchsorted(t, start, side="left") - 1, 0)
        b = min(np.searchsorted(t, end, side="right") + 1, n)
        k = -1
        best = 0.0
        for j in range(a, b):
            if t[j] >= start and (t[j] <= end if closed[w] else t[j] < end):
                score = abs(err[j]) if kind == 0.0 else kind * err[j]
                if k < 0 or score > best:  # the first time the extreme is reached
                    k, best = j, score
        if k < 0:
            out[w, 0] = out[w, 1] = math.nan
            continue
        sign = kind if kind != 0.0 else (1.0 if err[k] >= 0 else -1.0)
        lo = max(t[max(k - 1, a)], start)
        hi = min(t[min(k + 1, b - 1)], end)
        best_t, best_e = t[k], err[k]
        if hi > lo and err[k] != 0.0:
            part = slice(a, b)
            tm, em = refine_peak(
                t[part], x[part], y[part], vx[part], vy[part], seg[part], geo, lo, hi, sign
            )
            if sign * em > sign * best_e:
                best_t, best_e = tm, em
        out[w, 0], out[w, 1] = best_t, best_e


def window_peaks(
    t: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    err: np.ndarray,
    seg: np.ndarray,
    geo: np.ndarray,
    windows: Sequence[PeakWindow],
    t_end: float,
) -> list[tuple[float, float]]:
    """The extreme e_p in each window as ``(t, e_p)`` in s and in (nan where never reached).

    A window ``[start, end)`` takes the largest (``kind="max"``) or most negative e_p; a
    window with ``end=None`` runs to ``t_end`` inclusive. Where the extreme value is held
    (a stuck axis) the first time it is reached is reported. One compiled call for all
    the windows (the same results as :func:`window_peaks_reference`, window by window
    in Python).
    """
    count = len(windows)
    starts = np.array([w.start for w in windows], dtype=np.float64)
    ends = np.array([t_end if w.end is None else w.end for w in windows], dtype=np.float64)
    closed = np.array([w.end is None for w in windows], dtype=np.bool_)
    kinds = np.array([KIND_SIGNS[w.kind] for w in windows], dtype=np.float64)
    out = np.empty((count, 2))
    if count:
        t, x, y, vx, vy, err = inputs(t, x, y, vx, vy, err, dtype=np.float64)
        (seg,) = inputs(seg, dtype=np.int64)
        _extremes(t, x, y, vx, vy, err, seg, geo, starts, ends, closed, kinds, out)
    return [(float(a), float(b)) for a, b in out]


def window_peaks_reference(
    t: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    err: np.ndarray,
    seg: np.ndarray,
    geo: np.ndarray,
    windows: Sequence[PeakWindow],
    t_end: float,
) -> list[tuple[float, float]]:
    """The extreme e_p in each window as ``(t, e_p)`` in s and in (nan where never reached).

    A window ``[start, end)`` takes the largest (``kind="max"``) or most negative e_p; a
    window with ``end=None`` runs to ``t_end`` inclusive. Where the extreme value is held
    (a stuck axis) the first time it is reached is reported. The reference
    (``Simulation.run(..., fused=False)``) for :func:`window_peaks`: window by window in
    Python, on samples the caller cut to the window.
    """
    result = []
    for window in windows:
        end = t_end if window.end is None else window.end
        closed = window.end is None
        mask = (t >= window.start) & ((t <= end) if closed else (t < end))
        if not mask.any():
            result.append((math.nan, math.nan))
            continue
        idx = np.flatnonzero(mask)
        if window.kind == "abs":
            k = idx[np.argmax(np.abs(err[idx]))]
            sign = 1.0 if err[k] >= 0 else -1.0
        else:
            sign = 1.0 if window.kind == "max" else -1.0
            k = idx[np.argmax(sign * err[idx])]
        lo = max(t[max(k - 1, 0)], window.start)
        hi = min(t[min(k + 1, len(t) - 1)], end)
        best_t, best_e = float(t[k]), float(err[k])
        if hi > lo and err[k] != 0.0:
            arrays = (*inputs(t, x, y, vx, vy, dtype=np.float64), *inputs(seg, dtype=np.int64))
            tm, em = refine_peak(*arrays, geo, lo, hi, sign)
            if sign * em > sign * best_e:
                best_t, best_e = float(tm), float(em)
        result.append((best_t, best_e))
    return result


def held_span(
    t: np.ndarray, err: np.ndarray, t_peak: float, value: float, t_end: float
) -> tuple[float, float]:
    """First and last time around ``t_peak`` over which e_p stays at the peak value.

    A peak of an axis stuck by friction is held over an interval and has no single time;
    elsewhere the span is ``(t_peak, t_peak)``.
    """
    if not np.isfinite(t_peak):
        return (math.nan, math.nan)
    held = np.abs(err - value) <= HOLD_TOLERANCE
    k = int(np.argmin(np.abs(t - t_peak)))
    if not held[k]:
        return (t_peak, t_peak)
    lo = hi = k
    while lo > 0 and held[lo - 1]:
        lo -= 1
    while hi < len(held) - 1 and held[hi + 1] and t[hi + 1] <= t_end:
        hi += 1
    return (min(float(t[lo]), t_peak), max(float(t[hi]), t_peak))
