"""The curves of G-code splines (G5, G5.1, G5.2/G5.3, G6.2) and their chains of chords.

A CNC interpolates a spline along the curve itself; the contour model holds lines and
arcs, so each curve is replaced by a chain of chords no farther than a chord tolerance
(``SPLINE_TOLERANCE``, 0.01 mil) from the curve. The curves, as LinuxCNC defines them:

- G5 (cubic): the Bezier curve of the start, start + (I, J), end + (P, Q) and the end;
- G5.1 (quadratic): the Bezier curve of the start, start + (I, J) and the end;
- G5.2 ... G5.3 (NURBS): control points (the start, then each X Y with its weight P), of
  order L (default 3), on the clamped uniform knot vector LinuxCNC builds;
- G6.2 (NURBS, La Valvo and Drago's form in LinuxCNC): control points X Y with weight R
  and knot K, order P; the knots are all K words, the last ``order`` lines give only K.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np

__all__ = [
    "SPLINE_TOLERANCE",
    "bezier",
    "chord_points",
    "clamped_uniform_knots",
    "nurbs",
]

# Largest distance between a spline and the chords that replace it, in.
SPLINE_TOLERANCE = 1e-5
# Chords of a curve at most (a runaway refinement is stopped).
MAX_CHORDS = 200_000
# Starting chords per knot span (or per curve) before refinement.
START_CHORDS = 8

Curve = Callable[[np.ndarray], np.ndarray]


def bezier(points: Sequence[tuple[float, float]]) -> Curve:
    """The Bezier curve of ``points`` (its control polygon): u in [0, 1] -> (n, 2)."""
    control = np.asarray(points, dtype=float)

    def curve(u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)[:, None]
        pts = np.broadcast_to(control, (u.shape[0], *control.shape)).copy()
        for level in range(len(control) - 1, 0, -1):  # de Casteljau
            pts = (1 - u[:, :, None]) * pts[:, :level] + u[:, :, None] * pts[:, 1 : level + 1]
        return pts[:, 0]

    return curve


def clamped_uniform_knots(count: int, order: int) -> np.ndarray:
    """LinuxCNC's knot vector for G5.2 (``nurbs_G5_knot_vector_creator``): ``order``
    zeros, then 1, 2, ..., then ``count - order + 1`` repeated ``order`` times."""
    n = count - 1
    return np.array(
        [
            0 if i < order else (i - order + 1 if i <= n else n - order + 2)
            for i in range(n + order + 1)
        ],
        dtype=float,
    )


def nurbs(
    control: Sequence[tuple[float, float]],
    weights: Sequence[float],
    knots: Sequence[float],
    order: int,
) -> tuple[Curve, float, float]:
    """A NURBS curve of ``order`` (degree ``order - 1``): the curve, and its parameter
    range (from the ``order``-th knot to the ``order``-th from the end)."""
    from scipy.interpolate import BSpline  # here: reading a program needs it only for NURBS

    ctrl = np.asarray(control, dtype=float)
    w = np.asarray(weights, dtype=float)
    t = np.asarray(knots, dtype=float)
    degree = order - 1
    homogeneous = np.column_stack([ctrl * w[:, None], w])
    spline = BSpline(t, homogeneous, degree, extrapolate=False)
    lo, hi = float(t[degree]), float(t[len(t) - order])

    def curve(u: np.ndarray) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=float), lo, hi)
        h = spline(u)
        return h[:, :2] / h[:, 2:3]

    return curve, lo, hi


def _distance_to_chords(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    n2 = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(n2 > 0, np.einsum("ij,ij->i", p - a, ab) / n2, 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.hypot(*(p - a - s[:, None] * ab).T)


def chord_points(
    curve: Curve,
    lo: float,
    hi: float,
    tolerance: float = SPLINE_TOLERANCE,
    breaks: Sequence[float] = (),
) -> np.ndarray:
    """Points of the curve from ``lo`` to ``hi`` whose chords stay within ``tolerance`` of
    it: starting from ``START_CHORDS`` chords per interval between ``breaks`` (the knots),
    a chord is halved while the curve at 1/4, 1/2 or 3/4 of its parameter lies farther
    than the tolerance from it. Returns an (n, 2) array, the ends included."""
    edges = np.unique(np.clip(np.concatenate([[lo, hi], np.asarray(breaks, float)]), lo, hi))
    u = np.unique(
        np.concatenate([np.linspace(a, b, START_CHORDS + 1) for a, b in itertools.pairwise(edges)])
    )
    while True:
        p = curve(u)
        bad = np.zeros(u.size - 1, dtype=bool)
        for f in (0.25, 0.5, 0.75):
            q = curve(u[:-1] + f * np.diff(u))
            bad |= _distance_to_chords(q, p[:-1], p[1:]) > tolerance
        if not bad.any() or u.size > MAX_CHORDS:
            return p
        mids = 0.5 * (u[:-1] + u[1:])[bad]
        u = np.sort(np.concatenate([u, mids]))
