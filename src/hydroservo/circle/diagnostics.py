"""Ballbar diagnostics: the radial deviation of both directions fitted, by linear least
squares on the 0.1 deg polar-angle grid, with the first-order signature of each fault
(docs/model.md section 10).

With theta the polar angle and d = +1 (ccw) or -1 (cw), a small fault moves the tool
radially by::

    centre offset (per run)   cx cos(theta) + cy sin(theta)
    mean radius (per run)     c0
    scale mismatch sx - sy    R (sx - sy)/2 cos(2 theta)
    squareness e              R e/2 sin(2 theta)                      (same both ways)
    servo mismatch tx - ty    d R w (tx - ty)/2 sin(2 theta)          (flips with d)
    backlash bx, by           d (bx/2 sign(sin theta) cos(theta) - by/2 sign(cos theta) sin(theta))
    cyclic error, pitch p     (a sin(2 pi x/p) + b cos(2 pi x/p)) cos(theta), x = R cos(theta)
                              (and the same in y with sin(theta))

with w = F/R. One direction alone cannot tell squareness from servo mismatch: its
sin(2 theta) term is reported as squareness (and said so), the mismatch is not estimated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .runs import GRID_STEP_DEG, CircleRun

__all__ = ["Diagnosis", "diagnose", "PITCH_SCAN"]

# Without a known pitch the cyclic error is looked for over these pitches (fractions of
# R, geometric steps of 1 %, then refined): at least four periods over the diameter, at most 1/60 R
# (twenty grid steps a period where the axis moves fastest).
PITCH_SCAN = (1.0 / 60.0, 0.5, 0.01)
# Samples further than this many robust spreads from the fit (the reversal spikes) are
# left out of it: the estimates are those of the smooth plot and its steps.
OUTLIER_SPREADS = 5.0


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """The estimates and the fitted radial deviation.

    Attributes
    ----------
    estimates : dict
        ``backlash``, ``squareness``, ``scale_mismatch``, ``cyclic_error`` (dicts with
        their values and ``method``), ``servo_mismatch_ms`` and ``servo_mismatch_method``.
    angles : ndarray
        The polar-angle grid, rad.
    fitted : tuple of ndarray
        Per run, the fitted radial deviation on the grid, in.
    smooth : tuple of ndarray
        The same without the backlash steps (the baseline of the reversal spikes).
    """

    estimates: dict
    angles: np.ndarray
    fitted: tuple
    smooth: tuple


def _columns(run: CircleRun, angles: np.ndarray):
    """Base columns of one run (name -> values)."""
    d, radius = run.turn, run.radius_in
    c, s = np.cos(angles), np.sin(angles)
    return {
        "scale": 0.5 * radius * np.cos(2 * angles),
        "squareness": 0.5 * radius * np.sin(2 * angles),
        "mismatch": d * 0.5 * radius * np.sin(2 * angles),
        "backlash_x": d * 0.5 * np.sign(s) * c,
        "backlash_y": -d * 0.5 * np.sign(c) * s,
    }, (np.ones_like(angles), c, s)


def _cyclic_columns(radius: float, angles: np.ndarray, pitch_x, pitch_y):
    """The cyclic-error columns of the axes whose pitch is known (None: left out)."""
    c, s = np.cos(angles), np.sin(angles)
    out = {}
    for axis, pitch, lever in (("x", pitch_x, c), ("y", pitch_y, s)):
        if pitch is not None:
            k = 2 * math.pi / pitch
            out[f"cyc_{axis}s"] = np.sin(k * radius * lever) * lever
            out[f"cyc_{axis}c"] = np.cos(k * radius * lever) * lever
    return out


def _design(runs, grids, pitches):
    """The least-squares matrix of all runs stacked, and its column names: the common
    columns, then each run's own mean radius and centre offset."""
    count = len(runs)
    rows, names = [], []
    for i, (run, (angles, _)) in enumerate(zip(runs, grids)):
        common, own = _columns(run, angles)
        if pitches is not None:
            common.update(_cyclic_columns(run.radius_in, angles, *pitches))
        if count == 1:
            del common["mismatch"]
        names = list(common)
        zero = np.zeros_like(angles)
        per_run = [col if r == i else zero for col in own for r in range(count)]
        rows.append(np.column_stack([*common.values(), *per_run]))
    own_names = [f"{k}_{r}" for k in ("c0", "cx", "cy") for r in range(count)]
    return np.vstack(rows), names + own_names


def _fit(runs, grids, pitches, keep):
    """Least squares over the samples ``keep`` (a mask of the stacked grids): the
    coefficients, the residual sum of squares, the fit and its smooth part everywhere."""
    a, names = _design(runs, grids, pitches)
    b = np.concatenate([dr for _, dr in grids])
    ak, bk = a[keep], b[keep]
    # the normal equations (a few columns, thousands of rows), solved as least squares
    coef, *_ = np.linalg.lstsq(ak.T @ ak, ak.T @ bk, rcond=None)
    residual = bk - ak @ coef
    steps = [k for k, name in enumerate(names) if name.startswith("backlash")]
    smooth = a @ coef - a[:, steps] @ coef[steps]
    return dict(zip(names, coef)), float(residual @ residual), a @ coef, smooth


def _outliers_left_out(residual: np.ndarray) -> np.ndarray:
    """The samples to fit: those within ``OUTLIER_SPREADS`` robust spreads (1.4826 x the
    median absolute deviation) of the residual's median; the reversal spikes are not."""
    centre = np.median(residual)
    spread = 1.4826 * np.median(np.abs(residual - centre))
    return np.abs(residual - centre) <= OUTLIER_SPREADS * spread + 1e-15


def _scan_pitch(runs, grids, residual, keep, axis: str) -> float:
    """The pitch (in) whose cyclic columns of ``axis`` take the most out of the residual
    (a scan in geometric steps over ``PITCH_SCAN``, all pitches at once)."""
    radius = runs[0].radius_in
    low, high, ratio = PITCH_SCAN
    pitches = radius * np.exp(np.arange(math.log(low), math.log(high), math.log1p(ratio)))
    # every run is on the same grid: one set of columns, the runs' residuals added up
    # (every other grid point is enough to find the pitch)
    angles = grids[0][0][::2]
    inside = np.all(np.split(keep, len(runs)), axis=0)[::2]  # kept in every run
    residual = np.sum(np.split(residual, len(runs)), axis=0)[::2] / len(runs) * inside
    lever = np.cos(angles) if axis == "x" else np.sin(angles)
    position = radius * lever
    lever = lever * inside
    phase = np.exp(1j * np.outer(2 * math.pi / pitches, position))  # e^(i k x)
    # per pitch: the 2x2 Gram matrix of (sin kx, cos kx) * lever and the projections
    w2 = lever * lever
    e2 = (phase * phase) @ w2  # sum w2 e^(2ikx)
    total = w2.sum()
    ss, cc, sc = 0.5 * (total - e2.real), 0.5 * (total + e2.real), 0.5 * e2.imag
    proj = phase @ (lever * residual)
    ps, pc = proj.imag, proj.real
    det = ss * cc - sc * sc
    gain = (cc * ps * ps - 2 * sc * ps * pc + ss * pc * pc) / np.where(det > 0, det, np.inf)
    return float(pitches[int(np.argmax(gain))])


def _refined_pitch(runs, grids, pitches: list[float], axis: int, keep) -> float:
    """The pitch of one axis that minimises the whole fit's residual, near the scan's."""
    from scipy.optimize import minimize_scalar

    def cost(log_pitch):
        trial = list(pitches)
        trial[axis] = math.exp(log_pitch)
        return _fit(runs, grids, tuple(trial), keep)[1]

    step = math.log1p(PITCH_SCAN[2])
    centre = math.log(pitches[axis])
    found = minimize_scalar(
        cost,
        bounds=(centre - 1.5 * step, centre + 1.5 * step),
        method="bounded",
        options={"xatol": 1e-5},
    )
    return float(math.exp(found.x))


def diagnose(
    runs: Sequence[CircleRun],
    feed_in_per_min: float,
    pitch_in: tuple[float | None, float | None] = (None, None),
) -> Diagnosis:
    """Estimate backlash, squareness, scale mismatch, cyclic error and servo mismatch.

    Parameters
    ----------
    runs : sequence of CircleRun
        One or two directions (the same R).
    feed_in_per_min : float
        F, for the servo mismatch (w = F/R).
    pitch_in : (float or None, float or None)
        The lead-screw pitch of x and y, in, when known; else scanned (``PITCH_SCAN``).

    Returns
    -------
    Diagnosis
    """
    grids = [run.on_grid(GRID_STEP_DEG) for run in runs]
    radius = runs[0].radius_in
    observed = np.concatenate([dr for _, dr in grids])
    keep = np.ones(observed.size, dtype=bool)
    keep = _outliers_left_out(observed - _fit(runs, grids, pitch_in, keep)[2])
    pitches = list(pitch_in)
    for axis, given in enumerate(pitch_in):  # one axis at a time, the other's fitted
        if not given:
            residual = observed - _fit(runs, grids, tuple(pitches), keep)[2]
            pitches[axis] = _scan_pitch(runs, grids, residual, keep, "xy"[axis])
            pitches[axis] = _refined_pitch(runs, grids, pitches, axis, keep)
    if not any(pitch_in):  # x again, now with y's cyclic error fitted
        pitches[0] = _refined_pitch(runs, grids, pitches, 0, keep)
    keep = _outliers_left_out(observed - _fit(runs, grids, tuple(pitches), keep)[2])
    coef, _, model, smooth = _fit(runs, grids, tuple(pitches), keep)
    both = len(runs) == 2
    omega = feed_in_per_min / 60.0 / radius
    how_pitch = [
        "given"
        if given
        else f"scanned {PITCH_SCAN[0] * radius:.3g}..{PITCH_SCAN[1] * radius:.3g} in"
        for given in pitch_in
    ]
    lsq = (
        f"linear least squares of the radial deviation of "
        f"{'both directions' if both else 'one direction'} on a {GRID_STEP_DEG:g} deg grid "
        f"({np.count_nonzero(~keep)} of {keep.size} points, over {OUTLIER_SPREADS:g} robust "
        "spreads off the fit, such as the reversal spikes, left out)"
    )
    estimates = dict(
        backlash={
            "x_in": float(coef["backlash_x"]),
            "y_in": float(coef["backlash_y"]),
            "method": f"{lsq}: the lost motion of each axis, a step of half of it at the "
            "axis's reversals whose sign follows the direction of motion",
        },
        squareness={
            "urad": float(1e6 * coef["squareness"]),
            "method": f"{lsq}: the sin(2 theta) ellipse common to both directions"
            if both
            else f"{lsq}: the sin(2 theta) ellipse of one direction (includes any servo "
            "mismatch: run both directions to separate them)",
        },
        scale_mismatch={
            "ppm": float(1e6 * coef["scale"]),
            "method": f"{lsq}: the cos(2 theta) ellipse, scale of x minus scale of y "
            "(a dynamic gain difference of the axes at w = F/R reads as scale too)",
        },
        cyclic_error={
            "x_amplitude_in": float(math.hypot(coef["cyc_xs"], coef["cyc_xc"])),
            "x_pitch_in": pitches[0],
            "y_amplitude_in": float(math.hypot(coef["cyc_ys"], coef["cyc_yc"])),
            "y_pitch_in": pitches[1],
            "method": f"{lsq}: a sine of the slide position of each axis's pitch "
            f"(x pitch {how_pitch[0]}, y pitch {how_pitch[1]})",
        },
        servo_mismatch_ms=float(1e3 * coef["mismatch"] / omega) if both else math.nan,
        servo_mismatch_method=(
            f"{lsq}: the sin(2 theta) ellipse that flips with the direction, "
            f"lag of x minus lag of y at w = F/R = {omega:.4g} rad/s"
            if both
            else "not estimated: needs both directions"
        ),
    )
    count = len(runs)
    return Diagnosis(
        estimates, grids[0][0], tuple(np.split(model, count)), tuple(np.split(smooth, count))
    )
