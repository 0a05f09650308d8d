"""The blended path of the planner (issue 25): a planar curve with continuous curvature (G2).

:func:`blend_path` replaces each corner of a contour, and each tangent join where the
curvature steps (a line meeting an arc, arcs of other radii or directions), by a quintic
Bezier G2 Hermite blend (Sencer; Beudaert): it leaves one segment ``ell`` before the join
and joins the next one ``ell`` after it, matching position, unit tangent and signed
curvature at both ends. Corners take the largest ``ell`` their tolerance (G64 P) allows,
measured on the blend; curvature transitions take the length that keeps the jerk's
curvature-rate term ``v^3 dkappa/ds`` near 2/3 of the budget. Joins where the motion stops
keep their corner. Runs of short lines that approximate a curve (CAM output) are replaced
by one G2 curve through their vertices, quintic spans of the same kind as the blends
(:mod:`hydroservo.motion.polyline_smoothing`), so that the curvature along them follows the
curve's instead of stepping 0 -> peak -> 0 at every line.

:class:`BlendedPath` holds the pieces (lines, arcs, blends) in numpy arrays and evaluates
them exactly by arc length, vectorized: position, unit tangent, signed curvature and its
rate. A blend maps arc length to its Bezier parameter by Gauss-Legendre panels and
Newton's method, to ~1e-15 in and smoothly, because the planner's command table is
differentiated three times at 1 ms.

Units: lengths in in, speeds in in/s, jerk in in/s^3, curvature in 1/in (left turns
positive), its rate in 1/in^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.motion.contour import Contour
from hydroservo.motion.polyline_smoothing import (
    SMOOTHING_PASSES,
    Spans,
    hermite_control,
    run_joins,
    runs_of,
    smooth_runs,
)
from hydroservo.motion.segments import ARC, GEO, GEO_COLUMNS

__all__ = [
    "SHAPE_ALPHA",
    "SHAPE_BETA",
    "SHAPE_TURNS",
    "TRANSITION_SHAPE",
    "BlendedPath",
    "blend_path",
]

# Shape ratios of a blend, as fractions of its half-length ell: P1 = P0 + alpha ell T0,
# P2 = P1 + beta ell T0 + gamma N0 (and the mirror at the end), interpolated linearly in
# the turn between the best of a grid on symmetric line-line corners of 90 and 144 deg at
# a given deviation (benchmarks/blend_shapes.py), held outside them.
SHAPE_TURNS = (90.0, 144.0)  # deg
SHAPE_ALPHA = (0.40, 0.30)
SHAPE_BETA = (0.30, 0.15)
# The shape ratios of a curvature transition (a tangent join): of the same grid on a line
# meeting an arc, the one with the lowest peak curvature rate, 1.49 |delta kappa| / ell,
# whose curvature does not overshoot the arc's ((0.40, 0.40) peaks at 1.125 but overshoots
# by 8 %, which costs 4 % of the speed where the centripetal limit binds on the arc).
TRANSITION_SHAPE = (0.40, 0.45)
# A transition's half-length per |delta kappa| v^3 / jerk: its curvature-rate term
# v^3 dkappa/ds peaks at 1.49 / TRANSITION_LENGTH = 0.75 of the jerk.
TRANSITION_LENGTH = 2.0
# Two tangents differing by more than this (no unit, |T1 - T0|) make a corner.
CORNER_TANGENT = 1e-9
# Two curvatures differing by more than this relative (of the larger, 1/in) step.
CURVATURE_STEP = 1e-9
# A turn within this of 180 deg (rad) is a reversal: kept sharp, a forced stop.
REVERSAL_MARGIN = 1e-3
# The shortest blend half-length, in; shorter: the corner is kept sharp (a forced stop).
ELL_MIN = 1e-9
# The shortest curvature transition, in (a transition at low speed).
TRANSITION_MIN = 1e-5
# A blend's half-length is at most this fraction of each neighbouring segment.
SEGMENT_SHARE = 0.45
# A blend's half-length on an arc is at most this much of the arc's turning, rad (times R).
ARC_TURN = math.pi / 4
# The fraction of the tolerance a corner's blend aims at (the rest: the measure's margin).
TOLERANCE_TARGET = 0.995
# Gauss-Legendre panels per blend (equal in the Bezier parameter) and nodes per panel.
PANELS = 8
NODES = 10
# Newton steps of the arc-length map from a cubic Hermite first guess (two reach 1e-16 in
# on the star, the lines-and-arcs program and an S-curve of arcs; one 8e-12 in).
NEWTON_STEPS = 2
# Samples of a blend when its deviation is measured, and of the refinement at its peak.
DEVIATION_SAMPLES = 96
REFINE_SAMPLES = 24

LINE_PIECE, ARC_PIECE, BLEND_PIECE = 0, 1, 2
_GL_X, _GL_W = np.polynomial.legendre.leggauss(NODES)
# Bernstein (degree 5) to power basis: coefficient k of B(u) = sum_j M[k, j] P_j.
_BERNSTEIN = np.array(
    [
        [1, 0, 0, 0, 0, 0],
        [-5, 5, 0, 0, 0, 0],
        [10, -20, 10, 0, 0, 0],
        [-10, 30, -30, 10, 0, 0],
        [5, -20, 30, -20, 5, 0],
        [-1, 5, -10, 10, -5, 1],
    ],
    dtype=float,
)


# --- the program's segments as arrays -----------------------------------------------------
@dataclass(frozen=True)
class _Segments:
    """The contour's segments as arrays (one entry each): kind 0 line / 1 arc, start point
    (in), line direction, arc centre (in), radius (in), orient (+1 ccw), start angle and
    sweep (rad), length (in), signed curvature (1/in)."""

    kind: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    radius: np.ndarray
    orient: np.ndarray
    a0: np.ndarray
    sweep: np.ndarray
    length: np.ndarray
    kappa: np.ndarray

    @classmethod
    def of(cls, contour: Contour) -> _Segments:
        """The arrays from each segment's own row of the geometry table (columns GEO)."""
        g = np.array([seg.geometry_row() for seg in contour.segments]).reshape(-1, GEO_COLUMNS)
        arc = g[:, GEO["KIND"]] == ARC
        radius = np.where(arc, g[:, GEO["R"]], 0.0)
        orient = np.where(arc, g[:, GEO["ORIENT"]], 0.0)
        return cls(
            kind=arc.astype(np.int8),
            **{k: g[:, GEO[c]] for k, c in (("sx", "SX"), ("sy", "SY"), ("ux", "TSX"),
                                            ("uy", "TSY"), ("cx", "CX"), ("cy", "CY"),
                                            ("a0", "A0"), ("sweep", "SWEEP"), ("length", "LEN"))},
            radius=radius,
            orient=orient,
            kappa=np.divide(orient, radius, out=np.zeros_like(radius), where=arc),
        )  # fmt: skip

    def frame(self, i: np.ndarray, s: np.ndarray):
        """Point, unit tangent and curvature of segments ``i`` at distances ``s`` (in)."""
        arc = self.kind[i] == 1
        ang = self.a0[i] + self.orient[i] * s / np.where(arc, self.radius[i], 1.0)
        x = np.where(arc, self.cx[i] + self.radius[i] * np.cos(ang), self.sx[i] + self.ux[i] * s)
        y = np.where(arc, self.cy[i] + self.radius[i] * np.sin(ang), self.sy[i] + self.uy[i] * s)
        tx = np.where(arc, -self.orient[i] * np.sin(ang), self.ux[i])
        ty = np.where(arc, self.orient[i] * np.cos(ang), self.uy[i])
        return x, y, tx, ty, self.kappa[i]

    def distance(self, i: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance (in) of points ``x, y`` (shape (J, K)) from segments ``i`` (shape (J,)),
        each a finite line segment or arc."""
        g = {k: getattr(self, k)[i][:, None] for k in self.__dataclass_fields__}
        dx, dy = x - g["sx"], y - g["sy"]
        along = np.clip(dx * g["ux"] + dy * g["uy"], 0.0, g["length"])
        line = np.hypot(dx - along * g["ux"], dy - along * g["uy"])
        rx, ry = x - g["cx"], y - g["cy"]
        delta = ((np.arctan2(ry, rx) - g["a0"]) * g["orient"]) % (2 * math.pi)
        on_arc = np.abs(np.hypot(rx, ry) - g["radius"])
        ex = g["cx"] + g["radius"] * np.cos(g["a0"] + g["orient"] * g["sweep"])
        ey = g["cy"] + g["radius"] * np.sin(g["a0"] + g["orient"] * g["sweep"])
        ends = np.minimum(np.hypot(dx, dy), np.hypot(x - ex, y - ey))
        arc = np.where(delta <= g["sweep"], on_arc, ends)
        return np.where(g["kind"] == 1, arc, line)


# --- quintic Bezier blends ----------------------------------------------------------------
def _shape(turn: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """Shape ratios (alpha, beta) (J, 2) of blends at joins turning by ``turn`` (rad): a
    corner's by its turn, a tangent join's TRANSITION_SHAPE."""
    deg = np.degrees(np.abs(turn))
    shape = np.stack([np.interp(deg, SHAPE_TURNS, SHAPE_ALPHA),
                      np.interp(deg, SHAPE_TURNS, SHAPE_BETA)], -1)  # fmt: skip
    shape[~corner] = TRANSITION_SHAPE
    return shape


def _control_points(segs: _Segments, joins: np.ndarray, ell: np.ndarray, shape) -> np.ndarray:
    """Control points (J, 6, 2) of the G2 blends at ``joins`` with half-lengths ``ell`` and
    shape ratios ``shape`` (J, 2)."""
    start = segs.frame(joins, segs.length[joins] - ell)
    end = segs.frame(joins + 1, ell)
    return hermite_control(start, end, shape[:, 0] * ell, shape[:, 1] * ell)


def _coefficients(control: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (J, 6, 2) of B(u) - P0 (the constant term zero)."""
    coef = np.einsum("kj,bjd->bkd", _BERNSTEIN, control - control[:, :1])
    coef[:, 0] = 0.0
    return coef


def _horner(c: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The polynomial with coefficients ``c`` (..., D + 1), lowest first, at ``u`` (..., K)."""
    value = c[..., -1, None] * u + c[..., -2, None]
    for k in range(c.shape[-1] - 3, -1, -1):
        value = value * u + c[..., k, None]
    return value


def _derivatives(coef: np.ndarray, u: np.ndarray, order: int) -> list:
    """B(u) - P0 and its derivatives up to ``order``.

    ``coef`` is (..., 6, 2) and ``u`` (..., K) with the same leading shape; returns one
    pair (x, y) of arrays shaped like ``u`` per order (0: the position less P0)."""
    out = []
    c = coef
    for _ in range(order + 1):
        out.append((_horner(c[..., 0], u), _horner(c[..., 1], u)))
        c = c[..., 1:, :] * np.arange(1, c.shape[-2])[:, None]
    return out


def _speed(coef: np.ndarray, u: np.ndarray) -> np.ndarray:
    """|dB/du| (in) at ``u`` (..., K) of blends ``coef`` (..., 6, 2)."""
    d = coef[..., 1:, :] * np.arange(1.0, 6.0)[:, None]
    return np.hypot(_horner(d[..., 0], u), _horner(d[..., 1], u))


def _panel_lengths(coef: np.ndarray) -> np.ndarray:
    """Arc length (in) at the panel bounds u = k / PANELS of blends ``coef``: (J, PANELS + 1)."""
    u = ((np.arange(PANELS)[:, None] + 0.5 * (_GL_X + 1.0)) / PANELS).ravel()
    speed = _speed(coef, np.broadcast_to(u, (len(coef), u.size)))
    panels = speed.reshape(len(coef), PANELS, NODES) @ (_GL_W / (2 * PANELS))
    return np.concatenate([np.zeros((len(coef), 1)), np.cumsum(panels, axis=1)], axis=1)


def _blend_distance(segs: _Segments, joins: np.ndarray, control: np.ndarray, u: np.ndarray):
    """Distance (in) of the blends' points at ``u`` (J, K) from their two program segments."""
    bx, by = _derivatives(_coefficients(control), u, 0)[0]
    x, y = bx + control[:, :1, 0], by + control[:, :1, 1]
    return np.minimum(segs.distance(joins, x, y), segs.distance(joins + 1, x, y))


def _deviation(segs: _Segments, joins: np.ndarray, control: np.ndarray, samples: int) -> np.ndarray:
    """The blends' largest distance (in) from their two program segments: sampled at
    ``samples`` parameters, then refined about the largest."""
    if len(joins) == 0:
        return np.zeros(0)
    u = np.broadcast_to(np.linspace(0.0, 1.0, samples), (len(joins), samples))
    d = _blend_distance(segs, joins, control, u)
    k = np.argmax(d, axis=1)
    du = 1.0 / (samples - 1)
    fine = np.clip((k * du)[:, None] + np.linspace(-du, du, REFINE_SAMPLES), 0.0, 1.0)
    return np.maximum(d.max(axis=1), _blend_distance(segs, joins, control, fine).max(axis=1))


def _size(segs, joins, ell, tol, grow: bool, shape) -> np.ndarray:
    """Half-lengths (in) of the blends at ``joins``: ``ell`` if its deviation is within
    ``tol`` (in), else the one whose deviation is TOLERANCE_TARGET of it (secant on log
    ell). ``grow``: ``ell`` is a cap and a corner wants the largest within the tolerance;
    a transition (not ``grow``) only shrinks."""
    ell = ell.copy()
    dev = _deviation(segs, joins, _control_points(segs, joins, ell, shape), DEVIATION_SAMPLES)
    todo = np.flatnonzero(dev > tol)
    power = np.full(todo.size, 1.0 if grow else 2.0)  # deviation ~ ell^power
    for _ in range(12):
        if todo.size == 0:
            break
        goal = TOLERANCE_TARGET * tol[todo]
        new = ell[todo] * (goal / np.maximum(dev[todo], 1e-300)) ** (1.0 / power)
        new_dev = _deviation(
            segs,
            joins[todo],
            _control_points(segs, joins[todo], new, shape[todo]),
            DEVIATION_SAMPLES,
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.log(new_dev / dev[todo]) / np.log(new / ell[todo])
        power = np.where(np.isfinite(slope), np.clip(slope, 0.5, 4.0), power)
        ell[todo], dev[todo] = new, new_dev
        close = (new_dev <= tol[todo]) & (new_dev >= 0.99 * goal)
        todo, power = todo[~close], power[~close]
    for _ in range(60):  # the last safety: never over the tolerance
        over = np.flatnonzero(dev > tol)
        if over.size == 0:
            break
        ell[over] *= 0.95
        control = _control_points(segs, joins[over], ell[over], shape[over])
        dev[over] = _deviation(segs, joins[over], control, DEVIATION_SAMPLES)
    return np.where(dev > tol, 0.0, ell)


def _joins(segs: _Segments):
    """Per join: corner (bool), curvature step |delta kappa| (1/in), turn (rad, left > 0)."""
    n = len(segs.kind)
    i = np.arange(n - 1)
    _, _, tx0, ty0, k0 = segs.frame(i, segs.length[i])
    _, _, tx1, ty1, k1 = segs.frame(i + 1, np.zeros(n - 1))
    corner = np.hypot(tx1 - tx0, ty1 - ty0) > CORNER_TANGENT
    turn = np.arctan2(tx0 * ty1 - ty0 * tx1, tx0 * tx1 + ty0 * ty1)
    dk = np.abs(k1 - k0)
    dk = np.where(dk > CURVATURE_STEP * np.maximum(np.abs(k0), np.abs(k1)) + 1e-15, dk, 0.0)
    return corner, dk, turn


def _per(values, n: int, what: str, dtype) -> np.ndarray:
    """``values`` as an array of ``n`` (one per segment or join), else a one-line error."""
    array = np.asarray(values, dtype=dtype).reshape(-1)
    if array.size != n:
        raise ValueError(f"blend_path: {what} has {array.size} entries, the contour needs {n}")
    return array


def blend_path(
    contour: Contour,
    tolerances: np.ndarray,
    stops: np.ndarray,
    jerk: float,
    speeds: np.ndarray,
    corner_shapes: np.ndarray | None = None,
) -> BlendedPath:
    """Blend a contour's corners and curvature steps into a G2 path.

    Parameters
    ----------
    contour : Contour
        The program: its lines and arcs (``contour.segments``), in.
    tolerances : ndarray
        Per segment, the largest distance from the program (in) a blend at the segment's
        END may take (G64 P).
    stops : ndarray of bool
        Per join (``len(segments) - 1``): True where the motion stops (exact stop, a rapid
        on either side, a dwell). No blend there: the corner is kept sharp.
    jerk : float
        The path jerk budget, in/s^3 (the smaller axis jerk limit).
    speeds : ndarray
        Per segment, the speed it may be run at (its feed, at most the centripetal limit),
        in/s.
    corner_shapes : ndarray, optional
        Per join (len(segments) - 1, 2): a corner blend's shape ratios (alpha, beta) to use
        instead of the turn's (NaN: the turn's); the planner picks them per corner.

    Returns
    -------
    BlendedPath
        The path, with ``forced_stops``: the joins it kept sharp though no stop was asked
        (a reversal, a tolerance of 0, a segment too short for a blend).

    Notes
    -----
    A corner (unit tangents differing by more than 1e-9) gets the largest half-length
    ``ell`` whose blend stays within the tolerance, measured on the blend (96 samples and
    a refinement at the peak, aiming at 99.5 % of it), and at most 0.45 of each
    neighbouring segment's length, so that two blends never meet. A tangent join where the
    curvature steps gets ``ell = max(1e-5, 2 |delta kappa| v^3 / jerk)``, v the smaller
    of the two speeds, limited the same way; with its shape (alpha 0.40, beta 0.45) the
    blend's peak curvature rate is 1.49 |delta kappa| / ell, so the curvature-rate term
    v^3 dkappa/ds peaks at 0.75 of the jerk budget. Shape ratios (fractions of ell): alpha
    0.40, beta 0.30 at a turn of 90 deg and below, alpha 0.30, beta 0.15 at 144 deg and
    above, linear in the turn between. Of a grid (alpha, beta in 0.10 .. 0.60 by 0.05) sized
    to the same deviation on symmetric line-line corners, each is the best at its corner by
    the worse of kappa_peak / best and sqrt(dkappa_peak / best) (the centripetal speed goes
    as kappa^-1/2, the jerk's as (dkappa/ds)^-1/3): at 90 deg kappa x1.13 and dkappa/ds
    x1.01 of the grid's best, at 144 deg x1.11 and x1.17. One pair for both would cost x1.58
    at one of them (benchmarks/blend_shapes.py prints the grid).

    Runs of at least 3 lines whose joins turn by less than 10 deg, with no stop, the
    same tolerance and blends limited by the 0.45 rule (and lengths at most 4x apart)
    become G2 curves of one quintic span per line through the low-passed vertices
    (:func:`~hydroservo.motion.polyline_smoothing.smooth_runs`): the joins they pass get
    no blend (``half_lengths`` 0) and their positions are those of the curve's vertices,
    within the filter's change (~1e-8 in on exact coordinates, the rounding's on rounded
    ones). A run whose curve leaves the tolerance of its lines (the same measure as a
    blend's) takes the curve through the vertices themselves, and if that leaves it too,
    keeps its per-join blends.

    Examples
    --------
    >>> import numpy as np
    >>> from hydroservo.motion.contour import Contour
    >>> from hydroservo.motion.segments import Line
    >>> square = Contour([Line((0.0, 0.0), (1.0, 0.0), 2.0), Line((1.0, 0.0), (1.0, 1.0), 2.0)])
    >>> path = blend_path(square, np.full(2, 0.001), np.zeros(1, bool), 500.0, np.full(2, 2.0))
    >>> path.kind.tolist(), bool(path.length < 2.0)
    ([0, 2, 0], True)
    """
    segs = _Segments.of(contour)
    n = len(segs.kind)
    tolerances = _per(tolerances, n, "tolerances (in)", float)
    speeds = _per(speeds, n, "speeds (in/s)", float)
    stops = _per(stops, n - 1, "stops", bool)
    if not jerk > 0:  # inf: no jerk limit (transitions at their shortest)
        raise ValueError(f"blend_path: jerk must be > 0 in/s^3, got {jerk}")
    if not np.all(speeds > 0) or not np.all(tolerances >= 0):
        raise ValueError("blend_path: speeds (in/s) must be > 0 and tolerances (in) >= 0")
    corner, dk, turn = _joins(segs)
    reversal = corner & (np.abs(turn) > math.pi - REVERSAL_MARGIN)
    shape = _shape(turn, corner)
    if corner_shapes is not None:  # a corner's own shape ratios where given (not NaN)
        given = corner & ~np.isnan(np.asarray(corner_shapes, dtype=float)[:, 0])
        shape[given] = np.asarray(corner_shapes, dtype=float)[given]
    want = (corner | (dk > 0)) & ~stops
    # at most 0.45 of each neighbour, and of an arc at most ARC_TURN of its turning (a
    # blend reaching further round a tight arc can fold into a cusp)
    reach = np.where(segs.kind == 1, ARC_TURN * segs.radius, np.inf)
    reach = np.minimum(SEGMENT_SHARE * segs.length, reach)
    cap = np.minimum(reach[:-1], reach[1:])
    tol = tolerances[:-1]
    forced = want & (reversal | ~(tol > 0) | (cap < ELL_MIN))
    ell = np.zeros(n - 1)
    for kind, grow in ((corner, True), (~corner, False)):
        joins = np.flatnonzero(want & ~forced & kind)
        if grow:
            start = cap[joins]
        else:
            v = np.minimum(speeds[joins], speeds[joins + 1])
            start = np.minimum(
                cap[joins], np.maximum(TRANSITION_MIN, TRANSITION_LENGTH * dk[joins] * v**3 / jerk)
            )
        ell[joins] = _size(segs, joins, start, tol[joins], grow, shape[joins])
    forced |= want & (ell < ELL_MIN)
    blended = want & ~forced
    capped = blended & corner & (ell >= cap * (1.0 - 1e-12))
    spans = _smoothed(segs, stops | forced, tolerances, turn, corner, capped)
    blended &= ~_marked(n - 1, spans.first - 1, spans.last + 1)  # the joins the curves pass
    ell = np.where(blended, ell, 0.0)
    return _assemble(segs, ell, blended, np.flatnonzero(forced), shape, spans)


def _marked(size: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A mask of ``size`` True on each range lo .. hi - 1 (clipped to it)."""
    count = np.zeros(size + 1, dtype=np.int64)
    np.add.at(count, np.clip(lo, 0, size), 1)
    np.add.at(count, np.clip(hi, 0, size), -1)
    return np.cumsum(count)[:size] > 0


def _smoothed(segs: _Segments, stopped, tolerances, turn, corner, capped) -> Spans:
    """The runs of short lines smoothed into G2 curves (:mod:`polyline_smoothing`): through
    their low-passed vertices (fitted further where their coordinates' rounding is large
    against the chords' sagitta), or where that leaves the tolerance of the lines, low-passed
    only, or where that does too, through the vertices themselves, or where that does too,
    left to the per-join blends."""
    candidate = run_joins(segs, stopped, tolerances, turn, corner, capped)
    first, last = runs_of(candidate)
    taken = np.zeros(first.size, dtype=bool)
    kept = None
    for passes, adaptive in ((SMOOTHING_PASSES, True), (SMOOTHING_PASSES, False), (0, False)):
        spans = smooth_runs(segs, turn, first, last, stopped, passes, adaptive)
        dev = _deviation(segs, spans.label, spans.control, DEVIATION_SAMPLES)
        bad = np.zeros(first.size, dtype=bool)
        np.logical_or.at(bad, spans.run, dev > tolerances[spans.label])
        mine = ~bad & ~taken
        taken |= mine
        kept = spans.keep(mine) if kept is None else Spans.merge(kept, spans.keep(mine))
    return kept


def _assemble(segs: _Segments, ell, blended, forced, shape, spans: Spans) -> BlendedPath:
    """The pieces of the path: each segment's part between its blends, then its blend (or
    the span of a smoothed run along it, the segment's part then empty)."""
    n = len(segs.kind)
    joins = np.flatnonzero(blended)
    slots = np.concatenate([joins, spans.slot])
    order = np.argsort(slots, kind="stable")  # the rows in order along the path
    control = np.concatenate([_control_points(segs, joins, ell[joins], shape[joins]),
                              spans.control])[order]  # fmt: skip
    slots = slots[order]
    coef = _coefficients(control)
    panels = _panel_lengths(coef)
    head = np.concatenate([[0.0], ell])  # taken off each segment's start by a blend
    tail = np.concatenate([ell, [0.0]])
    part = np.maximum(segs.length - head - tail, 0.0)
    part[spans.slot] = 0.0
    i = np.arange(n)
    x, y, tx, ty, _ = segs.frame(i, head)
    arc = segs.kind == 1
    signed_r = np.where(arc, segs.orient * segs.radius, 1.0)
    angle = segs.a0 + head / signed_r
    seg_params = np.stack(
        [np.where(arc, segs.cx, x), np.where(arc, segs.cy, y), np.where(arc, signed_r, tx),
         np.where(arc, angle, ty)], -1,
    )  # fmt: skip
    blend_len = np.zeros(n)
    blend_len[slots] = panels[:, -1]
    blend_id = np.full(n, -1)
    blend_id[slots] = np.arange(slots.size)
    blend_params = np.zeros((n, 4))
    blend_params[slots, :2] = control[:, 0]
    blend_segment = i.copy()
    blend_segment[spans.slot] = spans.label
    # candidates interleaved: segment 0's part, its blend, segment 1's part, ...
    lengths = np.stack([part, blend_len], -1).ravel()
    keep = np.stack([part > 0, blend_id >= 0], -1).ravel()
    cand_start = np.concatenate([[0.0], np.cumsum(lengths)])[:-1]
    kinds = np.stack([segs.kind, np.full(n, BLEND_PIECE, np.int8)], -1).ravel()
    corner_pos = np.where(blended, cand_start[1::2][:-1] + 0.5 * blend_len[:-1],
                          cand_start[0::2][1:])  # fmt: skip
    return BlendedPath(
        starts=np.concatenate([[0.0], np.cumsum(lengths[keep])]),
        kind=kinds[keep].astype(np.int8),
        segment=np.stack([i, blend_segment], -1).ravel()[keep],
        params=np.stack([seg_params, blend_params], 1).reshape(-1, 4)[keep],
        blend_index=np.stack([np.full(n, -1), blend_id], -1).ravel()[keep],
        control=control,
        coefficients=coef,
        panel_lengths=panels,
        corner_positions=corner_pos,
        segment_positions=np.concatenate([[0.0], corner_pos]),
        half_lengths=ell,
        forced_stops=np.asarray(forced, dtype=int),
    )


@dataclass(frozen=True, eq=False)
class BlendedPath:
    """A G2 path of lines, arcs and quintic Bezier blends, evaluated by arc length.

    Built by :func:`blend_path`. Every array is per piece (``m`` of them) unless said.

    Attributes
    ----------
    starts : ndarray
        Arc length of each piece's start, and the path's end (m + 1), in.
    kind : ndarray of int8
        Per piece: 0 line, 1 arc, 2 blend (a corner blend, a curvature transition or a span
        of a smoothed run of lines: the same quintic Bezier).
    segment : ndarray of int
        Per piece: the program segment it lies on (a blend: the one ending at its corner; a
        span: its line, the one before for a run's last line, so that the span lies on this
        segment or the next, as a blend does).
    params : ndarray, shape (m, 4)
        A line: its start x, y (in) and unit direction; an arc: its centre x, y (in), its
        signed radius orient * R (in) and the angle of its start (rad); a blend: its
        start point x, y (in), then zeros.
    blend_index : ndarray of int
        Per piece: its row in the blend arrays, -1 for a line or an arc.
    control : ndarray, shape (B, 6, 2)
        The blends' Bezier control points P0 .. P5, in.
    coefficients : ndarray, shape (B, 6, 2)
        Power-basis coefficients of B(u) - P0, in.
    panel_lengths : ndarray, shape (B, PANELS + 1)
        Arc length at u = k / PANELS along each blend (Gauss-Legendre), in.
    corner_positions : ndarray
        Per join: its arc length on this path (a blend: its middle; on a smoothed run: the
        curve's vertex, the join's low-passed), in.
    segment_positions : ndarray
        Per program segment: the arc length where the path starts along it (a blend at its
        start: the blend's middle), in.
    half_lengths : ndarray
        Per join: how far before and after it (along the two segments, in) its blend
        leaves and joins the program; 0 where it is kept sharp or on a smoothed run.
    forced_stops : ndarray of int
        Joins the path kept sharp though no stop was asked (the motion must stop there).
    """

    starts: np.ndarray
    kind: np.ndarray
    segment: np.ndarray
    params: np.ndarray
    blend_index: np.ndarray
    control: np.ndarray
    coefficients: np.ndarray
    panel_lengths: np.ndarray
    corner_positions: np.ndarray
    segment_positions: np.ndarray
    half_lengths: np.ndarray
    forced_stops: np.ndarray

    @property
    def length(self) -> float:
        """The path's length, in."""
        return float(self.starts[-1])

    def evaluate(self, s: np.ndarray, side: str = "right"):
        """Position, unit tangent, curvature and its rate at arc lengths ``s``.

        Parameters
        ----------
        s : ndarray
            Arc lengths along the path, in, sorted or not, any size (clipped to the path).
        side : {"right", "left"}
            At a piece boundary, the piece that starts there ("right") or the one that
            ends there ("left"): the values just after or just before a sharp corner.

        Returns
        -------
        x, y : ndarray
            Position, in.
        tx, ty : ndarray
            Unit tangent (no unit).
        kappa : ndarray
            Signed curvature, 1/in (left turns positive).
        dkappa : ndarray
            Its rate d kappa / ds, 1/in^2.
        """
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        piece = np.searchsorted(self.starts, s, side="left" if side == "left" else "right")
        piece = np.clip(piece - 1, 0, len(self.kind) - 1)
        loc = s - self.starts[piece]
        out = [np.zeros(s.shape) for _ in range(6)]
        p = self.params[piece]
        line = self.kind[piece] == LINE_PIECE
        for k, value in enumerate(
            (p[line, 0] + p[line, 2] * loc[line], p[line, 1] + p[line, 3] * loc[line],
             p[line, 2], p[line, 3])
        ):  # fmt: skip
            out[k][line] = value
        arc = self.kind[piece] == ARC_PIECE
        rs = p[arc, 2]
        ang = p[arc, 3] + loc[arc] / rs
        c, sn, sign = np.cos(ang), np.sin(ang), np.sign(rs)
        for k, value in enumerate(
            (p[arc, 0] + np.abs(rs) * c, p[arc, 1] + np.abs(rs) * sn, -sign * sn, sign * c, 1 / rs)
        ):
            out[k][arc] = value
        blend = self.kind[piece] == BLEND_PIECE
        if blend.any():
            for k, value in enumerate(
                self._blend_frame(self.blend_index[piece[blend]], loc[blend])
            ):
                out[k][blend] = value
        return tuple(out)

    def _blend_frame(self, b: np.ndarray, s: np.ndarray):
        """Position, tangent, curvature and rate at distances ``s`` (in) along blends ``b``."""
        coef = self.coefficients[b]
        u = self._parameter(b, s)[:, None]
        (x, y), (d1x, d1y), (d2x, d2y), (d3x, d3y) = (
            (px[:, 0], py[:, 0]) for px, py in _derivatives(coef, u, 3)
        )
        speed = np.hypot(d1x, d1y)
        c12 = d1x * d2y - d1y * d2x
        c13 = d1x * d3y - d1y * d3x
        dot12 = d1x * d2x + d1y * d2y
        kappa = c12 / speed**3
        dkappa = (c13 * speed**2 - 3.0 * c12 * dot12) / speed**6
        p0 = self.control[b, 0]
        return x + p0[:, 0], y + p0[:, 1], d1x / speed, d1y / speed, kappa, dkappa

    def _parameter(self, b: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The Bezier parameter u at distance ``s`` (in) along blends ``b``: a cubic Hermite
        guess in its Gauss-Legendre panel, then NEWTON_STEPS Newton steps."""
        cum = self.panel_lengths[b]
        k = np.clip(np.sum(cum[:, 1:-1] <= s[:, None], axis=1), 0, PANELS - 1)
        rows = np.arange(len(b))
        s0, s1 = cum[rows, k], cum[rows, k + 1]
        ua = k / PANELS
        coef = self.coefficients[b]
        ends = _speed(coef, np.stack([ua, ua + 1.0 / PANELS], -1))
        h = np.maximum(s1 - s0, 1e-300)
        t = np.clip((s - s0) / h, 0.0, 1.0)
        du = 1.0 / PANELS
        m0, m1 = h / np.maximum(ends[:, 0], 1e-300), h / np.maximum(ends[:, 1], 1e-300)
        u = ua + (t**2 * (3 - 2 * t)) * du + (t * (1 - t) ** 2) * m0 - (t**2 * (1 - t)) * m1
        u = np.clip(u, ua, ua + du)
        for _ in range(NEWTON_STEPS):
            nodes = ua[:, None] + (u - ua)[:, None] * (0.5 * (_GL_X + 1.0))
            speed = _speed(coef, np.concatenate([nodes, u[:, None]], axis=1))
            f = s0 + 0.5 * (u - ua) * (speed[:, :-1] @ _GL_W) - s
            u = np.clip(u - f / np.maximum(speed[:, -1], 1e-300), 0.0, 1.0)
        return u

    def max_deviation(self, contour: Contour, samples_per_piece: int = 64) -> np.ndarray:
        """Each blend's (and span's) largest distance from its two program segments, in.

        Parameters
        ----------
        contour : Contour
            The program the path was built from.
        samples_per_piece : int
            Samples per blend (evenly in its parameter; refined about the largest).

        Returns
        -------
        ndarray
            One per blend, in order along the path, in.
        """
        segs = _Segments.of(contour)
        joins = self.segment[self.kind == BLEND_PIECE]
        return _deviation(segs, joins, self.control, max(samples_per_piece, 3))
