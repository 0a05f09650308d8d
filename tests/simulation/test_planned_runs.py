"""A machine with motion limits is commanded by the trajectory planner (issue 11): evaluate,
anticipation and long runs follow the planned table; the paper machine is unchanged."""

import math
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.machine import Machine, load_machine
from hydroservo.motion.planner import MotionLimits
from hydroservo.studies.anticipate import anticipate
from hydroservo.studies.anticipate.base import Reference

EXAMPLES = Path(__file__).parents[2] / "examples"
LIMITED = EXAMPLES / "machine-limits.toml"
A_MAX = 15.0  # in/s^2, the example's


@pytest.fixture(scope="module")
def limited():
    return hs.Simulation(LIMITED)


def largest_acceleration(trace, every):
    """Largest per-axis |second difference| / h^2 of the command samples ``every`` apart."""
    k = np.arange(0, len(trace), every)
    h = float(np.diff(trace.t[k]).mean())
    return max(float(np.abs(np.diff(c[k], 2)).max()) / h**2 for c in (trace.xc, trace.yc))


def test_the_example_machine_gives_the_limits():
    limits = MotionLimits.from_machine(load_machine(LIMITED))
    assert limits == MotionLimits((2.0, 2.0), (A_MAX, A_MAX), (500.0, 500.0), 0.001)


def test_a_machine_with_limits_commands_the_planned_table(limited):
    table = limited.planned_table
    assert table is not None and math.isclose(limited.time_limit, table.t[-1])
    every = round(table.t[1] / limited.dt)  # the trace's samples on the table's rows
    assert math.isclose(every * limited.dt, table.t[1])
    ev = limited.run("B")
    assert ev.completed and ev.contour is limited.contour  # the error is the programmed one
    tr = ev.trace
    assert np.allclose(tr.xc, np.interp(tr.t, table.t, table.xc), rtol=0, atol=1e-12)
    assert largest_acceleration(tr, every) <= A_MAX * (1 + 1e-6)
    # the velocity-step command of the paper machine steps its velocity at the corners
    stepped = hs.evaluate("B")
    assert largest_acceleration(stepped.trace, every) > 10 * A_MAX
    assert ev.t_f > stepped.t_f  # slower than programmed
    # the index's segment times and peak windows are on the planned clock
    assert ev.segment_times[-1] == pytest.approx(limited.duration)
    assert all(0.0 <= t <= limited.duration for t, _ in ev.peaks())
    assert hs.evaluate("B", machine=LIMITED).index == ev.index


def test_the_paper_machine_is_commanded_as_programmed():
    paper = hs.Simulation()
    assert paper.planned is None and paper.planned_table is None
    # a limit that is not enough to plan (no acceleration or jerk): commanded as programmed
    no_limits = Machine.from_mapping({"max_velocity_in_per_s": 2.0}, base=load_machine())
    other = hs.Simulation(no_limits)
    assert other.planned is None
    a, b = paper.run("A"), other.run("A")
    assert a.index == b.index == hs.evaluate("A").index
    assert a.terms == b.terms and a.t_f == b.t_f and a.peaks() == b.peaks()
    for name in ("t", "x", "y", "xc", "yc", "path_error"):
        assert np.array_equal(getattr(a.trace, name), getattr(b.trace, name))
    assert a.segment_times is None and a.peak_windows is None


def test_another_machine_with_other_limits_is_planned_anew(limited):
    paper = hs.Simulation()
    assert paper.with_machine(limited.machine).planned_table is not None
    assert limited.with_machine(load_machine()).planned_table is None
    scaled = limited.with_machine(limited.machine.scaled("JL", 1.1))  # same limits: shared
    assert scaled.planned_table is limited.planned_table


def test_a_long_planned_run_in_chunks_equals_the_run_in_one_piece(limited):
    whole = limited.run("B")
    chunked = hs.Simulation(LIMITED, chunk_steps=1000).run("B")
    assert chunked.index == pytest.approx(whole.index, rel=1e-9)
    assert chunked.t_f == pytest.approx(whole.t_f, rel=1e-12)
    assert chunked.max_abs_error == pytest.approx(whole.max_abs_error, rel=1e-9)


def test_learning_runs_on_a_machine_with_limits(limited):
    ref = Reference(limited, limited.duration)
    table = limited.planned_table
    assert np.allclose(ref.r[0], np.interp(ref.t, table.t, table.xc), atol=1e-12)
    result = anticipate("B", "learning", machine=LIMITED, iterations=2)
    assert result.before.completed and result.after.completed
    assert result.after.index < result.before.index
    # the command change is drawn against the planned command it replaces: a few mils
    drawn = result.plot_command()
    change = max(float(np.abs(line.get_ydata()).max()) for line in drawn.artists[:2])
    assert 0.1 < change < 2.0
    import matplotlib.pyplot as plt

    plt.close(drawn.figure)


def test_a_program_too_long_is_refused_before_it_is_planned():
    from hydroservo.errors import InputError
    from hydroservo.motion.contour import Contour
    from hydroservo.motion.segments import Line

    very_long = Contour([Line((0.0, 0.0), (100.0, 0.0), 0.001)])  # 100000 s as programmed
    with pytest.raises(InputError, match="max_time"):
        hs.Simulation(LIMITED, very_long)


def test_evaluate_says_the_command_is_planned(cli):
    import json

    planned = cli("evaluate", "--design", "B", "--machine", LIMITED, "--json")
    assert planned.returncode == 0, planned.stderr
    data = json.loads(planned.stdout)
    programmed = json.loads(cli("evaluate", "--design", "B", "--json").stdout)
    assert "command" not in programmed
    # from rest, within the limits: slower than the programmed velocity steps
    assert data["command"] == "planned" and data["t_f_s"] > programmed["t_f_s"]
