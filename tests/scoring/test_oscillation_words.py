"""How a found oscillation is told: its swing in the report units in force."""

import math

from hydroservo.io.units import report_units
from hydroservo.scoring.oscillation import Oscillation


def test_a_sustained_swing_is_told_in_the_report_units():
    found = Oscillation("y", 0.0148, 0.0156, "0.2 s after the end of the run")
    assert "swings by 0.0148 in/s (period 0.0156 s)" in found.reason
    with report_units("mm"):
        assert "swings by 0.376 mm/s (period 0.0156 s)" in found.reason
    assert found.reason.startswith("completed in a sustained oscillation")


def test_a_growing_swing_names_no_speed():
    found = Oscillation("x", math.inf, math.nan, "farther than the contour's size")
    with report_units("mm"):
        assert "growing oscillation" in found.description
        assert "/s" not in found.description
