"""How a run ended (issue 20): one state, never both completed and not completed; a run
whose path error is larger than the contour itself is a flagged result everywhere."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.design import as_design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.motion.contour import Contour
from hydroservo.motion.gcode.interpreter import read_gcode
from hydroservo.motion.segments import Arc, Line
from hydroservo.simulation.batch import summarize
from hydroservo.simulation.outcome import first_flag
from hydroservo.studies.circle import circle_contour
from hydroservo.studies.montecarlo import statistics
from hydroservo.studies.optimize import ParameterSpace, Problem

TWO_PASSES = Path(__file__).parents[1] / "data" / "contours" / "two-passes.nc"
# a line that ends at x = -1 moving +x: a tool whose x scale is 100 ppm long lags its
# slides there by 0.1 mil
ENDS_AT_NEGATIVE_X = "G20 G90 G17\nG0 X-2 Y0\nG1 X-1 F24\nM30\n"
# 5 mil long, at x = 0.25 in, where a 10 mil cyclic x error is at its crest
TINY = "G20 G90 G17\nG0 X0.25 Y0\nG1 Y0.005 F24\nM30\n"
CRESTED = {"cyclic_x_amplitude_in": 0.01, "cyclic_x_pitch_in": 1.0}


def machine_with(errors):
    return Machine.from_mapping({"geometric_errors": errors}, base=load_machine())


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def consistent(ev):
    """The state reads one way: the reason starts with 'completed' exactly when the run
    completed, and an index is given exactly then."""
    assert ev.completed == ev.reason.startswith("completed"), ev.reason
    assert math.isfinite(ev.index) == ev.completed


@pytest.mark.parametrize("chunk_steps", [None, 997])
def test_a_tool_that_lags_its_slides_at_the_end_completes(tmp_path, chunk_steps):
    # Before: the kernel ended the run when the slides passed the end; the tool, 0.1 mil
    # behind them, never did, and the run read "completed: no (completed)".
    contour = read_gcode(write(tmp_path, "p.nc", ENDS_AT_NEGATIVE_X))
    plain = hs.Simulation("paper", contour).run("B")
    for errors in (
        {"scale_x_ppm": 100.0},
        {"scale_x_ppm": 100.0, "squareness_urad": 300.0, **CRESTED},
    ):
        ev = hs.Simulation(machine_with(errors), contour, chunk_steps=chunk_steps).run("B")
        consistent(ev)
        assert ev.completed and not ev.oscillating
        assert ev.t_f > plain.t_f  # later: the tool is behind its slides


def test_a_run_is_never_both_completed_and_not_completed(cli, tmp_path):
    negative = read_gcode(write(tmp_path, "p.nc", ENDS_AT_NEGATIVE_X))
    lagging = machine_with({"scale_x_ppm": 100.0})
    b = as_design("B").as_dict()
    runs = {
        "completed": hs.Simulation().run("B"),
        "lagging tool": hs.Simulation(lagging, negative).run("B"),
        "diverged": hs.Simulation(contour=circle_contour(1.0, 40.0, "ccw")).run(
            {**b, "ccc_gain": 1e300}
        ),
        "time limit": hs.Simulation(time_limit=0.3).run("B"),
        "oscillating": hs.Simulation(contour=read_gcode(TWO_PASSES, rapid_accel=0.0)).run("B"),
        "too large": hs.Simulation(
            machine_with(CRESTED), read_gcode(write(tmp_path, "t.nc", TINY))
        ).run("B"),
    }
    for ev in runs.values():
        consistent(ev)
    assert [name for name, ev in runs.items() if ev.completed] == [
        "completed",
        "lagging tool",
        "oscillating",
    ]
    assert runs["oscillating"].oscillating
    # and as the command prints it
    machine = write(tmp_path, "m.toml", 'base = "paper"\n[geometric_errors]\nscale_x_ppm = 100.0\n')
    program = write(tmp_path, "p.nc", ENDS_AT_NEGATIVE_X)
    shown = cli("evaluate", "--design", "B", "--machine", machine, "--contour", program)
    assert shown.returncode == 0, shown.stderr
    assert "no (completed" not in shown.stdout
    row = next(line for line in shown.stdout.splitlines() if line.strip().startswith("completed"))
    assert row.split()[1] == "yes"


def test_a_path_error_larger_than_the_contour_is_a_flagged_result(cli, tmp_path):
    # A machine within every physical range (a 10 mil cyclic error) on a 5 mil contour:
    # its error measures the machine, not the contouring. Before: "completed", I finite.
    program = write(tmp_path, "t.nc", TINY)
    contour = read_gcode(program)
    machine = machine_with(CRESTED)
    whole = hs.Simulation(machine, contour).run("B")
    streamed = hs.Simulation(machine, contour, chunk_steps=50).run("B")
    for ev in (whole, streamed):
        consistent(ev)
        assert not ev.completed and not ev.oscillating and ev.index == math.inf
        assert ev.max_abs_error > contour.size
        assert "larger than the contour" in ev.reason
    assert streamed.t_f == pytest.approx(whole.t_f)
    assert hs.Simulation("paper", contour).run("B").completed  # the machine makes it so
    # evaluate's summary and JSON
    path = write(
        tmp_path,
        "m.toml",
        'base = "paper"\n[geometric_errors]\n'
        + "\n".join(f"{k} = {v}" for k, v in CRESTED.items())
        + "\n",
    )
    run = cli("evaluate", "--design", "B", "--machine", path, "--contour", program, "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["completed"] is False and data["index"] is None
    assert "larger than the contour" in data["reason"]
    text = cli("evaluate", "--design", "B", "--machine", path, "--contour", program).stdout
    assert "larger than the contour" in text
    # the optimizers count it infeasible, Monte Carlo with the failed samples
    problem = Problem(hs.Simulation(machine, contour), ParameterSpace.around(as_design("B")))
    trial = problem.trial(np.zeros(5))
    assert not trial.completed and not trial.feasible and trial.value == math.inf
    assert "larger than the contour" in json.loads(trial.to_json())["reason"]
    fine = hs.Simulation("paper", contour).run("B")
    stats = statistics([summarize(fine), summarize(whole)])
    assert stats["completed"] == 1 and stats["diverged"] == 1
    # a summary of several runs (compare's rows) names the flagged one
    flag = first_flag([("nominal", fine), ("cyclic x", whole)])
    assert flag.startswith("cyclic x: path error") and first_flag([("nominal", fine)]) == ""


def test_the_contour_size_is_the_larger_side_of_its_feed_moves():
    # three quarters of a 0.1 in circle, from (0.1, 0) through (0, 0.1) and (-0.1, 0) to
    # (0, -0.1): its ends span 0.1 in, the arc 0.2 in; the rapid after it does not count
    arc = Arc((0.1, 0.0), (0.0, -0.1), 0.4, (0.0, 0.0), "ccw")
    rapid = Line((0.0, -0.1), (0.0, -3.0), 2.0, rapid=True, dwell=0.2, accel=5.0)
    last = Line((0.0, -3.0), (0.05, -3.0), 0.4)
    assert Contour([arc]).size == pytest.approx(0.2, rel=1e-4)
    assert Contour([arc, rapid, last]).size == pytest.approx(3.1)  # y: -3 .. 0.1
    # the paper's program spans x = -0.140255 .. 0.092025 in (examples/paper.nc)
    assert hs.load_contour("paper").size == pytest.approx(0.232280)


def test_a_robust_statistic_that_overflows_is_not_completed():
    # every sampled machine completed, but the mean of their indices overflows: before,
    # completed False with the reason "completed"
    from hydroservo.studies.robust import RobustSimulation

    sim = hs.Simulation()
    machines = [sim.machine, sim.machine.scaled("JL", 1.1)]

    def runner(tasks):  # the two machines' summaries: finite indices near the float limit
        return [{"index": 1.5e308, "completed": True, "oscillating": False} for _ in tasks]

    robust = RobustSimulation(sim, machines, "mean+1std", runner=runner)
    result = robust.run(as_design("B"))
    consistent(result)
    assert "not finite" in result.reason
