"""identify -> uncertainty.toml -> montecarlo, optimize (robust) and anticipate
--robust-machines (issue 23): the file identify writes is read by each command as it is,
as a user hands it over, and the machines each draws carry the fitted spread and
correlation."""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from hydroservo.model.machine import load_machine
from hydroservo.studies.uncertainty import load_uncertainty

# the paper's kernel runs here (experiment, evaluate, identify, montecarlo, optimize,
# anticipate)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """identify --out on a short reversal experiment run on the truth machine and made
    noisy, fitted per axis: the folder (machine.toml, uncertainty.toml, identify.json)."""
    tmp_path = tmp_path_factory.mktemp("identified")
    truth = Path(__file__).parents[1] / "data" / "identify" / "truth-machine.toml"
    rev = tmp_path / "rev.nc"
    args = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
    assert run_cli("experiment", *args, "--out", rev).returncode == 0
    trace = tmp_path / "trace.csv"
    run = ["--contour", rev, "--command", rev.with_suffix(".csv"), "--trace", trace]
    assert run_cli("evaluate", "--design", "A", "--machine", truth, *run, "--json").returncode == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)
    rng = np.random.default_rng(3)
    measured = tmp_path / "measured.csv"
    columns = [a["t_s"], a["xc_in"], a["yc_in"]]
    columns += [a[c] + rng.normal(0.0, 2e-6, a.size) for c in ("x_in", "y_in")]
    np.savetxt(measured, np.column_stack(columns), delimiter=",", header="t,xc,yc,x,y", comments="")
    out = tmp_path / "identified"
    fit = ["--fit", "TF,thetaD,JL", "--per-axis", "--global-evaluations", "0"]
    result = run_cli("identify", "--data", measured, "--design", "A", *fit, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "uncertainty.toml" in result.stdout
    return out


def test_identify_writes_the_file_montecarlo_reads(cli, identified, tmp_path):
    """The file holds the fit's values, per axis, and its correlation; the montecarlo run
    on it draws what the file says."""
    out = identified
    found = json.loads((out / "identify.json").read_text())
    spread = load_uncertainty(out / "uncertainty.toml")
    assert list(spread.parameters) == list(found["parameters"])
    assert set(spread.parameters) == {f"{k}.{a}" for k in ("TF", "thetaD", "JL") for a in "xy"}
    for name, dist in spread.parameters.items():
        assert dist.median == found["parameters"][name]["value"]
    names = found["correlation"]["names"]
    i, j = names.index("TF.x"), names.index("JL.x")
    assert spread.correlation.of(["TF.x", "JL.x"])[0, 1] == pytest.approx(
        found["correlation"]["matrix"][i][j]
    )

    mc = tmp_path / "mc"
    argv = ["--design", "A", "--machine", out / "machine.toml", "--samples", "3", "--seed", "4"]
    argv += ["--uncertainty", out / "uncertainty.toml", "--out", mc, "--json"]
    result = cli("montecarlo", *argv)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["completed"] == 3
    drawn = [json.loads(line)["machine"] for line in (mc / "samples.jsonl").open()]
    expected = spread.sample(load_machine(out / "machine.toml"), 3, 4)
    assert sorted(drawn, key=str) == sorted(expected, key=str)
    assert all(d["x"]["TF"] != d["y"]["TF"] for d in drawn)  # each axis its own value


def test_robust_optimize_reads_the_file(cli, identified, tmp_path):
    """optimize --uncertainty on identify's file: the robust value of the first design
    evaluated (the start, A) is the p90 of A's index over the machines drawn from the
    file (seed 0), each run here."""
    from hydroservo.model.design import as_design
    from hydroservo.simulation.run import Simulation
    from hydroservo.studies.robust import robust_statistic
    from hydroservo.studies.uncertainty import sample_machines

    spread_file, machine_file = identified / "uncertainty.toml", identified / "machine.toml"
    argv = ["--design", "A", "--machine", machine_file, "--method", "nelder-mead"]
    argv += ["--max-evals", "7", "--uncertainty", spread_file, "--robust-samples", "2"]
    result = cli("optimize", *argv, "--out", tmp_path / "opt")
    assert result.returncode == 0, result.stderr
    settings = json.loads((tmp_path / "opt" / "run.json").read_text())["settings"]
    assert settings["uncertainty"] == str(spread_file.resolve())
    assert settings["robust_samples"] == 2 and settings["statistic"] == "p90"
    first = json.loads((tmp_path / "opt" / "history.jsonl").open().readline())
    machine = load_machine(machine_file)
    drawn = sample_machines(machine, load_uncertainty(spread_file).sample(machine, 2, 0))
    indices = [Simulation(m).run(as_design("A")).index for m in drawn]
    assert len(set(indices)) == 2  # the drawn machines differ
    assert first["value"] == pytest.approx(robust_statistic(np.array(indices), "p90"), rel=1e-9)


def test_anticipate_robust_machines_read_the_file(cli, identified, tmp_path):
    """anticipate --robust-machines on identify's file: the machines it optimizes on are
    those drawn from the file (random sampling, seed 4), each axis's values its own."""
    spread_file, machine_file = identified / "uncertainty.toml", identified / "machine.toml"
    argv = ["--design", "A", "--machine", machine_file, "--method", "optimal"]
    argv += ["--iterations", "1", "--robust-machines", "2", "--sampling", "random"]
    argv += ["--seed", "4", "--uncertainty", spread_file, "--no-robust"]
    result = cli("anticipate", *argv, "--out", tmp_path / "ant")
    assert result.returncode == 0, result.stderr
    assert "optimized together with 2 sampled machines" in result.stdout
    found = json.loads((tmp_path / "ant" / "result.json").read_text())
    assert found["settings"]["uncertainty"] == str(spread_file)
    rows = found["details"]["sampled_machines"]
    assert [r["machine"] for r in rows] == ["nominal", "sample 1", "sample 2"]
    machine = load_machine(machine_file)
    expected = load_uncertainty(spread_file).sample(machine, 2, 4)
    for row, values in zip(rows[1:], expected):
        assert set(row["factors"]) == {"TF", "thetaD", "JL"}
        for key, factor in row["factors"].items():
            assert factor == pytest.approx(values["x"][key] / getattr(machine.x, key), rel=1e-12)
    assert all(r["max_error_cut_percent"] > 0 for r in rows)
