"""The cylinder's softest position and the optimizers' stability constraint over its stroke
(no simulation: the linearisations alone)."""

import dataclasses

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.machine import load_machine
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.model.stability.operating import constraint_points
from hydroservo.simulation.margins import constraint_margins


@pytest.fixture(scope="module")
def press():
    return load_machine("press_cylinder")


def test_the_softest_position_is_the_lowest_natural_frequency_along_the_stroke(press):
    plant = press.x.plant
    positions = np.linspace(-plant.stroke / 2, plant.stroke / 2, 20001)
    lowest = positions[np.argmin([plant.natural_frequency(x) for x in positions])]
    assert plant.softest_position() == pytest.approx(lowest, abs=plant.stroke / 20000)
    assert plant.softest_position() > 0.05 * plant.stroke  # a single rod: towards extended
    equal = dataclasses.replace(plant, area_b=plant.area_a, dead_volume_b=plant.dead_volume_a)
    assert equal.softest_position() == pytest.approx(0.0, abs=1e-12)


def test_the_constraint_holds_at_the_ends_middle_and_softest_point_both_ways(press):
    points = constraint_points(press)
    assert {p.direction for p in points} == {"extend", "retract"}
    fractions = sorted({p.fraction for p in points})
    assert fractions[0] == 0.1 and fractions[-1] == 0.9 and 0.5 in fractions
    assert len(fractions) == 4  # the softest, 69 % of the stroke here
    assert constraint_points(load_machine("ballscrew")) == (None,)


def test_a_gain_that_passes_at_mid_stroke_fails_where_the_oil_is_softest(press):
    # Kv 24 1/s meets 6 dB / 45 deg at mid-stroke extending (what margins states by
    # default) but not at the softest position: the constraint refuses it.
    design = {"Kv": 24.0}
    assert hs.margins(design, machine=press).meets_requirement
    every = constraint_margins(design, press)
    assert not all(result.meets_requirement for result in every)
    slack = np.min([StabilityRequirement().slack(r) for r in every], axis=0)
    assert np.any(slack < 0)
    assert all(r.meets_requirement for r in constraint_margins({"Kv": 20.0}, press))
