"""How identify spends its simulations on a long record (``FitStrategy``): runs in
threads that give the runs one after another gave, the command sampled once, a window
of the start for the global stage, and a time step chosen so that its error does not
move the fitted values. On the paper's axis (its kernel is cheap): a reversal run on a
machine with TF and JL changed, sampled at 1 kHz with 2e-6 in of noise."""

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.machine import load_machine
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.identify import identify
from hydroservo.studies.identify.experiments import make_motion
from hydroservo.studies.identify.fit import (
    REFERENCE_STRATEGY,
    TIME_STEP_SHIFT,
    Fit,
    FitStrategy,
    time_step_shift,
)
from hydroservo.studies.identify.measurement import Measurement
from hydroservo.studies.identify.model import Experiment, first_seconds
from hydroservo.studies.identify.parameters import fit_parameters

NOISE = 2e-6  # in


@pytest.fixture(scope="module")
def record():
    """A reversal on the truth (TF +15 %, JL +18 %), every 1 ms, noisy positions."""
    paper = load_machine("paper")
    truth = paper.replace(TF=paper.x.TF * 1.15, JL=paper.x.JL * 1.18)
    command = make_motion("reversal", amplitude=0.02, feed=12, cycles=1).command
    t = np.arange(0.0, command.t[-1], 1e-3)
    xc, yc = np.interp(t, command.t, command.xc), np.interp(t, command.t, command.yc)
    logged = Measurement("rev", t, xc, yc, {"x": xc, "y": yc}, np.arange(t.size) + 2)
    simulated, status = Experiment(logged, hs.load_design("A"), dt=DEFAULT_DT / 4).simulate(truth)
    assert status == "time limit reached"
    rng = np.random.default_rng(5)
    signals = {a: simulated[a] + rng.normal(0.0, NOISE, t.size) for a in ("x", "y")}
    return Measurement("rev", t, xc, yc, signals, logged.lines), truth


def _problem(record, strategy=None, dt=DEFAULT_DT):
    m, _truth = record
    paper = load_machine("paper")
    experiment = Experiment(m, hs.load_design("A"), dt=dt)
    return Fit([experiment], paper, fit_parameters(["TF", "JL"], paper), strategy=strategy)


def test_runs_in_threads_give_the_runs_one_after_another_bit_for_bit(record):
    threads = _problem(record, FitStrategy(workers=2))
    alone = _problem(record, FitStrategy(workers=1))
    points = [threads.start + d for d in (0.0, 0.05, -0.1, 0.2)]
    for a, b in zip(threads.residuals_many(points), [alone.residuals(p) for p in points]):
        assert np.array_equal(a, b)
    assert np.array_equal(threads.jacobian(threads.start), alone.jacobian(alone.start))
    assert threads.evaluations == alone.evaluations  # each run counted once


def test_the_command_sampled_once_runs_as_sampled_at_every_run(record):
    kept, anew = _problem(record), _problem(record, REFERENCE_STRATEGY)
    assert kept.experiments[0].reuse_grid and not anew.experiments[0].reuse_grid
    for theta in (kept.start, kept.start + 0.1):
        assert np.array_equal(kept.residuals(theta), anew.residuals(theta))
    assert kept.experiments[0]._grid is not None and anew.experiments[0]._grid is None


def test_a_window_is_the_first_seconds_with_the_same_starts(record):
    problem = _problem(record)
    window = problem.window(1.0)
    m = window.experiments[0].measurement
    assert m.t[-1] <= 1.0 < problem.experiments[0].measurement.t[-1]
    assert m.t.size == int(np.sum(record[0].t <= 1.0))
    assert window.experiments[0].starts == problem.experiments[0].starts
    assert problem.window(1e3) is problem  # nothing longer: itself
    cut = first_seconds(record[0], 0.5)
    assert np.array_equal(cut.signals["x"], record[0].signals["x"][: cut.t.size])


def test_the_chosen_step_moves_the_fitted_values_less_than_its_bound(record):
    problem = _problem(record)
    dt = problem.choose_time_step(DEFAULT_DT)
    assert DEFAULT_DT <= dt <= 1e-3 + 1e-12  # at most the sample period
    assert problem.experiments[0].dt == dt
    r, jac = problem.residuals(problem.start), problem.jacobian(problem.start)
    cov = np.linalg.pinv(jac.T @ jac)
    assert time_step_shift(problem, problem.start, r, jac, cov) <= TIME_STEP_SHIFT
    # a step as coarse as the sample period's 20 times moves them further
    coarse = _problem(record, dt=2e-2)
    r, jac = coarse.residuals(coarse.start), coarse.jacobian(coarse.start)
    cov = np.linalg.pinv(jac.T @ jac)
    assert time_step_shift(coarse, coarse.start, r, jac, cov) > TIME_STEP_SHIFT


@pytest.mark.slow
def test_the_default_strategy_finds_the_reference_s_values_within_their_intervals(record):
    m, truth = record
    found = {}
    for label, strategy in (("default", None), ("reference", REFERENCE_STRATEGY)):
        result = identify([m], design="A", fit_names=("TF", "JL"), strategy=strategy)
        found[label] = result
        for p in result.parameters:
            true = getattr(truth.x, p.name)
            assert p.ci95[0] <= true <= p.ci95[1] or abs(p.value / true - 1) < 0.01, p
    for a, b in zip(found["default"].parameters, found["reference"].parameters):
        half = 0.5 * (math.log(b.ci95[1]) - math.log(b.ci95[0]))
        assert abs(math.log(a.value / b.value)) < 0.25 * half, (a, b)
    assert found["default"].fit_info["dt_check"]["passed"]
