"""The trajectory planner (issue 11): the written table keeps the per-axis limits and the
path tolerance, measured on the table itself."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from hydroservo.errors import InputError, Notice
from hydroservo.model.machine import Machine, load_machine
from hydroservo.motion.command import load_command
from hydroservo.motion.contour import Contour
from hydroservo.motion.loaders import load_contour
from hydroservo.motion.planner import MotionLimits, plan, planned_command
from hydroservo.motion.segments import Arc, Line
from hydroservo.scoring.path_error import nearest_point

EXAMPLES = Path(__file__).parents[2] / "examples"
PROGRAMS = sorted(EXAMPLES.glob("*.nc"))
V, A, J, TOL = 2.0, 20.0, 500.0, 0.001
LIMITS = MotionLimits(velocity=(V, V), acceleration=(A, A), jerk=(J, J), tolerance=TOL)


def differences(table):
    """Per-axis finite-difference velocity, acceleration and jerk of a uniform table."""
    h = np.diff(table.t)
    assert h.max() <= 1e-3 * (1 + 1e-9)
    assert np.ptp(h) < 1e-9  # uniform: the second and third differences are plain
    step = h.mean()
    out = []
    for values in (table.xc, table.yc):
        out.append([np.diff(values, k) / step**k for k in (1, 2, 3)])
    return out


def within_limits(table, v, a, j):
    for axis in differences(table):
        for d, limit in zip(axis, (v, a, j)):
            assert np.max(np.abs(d)) <= 1.005 * limit  # the 0.5 %


def path_distance(contour, table):
    geo = contour.geometry
    return np.array(
        [abs(nearest_point(x, y, geo)[0]) for x, y in zip(table.xc[::5], table.yc[::5])]
    )


@pytest.mark.parametrize("program", PROGRAMS, ids=lambda p: p.name)
def test_examples_within_limits_and_tolerance(program, tmp_path):
    contour = load_contour(program)
    result = plan(contour, LIMITS)
    out = tmp_path / "command.csv"
    result.to_command_table().write_csv(out)
    table = load_command(out)
    within_limits(table, V, A, J)
    assert path_distance(contour, table).max() <= TOL
    end = contour.segments[-1].end
    assert math.dist((table.xc[-1], table.yc[-1]), end) < 1e-9
    last = math.dist((table.xc[-2], table.yc[-2]), end) / (table.t[-1] - table.t[-2])
    assert last < 1e-5  # comes to rest there (in/s)
    # the table ends held on the grid: one step after the first at the end
    assert result.cycle_time <= table.t[-1] < result.cycle_time + 2e-3 + 1e-9
    assert result.max_deviation <= TOL


def test_exact_stop_reaches_zero_speed_at_each_corner():
    contour = load_contour(EXAMPLES / "star.nc")
    table = plan(contour, LIMITS, exact_stop=True).to_command_table()
    within_limits(table, V, A, J)
    speed = np.hypot(np.diff(table.xc), np.diff(table.yc)) / np.diff(table.t)
    for seg in contour.segments[:-1]:
        k = np.argmin(np.hypot(table.xc - seg.end[0], table.yc - seg.end[1]))
        assert math.dist((table.xc[k], table.yc[k]), seg.end) < 1e-9
        # at rest there: the step on moves off from rest, jerk-limited (j h^2 / 6 in/s)
        assert min(speed[k - 1], speed[k]) <= J * 1e-6 / 6 * 1.001
    assert path_distance(contour, table).max() < 1e-9  # stopping, it cuts no corner


def test_an_arc_is_slowed_to_the_centripetal_limit():
    radius, feed, accel = 0.5, 5.0, 20.0
    contour = Contour(
        [
            Line((-2.0, 0.0), (0.0, 0.0), feed),
            Arc((0.0, 0.0), (0.0, 2 * radius), feed, center=(0.0, radius), direction="ccw"),
            Line((0.0, 2 * radius), (-2.0, 2 * radius), feed),
        ]
    )
    limits = MotionLimits(velocity=(10, 10), acceleration=(accel, accel), jerk=(2e4, 2e4))
    table = plan(contour, limits, tolerance=0.01).to_command_table()
    within_limits(table, 10, accel, 2e4)
    speed = np.hypot(np.diff(table.xc), np.diff(table.yc)) / np.diff(table.t)
    on_arc = 0.5 * (table.xc[1:] + table.xc[:-1]) > 0.02
    assert speed[on_arc].max() <= math.sqrt(accel * radius) * 1.001
    assert speed[on_arc].max() == pytest.approx(math.sqrt(accel * radius), rel=0.01)
    assert speed.max() > 4.0  # the lines run faster


@pytest.mark.slow  # 2 s (2.8 loaded); test_polyline_smoothing plans dense lines fast
def test_look_ahead_keeps_the_feed_on_dense_segments():
    n, radius, feed = 1000, 1.0, 1.0
    points = [
        (radius * math.cos(2 * math.pi * k / n), radius * math.sin(2 * math.pi * k / n))
        for k in range(n + 1)
    ]
    contour = Contour([Line(points[k], points[k + 1], feed) for k in range(n)])
    table = plan(contour, LIMITS).to_command_table()
    within_limits(table, V, A, J)
    speed = np.hypot(np.diff(table.xc), np.diff(table.yc)) / np.diff(table.t)
    middle = speed[len(speed) // 4 : 3 * len(speed) // 4]
    assert middle.min() > 0.9 * feed  # no stop at the 1000 joins of 6 mil
    assert path_distance(contour, table).max() <= TOL


def test_feed_clamped_to_the_axis_velocity_said():
    contour = Contour([Line((0.0, 0.0), (2.0, 0.0), 3.0)])
    with pytest.warns(Notice, match="feed clamped"):
        result = plan(contour, LIMITS)
    table = result.to_command_table()
    assert np.max(np.abs(np.diff(table.xc) / np.diff(table.t))) == pytest.approx(V, rel=1e-3)
    assert result.notices


def test_rapids_at_the_largest_velocity_with_stops(tmp_path):
    program = tmp_path / "rapid.nc"
    program.write_text("G20 G90\nG0 X0 Y0\nG1 X0.2 F24\nG0 X2.2\nG1 Y0.2 F24\nM2\n")
    contour = load_contour(program)
    assert any(seg.rapid for seg in contour.segments)
    table = plan(contour, LIMITS).to_command_table()
    within_limits(table, V, A, J)
    vx = np.abs(np.diff(table.xc) / np.diff(table.t))
    assert vx.max() == pytest.approx(V, rel=1e-3)  # the rapid reaches the axis limit
    assert np.hypot(table.xc - 2.2, table.yc).min() < 1e-9  # stops at the rapid's end
    assert math.dist((table.xc[-1], table.yc[-1]), (2.2, 0.2)) < 1e-9


def test_machine_motion_limits_optional_and_strict(tmp_path):
    paper = load_machine("paper")
    assert MotionLimits.from_machine(paper) is None  # nothing changes by default
    assert "max_jerk_in_per_s3" not in paper.x.model_dump()  # fingerprints as before
    path = tmp_path / "fast.toml"
    path.write_text(
        'base = "paper"\nmax_acceleration_in_per_s2 = 20.0\nmax_jerk_in_per_s3 = 500.0\n'
        "blend_tolerance_in = 0.002\n[x]\nmax_velocity_in_per_s = 2.0\n"
        "[y]\nmax_velocity_in_per_s = 1.5\n"
    )
    limits = MotionLimits.from_machine(load_machine(path))
    assert limits.velocity == (2.0, 1.5)
    assert limits.acceleration == (20.0, 20.0)
    assert limits.tolerance == 0.002
    assert MotionLimits.from_machine(load_machine(path), jerk=100.0).jerk == (100.0, 100.0)
    for bad in (0.0, -1.0, math.inf, math.nan, True, "2"):
        with pytest.raises(InputError, match="max_jerk_in_per_s3"):
            Machine.from_mapping({"max_jerk_in_per_s3": bad}, base=paper)
    contour = load_contour(EXAMPLES / "paper.nc")
    assert planned_command(contour, paper) is None
    table = planned_command(contour, load_machine(path))
    within_limits(table, 2.0, 20.0, 500.0)
    assert np.max(np.abs(np.diff(table.yc) / np.diff(table.t))) <= 1.5 * (1 + 1e-9)
    one = Machine.from_mapping({"x": {"max_jerk_in_per_s3": 5.0}}, base=paper)
    with pytest.raises(InputError, match="one axis only"):
        MotionLimits.from_machine(one, acceleration=20.0)


def test_plan_command(cli, tmp_path):
    out, image = tmp_path / "command.csv", tmp_path / "plan.png"
    star = str(EXAMPLES / "star.nc")
    limits = ["--accel", "20", "--jerk", "500", "--tolerance", "0.001"]
    result = cli("plan", star, *limits, "--out", str(out), "--plot", str(image))
    assert result.returncode == 0, result
    assert "cycle time" in result.stdout and "largest deviation" in result.stdout
    assert image.stat().st_size > 0
    table = load_command(out)
    within_limits(table, math.inf, 20, 500)
    result = cli("plan", star, *limits, "--out", str(out), "--json")
    data = json.loads(result.stdout)
    assert data["cycle_time_s"] <= table.t[-1] < data["cycle_time_s"] + 2e-3 + 1e-9
    assert data["max_deviation_in"] <= 0.001
    result = cli("plan", star, "--out", str(out))  # the paper machine has no limits
    assert result.returncode == 2 and "--accel" in result.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = cli("plan", star, "--accel", "-1", "--jerk", "5", "--out", str(out))
    assert result.returncode == 2 and "--accel" in result.stderr


def test_a_planned_command_is_simulated_to_its_end():
    import hydroservo as hs

    machine = Machine.from_mapping(
        {"max_acceleration_in_per_s2": 20.0, "max_jerk_in_per_s3": 500.0}, base=load_machine()
    )
    star = load_contour(EXAMPLES / "star.nc")
    table = planned_command(star, machine)  # planned on through a lead-out
    assert table.t[-1] > star.duration + 0.7  # slower than programmed
    planned = hs.evaluate("B", machine=machine, contour=star, command=table)
    assert planned.completed  # followed to its end, not cut at the programmed time
    programmed = hs.evaluate("B", contour=star)
    assert planned.index < 0.5 * programmed.index  # no velocity steps at the corners


def _polygon_program(path_mode: str) -> str:
    """A regular 12-gon of radius 1 in (G20, F60: 30 degree corners) with the path mode given
    before the cut. At the jerk limit of 500 in/s^3 sharper corners are faster stopped than
    blended within a mil (the blend's jerk term kappa^2 v^3 holds it near rest), and the
    planner stops there."""
    points = [
        (math.cos(math.radians(90 + 30 * k)), math.sin(math.radians(90 + 30 * k)))
        for k in range(13)
    ]
    moves = "\n".join(f"G1 X{x:.4f} Y{y:.4f}" for x, y in points[1:])
    return f"G20 G90\nG0 X{points[0][0]:.4f} Y{points[0][1]:.4f}\n{path_mode}\nF60\n{moves}\nM2\n"


def corner_distances(contour, table):
    """Each inner corner's distance from the table (the blend's deviation there)."""
    return [
        np.hypot(table.xc - seg.end[0], table.yc - seg.end[1]).min()
        for seg in contour.segments[:-1]
    ]


@pytest.mark.slow
def test_the_programs_G64_P_sets_the_blend_tolerance_per_move():
    # The machine allows 1 mil; the program's G64 P0.004 (in) is looser: the table keeps
    # each within the limits and blends the corners by about the program's P.
    from hydroservo.motion.gcode.interpreter import parse_gcode

    results = {}
    for p in (0.001, 0.004):
        contour = parse_gcode(_polygon_program(f"G64 P{p}"), "polygon.nc")
        assert {s.blend_tolerance for s in contour.segments} == {p}
        planned = plan(contour, LIMITS)
        table = planned.to_command_table()
        within_limits(table, V, A, J)
        deviation = path_distance(contour, table).max()
        assert deviation <= p * 1.001
        assert max(corner_distances(contour, table)) > 0.3 * p  # it does use the tolerance
        results[p] = planned.cycle_time
    assert results[0.004] < results[0.001]  # a looser blend keeps more speed at corners
    # without G64 P the machine's tolerance (1 mil) holds
    contour = parse_gcode(_polygon_program("G64"), "polygon.nc")
    assert {s.blend_tolerance for s in contour.segments} == {None}
    table = plan(contour, LIMITS).to_command_table()
    assert path_distance(contour, table).max() <= TOL


def test_the_programs_G61_stops_at_each_corner():
    from hydroservo.motion.gcode.interpreter import parse_gcode

    contour = parse_gcode(_polygon_program("G61"), "polygon.nc")
    assert all(s.exact_stop for s in contour.segments)
    table = plan(contour, LIMITS).to_command_table()
    within_limits(table, V, A, J)
    assert max(corner_distances(contour, table)) < 1e-9  # the corners are reached
    assert path_distance(contour, table).max() < 1e-9  # stopping, it cuts no corner
    blended = plan(parse_gcode(_polygon_program("G64"), "polygon.nc"), LIMITS)
    assert blended.cycle_time < plan(contour, LIMITS).cycle_time
