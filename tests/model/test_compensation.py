"""The controller's compensations (docs/model.md section 12): limiting and analytic checks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.model import kernel
from hydroservo.model.kernels import compensation
from hydroservo.motion.command import CommandTable

MISMATCHED = "tests/data/mismatched_axes.toml"
RAMP_V = 0.4  # in/s


def _design(**keys):
    return hs.Design(**{**hs.load_design("B").as_dict(), **keys})


def _reversal_command():
    """x ramps out at 0.4 in/s for 0.3 s and back; y stays."""
    t = np.array([0.0, 0.3, 0.6])
    return CommandTable(t, np.array([0.0, RAMP_V * 0.3, 0.0]), np.zeros(3))


def _lag(machine, design):
    s, status = hs.Simulation(machine).follow(design, _reversal_command(), 0.6)
    assert status == "time limit reached"
    return s, s["xc"] - s["x"]


def test_off_by_default_and_the_paper_design_is_unchanged():
    design = hs.load_design("B")
    assert design.compensations == {} and set(design.as_dict()) == set(hs.DESIGN_KEYS)
    rows = kernel.parameter_rows(design, hs.load_machine())
    assert not kernel.compensated(rows)
    assert np.all(rows[:, kernel.COMPENSATION_INDEX] == 0.0)


def test_ideal_velocity_feedforward_removes_the_ramp_lag_on_the_linear_machine():
    s, lag = _lag("linear", _design())
    _, lag_ff = _lag("linear", _design(FF1=1.0))
    k = np.searchsorted(s["t"], 0.29)  # late on the outward ramp
    p = kernel.parameter_rows(_design(), hs.load_machine("linear"))[0]
    y, _ = kernel.steady_state(p, RAMP_V, 0.0)
    assert lag[k] == pytest.approx(y[kernel.EF], rel=1e-3)  # the analytic e_ss, ~5.4 mil
    assert abs(lag_ff[k]) < 1e-3 * abs(lag[k])
    # half the feedforward leaves half the lag (linear)
    _, lag_half = _lag("linear", _design(FF1=0.5))
    assert lag_half[k] == pytest.approx(0.5 * lag[k], rel=1e-2)


def test_backlash_compensation_of_the_lost_motion_cuts_the_reversal_error_without_friction():
    paper = hs.load_machine("paper")
    frictionless = paper.model_copy(
        update={"x": paper.x.replace(TF=0.0), "y": paper.y.replace(TF=0.0)}
    )
    lost_motion = 2.0 * paper.x.thetaD * paper.x.KG  # in, at the slide
    s, lag = _lag(frictionless, _design())
    _, lag_bc = _lag(frictionless, _design(backlash_in=lost_motion))
    after = (s["t"] > 0.3) & (s["t"] < 0.45)
    cut = 1.0 - np.abs(lag_bc[after]).max() / np.abs(lag[after]).max()
    assert cut >= 0.4  # measured 0.51


def test_cross_coupling_with_zero_gain_is_independent_axes():
    sim = hs.Simulation(MISMATCHED)
    plain = sim.run(_design(FF1=0.3))
    tiny = sim.run(_design(FF1=0.3, ccc_gain=1e-12))
    assert kernel.compensated(sim.parameters(_design(ccc_gain=1e-12)))
    np.testing.assert_allclose(tiny.trace.x, plain.trace.x, rtol=0, atol=1e-12)
    assert tiny.index == pytest.approx(plain.index, rel=1e-9)


def test_mismatched_machine_y_lags_20_percent_more():
    rows = kernel.parameter_rows(_design(), hs.load_machine(MISMATCHED))
    ex = kernel.steady_state(rows[0], RAMP_V, 0.0)[0][kernel.EF]
    ey = kernel.steady_state(rows[1], RAMP_V, 0.0)[0][kernel.EF]
    assert ey / ex == pytest.approx(1.2, abs=0.005)


@pytest.mark.parametrize(
    "machine, what, most",
    [
        (MISMATCHED, "index", 0.7),  # measured 0.358 -> 0.213
        ("paper", "max_abs_error", 0.9),  # measured 0.737 -> 0.637 mil
    ],
)
def test_cross_coupling_cuts_the_contour_errors_and_converges_in_dt(machine, what, most):
    sim = hs.Simulation(machine)
    independent = sim.run(_design())
    coupled = sim.run(_design(ccc_gain=0.3))
    assert coupled.completed and not coupled.oscillating
    assert getattr(coupled, what) <= most * getattr(independent, what)
    fine = sim.with_dt(sim.dt / 4).run(_design(ccc_gain=0.3))
    assert fine.max_abs_error == pytest.approx(coupled.max_abs_error, rel=0.01)
    assert fine.index == pytest.approx(coupled.index, rel=0.01)


@pytest.mark.parametrize(
    "keys, words",
    [
        ({"quadrant_gain_s": 0.01}, "quadrant_tau_s"),
        ({"backlash_in": -0.001}, "backlash_in"),
        ({"FF1": True}, "FF1"),
    ],
)
def test_bad_compensation_keys_are_clear_errors(keys, words):
    with pytest.raises(InputError, match=words):
        hs.Design.from_mapping({**hs.load_design("B").as_dict(), **keys})


def test_feedforward_run_converges_in_dt():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = hs.Simulation()
        design = _design(FF1=0.5)
        coarse, fine = sim.run(design), sim.with_dt(sim.dt / 4).run(design)
    assert fine.max_abs_error == pytest.approx(coarse.max_abs_error, rel=0.01)
    assert fine.index == pytest.approx(coarse.index, rel=0.01)


def _largest_error(ev):
    return ev.max_abs_error * 1e3


def test_the_optimizer_tunes_compensations_with_the_design_held():
    from hydroservo.model.stability.margins import StabilityRequirement
    from hydroservo.studies.optimize import optimize

    start = hs.load_design("B")
    fixed = {k: (v, v) for k, v in start.as_dict().items()}
    result = optimize(
        start,
        "nelder-mead",
        bounds=fixed,
        compensations=("ff",),
        objective=_largest_error,
        stability=StabilityRequirement(enabled=False),
        max_evals=60,
    )
    assert result.success and set(result.names) == {*hs.DESIGN_KEYS, "FF1", "FF2"}
    best = result.design
    assert best.K1 == start.K1 and best.compensations  # the gains moved, B did not
    assert result.fun < hs.Simulation().run(start).max_abs_error * 1e3


def test_cli_options_are_checked_before_anything_is_written(cli, tmp_path):
    run = cli("optimize", "--design", "B", "--options", "ff,warp", "--out", tmp_path / "o")
    assert run.returncode == 2 and "--options" in run.stderr and "warp" in run.stderr
    assert not (tmp_path / "o").exists()


def _largest_spike(dt=None, feed_in_per_min=40.0, **keys):
    from hydroservo.studies.circle.figures import reversal_spikes
    from hydroservo.studies.circle.result import simulate_circular_test

    test = simulate_circular_test(_design(**keys), "paper", dt=dt, feed_in_per_min=feed_in_per_min)
    return max(abs(s["height_in"]) for run in test.runs for s in reversal_spikes(run))


# The quadrant pulse tuned on the circular test (R 1 in, F 40 in/min; docs/model.md section
# 12): held at its maximum height 0.036 in/s for 0.11 s, then decaying within 6 ms.
QUADRANT = {
    "quadrant_gain_s": 1.0,
    "quadrant_tau_s": 0.006,
    "quadrant_hold_s": 0.11,
    "quadrant_max_in_per_s": 0.036,
}


@pytest.mark.slow
def test_backlash_and_quadrant_compensation_cut_the_circular_tests_reversal_spikes():
    lost = 2 * hs.load_machine().x.thetaD * hs.load_machine().x.KG
    none = _largest_spike()
    backlash = _largest_spike(backlash_in=0.9 * lost, backlash_ramp_s=0.12)
    quadrant = _largest_spike(**QUADRANT)
    assert backlash <= 0.3 * none  # measured: 0.531 -> 0.114 mil, 79 % cut
    assert quadrant <= 0.3 * none  # measured: 0.531 -> 0.031 mil, 94 % cut
    assert _largest_spike(dt=hs.Simulation().dt / 4, **QUADRANT) == pytest.approx(
        quadrant, rel=0.02
    )


@pytest.mark.parametrize("feed, most", [(20.0, 0.3), (80.0, 0.5)])
@pytest.mark.slow
def test_the_quadrant_pulse_at_its_height_limit_keeps_working_at_other_feeds(feed, most):
    # measured: F 20 0.501 -> 0.036 mil (93 %), F 80 0.601 -> 0.153 mil (75 %)
    assert _largest_spike(feed_in_per_min=feed, **QUADRANT) <= most * _largest_spike(
        feed_in_per_min=feed
    )


def test_the_quadrant_pulse_is_converged_in_dt_on_the_paper_contour():
    # its reversal is found within the step and its shape averaged over each step: the
    # corner reversal of y (point 2) no longer moves with dt (was 4.6 % in the index)
    sim = hs.Simulation()
    for keys in (QUADRANT, {"quadrant_gain_s": 0.05, "quadrant_tau_s": 0.01}):
        coarse, fine = sim.run(_design(**keys)), sim.with_dt(sim.dt / 4).run(_design(**keys))
        assert fine.index == pytest.approx(coarse.index, rel=0.01)
        assert fine.max_abs_error == pytest.approx(coarse.max_abs_error, rel=0.01)


def test_pulse_area_is_the_integral_of_the_held_then_decaying_shape():
    from scipy.integrate import quad

    tau, hold = 0.02, 0.05
    shape = lambda s: 1.0 if s < hold else np.exp(-(s - hold) / tau)  # noqa: E731
    for age in (-0.01, 0.0, 0.03, 0.05, 0.08, 0.5):
        exact = quad(shape, 0.0, age, points=[hold])[0] if age > 0 else 0.0
        assert compensation.pulse_area(age, tau, hold) == pytest.approx(exact, rel=1e-9, abs=1e-15)


def test_cross_coupling_in_chunks_at_a_fine_step_keeps_the_lagging_tools_path():
    # the path's history before a chunk is 0.4 s whatever dt (80000 steps at dt 5e-6; as
    # 2000 steps, 10 ms, it was shorter than design A's lag and the chunks drifted)
    design = hs.Design(**{**hs.load_design("A").as_dict(), "ccc_gain": 0.3})
    whole = hs.Simulation(dt=5e-6, chunk_steps=10**7, keep_trace=True).run(design)
    chunked = hs.Simulation(dt=5e-6, chunk_steps=5000, keep_trace=True).run(design)
    assert chunked.index == whole.index
    np.testing.assert_array_equal(chunked.trace.path_error, whole.trace.path_error)


@pytest.mark.parametrize(
    "keys",
    [
        QUADRANT,
        {"backlash_in": 0.002, "backlash_ramp_s": 0.05},
        {"ccc_gain": 0.3, "ccc_integral_per_s": 5.0},
        {"FF1": 0.3, "FF2": 0.5},
    ],
)
def test_a_run_in_chunks_carries_the_compensations_memory_across_them(keys):
    design = _design(**keys)
    whole = hs.Simulation().run(design)
    chunked = hs.Simulation(keep_trace=True, chunk_steps=500).run(design)
    assert chunked.index == whole.index
    n = len(whole.trace.t)
    assert np.array_equal(chunked.trace.x[:n], whole.trace.x)
    assert np.array_equal(chunked.trace.y[:n], whole.trace.y)


def test_cli_optimize_tunes_the_options_and_resumes_with_them(cli, tmp_path):
    import tomllib

    out = tmp_path / "run"
    common = ("--method", "nelder-mead", "--out", out)
    first = cli("optimize", "--design", "B", "--options", "ff", "--max-evals", "12", *common)
    assert first.returncode == 0, first.stderr
    again = cli("optimize", "--resume", "--max-evals", "16", *common)
    assert again.returncode == 0, again.stderr
    best = tomllib.loads((out / "best.toml").read_text())
    assert {"FF1", "FF2"} <= set(best) and "ccc_gain" not in best
    assert hs.Design.from_mapping({k: v for k, v in best.items() if k not in ("name",)})
