"""The compiled scoring pass (``hydroservo.scoring.one_pass``, ``Simulation.run``'s default) gives
what the reference path, step by step in Python (``Simulation.run(..., fused=False)``),
gives: the index, its terms, t_f, the peaks, max |e_p|, the goal metrics and every
sample's path error, nearest point and desired velocity."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.motion.gcode.interpreter import read_gcode
from hydroservo.scoring import one_pass as scoring
from hydroservo.simulation.evaluation import goal_maxima, goal_maxima_fused, zero_goals

# the reference path compiles kernels of its own (~10 s cold): CI's slow step
pytestmark = pytest.mark.slow

REL = 1e-12
TWO_PASSES = "tests/data/contours/two-passes.nc"
SAMPLED = ("path_error", "xd", "yd", "vxd", "vyd", "path_position")


def _close(a: float, b: float) -> bool:
    return a == b or (math.isfinite(a) and abs(a - b) <= REL * max(abs(a), abs(b), 1e-300))


def _assert_same(fused, reference):
    assert fused.fused and not reference.fused
    assert (fused.completed, fused.reason, fused.oscillating) == (
        reference.completed,
        reference.reason,
        reference.oscillating,
    )
    assert _close(fused.index, reference.index)
    assert _close(fused.t_f, reference.t_f) or (math.isnan(fused.t_f) and math.isnan(reference.t_f))
    assert fused.terms.keys() == reference.terms.keys()
    assert all(_close(fused.terms[k], reference.terms[k]) for k in fused.terms)
    assert np.allclose(fused.peaks(), reference.peaks(), rtol=REL, atol=0, equal_nan=True)
    assert _close(fused.max_abs_error, reference.max_abs_error)
    goals_fused, goals_reference = fused.goal_metrics(), reference.goal_metrics()
    assert all(_close(goals_fused[k], goals_reference[k]) for k in goals_fused)
    assert len(fused.trace) == len(reference.trace)
    for name in SAMPLED:
        a, b = getattr(fused.trace, name), getattr(reference.trace, name)
        assert np.allclose(a, b, rtol=REL, atol=1e-15), name
    assert np.array_equal(fused.trace.seg, reference.trace.seg)


def _both(sim, design, **options):
    return sim.run(design, **options), sim.run(design, fused=False, **options)


@pytest.mark.parametrize("design", ["A", "B"])
def test_paper_contour(design):
    fused, reference = _both(hs.Simulation(), design)
    _assert_same(fused, reference)
    assert fused.index == pytest.approx(1.370288 if design == "A" else 0.071459, abs=5e-7)
    assert len(fused.peaks()) == 6 and all(np.isfinite(fused.peaks()).ravel())


def test_gcode_program_with_rapids_and_two_passes():
    contour = read_gcode(TWO_PASSES)
    assert [s.rapid for s in contour.segments].count(True) >= 1
    sim = hs.Simulation(contour=contour)
    assert sim._rapids
    for design in ("A", "B"):
        fused, reference = _both(sim, design)
        _assert_same(fused, reference)
        on_rapid = sim._counted[sim._command_segments(fused.trace.t)] == 0
        assert on_rapid.any() and np.all(fused.trace.path_error[on_rapid] == 0.0)


def test_rapids_as_velocity_steps_an_oscillating_run():
    # design B falls into a limit cycle at the end of a settle (tests/test_numbers.py)
    sim = hs.Simulation(contour=read_gcode(TWO_PASSES, rapid_accel=0.0))
    fused, reference = _both(sim, "B")
    assert fused.oscillating
    _assert_same(fused, reference)


def test_planned_run_on_a_machine_with_motion_limits():
    sim = hs.Simulation(machine="examples/machine-limits.toml")
    assert sim.planned_table is not None
    fused, reference = _both(sim, "B")
    assert fused.segment_times is not None
    _assert_same(fused, reference)


def test_circle_with_the_circular_deviation_index():
    sim = hs.Simulation(contour="circle:R=1,F=40,dir=both", index="circle-gb")
    fused, reference = _both(sim, "A")
    assert fused.index_name == "circle-gb" and fused.completed
    _assert_same(fused, reference)


def test_run_until_and_a_run_that_does_not_finish():
    sim = hs.Simulation()
    _assert_same(*_both(sim, "A", run_until=0.95))  # on past the finish (learning)
    short = hs.Simulation(time_limit=0.5)  # stops before the end: incomplete
    fused, reference = _both(short, "A")
    assert not fused.completed and fused.index == math.inf
    _assert_same(fused, reference)


@pytest.mark.parametrize(
    ("contour", "chunk_steps"), [("paper", 97), (TWO_PASSES, 61)], ids=["paper", "two-passes"]
)
def test_streamed_long_run(contour, chunk_steps):
    if contour != "paper":
        contour = read_gcode(contour)
    sim = hs.Simulation(contour=contour, keep_trace=True, chunk_steps=chunk_steps)
    assert sim.streamed
    fused, reference = _both(sim, "B")
    _assert_same(fused, reference)
    whole = hs.Simulation(contour=contour).run("B")  # and both as the run in one piece
    assert fused.index == pytest.approx(whole.index, rel=1e-9)


def test_goal_maxima_with_unsorted_and_overlapping_windows():
    # The compiled goal metrics against the reference, on windows the bisection skips.
    ev = hs.Simulation().run("B")
    windows = np.array([[0.05, 0.07], [0.0, 0.02], [0.01, 0.056], [0.2, 0.1]])
    args = (ev.trace, ev.t_end, ev.contour, "x", windows, zero_goals())
    fused = goal_maxima_fused(*args)
    assert fused == goal_maxima(*args)
    assert fused["flat"] > 0


def test_finish_time_edges():
    sim = hs.Simulation()
    t = np.linspace(0.0, 1.0, 11)
    px, py, ux, uy, _ = sim._finish
    along = np.linspace(-0.5, 0.5, 11)
    cases = {
        "crossed": (px + along * ux, py + along * uy),
        "never": (np.full(11, px - ux), np.full(11, py - uy)),
        "at the first sample": (np.full(11, px + ux), np.full(11, py + uy)),
    }
    for name, (x, y) in cases.items():
        finish = sim._finish.copy()
        if name == "at the first sample":
            finish[4] = 0.0
        sim._finish = finish
        expected = sim._finish_time(t, x, y)
        found = scoring.finish_time(t, x, y, finish)
        assert found == expected or (math.isnan(found) and math.isnan(expected)), name


def test_substeps_are_kept_for_the_last_design_only():
    sim = hs.Simulation()
    fresh = hs.Simulation()
    params = {name: sim.parameters(hs.load_design(name)) for name in "AB"}
    for name in "ABA":
        design = hs.load_design(name)
        expected = fresh.substeps(design, params[name], reuse=False)
        assert sim.substeps(design, params[name]) == expected
        assert sim._last_substeps[1] == params[name].tobytes()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        other = sim.with_machine(hs.load_machine("paper"))
    assert other._last_substeps[0] is not other.machine  # another machine: computed anew
    design = hs.load_design("A")
    assert other.substeps(design, params["A"]) == fresh.substeps(design, params["A"], False)
    assert other._last_substeps[0] is other.machine
