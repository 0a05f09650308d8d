"""The planner's G2 blended path (issue 25): continuity, tolerance, exact arc length.

Distances from the program are measured here from first principles (a point to a finite
line, to an arc), not with the module's own code.
"""

import math
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from hydroservo.motion.blended_path import BlendedPath, blend_path
from hydroservo.motion.contour import Contour
from hydroservo.motion.loaders import load_contour
from hydroservo.motion.segments import Arc, Line

ROOT = Path(__file__).parents[2]
EXAMPLES = ROOT / "examples"
TOL, JERK = 0.001, 500.0  # in, in/s^3
PROGRAMS = {
    "star": EXAMPLES / "star.nc",
    "rounded-rectangle": EXAMPLES / "rounded-rectangle.nc",
    "lines-and-arcs": ROOT / "benchmarks" / "programs" / "lines-and-arcs.nc",
    "circle": EXAMPLES / "circle.nc",
}
# 8th-order central first derivative.
D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])


def stops_of(contour):
    segs = contour.segments
    return np.array(
        [a.rapid or b.rapid or a.exact_stop or a.dwell > 0 for a, b in pairwise(segs)],
        dtype=bool,
    )


def build(contour, tol=TOL, stops=None):
    n = len(contour.segments)
    stops = stops_of(contour) if stops is None else stops
    speeds = np.array([seg.speed for seg in contour.segments])
    return blend_path(contour, np.full(n, tol), stops, JERK, speeds)


def load(name):
    return load_contour(PROGRAMS[name])


def distance(seg, x, y):
    """Distance (in) of points from a Line or an Arc, from first principles."""
    (ax, ay), (bx, by) = seg.start, seg.end
    if isinstance(seg, Line):
        dx, dy = bx - ax, by - ay
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        return np.hypot(x - ax - t * dx, y - ay - t * dy)
    cx, cy = seg.center
    r = math.hypot(ax - cx, ay - cy)
    start = math.atan2(ay - cy, ax - cx)
    sign = 1.0 if seg.direction == "ccw" else -1.0
    swept = np.mod(sign * (np.arctan2(y - cy, x - cx) - start), 2 * math.pi)
    total = np.mod(sign * (math.atan2(by - cy, bx - cx) - start), 2 * math.pi) or 2 * math.pi
    ends = np.minimum(np.hypot(x - ax, y - ay), np.hypot(x - bx, y - by))
    return np.where(swept <= total, np.abs(np.hypot(x - cx, y - cy) - r), ends)


def blends(path):
    """(index, start, end, segment) of each blend piece."""
    for i in np.flatnonzero(path.kind == 2):
        yield i, path.starts[i], path.starts[i + 1], int(path.segment[i])


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_g2_at_every_piece_boundary(name):
    contour = load(name)
    path = build(contour)
    sharp = path.corner_positions[stops_of(contour) | np.isin(
        np.arange(len(contour.segments) - 1), path.forced_stops)]  # fmt: skip
    inner = path.starts[1:-1]
    inner = inner[~np.isin(inner, sharp)]
    left = np.array(path.evaluate(inner, side="left"))
    right = np.array(path.evaluate(inner))
    assert np.abs(left[:4] - right[:4]).max(initial=0.0) <= 1e-9  # position (in), unit tangent
    assert np.abs(left[4] - right[4]).max(initial=0.0) <= 1e-9  # curvature, 1/in


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_blends_within_tolerance_and_use_it(name):
    contour = load(name)
    path = build(contour)
    segs = contour.segments
    for _, s0, s1, k in blends(path):
        x, y, *_ = path.evaluate(np.linspace(s0, s1, 4001))
        d = np.minimum(distance(segs[k], x, y), distance(segs[k + 1], x, y))
        assert d.max() <= TOL * (1 + 1e-9)
        a, b = segs[k].tangent(True), segs[k + 1].tangent(False)
        room = 0.45 * min(segs[k].length, segs[k + 1].length)
        if math.dist(a, b) > 1e-9 and 0.5 * (s1 - s0) < 0.9 * room:  # a corner, not capped
            assert d.max() >= 0.9 * TOL
    dev = path.max_deviation(contour)
    assert dev.size == np.count_nonzero(path.kind == 2)
    assert np.all(dev <= TOL)


def test_star_blends_every_corner_close_to_its_tolerance():
    contour = load("star")
    path = build(contour)
    assert np.count_nonzero(path.kind == 2) == len(contour.segments) - 1
    assert path.forced_stops.size == 0
    assert np.all(path.max_deviation(contour, 400) >= 0.98 * TOL)


@pytest.mark.parametrize("name", ["star", "lines-and-arcs", "rounded-rectangle"])
def test_curvature_and_its_rate_match_finite_differences(name):
    path = build(load(name))
    for _, s0, s1, _ in blends(path):
        h = (s1 - s0) / 400
        s = np.linspace(s0 + 5 * h, s1 - 5 * h, 101)
        grid = s[:, None] + h * np.arange(-4, 5)
        x, y, *_ = path.evaluate(grid.ravel())
        x, y = x.reshape(grid.shape), y.reshape(grid.shape)
        _, _, tx, ty, k, dk = path.evaluate(s)
        # second derivative of position by the 3-point stencil, curvature = t x x''
        xpp = (x[:, 5] - 2 * x[:, 4] + x[:, 3]) / h**2
        ypp = (y[:, 5] - 2 * y[:, 4] + y[:, 3]) / h**2
        scale = np.abs(k).max()
        assert np.abs(tx * ypp - ty * xpp - k).max() <= 1e-4 * scale
        _, _, _, _, kg, _ = path.evaluate(grid.ravel())
        dk_fd = kg.reshape(grid.shape) @ D1 / h
        assert np.abs(dk_fd - dk).max() <= 1e-5 * np.abs(dk).max()


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_arc_length_map_has_unit_speed(name):
    path = build(load(name))
    for _, s0, s1, _ in blends(path):
        h = (s1 - s0) / 128
        s = np.linspace(s0, s1, 201)
        grid = (s[:, None] + h * np.arange(-4, 5)).ravel()
        x, y, *_ = path.evaluate(grid)
        dx = x.reshape(-1, 9) @ D1 / h
        dy = y.reshape(-1, 9) @ D1 / h
        inside = (s - 4 * h > s0) & (s + 4 * h < s1)  # the stencil within the blend
        assert np.abs(np.hypot(dx, dy) - 1)[inside].max() <= 1e-10
        _, _, tx, ty, *_ = path.evaluate(s)
        assert np.abs(np.hypot(dx - tx, dy - ty))[inside].max() <= 1e-10


@pytest.mark.parametrize(("name", "speed"), [("star", 0.4), ("lines-and-arcs", 2.0)])
def test_jerk_of_a_1ms_table_matches_the_analytic_one(name, speed):
    """The planner's check: third divided differences of x(s(t)) sampled every 1 ms (here at
    constant speed, in/s) against the exact jerk v^3 (dkappa N - kappa^2 T). A divided
    difference is the quadratic B-spline average of the derivative, so the two agree but
    for the path's own evaluation error amplified by 1 / h^3 = 1e9."""
    path = build(load(name))
    h = 1e-3
    t = np.arange(0.0, path.length / speed, h)
    x, y, *_ = path.evaluate(speed * t)
    piece = np.searchsorted(path.starts, speed * t, side="right")
    inside = (piece[:-3] == piece[3:]) & (
        path.kind[np.minimum(piece[:-3], len(path.kind)) - 1] == 2
    )
    gx, gw = np.polynomial.legendre.leggauss(10)
    average = np.zeros((2, inside.sum()))
    for a in range(3):  # the three quadratic pieces of the B-spline on [0, 3 h]
        for xi, wi in zip(a + 0.5 * (gx + 1), 0.5 * gw):
            spline = (xi**2, -2 * xi**2 + 6 * xi - 3, (3 - xi) ** 2)[a] / 2
            _, _, tx, ty, k, dk = path.evaluate(speed * (t[:-3][inside] + h * xi))
            jerk = speed**3 * np.stack([-dk * ty - k**2 * tx, dk * tx - k**2 * ty])
            average += wi * spline * jerk
    third = np.stack([np.diff(x, 3), np.diff(y, 3)])[:, inside] / h**3
    assert inside.sum() > 20
    assert np.abs(third - average).max() <= 1e-3 * 0.005 * JERK  # in/s^3


def test_full_circle_is_one_exact_arc():
    circle = Contour([Arc((1.0, 0.0), (1.0, 0.0), 1.0, (0.0, 0.0), "ccw")])
    path = build(circle)
    assert path.kind.tolist() == [1]
    assert path.length == pytest.approx(2 * math.pi, rel=1e-15)
    s = np.linspace(0, path.length, 7)
    x, y, tx, ty, k, dk = path.evaluate(s)
    np.testing.assert_allclose(x, np.cos(s), atol=1e-15)
    np.testing.assert_allclose(ty, np.cos(s), atol=1e-15)
    np.testing.assert_allclose(y, np.sin(s), atol=1e-15)
    np.testing.assert_allclose(tx, -np.sin(s), atol=1e-15)
    assert np.all(k == 1.0) and np.all(dk == 0.0)


def test_line_into_a_full_circle_gets_a_curvature_transition():
    contour = Contour(
        [Line((0.0, -1.0), (1.0, -1.0), 2.0), Arc((1.0, -1.0), (1.0, -1.0), 2.0, (1.0, 0.0), "ccw")]
    )
    path = build(contour)
    assert path.kind.tolist() == [0, 2, 1]
    ell = 0.5 * (path.starts[2] - path.starts[1])
    assert ell == pytest.approx(2.0 * 1.0 * 2.0**3 / JERK, rel=1e-3)  # 2 dk v^3 / j
    _, _, _, _, k, dk = path.evaluate(np.linspace(path.starts[1], path.starts[2], 201))
    assert k[0] == pytest.approx(0, abs=1e-9) and k[-1] == pytest.approx(1, abs=1e-9)
    assert k.max() <= 1.0 + 1e-9  # no overshoot of the arc's curvature
    # the curvature-rate term v^3 dkappa/ds: 0.75 of the jerk budget at its peak
    assert np.abs(dk).max() * 2.0**3 == pytest.approx(0.75 * JERK, rel=0.01)


def test_stops_are_kept_sharp():
    contour = load("star")
    n = len(contour.segments)
    path = build(contour, stops=np.ones(n - 1, bool))
    assert np.all(path.kind == 0) and path.forced_stops.size == 0
    lengths = np.array([seg.length for seg in contour.segments])
    np.testing.assert_allclose(path.starts, np.concatenate([[0], np.cumsum(lengths)]), atol=1e-15)
    np.testing.assert_allclose(path.corner_positions, path.starts[1:-1], atol=0)
    x, y, *_ = path.evaluate(path.corner_positions)
    np.testing.assert_allclose(np.stack([x, y], -1), [s.end for s in contour.segments[:-1]],
                               atol=1e-15)  # fmt: skip


def test_positions_of_joins_and_segments():
    contour = load("lines-and-arcs")
    path = build(contour)
    corners = np.array([seg.end for seg in contour.segments[:-1]])
    s = np.linspace(0.0, path.length, 200001)
    x, y, *_ = path.evaluate(s)
    for k, (cx, cy) in enumerate(corners):  # the path passes the corner at its position
        nearest = s[np.argmin(np.hypot(x - cx, y - cy))]
        ell = path.half_lengths[k]
        assert ell > 0 and abs(nearest - path.corner_positions[k]) <= 0.05 * ell
    assert path.segment_positions[0] == 0.0
    np.testing.assert_array_equal(path.segment_positions[1:], path.corner_positions)
    assert np.all(np.diff(path.segment_positions) > 0)


def test_line_blend_is_shorter_than_the_corner_it_cuts():
    corner = Contour([Line((0.0, 0.0), (1.0, 0.0), 2.0), Line((1.0, 0.0), (1.0, 1.0), 2.0)])
    path = build(corner)
    assert path.kind.tolist() == [0, 2, 0]
    blend = path.starts[2] - path.starts[1]
    ell = 1.0 - path.starts[1]  # where it leaves the first line
    assert np.sqrt(2) * ell < blend < 2 * ell
    assert 2.0 - 2 * ell < path.length < 2.0


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_path_length_close_to_the_programs(name):
    contour = load(name)
    path = build(contour)
    program = sum(seg.length for seg in contour.segments)
    cut = 2 * path.half_lengths.sum()  # the program's length the blends replace
    # a transition may be a little longer than the line and arc it replaces
    assert program - cut - 1e-12 <= path.length <= program + 1e-5
    assert program - path.length <= 0.03 * program


def test_collinear_lines_are_consecutive_pieces():
    contour = Contour([Line((0.0, 0.0), (1.0, 0.0), 2.0), Line((1.0, 0.0), (3.0, 0.0), 2.0)])
    path = build(contour)
    assert path.kind.tolist() == [0, 0] and path.length == pytest.approx(3.0, rel=1e-15)


def test_a_reversal_is_a_forced_stop():
    contour = Contour([Line((0.0, 0.0), (1.0, 0.0), 2.0), Line((1.0, 0.0), (0.5, 0.0), 2.0)])
    path = build(contour)
    assert path.forced_stops.tolist() == [0]
    assert path.kind.tolist() == [0, 0] and path.length == pytest.approx(1.5)


def test_zero_tolerance_keeps_the_corner_as_a_forced_stop():
    path = build(load("star"), tol=0.0)
    assert path.forced_stops.size == 9 and np.all(path.kind == 0)


@pytest.mark.parametrize("turn_deg", [1e-6, 30.0, 90.0, 144.0, 175.0, 179.9])
def test_any_corner_is_blended_within_tolerance(turn_deg):
    t = math.radians(turn_deg)
    a = Line((-1.0, 0.0), (0.0, 0.0), 2.0)
    b = Line((0.0, 0.0), (math.cos(t), math.sin(t)), 2.0)
    path = build(Contour([a, b]))
    assert path.kind.tolist() == [0, 2, 0]
    _, s0, s1, _ = next(blends(path))
    x, y, tx, ty, k, _ = path.evaluate(np.linspace(s0, s1, 4001))
    assert np.minimum(distance(a, x, y), distance(b, x, y)).max() <= TOL * (1 + 1e-9)
    assert np.all(np.isfinite(k)) and np.abs(np.hypot(tx, ty) - 1).max() <= 1e-12


def test_tiny_segment_does_not_crash():
    contour = Contour(
        [
            Line((0.0, 0.0), (1.0, 0.0), 2.0),
            Line((1.0, 0.0), (1.0, 1e-12), 2.0),
            Line((1.0, 1e-12), (2.0, 1.0), 2.0),
        ]
    )
    path = build(contour)
    assert isinstance(path, BlendedPath)
    assert set(path.forced_stops.tolist()) == {0, 1}  # no blend fits a 1e-12 in segment
    assert path.length == pytest.approx(sum(s.length for s in contour.segments), rel=1e-12)


def test_arc_to_arc_of_the_other_direction_is_g2():
    contour = Contour(
        [
            Arc((0.0, 0.0), (1.0, 1.0), 2.0, (0.0, 1.0), "ccw"),
            Arc((1.0, 1.0), (2.0, 2.0), 2.0, (2.0, 1.0), "cw"),
        ]
    )
    path = build(contour)
    assert path.kind.tolist() == [1, 2, 1]
    left = np.array(path.evaluate(path.starts[1:-1], side="left"))
    right = np.array(path.evaluate(path.starts[1:-1]))
    assert np.abs(left[:5] - right[:5]).max() <= 1e-9
    assert path.max_deviation(contour)[0] <= TOL


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"tolerances": np.full(3, TOL)}, "tolerances"),
        ({"stops": np.zeros(2, bool)}, "stops"),
        ({"speeds": np.zeros(2)}, "speeds"),
        ({"jerk": 0.0}, "jerk"),
    ],
)
def test_bad_input_is_one_line_naming_it(change, message):
    contour = Contour([Line((0.0, 0.0), (1.0, 0.0), 2.0), Line((1.0, 0.0), (1.0, 1.0), 2.0)])
    args = {"tolerances": np.full(2, TOL), "stops": np.zeros(1, bool), "jerk": JERK}
    args["speeds"] = np.full(2, 2.0)
    with pytest.raises(ValueError, match=message) as error:
        blend_path(contour, **(args | change))
    assert "\n" not in str(error.value)
