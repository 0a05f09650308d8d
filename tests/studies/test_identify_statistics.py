"""What a record says directly, beside the identification: the data's own following lag
(studies/identify/lag.py), the record's information limit and the values it cannot
determine (information.py), and block-bootstrap intervals (bootstrap.py).

The lag and the bootstrap are tried on records made here without a kernel (a
first-order lag of a known time constant; an exponential with correlated noise); the
rest on the paper's kernel, which is cheap."""

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.signal import lfilter

from hydroservo.studies.identify import identify
from hydroservo.studies.identify.bootstrap import block_bootstrap, block_length
from hydroservo.studies.identify.information import (
    determinability,
    information_limit,
    weak_directions,
)
from hydroservo.studies.identify.lag import Z_95, following_lag, lag_comparison
from hydroservo.studies.identify.measurement import Measurement

DATA = Path(__file__).parents[1] / "data" / "identify"
TRUTH = DATA / "truth-machine.toml"
FINE = 1e-3  # s: the step the synthetic records are made at
TAU = 0.02  # s: their time constant


def _rounded(values: np.ndarray, figures: int) -> np.ndarray:
    """Values kept to a number of significant figures, as the Michigan mill logs them."""
    exponent = np.floor(np.log10(np.abs(values)))
    scale = 10.0 ** (exponent - figures + 1)
    return np.round(values / scale) * scale


def _lagged_record(period: float, seed: int, seconds: float = 100.0):
    """A command of moves at random speeds either way with dwells, around 150 mm, and a
    position following it through a first-order lag of ``TAU`` (made at ``FINE``:
    ``x[i] = a x[i-1] + (1 - a) xc[i-1]``, whose steady lag is ``FINE / (1 - a)``),
    sampled every ``period``. Returns t, xc, x and the true lag."""
    rng = np.random.default_rng(seed)
    n = int(seconds / FINE)
    v = np.zeros(n)
    k, place = 0, 150.0
    while k < n:
        length = int(rng.uniform(1.0, 4.0) / FINE)
        speed = rng.uniform(1.5, 10.0) if rng.random() < 0.75 else 0.0
        toward = -np.sign(place - 150.0) if abs(place - 150.0) > 30.0 else rng.choice([-1, 1])
        v[k : k + length] = toward * speed  # staying within 110 .. 190 mm
        place += toward * speed * min(length, n - k) * FINE
        k += length
    xc = 150.0 + np.cumsum(v) * FINE
    a = math.exp(-FINE / TAU)
    x = lfilter([0.0, 1.0 - a], [1.0, -a], xc, zi=[a * xc[0]])[0]
    step = round(period / FINE)
    t = np.arange(n)[::step] * FINE
    return t, xc[::step], x[::step], FINE / (1.0 - a)


def test_a_coarse_records_lag_is_found_within_its_interval_of_the_truth():
    """100 ms rows with the positions kept to 3 significant figures in mm (1 mm steps
    here, 13 times the following error at 6 mm/s): the lag from the data covers the
    truth in at least 85 % of the seeds (95 % intervals)."""
    covered, errors = [], []
    for seed in range(20):
        t, xc, x, truth = _lagged_record(0.1, seed)
        xc, x = _rounded(xc, 3), _rounded(x, 3)
        estimate = following_lag(t, xc, x, np.full(t.size, 1.0), 1.0 / math.sqrt(12))
        lo, hi = estimate.ci95
        covered.append(lo <= truth <= hi)
        errors.append((estimate.lag_s - truth) / estimate.sd_s)
        assert estimate.samples > 200 and estimate.sd_s < 0.01
    assert np.mean(covered) >= 0.85, (np.mean(covered), errors)


def test_a_fine_records_lag_is_found_to_its_noise():
    """1 kHz rows with 1 um of noise: the lag is found to a few microseconds, within its
    interval of the truth; without its settling the first rows after every change of
    speed would bias it far beyond."""
    rng = np.random.default_rng(3)
    t, xc, x, truth = _lagged_record(FINE, 3, seconds=30.0)
    x = x + rng.normal(0.0, 1e-3, x.size)
    estimate = following_lag(t, xc, x, np.zeros(t.size), 1e-3)
    lo, hi = estimate.ci95
    assert lo <= truth <= hi, (estimate, truth)
    assert estimate.sd_s < 5e-6
    assert estimate.settle_s >= 8 * TAU  # settled for eight lags


def test_the_model_lag_is_compared_with_the_data_and_a_wrong_one_disagrees():
    t, xc, x, truth = _lagged_record(0.01, 5, seconds=40.0)
    rng = np.random.default_rng(5)
    measured = x + rng.normal(0.0, 1e-3, x.size)
    steps = np.zeros(t.size)
    same = lag_comparison(t, xc, measured, x, steps, 1e-3)
    assert same["agrees"] and same["model"]["lag_s"] == pytest.approx(truth, rel=1e-3)
    _t, _xc, slower, _truth = _lagged_record(0.01, 5, seconds=40.0)
    wrong = lag_comparison(t, xc, measured, xc - 1.1 * (xc - slower), steps, 1e-3)
    assert not wrong["agrees"] and wrong["model"]["lag_s"] == pytest.approx(1.1 * truth, 1e-3)
    still = lag_comparison(t, np.full(t.size, 150.0), measured, x, steps, 1e-3)
    assert "model" not in still and "steadily" in still["reason"]


def test_a_100_ms_record_states_its_nyquist_frequency_and_the_modes_above_it():
    t, xc, x, _truth = _lagged_record(0.1, 1, seconds=60.0)
    xc, x = xc / 25.4, _rounded(x, 3) / 25.4
    m = Measurement("coarse.csv", t, xc, np.full(t.size, 1.0), {"x": x}, np.arange(t.size))
    sigma = np.full(t.size, (1.0 / 25.4) / math.sqrt(12))
    problem = SimpleNamespace(
        experiments=[SimpleNamespace(measurement=m)],
        masks=[{"x": np.ones(t.size, dtype=bool)}],
        sigmas=[{"x": sigma}],
    )
    data = following_lag(t, xc, x, np.zeros(t.size), sigma)
    modes = [{"frequency_hz": 40.0, "damping": 0.3}, {"frequency_hz": 2.0, "damping": 0.9}]
    limit = information_limit(problem, 0, {"x": {"data": data.to_dict()}}, modes)
    assert limit["nyquist_hz"] == pytest.approx(5.0)
    assert [mode["visible"] for mode in limit["modes"]] == [False, True]
    assert "up to 5 Hz (Nyquist)" in limit["statement"] and "modes at 40 Hz" in limit["statement"]
    axis = limit["axes"]["x"]
    assert axis["lag_resolution_s"] == pytest.approx(Z_95 * data.sd_s)
    # beyond its lag, a time constant shows as tau^2 times the acceleration: on 1 mm
    # rounding at these accelerations, not below a few tenths of a second
    assert 1 / (2 * math.pi * 5.0) <= axis["shortest_time_constant_s"] < 2.0


def _decay(theta, t):
    return np.exp(theta[0]) * np.exp(-t / np.exp(theta[1]))


def test_block_bootstrap_intervals_cover_the_truth_at_about_their_level():
    """An exponential decay with AR(1) noise (rho 0.7): the block bootstrap's 95 %
    intervals (40 refits each, two chord steps) cover the truth in 85-100 % of 60 seeds;
    residuals resampled one at a time (blocks of 1) would be too narrow for this noise."""
    t = np.linspace(0.0, 5.0, 400)
    truth = np.log([2.0, 1.5])
    hits, narrow = [], []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        white = rng.normal(0.0, 0.05, t.size)
        noise = lfilter([math.sqrt(1 - 0.49)], [1.0, -0.7], white)
        y = _decay(truth, t) + noise

        def residuals(theta, y=y):
            return (_decay(theta, t) - y) / 0.05

        found = least_squares(residuals, np.log([1.0, 1.0]))
        common = (found.x, found.fun, found.jac, [slice(0, t.size)], np.full(2, -5.0))
        out = block_bootstrap(residuals, *common, np.full(2, 5.0), 40, seed)
        hits.append([lo <= v <= hi for v, (lo, hi) in zip(truth, out["ci95"])])
        assert out["block_lengths"][0] > 3 and out["simulations"] == 80
        sd = np.sqrt(np.diag(np.linalg.inv(found.jac.T @ found.jac)))
        narrow.append(np.array(out["sd"]) / sd)
    coverage = np.mean(hits, axis=0)
    assert np.all((coverage >= 0.85) & (coverage <= 1.0)), coverage
    # the blocks carry the correlation: wider than the white-noise Jacobian interval
    assert np.median(narrow) > 1.5


def test_block_length_follows_the_correlation():
    rng = np.random.default_rng(0)
    white = rng.normal(size=2000)
    assert block_length(white) <= 2
    assert block_length(lfilter([1.0], [1.0, -0.9], white)) >= 20


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """A reversal experiment run on the truth machine, its rows every 20 ms (Nyquist 25
    Hz, far below the machine's shaft mode) and its positions logged to 2e-4 in."""
    from hydroservo.cli import main

    work = tmp_path_factory.mktemp("coarse")
    rev = work / "rev.nc"
    args = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
    assert main(["experiment", *args, "--out", str(rev)]) == 0
    trace = work / "trace.csv"
    run = ["--contour", str(rev), "--command", str(rev.with_suffix(".csv"))]
    argv = ["evaluate", "--design", "A", "--machine", str(TRUTH), *run, "--trace", str(trace)]
    assert main([*argv, "--json"]) == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)[::100]
    rng = np.random.default_rng(7)
    signals = {
        axis: np.round((a[f"{axis}_in"] + rng.normal(0.0, 2e-6, a.size)) / 2e-4) * 2e-4
        for axis in ("x", "y")
    }
    return Measurement("rev-20ms", a["t_s"], a["xc_in"], a["yc_in"], signals, np.arange(a.size))


@pytest.mark.slow
def test_a_value_the_record_cannot_see_is_flagged_with_the_experiment_that_would(coarse, tmp_path):
    """The shaft spring KS sets a mode far above the 25 Hz the record resolves: it is
    reported as not determined, below the noise, with a chirp toward its mode logged
    fast enough; TF, which the reversals show, is determined. The bootstrap's interval
    stands beside the Jacobian's in the report and the JSON."""
    result = identify(
        [coarse], "A", TRUTH, fit_names=["TF", "KS"], global_evaluations=0, bootstrap=6
    )
    entries = {e["name"]: e for e in result.information["parameters"]}
    assert entries["TF"]["determined"] and not entries["KS"]["determined"]
    assert entries["KS"]["reason"] == "below the noise"
    line = next(w for w in result.warnings if w.startswith("KS is not determined"))
    assert "hydroservo experiment --kind chirp --frequencies" in line and "logged at" in line
    limit = result.experiments[0]["information_limit"]
    assert limit["nyquist_hz"] == pytest.approx(25.0)
    assert any(not mode["visible"] for mode in limit["modes"])
    lo, hi = result["TF"].bootstrap_ci95
    assert lo < result["TF"].value < hi and hi / lo < 1.2
    lo, hi = result["KS"].bootstrap_ci95  # as wide as the data leave it: to a bound
    ks = result["KS"]
    assert ks.low <= lo and hi <= ks.high
    assert hi == pytest.approx(ks.high, rel=1e-9) or lo == pytest.approx(ks.low, rel=1e-9)
    assert hi / lo > 2.0  # many times TF's (under 1.2)
    assert result.bootstrap["simulations"] == 12
    data = json.loads(json.dumps(result.to_dict()))
    assert data["parameters"]["TF"]["bootstrap_ci95"][0] < result["TF"].value
    assert set(data["experiments"][0]["following_lag"]) == {"x", "y"}
    assert data["experiments"][0]["residual_over_noise_floor"]["x"] > 0
    result.save(tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "bootstrap (6 refits, normal)" in report
    assert "Information limit: rows every 20 ms" in report
    assert "## What these data determine" in report


def test_a_value_without_sensitivity_is_flagged_below_the_noise_and_a_correlated_one_named():
    """The determinability from a fit's Jacobian alone: a column of almost nothing (a
    value the data do not see), and two columns nearly alike (values the data see only
    together)."""
    rng = np.random.default_rng(1)
    base = rng.normal(size=(500, 3))
    jacobian = np.column_stack([base[:, 0], 1e-3 * base[:, 1], base[:, 0] + 1e-2 * base[:, 2]])
    cov = np.linalg.pinv(jacobian.T @ jacobian)
    found = {"theta": np.zeros(3), "jacobian": jacobian, "cov": cov, "s2": 1.0, "factor": 1.0}
    names = ["TF", "KS", "JL"]
    parameters = [SimpleNamespace(name=n, key=n) for n in names]
    sd = np.sqrt(np.diag(cov))
    estimates = [
        SimpleNamespace(value=1.0, ci95=(math.exp(-Z_95 * s), math.exp(Z_95 * s))) for s in sd
    ]
    m = Measurement("m", np.arange(10) * 0.1, np.zeros(10), np.zeros(10), {}, np.arange(10))
    problem = SimpleNamespace(
        parameters=parameters,
        experiments=[SimpleNamespace(measurement=m)],
        machine=SimpleNamespace(drive=False, name="paper"),
    )
    entries = {e["name"]: e for e in determinability(problem, found, estimates, [])}
    assert entries["KS"]["reason"] == "below the noise"
    assert "--kind chirp" in entries["KS"]["line"]
    assert entries["TF"]["reason"] == "correlated with JL"
    assert "--kind reversal" in entries["TF"]["line"]
    assert entries["TF"]["sensitivity"] == pytest.approx(math.log(2) * np.linalg.norm(base[:, 0]))
    directions = weak_directions(found, names)["weak_directions"]
    assert len(directions) == 2


@pytest.mark.parametrize("value", ["-1", "2001", "x"])
def test_a_bad_bootstrap_count_is_refused(cli, value):
    result = cli("identify", "--data", str(TRUTH), "--bootstrap", value)
    assert result.returncode == 2
    assert "--bootstrap" in result.stderr


def test_a_jacobian_interval_beyond_a_floats_range_ends_at_infinity():
    from hydroservo.studies.identify import _estimates

    parameter = SimpleNamespace(name="KS", start=1.0, low=0.1, high=10.0, unit="")
    found = {"cov": np.array([[1e6]]), "intervals": [(-2.3, 2.3)], "methods": ["jacobian"]}
    (estimate,) = _estimates([parameter], np.zeros(1), found)
    assert estimate.jacobian_ci95 == (0.0, math.inf)
