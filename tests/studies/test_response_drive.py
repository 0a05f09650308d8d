"""Step, ramp and sine responses of the SI drive axes (issue 22): each plant under each of
its controllers, the nonlinear simulation against its own discrete linearisation
(hydroservo.studies.response_linear over model/stability/drive_linear.py).

In the linear limit the two must agree (issue 22's 0.5 % for steps and ramps, 2 % and
2 deg for sines; measured far closer); with the friction on they must part."""

import json
import math

import numpy as np
import pytest

from drive_combinations import COMBINATIONS, drive_machine, machine_file
from hydroservo.errors import InputError
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.studies.response import ramp_response, sine_sweep, step_response

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_step_and_ramp_follow_the_linearisation_in_the_linear_limit(plant, controller):
    machine = drive_machine(plant, controller, linear=True)
    step = step_response(None, machine, amplitude=0.001)
    ramp = ramp_response(None, machine, amplitude=0.4)
    for result in (step, ramp):
        assert result.completed and result.linear_stable, result.reason
        assert result.relative_departure < 0.005, (result.kind, result.relative_departure)
    # the step moves the table, and the prediction is not the command itself
    assert step.nonlinear[-1] == pytest.approx(0.001, rel=0.01)
    assert np.max(np.abs(step.linear - step.command)) > 0.5e-3
    # the ramp's steady lag: the closed loop's (v/Kv under the cascade, feedforward off)
    final = ramp.metrics()["nonlinear"]["final_lag_in"]
    assert final == pytest.approx(ramp.steady_lag_linear, rel=0.02, abs=1e-7)
    if controller == "cascade":
        assert ramp.steady_lag_linear == pytest.approx(0.4 / step.design.x.Kv, rel=1e-6)


def test_feedforward_shortens_the_predicted_lag_as_the_simulation_does():
    machine = drive_machine("ballscrew", "cascade", linear=True)
    design = {"ff_velocity": 0.5}
    ramp = ramp_response(design, machine, amplitude=0.4)
    assert ramp.steady_lag_linear == pytest.approx(0.5 * 0.4 / ramp.design.x.Kv, rel=1e-6)
    final = ramp.metrics()["nonlinear"]["final_lag_in"]
    assert final == pytest.approx(ramp.steady_lag_linear, rel=0.01)
    assert ramp.relative_departure < 0.005


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_friction_makes_the_simulation_depart_from_the_linearisation(plant, controller):
    machine = drive_machine(plant, controller)
    step = step_response(None, machine, amplitude=0.001)
    assert step.completed
    assert step.relative_departure > 0.01  # stick-slip of the table's friction
    linear = step_response(None, drive_machine(plant, controller, linear=True), amplitude=0.001)
    assert np.array_equal(step.linear, linear.linear)  # the same linear limit predicts both


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_stepped_sines_follow_the_discrete_closed_loop(plant, controller):
    machine = drive_machine(plant, controller, linear=True)
    sweep = sine_sweep(None, machine, amplitude=1e-4, frequencies_hz=(5.0, 20.0, 60.0))
    assert sweep.completed and sweep.linear_stable
    gain = np.abs(sweep.nonlinear) / np.abs(sweep.linear)
    assert np.all(np.abs(gain - 1) < 0.02), gain
    assert np.all(np.abs(sweep.phase_deg - sweep.linear_phase_deg) < 2.0)
    # the prediction is the discrete closed position loop of the linearisation
    loops = drive_loops(machine.x.plant, sweep.design.x)
    expected = frequency_response(loops.closed, sweep.frequencies)
    assert np.allclose(sweep.linear, expected, rtol=1e-12)
    assert np.all(np.isfinite(sweep.curve_linear))
    assert sweep.curve_frequencies.max() < math.pi / float(loops.closed.dt)


def test_the_default_sweep_spans_the_position_loops_bandwidth():
    machine = drive_machine("linear_motor", "cascade", linear=True)
    sweep = sine_sweep(None, machine, amplitude=1e-4, frequencies_hz=None, dt=None)
    low, high = sweep.frequencies_hz.min(), sweep.frequencies_hz.max()
    assert high / low == pytest.approx(30.0)
    assert sweep.relative_departure < 0.02


def test_a_time_step_off_the_controller_cycles_is_refused():
    machine = drive_machine("ballscrew", "cascade")
    with pytest.raises(InputError, match="whole number of its velocity cycles"):
        step_response(None, machine, dt=2e-4)
    result = step_response(None, machine, dt=2.5e-4, amplitude=0.001)  # two cycles
    assert result.t[1] == pytest.approx(2.5e-4)


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_response_command_on_each_combination(cli, tmp_path, plant, controller):
    machine = machine_file(tmp_path, plant, controller)
    result = cli("response", "--machine", machine, "--amplitude", "0.001", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["kind"] == "step" and data["completed"]
    assert data["design"]  # the controller's values
    ramp = cli("response", "--machine", machine, "--kind", "ramp", "--duration", "0.3")
    assert ramp.returncode == 0, ramp.stderr
    assert "linear steady lag of the closed loop" in ramp.stdout


def test_response_command_refuses_a_paper_design_on_a_drive(cli):
    result = cli("response", "--machine", "ballscrew", "--design", "A")
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert "Traceback" not in result.stderr
    bad_dt = cli("response", "--machine", "ballscrew", "--dt", "2e-4")
    assert bad_dt.returncode == 2 and "velocity cycles" in bad_dt.stderr
    assert bad_dt.stderr.count("\n") == 1
