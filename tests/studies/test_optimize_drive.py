"""optimize on a machine of SI drive axes: the cascade's values tuned under the margins."""

import pytest

import hydroservo as hs
from hydroservo.model import axes
from hydroservo.studies.optimize.space import ParameterSpace

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

CASCADE_GAINS = ("Kv", "Kp", "Tn")  # what the cascade tunes by default (Cascade.LOOP_GAINS)


def test_the_space_of_a_drive_design_is_its_controllers_values():
    start = axes.drive_design(hs.load_machine("ballscrew"))
    space = ParameterSpace.around(start)
    assert space.keys == CASCADE_GAINS and space.dimension == 3
    moved = space.design([0.1, 0.0, -0.1])
    assert moved.x.Kv == pytest.approx(40.0 * 1.1051709, rel=1e-6) and moved.x == moved.y
    assert space.coordinates(moved) == pytest.approx([0.1, 0.0, -0.1])
    with pytest.raises(hs.InputError, match="'ff_velocity' starts at 0"):
        ParameterSpace.around(start, keys=("Kv", "ff_velocity"))
    with pytest.raises(hs.InputError, match="unknown parameter 'K1'"):
        ParameterSpace.around(start, {"K1": (1.0, 10.0)})


@pytest.mark.slow
def test_optimize_lowers_the_index_of_the_ballscrew_within_the_margins(tmp_path):
    result = hs.optimize(None, machine="ballscrew", method="nelder-mead", max_evals=14)
    start = hs.evaluate(None, machine="ballscrew").index
    assert result.success and result.fun < start
    assert set(result.parameters) == set(CASCADE_GAINS)
    margins = hs.margins(result.design, machine="ballscrew")
    assert margins.meets_requirement


@pytest.mark.slow
def test_the_cli_tunes_the_named_parameters(cli, tmp_path):
    out = tmp_path / "run"
    r = cli(
        "optimize",
        "--machine",
        "ballscrew",
        "--out",
        out,
        "--max-evals",
        "8",
        "--method",
        "nelder-mead",
        "--parameters",
        "Kv,Kp",
    )
    assert r.returncode == 0, r
    best = (out / "best.toml").read_text()
    assert "Kv =" in best and "Kp =" in best and "Tn =" not in best
    r = cli("evaluate", "--machine", "ballscrew", "--design", out / "best.toml")
    assert r.returncode == 0 and "index I" in r.stdout
    r = cli("optimize", "--out", out, "--resume", "--max-evals", "10")  # stored settings
    assert r.returncode == 0, r
    assert len((out / "history.jsonl").read_text().splitlines()) == 10
    assert "Tn =" not in (out / "best.toml").read_text()
    r = cli("optimize", "--out", out, "--resume", "--max-evals", "12", "--parameters", "Kv")
    assert r.returncode == 2 and "--parameters differs from the stored run" in r.stderr
    r = cli(
        "optimize",
        "--machine",
        "paper",
        "--out",
        tmp_path / "p",
        "--design",
        "A",
        "--parameters",
        "Kv",
    )
    assert r.returncode == 2 and "--parameters" in r.stderr
