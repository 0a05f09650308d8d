"""benchmarks/planner_reference.py, the planner's measuring stick (issue 25): ruckig's and
TOPP-RA's times and the table checks on cases whose answer is known in closed form."""

import itertools
import math
from dataclasses import replace

import numpy as np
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


@pytest.fixture(scope="module")
def bench(benchmark_module):
    return benchmark_module("bench_planner")


def test_the_long_program_generator_writes_the_serpentine_it_designs(benchmark_module, tmp_path):
    from hydroservo.motion.loaders import load_contour
    from hydroservo.motion.segments import Arc

    lp = benchmark_module("long_programs")
    program = lp.write_serpentine(tmp_path, 200)
    assert program.path.parent == tmp_path and program.path.suffix == ".nc"
    contour = load_contour(str(program.path))  # a real G-code file, read as any program
    segs = contour.segments
    arcs = [seg for seg in segs if isinstance(seg, Arc)]
    assert len(arcs) == 200 and len(segs) == 200 + program.lines
    assert program.lines == 49  # a line after every 4th arc but the last
    low, high = lp.RADIUS_IN
    assert all(low - 1e-6 <= seg.radius <= high + 1e-6 for seg in arcs)
    assert all(
        lp.FEED_IN_PER_MIN[0] / 60 <= seg.speed <= lp.FEED_IN_PER_MIN[1] / 60 for seg in segs
    )
    assert len({seg.speed for seg in segs}) > 1  # the feed changes along it
    turns = []
    for a, b in itertools.pairwise(segs):
        cos = np.clip(np.dot(a.tangent(True), b.tangent(False)), -1.0, 1.0)
        turns.append(math.degrees(math.acos(cos)))
    turns = np.array(turns)
    assert program.tangent.size == turns.size
    assert np.all(turns[program.tangent] < 1e-3)  # tangent joins: only the 1e-7 in rounding
    low, high = lp.KINK_DEG
    corners = turns[~program.tangent]
    assert corners.size == 39 and np.all((low - 1e-3 < corners) & (corners < high + 1e-3))
    # the curvature flips at the tangent joins between arcs (S-curves)
    flips = [
        a.orient != b.orient
        for a, b in itertools.pairwise(segs)
        if isinstance(a, Arc) and isinstance(b, Arc)
    ]
    assert any(flips)


def test_the_acceptance_report_passes_and_fails_by_its_bounds(bench, capsys):
    row = bench.move_row("x 1 in", (1.0, 0.0), LIMITS)
    items = {it["item"]: it for it in bench.acceptance([row], [], [])}
    move = items["single moves: planner / ruckig"]
    assert move["pass"] is True and move["measured"] == pytest.approx(1.0, abs=1e-3)
    assert move["where"] == "x 1 in" and move["bound"] == bench.MOVE_BOUND
    assert items["jerk-limited plans: v, a, j, feed over the limit (%)"]["pass"] is True
    assert items["distance from the program / tolerance"]["pass"] is True
    # what this run did not measure is neither a pass nor a failure
    assert items["programs, jerk limited: planner / TOPP-RA"]["pass"] is None
    bench.print_acceptance(list(items.values()))
    said = capsys.readouterr().out  # not all measured: said, and no "all PASS"
    assert "ACCEPTANCE: all measured PASS; not measured: programs, jerk limited" in said

    slow = {**row, "ratio": 1.05, "jerk_pct": 0.6}
    long = [
        {"arcs": 5000, "s_per_1000_arcs": 1.0, "traced_peak_bytes": 2e8, "rss_growth_bytes": 1e8},
        {
            "arcs": 20000,
            "s_per_1000_arcs": 1.4,
            "traced_peak_bytes": 9e8,
            "rss_growth_bytes": 1.1e9,
        },
    ]
    items = {it["item"]: it for it in bench.acceptance([slow], [], long)}
    assert items["single moves: planner / ruckig"]["pass"] is False
    exceeded = items["jerk-limited plans: v, a, j, feed over the limit (%)"]
    assert exceeded["pass"] is False and exceeded["where"] == "x 1 in: jerk_pct"
    memory = next(it for name, it in items.items() if name.startswith("long program: peak"))
    assert memory["measured"] == 1.1e9 and memory["pass"] is False  # the RSS growth counts
    spread = items["long programs: time per arc, largest / smallest"]
    assert spread["measured"] == pytest.approx(1.4) and spread["pass"] is False
    long[1]["s_per_1000_arcs"], long[1]["rss_growth_bytes"] = 1.2, 5e8
    items = {it["item"]: it for it in bench.acceptance([row], [], long)}
    assert items["long programs: time per arc, largest / smallest"]["pass"] is True
    assert next(it for name, it in items.items() if name.startswith("long program: peak"))["pass"]
