"""The jerk-limited speed profile (issue 25): ruckig's time on a straight move, ruckig's
time between two limits, and no limit exceeded by divided differences of its table."""

import math

import numpy as np
import pytest

from hydroservo.errors import InputError
from hydroservo.motion.planner import MotionLimits
from hydroservo.motion.speed_profile import BINDING_NAMES, change_distance, speed_profile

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
    profile = speed_profile([length], [v], [a], [j])
    assert profile.duration == pytest.approx(ref.ruckig_time(length, v, a, j), rel=1e-9)


def _divided_differences(spacing, s):
    v = np.diff(s) / spacing
    a = np.diff(v) / spacing
    return v, a, np.diff(a) / spacing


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


def test_pieces_keep_every_limit_and_reach_them():
    # a line at the feed, a slower piece, a short fast piece, a slow end, each its own a, j
    lengths = [2.0, 0.8, 0.2, 0.5]
    caps = [2.0, 1.2, 2.0, 0.5]
    accels = [20.0, 10.0, 20.0, 20.0]
    jerks = [500.0, 300.0, 500.0, 500.0]
    profile = speed_profile(lengths, caps, accels, jerks)
    _, pos, speed, acc, phase = profile.sample(SPACING)
    assert pos[-1] == pytest.approx(3.5, abs=1e-12)
    v, a, j = _divided_differences(SPACING, pos)
    piece = profile.piece[phase]
    assert np.all(v <= SLACK * np.maximum(np.take(caps, piece[:-1]), np.take(caps, piece[1:])))
    assert np.max(np.abs(a)) <= SLACK * 20.0
    assert np.max(np.abs(j)) <= SLACK * 500.0
    assert np.max(np.abs(a[piece[1:-1] == 1])) <= SLACK * 10.0
    assert speed[-1] == pytest.approx(0.0, abs=1e-9) and acc[-1] == 0.0
    assert np.max(v[piece[:-1] == 0]) == pytest.approx(2.0, rel=1e-3)  # the feed reached
    assert np.max(np.abs(a)) == pytest.approx(20.0, rel=1e-3)  # the acceleration reached


def test_a_drop_in_the_limit_costs_what_ruckig_says():
    # 1 in at 2 in/s into 1 in at 0.5 in/s: ruckig to the drop at 0.5 in/s, then to rest
    expected = _ruckig_between(1.0, 0.0, 0.5, 2.0, A, J) + _ruckig_between(1.0, 0.5, 0.0, 0.5, A, J)
    profile = speed_profile([1.0, 1.0], [2.0, 0.5], A, J)
    assert profile.duration == pytest.approx(expected, rel=1e-6)
    assert profile.boundary_speeds.tolist() == [0.0, 0.5, 0.0]
    assert change_distance(2.0, 0.5, A, J) < 1.0


def test_passing_a_boundary_does_not_stop_accelerating():
    # two pieces of one limit: planned as one move (ruckig's time over their sum)
    profile = speed_profile([0.05, 0.05], [2.0, 2.0], A, J)
    assert profile.duration == pytest.approx(_ruckig_between(0.1, 0, 0, 2.0, A, J), rel=1e-9)


def test_a_stop_and_a_dwell_between_pieces():
    one = speed_profile([1.0], [2.0], A, J).duration
    profile = speed_profile([1.0, 1.0], [2.0, 2.0], A, J, holds=[0, 0.25, 0])
    assert profile.duration == pytest.approx(2 * one + 0.25, rel=1e-12)
    assert BINDING_NAMES[profile.binding[np.argmax(profile.durations == 0.25)]] == "stop"


def test_without_a_jerk_limit_the_profile_is_trapezoidal():
    # rest to rest over 1 in at 2 in/s, 20 in/s^2: 1/2 + 0.1 s
    assert speed_profile([1.0], [2.0], [A], [math.inf]).duration == pytest.approx(0.6)


def test_what_binds_is_named():
    profile = speed_profile([1.0, 1.0], [2.0, 0.5], A, J, cap_binding=[0, 2])
    names = [BINDING_NAMES[c] for c in profile.binding]
    assert names[0] == "jerk" and "acceleration" in names
    assert "feed" in names and "centripetal acceleration" in names


def test_bad_pieces_are_refused():
    with pytest.raises(InputError, match="speed profile"):
        speed_profile([0.0], [1.0], A, J)
    with pytest.raises(InputError, match="speed profile"):
        speed_profile([1.0], [0.0], A, J)
    with pytest.raises(InputError, match="speed profile"):
        speed_profile([1.0], [math.inf], A, J)
    with pytest.raises(InputError, match="per boundary"):
        speed_profile([1.0], [1.0], A, J, holds=[0.0])
