"""What the per-axis limits allow along each piece of a blended path (issue 25).

For each piece of a :class:`~hydroservo.motion.blended_path.BlendedPath` (a line, an arc, a
corner blend or a curvature transition) this finds a speed limit V (in/s) and the path
acceleration A (in/s²) and jerk J (in/s³) that keep every axis within its limits at every
point of the piece while the speed stays at or below V. With the unit tangent t, the unit
normal n, the curvature κ and its rate κ' = dκ/ds, an axis k sees, at path speed v,
acceleration a and jerk j (Frenet):

    velocity      v t_k
    acceleration  a t_k + v² κ n_k
    jerk          (j - κ² v³) t_k + (3 κ v a + κ' v³) n_k

so with |t_k| A + V² |κ| |n_k| <= A_k and
|t_k| (J + κ² V³) + |n_k| (3 |κ| V A + |κ'| V³) <= J_k at every sampled point, no axis
leaves its limits. V is the smallest of the feed (a rapid: the axes' rapid velocities),
each axis velocity over |t_k|, the centripetal speed sqrt(share A_k / (|κ| |n_k|)) and the
curvature-rate speed (share J_k / (|κ'| |n_k|))^(1/3); where the acceleration or jerk left
over is too small to change speed, V is lowered until it is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PieceLimits", "piece_limits"]

# Share of an axis's acceleration the centripetal part may take at a piece's speed limit
# (the rest changes speed along it), and of its jerk the curvature-rate term may take; a
# piece the profile rides at its limit from end to end needs little to change speed, and
# takes the larger RIDDEN shares.
CENTRIPETAL_SHARE = 0.95
CURVATURE_JERK_SHARE = 0.8
RIDDEN_CENTRIPETAL_SHARE = 0.995
RIDDEN_CURVATURE_JERK_SHARE = 0.95
# Margin on the budgets for what falls between the sampled points.
MARGIN = 0.998
# Sampled points per piece: lines 2, blends BLEND_SAMPLES, arcs one per ARC_STEP of sweep.
BLEND_SAMPLES = 65
ARC_STEP = math.radians(2.0)
# Pieces whose points are sampled at once (bounds the memory on long programs: about
# 16 MB of temporaries at 512 blends of 65 points).
CHUNK_PIECES = 512
# codes of BINDING_NAMES (hydroservo.motion.speed_profile)
FEED, AXIS_VELOCITY, CENTRIPETAL, CURVATURE_RATE, RAPID = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class PieceLimits:
    """Per piece: its speed limit (in/s), path acceleration (in/s²) and jerk (in/s³), and
    what limits its speed (a code of ``speed_profile.BINDING_NAMES``)."""

    caps: np.ndarray
    accelerations: np.ndarray
    jerks: np.ndarray
    binding: np.ndarray


def _sample_positions(path, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """Points inside every piece lo..hi-1 (its ends included) and the piece of each
    (counted from lo)."""
    starts = path.starts[lo : hi + 1]
    lengths = np.diff(starts)
    counts = np.full(lengths.size, 2, dtype=np.int64)
    kind = path.kind[lo:hi]
    counts[kind == 2] = BLEND_SAMPLES
    arcs = kind == 1
    if np.any(arcs):
        curvature = path.evaluate(starts[:-1][arcs] + 0.5 * lengths[arcs])[4]
        sweep = lengths[arcs] * np.abs(curvature)
        counts[arcs] = np.maximum(3, np.ceil(sweep / ARC_STEP).astype(np.int64) + 1)
    piece = np.repeat(np.arange(lengths.size), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    fraction = (np.arange(piece.size) - first[piece]) / (counts[piece] - 1)
    # just inside the ends, so that each point is evaluated on its own piece
    inset = np.minimum(1e-9 * lengths[piece], 1e-12)
    s = starts[piece] + inset + fraction * (lengths[piece] - 2 * inset)
    return s, piece


def piece_limits(
    path,
    speeds,
    rapid,
    velocity,
    acceleration,
    jerk,
    rapid_velocity=None,
    ridden=None,
) -> PieceLimits:
    """The speed limit, path acceleration and jerk of each piece of a blended path.

    Parameters
    ----------
    path : BlendedPath
        The path (``starts``, ``kind``, ``evaluate``).
    speeds : array_like
        Each piece's programmed feed, in/s (after the feed override).
    rapid : array_like of bool
        Each piece is on a rapid (its speed: the axes' rapid velocities).
    velocity, acceleration, jerk : (float, float)
        Per-axis limits: in/s (on feed moves), in/s², in/s³ (jerk inf: no jerk limit).
    rapid_velocity : (float, float), optional
        Per-axis rapid velocity, in/s (default: ``velocity``).
    ridden : array_like of bool, optional
        Pieces the profile rides at their limit from end to end: their centripetal and
        curvature-rate terms may take the larger shares (``RIDDEN_*``).

    Returns
    -------
    PieceLimits
    """
    count = path.starts.size - 1
    speeds = np.broadcast_to(np.asarray(speeds, dtype=float), (count,))
    rapid = np.broadcast_to(np.asarray(rapid, dtype=bool), (count,))
    ridden = np.zeros(count, dtype=bool) if ridden is None else np.asarray(ridden, dtype=bool)
    v_axis = np.asarray(velocity, dtype=float)
    v_rapid = v_axis if rapid_velocity is None else np.asarray(rapid_velocity, dtype=float)
    parts = [
        _chunk_limits(
            path,
            lo,
            min(lo + CHUNK_PIECES, count),
            speeds,
            rapid,
            (v_axis, v_rapid, np.asarray(acceleration, dtype=float), np.asarray(jerk, float)),
            ridden,
        )
        for lo in range(0, count, CHUNK_PIECES)
    ]
    return PieceLimits(*(np.concatenate(values) for values in zip(*parts)))


def _chunk_limits(path, lo, hi, speeds, rapid, axes, ridden):
    """piece_limits of the pieces lo..hi-1: (caps, accelerations, jerks, binding)."""
    v_axis, v_rapid, a_axis, j_axis = axes
    speeds, rapid, ridden = speeds[lo:hi], rapid[lo:hi], ridden[lo:hi]
    s, piece = _sample_positions(path, lo, hi)
    _, _, tx, ty, kappa, dkappa = path.evaluate(s)
    t_abs = np.abs(np.column_stack([tx, ty]))
    n_abs = t_abs[:, ::-1]
    k_abs, dk_abs = np.abs(kappa), np.abs(dkappa)
    count = hi - lo
    first = np.concatenate([[0], np.flatnonzero(np.diff(piece)) + 1])

    def least(values: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(values, first)

    share_a = np.where(ridden, RIDDEN_CENTRIPETAL_SHARE, CENTRIPETAL_SHARE)
    share_j = np.where(ridden, RIDDEN_CURVATURE_JERK_SHARE, CURVATURE_JERK_SHARE)
    # the least share of the acceleration and jerk left to change speed
    least_a = 0.99 * (1.0 - share_a) * a_axis.min()
    least_j = 0.99 * (1.0 - share_j) * j_axis.min()
    with np.errstate(divide="ignore", invalid="ignore"):
        axis_speed = least(np.min(np.where(t_abs > 0, v_axis / t_abs, np.inf), axis=1))
        rapid_speed = least(np.min(np.where(t_abs > 0, v_rapid / t_abs, np.inf), axis=1))
        bend = k_abs[:, None] * n_abs
        reach_a = np.sqrt(share_a[piece][:, None] * a_axis / bend)
        centripetal = least(np.min(np.where(bend > 0, reach_a, np.inf), axis=1))
        turn = dk_abs[:, None] * n_abs
        reach_j = np.cbrt(share_j[piece][:, None] * j_axis / turn)
        rate = least(np.min(np.where(turn > 0, reach_j, np.inf), axis=1))
    # a rapid: at the axes' rapid velocities (its feed is the program's rapid speed only
    # where the axes have no velocity limit); a feed move at the axes' feed limits
    feed = np.where(rapid, np.minimum(rapid_speed, speeds), speeds)
    axis_speed = np.where(rapid, np.inf, axis_speed)
    candidates = np.vstack([feed, axis_speed, centripetal, rate])
    caps = candidates.min(axis=0)
    codes = np.array([FEED, AXIS_VELOCITY, CENTRIPETAL, CURVATURE_RATE])
    binding = codes[candidates.argmin(axis=0)]
    binding = np.where(rapid & (binding == FEED), RAPID, binding)
    # a line's budgets are exact; a curved piece's are sampled: a margin for between them
    margin = np.where(np.maximum.reduceat(k_abs + dk_abs, first) > 0, MARGIN, 1.0)
    accels = np.zeros(count)
    jerks = np.zeros(count)
    todo = np.arange(count)
    for _ in range(200):
        # the budgets of the pieces still to do, at their speed limits
        rows = np.flatnonzero(np.isin(piece, todo)) if todo.size < count else np.arange(s.size)
        own = piece[rows]
        starts = np.concatenate([[0], np.flatnonzero(np.diff(own)) + 1])
        v = caps[own][:, None]
        ta, na, ka, dka = t_abs[rows], n_abs[rows], k_abs[rows][:, None], dk_abs[rows][:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            # each axis's jerk left after the curvature terms (kappa' v^3 on the normal,
            # kappa^2 v^3 on the tangent), shared between the coupling 3 kappa v a of the
            # acceleration (at most half) and the path jerk
            left = j_axis - na * dka * v**3 - ta * ka**2 * v**3
            coupling = 3.0 * ka * v * na
            a_left = np.where(ta > 0, (a_axis - v**2 * ka * na) / ta, np.inf)
            a_left = np.minimum(a_left, np.where(coupling > 0, 0.5 * left / coupling, np.inf))
            a_t = np.minimum.reduceat(np.min(a_left, axis=1), starts) * margin[todo]
            a_here = np.repeat(a_t, np.diff(np.append(starts, own.size)))[:, None]
            j_left = np.where(ta > 0, (left - coupling * a_here) / ta, np.inf)
            j_t = np.minimum.reduceat(np.min(j_left, axis=1), starts) * margin[todo]
        ok = (a_t >= least_a[todo]) & (j_t >= least_j[todo])
        # a speed lowered for too little acceleration left: the centripetal part binds;
        # for too little jerk: the curvature terms
        binding[todo[~ok & (a_t < least_a[todo])]] = CENTRIPETAL
        binding[todo[~ok & (a_t >= least_a[todo])]] = CURVATURE_RATE
        accels[todo[ok]], jerks[todo[ok]] = a_t[ok], j_t[ok]
        todo = todo[~ok]
        if todo.size == 0:
            break
        caps[todo] *= 0.95
    # a piece that leaves too little at any speed (a cusp): crawl through it
    accels[todo], jerks[todo] = least_a[todo], least_j[todo]
    return caps, accels, jerks, binding
