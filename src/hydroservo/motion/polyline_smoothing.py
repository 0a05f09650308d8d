"""Runs of short lines smoothed into one G2 curve (issue 25's blended path).

CAM programs approximate curves by many short lines (a circle of R 1 in as 1000 lines of
6.3 mil). A corner blend at each of their joins starts and ends on a line, with zero
curvature, so the curvature along such a run oscillates 0 -> peak -> 0 at every segment and
the jerk's curvature-rate term ``v^3 dkappa/ds`` holds the speed down.
:func:`blend_path <hydroservo.motion.blended_path.blend_path>` replaces each such run by a
curve through its vertices made of quintic G2 Hermite spans, one per line, so that the
curvature follows the underlying curve's.

Which runs: at least RUN_LINES consecutive lines, no stop and the same tolerance at their
joins, each join turning by less than RUN_TURN and its corner blend limited by the
0.45 rule (``SEGMENT_SHARE``: a blend the tolerance alone would allow is longer than the
segments let it be, which is where per-join blends cannot follow the curve; so the lines are
short against the tolerance), neighbours at most RUN_RATIO apart in length.

The curve: the run's inner vertices are low-passed first (SMOOTHING_PASSES of a filter
that keeps cubics, so a finely sampled curve keeps its shape: CAM writes its coordinates to
4 decimals, and that rounding alone, 5e-5 in, swings the curvature through the vertices of
a 1000-line circle of R 1 in from -8 to 11 1/in). Where the rounding is large against the
chords' sagitta (a circle of R 0.5 in in 0.5 deg lines to 4 decimals: 5e-5 against 5e-6
in) the filter leaves the curvature swinging 1.3 .. 3.8 1/in about 2 and the planner slows
2.5x; such a run's vertices are then fitted by least squares with a penalty on their fourth
differences (zero on cubics, so those stay exact; one banded solve, linear time), its weight
from the ratio of the rounding, the finest decimal step of inches or millimetres its
vertices show, to the sagitta (``_weights``): 1.97 .. 2.11 1/in. Then at each vertex the
tangent and the signed curvature of the circle through it and its two neighbours (exact
for a polyline inscribed in a circle, first order in the change of the lines' lengths on any smooth
curve); each span is the quintic G2 Hermite between its two vertex frames, with its inner
control points at a fifth of the chord (the speed of the Bezier nearly constant: the span is
close to the circle arc it stands for). A cubic spline was not taken: it is C2 but cannot
meet a line's zero curvature and tangent at once where the run meets the program. The
caller measures the curve against the run's lines: out of the tolerance, it takes the curve
with the filter alone, then through the vertices themselves (``passes`` 0), and out of it
too, the per-join blends.

The run's ends. At a stop (or the program's start or end) the curve starts at the vertex,
with the one-sided circle's frame. Where it meets a neighbour (a line not in a run, an arc)
turning by no more than the run's own first turn (a lead-in tangent to the curve), the curve
starts at the vertex with the neighbour's frame: G2 with it. At a sharper join the run's end
line stays a line and is blended as a corner; the curve starts at that line's other vertex
with the line's frame (curvature 0). The curvature changes fastest in the end spans.

Units: lengths in in, curvature in 1/in (left turns positive), angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solveh_banded

__all__ = [
    "RUN_LINES",
    "RUN_RATIO",
    "RUN_TURN",
    "SMOOTHING_PASSES",
    "SPAN_SHAPE",
    "WEIGHT_MAX",
    "NOISE_SHARE",
    "Spans",
    "hermite_control",
    "run_joins",
    "runs_of",
    "smooth_runs",
]

# The fewest consecutive lines smoothed into a curve (two lines: one corner, blended).
RUN_LINES = 3
# A join turning by this or more ends a run (rad): it is a corner of the part.
RUN_TURN = math.radians(10.0)
# Neighbouring lines of a run differ in length by at most this factor (no unit).
RUN_RATIO = 4.0
# (alpha, beta) of a span, fractions of its half-chord: P1 - P0 and the tangential part of
# P2 - P1 a fifth of the chord each, the Bezier's speed nearly constant.
SPAN_SHAPE = (0.40, 0.40)
# Passes of the filter (-1, 4, 10, 4, -1) / 16 on a run's inner vertices: a circle of N
# vertices loses 2 (2 pi / N)^4 of its radius (3e-9 at N 1000); on a 1000-line circle of R 1
# in with 4-decimal coordinates the curvature's noise falls from -8 .. 11 to 0.7 .. 1.7 1/in
# (8 passes: 0.1 .. 2.5; 16: 0.4 .. 2.0).
SMOOTHING_PASSES = 32
# The smoothness fit after the filter (runs whose coordinates' rounding is large against
# their chords' sagitta, see _weights): the rounding's curvature noise held to this share of
# the curve's curvature (no unit) ...
NOISE_SHARE = 0.005
# ... with a weight of at most this (no unit: a low-pass over 2 pi 1e8^(1/8) ~ 63 vertices;
# the banded solve stays well conditioned).
WEIGHT_MAX = 1e8


def hermite_control(start, end, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Control points (J, 6, 2) of the quintic G2 Hermite curves between frames.

    Parameters
    ----------
    start, end : tuple of ndarray
        Each (x, y, tx, ty, kappa), shape (J,): position (in), unit tangent, signed
        curvature (1/in) at the curve's start and end.
    a, b : ndarray
        |P1 - P0| and the tangential part of P2 - P1 (and the mirror at the end), in.

    Returns
    -------
    ndarray
        P0 .. P5, in: the curvature at each end is 0.8 |P1 - P0 x P2 - P1| / a^3, so the
        normal part of P2 - P1 is 1.25 kappa a^2.
    """
    x0, y0, tx0, ty0, k0 = start
    x5, y5, tx5, ty5, k5 = end
    a2, b2 = a[:, None], b[:, None]
    t0, n0 = np.stack([tx0, ty0], -1), np.stack([-ty0, tx0], -1)
    t5, n5 = np.stack([tx5, ty5], -1), np.stack([-ty5, tx5], -1)
    p = np.empty((len(a), 6, 2))
    p[:, 0] = np.stack([x0, y0], -1)
    p[:, 1] = p[:, 0] + a2 * t0
    p[:, 2] = p[:, 1] + b2 * t0 + 1.25 * np.asarray(k0)[:, None] * a2**2 * n0
    p[:, 5] = np.stack([x5, y5], -1)
    p[:, 4] = p[:, 5] - a2 * t5
    p[:, 3] = p[:, 4] - b2 * t5 + 1.25 * np.asarray(k5)[:, None] * a2**2 * n5
    return p


def run_joins(segs, stops, tol, turn, corner, capped) -> np.ndarray:
    """Per join: whether it may lie inside a run.

    Parameters
    ----------
    segs
        The program's segments as arrays (``kind`` 0 line, ``length`` in).
    stops : ndarray of bool
        Per join: the motion stops there (asked or forced).
    tol : ndarray
        Per segment: the tolerance at its end, in.
    turn : ndarray
        Per join: its turn, rad.
    corner, capped : ndarray of bool
        Per join: a corner; its blend limited by the 0.45 rule (within the tolerance).

    Returns
    -------
    ndarray of bool
        Both sides lines of lengths at most RUN_RATIO apart, no stop, the same tolerance
        (> 0), a turn below RUN_TURN and, if a corner, its blend limited by the 0.45 rule.
    """
    line, length = segs.kind == 0, segs.length
    shorter, longer = np.minimum(length[:-1], length[1:]), np.maximum(length[:-1], length[1:])
    return (
        line[:-1] & line[1:] & ~stops & (tol[:-1] == tol[1:]) & (tol[:-1] > 0)
        & (np.abs(turn) < RUN_TURN) & (~corner | capped) & (longer <= RUN_RATIO * shorter)
    )  # fmt: skip


def runs_of(candidate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last segment of each run: at least RUN_LINES - 1 consecutive candidate
    joins (``candidate`` per join)."""
    edges = np.diff(np.concatenate([[0], candidate.astype(np.int8), [0]]))
    first, stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = stop - first >= RUN_LINES - 1
    return first[keep], stop[keep]  # joins first .. stop - 1: segments first .. stop


def _vertices(segs) -> np.ndarray:
    """The program's vertices (n + 1, 2), in: each segment's start, then the last's end."""
    ends = np.stack([segs.sx[-1:] + segs.ux[-1:] * segs.length[-1:],
                     segs.sy[-1:] + segs.uy[-1:] * segs.length[-1:]], -1)  # fmt: skip
    return np.concatenate([np.stack([segs.sx, segs.sy], -1), ends])


def _smoothed(points: np.ndarray, movable: np.ndarray, passes: int) -> np.ndarray:
    """``points`` (V, 2) with the ``movable`` ones low-passed, the others held:
    ``passes`` of the filter (-1, 4, 10, 4, -1) / 16 (the binomial (1, 2, 1) / 4
    twiced). It keeps cubics exactly, so a finely sampled curve keeps its shape and the held
    vertices stay consistent with the moved ones, while it takes out the noise of rounded
    coordinates, whose curvature is at a few vertices' period."""
    m = np.flatnonzero(movable)
    p = points.copy()
    for _ in range(passes):
        p[m] = (10.0 * p[m] + 4.0 * (p[m - 1] + p[m + 1]) - (p[m - 2] + p[m + 2])) / 16.0
    return p


_D4 = np.array([1.0, -4.0, 6.0, -4.0, 1.0])  # the fourth difference


def _penalized(points: np.ndarray, movable: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``points`` (V, 2) with the ``movable`` ones moved to the least squares fit of the
    points with a smoothness penalty: minimise sum |p - v|^2 + sum weight_i |D4 p_i..i+4|^2
    (``weight`` per window i of five vertices, shape V - 4, no unit; 0 where the window
    crosses a run's end), the others held. The fourth difference is 0 on cubics, so those
    stay exact; the fit low-passes at a period of about 2 pi weight^(1/8) vertices, and near a
    run's ends too (a filter's stencil cannot reach there). One banded solve: linear time."""
    size = len(points)
    band = np.zeros((5, size))  # band[k, i]: the penalty's matrix at (i, i + k)
    for a in range(5):
        for b in range(a, 5):
            np.add.at(band[b - a], np.arange(size - 4) + a, weight * _D4[a] * _D4[b])
    m = np.flatnonzero(movable)
    held = points.copy()
    held[m] = 0.0
    pull = band[0][:, None] * held  # the held vertices' pull on the movable ones
    for k in range(1, 5):
        pull[:-k] += band[k][:-k, None] * held[k:]
        pull[k:] += band[k][:-k, None] * held[:-k]
    upper = np.zeros((5, m.size))  # solveh_banded's upper form: upper[4 + i - j, j] = A[i, j]
    for k in range(5):
        upper[4 - k, k:] = np.where(m[k:] - m[: m.size - k] == k, band[k][m[: m.size - k]], 0.0)
    upper[4] += 1.0
    out = points.copy()
    if m.size:
        out[m] = solveh_banded(upper, points[m] - pull[m])
    return out


def _rounding(points: np.ndarray) -> np.ndarray:
    """Per vertex (V, 2 in): the coarsest decimal step, in, of inches (1, 0.1, .. 1e-6 in) or
    of millimetres (1, 0.1, .. 1e-5 mm, 25.4 mm an inch) that both its coordinates are
    multiples of, to a thousandth of the step (0: none, exact coordinates)."""
    step = np.zeros(len(points))
    for unit, finest in ((1.0, 6), (1.0 / 25.4, 5)):  # in per program unit
        for digits in range(finest, -1, -1):
            scaled = points * (10.0**digits / unit)
            on = np.all(np.abs(scaled - np.round(scaled)) <= 1e-3, axis=1)
            step[on] = np.maximum(step[on], unit * 10.0**-digits)
    return step


def _weights(points, turn, lo, hi, run, slot) -> np.ndarray:
    """Per run ``lo .. hi`` (segments): its smoothness weight (no unit, 0 .. WEIGHT_MAX),
    from the ratio of its coordinates' rounding q (the finest decimal step its vertices
    show; 0 if one is on none) to its chords' mean sagitta L |turn| / 8: the rounding's
    curvature noise after a low-pass of cutoff w (rad per vertex) is about q w^2.5 / L^2
    against the curve's 8 sagitta / L^2, held to NOISE_SHARE of it (w = weight^(-1/8))."""
    d = np.diff(points, axis=0)
    ln = np.hypot(d[:, 0], d[:, 1])
    sagitta = np.zeros(lo.size)
    np.add.at(sagitta, run, ln[slot] * np.abs(turn[np.minimum(slot, len(turn) - 1)]) / 8.0)
    sagitta /= hi - lo + 1
    q = np.full(lo.size, np.inf)
    np.minimum.at(q, run, _rounding(points)[slot])  # one vertex off every decimal grid: q 0
    ratio = q / (8.0 * NOISE_SHARE * np.maximum(sagitta, 1e-300))
    return np.where(ratio > 1.0, np.minimum(ratio**3.2, WEIGHT_MAX), 0.0)


def _vertex_frames(points: np.ndarray):
    """Per join j (vertex V_j+1 of ``points``): its point, the unit tangent and signed
    curvature of the circle through it and its neighbours V_j, V_j+2; per segment: its
    chord length and direction angle."""
    d = np.diff(points, axis=0)
    ln, ang = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])
    turn = np.arctan2(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0],
                      d[:-1, 0] * d[1:, 0] + d[:-1, 1] * d[1:, 1])  # fmt: skip
    span = np.hypot(*(points[2:] - points[:-2]).T)
    kappa = 2.0 * np.sin(turn) / np.maximum(span, 1e-300)
    tangent = ang[:-1] + np.arcsin(np.clip(0.5 * kappa * ln[:-1], -1.0, 1.0))
    frames = (points[1:-1, 0], points[1:-1, 1], np.cos(tangent), np.sin(tangent), kappa)
    return frames, ln, ang


@dataclass(frozen=True)
class Spans:
    """The smoothed runs' spans, in order along the path.

    ``slot``: the program segment each span runs along (one span per line); ``label``: the
    segment it is filed under (the run's segment before it for the run's last line, so
    that it and the next are both in the run); ``run``: its run; ``control``: its Bezier
    control points (S, 6, 2), in; ``first``, ``last``: per run, the first and last segment
    the curve runs along."""

    slot: np.ndarray
    label: np.ndarray
    run: np.ndarray
    control: np.ndarray
    first: np.ndarray
    last: np.ndarray

    def keep(self, runs: np.ndarray) -> Spans:
        """Only the runs ``runs`` (bool, per run), renumbered."""
        new = np.cumsum(runs) - 1
        mine = runs[self.run]
        return Spans(self.slot[mine], self.label[mine], new[self.run[mine]],
                     self.control[mine], self.first[runs], self.last[runs])  # fmt: skip

    @staticmethod
    def merge(a: Spans, b: Spans) -> Spans:
        """The spans of both (of different runs), in order along the path."""
        order = np.argsort(np.concatenate([a.slot, b.slot]), kind="stable")
        run = np.concatenate([a.run, b.run + a.first.size])
        slot, label = (np.concatenate([x, y])[order] for x, y in
                       ((a.slot, b.slot), (a.label, b.label)))  # fmt: skip
        control = np.concatenate([a.control, b.control])[order]
        return Spans(slot, label, run[order], control, np.concatenate([a.first, b.first]),
                     np.concatenate([a.last, b.last]))  # fmt: skip


def _ends(segs, turn, first, last, stopped, in_run):
    """Per run: how each end meets the program (a stop, a tangent neighbour, a corner: the
    end line stays a line), and the first and last segment the curve runs along."""
    n = len(segs.kind)
    before = np.maximum(first - 1, 0)
    stop0 = (first == 0) | stopped[before]
    tangent0 = ~stop0 & (np.abs(turn[before]) <= np.abs(turn[first])) & ~in_run[before]
    at_end = np.minimum(last, n - 2)
    stop1 = (last == n - 1) | stopped[at_end]
    tangent1 = ~stop1 & (np.abs(turn[at_end]) <= np.abs(turn[last - 1]))
    tangent1 &= ~in_run[np.minimum(last + 1, n - 1)]
    corner0, corner1 = ~stop0 & ~tangent0, ~stop1 & ~tangent1
    return (stop0, tangent0, stop1, tangent1), first + corner0, last - corner1


def _end_frames(segs, points, kinds, lo, hi):
    """Per run: the curve's frames at its first and last vertex (V_lo, V_hi+1): at a stop,
    the one-sided circle's; at a tangent neighbour, its frame; at a corner, the line's."""
    stop0, tangent0, stop1, tangent1 = kinds
    (_, _, _, _, kappa), ln, ang = _vertex_frames(points)
    nb = segs.frame(np.maximum(lo - 1, 0), segs.length[np.maximum(lo - 1, 0)])
    t_one = ang[lo] - np.arcsin(np.clip(0.5 * kappa[lo] * ln[lo], -1.0, 1.0))
    start = [points[lo, 0], points[lo, 1],
             np.where(tangent0, nb[2], np.where(stop0, np.cos(t_one), segs.ux[lo - 1])),
             np.where(tangent0, nb[3], np.where(stop0, np.sin(t_one), segs.uy[lo - 1])),
             np.where(tangent0, nb[4], np.where(stop0, kappa[lo], 0.0))]  # fmt: skip
    after = np.minimum(hi + 1, len(segs.kind) - 1)
    na = segs.frame(after, np.zeros(hi.size))
    t_one = ang[hi] + np.arcsin(np.clip(0.5 * kappa[hi - 1] * ln[hi], -1.0, 1.0))
    end = [points[hi + 1, 0], points[hi + 1, 1],
           np.where(tangent1, na[2], np.where(stop1, np.cos(t_one), segs.ux[after])),
           np.where(tangent1, na[3], np.where(stop1, np.sin(t_one), segs.uy[after])),
           np.where(tangent1, na[4], np.where(stop1, kappa[hi - 1], 0.0))]  # fmt: skip
    return start, end


def smooth_runs(
    segs, turn, first, last, stopped, passes: int = SMOOTHING_PASSES, adaptive: bool = True
) -> Spans:
    """The G2 curves of the runs ``first .. last`` (segments), one span per line.

    Parameters
    ----------
    segs
        The program's segments as arrays (``frame(i, s)`` their frame at distance s).
    turn : ndarray
        Per join: its turn, rad.
    first, last : ndarray
        Per run: its first and last segment (lines).
    stopped : ndarray of bool
        Per join: the motion stops there (asked or forced).
    passes : int
        Passes of the low-pass filter on the inner vertices (0: the curve through the
        program's vertices).
    adaptive : bool
        Low-pass further, at coarser strides, the runs whose coordinates' rounding is large
        against their chords' sagitta (:data:`STRIDE_PASSES`, ``_reach``).

    Returns
    -------
    Spans
        Every run's spans, not yet checked against the tolerance.
    """
    n = len(segs.kind)
    in_run = np.zeros(n + 1, dtype=int)
    np.add.at(in_run, first, 1)
    np.add.at(in_run, last + 1, -1)
    in_run = np.cumsum(in_run)[:n] > 0
    kinds, lo, hi = _ends(segs, turn, first, last, stopped, in_run)
    counts = hi - lo + 1
    run = np.repeat(np.arange(first.size), counts)
    offset = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = lo[run] + np.arange(run.size) - offset[run]
    head, tail = slot == lo[run], slot == hi[run]
    moved = (slot > lo[run] + 1) & ~tail
    inner = slot[moved]  # two vertices from the curve's ends
    movable = np.isin(np.arange(n + 1), inner)
    vertices = _vertices(segs)
    points = _smoothed(vertices, movable, passes)
    if adaptive and passes > 0:
        weight = _weights(vertices, turn, lo, hi, run, slot)
        window = np.zeros(n + 1)  # per window of vertices i .. i + 4 inside a curve
        window[slot[slot + 4 <= hi[run] + 1]] = weight[run[slot + 4 <= hi[run] + 1]]
        if window.any():
            points = _penalized(points, movable, window[: n - 3])
    frames, ln, _ = _vertex_frames(points)
    start, end = _end_frames(segs, points, kinds, lo, hi)
    before, here = np.maximum(slot - 1, 0), np.minimum(slot, n - 2)
    f0 = [np.where(head, s[run], f[before]) for s, f in zip(start, frames)]
    f1 = [np.where(tail, e[run], f[here]) for e, f in zip(end, frames)]
    half = 0.5 * ln[slot]
    control = hermite_control(f0, f1, SPAN_SHAPE[0] * half, SPAN_SHAPE[1] * half)
    return Spans(slot, np.minimum(slot, last[run] - 1), run, control, lo, hi)
