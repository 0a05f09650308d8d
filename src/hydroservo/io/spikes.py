"""Isolated spikes in a sampled signal: the outliers of a measurement.

A spike is one sample far off the smooth curve through its neighbours while those
neighbours agree with that curve. Each sample is judged against the least-squares cubic
through its ``NEIGHBOURS`` nearest samples (three either side; at the ends the nearest
six), at the samples' own times, so uneven sampling and gaps are judged as they are. A
sample is a spike when

- it lies more than ``SIGMAS`` noise levels (the noise of the prediction included) and
  the ``floor`` off the cubic, and
- its neighbours agree with their cubic: none lies further off it than ``AGREEMENT`` of
  the sample's own distance or ``AGREEING_SIGMAS`` noise levels.

The second test is what tells a glitch from a fast feature of the signal: a sample at a
step, a sharp transient (a pressure jump at a friction reversal logged at 1 kHz) or a
curve sampled too coarsely to be smooth between samples lies far off a curve through its
neighbours too, but there the neighbours disagree with any smooth curve as much. Such a
sample is the signal, which the simulation read at the same times reproduces; it is not
left out.

A spike also pulls the cubics of its neighbours, so only the largest of those within
three samples of each other is taken at a time, and the search runs again without it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["isolated_spikes", "SIGMAS", "NEIGHBOURS"]

SIGMAS = 8.0
NEIGHBOURS = 6  # the samples the cubic of a sample is fitted to (itself left out)
DEGREE = 3
AGREEMENT = 0.25  # the neighbours' largest distance from their cubic, of the sample's own
AGREEING_SIGMAS = 4.0


def _windows(n: int, positions: np.ndarray) -> np.ndarray:
    """For each of ``positions``, the ``NEIGHBOURS`` nearest other positions of ``n``:
    (len(positions), NEIGHBOURS)."""
    half = NEIGHBOURS // 2
    start = np.clip(positions - half, 0, n - NEIGHBOURS - 1)
    window = start[:, None] + np.arange(NEIGHBOURS + 1)
    keep = window != positions[:, None]
    return window[keep].reshape(positions.size, NEIGHBOURS)


def _one_sided(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each sample's distance from the straight line through its two neighbours on the
    left, and from the one through its two on the right (NaN where there are none)."""
    left = np.full(v.shape, np.nan)
    right = np.full(v.shape, np.nan)
    with np.errstate(all="ignore"):
        slope = np.diff(v) / np.diff(t)
        left[2:] = v[2:] - (v[1:-1] + slope[:-1] * (t[2:] - t[1:-1]))
        right[:-2] = v[:-2] - (v[1:-1] + slope[1:] * (t[:-2] - t[1:-1]))
    return left, right


def _cubic_misfits(t: np.ndarray, v: np.ndarray, positions: np.ndarray, sigma: np.ndarray):
    """At ``positions``: the sample's distance from the cubic through its neighbours,
    that distance's noise (the sample's ``sigma`` and the cubic's), and the neighbours'
    largest distance from their cubic."""
    near = _windows(t.size, positions)
    scale = 0.5 * (t[near[:, -1]] - t[near[:, 0]])
    u = (t[near] - t[positions][:, None]) / scale[:, None]
    a = u[:, :, None] ** np.arange(DEGREE + 1)  # (m, NEIGHBOURS, DEGREE + 1)
    with np.errstate(all="ignore"):
        inverse = np.linalg.inv(np.einsum("mij,mik->mjk", a, a))
    coefficients = np.einsum("mjk,mik,mi->mj", inverse, a, v[near])
    fitted = np.einsum("mij,mj->mi", a, coefficients)
    distance = v[positions] - coefficients[:, 0]
    noise = np.sqrt(1.0 + np.maximum(inverse[:, 0, 0], 0.0)) * sigma[positions]
    return distance, noise, np.abs(v[near] - fitted).max(axis=1)


def _spikes(t: np.ndarray, v: np.ndarray, sigma: np.ndarray, floor: float) -> np.ndarray:
    """One pass: the positions of the spikes (the largest within ``NEIGHBOURS // 2``
    positions of each other)."""
    least = np.maximum(SIGMAS * sigma, floor)
    left, right = _one_sided(t, v)
    # a spike lies off the lines of both sides, to the same side, by half its size or
    # more (a step or a kink lies on one of them): a cheap screen before the cubics
    both = np.isfinite(left) & np.isfinite(right)
    off = np.where(
        both,
        (np.sign(left) == np.sign(right)) & (np.minimum(np.abs(left), np.abs(right)) > least / 2),
        np.fmax(np.abs(left), np.abs(right)) > least / 2,
    )
    positions = np.flatnonzero(off)
    if positions.size == 0:
        return positions
    distance, noise, scatter = _cubic_misfits(t, v, positions, sigma)
    size = np.abs(distance)
    sides = np.fmin(np.abs(left[positions]), np.abs(right[positions]))
    sides = np.where(np.isfinite(sides), sides, np.fmax(np.abs(left), np.abs(right))[positions])
    spike = (
        (size > SIGMAS * noise)
        & (size > floor)
        & (scatter <= np.maximum(AGREEMENT * size, AGREEING_SIGMAS * sigma[positions]))
        & (sides >= 0.5 * size)
    )
    positions, size = positions[spike], size[spike]
    # of spikes within NEIGHBOURS // 2 of each other, the largest
    keep = np.ones(positions.size, dtype=bool)
    for shift in range(1, NEIGHBOURS // 2 + 1):
        close = positions[shift:] - positions[:-shift] <= NEIGHBOURS // 2
        keep[:-shift] &= ~(close & (size[shift:] > size[:-shift]))
        keep[shift:] &= ~(close & (size[:-shift] >= size[shift:]))
    return positions[keep]


def isolated_spikes(
    t: np.ndarray,
    v: np.ndarray,
    sigma: float | np.ndarray,
    floor: float = 0.0,
    most: int | None = None,
) -> np.ndarray:
    """The rows of a signal's isolated spikes (see the module's description).

    Parameters
    ----------
    t, v : ndarray
        Times (increasing) and samples; NaN samples are skipped.
    sigma : float or ndarray
        The noise level of a sample, or of each (the signal's unit).
    floor : float
        A spike is at least this far off its neighbours' curve, whatever the noise.
    most : int, optional
        Stop once more than this many are found (the caller refuses the signal then).

    Returns
    -------
    ndarray of int
        Rows of ``v``, sorted.
    """
    sigma = np.broadcast_to(np.asarray(sigma, dtype=float), v.shape)
    rows = np.flatnonzero(np.isfinite(v))
    found: list[np.ndarray] = []
    total = 0
    while rows.size > NEIGHBOURS + 1 and (most is None or total <= most):
        spike = _spikes(t[rows], v[rows], sigma[rows], floor)
        if spike.size == 0:
            break
        found.append(rows[spike])
        total += spike.size
        rows = np.delete(rows, spike)
    return np.sort(np.concatenate(found)) if found else np.empty(0, dtype=np.int64)
