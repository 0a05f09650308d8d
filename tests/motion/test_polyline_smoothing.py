"""Runs of short lines smoothed into one G2 curve (issue 25's blended path).

Distances from the program are measured here from first principles (a point to a finite
line), and curvatures against the analytic ones of the curves the polylines approximate.
"""

import math
import warnings
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from hydroservo.motion.blended_path import blend_path
from hydroservo.motion.contour import Contour
from hydroservo.motion.loaders import load_contour
from hydroservo.motion.planner import MotionLimits, plan
from hydroservo.motion.polyline_smoothing import _penalized, _rounding
from hydroservo.motion.segments import Line

ROOT = Path(__file__).parents[2]
TOL, JERK, FEED = 0.001, 500.0, 1.0  # in, in/s^3, in/s


def polyline(points, feed=FEED):
    return Contour([Line(tuple(a), tuple(b), feed) for a, b in pairwise(points)])


def build(contour, tol=TOL):
    n = len(contour.segments)
    speeds = np.array([seg.speed for seg in contour.segments])
    return blend_path(contour, np.full(n, tol), np.zeros(n - 1, bool), JERK, speeds)


def circle_points(n, radius=1.0, turns=1.0, centre=(0.0, 0.0), start=0.0):
    angle = start + 2 * math.pi * turns * np.arange(n + 1) / n
    return np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)], -1)


def line_distance(points, x, y):
    """Distance (in) of each point (x, y) from the polyline through ``points``: the nearest
    of its lines, from first principles (every line, in chunks)."""
    a, b = points[:-1], points[1:]
    d = b - a
    best = np.full(x.shape, np.inf)
    for lo in range(0, len(a), 256):
        ax, ay = a[lo : lo + 256, 0, None], a[lo : lo + 256, 1, None]
        dx, dy = d[lo : lo + 256, 0, None], d[lo : lo + 256, 1, None]
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        best = np.minimum(best, np.hypot(x - ax - t * dx, y - ay - t * dy).min(axis=0))
    return best


def g2_jumps(path):
    """The largest jump of position, unit tangent (no unit) and curvature (1/in) across the
    path's inner piece boundaries."""
    inner = path.starts[1:-1]
    left = np.array(path.evaluate(inner, side="left"))
    right = np.array(path.evaluate(inner))
    jump = np.abs(left[:5] - right[:5])
    return jump[:4].max(initial=0.0), jump[4].max(initial=0.0)


@pytest.mark.slow  # 0.9 s (1.8 loaded): the suite's time; the rounding tests stay fast
def test_dense_circle_follows_the_circles_curvature():
    points = circle_points(1000)  # 6.3 mil lines turning by 0.36 deg
    contour = polyline(points)
    path = build(contour)
    assert np.count_nonzero(path.kind == 2) == 1000 and np.all(path.kind == 2)  # one span a line
    assert path.half_lengths.max() == 0.0  # no per-join blend left
    s = np.linspace(0.0, path.length, 20001)
    x, y, _, _, k, dk = path.evaluate(s)
    assert np.abs(k - 1.0).max() <= 1e-4  # 1/in: R 1 in, not 0 -> 1.1 -> 0 at every line
    assert np.abs(dk).max() <= 0.1  # 1/in^2 (the per-join blends: ~400)
    assert line_distance(points, x, y).max() <= TOL
    # on the circle the lines are chords of (the low-pass filter takes 2 (2 pi / N)^4 of R)
    assert np.abs(np.hypot(x, y) - 1.0).max() <= 1e-8
    position, curvature = g2_jumps(path)
    assert position <= 1e-9 and curvature <= 1e-9
    # the vertices are passed at their positions, in order
    cx, cy, *_ = path.evaluate(path.corner_positions)
    np.testing.assert_allclose(np.stack([cx, cy], -1), points[1:-1], atol=1e-8)
    np.testing.assert_array_equal(path.segment_positions[1:], path.corner_positions)
    assert path.segment_positions[0] == 0.0 and np.all(np.diff(path.segment_positions) > 0)
    assert np.all(path.max_deviation(contour) <= TOL)


def test_rounded_coordinates_are_low_passed_within_the_tolerance():
    """The 1000-line circle as CAM writes it, to 4 decimals (rounding noise 5e-5 in): the
    curve through the vertices would swing its curvature from -8 to 11 1/in; through the
    low-passed vertices it stays within 0.35 of 1/R (but at the held vertices at the ends)
    and within the tolerance of the lines."""
    points = np.round(circle_points(1000), 4)
    contour = polyline(points)
    path = build(contour)
    assert np.all(path.kind == 2)
    s = np.linspace(0.0, path.length, 20001)
    x, y, _, _, k, dk = path.evaluate(s)
    middle = (s > path.starts[3]) & (s < path.starts[-4])  # held: two vertices at each end
    assert np.abs(k[middle] - 1.0).max() <= 0.35  # 1/in (through the vertices: 10)
    assert np.abs(k - 1.0).max() <= 0.7
    assert np.abs(dk).max() <= 400.0  # 1/in^2: v^3 dk/ds within 0.8 of 500 in/s^3 at 1 in/s
    assert line_distance(points, x, y).max() <= TOL
    position, curvature = g2_jumps(path)
    assert position <= 1e-9 and curvature <= 1e-9
    nearest = np.hypot(x[:, None] - points[None, 1:-1:50, 0], y[:, None] - points[None, 1:-1:50, 1])
    assert np.abs(s[nearest.argmin(axis=0)] - path.corner_positions[::50]).max() <= 1e-3


@pytest.mark.slow  # 1.4 s: the dense circle's test is the fast one
def test_sine_polyline_follows_the_sines_curvature():
    """y = A sin(x / L) in 2000 lines: the curvature changes sign at each inflection."""
    amp, scale = 0.5, 0.5  # in
    x0 = np.linspace(0.0, 4 * math.pi * scale, 2001)
    points = np.stack([x0, amp * np.sin(x0 / scale)], -1)
    path = build(polyline(points))
    assert np.all(path.kind == 2)
    s = np.linspace(0.0, path.length, 20001)
    x, y, _, _, k, _ = path.evaluate(s)
    d1, d2 = amp / scale * np.cos(x / scale), -amp / scale**2 * np.sin(x / scale)
    exact = d2 / (1 + d1**2) ** 1.5  # 1/in
    assert np.abs(k - exact).max() <= 0.01 * np.abs(exact).max()
    assert line_distance(points, x, y).max() <= TOL
    position, curvature = g2_jumps(path)
    assert position <= 1e-9 and curvature <= 1e-9


@pytest.mark.slow  # 1.4 s (2.9 loaded); the dense circle's test is the fast one
def test_ellipse_polyline_follows_the_ellipses_curvature():
    a, b = 3.0, 2.0  # in
    t = 2 * math.pi * np.arange(2001) / 2000
    points = np.stack([a * np.cos(t), b * np.sin(t)], -1)
    path = build(polyline(points))
    s = np.linspace(0.0, path.length, 20001)
    x, y, _, _, k, _ = path.evaluate(s)
    u = np.arctan2(y / b, x / a)
    exact = a * b / (a**2 * np.sin(u) ** 2 + b**2 * np.cos(u) ** 2) ** 1.5
    assert np.abs(k / exact - 1).max() <= 0.01
    assert line_distance(points, x, y).max() <= TOL


def test_lines_tangent_to_a_dense_arc_meet_it_g2():
    """A lead-in and a lead-out line tangent to a polyline half circle: the curve starts
    and ends with their frames (no blend), and follows the circle between."""
    arc = circle_points(200, turns=0.5, centre=(1.0, 1.0), start=-math.pi / 2)
    points = np.concatenate([[[0.0, 0.0]], arc, [[0.0, 2.0]]])
    contour = polyline(points)
    path = build(contour)
    assert path.kind.tolist() == [0] + [2] * 200 + [0]
    assert path.half_lengths.max() == 0.0
    position, curvature = g2_jumps(path)
    assert position <= 1e-9 and curvature <= 1e-9
    s = np.linspace(0.0, path.length, 20001)
    x, y, _, _, k, _ = path.evaluate(s)
    assert line_distance(points, x, y).max() <= TOL
    middle = (s > path.starts[11]) & (s < path.starts[-12])  # ten lines in from each end
    assert np.abs(k[middle] - 1.0).max() <= 0.01
    assert k.max() <= 1.5  # the transitions in the end spans overshoot by less than half


def test_a_sharp_join_breaks_the_run_into_two_and_a_corner_blend():
    first = circle_points(100, turns=0.25)  # ends at (0, 1) going -x
    turn = math.radians(30.0)  # then a second quarter circle, its tangent turned 30 deg more
    start = math.pi / 2 + turn
    second = circle_points(100, turns=0.25, start=start)
    second += first[-1] - second[0]
    points = np.concatenate([first, second[1:]])
    contour = polyline(points)
    path = build(contour)
    # 99 spans, the corner's two lines, their blend, 99 spans
    assert path.kind.tolist() == [2] * 99 + [0, 2, 0] + [2] * 99
    assert np.count_nonzero(path.half_lengths) == 1 and path.half_lengths[99] > 0
    position, curvature = g2_jumps(path)
    assert position <= 1e-9 and curvature <= 1e-9
    s = np.linspace(0.0, path.length, 20001)
    x, y, *_ = path.evaluate(s)
    assert line_distance(points, x, y).max() <= TOL
    assert np.all(path.max_deviation(contour) <= TOL)


def test_two_short_lines_keep_their_corner_blend():
    contour = polyline(circle_points(1000)[:3])
    path = build(contour)
    assert path.kind.tolist() == [0, 2, 0] and path.half_lengths[0] > 0


def test_a_curve_out_of_tolerance_falls_back_to_the_corner_blends():
    """Lines of 0.03 and 0.12 in turning by 9 deg: each corner blend is within the tolerance
    at 0.45 of the shorter line, but a curve through the vertices bows out of it over the
    long lines: the run keeps its per-join blends."""
    lengths = np.tile([0.03, 0.12], 10)
    angle = np.radians(9.0) * np.arange(lengths.size)
    steps = np.stack([lengths * np.cos(angle), lengths * np.sin(angle)], -1)
    points = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    contour = polyline(points)
    path = build(contour)
    assert np.all(path.half_lengths > 0)  # every join blended
    assert path.kind.tolist() == [0, 2] * (lengths.size - 1) + [0]
    assert np.all(path.max_deviation(contour) <= TOL)


@pytest.mark.parametrize("name", ["star.nc", "rounded-rectangle.nc", "circle.nc", "paper.nc"])
def test_the_examples_have_no_runs(name):
    """Their lines are long or meet at sharp corners: only per-join blends, as before."""
    contour = load_contour(ROOT / "examples" / name)
    path = build(contour)
    assert np.count_nonzero(path.kind == 2) == np.count_nonzero(path.half_lengths)


def test_a_low_pass_out_of_tolerance_falls_back_to_the_vertices():
    """At a tolerance of 3e-5 in the low-passed curve of the rounded circle leaves its lines
    (the rounding is 5e-5): the curve goes through the program's vertices instead."""
    points = np.round(circle_points(1000), 4)
    contour = polyline(points)
    tight = build(contour, tol=3e-5)
    assert np.all(tight.kind == 2)
    cx, cy, *_ = tight.evaluate(tight.corner_positions)
    np.testing.assert_allclose(np.stack([cx, cy], -1), points[1:-1], atol=1e-12)
    assert np.all(tight.max_deviation(contour) <= 3e-5)
    loose = build(contour)  # low-passed: its vertices moved by up to the rounding
    lx, ly, *_ = loose.evaluate(loose.corner_positions)
    assert np.abs(np.stack([lx, ly], -1) - points[1:-1]).max() > 1e-5


CAM_LIMITS = MotionLimits(velocity=(2.0, 2.0), acceleration=(20.0, 20.0), jerk=(500.0, 500.0),
                          tolerance=0.001)  # in/s, in/s^2, in/s^3, in  # fmt: skip


def cam_circle(path, step_deg, decimals, radius=0.5, mm=False):
    """A circle of R ``radius`` in at F120 (in/min) as CAM writes it: G1 lines between
    points ``step_deg`` apart, coordinates to ``decimals`` decimals (of mm if ``mm``); or,
    ``step_deg`` None, the exact G3 circle."""
    unit = 25.4 if mm else 1.0  # program units per in
    radius *= unit
    lines = ["G21 G17 G90" if mm else "G20 G17 G90", f"G0 X{radius} Y0", f"F{120 * unit:g}"]
    if step_deg is None:
        lines.append(f"G3 X{radius} Y0 I{-radius} J0")
    else:
        angle = np.radians(np.arange(1, round(360 / step_deg) + 1) * step_deg)
        lines += [f"G1 X{x:.{decimals}f} Y{y:.{decimals}f}"
                  for x, y in zip(radius * np.cos(angle), radius * np.sin(angle))]  # fmt: skip
    path.write_text("\n".join([*lines, "M2", ""]))
    return load_contour(path)


def plan_time(contour):
    """The plan's cycle time, s (its warnings, of the lines' binding limits, not asked)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return plan(contour, CAM_LIMITS).cycle_time


@pytest.mark.parametrize(
    ("step_deg", "decimals", "mm"),
    [
        pytest.param(1.0, 4, False, marks=pytest.mark.slow),  # 1-3 s each: the suite's time
        pytest.param(0.5, 4, False, marks=pytest.mark.slow),
        pytest.param(0.25, 4, False, marks=pytest.mark.slow),
        pytest.param(0.5, 3, True, marks=pytest.mark.slow),
        pytest.param(0.5, 9, False, marks=pytest.mark.slow),
        (2.0, 9, False),
    ],
)
def test_a_rounded_cam_circle_plans_as_fast_as_the_circle(tmp_path, step_deg, decimals, mm):
    """Rounded to 4 decimals (5e-5 in, up to 40x the chords' sagitta at 0.25 deg) the
    polyline circle's smoothing fits its vertices with a weight from that ratio: it plans
    within 1.05x of the G2 circle's time (the 32-pass filter alone: 1.56x at 1 deg, 2.55x at
    0.5 deg, 4.0x at 0.25 deg), and to 3 decimals of mm (4e-5 in); exact (9-decimal)
    coordinates as before, within 1.005x."""
    exact = plan_time(cam_circle(tmp_path / "g2.nc", None, 0))
    ratio = plan_time(cam_circle(tmp_path / "pc.nc", step_deg, decimals, mm=mm)) / exact
    assert ratio <= (1.005 if decimals == 9 else 1.05)


@pytest.mark.slow  # 1.8 s (3.8 loaded); the plan's time of the same circle is the fast one
def test_a_rounded_cam_circles_curvature_follows_the_circle(tmp_path):
    """The 0.5 deg circle of R 0.5 in to 4 decimals: its curvature within 0.15 of 1/R = 2
    1/in everywhere (the filter alone: 1.28 .. 3.83), its rate |dkappa/ds| within 40 1/in^2
    (1572), the curve within the tolerance of the lines."""
    contour = cam_circle(tmp_path / "pc.nc", 0.5, 4)
    lines = [seg for seg in contour.segments if isinstance(seg, Line) and seg.speed > 0]
    cut = Contour(lines)
    path = build(cut)
    assert np.all(path.kind == 2)
    s = np.linspace(0.0, path.length, 40001)
    x, y, _, _, k, dk = path.evaluate(s)
    assert np.abs(k - 2.0).max() <= 0.15
    assert np.abs(dk).max() <= 40.0
    points = np.array([lines[0].start, *(seg.end for seg in lines)])
    assert line_distance(points, x, y).max() <= TOL


def test_the_rounding_is_the_finest_decimal_step_of_the_vertices():
    """4-decimal coordinates: q 1e-4 in; one vertex off every decimal grid: q 0 (no fit)."""
    points = np.round(circle_points(360, radius=0.5), 4)
    assert _rounding(points).min() == 1e-4  # X0.5000 Y0.0000: 1 in
    exact = _rounding(circle_points(360, radius=0.5))
    assert exact.min() == 0.0 and np.mean(exact == 0.0) > 0.95  # (0, 0.5) on the grids


def test_the_smoothness_fit_keeps_cubics_and_the_held_vertices():
    """Vertices on a cubic (uniform parameter) stay on it under any weight; held ones stay."""
    t = np.linspace(-1.0, 2.0, 200)
    points = np.stack([t + 0.3 * t**3, 1.0 - t**2 + 0.1 * t**3], -1)
    movable = np.zeros(200, dtype=bool)
    movable[2:-2] = True
    fitted = _penalized(points, movable, np.full(196, 1e6))
    np.testing.assert_allclose(fitted, points, atol=1e-8)
    noisy = points + np.random.default_rng(3).normal(0.0, 1e-3, points.shape)
    smooth = _penalized(noisy, movable, np.full(196, 1e4))  # a low-pass at ~0.3 rad/vertex
    np.testing.assert_array_equal(smooth[~movable], noisy[~movable])
    rms = [np.sqrt(np.mean((p - points)[20:-20] ** 2)) for p in (smooth, noisy)]
    assert rms[0] < 0.5 * rms[1]  # the noise low-passed (away from the held ends)
