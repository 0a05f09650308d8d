"""identify: synthetic measurements made by the tool itself, from a machine with TF,
thetaD, JL and B changed by 20-30 %, plus 2e-6 in of Gaussian noise, are fitted from the
paper's machine as the start."""

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.identify import identify, nrmse_fit
from hydroservo.identify.fit import Fit, fit
from hydroservo.identify.model import Experiment
from hydroservo.identify.parameters import fit_parameters
from hydroservo.machine import load_machine
from hydroservo.measurement import Measurement

DATA = Path(__file__).parent / "data" / "identify"
TRUTH = DATA / "truth-machine.toml"
CHANGED = ("TF", "thetaD", "JL", "B")
NOISE = 2e-6  # in
X_PART = 0.62  # s: the reversal experiment's moves of the x axis


def _noisy_copy(trace: Path, out: Path, seed: int) -> Path:
    """The tool's trace with Gaussian noise of NOISE on the measured positions."""
    a = np.genfromtxt(trace, delimiter=",", names=True)
    rng = np.random.default_rng(seed)
    x = a["x_in"] + rng.normal(0.0, NOISE, a.size)
    y = a["y_in"] + rng.normal(0.0, NOISE, a.size)
    np.savetxt(
        out,
        np.column_stack([a["t_s"], a["xc_in"], a["yc_in"], x, y]),
        delimiter=",",
        header="t_s,xc_in,yc_in,x_in,y_in",
        comments="",
        fmt="%.12g",
    )
    return out


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """A reversal experiment (``experiment``) and the held-out circle, run on the truth
    machine with ``evaluate --trace`` and made noisy."""
    from hydroservo.cli import main

    work = tmp_path_factory.mktemp("identify")
    rev = work / "rev.nc"
    args = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
    assert main(["experiment", *args, "--out", str(rev)]) == 0
    runs = {
        "rev": ["--contour", str(rev), "--command", str(rev.with_suffix(".csv"))],
        "circle": ["--contour", str(DATA / "circle.nc")],
    }
    paths = {}
    for name, run in runs.items():
        trace = work / f"{name}-trace.csv"
        argv = ["evaluate", "--design", "A", "--machine", str(TRUTH), *run, "--trace", str(trace)]
        assert main([*argv, "--json"]) == 0
        paths[name] = _noisy_copy(trace, work / f"{name}-measured.csv", seed=7)
    return paths


@pytest.mark.slow
def test_recovers_the_changed_values_and_predicts_a_held_out_circle_better(measured, cli, tmp_path):
    out = tmp_path / "out"
    started = time.perf_counter()
    result = cli(
        "identify",
        "--data",
        str(measured["rev"]),
        "--design",
        "A",
        "--validate",
        str(measured["circle"]),
        "--out",
        str(out),
        "--json",
    )
    elapsed = time.perf_counter() - started
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    truth, paper = load_machine(TRUTH), load_machine("paper")
    for key in CHANGED:
        true = getattr(truth.x, key)
        assert abs(true / getattr(paper.x, key) - 1) >= 0.2  # the start is 20-30 % off
        p = found["parameters"][key]
        lo, hi = p["ci95"]
        assert abs(p["value"] / true - 1) < 0.01 or lo <= true <= hi, (key, p, true)
    assert elapsed < 60
    v = found["validation"]
    assert v["following_error_fit_pct_after"] > v["following_error_fit_pct_before"]
    assert v["path_error_fit_pct_after"] > v["path_error_fit_pct_before"]
    assert v["path_error_fit_pct_after"] > 95  # the recovered machine is the truth, to noise
    # the identified machine is loadable by every command
    identified = load_machine(out / "machine.toml")
    assert pytest.approx(found["parameters"]["TF"]["value"]) == identified.x.TF
    assert (out / "report.md").read_text().count("![") == 3
    assert json.loads((out / "identify.json").read_text())["parameters"].keys() == set(CHANGED)
    ev = cli("evaluate", "--design", "A", "--machine", str(out / "machine.toml"))
    assert ev.returncode == 0


def _measurement(trace: Path, seed: int, t_end: float = math.inf) -> Measurement:
    a = np.genfromtxt(trace, delimiter=",", names=True)
    a = a[a["t_s"] <= t_end]
    rng = np.random.default_rng(seed)
    signals = {
        "x": a["x_in"] + rng.normal(0.0, NOISE, a.size),
        "y": a["y_in"] + rng.normal(0.0, NOISE, a.size),
    }
    return Measurement(
        f"seed {seed}", a["t_s"], a["xc_in"], a["yc_in"], signals, np.arange(a.size) + 2
    )


@pytest.mark.slow
def test_intervals_cover_the_truth_in_at_least_90_percent_of_50_noise_seeds(measured):
    """Each seed is its own fit (own optimum, own Jacobian, own residual variance and
    interval check); to keep the test short every seed's local fit starts from seed 0's
    optimum instead of running the global stage again (which only finds the basin), and
    the measurement is the experiment's first 0.62 s: the reversals of the x axis (the
    four values are common to both axes; the whole experiment covers as well, in 5x the
    time)."""
    trace = measured["rev"].with_name("rev-trace.csv")
    paper, truth = load_machine("paper"), load_machine(TRUTH)
    parameters = fit_parameters(CHANGED, paper)
    true = np.log([getattr(truth.x, k) for k in CHANGED])
    design = hs.load_design("A")
    first = Fit([Experiment(_measurement(trace, 0, X_PART), design)], paper, parameters)
    theta0 = fit(first, 0)["theta"]
    hits = []
    for seed in range(1, 51):
        measurement = _measurement(trace, seed, X_PART)
        problem = Fit([Experiment(measurement, design)], paper, parameters)
        problem.start = theta0
        found = fit(problem, 0)
        hits.append([lo <= t <= hi for t, (lo, hi) in zip(true, found["intervals"])])
    coverage = np.mean(hits, axis=0)
    print("coverage of the 95 % intervals:", dict(zip(CHANGED, coverage)))
    assert np.all(coverage >= 0.9), dict(zip(CHANGED, coverage))


def test_nrmse_fit():
    m = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit(m, m) == 100.0
    assert nrmse_fit(m, np.full(4, m.mean())) == pytest.approx(0.0)
    assert math.isnan(nrmse_fit(np.ones(4), np.ones(4)))


@pytest.mark.slow
def test_b_and_v_together_are_warned_about(measured):
    result = identify([measured["rev"]], design="A", fit_names=("B", "V"), global_evaluations=0)
    text = " ".join(result.warnings)
    assert "B/V" in text
    # the two enter only as B/V: the Jacobian is singular, neither is determined
    assert "V: its 95 % interval" in text and "not identifiable" in text
    assert result["V"].interval.startswith("none")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fit", "TQ"], "unknown machine key 'TQ'"),
        (["--fit", "TF", "--bound", "TF=5"], "expected NAME=LOW:HIGH"),
        (["--fit", "TF", "--bound", "TF=8:4"], "0 < LOW < HIGH"),
        (["--fit", "TF", "--bound", "JL=1:2"], "not a fitted parameter"),
        (["--fit", "TF.z"], "the axis must be x or y"),
        (["--fit", "TF", "--units", "ft"], "--units"),
        (["--fit", "TF", "--noise", "q=1"], "--noise"),
    ],
)
def test_bad_options_are_refused(measured, cli, tmp_path, args, message):
    out = tmp_path / "out"
    result = cli(
        "identify", "--data", str(measured["rev"]), "--design", "A", *args, "--out", str(out)
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert not out.exists()


def test_no_design_is_refused(measured, cli):
    result = cli("identify", "--data", str(measured["rev"]))
    assert result.returncode == 2 and "no design" in result.stderr
    held_out = ["--validate", str(measured["circle"])]
    result = cli("identify", "--data", f"{measured['rev']}:A", *held_out)
    assert result.returncode == 2 and "no design" in result.stderr


@pytest.mark.slow
def test_a_start_a_factor_2_off_still_converges(measured):
    far = load_machine(DATA / "far-machine.toml")
    truth = load_machine(TRUTH)
    for key in CHANGED:
        ratio = getattr(far.x, key) / getattr(truth.x, key)
        assert min(ratio, 1 / ratio) == pytest.approx(0.5, rel=0.02)
    result = identify([measured["rev"]], design="A", machine=far)
    for key in CHANGED:
        p, true = result[key], getattr(truth.x, key)
        assert abs(p.value / true - 1) < 0.01 or p.ci95[0] <= true <= p.ci95[1], (key, p)
    assert result.fit_info["dt_check"]["passed"]


@pytest.mark.slow
def test_too_few_values_free_is_warned_as_a_misfit(measured):
    """With only TF free, the wrong thetaD, JL and B of the start leave residuals far
    above the noise: the estimate is biased and the result says so."""
    result = identify([measured["rev"]], design="A", fit_names=("TF",), global_evaluations=0)
    assert result.s2 > 4
    assert any("times the noise" in w and "bias" in w for w in result.warnings)


@pytest.mark.slow
def test_a_trace_with_states_round_trips_with_every_signal_fitted(measured, tmp_path):
    """``evaluate --trace-states`` on the truth machine, noise on each signal: every
    signal is fitted, its noise level found from the data, the truth recovered."""
    from hydroservo.cli import main

    rev = measured["rev"].with_name("rev.nc")
    trace = tmp_path / "states.csv"
    run = ["--contour", str(rev), "--command", str(rev.with_suffix(".csv"))]
    argv = ["evaluate", "--design", "A", "--machine", str(TRUTH), *run, "--trace", str(trace)]
    assert main([*argv, "--trace-states", "--json"]) == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)
    levels = {"x_in": NOISE, "y_in": NOISE, "vx_in_per_s": 1e-4, "vy_in_per_s": 1e-4}
    levels.update({"px_psi": 0.5, "py_psi": 0.5, "ix_ma": 1e-3, "iy_ma": 1e-3})
    rng = np.random.default_rng(5)
    cols = ["t_s", "xc_in", "yc_in", *levels]
    data = [a[c] + (rng.normal(0, levels[c], a.size) if c in levels else 0.0) for c in cols]
    path = tmp_path / "measured.csv"
    np.savetxt(path, np.column_stack(data), delimiter=",", header=",".join(cols), comments="")
    result = identify([path], design="A")
    noise = result.experiments[0]["noise"]
    assert set(noise) == {"x", "y", "vx", "vy", "px", "py", "ix", "iy"}
    for column, level in levels.items():
        assert noise[column.split("_")[0]] == pytest.approx(level, rel=0.1)
    truth = load_machine(TRUTH)
    for key in CHANGED:
        p, true = result[key], getattr(truth.x, key)
        assert abs(p.value / true - 1) < 0.01 or p.ci95[0] <= true <= p.ci95[1], (key, p)
    assert result.s2 == pytest.approx(1.0, abs=0.1)


def test_the_profile_interval_ends_where_the_cost_has_risen_by_the_quantile(measured):
    """With one parameter free the profile is the cost curve itself: its interval ends
    must sit where a direct scan of the chi-square rises by 3.84 s^2."""
    from hydroservo.identify.fit import CHI2_95

    trace = measured["rev"].with_name("rev-trace.csv")
    paper = load_machine(TRUTH)
    m = _measurement(trace, 3)
    noisy = {k: v + np.random.default_rng(9).normal(0, 5e-4, v.size) for k, v in m.signals.items()}
    m = Measurement(m.source, m.t, m.xc, m.yc, noisy, m.lines)
    problem = Fit([Experiment(m, hs.load_design("A"))], paper, fit_parameters(["TF"], paper))
    found = fit(problem, 0)
    theta, s2 = found["theta"], found["s2"] * found["factor"]
    lo, hi = problem.profile_interval(theta, found["cov"], 0, s2)
    base = problem.cost(theta)
    for end in (lo, hi):
        rise = (problem.cost(np.array([end])) - base) / s2
        assert rise == pytest.approx(CHI2_95, rel=0.1)
    assert lo < theta[0] < hi


def test_per_axis_own_designs_and_millimetres_from_the_command_line(measured, cli, tmp_path):
    """``--data FILE:DESIGN`` and ``--per-axis``; the same data in mm with ``--units mm``
    give the same fit."""
    a = np.genfromtxt(measured["rev"], delimiter=",", names=True)
    mm = tmp_path / "rev-mm.csv"
    columns = [a["t_s"], *(25.4 * a[c] for c in ("xc_in", "yc_in", "x_in", "y_in"))]
    np.savetxt(mm, np.column_stack(columns), delimiter=",", header="t,xc,yc,x,y", comments="")
    fits = []
    for data, units in ((f"{measured['rev']}:A", []), (f"{mm}:A", ["--units", "mm"])):
        args = ["--machine", str(TRUTH), "--fit", "TF", "--per-axis"]
        args += ["--global-evaluations", "0", "--json"]
        result = cli("identify", "--data", data, *units, *args)
        assert result.returncode == 0, result.stderr
        found = json.loads(result.stdout)
        assert set(found["parameters"]) == {"TF.x", "TF.y"}
        assert found["experiments"][0]["design"] == hs.load_design("A").as_dict()
        fits.append(found["parameters"]["TF.x"]["value"])
    assert fits[1] == pytest.approx(fits[0], rel=1e-6)
