"""A sensitivity report's quantities in the report units in force (no kernel run: the
result is built from numbers)."""

import pytest

from hydroservo.io.units import report_units
from hydroservo.model.design import load_design
from hydroservo.studies.sensitivity import SensitivityResult


def _result():
    return SensitivityResult(
        load_design("A"),
        {"machine": "paper"},
        0.01,
        ("index", "max_abs_error_mils", "peak_1_mils"),
        (0.5, 2.0, -1.0),
        ({"parameter": "K1", "values": [-1.0, 0.5, 0.25]},),
        None,
    )


def test_a_mm_report_names_and_scales_its_lengths_and_reads_back():
    with report_units("mm"):
        data = _result().to_dict()
    assert data["quantities"] == ["index", "max_abs_error_mm", "peak_1_mm"]
    assert data["base"] == pytest.approx([0.5, 2.0 * 0.0254, -1.0 * 0.0254])
    assert data["rows"][0]["values"] == [-1.0, 0.5, 0.25]  # normalised: no unit
    back = SensitivityResult.from_dict(data)
    assert back.quantities == _result().quantities
    assert back.base == pytest.approx(_result().base)


def test_an_inch_report_is_as_it_was():
    data = _result().to_dict()
    assert data["quantities"] == ["index", "max_abs_error_mils", "peak_1_mils"]
    assert data["base"] == [0.5, 2.0, -1.0]
