"""identify: synthetic measurements made by the tool itself, from a machine with TF,
thetaD, JL and B changed by 20-30 %, plus 2e-6 in of Gaussian noise, are fitted from the
paper's machine as the start."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.machine import load_machine
from hydroservo.studies.identify import identify, nrmse_fit
from hydroservo.studies.identify.fit import Fit, fit
from hydroservo.studies.identify.measurement import Measurement
from hydroservo.studies.identify.model import Experiment
from hydroservo.studies.identify.parameters import fit_parameters

DATA = Path(__file__).parents[1] / "data" / "identify"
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
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    truth, paper = load_machine(TRUTH), load_machine("paper")
    for key in CHANGED:
        true = getattr(truth.x, key)
        assert abs(true / getattr(paper.x, key) - 1) >= 0.2  # the start is 20-30 % off
        p = found["parameters"][key]
        lo, hi = p["ci95"]
        assert abs(p["value"] / true - 1) < 0.01 or lo <= true <= hi, (key, p, true)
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
    assert "V is not determined by these data: its 95 % interval" in text
    assert "no experiment separates B from V" in text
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
    from hydroservo.studies.identify.fit import CHI2_95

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


# -- honest on real data (issue 20) ------------------------------------------------------


def _trace(measured) -> np.ndarray:
    return np.genfromtxt(measured["rev"].with_name("rev-trace.csv"), delimiter=",", names=True)


def _chi2_per_sample(problem: Fit) -> dict[str, float]:
    """Each signal's chi-square per sample at the problem's start."""
    from hydroservo.studies.identify.checks import segments

    r = problem.residuals(problem.start)
    return {name: float(r[part] @ r[part]) / r[part].size for _n, name, part in segments(problem)}


def test_quantised_positions_fit_to_their_resolution_on_both_axes(measured, tmp_path):
    """x in mm to 4 significant figures across 100 mm (0.01 mm below, 0.1 mm above, as
    the Michigan mill's traces keep 3), y on an encoder grid of 1e-4 in: on the truth
    machine both fit to about one noise level a sample, neither weighs nothing."""
    from hydroservo.studies.identify.measurement import load_measurement

    a = _trace(measured)
    x_mm = np.array([float(f"{v:.4g}") for v in 99.9 + 25.4 * a["x_in"]])
    y_in = np.round(a["y_in"] / 1e-4) * 1e-4
    columns = [a["t_s"], 99.9 + 25.4 * a["xc_in"], a["yc_in"], x_mm, y_in]
    path = tmp_path / "quantised.csv"
    header = "t_s,xc_mm,yc_in,x_mm,y_in"
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="")
    with pytest.warns(hs.Notice, match="significant figures"):
        m = load_measurement(path)
    resolution = m.to_dict()["resolution"]
    assert resolution["x"]["significant_figures"] == 4
    assert resolution["x"]["step"] == pytest.approx(0.01 / 25.4)
    assert resolution["x"]["coarsest_step"] == pytest.approx(0.1 / 25.4)
    assert resolution["y"]["step"] == pytest.approx(1e-4)
    truth = load_machine(TRUTH)
    problem = Fit([Experiment(m, hs.load_design("A"))], truth, fit_parameters(["TF"], truth))
    chi2 = _chi2_per_sample(problem)
    assert 0.2 < chi2["x"] < 3 and 0.2 < chi2["y"] < 3, chi2
    # their rounding error is not white where the slide stands: tested against the step
    from hydroservo.studies.identify.checks import whiteness

    checks = whiteness(problem, problem.residuals(problem.start))
    assert [(c["test"], c["white"]) for c in checks] == [("quantisation bound", True)] * 2
    off = _wrong(truth, 3.0)  # KS, TV, alpha 3 times: beyond the rounding
    problem = Fit([Experiment(m, hs.load_design("A"))], off, fit_parameters(["TF"], off))
    assert not any(c["white"] for c in whiteness(problem, problem.residuals(problem.start)))


@pytest.fixture(scope="module")
def chirp(tmp_path_factory):
    """A clean 0.5 s chirp on the truth machine (``evaluate --trace``): y starts creeping
    at its reversal, the backlash taken up on its - side."""
    from hydroservo.cli import main

    work = tmp_path_factory.mktemp("chirp")
    nc = work / "chirp.nc"
    assert main(["experiment", "--kind", "chirp", "--duration", "0.5", "--out", str(nc)]) == 0
    trace = work / "chirp-trace.csv"
    run = ["--contour", str(nc), "--command", str(nc.with_suffix(".csv")), "--trace", str(trace)]
    assert main(["evaluate", "--design", "A", "--machine", str(TRUTH), *run, "--json"]) == 0
    return trace


def test_a_clean_chirp_round_trips_on_the_true_machine(chirp):
    from hydroservo.studies.identify.measurement import load_measurement

    truth = load_machine(TRUTH)
    problem = Fit([Experiment(load_measurement(chirp), hs.load_design("A"))], truth, [])
    e = problem.experiments[0]
    simulated, _ = e.simulate(truth)
    for name in ("x", "y"):  # was 1e-4 in on y: the start on the other side of the backlash
        assert np.abs(simulated[name] - e.measurement.signals[name]).max() < 1e-8


@pytest.mark.slow
def test_fitting_only_jl_to_a_clean_chirp_finds_it_to_its_noise(chirp):
    """Was JL = 0.0235 in [0.0024, 0.12], with y residuals of 1.4e-4 in."""
    from hydroservo.studies.identify.measurement import load_measurement

    truth = load_machine(TRUTH)
    problem = Fit(
        [Experiment(load_measurement(chirp), hs.load_design("A"))],
        truth,
        fit_parameters(["JL"], truth),
    )
    found = fit(problem, 0)
    lo, hi = np.exp(found["intervals"][0])
    assert lo <= truth.x.JL <= hi and hi - lo < 1e-3 * truth.x.JL


@pytest.mark.slow
def test_a_trace_cut_after_a_dwell_starts_where_its_motors_were(tmp_path):
    """After a move and a 2 s dwell, x rests pressing on its load, y's motor still turns
    through the backlash (at +0.55 of thetaD at 2 s, the kernel's own state): the trace
    from there is simulated from that state, not from a centred backlash."""
    from hydroservo.cli import main
    from hydroservo.studies.identify.measurement import load_measurement

    nc = tmp_path / "dwell.nc"
    nc.write_text("G20 G90 G17\nG0 X0 Y0\nG1 X-0.02 Y0.01 F12\nG4 P2\nG1 X0.02 Y-0.01\nM2\n")
    trace = tmp_path / "trace.csv"
    run = ["--contour", str(nc), "--trace", str(trace), "--json"]
    assert main(["evaluate", "--design", "A", "--machine", str(TRUTH), *run]) == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)
    later = a[a["t_s"] >= 2.0]
    cut = tmp_path / "cut.csv"
    columns = [later[c] for c in ("t_s", "xc_in", "yc_in", "x_in", "y_in")]
    header = "t_s,xc_in,yc_in,x_in,y_in"
    np.savetxt(cut, np.column_stack(columns), delimiter=",", header=header, comments="")
    truth = load_machine(TRUTH)
    problem = Fit([Experiment(load_measurement(cut), hs.load_design("A"))], truth, [])
    problem.choose_start_gaps(problem.start, refine=True)  # as identify does, once fitted
    e = problem.experiments[0]
    assert e.starts[0].to_dict()["gap"] == "pressing"
    assert e.starts[1].gap == pytest.approx(0.554, abs=0.02)
    simulated, _ = e.simulate(truth)
    for name in ("x", "y"):  # centred: 1.5e-3 and 7.7e-4 in
        assert np.abs(simulated[name] - e.measurement.signals[name]).max() < 5e-5


def _wrong(machine, factor: float = 1.5):
    """The machine with KS, TV and alpha wrong by ``factor``."""
    change = {k: getattr(machine.x, k) * factor for k in ("KS", "TV", "alpha")}
    return machine.model_copy(update={a: getattr(machine, a).replace(**change) for a in "xy"})


def _noisy(measured, noise: float, seed: int = 7) -> Measurement:
    a = _trace(measured)
    rng = np.random.default_rng(seed)
    signals = {n: a[f"{n}_in"] + rng.normal(0.0, noise, a.size) for n in ("x", "y")}
    return Measurement("noisy", a["t_s"], a["xc_in"], a["yc_in"], signals, np.arange(a.size) + 2)


def test_residuals_of_a_wrong_model_are_not_white_those_of_the_truth_are(measured):
    """KS, TV, alpha 1.5 times too large: at the true B and JL the residuals are about
    the noise (chi-square 1.7 per sample, below the misfit warning's 4) but smooth."""
    from hydroservo.studies.identify.checks import ljung_box, whiteness

    rng = np.random.default_rng(1)
    assert ljung_box(rng.normal(size=4000))[1] > 0.01
    assert ljung_box(np.convolve(rng.normal(size=4000), np.ones(5), "same"))[1] < 1e-6
    m = _noisy(measured, 1e-5)
    truth = load_machine(TRUTH)
    verdicts = {}
    for label, machine in (("truth", truth), ("wrong", _wrong(truth))):
        problem = Fit([Experiment(m, hs.load_design("A"))], machine, fit_parameters(["B"], machine))
        checks = whiteness(problem, problem.residuals(problem.start))
        verdicts[label] = [c["white"] for c in checks]
    assert verdicts == {"truth": [True, True], "wrong": [False, False]}


@pytest.mark.slow
def test_a_wrong_model_whose_intervals_miss_the_truth_is_warned_about(measured):
    """Was "Warnings: None" with B and JL's intervals excluding the truth."""
    m = _noisy(measured, 1e-5)
    truth = load_machine(TRUTH)
    wrong = identify(
        [m], design="A", machine=_wrong(truth), fit_names=("B", "JL"), global_evaluations=0
    )
    assert wrong.s2 < 4  # the chi-square alone would not tell
    missed = [
        k for k in ("B", "JL") if not wrong[k].ci95[0] <= getattr(truth.x, k) <= wrong[k].ci95[1]
    ]
    assert missed  # the bias the warning is about
    assert any("residuals are not the noise" in w for w in wrong.warnings), wrong.warnings
    assert not wrong.to_dict()["residual_checks"]["whiteness"][0]["white"]
    right = identify([m], design="A", machine=truth, fit_names=("B", "JL"), global_evaluations=0)
    assert right.warnings == (), right.warnings
    assert right.residual_checks["cross_validation"]["passed"]


def test_the_stability_check_names_an_unstable_loop():
    from hydroservo.studies.identify.checks import stability_check

    paper = load_machine("paper")
    soft = paper.model_copy(update={a: getattr(paper, a).replace(B=paper.x.B / 10) for a in "xy"})
    assert stability_check(paper, [hs.load_design("A")])["stable"]
    found = stability_check(soft, [hs.load_design("A")])
    assert not found["stable"]
    assert "position loop (rigid shaft)" in " ".join(found["designs"][0]["unstable"])


@pytest.mark.slow
def test_an_identified_machine_with_an_unstable_loop_is_flagged(measured, cli, tmp_path):
    out = tmp_path / "out"
    args = ["--fit", "B", "--bound", "B=5000:20000", "--global-evaluations", "0"]
    result = cli("identify", "--data", measured["rev"], "--design", "A", *args, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "the identified machine is unstable" in result.stdout
    found = json.loads((out / "identify.json").read_text())
    assert found["stable"] is False
    assert not found["stability"]["designs"][0]["stable"]
    assert "UNSTABLE" in load_machine(out / "machine.toml").description
    assert "**UNSTABLE**" in (out / "report.md").read_text()


def test_one_value_pressed_on_its_bound_does_not_stop_the_global_stage(tmp_path):
    """cma 4.6 raised ValueError ("not yet initialized") in one dimension there."""
    t = np.arange(300) * 1e-3
    xc = 0.4 * t
    m = Measurement("ramp", t, xc, 0 * t, {"x": xc.copy(), "y": 0 * t}, np.arange(300) + 2)
    paper = load_machine("paper")
    problem = Fit([Experiment(m, hs.load_design("A"))], paper, fit_parameters(["TF"], paper))
    theta, _cost = problem.global_start(24, 0)
    assert theta[0] == pytest.approx(problem.low[0], abs=0.05)  # no lag: as little TF as allowed


def test_a_bad_seed_and_a_measurement_of_constants_are_refused_without_warnings(measured):
    from hydroservo.errors import InputError

    with pytest.raises(InputError, match="seed: must be a whole number from 0"):
        identify([measured["rev"]], design="A", seed=-3)
    t = np.arange(50) * 1e-3
    still = {"x": np.full(50, 0.5), "y": np.full(50, 0.2)}
    m = Measurement("still", t, np.full(50, 0.5), np.full(50, 0.2), still, np.arange(50) + 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match="nothing to fit"):
            identify([m], design="A", fit_names=("TF",), global_evaluations=0)


def test_cross_validation_fails_when_the_held_out_part_is_not_predicted(measured):
    """A slide whose sensor drifts by 5 noise levels over the last third: the fit of the
    first two-thirds predicts the rest far worse than chance allows; without the drift,
    the held-out part is predicted as well as the fitted one."""
    from hydroservo.studies.identify.checks import cross_validation

    truth = load_machine(TRUTH)
    ratios = {}
    for drift in (0.0, 5 * 1e-5):
        m = _noisy(measured, 1e-5)
        late = m.t > (2 / 3) * m.duration
        m.signals["y"][late] += drift * (m.t[late] - m.t[late][0]) / (m.duration / 3)
        problem = Fit([Experiment(m, hs.load_design("A"))], truth, fit_parameters(["B"], truth))
        r = problem.residuals(problem.start)
        found = cross_validation(problem, problem.start, r, problem.jacobian(problem.start), 1.0)
        assert found["applicable"], found
        ratios[drift] = (found["ratio"], found["passed"])
    assert ratios[0.0][1] and not ratios[5e-5][1], ratios
