"""The ISO 230-4 figures of a circular test: radial deviation F, circular deviation G
(per direction and both together, G_b), circular hysteresis H, the mean radius change and
the reversal spikes and steps (:mod:`.reversals`; docs/model.md section 10)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hydroservo.scoring.circular_deviation import least_squares_circle
from hydroservo.studies.circle.reversals import REVERSAL_ANGLES_DEG, reversal_spikes
from hydroservo.studies.circle.runs import GRID_STEP_DEG, CircleRun

__all__ = [
    "least_squares_circle",
    "circular_deviation",
    "hysteresis",
    "mean_radius_change",
    "reversal_spikes",
    "REVERSAL_ANGLES_DEG",
]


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
