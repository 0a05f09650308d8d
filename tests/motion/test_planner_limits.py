"""The time-optimal planner (issue 25): single moves at ruckig's time, every limit reached
where it binds and named, the overrides and the cutting-feed limit as a CNC has them, and
the jerk limit's cost."""

import math
import warnings

import numpy as np
import pytest

from hydroservo.errors import InputError, Notice
from hydroservo.motion.contour import Contour
from hydroservo.motion.gcode.interpreter import parse_gcode
from hydroservo.motion.planner import MotionLimits, plan
from hydroservo.motion.segments import Line
from hydroservo.motion.speed_profile import BINDING_NAMES

V, A, J, TOL = 2.0, 20.0, 500.0, 0.001
LIMITS = MotionLimits(velocity=(V, V), acceleration=(A, A), jerk=(J, J), tolerance=TOL)
SLACK = 1.005  # the 0.5 %


@pytest.fixture(scope="module")
def ref(benchmark_module):
    return benchmark_module("planner_reference")


def _line(end, feed=V):
    return Contour([Line((0.0, 0.0), end, feed)])


def _axis_extremes(planned):
    """Largest |v|, |a|, |j| per axis by divided differences of the 1 ms table."""
    table = planned.to_command_table()
    h = table.t[1] - table.t[0]
    out = []
    for c in (table.xc, table.yc):
        out.append([float(np.abs(np.diff(c, k)).max()) / h**k for k in (1, 2, 3)])
    return np.array(out)


@pytest.mark.parametrize("end", [(0.05, 0.0), (0.2, 0.0), (1.0, 0.0), (4.0, 0.0), (1.0, 1.0)])
def test_a_single_move_takes_ruckigs_time(ref, end):
    planned = plan(_line(end), LIMITS)
    t_ref = ref.ruckig_time(math.hypot(*end), *ref.line_limits(end, LIMITS, V))
    # never faster than the optimum; slower only by the stop's alignment to the 1 ms grid
    assert t_ref * (1 - 1e-9) <= planned.cycle_time <= t_ref * 1.0001
    extremes = _axis_extremes(planned)
    assert np.all(extremes <= SLACK * np.array([V, A, J]))
    if end == (4.0, 0.0):  # long enough to reach every limit: each is reached
        assert extremes[0] == pytest.approx([V, A, J], rel=2e-3)


def test_what_binds_is_named_along_the_path():
    planned = plan(_line((4.0, 0.0)), LIMITS)
    names = [BINDING_NAMES[c] for c in planned.binding]
    middle = names[len(names) // 2]
    assert middle == "feed"
    assert names[1] == "jerk" and "acceleration" in names
    shares = planned.binding_shares()
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["feed"] > 0.8  # 4 in at 2 in/s: the feed binds most of the 2.14 s
    drawn = planned.plot()
    labels = {line.get_label() for line in drawn.axes[0].get_lines()}
    assert {"feed", "acceleration", "jerk"} <= labels


def test_the_feed_override_scales_the_feed_within_the_axis_limits():
    contour = _line((4.0, 0.0), feed=1.0)
    half = plan(contour, LIMITS, feed_override=0.5)
    fast = plan(contour, LIMITS, feed_override=1.5)
    assert _axis_extremes(half)[0, 0] == pytest.approx(0.5, rel=1e-6)
    assert _axis_extremes(fast)[0, 0] == pytest.approx(1.5, rel=1e-6)
    with pytest.warns(Notice, match="feed clamped"):
        clamped = plan(_line((4.0, 0.0), feed=1.2), LIMITS, feed_override=2.0)  # 2.4 in/s
    assert _axis_extremes(clamped)[0, 0] == pytest.approx(V, rel=1e-6)
    for bad in (0.0, 2.5, math.nan):
        with pytest.raises(InputError, match="feed override"):
            plan(contour, LIMITS, feed_override=bad)


def test_rapids_move_at_the_rapid_velocity_times_its_override_and_feeds_at_the_feed_limit():
    program = "G20 G90\nG0 X0 Y0\nG1 X0.5 F60\nG0 X3\nG1 X6 F120\nM2\n"
    contour = parse_gcode(program, "rapid-then-feed.nc")
    limits = MotionLimits(
        velocity=(V, V), acceleration=(A, A), jerk=(J, J), tolerance=TOL, feed=(1.0, 1.0)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)  # the feed clamped to 1 in/s is said
        full = plan(contour, limits)
        quarter = plan(contour, limits, rapid_override=0.25)
    for planned, rapid_speed in ((full, V), (quarter, 0.25 * V)):
        table = planned.to_command_table()
        vx = np.diff(table.xc) / np.diff(table.t)
        on_rapid = (table.xc[1:] > 0.5) & (table.xc[1:] < 3.0)
        assert vx[on_rapid].max() == pytest.approx(rapid_speed, rel=1e-6)
        assert vx[table.xc[1:] > 3.0].max() == pytest.approx(1.0, rel=1e-6)  # the feed limit
        names = {BINDING_NAMES[c] for c in planned.binding}
        assert "rapid" in names and "axis velocity" in names
    with pytest.raises(InputError, match="rapid override"):
        plan(contour, limits, rapid_override=1.5)


def test_a_dwell_holds_the_command_still():
    moving = parse_gcode("G20 G90\nG0 X0 Y0\nG1 X1 F120\nG1 X2\nM2\n", "a.nc")
    dwelling = parse_gcode("G20 G90\nG0 X0 Y0\nG1 X1 F120\nG4 P0.5\nG1 X2\nM2\n", "b.nc")
    stopped = plan(moving, LIMITS, exact_stop=True).cycle_time
    held = plan(dwelling, LIMITS)
    assert stopped + 0.5 <= held.cycle_time <= stopped + 0.5 + 1e-3 + 1e-9
    table = held.to_command_table()
    at_join = np.abs(table.xc - 1.0) < 1e-12
    assert at_join.sum() * 1e-3 >= 0.5  # the command is at the join for the dwell
    assert held.stop_positions == pytest.approx([1.0])  # and the plot marks it
    labels = {artist.get_label() for artist in held.plot().artists}
    assert "stop" in labels


def test_without_the_jerk_limit_a_move_is_the_trapezoid(ref):
    planned = plan(_line((1.0, 0.0)), LIMITS, jerk_limited=False)
    # rest to rest over 1 in at 2 in/s, 20 in/s^2: v/a + L/v = 0.6 s
    assert planned.cycle_time == pytest.approx(0.6, rel=1e-9)
    assert not planned.jerk_limited
    jerky = plan(_line((1.0, 0.0)), LIMITS)
    assert jerky.cycle_time - planned.cycle_time == pytest.approx(A / J, rel=1e-6)


def test_any_dwell_stops_the_motion():
    # G4 P0 too: a CNC stops the motion for a dwell (the corner is not blended through)
    program = "G20 G90\nG0 X0 Y0\nG1 X1 Y0 F120\nG4 P0\nG1 X2 Y0.1\nM2\n"
    contour = parse_gcode(program, "p0.nc")
    assert contour.segments[0].exact_stop
    table = plan(contour, LIMITS).to_command_table()
    assert np.hypot(table.xc - 1.0, table.yc).min() < 1e-12  # at the corner, at rest


CUSP = (
    "G20 G17 G90\nG0 X1.369991 Y1.787079\nG3 X1.368476 Y1.788240 I0.003484 J0.006116 F24\n"
    "G1 X1.282169 Y1.942972 F12\nM2\n"
)


@pytest.mark.parametrize("arc_turn", [math.pi / 4, 100.0], ids=["capped", "uncapped"])
def test_a_blend_that_folds_is_caught(monkeypatch, arc_turn):
    # A 344 degree arc of R 0.007 in into a 164 degree turn (a reviewer's fuzzer): a blend
    # reaching round the tight arc folds into a cusp the pieces' samples miss. Capped at
    # 45 degrees of the arc it does not; uncapped, the planner's check of its own table
    # stops at the corner instead.
    import hydroservo.motion.blended_path as blended_path

    monkeypatch.setattr(blended_path, "ARC_TURN", arc_turn)
    with warnings.catch_warnings():
        warnings.simplefilter("error", Notice)  # no limit left, so nothing said
        planned = plan(parse_gcode(CUSP, "cusp.nc"), LIMITS)
    assert np.all(_axis_extremes(planned) <= SLACK * np.array([V, A, J]))
