"""The valve-controlled cylinder under its P + feedforward controller: its hydraulic
natural frequency, the nonlinear simulation against its linearisation about mid-stroke,
and the lag that depends on the direction of a single-rod cylinder (issue 22)."""

import dataclasses
import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model import axes
from hydroservo.model.machine import Machine
from hydroservo.model.stability.drive_linear import drive_closed_loop, linear_response
from hydroservo.simulation.axis_runs import DriveRuns

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

INCH = 0.0254


def double_rod(**changes):
    """The shipped press with equal areas (a double-rod cylinder), frictionless."""
    press = hs.load_machine("press_cylinder").x.plant
    area = press.area_b
    values = {
        "area_a": area,
        "area_b": area,
        "friction_coulomb": 0.0,
        "friction_stribeck": 0.0,
        "friction_viscous": 0.0,
        **changes,
    }
    return Machine.from_mapping(
        values, source="double.toml", base=hs.load_machine("press_cylinder")
    )


def run(machine, design, command_m, cycle, velocity=0.0, kick=0.0):
    """The piston's position and velocity at each cycle following ``command_m`` (m),
    from the steady state of a move at ``velocity`` (m/s), chamber A's pressure raised
    by ``kick`` (Pa) at the start."""
    runs = DriveRuns(machine)
    n = command_m.size
    t = np.arange(n) * cycle
    xy = np.vstack([command_m / INCH, np.zeros(n)])
    half = 0.5 * cycle * np.arange(2 * n + 1)
    grid = np.vstack([np.interp(half, t, xy[0]), np.interp(half, t, xy[1])])
    rows = runs.rows(design)
    y0, modes = runs.initial_state(rows, (velocity / INCH, 0.0), (command_m[0] / INCH, 0.0), design)
    y0[0, 2] += kick
    out = np.empty((7, n))
    finish = np.array([0.0, 0.0, 1.0, 0.0, math.inf])
    count, status, _ = runs.simulate(
        rows,
        y0,
        modes,
        t,
        xy,
        grid,
        np.empty(0),
        cycle,
        runs.substeps(design, cycle),
        (n - 1) * cycle,
        finish,
        1.0,
        out,
        0,
        -1,
        None,
        np.zeros((3, 6)),
        grid,
    )
    assert status == 3 and count == n
    return out[1] * INCH, out[3] * INCH


@pytest.mark.parametrize("position", [0.0, 0.12])
def test_the_hydraulic_natural_frequency_is_its_formula(position):
    machine = double_rod()
    plant = machine.x.plant
    va, vb = plant.volumes(position)
    area = plant.area_a
    formula = math.sqrt(plant.bulk_modulus * area**2 * (1 / va + 1 / vb) / plant.mass)
    # the linearisation, its valve closed: the piston and the two oil columns
    a = plant.state_space(position)[0][:4, :4]
    assert max(abs(np.linalg.eigvals(a).imag)) == pytest.approx(formula, rel=0.01)
    # the nonlinear simulation: the valve closed (a controller of no gain), chamber A's
    # pressure 1 bar above its balance at the start: the piston rings
    design = axes.drive_design(machine, {"Kv": 1e-9, "pressure_gain": 0.0, "cycle": 1e-4})
    n = 2000
    _, v = run(machine, design, np.full(n, position), 1e-4, kick=1e5)
    t = np.arange(n) * 1e-4
    s = np.sign(v[1:])
    k = np.flatnonzero(s[1:] != s[:-1])
    tl, vl = t[1:], v[1:]
    crossings = tl[k] - vl[k] * (tl[k + 1] - tl[k]) / (vl[k + 1] - vl[k])
    assert crossings.size > 15  # about 20 half periods
    period = 2 * np.mean(np.diff(crossings))
    assert 2 * math.pi / period == pytest.approx(formula, rel=0.01)
    if position == 0.0:
        assert formula / (2 * math.pi) == pytest.approx(49.6, abs=0.05)
    else:
        assert formula > double_rod().x.plant.natural_frequency(0.0)


def test_step_and_ramp_follow_the_linearisation_about_mid_stroke():
    machine = hs.load_machine("press_cylinder").linear_limit()
    design = axes.drive_design(machine)
    n, cycle = 600, 1e-3
    step = np.full(n, 1e-5)
    step[0] = 0.0
    ramp = 0.01 * cycle * np.arange(n)  # 10 mm/s, extending
    for command in (step, ramp):
        expected = linear_response(machine.x.plant, design.x, command)
        got, _ = run(machine, design, command, cycle)
        scale = 1e-5 if command is step else np.max(np.abs(command - expected))
        assert np.max(np.abs(got - expected)) / scale < 0.005


def test_a_single_rod_cylinder_lags_more_retracting():
    machine = hs.load_machine("press_cylinder").linear_limit()
    design = axes.drive_design(machine, {"pressure_gain": 0.0})
    plant = machine.x.plant
    n, cycle, speed = 1500, 1e-3, 0.01
    ramp = speed * cycle * np.arange(n)
    lags = {}
    for direction in (1, -1):
        got, _ = run(machine, design, direction * ramp, cycle, velocity=direction * speed)
        lags[direction] = abs(direction * ramp[-1] - got[-1])
    # the same command opens the valve as far both ways; retracting, the flow into the
    # rod side through the smaller pressure drop moves the piston slower per opening
    ratio = plant.rated_velocity(1) / plant.rated_velocity(-1)
    assert ratio == pytest.approx(1.405, abs=0.01)
    assert lags[-1] / lags[1] == pytest.approx(ratio, rel=0.02)
    assert lags[1] == pytest.approx(speed / design.x.Kv, rel=0.02)
    gains = [
        drive_closed_loop(plant, design.x, "position", True, {"direction": d}).kv for d in (1, -1)
    ]
    assert gains[0] == pytest.approx(design.x.Kv, rel=1e-3)  # the linearisation agrees
    assert gains[0] / gains[1] == pytest.approx(ratio, rel=1e-3)


def test_the_shipped_press_runs_the_papers_contour_within_its_margins():
    ev = hs.evaluate(None, machine="press_cylinder")
    assert ev.completed and not ev.oscillating
    margins = hs.margins(None, machine="press_cylinder")
    assert margins.meets_requirement
    with pytest.raises(hs.InputError, match="key 'tank_pressure': must be below"):
        Machine.from_mapping(
            {"supply_pressure": 5e6, "tank_pressure": 6e6},
            source="p.toml",
            base=hs.load_machine("press_cylinder"),
        )
    plant = hs.load_machine("press_cylinder").x.plant
    assert plant.natural_frequency() / (2 * math.pi) == pytest.approx(64.6, abs=0.05)
    assert dataclasses.replace(plant, leakage=1e-12).neutral_modes == 0
