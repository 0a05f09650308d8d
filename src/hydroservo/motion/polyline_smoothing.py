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

The curve: at each inner vertex the tangent and the signed curvature of the circle through
it and its two neighbours (exact for a polyline inscribed in a circle, second order on any
smooth curve); each span is the quintic G2 Hermite between its two vertex frames, with its
inner control points at a fifth of the chord (the speed of the Bezier nearly constant: the
span is close to the circle arc it stands for). A cubic spline was not taken: it is C2 but
cannot meet a line's zero curvature and tangent at once where the run meets the program.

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

__all__ = [
    "RUN_LINES",
    "RUN_RATIO",
    "RUN_TURN",
    "SPAN_SHAPE",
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


def _vertex_frames(segs, turn):
    """Per join j (vertex V_j+1): its point, the unit tangent and signed curvature of the
    circle through it and its neighbours V_j, V_j+2, and the direction angle of line j."""
    ln, ux, uy = segs.length, segs.ux, segs.uy
    x, y = segs.sx[:-1] + ux[:-1] * ln[:-1], segs.sy[:-1] + uy[:-1] * ln[:-1]
    span = np.hypot(ln[:-1] * ux[:-1] + ln[1:] * ux[1:], ln[:-1] * uy[:-1] + ln[1:] * uy[1:])
    kappa = 2.0 * np.sin(turn) / np.maximum(span, 1e-300)
    angle = np.arctan2(uy[:-1], ux[:-1])
    tangent = angle + np.arcsin(np.clip(0.5 * kappa * ln[:-1], -1.0, 1.0))
    return x, y, np.cos(tangent), np.sin(tangent), kappa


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


def _end_frames(segs, turn, frames, first, last, stopped, in_run):
    """Per run: the first and last segment the curve runs along, and its frames there."""
    n = len(segs.kind)
    x, y, _, _, kappa = frames
    ln = segs.length
    ang = np.arctan2(segs.uy, segs.ux)
    # at the start: a stop, a tangent neighbour, or a corner (the first line stays a line)
    before = np.maximum(first - 1, 0)
    stop0 = (first == 0) | stopped[before]
    tangent0 = ~stop0 & (np.abs(turn[before]) <= np.abs(turn[first])) & ~in_run[before]
    corner0 = ~stop0 & ~tangent0
    t_one = ang[first] - np.arcsin(np.clip(0.5 * kappa[first] * ln[first], -1.0, 1.0))
    nb = segs.frame(before, ln[before])
    start = [np.where(tangent0, nb[0], segs.sx[first]), np.where(tangent0, nb[1], segs.sy[first]),
             np.where(tangent0, nb[2], np.where(stop0, np.cos(t_one), segs.ux[first])),
             np.where(tangent0, nb[3], np.where(stop0, np.sin(t_one), segs.uy[first])),
             np.where(tangent0, nb[4], np.where(stop0, kappa[first], 0.0))]  # fmt: skip
    start[0] = np.where(corner0, x[first], start[0])
    start[1] = np.where(corner0, y[first], start[1])
    # at the end, the mirror
    after = np.minimum(last + 1, n - 1)
    stop1 = (last == n - 1) | stopped[np.minimum(last, n - 2)]
    tangent1 = ~stop1 & (np.abs(turn[np.minimum(last, n - 2)]) <= np.abs(turn[last - 1]))
    tangent1 &= ~in_run[after]
    corner1 = ~stop1 & ~tangent1
    t_one = ang[last] + np.arcsin(np.clip(0.5 * kappa[last - 1] * ln[last], -1.0, 1.0))
    na = segs.frame(after, np.zeros(after.size))
    ex, ey = segs.sx[last] + segs.ux[last] * ln[last], segs.sy[last] + segs.uy[last] * ln[last]
    end = [np.where(tangent1, na[0], np.where(corner1, x[last - 1], ex)),
           np.where(tangent1, na[1], np.where(corner1, y[last - 1], ey)),
           np.where(tangent1, na[2], np.where(stop1, np.cos(t_one), segs.ux[last])),
           np.where(tangent1, na[3], np.where(stop1, np.sin(t_one), segs.uy[last])),
           np.where(tangent1, na[4], np.where(stop1, kappa[last - 1], 0.0))]  # fmt: skip
    return first + corner0, last - corner1, start, end


def smooth_runs(segs, turn, first, last, stopped) -> Spans:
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
    frames = _vertex_frames(segs, turn)
    lo, hi, start, end = _end_frames(segs, turn, frames, first, last, stopped, in_run)
    counts = hi - lo + 1
    run = np.repeat(np.arange(first.size), counts)
    offset = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = lo[run] + np.arange(run.size) - offset[run]
    head, tail = slot == lo[run], slot == hi[run]
    before, here = np.maximum(slot - 1, 0), np.minimum(slot, n - 2)
    f0 = [np.where(head, s[run], f[before]) for s, f in zip(start, frames)]
    f1 = [np.where(tail, e[run], f[here]) for e, f in zip(end, frames)]
    half = 0.5 * segs.length[slot]
    control = hermite_control(f0, f1, SPAN_SHAPE[0] * half, SPAN_SHAPE[1] * half)
    return Spans(slot, np.minimum(slot, last[run] - 1), run, control, lo, hi)
