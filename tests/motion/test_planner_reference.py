"""benchmarks/planner_reference.py, the planner's measuring stick (issue 25): ruckig's and
TOPP-RA's times and the table checks on cases whose answer is known in closed form."""

import math
from dataclasses import replace

import pytest

from hydroservo.motion.contour import build_contour
from hydroservo.motion.planner import MotionLimits, plan
from hydroservo.motion.segments import Line

V, A, J = 2.0, 20.0, 500.0
LIMITS = MotionLimits(velocity=(V, V), acceleration=(A, A), jerk=(J, J), tolerance=0.001)


@pytest.fixture(scope="module")
def ref(benchmark_module):
    return benchmark_module("planner_reference")


@pytest.fixture(scope="module")
def one_inch():
    """The planner's 1 in move along x at F120 (2 in/s)."""
    return plan(build_contour("1 in", [Line((0.0, 0.0), (1.0, 0.0), V)], name="1 in"), LIMITS)


def test_the_limits_projected_on_the_diagonal(ref):
    v, a, j = ref.line_limits((1.0, 1.0), LIMITS, feed=V)
    assert v == V  # the feed holds it below the axes' 2 sqrt(2)
    assert a == pytest.approx(A * math.sqrt(2.0))
    assert j == pytest.approx(J * math.sqrt(2.0))
    assert ref.line_limits((0.0, -3.0), LIMITS, feed=5.0) == (V, A, J)


def test_ruckig_moves_one_inch_in_the_analytic_jerk_limited_time(ref):
    # a reached (v j >= a^2): each ramp lasts v/a + a/j = 0.14 s and covers 0.14 in,
    # the remaining 0.72 in cruise at 2 in/s
    assert ref.jerk_limited_time(1.0, V, A, J) == pytest.approx(2 * 0.14 + 0.72 / V)
    assert ref.ruckig_time(1.0, V, A, J) == pytest.approx(0.64, rel=1e-9)


def test_ruckig_on_a_short_move_that_reaches_neither_v_nor_a(ref):
    # 0.05 in: four jerk phases of (L / 2j)^(1/3) each
    expected = 4.0 * (0.05 / (2.0 * J)) ** (1.0 / 3.0)
    assert ref.jerk_limited_time(0.05, V, A, J) == pytest.approx(expected)
    assert ref.ruckig_time(0.05, V, A, J) == pytest.approx(expected, rel=1e-9)
    # 0.2 in reaches a but not v: the middle branch
    assert ref.ruckig_time(0.2, V, A, J) == pytest.approx(
        ref.jerk_limited_time(0.2, V, A, J), rel=1e-9
    )


def test_toppra_on_a_straight_move_is_the_trapezoid(ref, one_inch):
    # no jerk limit: accelerate at a to v, cruise, stop: L / v + v / a
    assert ref.toppra_time(one_inch) == pytest.approx(1.0 / V + V / A, rel=2e-3)
    assert ref.toppra_time(one_inch) < one_inch.cycle_time


def test_the_checks_see_a_table_that_leaves_its_limits_and_its_path(ref, one_inch):
    fine = ref.checks(one_inch)
    # the 1 in move is ruckig's: it cruises at v and reaches a and j, none of them exceeded
    for name in ("velocity_pct", "acceleration_pct", "jerk_pct"):
        assert abs(fine[name]) < 1e-6
    assert fine["distance_in"] < 1e-9
    stretched = replace(one_inch, xc=1.1 * one_inch.xc)  # 10 % faster, 0.1 in past the end
    bad = ref.checks(stretched)
    assert bad["velocity_pct"] == pytest.approx(10.0, rel=1e-6)
    assert bad["feed_pct"] == pytest.approx(10.0, rel=1e-6)
    assert bad["distance_in"] == pytest.approx(0.1, rel=1e-6)
