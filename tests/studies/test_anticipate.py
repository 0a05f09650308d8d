"""Anticipation: pre-compensated commands for design B on the paper's contour."""

import json
from dataclasses import dataclass

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.studies.anticipate import (
    METHODS,
    AnticipationResult,
    MethodOutput,
    anticipate,
    registry,
)
from hydroservo.studies.anticipate.base import Reference
from hydroservo.studies.anticipate.feedforward import feedforward_command
from hydroservo.studies.anticipate.learning import learn
from hydroservo.studies.anticipate.preshape import preshape_command


@pytest.fixture(scope="module")
def learned():
    return anticipate("B", "learning", robust=True)


def test_learning_meets_the_acceptance(learned):
    before, after = learned.before, learned.after
    assert after.max_abs_error <= 0.5 * before.max_abs_error
    assert after.index * 3 <= before.index
    assert learned.details["within_flow_limit"]
    fine = hs.Simulation(dt=hs.DEFAULT_DT / 4).run("B", learned.command)
    assert fine.index == pytest.approx(after.index, rel=0.01)
    assert fine.max_abs_error == pytest.approx(after.max_abs_error, rel=0.01)
    # the result's own time-step check is that comparison
    assert learned.dt_check.passed
    assert learned.dt_check.value_dt_over_4 == pytest.approx(fine.index, rel=1e-12)


def test_learning_converges_monotonically():
    sim = hs.Simulation()
    ref = Reference(sim, sim.contour.duration + 0.05)
    _, info = learn(ref, hs.load_design("B"), iterations=40, error="path")
    history = np.array(info["index_history"])
    assert np.all(np.diff(history) < 0)  # every accepted step lowers I
    assert info["iterations"] < 40  # stopped: no step helps any more
    assert history[-1] < history[0] / 3


def test_robustness_on_perturbed_machines(learned):
    rows = learned.robustness
    assert len(rows) == 10
    assert all(r["beats_no_anticipation"] for r in rows)
    counts = learned.robustness_summary()
    assert counts["beats"] == counts["machines"] == 10
    report = learned.robustness_markdown()
    assert report.count("\n| ") == 12  # header, the nominal machine and 10 perturbed
    assert "| nominal | 1.00 | 0.737 |" in report


def test_result_round_trips_through_json(learned, tmp_path):
    data = json.loads(json.dumps(learned.to_dict()))
    again = AnticipationResult.from_dict(data)
    assert again == learned and again.to_dict() == data
    assert np.array_equal(again.command.xc, learned.command.xc)
    written = learned.save(tmp_path)
    assert {p.name for p in written} == {
        "command.csv",
        "result.json",
        "path-error.png",
        "command-change.png",
        "robustness.md",
    }
    assert AnticipationResult.load(tmp_path) == learned
    assert len(repr(learned)) < 200 and "\n" not in repr(learned)


@pytest.mark.slow
def test_reversal_compensation_removes_most_of_the_flat_spot():
    result = anticipate("B", "reversal", max_evals=120)
    assert result.after.completed and not result.after.oscillating
    assert result.with_["index"] < 0.5 * result.without["index"]


@pytest.mark.slow
def test_preshape_keeps_the_best_of_its_grid():
    # (On design B no pre-shaped command beats the contour's own: I = 0.086 at best
    # against 0.071; the inverse of the linear loop does not know backlash and friction.)
    grid = [(1e-4, 250.0), (1e-3, 60.0)]
    result = anticipate("B", "preshape", grid=grid)
    sim = hs.Simulation()
    ref = Reference(sim, sim.contour.duration + 0.05)
    design = hs.load_design("B")
    each = [sim.run(design, ref.table(preshape_command(ref, design, b, c))).index for b, c in grid]
    assert result.after.index == pytest.approx(min(each), rel=1e-9)
    assert (result.details["beta"], result.details["cutoff_hz"]) == grid[int(np.argmin(each))]


def test_feedforward_gain_beats_none_and_full_feedforward():
    result = anticipate("B", "feedforward")
    sim = hs.Simulation()
    ref = Reference(sim, sim.contour.duration + 0.05)
    design = hs.load_design("B")
    for gain in (0.0, 1.0):  # the ends of the search, evaluated independently
        other = sim.run(design, ref.table(feedforward_command(ref, design, gain)))
        assert result.after.index <= other.index
    assert 0.0 < result.details["Kff"] < 1.0


@pytest.mark.slow
def test_joint_feedforward_retunes_the_servo():
    result = anticipate("B", "feedforward", joint=True, joint_evals=120)
    assert "Kff" in result.details and result.design != result.start_design
    assert result.after.index < result.before.index


def test_method_options_belong_to_their_method():
    with pytest.raises(hs.InputError, match="iterations: applies only to method 'learning'"):
        anticipate("B", "preshape", iterations=3)
    with pytest.raises(hs.InputError, match="unknown method 'magic'"):
        anticipate("B", "magic")


# --- the registry ------------------------------------------------------------------------


@dataclass(frozen=True)
class ShiftSettings:
    offset_in: float = 0.0


class Shift:
    """A toy method: the contour's command moved by a constant along x."""

    name = "shift"
    settings_type = ShiftSettings

    def compute(self, reference, design, settings, progress):
        command = reference.r.copy()
        command[0] += settings.offset_in
        return MethodOutput(command, {"offset_in": settings.offset_in})


@pytest.mark.slow
def test_a_registered_method_runs_like_the_shipped_ones(cli, tmp_path):
    registry.register(Shift())
    try:
        result = anticipate("B", "shift", offset_in=1e-4)
        sim = hs.Simulation()
        t, x, _ = sim.contour.command_table(sim.time_limit)
        n = Reference(sim, sim.contour.duration + 0.05).t.size
        moved = result.command.xc[:n] - np.interp(result.command.t[:n], t, x)
        assert moved == pytest.approx(np.full(n, 1e-4), abs=1e-12)
        assert result.with_["index"] == hs.evaluate("B", command=result.command).index
        assert result.details["offset_in"] == 1e-4 and result.settings == {"offset_in": 1e-4}
        with pytest.raises(hs.InputError, match="offset"):
            anticipate("B", "learning", offset_in=1e-4)
        run = cli(
            "anticipate",
            "--design",
            "B",
            "--method",
            "shift",
            "--no-robust",
            "--out",
            tmp_path / "s",
            "--json",
        )
        assert run.returncode == 0, run.stderr
        assert json.loads(run.stdout)["method"] == "shift"
    finally:
        registry.unregister("shift")
    assert "shift" not in registry.methods() and set(METHODS) <= set(registry.methods())


# --- per-axis machines -------------------------------------------------------------------


@pytest.mark.slow
def test_each_axis_is_preshaped_through_its_own_model():
    paper = hs.load_machine("paper")
    machine = paper.model_copy(update={"y": paper.y.replace(JL=0.06, Trf=4 * paper.x.Trf)})
    result = anticipate("B", "preshape", machine=machine, grid=[(1e-3, 60.0)])
    beta, cutoff = result.details["beta"], result.details["cutoff_hz"]
    design = hs.load_design("B")

    def independent(axis):  # both axes this one: its command, from its own model
        both = paper.model_copy(update={"x": axis, "y": axis})
        ref = Reference(hs.Simulation(machine=both), hs.Simulation().contour.duration + 0.05)
        return ref.t, preshape_command(ref, design, beta, cutoff)

    t, own_y = independent(machine.y)
    _, as_x = independent(machine.x)
    n = t.size
    assert result.command.yc[:n] == pytest.approx(own_y[1], abs=1e-10)
    assert result.command.xc[:n] == pytest.approx(as_x[0], abs=1e-10)
    assert np.max(np.abs(own_y[1] - as_x[1])) > 1e-5  # the models differ visibly
    # the flow-limit check filters each axis with its own ripple filter
    speeds = result.command.servo_speed((machine.x.Trf, machine.y.Trf))
    assert result.details["max_command_speed_in_per_s"] == list(speeds)


# --- the command line --------------------------------------------------------------------


@pytest.mark.slow
def test_cli_anticipate_writes_what_evaluate_reads_back(cli, tmp_path):
    out = tmp_path / "ant"
    run = cli("anticipate", "--design", "B", "--method", "feedforward", "--out", out, "--json")
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary == json.loads((out / "result.json").read_text())
    assert all(r["beats_no_anticipation"] is not None for r in summary["robustness"])
    for name in (
        "command.csv",
        "result.json",
        "path-error.png",
        "command-change.png",
        "robustness.md",
    ):
        assert (out / name).stat().st_size > 100
    assert np.array_equal(
        hs.load_command(out / "command.csv").xc,
        AnticipationResult.from_dict(summary, hs.load_command(out / "command.csv")).command.xc,
    )
    # the written file, evaluated from scratch, gives the reported numbers exactly
    again = cli("evaluate", "--design", "B", "--command", out / "command.csv", "--json")
    assert again.returncode == 0, again.stderr
    evaluated = json.loads(again.stdout)
    for key in ("index", "max_abs_error_mils", "t_f_s", "peaks", "terms"):
        assert evaluated[key] == summary["with"][key], key


def test_unknown_method_exits_2(cli, tmp_path):
    run = cli("anticipate", "--design", "B", "--method", "magic", "--out", tmp_path)
    assert run.returncode == 2 and "unknown method 'magic'" in run.stderr
    wrong = cli(
        "anticipate",
        "--design",
        "B",
        "--method",
        "preshape",
        "--iterations",
        "3",
        "--out",
        tmp_path,
    )
    assert wrong.returncode == 2 and "applies only to method 'learning'" in wrong.stderr
