"""Cutter radius compensation geometry (G41/G42): exact offsets, corners, refusals."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydroservo.errors import InputError
from hydroservo.motion.contour import Contour
from hydroservo.motion.cutter_compensation import CompensationError, offset_path
from hydroservo.motion.segments import Arc, Line
from hydroservo.scoring.path_error import nearest_point

F = 1.0
R = 0.1
TOL = 1e-12


def square(size=1.0):
    """A counter-clockwise square from the origin."""
    p = [(0.0, 0.0), (size, 0.0), (size, size), (0.0, size)]
    return [Line(p[k], p[(k + 1) % 4], F) for k in range(4)]


def stadium():
    """A rectangle with two tangent half-circle ends, counter-clockwise."""
    return [
        Line((0.0, 0.0), (2.0, 0.0), F),
        Arc((2.0, 0.0), (2.0, 2.0), F, center=(2.0, 1.0), direction="ccw"),
        Line((2.0, 2.0), (0.0, 2.0), F),
        Arc((0.0, 2.0), (0.0, 0.0), F, center=(0.0, 1.0), direction="ccw"),
    ]


def close(p, q, tol=TOL):
    return math.dist(p, q) <= tol


def assert_connected(path):
    for a, b in itertools.pairwise(path):
        assert close(a.end, b.start, 1e-12), (a, b)


def distance_to(segment, p):
    """Distance from point p to a programmed line or arc (independent of the module)."""
    if isinstance(segment, Line):
        (ax, ay), (bx, by) = segment.start, segment.end
        dx, dy = bx - ax, by - ay
        t = ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)
        t = min(1.0, max(0.0, t))
        return math.dist(p, (ax + t * dx, ay + t * dy))
    cx, cy = segment.center
    angle = (math.atan2(p[1] - cy, p[0] - cx) - segment.start_angle) * segment.orient
    if angle % (2 * math.pi) <= segment.sweep + 1e-12:
        return abs(math.dist(p, segment.center) - segment.radius)
    return min(math.dist(p, segment.start), math.dist(p, segment.end))


def distance_to_path(segments, p):
    return min(distance_to(s, p) for s in segments)


def samples(segment, n=25):
    xs, ys = segment.point_at(np.linspace(0.0, segment.length, n))
    return list(zip(xs.tolist(), ys.tolist()))


def mirror(segments):
    """Mirror image in the x axis: y -> -y, arcs change direction."""
    out = []
    for s in segments:
        a, b = (s.start[0], -s.start[1]), (s.end[0], -s.end[1])
        if isinstance(s, Arc):
            flip = "cw" if s.direction == "ccw" else "ccw"
            out.append(Arc(a, b, s.speed, center=(s.center[0], -s.center[1]), direction=flip))
        else:
            out.append(Line(a, b, s.speed, rapid=s.rapid))
    return out


# --- squares -------------------------------------------------------------------------------
def test_square_outside_corners_are_arcs_of_the_tool_radius_about_the_corners():
    path = offset_path(square(), "right", R, entry=False, exit=False, closed=True)
    assert [type(s).__name__ for s in path] == ["Line", "Arc"] * 4
    assert_connected(path)
    assert close(path[-1].end, path[0].start)
    lines, arcs = path[0::2], path[1::2]
    expected_lines = [
        ((0, -R), (1, -R)),
        ((1 + R, 0), (1 + R, 1)),
        ((1, 1 + R), (0, 1 + R)),
        ((-R, 1), (-R, 0)),
    ]
    for line, (a, b) in zip(lines, expected_lines):
        assert close(line.start, a) and close(line.end, b)
    for arc, corner in zip(arcs, [(1, 0), (1, 1), (0, 1), (0, 0)]):
        assert close(arc.center, corner)
        assert arc.radius == pytest.approx(R, abs=TOL)
        assert arc.direction == "ccw"
        assert arc.sweep == pytest.approx(math.pi / 2, abs=1e-9)


def test_square_inside_corners_are_trimmed_at_the_intersection():
    path = offset_path(square(), "left", R, entry=False, exit=False, closed=True)
    assert all(isinstance(s, Line) for s in path) and len(path) == 4
    assert_connected(path)
    corners = [(R, R), (1 - R, R), (1 - R, 1 - R), (R, 1 - R)]
    for k, line in enumerate(path):
        assert close(line.start, corners[k]) and close(line.end, corners[(k + 1) % 4])


# --- circles and tangent arcs ------------------------------------------------------------------
@pytest.mark.parametrize(
    "direction, side, radius",
    [
        ("ccw", "left", 1 - R),
        ("ccw", "right", 1 + R),
        ("cw", "left", 1 + R),
        ("cw", "right", 1 - R),
    ],
)
def test_circle_radius_shrinks_or_grows_by_the_tool_radius(direction, side, radius):
    circle = Arc((1.0, 0.0), (1.0, 0.0), F, center=(0.0, 0.0), direction=direction)
    (out,) = offset_path([circle], side, R, entry=False, exit=False)
    assert isinstance(out, Arc) and out.direction == direction
    assert out.center == (0.0, 0.0)
    assert out.radius == pytest.approx(radius, abs=TOL)
    assert out.start == out.end and out.sweep == 2 * math.pi
    assert close(out.start, (radius, 0.0))


@pytest.mark.parametrize("side, grow", [("right", 1.0), ("left", -1.0)])
def test_rectangle_with_tangent_arcs_needs_no_corner_elements(side, grow):
    path = offset_path(stadium(), side, R, entry=False, exit=False, closed=True)
    assert [type(s).__name__ for s in path] == ["Line", "Arc", "Line", "Arc"]
    assert_connected(path)
    assert close(path[-1].end, path[0].start)
    assert close(path[0].start, (0, -grow * R)) and close(path[0].end, (2, -grow * R))
    for arc in path[1::2]:
        assert arc.radius == pytest.approx(1 + grow * R, abs=TOL)


def test_line_into_tangent_arc_open_chain_has_no_corner_element():
    chain = [
        Line((0.0, 0.0), (1.0, 0.0), F),
        Arc((1.0, 0.0), (2.0, 1.0), F, center=(1.0, 1.0), direction="ccw"),
        Line((2.0, 1.0), (2.0, 3.0), F),
    ]
    path = offset_path(chain, "right", R, entry=False, exit=False)
    assert [type(s).__name__ for s in path] == ["Line", "Arc", "Line"]
    assert_connected(path)
    assert close(path[1].start, (1, -R)) and close(path[1].end, (2 + R, 1))


# --- intersections at inside corners -----------------------------------------------------
def test_line_arc_inside_corner_trimmed_at_their_intersection():
    chain = [
        Line((0.0, 0.0), (1.0, 0.0), F),
        Arc((1.0, 0.0), (0.0, 1.0), F, center=(0.0, 0.0), direction="ccw"),
    ]
    path = offset_path(chain, "left", R, entry=False, exit=False)
    assert len(path) == 2
    x = math.sqrt((1 - R) ** 2 - R**2)
    assert close(path[0].end, (x, R)) and close(path[1].start, (x, R))
    assert path[1].radius == pytest.approx(1 - R, abs=TOL)
    assert close(path[1].end, (0, 1 - R))


def test_arc_arc_inside_corner_trimmed_at_their_intersection():
    chain = [
        Arc((0.0, -1.0), (1.0, 0.0), F, center=(0.0, 0.0), direction="ccw"),
        Arc((1.0, 0.0), (2.0, 1.0), F, center=(1.0, 1.0), direction="ccw"),
    ]
    path = offset_path(chain, "right", R, entry=False, exit=False)
    assert len(path) == 2
    x = (1 + math.sqrt(2 * (1 + R) ** 2 - 1)) / 2
    assert close(path[0].end, (x, 1 - x)) and close(path[1].start, (x, 1 - x))
    # the other side is an outside corner: an arc of the tool radius about (1, 0)
    other = offset_path(chain, "left", R, entry=False, exit=False)
    assert [type(s).__name__ for s in other] == ["Arc"] * 3
    assert close(other[1].center, (1, 0)) and other[1].radius == pytest.approx(R)


# --- refusals --------------------------------------------------------------------------------
def test_inside_arc_smaller_than_the_tool_is_refused_with_its_index():
    chain = [
        Line((0.0, 0.0), (1.0, 0.0), F),
        Line((1.0, 0.0), (2.0, 0.0), F),
        Arc((2.0, 0.0), (2.0, 0.1), F, center=(2.0, 0.05), direction="ccw"),
    ]
    with pytest.raises(CompensationError) as info:
        offset_path(chain, "left", R, entry=False, exit=False)
    assert info.value.index == 2
    assert isinstance(info.value, InputError)
    assert "does not fit in the inside arc" in str(info.value)
    # outside the same arc the tool fits
    assert len(offset_path(chain, "right", R, entry=False, exit=False)) == 3


def narrow_slot(width):
    return [
        Line((0.0, 0.0), (1.0, 0.0), F),
        Line((1.0, 0.0), (1.0, width), F),
        Line((1.0, width), (0.0, width), F),
    ]


def test_gouge_in_a_slot_narrower_than_the_tool_is_refused():
    with pytest.raises(CompensationError) as info:
        offset_path(narrow_slot(0.15), "left", R, entry=False, exit=False)
    # refused at the move into the corner the tool cannot reach (the slot's far side)
    assert info.value.index == 2 and "gouge" in info.value.reason
    with pytest.raises(CompensationError):  # exactly the tool's diameter: nothing left
        offset_path(narrow_slot(2 * R), "left", R, entry=False, exit=False)
    wide = offset_path(narrow_slot(0.3), "left", R, entry=False, exit=False)
    assert close(wide[1].start, (1 - R, R)) and close(wide[1].end, (1 - R, 0.3 - R))


# --- every point at the tool radius ------------------------------------------------------------
PATHS = {
    "square": square(),
    "stadium": stadium(),
    "mixed": [
        Line((0.0, 0.0), (2.0, 0.0), F),
        Arc((2.0, 0.0), (3.0, 1.0), F, center=(2.0, 1.0), direction="ccw"),
        Line((3.0, 1.0), (3.0, 2.0), F),
        Arc((3.0, 2.0), (2.0, 3.0), F, center=(3.0, 3.0), direction="cw"),
        Line((2.0, 3.0), (0.0, 3.0), F),
        Arc((0.0, 3.0), (0.0, 0.0), F, center=(0.0, 1.5), direction="ccw"),
    ],
}


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("name", sorted(PATHS))
def test_offset_path_is_at_the_tool_radius_from_the_programmed_path(name, side):
    programmed = PATHS[name]
    path = offset_path(programmed, side, R, entry=False, exit=False, closed=True)
    assert_connected(path)
    for seg in path:
        for p in samples(seg):
            assert distance_to_path(programmed, p) == pytest.approx(R, abs=1e-9)


def test_g41_and_g42_are_mirror_images():
    programmed = [Line((-1.0, -0.5), (0.0, 0.0), F)] + PATHS["mixed"] + [Line((0, 0), (-1, 0.5), F)]
    left = offset_path(programmed, "left", R)
    right = offset_path(mirror(programmed), "right", R)
    assert len(left) == len(right)
    for a, b in zip(mirror(left), right):
        assert type(a) is type(b)
        assert close(a.start, b.start, 1e-12) and close(a.end, b.end, 1e-12)
        if isinstance(a, Arc):
            assert close(a.center, b.center, 1e-12) and a.direction == b.direction


# --- entry and exit moves ---------------------------------------------------------------------
def test_entry_and_exit_moves_end_where_they_should():
    start, corner, exit_end = (-1.0, -1.0), (0.0, 0.0), (-1.0, 1.0)
    programmed = [
        Line(start, corner, F),  # G41 entry move
        Line(corner, (1.0, 0.0), F),
        Line((1.0, 0.0), (1.0, 1.0), F),
        Line((1.0, 1.0), (0.0, 1.0), F),
        Line((0.0, 1.0), exit_end, F),  # the move after G40
    ]
    path = offset_path(programmed, "right", R)
    assert_connected(path)
    # the entry starts where the tool is, uncompensated, and ends on the next element's
    # offset line (an inside corner under G42 here: trimmed there)
    entry = path[0]
    assert entry.start == start
    assert entry.end[1] == pytest.approx(-R, abs=TOL)
    assert close(path[1].end, (1, -R))
    # the exit goes from the last offset point to the programmed end
    assert path[-1].end == exit_end
    assert close(path[-1].start, (0, 1 + R))

    # under G41 the entry corner is outside: entry to the offset of the entry line's end,
    # then an arc of the tool radius about the corner to the next element's offset start
    left = offset_path(programmed, "left", R)
    n = (-1 / math.sqrt(2), 1 / math.sqrt(2))
    assert left[0].start == start
    assert close(left[0].end, (R * n[0], R * n[1]))
    assert isinstance(left[1], Arc) and close(left[1].center, corner)
    assert close(left[1].end, (0, R))
    assert left[-1].end == exit_end


def test_entry_move_not_longer_than_the_tool_radius_is_refused():
    programmed = [Line((-0.05, 0.0), (0.0, 0.0), F), Line((0.0, 0.0), (1.0, 0.0), F)]
    with pytest.raises(CompensationError) as info:
        offset_path(programmed, "left", R, exit=False)
    assert info.value.index == 0 and "entry move" in info.value.reason


@pytest.mark.parametrize("side, grow", [("right", 1.0), ("left", -1.0)])
def test_entry_arc_ends_at_the_offset_end_on_a_circle_through_the_start(side, grow):
    """LinuxCNC's arc entry: from the uncompensated start to the programmed end moved by r
    along the radius, on a circle through both whose centre is on that radius."""
    start = (1.0, 0.0)
    programmed = [
        Arc(start, (0.0, 1.0), F, center=(0.0, 0.0), direction="ccw"),
        Line((0.0, 1.0), (-1.0, 1.0), F),
    ]
    entry = offset_path(programmed, side, R, exit=False)[0]
    assert isinstance(entry, Arc) and entry.direction == "ccw"
    assert entry.start == start
    assert close(entry.end, (0.0, 1 + grow * R))
    c = (1 + (1 + grow * R) ** 2) / (2 * (1 + grow * R))
    assert close(entry.center, (0.0, 1 + grow * R - c))
    assert math.dist(entry.center, entry.start) == pytest.approx(entry.radius, abs=TOL)
    assert entry.tangent(True) == pytest.approx((-1.0, 0.0), abs=1e-12)


def test_entry_arc_ending_within_the_tool_radius_is_refused():
    programmed = [
        Arc((1.0, 0.0), (0.99, 0.05), F, center=(0.0, 0.0), direction="ccw"),
        Line((0.99, 0.05), (0.0, 1.0), F),
    ]
    with pytest.raises(CompensationError) as info:
        offset_path(programmed, "left", R, exit=False)
    assert info.value.index == 0 and "entry move" in info.value.reason


def test_zero_radius_gives_the_programmed_path():
    programmed = [Line((-1.0, 0.0), (0.0, 0.0), F), *square(), Line((0, 0), (-1, 0), F)]
    path = offset_path(programmed, "left", 0.0)
    assert len(path) == len(programmed)
    for a, b in zip(path, programmed):
        assert close(a.start, b.start) and close(a.end, b.end)


def test_segment_attributes_are_kept_and_corner_arcs_take_the_next_feed():
    chain = [Line((0.0, 0.0), (1.0, 0.0), 2.0, dwell=0.5), Line((1.0, 0.0), (1.0, 1.0), 3.0)]
    path = offset_path(chain, "right", R, entry=False, exit=False)
    assert path[0].speed == 2.0 and path[0].dwell == 0.5
    assert isinstance(path[1], Arc) and path[1].speed == 3.0 and path[1].dwell == 0.0
    assert path[2].speed == 3.0


def test_no_corner_arc_before_a_rapid():
    chain = [Line((0.0, 0.0), (1.0, 0.0), F), Line((1.0, 0.0), (1.0, 1.0), 5.0, rapid=True)]
    path = offset_path(chain, "right", R, entry=False, exit=False)
    assert len(path) == 2 and path[1].rapid
    assert close(path[1].start, (1, -R)) and close(path[1].end, (1 + R, 1))


def test_a_closed_contour_must_close():
    with pytest.raises(CompensationError) as info:
        offset_path(square()[:3], "left", R, entry=False, exit=False, closed=True)
    assert info.value.index == 2


def test_the_module_example_runs():
    import doctest

    from hydroservo.motion import cutter_compensation

    assert doctest.testmod(cutter_compensation).failed == 0


def test_a_broken_chain_is_refused():
    chain = [Line((0.0, 0.0), (1.0, 0.0), F), Line((1.0, 0.5), (1.0, 1.0), F)]
    with pytest.raises(CompensationError) as info:
        offset_path(chain, "left", R, entry=False, exit=False)
    assert info.value.index == 1


@pytest.mark.parametrize("side, sign", [("left", 1.0), ("right", -1.0)])
def test_path_error_of_the_offset_path_is_the_tool_radius_on_its_side(side, sign):
    """The project's own path error (positive: tool left of the path) agrees."""
    programmed = [
        Line((0.0, 0.0), (1.0, 0.0), F),
        Line((1.0, 0.0), (1.0, 1.0), F),
        Arc((1.0, 1.0), (0.0, 1.0), F, center=(0.5, 1.0), direction="ccw"),
        Line((0.0, 1.0), (0.0, 0.5), F),
    ]
    geometry = Contour(programmed).geometry
    points = [
        p
        for seg in offset_path(programmed, side, R, entry=False, exit=False)
        for p in samples(seg, 7)
    ]
    for x, y in points[1:-1]:  # the path's own two ends are abeam of its ends, not on it
        assert nearest_point(x, y, geometry)[0] == pytest.approx(sign * R, abs=1e-9)


# --- property: convex polygons ------------------------------------------------------------------
@st.composite
def convex_polygons(draw):
    n = draw(st.integers(3, 9))
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    total = sum(gaps)
    angles = np.cumsum([0.0] + [2 * math.pi * g / total for g in gaps[:-1]])
    size = draw(st.floats(0.5, 5.0))
    cx, cy = draw(st.floats(-3, 3)), draw(st.floats(-3, 3))
    pts = [(cx + size * math.cos(a), cy + size * math.sin(a)) for a in angles]
    return pts, draw(st.floats(0.001, 0.5)) * size


def _interior_half_angle(pts, k):
    a, b, c = pts[k - 1], pts[k], pts[(k + 1) % len(pts)]
    u = (a[0] - b[0], a[1] - b[1])
    v = (c[0] - b[0], c[1] - b[1])
    return 0.5 * math.acos(
        max(-1.0, min(1.0, (u[0] * v[0] + u[1] * v[1]) / (math.hypot(*u) * math.hypot(*v))))
    )


@settings(max_examples=60, deadline=None)
@given(convex_polygons())
@pytest.mark.slow
def test_convex_polygon_offset_vertices_are_at_the_tool_radius(polygon):
    pts, r = polygon
    n = len(pts)
    edges = [Line(pts[k], pts[(k + 1) % n], F) for k in range(n)]
    # outside (G42 on a counter-clockwise polygon): always possible, one arc per corner
    outside = offset_path(edges, "right", r, entry=False, exit=False, closed=True)
    assert len(outside) == 2 * n
    assert_connected(outside)
    turns = sum(s.sweep for s in outside if isinstance(s, Arc))
    assert turns == pytest.approx(2 * math.pi, rel=1e-9)
    for seg in outside:
        for p in (seg.start, seg.end):
            assert distance_to_path(edges, p) == pytest.approx(r, rel=1e-9, abs=1e-12)
    # inside (G41): trimmed; certain to fit when every edge keeps some length
    fits = all(
        r / math.tan(_interior_half_angle(pts, k))
        + r / math.tan(_interior_half_angle(pts, (k + 1) % n))
        < edges[k].length * (1 - 1e-6)
        for k in range(n)
    )
    try:
        inside = offset_path(edges, "left", r, entry=False, exit=False, closed=True)
    except CompensationError:
        assert not fits
        return
    assert len(inside) == n
    assert_connected(inside)
    for seg in inside:
        assert distance_to_path(edges, seg.start) == pytest.approx(r, rel=1e-9, abs=1e-12)
