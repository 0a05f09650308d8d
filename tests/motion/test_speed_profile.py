"""The jerk-limited speed profile prototype (issue 25): ruckig's time on a straight move, and
no limit exceeded by divided differences of its sampled table."""

import math

import numpy as np
import pytest

from hydroservo.errors import InputError
from hydroservo.motion.planner import MotionLimits
from hydroservo.motion.speed_profile import change_distance, speed_limits, speed_profile

V, A, J = 2.0, 20.0, 500.0
LIMITS = MotionLimits(velocity=(V, V), acceleration=(A, A), jerk=(J, J), tolerance=0.001)
SPACING = 1e-4  # s
SLACK = 1.005  # the 0.5 %


@pytest.fixture(scope="module")
def ref(benchmark_module):
    return benchmark_module("planner_reference")


@pytest.mark.parametrize(
    "end", [(0.05, 0.0), (0.2, 0.0), (1.0, 0.0), (4.0, 0.0), (1.0, 1.0)], ids=str
)
def test_a_straight_move_takes_ruckigs_time(ref, end):
    v, a, j = ref.line_limits(end, LIMITS, feed=V)
    length = math.hypot(*end)
    profile = speed_profile([0.0, length], [v, v], a, j)
    assert profile.duration <= 1.02 * ref.ruckig_time(length, v, a, j)
    assert profile.duration >= 0.999 * ref.ruckig_time(length, v, a, j)  # not shorter


def _divided_differences(spacing, s):
    v = np.diff(s) / spacing
    a = np.diff(v) / spacing
    return v, a, np.diff(a) / spacing


def test_lines_and_arcs_keep_every_limit():
    # a line at the feed, an R 0.5 in arc at sqrt(a R), a short line, a slower arc
    s = np.array([0.0, 2.0, 2.0 + 1e-9, 2.8, 2.8 + 1e-9, 3.0, 3.0 + 1e-9, 3.5])
    limit = np.array([2.0, 2.0, 1.2, 1.2, 2.0, 2.0, 0.5, 0.5])
    profile = speed_profile(s, limit, A, J)
    _, pos, speed, acc = profile.sample(SPACING)
    assert pos[-1] == pytest.approx(s[-1], abs=1e-9)
    v, a, j = _divided_differences(SPACING, pos)
    # the limit at each step's start point (the step may cross into the next piece)
    step_limit = np.interp(pos[:-1], s, limit)
    allowed = np.maximum(step_limit, np.interp(pos[1:], s, limit))
    assert np.all(v <= SLACK * allowed)
    assert np.max(np.abs(a)) <= SLACK * A
    assert np.max(np.abs(j)) <= SLACK * J
    assert speed[-1] == pytest.approx(0.0, abs=1e-9) and acc[-1] == 0.0
    # where the limit binds it is reached: the 2 in line cruises at the feed
    assert np.max(v[pos[:-1] < 2.0]) == pytest.approx(2.0, rel=1e-3)


def test_the_slow_piece_is_reached_before_it_starts():
    s, limit = np.array([0.0, 1.0, 1.0 + 1e-9, 2.0]), np.array([2.0, 2.0, 0.5, 0.5])
    profile = speed_profile(s, limit, A, J)
    # the change from 2 to 0.5 in/s happens inside the first piece: it ends at 0.5
    assert profile.boundary_speeds.tolist() == [0.0, 0.5, 0.0]
    _, pos, speed, _ = profile.sample(SPACING)
    assert np.all(speed[pos >= 1.0] <= 0.5 * SLACK)
    assert np.max(speed[pos < 1.0]) == pytest.approx(2.0)
    assert change_distance(2.0, 0.5, A, J) < 1.0


def test_speed_limits_name_what_binds():
    tangent = np.array([[1.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5)], [1.0, 0.0]])
    curvature = np.array([0.0, 0.0, 10.0])
    limit, binding = speed_limits(tangent, curvature, 2.5, (2.0, 2.0), (20.0, 20.0))
    assert limit == pytest.approx([2.0, 2.5, math.sqrt(2.0)])
    assert binding.tolist() == [1, 0, 2]


def test_bad_paths_are_refused():
    with pytest.raises(InputError, match="speed profile"):
        speed_profile([0.0, 0.0], [1.0, 1.0], A, J)
    with pytest.raises(InputError, match="speed profile"):
        speed_profile([0.0, 1.0], [1.0, 0.0], A, J)


def _ruckig_between(length, v_start, v_end, v, a, j):
    """ruckig's time over ``length`` (in) from ``v_start`` to ``v_end`` (in/s), both at zero
    acceleration, within v (in/s), a (in/s²) and j (in/s³), s."""
    from ruckig import InputParameter, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [length]
    inp.current_velocity, inp.target_velocity = [v_start], [v_end]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    trajectory = Trajectory(1)
    Ruckig(1).calculate(inp, trajectory)
    return float(trajectory.duration)


def test_a_drop_in_the_limit_costs_what_ruckig_says():
    # 1 in at 2 in/s into 1 in at 0.5 in/s: ruckig to the drop at 0.5 in/s, then to rest
    s, limit = np.array([0.0, 1.0, 1.0 + 1e-9, 2.0]), np.array([2.0, 2.0, 0.5, 0.5])
    expected = _ruckig_between(1.0, 0.0, 0.5, 2.0, A, J) + _ruckig_between(1.0, 0.5, 0.0, 0.5, A, J)
    assert speed_profile(s, limit, A, J).duration == pytest.approx(expected, rel=1e-6)
