"""Arcs and splines for the G-code interpreter.

G2/G3 arcs by I/J (incremental, or absolute with G90.1) or R, full circles, P turns and
helices (the XY speed is the feed's XY share); in G18/G19 an arc runs as its XY projection
(X or Y moves along a line), as chords within ``spline_tolerance``, each at the XY speed
the projection has there. Arc centres are checked as LinuxCNC checks them (the radii at
both ends agree within ``ARC_CENTRE_TOLERANCE_IN``/``_MM`` or 0.1 %). G5 (cubic), G5.1
(quadratic), G5.2/G5.3 (NURBS by control points) and G6.2 (NURBS with knots) trace the
curve as chords within ``spline_tolerance`` (:mod:`hydroservo.motion.splines`: 1e-5 in by
default).
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

from hydroservo.errors import Notice
from hydroservo.motion.gcode.moves import end_z, move_time, offset, offset_z, trace
from hydroservo.motion.gcode.state import MM, PLANE_AXES, PLANES, ReaderState
from hydroservo.motion.gcode.words import Block, LineError, Word
from hydroservo.motion.segments import ARC_RADIUS_TOLERANCE, MAX_COORDINATE, Arc
from hydroservo.motion.splines import bezier, chord_points, clamped_uniform_knots, nurbs

__all__ = [
    "ARC_CENTRE_TOLERANCE_IN",
    "ARC_CENTRE_TOLERANCE_MM",
    "ARC_RELATIVE_TOLERANCE",
]

# Arc centre tolerance (LinuxCNC's CENTER_ARC_RADIUS_TOLERANCE_INCH/_MM: what rounding
# the end points and centre to 0.001 in or 0.01 mm can make: 0.00283 in in inch programs,
# 0.0283 mm in mm programs), and the relative tolerance.
ARC_CENTRE_TOLERANCE_IN = 2 * 0.001 * math.sqrt(2)
ARC_CENTRE_TOLERANCE_MM = 2 * 0.01 * math.sqrt(2)
ARC_RELATIVE_TOLERANCE = 0.001


def _arc(reader: ReaderState, block: Block, end: tuple[float, float], z: float) -> None:
    """G2/G3 in the plane of G17, G18 or G19, with a helical part along the plane's normal.
    In G17 an XY arc (its XY speed the feed's XY share); in G18/G19 the arc's XY projection
    (X or Y moves along a line; with a helix both), as chords within the spline tolerance,
    each at the XY speed the projection has there."""
    state = reader.state
    clockwise = state.motion == 2
    a, b, n, offsets = PLANE_AXES[state.plane]
    plane_words = "XYZ"[a] + "XYZ"[b]
    start3 = (*state.position, state.z)
    end3 = (*end, z)
    if not block.has(plane_words + "@^") and not block.has(offsets):
        raise LineError(
            f"G{state.motion}", f"an arc needs its end point or centre words ({offsets})"
        )
    for letter in "IJK":
        if letter in block.values and letter not in offsets:
            raise LineError(
                block.text(letter),
                f"{letter} is no centre offset in the {PLANES[state.plane]} plane "
                f"(G{state.plane}: {offsets[0]} and {offsets[1]})",
            )
    plane_comp = reader.comp is not None and reader.comp.plane != 17
    if plane_comp and reader.comp.plane != state.plane:
        raise LineError(f"G{state.motion}", "an arc in another plane than cutter compensation's")
    offset3 = (*offset(reader), offset_z(reader))
    absolute = None if state.arc_centres_incremental else (offset3[a], offset3[b])
    ps, pe = (start3[a], start3[b]), (end3[a], end3[b])
    center = _arc_center(ps, pe, block, state.units, clockwise, absolute, offsets)
    if max(abs(center[0]), abs(center[1])) > MAX_COORDINATE:
        raise LineError(block.first("R" + offsets), f"arc centre beyond +-{MAX_COORDINATE:g} in")
    radius = math.dist(ps, center)
    a0 = math.atan2(ps[1] - center[1], ps[0] - center[0])
    a1 = math.atan2(pe[1] - center[1], pe[0] - center[0])
    orient = -1.0 if clockwise else 1.0
    sweep = ((a1 - a0) * orient) % (2 * math.pi)
    sweep = sweep if sweep > 1e-12 else 2 * math.pi
    turns = block.value("P", 1.0)  # LinuxCNC: P turns, P - 1 full circles before the arc
    if turns != int(turns) or turns < 1:
        raise LineError(block.text("P"), "P must be a whole number of turns (1, 2, ...)")
    extra = int(turns) - 1
    sweep += 2 * math.pi * extra
    rise = end3[n] - start3[n]
    seconds = move_time(reader, block, math.hypot(radius * sweep, rise))
    if state.plane == 17 or plane_comp:
        # an XY arc; under cutter compensation in G18 an arc in (Z, X), offset and
        # projected when compensation ends (compensation.compensate)
        if plane_comp and rise:
            raise LineError(
                f"G{state.motion}", "a helix with cutter compensation in the XZ plane on"
            )
        speed = radius * sweep / seconds
        direction = "cw" if clockwise else "ccw"
        start, stop = (state.position, end) if not plane_comp else (ps, pe)
        for _ in range(extra):
            reader.moves.append((block.number, Arc(start, start, speed, center, direction)))
        reader.moves.append((block.number, Arc(start, stop, speed, center, direction)))
        return
    angles = _arc_angles(a0, orient, sweep, radius, reader.spline_tolerance)
    theta = a0 + orient * angles
    points = np.empty((angles.size, 3))
    points[:, a] = center[0] + radius * np.cos(theta)
    points[:, b] = center[1] + radius * np.sin(theta)
    points[:, n] = start3[n] + rise * angles / sweep
    points[-1] = end3
    trace(reader, block, points, seconds)


def _arc_angles(a0: float, orient: float, sweep: float, radius: float, tol: float) -> np.ndarray:
    """Angles (0 .. sweep, from the start at a0 in the direction orient) of the chords of
    an arc within ``tol`` of it, broken where the projection on either axis reverses
    (every quarter circle)."""
    step = 2 * math.acos(max(1 - tol / radius, -1.0)) if radius > tol else math.pi / 2
    quarters = [k * math.pi / 2 for k in range(1, 4 * math.ceil(sweep / (2 * math.pi)) + 1)]
    phase = (a0 * orient) % (math.pi / 2)
    edges = [0.0] + [q - phase for q in quarters if 1e-9 < q - phase < sweep - 1e-9] + [sweep]
    return np.concatenate(
        [
            np.linspace(lo, hi, max(1, math.ceil((hi - lo) / step)) + 1)[:-1]
            for lo, hi in itertools.pairwise(edges)
        ]
        + [[sweep]]
    )


def _arc_center(
    start: tuple[float, float],
    end: tuple[float, float],
    block: Block,
    scale: float,
    clockwise: bool,
    absolute_offset: tuple[float, float] | None = None,
    letters: str = "IJ",
) -> tuple[float, float]:
    """The centre of an arc in its plane's coordinates, given by its R radius or its
    centre offsets ``letters`` (I/J in G17, K/I in G18, J/K in G19) from the start (or, with
    ``absolute_offset``, G90.1, as a point in the work coordinates)."""
    if "R" in block.values:
        r = block.value("R") * scale
        chord = math.dist(start, end)
        if chord == 0:
            raise LineError(
                block.text("R"), "an R arc needs distinct end points (use I/J for a full circle)"
            )
        if chord > 2 * abs(r) * (1 + ARC_RADIUS_TOLERANCE):
            raise LineError(
                block.text("R"),
                f"arc radius does not fit its end points "
                f"(radius {abs(r):.6g} in, chord {chord:.6g} in)",
            )
        half = chord / 2
        # a half circle written with R: its chord is the diameter up to rounding (the
        # centre within 1e-6 r of the chord's middle is on it, so tangents meet exactly)
        h2 = r * r - half * half
        h = math.sqrt(h2) if h2 > 1e-12 * r * r else 0.0
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
        # Centre to the right of the chord for a short clockwise arc, left for ccw.
        side = -1.0 if clockwise else 1.0
        if r < 0:
            side = -side
        return (mx - side * h * uy, my + side * h * ux)
    if not block.has(letters):
        raise LineError(
            "G2" if clockwise else "G3",
            f"an arc needs {letters[0]}/{letters[1]} centre offsets or an R radius",
        )
    base = start if absolute_offset is None else absolute_offset
    cx = base[0] + block.value(letters[0], 0.0) * scale
    cy = base[1] + block.value(letters[1], 0.0) * scale
    r0, r1 = math.dist(start, (cx, cy)), math.dist(end, (cx, cy))
    # LinuxCNC's rule (interp_arc.cc): refuse when the radii differ by more than 100
    # times the tolerance, or by more than the tolerance and 0.1 % of the radius.
    tolerance = ARC_CENTRE_TOLERANCE_IN if scale == 1.0 else ARC_CENTRE_TOLERANCE_MM * MM
    error = abs(r1 - r0)
    if (
        min(r0, r1) < 1e-9
        or error > 100 * tolerance
        or (error > tolerance and error > ARC_RELATIVE_TOLERANCE * max(r0, r1))
    ):
        raise LineError(
            block.first(letters),
            f"arc radius does not fit its end points (start radius {r0:.6g} in, "
            f"end radius {r1:.6g} in; a CNC accepts a difference up to "
            f"{tolerance:.3g} in or 0.1 %)",
        )
    chord = math.dist(start, end)
    if error > 1e-12 and chord > 0:
        # Within the tolerance LinuxCNC runs a spiral; the contour's arcs are circular, so
        # the arc is the one through both end points whose centre is nearest the given one
        # (off the spiral by at most half the radius difference).
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        nx, ny = -(end[1] - start[1]) / chord, (end[0] - start[0]) / chord
        along = (cx - mx) * nx + (cy - my) * ny
        if error > 1e-6:
            warnings.warn(
                "arcs whose end radius differs from the start radius (within a CNC's "
                "tolerance) run as the arc through both end points with the centre "
                "nearest the programmed one",
                Notice,
                stacklevel=2,
            )
        return (mx + along * nx, my + along * ny)
    return (cx, cy)


def _spline(reader: ReaderState, block: Block, end: tuple[float, float]) -> tuple[float, float]:
    """G5 (cubic), G5.1 (quadratic), G5.2 (NURBS control points, up to G5.3) and G6.2
    (NURBS with knots): the curve in the plane, as chords within ``spline_tolerance``
    (its XY projection in G18/G19), at the feed; see :mod:`hydroservo.motion.splines`."""
    state = reader.state
    code = state.motion
    a, b, n, _ = PLANE_AXES[state.plane]
    z = end_z(reader, block)
    start3 = np.array([*state.position, state.z])
    end3 = np.array([*end, z])
    units = state.units
    word = f"G{code:g}"
    if code in (5, 5.1):
        if not block.has("XYZ"[a] + "XYZ"[b]):
            raise LineError(word, f"{word} needs its end point")
        if block.has("IJ") and not (block.has("I") and block.has("J")):
            raise LineError(word, f"{word} needs both I and J, or neither")
        if code == 5.1 and not block.has("IJ"):
            raise LineError(word, "G5.1 needs I and J (the control point from the start)")
        first = (
            (block.value("I") * units, block.value("J") * units)
            if block.has("IJ")
            else reader.spline_continuation
        )
        if first is None:
            raise LineError(word, "G5 without I and J needs a G5 before it (I J continue its P Q)")
        ps, pe = start3[[a, b]], end3[[a, b]]
        control = [ps, ps + first]
        if code == 5:
            if not (block.has("P") and block.has("Q")):
                raise LineError(word, "G5 needs both P and Q (the end's control point)")
            last = np.array([block.value("P"), block.value("Q")]) * units
            control += [pe + last, pe]
            reader.spline_continuation = (-last[0], -last[1])
        else:
            control.append(pe)
        curve, lo, hi, breaks = bezier(control), 0.0, 1.0, ()
    elif code == 5.2:
        return _nurbs_point(reader, block, end3, a, b)
    else:
        return _nurbs_knot(reader, block, end3, a, b)
    _trace_curve(reader, block, curve, lo, hi, breaks, start3, end3, a, b, n)
    return (float(end3[0]), float(end3[1]))


def _trace_curve(reader, block, curve, lo, hi, breaks, start3, end3, a, b, n) -> None:
    """The curve (plane coordinates a, b) as chords, the normal axis from start to end."""
    pts = chord_points(curve, lo, hi, reader.spline_tolerance, breaks)
    points = np.empty((len(pts), 3))
    points[:, a], points[:, b] = pts[:, 0], pts[:, 1]
    points[:, n] = np.linspace(start3[n], end3[n], len(pts))
    points[0], points[-1] = start3, end3
    trace(reader, block, points, move_time(reader, block, _length(points)))
    reader.state.z = float(end3[2])


def _length(points: np.ndarray) -> float:
    return float(np.sqrt((np.diff(points, axis=0) ** 2).sum(axis=1)).sum())


def _control_point_words(block, word: str, a: int, b: int) -> str:
    """The plane's two axis words (``"XY"`` in G17); a line that gives one of them gives
    both (a NURBS control point)."""
    plane_words = "XYZ"[a] + "XYZ"[b]
    if block.has(plane_words) and not (block.has(plane_words[0]) and block.has(plane_words[1])):
        raise LineError(word, f"give both {plane_words[0]} and {plane_words[1]} of a control point")
    return plane_words


def _nurbs_point(reader, block, end3, a, b) -> tuple[float, float]:
    """A G5.2 line: a control point (X Y in the plane, weight P) or, on the first line
    without them, the start's weight P; L the order (default 3)."""
    state, word = reader.state, "G5.2"
    plane_words = _control_point_words(block, word, a, b)
    spline = reader.spline
    if spline is None or spline["code"] != 5.2:
        start = np.array([*state.position, state.z])
        weight = block.value("P", 1.0) if not block.has(plane_words) else 1.0
        spline = reader.spline = dict(
            code=5.2, at=reader.pc, points=[start], weights=[weight], order=3
        )
    elif not block.has(plane_words) and block.has("P"):
        raise LineError(block.text("P"), "P without X and Y only for the first control point")
    if "L" in block.values:
        order = block.value("L")
        if order != int(order) or order < 2:
            raise LineError(block.text("L"), "the NURBS order L must be a whole number >= 2")
        if order > 3:  # LinuxCNC: L above 3 sets the order, else it stays 3
            spline["order"] = int(order)
    if block.has(plane_words):
        weight = block.value("P", -1.0)
        if weight <= 0:
            raise LineError(block.first("PXYZ"), "every NURBS control point needs a weight P > 0")
        spline["points"].append(end3)
        spline["weights"].append(weight)
    return state.position  # LinuxCNC: the point moves on G5.3


def _end_nurbs(reader: ReaderState, block: Block, word: Word) -> None:
    """G5.3: trace the NURBS of the G5.2 control points."""
    spline = reader.spline
    if spline is None or spline["code"] != 5.2:
        raise LineError(word.text, "G5.3 without G5.2 first")
    points, order = np.array(spline["points"]), spline["order"]
    if len(points) < order:
        raise LineError(
            word.text, f"a NURBS needs at least as many control points as its order L = {order}"
        )
    a, b, n, _ = PLANE_AXES[reader.state.plane]
    knots = clamped_uniform_knots(len(points), order)
    curve, lo, hi = nurbs(points[:, [a, b]], spline["weights"], knots, order)
    reader.spline = None
    _trace_curve(reader, block, curve, lo, hi, knots, points[0], points[-1], a, b, n)
    reader.state.position = (float(points[-1][0]), float(points[-1][1]))
    reader.state.motion = None
    reader.axes_used = True


def _nurbs_knot(reader, block, end3, a, b) -> tuple[float, float]:
    """A G6.2 line: control point X Y (in the plane) with weight R and knot K (P the order
    and Q the interpolation option on the first line), or a knot alone; the curve ends
    when the last ``order`` knots are equal."""
    state, word = reader.state, "G6.2"
    plane_words = _control_point_words(block, word, a, b)
    spline = reader.spline
    if spline is None or spline["code"] != 6.2:
        if "P" not in block.values:
            raise LineError(word, "give the NURBS order P on the first G6.2 line")
        spline = reader.spline = dict(code=6.2, at=reader.pc, entries=[], order=None)
    if "P" in block.values:
        order = block.value("P")
        if order != int(order) or order < 2:
            raise LineError(block.text("P"), "the NURBS order P must be a whole number >= 2")
        spline["order"] = int(order)
    if not (block.has(plane_words) or block.has("K")):
        return state.position
    entries = spline["entries"]
    if entries and block.value("R", 0.0) <= 0 and block.has(plane_words):
        raise LineError(word, "every NURBS control point needs a weight R > 0")
    if "K" not in block.values:
        raise LineError(word, "every NURBS line needs its knot K")
    entries.append(
        (end3 if block.has(plane_words) else None, block.value("R", 1.0), block.value("K"))
    )
    order = spline["order"]
    knots = [k for *_, k in entries]
    if len(entries) <= order or len(set(knots[-order:])) != 1:
        return state.position
    control = entries[: len(entries) - order]
    if any(p is None for p, *_ in control) or len(control) < order:
        raise LineError(
            word,
            f"a NURBS needs at least its order P = {order} control points before its last knots",
        )
    if any(np.diff(knots) < 0):
        raise LineError(block.text("K"), "the NURBS knots K must not decrease")
    points = np.array([p for p, *_ in control])
    curve, lo, hi = nurbs(points[:, [a, b]], [w for _, w, _ in control], knots, order)
    start3 = np.array([*state.position, state.z])
    reader.spline = None
    _trace_curve(
        reader, block, curve, lo, hi, knots, start3, points[-1], a, b, PLANE_AXES[state.plane][2]
    )
    state.motion = None
    return (float(points[-1][0]), float(points[-1][1]))
