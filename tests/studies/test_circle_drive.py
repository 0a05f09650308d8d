"""The circular test on an SI drive axis: the ball screw under the cascade, in its linear
limit with the feedforward off, against its discrete closed position loop (issue 22)."""

import math

import pytest

import hydroservo as hs
from hydroservo.model import axes
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.studies.circle import simulate_circular_test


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
