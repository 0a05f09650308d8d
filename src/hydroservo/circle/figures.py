"""The ISO 230-4 figures of a circular test: radial deviation F, circular deviation G
(per direction and both together, G_b), circular hysteresis H, the mean radius change and
the reversal spikes (docs/model.md section 10)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .runs import GRID_STEP_DEG, CircleRun

__all__ = [
    "least_squares_circle",
    "circular_deviation",
    "hysteresis",
    "mean_radius_change",
    "reversal_spikes",
    "REVERSAL_ANGLES_DEG",
]

REVERSAL_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
# Reversal spikes: the spike is looked for this far along the travel after the reversal,
# its baseline is the straight line through the median deviations over the two flanks.
SPIKE_SEARCH_DEG = 25.0
BEFORE_FLANK_DEG = (-12.0, -3.0)  # along the travel, from the reversal
AFTER_FLANK_DEG = (30.0, 40.0)


def least_squares_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """The algebraic least-squares circle (Kasa fit) of points: centre and radius, in.

    Minimises sum (x^2 + y^2 + D x + E y + F)^2; the centre is (-D/2, -E/2).
    """
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = -0.5 * d, -0.5 * e
    return float(cx), float(cy), float(math.sqrt(max(cx * cx + cy * cy - f, 0.0)))


def circular_deviation(runs: Sequence[CircleRun]) -> tuple[float, tuple[float, float]]:
    """G: the range of the distance of the samples to their least-squares circle's centre
    (one centre for all the runs given), in; and that centre, in."""
    x = np.concatenate([r.x_in for r in runs])
    y = np.concatenate([r.y_in for r in runs])
    cx, cy, _ = least_squares_circle(x, y)
    distance = np.hypot(x - cx, y - cy)
    return float(np.ptp(distance)), (cx, cy)


def hysteresis(ccw: CircleRun, cw: CircleRun) -> float:
    """H: the largest |r_ccw - r_cw| at one polar angle, radii about the nominal centre
    interpolated on a 0.1 deg grid, in."""
    _, a = ccw.on_grid(GRID_STEP_DEG)
    _, b = cw.on_grid(GRID_STEP_DEG)
    return float(np.abs(a - b).max())


def mean_radius_change(run: CircleRun) -> float:
    """Mean radius of the run, about its least-squares centre, minus R (in); the mean is
    taken uniformly in polar angle (the 0.1 deg grid)."""
    cx, cy, _ = least_squares_circle(run.x_in, run.y_in)
    angles = np.mod(np.arctan2(run.y_in - cy, run.x_in - cx), 2 * math.pi)
    order = np.argsort(angles, kind="stable")
    radius = np.hypot(run.x_in - cx, run.y_in - cy)[order]
    grid = np.radians(np.arange(0.0, 360.0, GRID_STEP_DEG))
    return float(np.interp(grid, angles[order], radius, period=2 * math.pi).mean() - run.radius_in)


def reversal_spikes(run: CircleRun, fitted: np.ndarray | None = None) -> list[dict]:
    """The spike at each axis reversal (0, 90, 180, 270 deg) of one direction.

    ``fitted`` (the diagnostics' smooth fit of this run on the 0.1 deg grid: ellipses,
    centre offset, cyclic error, without the backlash steps) is taken off first, when
    given. The baseline is the straight line (in polar angle) through the median radial
    deviation over a flank before the reversal (3-12 deg) and one after it (30-40 deg);
    the spike is the deviation from it of largest magnitude within 25 deg after the
    reversal along the travel, its width the angular span around it where the deviation
    exceeds half of that.

    Returns
    -------
    list of dict
        ``angle_deg``, ``axis`` (the axis that reverses), ``direction``, ``height_in``
        (signed: > 0 outward), ``width_deg``, ``at_deg`` (where the spike peaks).
    """
    angles, dr = run.on_grid(GRID_STEP_DEG)
    if fitted is not None:
        dr = dr - fitted
    n = angles.size
    step = GRID_STEP_DEG
    out = []
    for reversal in REVERSAL_ANGLES_DEG:

        def span(lo_deg, hi_deg, at=reversal):
            offsets = np.arange(lo_deg, hi_deg + 0.5 * step, step)
            index = np.rint((at + run.turn * offsets) / step).astype(np.int64) % n
            return offsets, dr[index]

        o_before, d_before = span(*BEFORE_FLANK_DEG)
        o_after, d_after = span(*AFTER_FLANK_DEG)
        x0, y0 = float(np.mean(o_before)), float(np.median(d_before))
        x1, y1 = float(np.mean(o_after)), float(np.median(d_after))
        offsets, values = span(0.0, SPIKE_SEARCH_DEG)
        excess = values - (y0 + (y1 - y0) * (offsets - x0) / (x1 - x0))
        k = int(np.argmax(np.abs(excess)))
        height = float(excess[k])
        above = np.abs(excess) >= 0.5 * abs(height) if height != 0 else np.zeros_like(excess, bool)
        lo = k
        while lo > 0 and above[lo - 1]:
            lo -= 1
        hi = k
        while hi < above.size - 1 and above[hi + 1]:
            hi += 1
        out.append(
            {
                "angle_deg": reversal,
                "axis": "x" if reversal in (0.0, 180.0) else "y",
                "direction": run.direction,
                "height_in": height,
                "width_deg": float((hi - lo + 1) * step) if height else 0.0,
                "at_deg": float((reversal + run.turn * offsets[k]) % 360.0),
            }
        )
    return out
