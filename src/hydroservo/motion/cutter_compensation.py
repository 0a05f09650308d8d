"""Cutter radius compensation (G41/G42): the tool-centre path of a programmed contour.

A part program written with G41 (tool left of the path) or G42 (tool right of it) gives
the part's outline; the controller moves the tool centre at the tool radius ``r`` from it.
:func:`offset_path` computes that tool path from the programmed :class:`~.segments.Line`
and :class:`~.segments.Arc` segments, as LinuxCNC does (its interpreter's rules for the
entry move, corners and refusals are the reference).

Rules
-----
Side
    ``"left"`` (G41) keeps the tool on the left of the programmed path, looking along the
    direction of travel; ``"right"`` (G42) on the right. The two are mirror images.
Lines
    Each line is moved along its normal, to the compensation side, by ``r``.
Arcs
    Each arc keeps its centre and direction; its radius grows by ``r`` when the tool is
    outside it (G41 on a clockwise arc, G42 on a counter-clockwise one) and shrinks by
    ``r`` when inside. An inside arc whose radius is not larger than ``r`` (the tool does
    not fit in it) is refused.
Tangent joints
    Where a segment ends in the direction the next one starts (a line into a tangent arc,
    two collinear lines), both offset elements meet at one point: no corner element.
Outside corners
    Where the path turns away from the tool (a right turn under G41, a left turn under
    G42, or a reversal), the offset elements are joined by an arc of radius ``r`` about the
    programmed corner, at the feed of the segment after the corner. Before a rapid no arc
    is added: the rapid goes straight from where the tool is to its offset end.
Inside corners
    Where the path turns towards the tool, both offset elements are trimmed at their
    intersection (line-line, line-arc or arc-arc) nearest the corner. If they do not
    intersect within both elements, or trimming leaves an element of no length or
    reversed (the tool is wider than the corner or slot), the corner is a gouge: refused.
Entry move
    With ``entry=True`` the first segment is the move that turns compensation on (the G41
    or G42 block): the tool goes from its programmed start, which is not compensated, to
    the programmed end moved by ``r`` (a line: along its normal, straight there; an arc:
    along its radius, on the circle through the start whose centre is on the line from
    that point to the programmed centre); the corner to the next element is then an
    ordinary corner (LinuxCNC's ``convert_straight_comp1`` and ``convert_arc_comp1``). An
    entry move whose end is not farther than ``r`` from its start is refused.
Exit move
    With ``exit=True`` the last segment is the move after G40 (a straight line): the tool
    goes straight from the last offset point to that move's programmed end.
Closed contours
    With ``closed=True`` (and no entry or exit move) the last segment's end joins the first
    segment's start as one more corner, as for a contour cut all round.

Each offset element keeps its segment's feed, rapid flag, dwell and rapid profile; a
corner arc has the feed of the segment after it. A refusal is a
:class:`CompensationError`, an :class:`~.errors.InputError` that names the segment
(``index``, 0-based in ``segments``) so the G-code reader can name the line: an inside
arc smaller than the tool names that arc; a gouge names the segment whose inside corner
the tool cannot reach, or whose offset vanishes between its two inside corners.

Differences from LinuxCNC: joins within 1e-9 rad of tangent are tangent (LinuxCNC: 0.01
rad, where it goes straight to the next offset point instead); a tangent reversal onto
an outside arc (its "h" shape) is an outside corner here. As in LinuxCNC, only adjacent
elements are checked against each other: an offset that crosses a non-adjacent one is
not found.

Examples
--------
A G-code reader collects the moves from the G41/G42 block to the one after G40, and maps
each tool-path element back to its block with :func:`offset_path_with_sources`:

>>> from hydroservo.motion.segments import Line
>>> moves = [Line((-1.0, 0.0), (0.0, 0.0), 1.0), Line((0.0, 0.0), (1.0, 0.0), 1.0),
...          Line((1.0, 0.0), (1.0, -1.0), 1.0), Line((1.0, -1.0), (2.0, -2.0), 1.0)]
>>> for i, s in offset_path_with_sources(moves, "left", 0.1):
...     print(i, type(s).__name__, tuple(round(c, 3) for c in s.end))
0 Line (0.0, 0.1)
1 Line (1.0, 0.1)
2 Arc (1.1, 0.0)
2 Line (1.1, -1.0)
3 Line (2.0, -2.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

from hydroservo.errors import InputError
from hydroservo.motion.segments import Arc, Line, Segment

__all__ = ["CompensationError", "offset_path", "offset_path_with_sources"]

# Relative tolerance (of the path's size) below which two points are one and a join is
# tangent (no corner element).
POINT_TOLERANCE = 1e-9
# A turn smaller than this (radians) is no corner: the segments are tangent.
TANGENT_ANGLE = 1e-9


class CompensationError(InputError):
    """A path the controller refuses under cutter compensation.

    Parameters
    ----------
    index : int
        Segment (0-based, in the ``segments`` given to :func:`offset_path`) where it fails.
    reason : str
        What is wrong, in one line.
    """

    def __init__(self, index: int, reason: str):
        super().__init__(f"cutter compensation: segment {index + 1}: {reason}")
        self.index, self.reason = index, reason


@dataclass
class _Element:
    """One offset element: a line (origin, unit direction) or an arc (centre, radius,
    orientation, start angle), between path parameters u0 and u1 (distance along a line,
    angle along an arc)."""

    source: int
    segment: Segment
    kind: Literal["line", "arc"]
    origin: tuple[float, float]
    direction: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    orient: float = 0.0
    angle0: float = 0.0
    u0: float = 0.0
    u1: float = 0.0

    def point(self, u: float) -> tuple[float, float]:
        if self.kind == "line":
            return (self.origin[0] + u * self.direction[0], self.origin[1] + u * self.direction[1])
        a = self.angle0 + self.orient * u
        return (
            self.origin[0] + self.radius * math.cos(a),
            self.origin[1] + self.radius * math.sin(a),
        )

    def parameter(self, p: tuple[float, float], ref: float) -> float:
        """Parameter of a point on the element's line or circle (on a circle, of the turns
        the one closest to ``ref``)."""
        dx, dy = p[0] - self.origin[0], p[1] - self.origin[1]
        if self.kind == "line":
            return dx * self.direction[0] + dy * self.direction[1]
        u = ((math.atan2(dy, dx) - self.angle0) * self.orient) % (2 * math.pi)
        return min((u - 2 * math.pi, u, u + 2 * math.pi), key=lambda v: abs(v - ref))

    def length(self) -> float:
        scale = 1.0 if self.kind == "line" else self.radius
        return (self.u1 - self.u0) * scale

    def build(self, start: tuple[float, float], end: tuple[float, float]) -> Segment:
        if self.kind == "line":
            return replace(self.segment, start=start, end=end)
        return replace(self.segment, start=start, end=end, center=self.origin)


def _normal(t: tuple[float, float], sign: float) -> tuple[float, float]:
    """Unit normal to the compensation side of unit direction ``t`` (sign +1: left)."""
    return (-sign * t[1], sign * t[0])


def _shift(p: tuple[float, float], n: tuple[float, float], r: float) -> tuple[float, float]:
    return (p[0] + r * n[0], p[1] + r * n[1])


def _offset_element(i: int, seg: Segment, sign: float, r: float, tol: float) -> _Element:
    if isinstance(seg, Line):
        t = seg.tangent(False)
        n = _normal(t, sign)
        return _Element(i, seg, "line", _shift(seg.start, n, r), t, u1=seg.length)
    if isinstance(seg, Arc):
        # The left of a counter-clockwise arc is its inside.
        grow = -sign * seg.orient
        radius = seg.radius + grow * r
        if radius <= tol:
            raise CompensationError(
                i,
                f"the tool (radius {r:g} in) does not fit in the inside arc of radius "
                f"{seg.radius:g} in",
            )
        return _Element(
            i,
            seg,
            "arc",
            seg.center,
            radius=radius,
            orient=seg.orient,
            angle0=seg.start_angle,
            u1=seg.sweep,
        )
    raise TypeError(f"not a Line or an Arc: {seg!r}")


def _candidates(a: _Element, b: _Element) -> list[tuple[float, float]]:
    """Intersections of the full lines/circles of two elements."""
    if a.kind == "line" and b.kind == "line":
        d, e = a.direction, b.direction
        den = d[0] * e[1] - d[1] * e[0]
        if abs(den) < 1e-15:
            return []
        qx, qy = b.origin[0] - a.origin[0], b.origin[1] - a.origin[1]
        t = (qx * e[1] - qy * e[0]) / den
        return [a.point(t)]
    if a.kind == "arc" and b.kind == "line":
        a, b = b, a
    if a.kind == "line":  # line a, circle b
        fx, fy = a.origin[0] - b.origin[0], a.origin[1] - b.origin[1]
        pb = fx * a.direction[0] + fy * a.direction[1]
        c = fx * fx + fy * fy - b.radius**2
        disc = pb * pb - c
        if disc < 0:
            if disc > -1e-12 * b.radius**2:
                disc = 0.0
            else:
                return []
        root = math.sqrt(disc)
        return [a.point(-pb - root), a.point(-pb + root)]
    # two circles
    dx, dy = b.origin[0] - a.origin[0], b.origin[1] - a.origin[1]
    d = math.hypot(dx, dy)
    if d < 1e-15:
        return []
    x = (d * d + a.radius**2 - b.radius**2) / (2 * d)
    h2 = a.radius**2 - x * x
    if h2 < 0:
        if h2 > -1e-12 * a.radius**2:
            h2 = 0.0
        else:
            return []
    h = math.sqrt(h2)
    ux, uy = dx / d, dy / d
    mx, my = a.origin[0] + x * ux, a.origin[1] + x * uy
    return [(mx - h * uy, my + h * ux), (mx + h * uy, my - h * ux)]


def _gouge(index: int, r: float) -> CompensationError:
    return CompensationError(
        index,
        f"gouge: the tool (radius {r:g} in) does not fit in the inside corner at the "
        "start of this segment",
    )


def _trim(a: _Element, b: _Element, corner: tuple[float, float], r: float, tol: float):
    """Trim the end of ``a`` and the start of ``b`` at their intersection (inside corner)."""
    best = None
    for p in _candidates(a, b):
        ua, ub = a.parameter(p, a.u1), b.parameter(p, b.u0)
        eps_a = tol / (a.radius if a.kind == "arc" else 1.0)
        eps_b = tol / (b.radius if b.kind == "arc" else 1.0)
        if not (a.u0 - eps_a <= ua <= a.u1 + eps_a and b.u0 - eps_b <= ub <= b.u1 + eps_b):
            continue
        dist = math.dist(p, corner)
        if best is None or dist < best[0]:
            best = (dist, ua, ub)
    if best is None:
        raise _gouge(b.source, r)
    a.u1, b.u0 = min(best[1], a.u1), max(best[2], b.u0)


def _entry_element(seg: Segment, sign: float, r: float, tol: float) -> _Element:
    """The entry move, from the uncompensated start (LinuxCNC's ``comp1`` moves)."""
    if not math.dist(seg.start, seg.end) > r + tol:
        raise CompensationError(
            0,
            f"the entry move ({math.dist(seg.start, seg.end):g} in from start to end) is "
            f"not longer than the tool radius ({r:g} in)",
        )
    if isinstance(seg, Line):
        # straight to the programmed end moved by r along the line's normal
        end = _shift(seg.end, _normal(seg.tangent(False), sign), r)
        d = (end[0] - seg.start[0], end[1] - seg.start[1])
        length = math.hypot(*d)
        return _Element(0, seg, "line", seg.start, (d[0] / length, d[1] / length), u1=length)
    if not isinstance(seg, Arc):
        raise TypeError(f"not a Line or an Arc: {seg!r}")
    # An arc: to the programmed end moved by r along its radius, on the circle through
    # the start whose centre lies on the line from that point to the programmed centre.
    grow = -sign * seg.orient
    if grow < 0 and seg.radius <= r + tol:
        raise CompensationError(
            0,
            f"the tool (radius {r:g} in) does not fit in the inside arc of radius "
            f"{seg.radius:g} in",
        )
    cx, cy = seg.center
    ex, ey = seg.end
    k = grow * r / math.dist(seg.end, seg.center)
    end = (ex + k * (ex - cx), ey + k * (ey - cy))
    ab = (cx - end[0], cy - end[1])
    ab_len = math.hypot(*ab)
    chord = (seg.start[0] - end[0], seg.start[1] - end[1])
    chord_len = math.hypot(*chord)
    cos_a = (ab[0] * chord[0] + ab[1] * chord[1]) / (ab_len * chord_len)
    if abs(cos_a) < 1e-9:
        raise CompensationError(0, "the compensated entry arc has no centre (a half turn)")
    c_len = 0.5 * chord_len / cos_a
    center = (end[0] + c_len * ab[0] / ab_len, end[1] + c_len * ab[1] / ab_len)
    angle0 = math.atan2(seg.start[1] - center[1], seg.start[0] - center[0])
    angle1 = math.atan2(end[1] - center[1], end[0] - center[0])
    sweep = ((angle1 - angle0) * seg.orient) % (2 * math.pi)
    return _Element(
        0,
        seg,
        "arc",
        center,
        radius=abs(c_len),
        orient=seg.orient,
        angle0=angle0,
        u1=sweep,
    )


def offset_path_with_sources(
    segments: Sequence[Segment],
    side: Literal["left", "right"],
    radius: float,
    *,
    entry: bool = True,
    exit: bool = True,
    closed: bool = False,
) -> list[tuple[int, Segment]]:
    """The tool-centre path under cutter compensation, each element with its source.

    Parameters and rules as :func:`offset_path`.

    Returns
    -------
    list of (int, Line or Arc)
        The tool path in order, each element with the index (in ``segments``) of the
        programmed segment it comes from; a corner arc comes from the segment after it.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' (G41) or 'right' (G42), got {side!r}")
    if not (radius >= 0 and math.isfinite(radius)):
        raise InputError(f"cutter compensation: tool radius must be >= 0, got {radius!r}")
    segs = list(segments)
    if not segs:
        return []
    if closed and (entry or exit):
        raise ValueError("a closed contour has no entry or exit move")
    if entry and exit and len(segs) < 2:
        raise ValueError("an entry and an exit move need two segments")
    sign = 1.0 if side == "left" else -1.0
    r = float(radius)
    size = max(max(abs(c) for s in segs for c in (*s.start, *s.end)), r, 1.0)
    tol = POINT_TOLERANCE * size

    for i in range(1, len(segs)):
        if math.dist(segs[i - 1].end, segs[i].start) > tol:
            raise CompensationError(
                i,
                f"does not start where the segment before it ends ({segs[i].start} is "
                f"not {segs[i - 1].end})",
            )

    if closed and math.dist(segs[-1].end, segs[0].start) > tol:
        raise CompensationError(len(segs) - 1, "a closed contour must end where it starts")

    exit_seg = segs[-1] if exit else None
    if exit_seg is not None and not isinstance(exit_seg, Line):
        raise CompensationError(len(segs) - 1, "the move after G40 must be a straight line")
    body_end = len(segs) - 1 if exit else len(segs)

    elements: list[_Element] = []
    first = 0
    if entry:
        elements.append(_entry_element(segs[0], sign, r, tol))
        first = 1
    for i in range(first, body_end):
        elements.append(_offset_element(i, segs[i], sign, r, tol))

    # Corners: between consecutive programmed segments (and last -> first if closed).
    joins = [(k, k + 1) for k in range(len(elements) - 1)]
    if closed and len(elements) > 1:
        joins.append((len(elements) - 1, 0))
    corner_arcs: dict[int, Arc] = {}  # element index b -> arc before it
    kinds: dict[int, str] = {}
    for ka, kb in joins:
        a, b = elements[ka], elements[kb]
        sa, sb = segs[a.source], segs[b.source]
        corner = sb.start
        t_in, t_out = sa.tangent(True), sb.tangent(False)
        cross = t_in[0] * t_out[1] - t_in[1] * t_out[0]
        dot = t_in[0] * t_out[0] + t_in[1] * t_out[1]
        angle = math.atan2(cross, dot)
        if abs(angle) < TANGENT_ANGLE or r == 0:
            kinds[kb] = "tangent"
        elif sign * angle < 0 or abs(abs(angle) - math.pi) < TANGENT_ANGLE:
            kinds[kb] = "outside"
        else:
            kinds[kb] = "inside"
            _trim(a, b, corner, r, tol)
    for el in elements:
        if el.length() <= tol:
            raise CompensationError(
                el.source,
                f"gouge: the tool (radius {r:g} in) does not fit: trimmed at its inside "
                "corners, the offset of this segment vanishes",
            )

    # Build the segments: the end points of each trimmed element; snap joins.
    points = [(el.point(el.u0), el.point(el.u1)) for el in elements]
    if entry:  # from exactly where the tool is
        points[0] = (segs[0].start, points[0][1])
    for ka, kb in joins:
        if kinds[kb] in ("tangent", "inside"):
            points[kb] = (points[ka][1], points[kb][1])
        elif kinds[kb] == "outside":
            b = elements[kb]
            sb = segs[b.source]
            if sb.rapid:  # no corner arc: straight from where the tool is
                points[kb] = (points[ka][1], points[kb][1])
            else:
                corner_arcs[kb] = Arc(
                    points[ka][1],
                    points[kb][0],
                    sb.speed,
                    center=sb.start,
                    direction="cw" if sign > 0 else "ccw",
                )
    if closed and len(elements) > 1 and kinds.get(0) in ("tangent", "inside"):
        last = len(elements) - 1
        points[last] = (points[last][0], points[0][0])
    for k, el in enumerate(elements):  # a whole circle ends where it starts
        if el.kind == "arc" and el.u1 - el.u0 >= 2 * math.pi - TANGENT_ANGLE:
            points[k] = (points[k][0], points[k][0])

    out: list[tuple[int, Segment]] = []
    for k, el in enumerate(elements):
        if k in corner_arcs and not (closed and k == 0):
            out.append((el.source, corner_arcs[k]))
        out.append((el.source, el.build(*points[k])))
    if closed and 0 in corner_arcs:
        out.append((elements[0].source, corner_arcs[0]))
    if exit_seg is not None:
        start = out[-1][1].end if out else exit_seg.start
        if math.dist(start, exit_seg.end) > tol:
            out.append((len(segs) - 1, replace(exit_seg, start=start)))
    return out


def offset_path(
    segments: Sequence[Segment],
    side: Literal["left", "right"],
    radius: float,
    *,
    entry: bool = True,
    exit: bool = True,
    closed: bool = False,
) -> list[Segment]:
    """The tool-centre path of programmed segments under cutter compensation.

    Parameters
    ----------
    segments : sequence of Line or Arc
        The programmed moves, a connected chain. With ``entry`` the first is the move that
        turns compensation on, from the uncompensated tool position; with ``exit`` the
        last is the move after G40.
    side : {"left", "right"}
        G41 (tool left of the path) or G42 (tool right of it).
    radius : float
        Tool radius, in (>= 0; 0 gives the programmed path).
    entry, exit : bool
        Whether the first (last) segment is the entry (exit) move; see the module rules.
    closed : bool
        Join the last segment's end to the first one's start as a corner (a closed contour
        without entry or exit move).

    Returns
    -------
    list of Line or Arc
        The tool path, connected: offset elements, corner arcs, entry and exit moves.

    Raises
    ------
    CompensationError
        An inside arc smaller than the tool, a gouge at an inside corner, an entry move not
        longer than the tool radius, or an exit move that is an arc.
    """
    return [
        seg
        for _, seg in offset_path_with_sources(
            segments, side, radius, entry=entry, exit=exit, closed=closed
        )
    ]
