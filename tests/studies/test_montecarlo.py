"""Robust design and scale-out: uncertainty files, Monte Carlo, sensitivity, robust optimum."""

import json
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from conftest import run_cli as cli
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.simulation.batch import BatchRunner, evaluate_batch
from hydroservo.studies.montecarlo import MonteCarloResult, montecarlo
from hydroservo.studies.robust import RobustSimulation
from hydroservo.studies.sensitivity import SensitivityResult, sensitivity
from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

ROOT = Path(__file__).resolve().parents[2]
SPREAD = ROOT / "examples" / "uncertainty-10pct.toml"


@pytest.mark.parametrize(
    "text, message",
    [
        ('[Q9]\ndistribution = "normal"\nstd = 1\n', "unknown parameter 'Q9'"),
        ('[JL]\ndistribution = "normal"\nstd = -0.1\n', "JL"),
        (
            '[JL]\ndistribution = "uniform"\nlower = 0.02\nupper = 0.01\n',
            "lower bound 0.02 is above upper",
        ),
        ('[JL]\ndistribution = "gamma"\nstd = 1\n', "JL"),
        ('[JL]\ndistribution = "normal"\n', "needs std"),
        ('[JL]\ndistribution = "normal"\nstd = 0.1\nmode = 3\n', "unknown key 'mode'"),
    ],
)
def test_bad_uncertainty_files(tmp_path, text, message):
    path = tmp_path / "u.toml"
    path.write_text(text)
    with pytest.raises(hs.InputError, match=message):
        load_uncertainty(path)
    result = cli("montecarlo", "--design", "B", "--uncertainty", str(path), "--samples", "5")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "u.toml" in result.stderr


def test_sampling_is_reproducible_and_follows_the_distribution():
    spread = load_uncertainty(SPREAD)
    machine = hs.load_machine()
    a, b = spread.sample(machine, 2000, 5), spread.sample(machine, 2000, 5)
    assert a == b
    jl = np.array([s["x"]["JL"] for s in a])
    assert jl.mean() == pytest.approx(machine.x.JL, rel=0.01)
    assert jl.std() == pytest.approx(0.1 * machine.x.JL, rel=0.05)
    assert all(s["x"] == s["y"] for s in a)  # the same draw on both axes


def test_batch_is_the_same_on_one_and_two_workers():
    machine = hs.load_machine()
    machines = sample_machines(machine, load_uncertainty(SPREAD).sample(machine, 40, 2))
    tasks = [(hs.load_design("B"), m) for m in machines]
    sim = hs.Simulation()
    assert evaluate_batch(tasks, sim, workers=1) == evaluate_batch(tasks, sim, workers=2)


@pytest.mark.slow
def test_montecarlo_json_and_dask_local_give_identical_numbers(tmp_path):
    base = [
        "montecarlo",
        "--design",
        "B",
        "--uncertainty",
        str(SPREAD),
        "--samples",
        "40",
        "--seed",
        "9",
        "--json",
    ]
    pool = cli(*base)
    assert pool.returncode == 0, pool.stderr
    stats = json.loads(pool.stdout)
    assert set(stats["index"]) >= {"mean", "std", "p50", "p90", "max", "diverged"}
    dask = cli(*base, "--scheduler", "local")
    assert dask.returncode == 0, dask.stderr
    assert json.loads(dask.stdout) == stats


@pytest.mark.slow
def test_montecarlo_resumes_without_repeating(tmp_path):
    spread = load_uncertainty(SPREAD)
    sim = hs.Simulation()
    whole = montecarlo(hs.load_design("B"), spread, 30, 4, sim, tmp_path / "a")
    lines = (tmp_path / "a" / "samples.jsonl").read_text().splitlines()
    (tmp_path / "a" / "samples.jsonl").write_text("\n".join(lines[:12]) + "\n" + lines[12][:20])
    with pytest.raises(hs.InputError, match="use --resume"):  # not without asking
        montecarlo(hs.load_design("B"), spread, 30, 4, sim, tmp_path / "a")
    seen = []
    again = montecarlo(
        hs.load_design("B"), spread, 30, 4, sim, tmp_path / "a", resume=True, progress=seen.append
    )
    assert seen[0].done == 12 and seen[0].item is None  # where it resumed
    assert [e.done for e in seen[1:]] == list(range(13, 31))
    assert all(e.total == 30 and e.stage == "samples" for e in seen)
    assert again.statistics == whole.statistics
    assert again.results == whole.results


def test_montecarlo_result_round_trips_and_plots(tmp_path):
    from matplotlib.figure import Figure

    result = montecarlo("B", SPREAD, 12, 3, out=tmp_path / "mc", workers=1)
    data = json.loads(json.dumps(result.to_dict()))
    assert MonteCarloResult.from_dict(data) == result
    assert MonteCarloResult.load(tmp_path / "mc") == result
    assert json.loads((tmp_path / "mc" / "summary.json").read_text()) == result.statistics
    assert (tmp_path / "mc" / "histograms.png").stat().st_size > 5000
    axes = Figure().subplots(1, 2)
    drawn = result.plot(ax=axes)
    heights = sum(patch.get_height() for patch in drawn.artists[:40])  # the index histogram
    assert heights == result.statistics["completed"] == result.index_values().size
    assert "\n" not in repr(result) and len(repr(result)) < 200


def test_diverging_samples_are_counted_not_dropped(tmp_path):
    path = tmp_path / "flow.toml"
    path.write_text('[SQ]\ndistribution = "uniform"\nlower = 0.5\nupper = 40.0\n')
    result = montecarlo(hs.load_design("B"), load_uncertainty(path), 30, 1, hs.Simulation())
    stats = result.statistics
    assert stats["samples"] == 30 and 0 < stats["diverged"] < 30
    assert stats["index"]["diverged"] == stats["diverged"]
    assert stats["completed"] + stats["diverged"] == 30


@pytest.fixture(scope="module")
def sensitivity_b():
    return sensitivity("B")


def test_sensitivity_values_are_the_central_differences_of_the_index(sensitivity_b):
    result = sensitivity_b
    design, paper = hs.load_design("B"), hs.load_machine("paper")
    base = hs.evaluate(design).index
    assert result.base[0] == base
    # K1 (design) and JL (machine), each from two independent evaluations at +-1 %
    up = hs.evaluate({**design.as_dict(), "K1": design.K1 * 1.01}).index
    down = hs.evaluate({**design.as_dict(), "K1": design.K1 * 0.99}).index
    assert result.of("K1") == pytest.approx((up - down) / 0.02 / base, rel=1e-9)
    up = hs.evaluate(design, machine=paper.scaled("JL", 1.01)).index
    down = hs.evaluate(design, machine=paper.scaled("JL", 0.99)).index
    assert result.of("JL") == pytest.approx((up - down) / 0.02 / base, rel=1e-9)
    # a derivative, not noise: for the parameters that matter (|s| ~ 0.4-1, unlike K1's
    # -0.015) a step of +-0.5 % gives the same slope within 2 %
    half_up = hs.evaluate({**design.as_dict(), "Lm": design.Lm * 1.005}).index
    half_down = hs.evaluate({**design.as_dict(), "Lm": design.Lm * 0.995}).index
    assert result.of("Lm") == pytest.approx((half_up - half_down) / 0.01 / base, rel=0.02)
    half_up = hs.evaluate(design, machine=paper.scaled("TF", 1.005)).index
    half_down = hs.evaluate(design, machine=paper.scaled("TF", 0.995)).index
    assert result.of("TF") == pytest.approx((half_up - half_down) / 0.01 / base, rel=0.02)
    by_name = {r["parameter"]: r["values"][0] for r in result.rows}
    assert by_name["TF"] > 0 and by_name["thetaD"] > 0  # more friction, backlash: worse
    assert set(by_name) >= set(hs.DESIGN_KEYS) | {"JL", "B", "V"}
    values = [abs(r["values"][0] or 0.0) for r in result.rows]
    assert values == sorted(values, reverse=True)


def test_sensitivity_result_round_trips_and_draws_a_tornado(sensitivity_b, tmp_path):
    from matplotlib.figure import Figure

    result = sensitivity_b
    data = json.loads(json.dumps(result.to_dict()))
    assert SensitivityResult.from_dict(data) == result
    written = result.save(tmp_path)
    assert SensitivityResult.load(tmp_path) == result
    assert (tmp_path / "tornado.png").stat().st_size > 5000 and len(written) == 2
    drawn = result.plot(ax=Figure().subplots(), top=5)
    widths = [bar.get_width() for bar in drawn.artists]
    assert widths == [r["values"][0] for r in result.rows[:5]][::-1]
    assert "\n" not in repr(result)


def test_sensitivity_cli_takes_dt_and_out(cli, tmp_path):
    run = cli("sensitivity", "--design", "A", "--dt", "4e-4", "--out", tmp_path / "s", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["setup"]["dt"] == 4e-4
    assert data["dt_check"]["dt"] == 4e-4 and data["dt_check"]["passed"] is True
    assert data == json.loads((tmp_path / "s" / "sensitivity.json").read_text())


@pytest.mark.slow
def test_robust_optimum_beats_b_on_fresh_samples():
    """p90 of the index over 16 sampled machines (common random numbers), from design B,
    with the margins B itself meets (phase margin 44.76 deg by our computation: 44 required).
    (16 machines and 100 evaluations reach the p90 on the fresh machines that 32 and 300
    reach, 0.0826 against B's 0.0837, in a fifth of the time.)"""
    sim = hs.Simulation()
    spread = load_uncertainty(SPREAD)
    train = sample_machines(sim.machine, spread.sample(sim.machine, 16, 11))
    fresh = sample_machines(sim.machine, spread.sample(sim.machine, 300, 12))
    with BatchRunner(sim, workers=2) as run:
        result = hs.optimize(
            "B",
            method="nelder-mead",
            max_evals=100,
            stability=StabilityRequirement(6.0, 44.0),
            simulation=RobustSimulation(sim, train, "p90", run),
        )
        assert result.success
        b = RobustSimulation(sim, fresh, "p90", run).run(hs.load_design("B")).index
        robust = RobustSimulation(sim, fresh, "p90", run).run(result.design).index
    assert robust < b
