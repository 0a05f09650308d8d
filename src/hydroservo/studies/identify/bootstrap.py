"""Bootstrap intervals of the fitted values (``identify --bootstrap N``).

A block bootstrap of the residuals: each signal's weighted residuals at the optimum
(centred) are resampled in blocks long enough to carry their correlation (a circular
moving-block bootstrap, the block ``BLOCK_FACTOR (1 + rho) / (1 - rho)`` samples for a
lag-one autocorrelation ``rho``: the AR(1) correlation length, twice), which makes new
data ``simulated(optimum) - resampled residuals``; each is fitted again from the
optimum. The residuals of such data at any ``theta`` are the fit's own plus the
resampled ones' difference from the residuals at the optimum, so no measurement is
rebuilt: the refit calls the fit's residual function (:meth:`.fit.Fit.residuals`, one
simulation per call). Each refit is a few chord (Gauss-Newton) steps on the Jacobian at
the optimum (the first from the residuals already known, free; then
``BOOTSTRAP_ITERATIONS`` steps, one simulation each), the best point kept.

The intervals are the 2.5 and 97.5 % quantiles of the refitted values' logarithms for
``PERCENTILE_SAMPLES`` refits or more; with fewer, the optimum plus or minus ``Z_95``
standard deviations of them, within the bounds (quantiles of a few dozen values are
themselves too uncertain). A value the data do not determine (an infinite variance at
the optimum) has no bootstrap interval either: the chord steps cannot move it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from hydroservo.io.options import MAX_BOOTSTRAP
from hydroservo.studies.identify.lag import Z_95

__all__ = [
    "block_bootstrap",
    "bootstrap_fit",
    "block_length",
    "BOOTSTRAP_ITERATIONS",
    "PERCENTILE_SAMPLES",
    "MAX_BOOTSTRAP",
]

BOOTSTRAP_ITERATIONS = 2  # chord steps of a refit, one simulation each
PERCENTILE_SAMPLES = 100  # refits from which the quantiles are the interval
BLOCK_FACTOR = 2.0
SINGULAR = 1e-8  # as the fit's: a singular value below this fraction of the largest is none


def block_length(r: np.ndarray) -> int:
    """A block long enough for a residual sequence's correlation: ``BLOCK_FACTOR (1 +
    rho) / (1 - rho)`` of its lag-one autocorrelation ``rho`` (1 for rho <= 0), at most a
    quarter of the sequence."""
    n = r.size
    if n < 8:
        return 1
    c = r - r.mean()
    d = float(c @ c)
    rho = float(c[1:] @ c[:-1]) / d if d > 0 else 0.0
    length = BLOCK_FACTOR * (1 + rho) / (1 - rho) if 0 < rho < 1 else 1.0
    return int(max(1, min(math.ceil(length), n // 4)))


def _resampled(r: np.ndarray, length: int, rng: np.random.Generator) -> np.ndarray:
    """One circular moving-block resample of ``r`` (its own length)."""
    n = r.size
    count = -(-n // length)
    starts = rng.integers(0, n, count)
    index = (starts[:, None] + np.arange(length)[None, :]).ravel()[:n] % n
    return r[index]


def block_bootstrap(
    residual_fn: Callable[[np.ndarray], np.ndarray],
    theta: np.ndarray,
    residuals: np.ndarray,
    jacobian: np.ndarray,
    parts: Sequence[slice],
    low: np.ndarray,
    high: np.ndarray,
    samples: int,
    seed: int | None = 0,
    iterations: int = BOOTSTRAP_ITERATIONS,
    progress=None,
) -> dict:
    """Refit ``samples`` block-bootstrap resamples of the residuals (the module's
    description).

    Parameters
    ----------
    residual_fn : callable
        The weighted residuals at a point (one simulation).
    theta, residuals, jacobian : ndarray
        The optimum, the residuals and their Jacobian there.
    parts : sequence of slice
        Each signal's residuals (in time order), resampled on their own.
    low, high : ndarray
        The bounds.
    samples : int
        Refits.
    seed : int, optional
    iterations : int
        Chord steps of each refit (each one call of ``residual_fn``).
    progress : callable, optional
        Called after each refit (a :class:`hydroservo.progress.Reporter`).

    Returns
    -------
    dict
        ``thetas`` (samples, p), ``ci95`` (per parameter, of the logarithms), ``sd``
        (of the logarithms), ``method`` ("percentile" or "normal"), ``block_lengths``
        (per part), ``samples``, ``iterations``, ``simulations``.
    """
    rng = np.random.default_rng(seed)
    centred = residuals.copy()
    lengths = []
    for part in parts:
        centred[part] -= centred[part].mean() if centred[part].size else 0.0
        lengths.append(block_length(centred[part]))
    _u, sv, vt = np.linalg.svd(jacobian, full_matrices=False)
    keep = sv > sv.max(initial=0.0) * SINGULAR
    pinv = (vt[keep].T / sv[keep]) @ _u[:, keep].T
    thetas = np.empty((samples, theta.size))
    calls = 0
    for b in range(samples):
        drawn = residuals.copy()
        for part, length in zip(parts, lengths):
            drawn[part] = _resampled(centred[part], length, rng)
        shift = drawn - residuals
        r = residuals + shift
        point, best_point, best = theta, theta, float(r @ r)
        for _ in range(iterations):
            point = np.clip(point - pinv @ r, low, high)
            r = residual_fn(point) + shift
            calls += 1
            cost = float(r @ r)
            if cost < best:
                best_point, best = point, cost
        thetas[b] = best_point
        if progress is not None:
            progress(best=best)
    sd = thetas.std(axis=0, ddof=1) if samples > 1 else np.full(theta.size, math.nan)
    if samples >= PERCENTILE_SAMPLES:
        lo, hi = np.quantile(thetas, [0.025, 0.975], axis=0)
        method = "percentile"
    else:
        lo, hi = np.maximum(theta - Z_95 * sd, low), np.minimum(theta + Z_95 * sd, high)
        method = "normal"
    return {
        "thetas": thetas,
        "ci95": list(zip(lo.tolist(), hi.tolist())),
        "sd": sd.tolist(),
        "method": method,
        "block_lengths": lengths,
        "samples": samples,
        "iterations": iterations,
        "simulations": calls,
    }


def bootstrap_fit(problem, found: dict, samples: int, seed: int | None = 0, progress=None):
    """The block bootstrap of a fit (:class:`.fit.Fit` and the found optimum), its
    intervals as values.

    Returns
    -------
    dict
        ``samples``, ``method``, ``iterations``, ``simulations``, ``block_lengths``,
        and per parameter name ``intervals``: ``{"ci95": [lo, hi], "sd_log": ...}``
        (None where the fit does not determine it).
    """
    from hydroservo.progress import Reporter
    from hydroservo.studies.identify.checks import segments

    parts = [part for _n, _name, part in segments(problem)]
    notify = Reporter(progress, total=samples, stage="bootstrap")
    result = block_bootstrap(
        problem.residuals,
        found["theta"],
        found["residuals"],
        found["jacobian"],
        parts,
        problem.low,
        problem.high,
        samples,
        seed,
        progress=notify,
    )
    intervals = {}
    for i, p in enumerate(problem.parameters):
        if not math.isfinite(found["cov"][i, i]):
            intervals[p.name] = None
            continue
        lo, hi = result["ci95"][i]
        intervals[p.name] = {"ci95": [math.exp(lo), math.exp(hi)], "sd_log": result["sd"][i]}
    return {
        "samples": samples,
        "method": result["method"],
        "iterations": result["iterations"],
        "simulations": result["simulations"],
        "block_lengths": result["block_lengths"],
        "intervals": intervals,
    }
