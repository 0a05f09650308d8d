"""Runs of SI drive machines (ball screw, linear motor under the cascade) on the paper's
contour, scored as the paper's axis is: the dispatch, streamed chunks, states, the CLI."""

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model import axes

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["ballscrew", "linear_motor"])
def test_a_drive_machine_runs_the_papers_contour(name):
    ev = hs.evaluate(None, machine=name)
    assert ev.completed and not ev.oscillating
    assert 0 < ev.index < 10 and 1e-5 < ev.max_abs_error < 1e-2  # in: tens of um at most
    assert len(ev.peaks()) == 6
    assert ev.design.as_dict()["Kv"] == axes.drive_design(hs.load_machine(name)).x.Kv


def test_a_design_overrides_the_machines_start_values():
    base = hs.evaluate(None, machine="ballscrew")
    faster = hs.evaluate({"Kv": 80.0}, machine="ballscrew")
    assert faster.design.x.Kv == 80.0 and faster.design.x.Kp == base.design.x.Kp
    assert faster.index < base.index  # a stiffer position loop follows the path closer
    with pytest.raises(hs.InputError, match="key 'K1': not a key of controller cascade"):
        hs.evaluate("A", machine="ballscrew")


def test_velocity_feedforward_removes_the_ramp_lag():
    lag = hs.evaluate(None, machine="ballscrew")
    ff = hs.evaluate({"ff_velocity": 1.0}, machine="ballscrew")
    assert ff.max_abs_error < 0.5 * lag.max_abs_error


def test_a_streamed_run_is_the_run_in_one_piece():
    whole = hs.Simulation(machine="ballscrew").run(None)
    chunked = hs.Simulation(machine="ballscrew", chunk_steps=777, keep_trace=True).run(None)
    assert chunked.index == pytest.approx(whole.index, rel=1e-9)
    assert chunked.t_f == pytest.approx(whole.t_f, abs=1e-9)
    n = min(whole.trace.t.size, chunked.trace.t.size)
    assert np.max(np.abs(chunked.trace.x[:n] - whole.trace.x[:n])) < 1e-12


def test_the_states_are_the_drives_currents_and_friction_modes():
    ev = hs.Simulation(machine="ballscrew").run(None, states=True)
    states = ev.trace.states
    assert set(states) == {"ix", "iy", "isat_x", "isat_y", "mode_x", "mode_y"}
    limit = hs.load_machine("ballscrew").x.plant.current_max
    assert np.max(np.abs(states["ix"])) < limit and not states["isat_x"].any()
    assert (states["mode_y"] == 0).any()  # y stops at the arc's top: its table sticks


def test_the_current_limit_is_reached_on_a_violent_design():
    machine = hs.load_machine("ballscrew").replace(current_max=2.0)
    ev = hs.Simulation(machine=machine).run({"Kv": 200.0}, states=True)
    assert ev.trace.states["isat_x"].any()
    assert math.isfinite(ev.index)


def test_the_cli_evaluates_a_drive_machine(cli):
    r = cli("evaluate", "--machine", "ballscrew", "--set", "Kv=60", "--json")
    assert r.returncode == 0, r
    assert '"Kv": 60.0' in r.stdout
    r = cli("evaluate", "--machine", "ballscrew", "--set", "Kv=-1")
    assert r.returncode == 2 and "key 'Kv': -1 1/s is not physical" in r.stderr


def test_the_cli_margins_of_a_drive_machine_with_its_bode_plot(cli, tmp_path):
    plot = tmp_path / "bode.png"
    r = cli("margins", "--machine", "ballscrew", "--bode", plot, "--json")
    assert r.returncode == 0, r
    assert plot.stat().st_size > 10_000
    assert '"kv_per_s": 40.0' in r.stdout  # the position loop's Kv is the design's


def test_a_linuxcnc_pid_axis_runs_the_papers_contour():
    from hydroservo.model.machine import Machine

    values = {"controller": "pid", "P": 23000.0, "I": 3e5, "D": 250.0, "servo_period": 1e-3}
    machine = Machine.from_mapping(values, source="pid.toml", base=hs.load_machine("linear_motor"))
    assert machine.x.controller_start == tuple(
        sorted({k: v for k, v in values.items() if k != "controller"}.items())
    )
    ev = hs.evaluate(None, machine=machine)
    assert ev.completed and not ev.oscillating and ev.max_abs_error < 1e-2
    assert hs.margins(None, machine=machine).meets_requirement
