"""The circular test on the SI drives under the cascade in their linear limit, feedforward
off: the mean radius change is R (|T(e^jwT)| - 1) of the discrete closed position loop
within 1 % (issue 22's acceptance for the ball screw, tests/studies/test_circle_drive.py;
here on the linear motor too).

Not under the test PIDs of drive_combinations: their integral's slow closed-loop pole
(about I/P = 5 1/s on the ball screw) has not died away within the test's circle, which
starts from the steady following of a straight line (measured 3 % off |T| there)."""

import pytest

from drive_combinations import PLANTS, drive_machine
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.simulation.run import Simulation
from hydroservo.studies.circle import simulate_circular_test

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

FEEDFORWARD_OFF = {"ff_velocity": 0.0, "ff_accel": 0.0}


@pytest.mark.parametrize("plant", PLANTS)
def test_mean_radius_change_is_the_closed_loops_gain(plant):
    machine = drive_machine(plant, "cascade", linear=True)
    design = Simulation(machine).axes.design(FEEDFORWARD_OFF)
    closed = drive_loops(machine.x.plant, design.x).closed
    radius_in, feed_in_per_min = 0.5, 200.0
    omega = feed_in_per_min / 60.0 / radius_in
    theory = radius_in * (abs(frequency_response(closed, [omega])[0]) - 1.0)
    result = simulate_circular_test(design, machine, radius_in, feed_in_per_min, "ccw")
    measured = result.figures["mean_radius_change"]["in"]
    assert abs(theory) > 1e-6  # the loop's gain at the circle's frequency is not 1
    assert measured == pytest.approx(theory, rel=0.01)
