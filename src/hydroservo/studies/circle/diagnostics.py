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

and, with ``extended`` (the fault analysis, :mod:`.faults`)::

    lateral play px, py       -d px/2 (|sin theta| - 2/pi) + d py/2 (|cos theta| - 2/pi)
    straightness (a bow)      -Sx/4 sin(3 theta) + Sy/4 cos(3 theta)

(lateral play: at its reversal an axis's slide shifts by its play across its own motion,
x's in y, y's in x; straightness: the bow S (1 - (x/R)^2) of x's path in y, and y's in x,
S peak to valley over the test's diameter; both less what the mean radius and the centre
take).

with w = F/R. One direction alone cannot tell squareness from servo mismatch: its
sin(2 theta) term is reported as squareness (and said so), the mismatch is not estimated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydroservo.studies.circle.reversals import SPIKE_SEARCH_DEG, spike_zones
from hydroservo.studies.circle.runs import GRID_STEP_DEG, CircleRun

__all__ = ["CYCLIC_SAMPLES", "Diagnosis", "diagnose", "PITCH_SCAN", "shortest_pitch"]

# Without a known pitch the cyclic error is looked for over these pitches (fractions of
# R, geometric steps of 1 %, then refined): at least four periods over the diameter, at most 1/60 R
# (twenty grid steps a period where the axis moves fastest).
PITCH_SCAN = (1.0 / 60.0, 0.5, 0.01)
# With data further apart than the grid, a pitch needs this many samples a period where the
# slide moves fastest (R times the spacing per sample) to be looked for.
CYCLIC_SAMPLES = 8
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
        The same without the backlash steps.
    baselines : tuple of dict
        Per run, ``{"x": ..., "y": ...}``: the fit without that axis's backlash step (the
        baseline of the steps and spikes at that axis's reversals).
    fit : dict or None
        With ``extended``: the least squares itself, for :mod:`.faults`: ``names`` (the
        columns), ``coef`` (their values), ``matrix`` (the columns on the stacked grids of
        the runs), ``keep`` (the samples fitted), ``observed`` (the stacked radial
        deviation, in) and ``pitches`` (in).
    """

    estimates: dict
    angles: np.ndarray
    fitted: tuple
    smooth: tuple
    baselines: tuple
    fit: dict | None = None


def _columns(run: CircleRun, angles: np.ndarray, extended: bool = False):
    """Base columns of one run (name -> values); with ``extended`` lateral play and
    straightness too."""
    d, radius = run.turn, run.radius_in
    c, s = np.cos(angles), np.sin(angles)
    columns = {
        "scale": 0.5 * radius * np.cos(2 * angles),
        "squareness": 0.5 * radius * np.sin(2 * angles),
        "mismatch": d * 0.5 * radius * np.sin(2 * angles),
        "backlash_x": d * 0.5 * np.sign(s) * c,
        "backlash_y": -d * 0.5 * np.sign(c) * s,
    }
    if extended:
        columns.update(
            lateral_x=-d * 0.5 * (np.abs(s) - 2 / math.pi),
            lateral_y=d * 0.5 * (np.abs(c) - 2 / math.pi),
            straight_x=-0.25 * np.sin(3 * angles),
            straight_y=0.25 * np.cos(3 * angles),
        )
    return columns, (np.ones_like(angles), c, s)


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


class _LeastSquares:
    """The diagnostics' least squares over the samples ``keep`` (a mask of the stacked
    grids). The columns that do not depend on the cyclic pitches (the common ones, then
    each run's own mean radius and centre offset) are built and reduced once; a fit for
    given pitches adds only the cyclic columns."""

    def __init__(self, runs, grids, keep, extended=False):
        self.runs, self.grids, self.keep = runs, grids, keep
        count = len(runs)
        blocks, owns, own_names = [], [], []
        for i, (run, (angles, _)) in enumerate(zip(runs, grids)):
            common, (one, c, s) = _columns(run, angles, extended)
            if count == 1:
                del common["mismatch"]
            self.common_names = list(common)
            own = {"c0": one, "cx": c, "cy": s}
            own_names += [f"{k}_{i}" for k in own]
            owns.append(list(own.values()))
            blocks.append(list(common.values()))
        rows = []
        for i, (block, (angles, _)) in enumerate(zip(blocks, grids)):
            zero = np.zeros_like(angles)
            rows.append(
                np.column_stack(
                    [*block, *(col if r == i else zero for r in range(count) for col in owns[r])]
                )
            )
        self.fixed = np.vstack(rows)
        self.names = self.common_names + own_names
        self.observed = np.concatenate([dr for _, dr in grids])
        fk = self.fixed[keep]
        self.fixed_kept, self.observed_kept = fk, self.observed[keep]
        self.gram, self.projection = fk.T @ fk, fk.T @ self.observed_kept

    def _cyclic(self, pitches):
        """The cyclic columns of the axes whose pitch is given, and their names."""
        parts = [
            _cyclic_columns(run.radius_in, angles, *pitches)
            for run, (angles, _) in zip(self.runs, self.grids)
        ]
        names = list(parts[0])
        if not names:
            return np.zeros((self.observed.size, 0)), []
        return np.vstack([np.column_stack(list(p.values())) for p in parts]), names

    def matrix(self, pitches):
        """Every column on the stacked grids (all samples, kept or not) and their names."""
        cyclic, cyclic_names = self._cyclic(pitches)
        return np.hstack([self.fixed, cyclic]), self.names + cyclic_names

    def fit(self, pitches):
        """The coefficients (by name), the residual sum of squares, the fit everywhere,
        its smooth part (no backlash steps) and the fit without each axis's step
        ({"x": ..., "y": ...})."""
        cyclic, cyclic_names = self._cyclic(pitches)
        ck = cyclic[self.keep]
        cross = self.fixed_kept.T @ ck
        gram = np.block([[self.gram, cross], [cross.T, ck.T @ ck]])
        projection = np.concatenate([self.projection, ck.T @ self.observed_kept])
        # the normal equations (tens of columns, thousands of rows), the columns scaled to
        # one norm, solved as least squares
        norm = np.sqrt(np.diag(gram))
        norm[norm == 0] = 1.0
        scaled, *_ = np.linalg.lstsq(gram / np.outer(norm, norm), projection / norm, rcond=None)
        coef = scaled / norm
        fixed_coef, cyclic_coef = coef[: self.fixed.shape[1]], coef[self.fixed.shape[1] :]
        residual = self.observed_kept - self.fixed_kept @ fixed_coef - ck @ cyclic_coef
        model = self.fixed @ fixed_coef + cyclic @ cyclic_coef
        names = self.names + cyclic_names
        without = {}
        for axis in ("x", "y"):
            k = self.names.index(f"backlash_{axis}")
            without[axis] = model - self.fixed[:, k] * fixed_coef[k]
        smooth = without["x"] + without["y"] - model
        return dict(zip(names, coef)), float(residual @ residual), model, smooth, without


def _outliers_left_out(residual: np.ndarray, among: np.ndarray) -> np.ndarray:
    """The samples to fit: those within ``OUTLIER_SPREADS`` robust spreads (1.4826 x the
    median absolute deviation, over the samples ``among``) of the residual's median."""
    centre = np.median(residual[among])
    spread = 1.4826 * np.median(np.abs(residual[among] - centre))
    return np.abs(residual - centre) <= OUTLIER_SPREADS * spread + 1e-15


def shortest_pitch(radius_in: float, spacing_deg: float) -> float:
    """The shortest cyclic-error pitch (in) looked for: ``PITCH_SCAN``'s, or
    ``CYCLIC_SAMPLES`` samples a period where the slide moves fastest when the data are
    further apart than the grid (a shorter pitch would alias)."""
    step = math.radians(max(spacing_deg, GRID_STEP_DEG))
    return max(PITCH_SCAN[0] * radius_in, CYCLIC_SAMPLES * radius_in * step)


def _scan_pitch(runs, grids, residual, keep, axis: str) -> float:
    """The pitch (in) whose cyclic columns of ``axis`` take the most out of the residual
    (a scan in geometric steps over ``PITCH_SCAN``, from ``shortest_pitch``, all pitches
    at once)."""
    radius = runs[0].radius_in
    _, high, ratio = PITCH_SCAN
    low = shortest_pitch(radius, max(run.spacing_deg for run in runs)) / radius
    pitches = radius * np.exp(np.arange(math.log(low), math.log(high), math.log1p(ratio)))
    # every run is on the same grid: one set of columns, each run's kept samples weighted
    # in (every other grid point is enough to find the pitch)
    angles = grids[0][0][::2]
    lever = np.cos(angles) if axis == "x" else np.sin(angles)
    position = radius * lever
    kept = [k[::2] for k in np.split(keep, len(runs))]
    w2 = sum(lever * lever * k for k in kept)
    weighted = sum(lever * k * r[::2] for k, r in zip(kept, np.split(residual, len(runs))))
    phase = np.exp(1j * np.outer(2 * math.pi / pitches, position))  # e^(i k x)
    # per pitch: the 2x2 Gram matrix of (sin kx, cos kx) * lever and the projections
    e2 = (phase * phase) @ w2  # sum w2 e^(2ikx)
    total = w2.sum()
    ss, cc, sc = 0.5 * (total - e2.real), 0.5 * (total + e2.real), 0.5 * e2.imag
    proj = phase @ weighted
    ps, pc = proj.imag, proj.real
    det = ss * cc - sc * sc
    gain = (cc * ps * ps - 2 * sc * ps * pc + ss * pc * pc) / np.where(det > 0, det, np.inf)
    return float(pitches[int(np.argmax(gain))])


def _refined_pitch(problem: _LeastSquares, pitches: list[float], axis: int) -> float:
    """The pitch of one axis that minimises the whole fit's residual, near the scan's."""
    from scipy.optimize import minimize_scalar

    def cost(log_pitch):
        trial = list(pitches)
        trial[axis] = math.exp(log_pitch)
        return problem.fit(tuple(trial))[1]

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
    extended: bool = False,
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
    extended : bool
        Fit lateral play and straightness too (estimates ``lateral_play`` and
        ``straightness``, in) and keep the least squares in ``Diagnosis.fit``; False: the
        ballbar diagnostics as ``circle`` reports them.

    Returns
    -------
    Diagnosis
    """
    grids = [run.on_grid(GRID_STEP_DEG) for run in runs]
    radius = runs[0].radius_in
    observed = np.concatenate([dr for _, dr in grids])
    # the spikes' zones are left out (their tails would pass for ellipses, cyclic errors or
    # steps), then the samples that stand out from the fit
    calm = ~np.concatenate([spike_zones(run, angles) for run, (angles, _) in zip(runs, grids)])
    residual = observed - _LeastSquares(runs, grids, calm, extended).fit(pitch_in)[2]
    keep = calm & _outliers_left_out(residual, calm)
    problem = _LeastSquares(runs, grids, keep, extended)
    pitches = list(pitch_in)
    shortest = shortest_pitch(radius, max(run.spacing_deg for run in runs))
    scanned = shortest < PITCH_SCAN[1] * radius  # else the samples are too far apart
    for axis, known in enumerate(pitch_in):  # one axis at a time, the other's fitted
        if not known and scanned:
            residual = observed - problem.fit(tuple(pitches))[2]
            pitches[axis] = _scan_pitch(runs, grids, residual, keep, "xy"[axis])
            pitches[axis] = _refined_pitch(problem, pitches, axis)
    if not any(pitch_in) and scanned:  # x again, now with y's cyclic error fitted
        pitches[0] = _refined_pitch(problem, pitches, 0)
    keep = calm & _outliers_left_out(observed - problem.fit(tuple(pitches))[2], calm)
    final = _LeastSquares(runs, grids, keep, extended)
    coef, _, model, smooth, without = final.fit(tuple(pitches))
    both = len(runs) == 2
    omega = feed_in_per_min / 60.0 / radius
    how_pitch = [
        "given"
        if given
        else f"scanned {shortest:.3g}..{PITCH_SCAN[1] * radius:.3g} in"
        if scanned
        else f"not looked for: the samples are too far apart for a pitch under {shortest:.3g} in"
        for given in pitch_in
    ]

    def amplitude(axis):
        if f"cyc_{axis}s" not in coef:
            return math.nan
        return float(math.hypot(coef[f"cyc_{axis}s"], coef[f"cyc_{axis}c"]))

    lsq = (
        f"linear least squares of the radial deviation of "
        f"{'both directions' if both else 'one direction'} on a {GRID_STEP_DEG:g} deg grid "
        f"({np.count_nonzero(~calm)} of {keep.size} points, the {SPIKE_SEARCH_DEG:g} deg after "
        f"each reversal where a spike may be, and {np.count_nonzero(calm & ~keep)} more over "
        f"{OUTLIER_SPREADS:g} robust spreads off the fit, left out)"
    )
    estimates = dict(
        backlash={
            "x_in": float(coef["backlash_x"]),
            "y_in": float(coef["backlash_y"]),
            "method": f"{lsq}: the lost motion of each axis as the ballbar sees it, the "
            "radial step at the axis's reversals (half of it either side, the sign following "
            "the direction of motion), > 0 outward; not a gear gap in the drive: a position "
            "loop closed on the slide takes most of that up, and what the tool still loses "
            "at the reversal is this",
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
            "x_amplitude_in": amplitude("x"),
            "x_pitch_in": pitches[0],
            "y_amplitude_in": amplitude("y"),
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
    fit = None
    if extended:
        estimates.update(_extended_estimates(coef, lsq))
        matrix, names = final.matrix(tuple(pitches))
        fit = dict(
            names=names,
            coef=np.array([coef[n] for n in names]),
            matrix=matrix,
            keep=keep,
            observed=observed,
            pitches=tuple(pitches),
        )
    count = len(runs)
    parts = {axis: np.split(values, count) for axis, values in without.items()}
    return Diagnosis(
        estimates,
        grids[0][0],
        tuple(np.split(model, count)),
        tuple(np.split(smooth, count)),
        tuple({axis: parts[axis][i] for axis in parts} for i in range(count)),
        fit,
    )


def _extended_estimates(coef: dict, lsq: str) -> dict:
    """The lateral play and straightness of an extended fit (in, per axis)."""
    what = {
        ("lateral_play", "lateral"): "the shift of each axis's slide across its own motion "
        "at its reversals (x's in y, y's in x), the radial |sin theta| (|cos theta|) shape "
        "it gives, whose sign follows the direction",
        ("straightness", "straight"): "a simple bow of each axis's path (x's in y, y's in x), "
        "peak to valley over the test's diameter: the three-lobed sin(3 theta) "
        "(cos(3 theta)) shape, the same both ways",
    }
    return {
        name: {
            "x_in": float(coef[f"{column}_x"]),
            "y_in": float(coef[f"{column}_y"]),
            "method": f"{lsq}: {text}",
        }
        for (name, column), text in what.items()
    }
