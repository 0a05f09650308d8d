"""identify -> uncertainty.toml -> montecarlo (issue 23): the file identify writes is read
by montecarlo as it is, and the machines drawn carry the fitted spread and correlation."""

import json

import numpy as np
import pytest

from hydroservo.model.machine import load_machine
from hydroservo.studies.uncertainty import load_uncertainty

# the paper's kernel runs here (experiment, evaluate, identify, montecarlo)
pytestmark = pytest.mark.slow


def test_identify_writes_the_file_montecarlo_reads(cli, tmp_path):
    """A short reversal experiment on the truth machine, made noisy, fitted per axis; the
    montecarlo run on its uncertainty.toml draws what the file says."""
    from pathlib import Path

    truth = Path(__file__).parents[1] / "data" / "identify" / "truth-machine.toml"
    rev = tmp_path / "rev.nc"
    args = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
    assert cli("experiment", *args, "--out", rev).returncode == 0
    trace = tmp_path / "trace.csv"
    run = ["--contour", rev, "--command", rev.with_suffix(".csv"), "--trace", trace]
    assert cli("evaluate", "--design", "A", "--machine", truth, *run, "--json").returncode == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)
    rng = np.random.default_rng(3)
    measured = tmp_path / "measured.csv"
    columns = [a["t_s"], a["xc_in"], a["yc_in"]]
    columns += [a[c] + rng.normal(0.0, 2e-6, a.size) for c in ("x_in", "y_in")]
    np.savetxt(measured, np.column_stack(columns), delimiter=",", header="t,xc,yc,x,y", comments="")

    out = tmp_path / "identified"
    fit = ["--fit", "TF,thetaD,JL", "--per-axis", "--global-evaluations", "0"]
    result = cli("identify", "--data", measured, "--design", "A", *fit, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "uncertainty.toml" in result.stdout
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
