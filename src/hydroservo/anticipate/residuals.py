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

from ..evaluate import Simulation

__all__ = ["HINGE_ROW", "ROWS", "SampleResiduals", "interval_peaks"]

ROWS = 6  # residual rows per sample: r1, r2, r4, r_vx, r_vy, r_h
HINGE_ROW = 5


def interval_peaks(e: np.ndarray, before=None) -> np.ndarray:
    """Per sample k, the largest |e_p| on [t_k, t_k+1] (in): |e_k|, or the cusp between
    the lines through samples k-1, k and k+1, k+2 when |e_p| rises into the interval and
    falls out of it (``before``: e_p of the sample before ``e[0]``)."""
    full = e if before is None else np.concatenate([[before], e])
    shift = 0 if before is None else 1
    a = np.abs(full)
    out = a.copy()
    if full.size >= 4:
        em1, e0, e1, e2 = full[:-3], full[1:-2], full[2:-1], full[3:]
        left, right = e0 - em1, e2 - e1
        side = np.sign(e0)
        denom = left - right
        rising = (np.sign(e1) == side) & (side * left > 0) & (side * right < 0)
        tau = np.divide(e1 - right - e0, denom, out=np.full(e0.size, -1.0), where=denom != 0)
        cusp = rising & (tau > 0) & (tau < 1)
        value = np.abs(e0 + left * np.where(cusp, tau, 0.0))
        out[1:-2] = np.where(cusp, np.maximum(value, a[1:-2]), a[1:-2])
    return out[shift:]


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
    """

    def __init__(self, simulation: Simulation, e_ref: float, rho: float):
        w = simulation.index
        self.dt = simulation.dt
        self.phi1, self.e0, self.phi2, self.g2, self.de = w.phi1, w.e0, w.phi2, w.g2, w.de
        self.phi3, self.phi4, self.g4, self.df = w.phi3, w.phi4, w.g4, w.df
        self.windows = w.windows(simulation.contour)
        self.f4_on_x = w.f4_window == "x"
        contour = simulation.contour
        self.seg_t0 = np.array([simulation.retime(t) for t in contour.times[:-1]])
        self.sides = np.asarray(contour.overshoot_sides, dtype=float)
        self.e_ref, self.rho = float(e_ref), float(rho)

    def weights(self, t: np.ndarray, t_f: float) -> np.ndarray:
        """Trapezoid weights (s) of samples ``t`` for the integral from 0 to ``t_f``."""
        w = np.full(t.size, self.dt)
        w[0] *= 0.5
        last = int(np.searchsorted(t, t_f, side="right")) - 1
        w[last + 1 :] = 0.0
        if 0 < last < t.size:
            w[last] = 0.5 * self.dt + min(t_f - t[last], self.dt)
        return w

    def rows(
        self, t, e, vx, vy, vxd, vyd, q, weights: np.ndarray, bound: float, before=None
    ) -> np.ndarray:
        """The rows (m, ROWS) of samples at times ``t`` (s) with path error ``e`` (in),
        tool and desired velocities (in/s), f4 window coordinate ``q`` (nearest point x
        or path position, in), trapezoid ``weights`` (s) and the bound ``bound``;
        ``before``: e_p of the sample before the first (for its cusp), if any."""
        seg = np.clip(np.searchsorted(self.seg_t0, t, side="right") - 1, 0, self.sides.size - 1)
        u = (self.sides[seg] * e - self.e0) / self.de
        root = np.sqrt(weights)
        out = np.empty((t.size, ROWS))
        out[:, 0] = root * np.sqrt(self.phi1) * e
        out[:, 1] = root * np.sqrt(self.phi2) * np.sign(u) * np.abs(u) ** self.g2
        if self.phi4 and self.windows.size:
            inside = np.zeros(t.size, dtype=bool)
            for low, high in self.windows:
                inside |= (q >= low) & (q <= high)
            v = e / self.df
            out[:, 2] = root * inside * np.sqrt(self.phi4) * np.sign(v) * np.abs(v) ** self.g4
        else:
            out[:, 2] = 0.0
        out[:, 3] = root * np.sqrt(self.phi3) * (vx - vxd)
        out[:, 4] = root * np.sqrt(self.phi3) * (vy - vyd)
        out[:, HINGE_ROW] = (
            root
            * np.sqrt(self.rho)
            * np.maximum(0.0, interval_peaks(e, before) / self.e_ref - bound)
        )
        return out

    def hinge_slope(self, e: np.ndarray, weights: np.ndarray, bound: float) -> np.ndarray:
        """d r_h / d b per sample (``e``: the whole run's e_p)."""
        active = interval_peaks(e) / self.e_ref > bound
        return -np.sqrt(weights * self.rho) * active

    def of_samples(self, samples, weights: np.ndarray, bound: float, before=None) -> np.ndarray:
        """The rows of a :class:`~hydroservo.anticipate.rollout.Samples`."""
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
