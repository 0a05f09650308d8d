"""An SI drive design's compensations (model/controllers/compensation.py): design keys in
SI in any length spelling, checked, packed into the drive kernel's common slots, tuned
by the optimizers' extra coordinates (no kernel runs here)."""

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.model import axes
from hydroservo.model import drive_layout as layout
from hydroservo.model.design import write_design
from hydroservo.studies.optimize.space import DRIVE_BACKLASH_M, ParameterSpace, compensation_extra


@pytest.fixture(scope="module")
def ballscrew():
    return hs.load_machine("ballscrew")


def test_design_keys_in_any_spelling_on_both_axes(ballscrew):
    design = axes.drive_design(ballscrew, {"backlash_um": 8.0, "quadrant_max_mm_per_s": 2.0})
    assert design.compensations == pytest.approx({"backlash_m": 8e-6, "quadrant_max_m_per_s": 2e-3})
    assert design.x.Kv == 40.0  # the machine's start value stays
    moved = design.replace(ccc_gain=0.5, Kv=30.0)
    assert moved.compensation.ccc_gain == 0.5 and moved.x.Kv == moved.y.Kv == 30.0
    assert moved.as_table()["backlash_m"] == pytest.approx(8e-6)
    rows = axes.parameter_rows(ballscrew, moved)
    assert np.allclose(rows[:, layout.K_BACKLASH], 8e-6)
    assert np.allclose(rows[:, layout.K_CCC], 0.5)
    assert np.all(rows[:, layout.K_AT_MOTOR] == 0.0)  # the shipped screw reads the table


def test_a_design_file_with_compensations_reads_back(ballscrew, tmp_path):
    design = axes.drive_design(ballscrew, {"quadrant_gain_s": 0.5, "quadrant_tau_s": 0.02})
    write_design(design, tmp_path / "d.toml")
    again = axes.as_drive_design(ballscrew, tmp_path / "d.toml")
    assert again == design


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"quadrant_gain_s": 0.5}, "needs a quadrant_tau_s"),
        ({"backlash_m": 0.01}, "key 'backlash_m'"),
        ({"backlash_cm": 1.0}, "unknown unit 'cm'"),
        ({"backlash_mm": 0.01, "backlash_m": 1e-5}, "two spellings"),
        ({"FF1": 0.5}, "key 'FF1'"),
    ],
)
def test_what_does_not_fit_is_refused_in_one_line(ballscrew, values, message):
    with pytest.raises(InputError, match=message):
        axes.drive_design(ballscrew, values, "--set")


def test_the_optimizers_tune_them_within_their_si_ranges(ballscrew):
    start = axes.drive_design(ballscrew)
    extra = compensation_extra(("backlash", "quadrant", "ccc"), start, ballscrew)
    assert extra["backlash_m"][1:3] == (0.0, 2.0 * DRIVE_BACKLASH_M)  # no backlash: 20 um
    assert set(extra) == {
        "backlash_m",
        "quadrant_gain_s",
        "quadrant_tau_s",
        "quadrant_hold_s",
        "quadrant_max_m_per_s",
        "ccc_gain",
        "ccc_integral_per_s",
    }
    space = ParameterSpace.around(start, extra=extra, keys=())
    u = space.upper.copy()
    tuned = space.design(u)
    assert tuned.compensation.ccc_gain == pytest.approx(1.0)
    assert tuned.x == start.x  # the controller's values held
    assert not space.command_extra
    with pytest.raises(InputError, match="the paper's compensations"):
        compensation_extra(("ff",), start, ballscrew)
    assert math.isclose(space.parameters(u)["quadrant_max_m_per_s"], 0.005)
