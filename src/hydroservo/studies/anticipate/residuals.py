"""Least-squares residuals whose squares sum to the performance index, sample by sample,
and the hinge residuals that bound the largest path error (docs/model.md, section
"Optimal commands").

Per grid sample k with trapezoid weight w_k (up to t_f), u = (s(t) e_p - e0)/de:

    r1   = sqrt(w_k phi1) e_p
    r2   = sqrt(w_k phi2) sign(u) |u|^g2
    r4   = sqrt(w_k phi4(q)) sign(e_p) |e_p/df|^g4          (q inside an f4 window)
    r_vx = sqrt(w_k phi3) (x' - xd'),  r_vy = sqrt(w_k phi3) (y' - yd')
    r_h  = sqrt(rho w_k) max(0, E_k/e_ref - b)            (b: the bound, a variable)

E_k is the largest |e_p| on [t_k, t_k+1]: |e_p,k|, or the cusp where the lines through
samples k-1, k and k+1, k+2 meet when |e_p| rises into the interval and falls out of it
(peaks at corners are cusps, which samples miss by O(dt): within 0.5 % of the refined
peak at dt = 2e-4 s on design B).

so the squares of r1, r2, r4, r_vx, r_vy summed over k are the index (to the trapezoid
rule) and the hinge rows vanish while |e_p| <= b e_ref. Each term keeps a row of its own:
a root of a sum (sqrt(f1 + f2)) has no slope where the sum is least, and Gauss-Newton
would see no curvature there.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hydroservo.model.typed_arrays import inputs
from hydroservo.simulation.run import Simulation

__all__ = ["HINGE_ROW", "ROWS", "SampleResiduals", "interval_peaks"]

ROWS = 6  # residual rows per sample: r1, r2, r4, r_vx, r_vy, r_h
HINGE_ROW = 5


def interval_peaks(e: np.ndarray, before=None) -> np.ndarray:
    """Per sample k, the largest |e_p| on [t_k, t_k+1] (in): |e_k|, or the cusp between
    the lines through samples k-1, k and k+1, k+2 when |e_p| rises into the interval and
    falls out of it (``before``: e_p of the sample before ``e[0]``)."""
    full = np.ascontiguousarray(e if before is None else np.concatenate([[before], e]), float)
    out = np.empty(full.size)
    _peaks(*inputs(full), out)
    return out if before is None else out[1:]


@njit(cache=True)
def _peaks(full, out):
    """``interval_peaks`` of ``full`` into ``out`` (compiled)."""
    m = full.size
    for k in range(m):
        out[k] = abs(full[k])
    for i in range(m - 3):
        em1, e0, e1, e2 = full[i], full[i + 1], full[i + 2], full[i + 3]
        left, right = e0 - em1, e2 - e1
        side = np.sign(e0)
        denom = left - right
        if denom != 0 and np.sign(e1) == side and side * left > 0 and side * right < 0:
            tau = (e1 - right - e0) / denom
            if 0 < tau < 1:
                out[i + 1] = max(out[i + 1], abs(e0 + left * tau))


@njit(cache=True)
def _fill_rows(t, e, vx, vy, vxd, vyd, q, w, seg_t0, sides, windows, c, peaks, bound, out):
    """The rows (see ``SampleResiduals.rows``) into ``out`` (compiled); ``c``: sqrt phi1,
    e0, sqrt phi2, g2, de, sqrt phi3, sqrt phi4 (0: no f4), g4, df, 1/e_ref, sqrt rho."""
    j = 0
    last = sides.size - 1
    for k in range(t.size):
        while j + 1 < seg_t0.size and seg_t0[j + 1] <= t[k]:
            j += 1
        seg = 0 if t[k] < seg_t0[0] else min(j, last)
        root = np.sqrt(w[k])
        u = (sides[seg] * e[k] - c[1]) / c[4]
        out[k, 0] = root * c[0] * e[k]
        out[k, 1] = root * c[2] * np.sign(u) * abs(u) ** c[3]
        out[k, 2] = 0.0
        if c[6] != 0.0:
            for i in range(windows.shape[0]):
                if windows[i, 0] <= q[k] <= windows[i, 1]:
                    v = e[k] / c[8]
                    out[k, 2] = root * c[6] * np.sign(v) * abs(v) ** c[7]
                    break
        out[k, 3] = root * c[5] * (vx[k] - vxd[k])
        out[k, 4] = root * c[5] * (vy[k] - vyd[k])
        out[k, 5] = root * c[10] * max(0.0, peaks[k] * c[9] - bound)


class SampleResiduals:
    """The per-sample residual rows of one machine's run.

    Parameters
    ----------
    simulation : Simulation
        Contour, index weights and clock of the run.
    e_ref : float
        The path error (in) the hinge measures |e_p| in: the largest |e_p| without
        anticipation on this machine.
    rho : float
        Weight of the hinge rows (per second of excess, in units of e_ref squared).
    index_weight : float
        Weight of the index rows (their squares sum to this times the index).
    """

    def __init__(self, simulation: Simulation, e_ref: float, rho: float, index_weight=1.0):
        w = simulation.index
        self.dt = simulation.dt
        self.phi1, self.e0, self.phi2, self.g2, self.de = w.phi1, w.e0, w.phi2, w.g2, w.de
        self.phi3, self.phi4, self.g4, self.df = w.phi3, w.phi4, w.g4, w.df
        self.windows = w.windows(simulation.contour)
        self.f4_on_x = w.f4_window == "x"
        contour = simulation.contour
        self.seg_t0 = np.array([simulation.retime(t) for t in contour.times[:-1]])
        self.sides = np.asarray(contour.overshoot_sides, dtype=float)
        self.rapid = np.asarray(contour.counted) == 0
        self.e_ref, self.rho = float(e_ref), float(rho)
        self.windows_array = np.asarray(self.windows, float).reshape(-1, 2)
        f4 = bool(self.phi4) and self.windows_array.size > 0
        scale = np.sqrt(index_weight)
        self.constants = np.array(
            [
                scale * np.sqrt(self.phi1),
                self.e0,
                scale * np.sqrt(self.phi2),
                self.g2,
                self.de,
                scale * np.sqrt(self.phi3),
                scale * np.sqrt(self.phi4) if f4 else 0.0,
                self.g4,
                self.df,
                1.0 / self.e_ref,
                np.sqrt(self.rho),
            ]
        )

    def weights(self, t: np.ndarray, t_f: float) -> np.ndarray:
        """Trapezoid weights (s) of samples ``t`` for the integral from 0 to ``t_f``,
        leaving out the intervals whose middle is on a rapid (as the index does)."""
        w = np.full(t.size, self.dt)
        w[0] *= 0.5
        last = int(np.searchsorted(t, t_f, side="right")) - 1
        w[last + 1 :] = 0.0
        if 0 < last < t.size:
            w[last] = 0.5 * self.dt + min(t_f - t[last], self.dt)
        if self.rapid.any() and t.size > 1:
            middle = 0.5 * (t[:-1] + t[1:])
            seg = np.clip(np.searchsorted(self.seg_t0, middle, side="right") - 1, 0, None)
            off = self.rapid[np.minimum(seg, self.rapid.size - 1)]
            half = 0.5 * np.diff(t)
            w[:-1] -= np.where(off, half, 0.0)
            w[1:] -= np.where(off, half, 0.0)
            w = np.maximum(w, 0.0)
        return w

    def rows(
        self, t, e, vx, vy, vxd, vyd, q, weights: np.ndarray, bound: float, before=None
    ) -> np.ndarray:
        """The rows (m, ROWS) of samples at times ``t`` (s) with path error ``e`` (in),
        tool and desired velocities (in/s), f4 window coordinate ``q`` (nearest point x
        or path position, in), trapezoid ``weights`` (s) and the bound ``bound``;
        ``before``: e_p of the sample before the first (for its cusp), if any."""
        out = np.empty((t.size, ROWS))
        _fill_rows(
            *inputs(t, e, vx, vy, vxd, vyd, q, weights, dtype=np.float64),
            self.seg_t0,
            self.sides,
            self.windows_array,
            self.constants,
            interval_peaks(e, before),
            float(bound),
            out,
        )
        return out

    def hinge_slope(self, e: np.ndarray, weights: np.ndarray, bound: float) -> np.ndarray:
        """d r_h / d b per sample (``e``: the whole run's e_p)."""
        active = interval_peaks(e) / self.e_ref > bound
        return -np.sqrt(weights * self.rho) * active

    def of_samples(self, samples, weights: np.ndarray, bound: float, before=None) -> np.ndarray:
        """The rows of a :class:`~hydroservo.studies.anticipate.rollout.Samples`."""
        q = samples.xd if self.f4_on_x else samples.position
        w = weights[samples.k0 : samples.k0 + samples.t.size]
        return self.rows(
            samples.t,
            samples.e,
            samples.vx,
            samples.vy,
            samples.vxd,
            samples.vyd,
            q,
            w,
            bound,
            before,
        )

    def of_trace(self, trace, weights: np.ndarray, bound: float) -> np.ndarray:
        """The rows of an Evaluation's trace (the samples of ``weights``' length)."""
        n = weights.size
        q = trace.xd if self.f4_on_x else trace.path_position
        return self.rows(
            trace.t[:n],
            trace.path_error[:n],
            trace.vx[:n],
            trace.vy[:n],
            trace.vxd[:n],
            trace.vyd[:n],
            q[:n],
            weights,
            bound,
        )
