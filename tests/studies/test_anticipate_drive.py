"""Anticipation on the SI drive axes (issue 22): each method on the ball screw and the
linear motor under the cascade and LinuxCNC's PID, the inverse through each combination's
own discrete closed loop; what cannot apply is refused in one line before any run."""

import math

import numpy as np
import pytest

from drive_combinations import COMBINATIONS, drive_machine, machine_file
from hydroservo.errors import InputError
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate import anticipate
from hydroservo.studies.anticipate.inverse import closed_loop_response
from hydroservo.studies.anticipate.optimal import drive_spread
from hydroservo.studies.anticipate.robustness import perturbations_of

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_learning_lowers_the_index_on_each_combination(plant, controller):
    result = anticipate(None, "learning", machine=drive_machine(plant, controller), iterations=3)
    assert result.after.completed
    assert result.after.index < 0.7 * result.before.index
    assert result.details["iterations"] >= 1
    assert result.design == result.start_design  # the command changed, not the servo


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_the_inverse_sees_the_discrete_closed_loop(plant, controller):
    machine = drive_machine(plant, controller)
    design = Simulation(machine).axes.design(None)
    omega = 2 * math.pi * np.array([0.0, 1.0, 10.0, 500.0])
    got = closed_loop_response(machine.x, design.x, omega)
    closed = drive_loops(machine.x.plant.linear_limit(), design.x).closed
    assert got[0] == pytest.approx(1.0, abs=1e-9)  # no lag at rest
    assert np.allclose(got[1:], frequency_response(closed, omega[1:]), rtol=1e-10)
    assert abs(got[-1]) < abs(got[1])  # it falls off beyond the bandwidth


def test_reversal_and_preshape_run_on_a_ball_screw():
    machine = drive_machine("ballscrew", "cascade")
    reversal = anticipate(None, "reversal", machine=machine, max_evals=12)
    assert reversal.after.completed and reversal.after.index < reversal.before.index
    preshape = anticipate(None, "preshape", machine=machine, grid=((1e-3, 60.0),))
    assert preshape.after.completed
    assert preshape.after.max_abs_error < preshape.before.max_abs_error  # its lead


@pytest.mark.parametrize("plant", ["ballscrew", "linear_motor"])
def test_feedforward_tunes_the_cascades_own_gain(plant):
    machine = drive_machine(plant, "cascade")
    result = anticipate(None, "feedforward", machine=machine)
    gain = result.details["ff_velocity"]
    assert 0.5 < gain <= 1.0
    assert result.design.x.ff_velocity == result.design.y.ff_velocity == gain
    assert result.start_design.x.ff_velocity == 0.0
    t, xc, yc = Simulation(machine).command_table()  # the command is the contour's own
    assert np.allclose(result.command.xc, np.interp(result.command.t, t, xc), atol=1e-9)
    assert np.allclose(result.command.yc, np.interp(result.command.t, t, yc), atol=1e-9)
    assert result.after.index < 0.5 * result.before.index
    assert result.after.max_abs_error < 0.2 * result.before.max_abs_error


def test_feedforward_refuses_the_pid_and_the_joint_tuning_before_any_run():
    runs = []
    with pytest.raises(InputError, match="FF1") as pid:
        anticipate(
            None, "feedforward", machine=drive_machine("ballscrew", "pid"), progress=runs.append
        )
    with pytest.raises(InputError, match="--parameters Kv,Kp,Tn,ff_velocity") as joint:
        anticipate(None, "feedforward", machine=drive_machine("ballscrew", "cascade"), joint=True)
    assert runs == [] and "\n" not in str(pid.value) + str(joint.value)


def test_robustness_perturbs_the_plants_values():
    machine = drive_machine("ballscrew", "cascade")
    keys = {key for key, _ in perturbations_of(machine)}
    assert keys == {"mass", "k_axial", "J_motor", "friction_coulomb"}  # no backlash to scale
    motor = {key for key, _ in perturbations_of(drive_machine("linear_motor", "cascade"))}
    assert motor == {"mass", "force_constant", "friction_coulomb", "cogging_force"}
    result = anticipate(None, "learning", machine=machine, iterations=2, robust=True)
    assert [(r["parameter"], r["factor"]) for r in result.robustness] == list(
        perturbations_of(machine)
    )
    assert all(r["completed"] for r in result.robustness)


@pytest.mark.slow
def test_optimal_on_a_ball_screw_with_sampled_machines():
    machine = drive_machine("ballscrew", "cascade")
    spread = drive_spread(machine)
    assert set(spread.parameters) == {"mass", "k_axial", "J_motor", "friction_coulomb"}
    result = anticipate(None, "optimal", machine=machine, iterations=2, robust_machines=2)
    assert result.after.completed and result.after.index < 0.2 * result.before.index
    rows = result.details["sampled_machines"]
    assert len(rows) == 3 and rows[1]["factors"]  # the sampled plants' values
    assert set(rows[1]["factors"]) <= set(spread.parameters)


def test_anticipate_command_on_a_pid_drive(cli, tmp_path):
    machine = machine_file(tmp_path, "linear_motor", "pid")
    out = tmp_path / "run"
    done = cli(
        "anticipate", "--machine", machine, "--method", "learning", "--iterations", "2",
        "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "no flow limit (SI drive)" in done.stdout and (out / "command.csv").is_file()
    refused = cli("anticipate", "--machine", machine, "--method", "feedforward", "--out", out)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
