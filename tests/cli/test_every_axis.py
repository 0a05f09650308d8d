"""Every capability on every axis (issue 22): each command of the list run in this process
on each plant under each of its controllers (the paper's servo; the ball screw and the
linear motor under the cascade and LinuxCNC's PID; the press cylinder under p_ff), each
finishing with a sensible result: exit status 0 and its key figure finite and plausible.

Short runs: the paper's contour (under a second), a handful of evaluations and samples.
What cannot make physical sense (a cylinder under the cascade, ...) is refused when the
machine file is read (tests/model/test_axes.py)."""

import json
import math

import numpy as np
import pytest

from drive_combinations import machine_file

# every combination's kernel runs here: on a fresh clone the first compilation of each
# takes about a minute of CPU, so this runs in CI's second step
pytestmark = pytest.mark.slow

# (plant, controller) and the uncertainty file shipped for its plant
COMBINATIONS = {
    ("paper", "paper"): "10pct",
    ("ballscrew", "cascade"): "ballscrew_10pct",
    ("ballscrew", "pid"): "ballscrew_10pct",
    ("linear_motor", "cascade"): "linear_motor_10pct",
    ("linear_motor", "pid"): "linear_motor_10pct",
    ("cylinder", "p_ff"): "cylinder_10pct",
}
IDS = [f"{p}-{c}" for p, c in COMBINATIONS]
# the value identify fits in its short run (a reversal shows it)
FRICTION = {"paper": "TF"}


@pytest.fixture(params=list(COMBINATIONS), ids=IDS)
def axis(request, tmp_path):
    """(machine argument, plant, controller, uncertainty) of one combination."""
    plant, controller = request.param
    if plant == "paper":
        machine = "paper"
    elif plant == "cylinder":
        machine = "press_cylinder"
    else:
        machine = machine_file(tmp_path, plant, controller)
    return machine, plant, controller, COMBINATIONS[request.param]


def _run(cli, *args):
    """``hydroservo ARGS`` (the paper's servo under its design A: it has no start values)."""
    if "paper" in args[args.index("--machine") + 1 :][:1] and args[0] not in ("plan", "experiment"):
        args = (*args, "--design", "A")
    result = cli(*args)
    assert result.returncode == 0, (args, result.stderr[-2000:])
    assert "Traceback" not in result.stderr
    return result


def _json(cli, *args):
    return json.loads(_run(cli, *args, "--json").stdout)


def _finite(*values):
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def test_evaluate_margins_and_response(cli, axis):
    machine = axis[0]
    ev = _json(cli, "evaluate", "--machine", machine)
    assert ev["completed"] and not ev["oscillating"]
    assert _finite(ev["index"]) and ev["index"] > 0
    margins = _json(cli, "margins", "--machine", machine)
    assert margins["meets_requirement"]
    response = _json(cli, "response", "--machine", machine)
    assert response["completed"] and response["linear_stable"]
    rise = response["metrics"]["nonlinear"]["rise_time_s"]
    assert _finite(rise) and 0 < rise < 1.0  # a step the loop follows within a second


def test_circle(cli, axis):
    machine = axis[0]
    # R 1 in at 100 in/min on every axis
    circle = _json(cli, "circle", "--machine", machine, "--units", "in", "--feed", "100")
    assert circle["completed"], circle["reasons"]
    g_b, change = circle["G_b"], circle["mean_radius_change"]["in"]
    # within 5 % of R (the cylinder's egg: 17 mil; the PID's loop gain above 1 at the
    # circle's frequency leaves the tool outside it)
    assert _finite(g_b, change) and 0 < g_b < 0.05 and abs(change) < 0.05


def test_plan(cli, axis, tmp_path):
    machine = axis[0]
    out = tmp_path / "plan.csv"
    limits = ["--accel", "20", "--jerk", "2000"]
    plan = _json(cli, "plan", "paper", "--machine", machine, "--units", "in", *limits, "--out", out)
    assert _finite(plan["cycle_time_s"]) and 0.8 < plan["cycle_time_s"] < 5
    assert max(plan["max_acceleration_in_per_s2"]) <= 20 * (1 + 1e-6)
    assert np.genfromtxt(out, delimiter=",", names=True).size > 100


def test_optimize_and_its_robust_options(cli, axis, tmp_path):
    machine, uncertainty = axis[0], axis[3]
    start = _json(cli, "evaluate", "--machine", machine)["index"]
    out = tmp_path / "o"
    budget = ["--method", "nelder-mead", "--max-evals", "8"]
    _run(cli, "optimize", "--machine", machine, *budget, "--out", out)
    best = json.loads((out / "result.json").read_text())
    assert best["success"] and _finite(best["fun"]) and best["fun"] <= start
    robust = tmp_path / "r"
    args = ["--uncertainty", uncertainty, "--robust-samples", "2", "--out", robust]
    _run(cli, "optimize", "--machine", machine, *budget, *args)
    found = json.loads((robust / "result.json").read_text())
    assert found["success"] and _finite(found["fun"]) and found["fun"] > 0


def test_anticipate_and_its_robust_machines(cli, axis, tmp_path):
    machine = axis[0]
    learned = _json(
        cli, "anticipate", "--machine", machine, "--method", "learning",
        "--iterations", "2", "--no-robust", "--out", tmp_path / "a",
    )  # fmt: skip
    without, with_ = learned["without"], learned["with"]
    assert _finite(with_["index"]) and with_["index"] < without["index"]
    optimal = _json(
        cli, "anticipate", "--machine", machine, "--method", "optimal", "--iterations", "2",
        "--robust-machines", "2", "--no-robust", "--out", tmp_path / "o",
    )  # fmt: skip
    assert _finite(optimal["with"]["index"]) and optimal["with"]["index"] > 0


def test_montecarlo_and_sensitivity(cli, axis):
    machine, uncertainty = axis[0], axis[3]
    spread = ["--uncertainty", uncertainty, "--samples", "3"]
    mc = _json(cli, "montecarlo", "--machine", machine, *spread)
    assert mc["completed"] == 3 and mc["diverged"] == 0
    assert _finite(mc["index"]["mean"], mc["index"]["std"]) and mc["index"]["std"] > 0
    sens = _json(cli, "sensitivity", "--machine", machine)
    assert len(sens["rows"]) >= 3 and all(_finite(*r["values"]) for r in sens["rows"])
    assert any(abs(e) > 1e-3 for r in sens["rows"] for e in r["values"])


def test_compare(cli, axis):
    machine = axis[0]
    compared = _json(cli, "compare", "--machine", machine, "--evals", "7", "--no-anticipation")
    indices = [r["index"] for r in compared["rows"] if r.get("index") is not None]
    assert len(indices) >= 2 and all(_finite(i) and i > 0 for i in indices)


def test_identify_recovers_the_friction_from_a_reversal(cli, axis, tmp_path):
    machine, plant, _, _ = axis
    program = tmp_path / "reversal.nc"
    _run(cli, "experiment", "--kind", "reversal", "--machine", machine, "--out", program)
    trace = tmp_path / "trace.csv"
    run = ["--contour", program, "--command", program.with_suffix(".csv"), "--trace", trace]
    _run(cli, "evaluate", "--machine", machine, *run)
    key = FRICTION.get(plant, "friction_coulomb")
    found = _json(
        cli, "identify", "--machine", machine, "--data", trace, "--fit", key,
        "--global-evaluations", "0", "--out", tmp_path / "id",
    )  # fmt: skip
    from hydroservo.model.machine import load_machine

    shipped = load_machine(machine)
    axis_x = shipped.x.plant if shipped.drive else shipped.x
    value = found["parameters"][key]["value"]
    assert value == pytest.approx(getattr(axis_x, key), rel=0.02)


def test_tune_frames_the_design(axis):
    """The tuner's page logic (``hydroservo tune`` serves it): its frame's evaluation and
    margins."""
    from hydroservo.app.model import Tuner
    from hydroservo.model.machine import load_machine

    machine = axis[0]
    tuner = Tuner(machine=load_machine(machine)) if machine != "paper" else Tuner("A")
    frame = tuner.frame()
    assert frame.evaluation.completed and _finite(frame.evaluation.index)
    assert tuner.controls and frame.margins.meets_requirement
