"""The circular test on an SI drive axis: the ball screw under the cascade, in its linear
limit with the feedforward off, against its discrete closed position loop (issue 22)."""

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model import axes
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.studies.circle import simulate_circular_test

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(("radius_in", "feed_in_per_min"), [(1.0, 40.0), (0.5, 200.0)])
def test_mean_radius_change_is_the_closed_position_loop_gain(radius_in, feed_in_per_min):
    machine = hs.load_machine("ballscrew").linear_limit()
    design = axes.drive_design(machine, {"ff_velocity": 0.0, "ff_accel": 0.0})
    closed = drive_loops(machine.x.plant, design.x).closed
    omega = feed_in_per_min / 60.0 / radius_in
    theory = radius_in * (abs(frequency_response(closed, [omega])[0]) - 1.0)
    result = simulate_circular_test(design, machine, radius_in, feed_in_per_min, "ccw")
    measured = result.figures["mean_radius_change"]["in"]
    assert theory < 0 and abs(theory) > 1e-5
    assert measured == pytest.approx(theory, rel=0.01)


def test_friction_gives_the_quadrant_spikes_a_ballbar_shows():
    machine = hs.load_machine("ballscrew")  # Coulomb and Stribeck friction on the tables
    result = simulate_circular_test(axes.drive_design(machine), machine, 1.0, 40.0, "ccw")
    spikes = result.figures["reversal_spikes"]
    assert [s["angle_deg"] for s in spikes] == [0.0, 90.0, 180.0, 270.0]
    assert all(s["height_in"] > 50 * s["noise_in"] > 0 for s in spikes)  # stick-slip, outward
    assert result.completed and not math.isnan(result.figures["G_b"])


def test_a_single_rod_cylinders_circle_bulges_where_both_rods_extend():
    """Each axis lags v/Kv extending and 1.405 times that retracting (docs/guides/axes.md): the
    tool errs by |d_lag| |v| toward the extended side on both axes, so the ballbar sees
    |d_lag| R w sin(2 theta): out in the quadrant where both extend, in opposite."""
    from hydroservo.model.machine import Machine

    press = hs.load_machine("press_cylinder").linear_limit()
    design = axes.drive_design(press, {"pressure_gain": 0.0})
    plant = press.x.plant
    lag_out = 1.0 / design.x.Kv
    lag_in = lag_out * plant.rated_velocity(1) / plant.rated_velocity(-1)
    bulge = 0.5 * (lag_in - lag_out) * 40.0 / 60.0  # in: |d_lag| R w, R = 1 in
    run = simulate_circular_test(design, press, 1.0, 40.0, "ccw").runs[0]
    quadrant = (np.degrees(run.theta) % 360 // 90).astype(int)
    assert run.dr_in[quadrant == 0].max() == pytest.approx(bulge, rel=0.2)
    assert run.dr_in[quadrant == 2].min() == pytest.approx(-bulge, rel=0.25)
    assert max(abs(run.dr_in[quadrant == q]).max() for q in (1, 3)) < 0.5 * bulge
    equal = {"area_b": plant.area_a}  # a double-rod cylinder: no direction to tell
    double = Machine.from_mapping(equal, source="double.toml", base=press)
    round_ = simulate_circular_test(
        axes.drive_design(double, {"pressure_gain": 0.0}), double, 1.0, 40.0, "ccw"
    )
    assert round_.figures["G_b"] < 0.05 * bulge
