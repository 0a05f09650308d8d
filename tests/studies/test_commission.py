"""Commissioning (measure -> identify -> optimal command) and learning from measured runs
(``anticipate --method learning --measured``) on machines drawn as the acceptance draws
them: the paper's with TF, thetaD, JL and B each off by up to 20 %, 2e-6 in of noise."""

import itertools
import json

import numpy as np
import pytest

from hydroservo.model.design import as_design
from hydroservo.model.machine import load_machine, write_machine
from hydroservo.studies import commission as cm
from hydroservo.studies.anticipate.measured import (
    MeasuredLearningSettings,
    convergence_band,
)
from hydroservo.studies.identify.measurement import Measurement, load_measurement


def test_drawn_machines_are_seeded_and_within_twenty_percent():
    paper = load_machine("paper")
    first, again = cm.drawn_machines(4, seed=3), cm.drawn_machines(4, seed=3)
    assert [m.x.TF for m in first] == [m.x.TF for m in again]
    assert first[0].x.TF != cm.drawn_machines(1, seed=4)[0].x.TF
    for m in first:
        for key in cm.DRAWN_KEYS:
            factor = getattr(m.x, key) / getattr(paper.x, key)
            assert 0.8 <= factor <= 1.2
            assert getattr(m.y, key) == getattr(m.x, key)
        assert m.x.K4 == paper.x.K4  # the others stay


def test_the_proposed_experiments_stay_within_ten_seconds_of_motion():
    motions = cm.proposed_experiments()
    assert {m.kind for m in motions} >= {"reversal"}
    assert sum(m.contour.duration for m in motions) <= 10.0


def test_a_run_written_is_read_back_as_it_was(tmp_path):
    t = np.arange(0.0, 0.5, 1e-3)
    m = Measurement("run.csv", t, np.sin(t), np.cos(t), {"x": np.sin(t) - 1e-4, "y": np.cos(t)}, t)
    back = load_measurement(cm.write_run(m, tmp_path / "run.csv"))
    np.testing.assert_allclose(back.t, t, atol=1e-12)
    np.testing.assert_allclose(back.signals["x"], m.signals["x"], atol=1e-11)
    np.testing.assert_allclose(back.yc, m.yc, atol=1e-11)


def test_the_learning_condition_holds_on_the_model_and_is_reported_for_machines_off_it():
    paper = load_machine("paper")
    design = as_design("B")
    own = convergence_band(paper, design)
    assert own["x"]["band_hz"] > 100 and own["x"]["worst"] < 1
    assert 20 < own["x"]["halving_hz"] < 60  # each run halves the error up to about Q's cut-off
    far = convergence_band(paper, design, machines=cm.drawn_machines(3, seed=1))
    assert 0 < far["x"]["band_hz"] <= own["x"]["band_hz"]


def test_measured_learning_refuses_what_it_cannot_use(cli, tmp_path):
    with pytest.raises(Exception, match="learn"):
        MeasuredLearningSettings(learn="everything")
    run = tmp_path / "run.csv"
    run.write_text("t_s,xc_in,yc_in,x_in,y_in\n0,0,0,0,0\n0.001,0,0,0,0\n")
    out = cli("anticipate", "--method", "optimal", "--measured", run, "--out", tmp_path / "o")
    assert out.returncode == 2 and "--method learning" in out.stderr
    out = cli("anticipate", "--measured", run, "--iterations", "3", "--out", tmp_path / "o")
    assert out.returncode == 2 and "--iterations" in out.stderr
    out = cli("anticipate", "--measured", run, "--learn", "all", "--out", tmp_path / "o")
    assert out.returncode == 2 and "--learn" in out.stderr
    out = cli("anticipate", "--learn", "error", "--out", tmp_path / "o")
    assert out.returncode == 2 and "--measured" in out.stderr


@pytest.mark.slow
def test_commissioning_cuts_and_measured_runs_never_grow(cli, tmp_path):
    """One drawn machine through ``hydroservo commission --machine``, then three measured
    runs, each logged to CSV and handed to ``anticipate --measured``."""
    truth = cm.drawn_machines(1, seed=23)[0]
    real = tmp_path / "real.toml"
    write_machine(truth, real)
    out = tmp_path / "com"
    done = cli("commission", "--design", "B", "--machine", real, "--out", out, "--json")
    assert done.returncode == 0, done
    result = json.loads(done.stdout)
    assert result["on_truth"]["cut_percent"] >= 85
    assert all(abs(e) < 2 for e in result["on_truth"]["identified_error_percent"].values())
    identified = out / "identify" / "machine.toml"
    learn = tmp_path / "learn"
    learn.mkdir()
    (learn / "command.csv").write_bytes((out / "command" / "command.csv").read_bytes())
    from hydroservo.motion.command import load_command

    maxima = []
    for k in range(3):
        command = load_command(learn / "command.csv")
        m, ev = cm.measure(truth, "B", command, seed=k, until=0.9)
        maxima.append(1e3 * ev.max_abs_error)
        run = cm.write_run(m, tmp_path / f"run-{k}.csv")
        step = cli(
            "anticipate",
            "--measured",
            run,
            "--machine",
            identified,
            "--design",
            "B",
            "--out",
            learn,
            "--json",
        )
        assert step.returncode == 0, step
        assert json.loads(step.stdout)["runs"][-1]["command_from"].endswith("command.csv")
    assert all(b - a <= 0.01 for a, b in itertools.pairwise(maxima))
    assert 1 - maxima[-1] / result["on_truth"]["plain_max_mils"] >= 0.85
