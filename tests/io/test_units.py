"""Units at the edges (hydroservo.io.units): every spelling of a length, speed or limit
key reads to the same model value; two spellings of one key, or an unknown unit, are
refused in one line; reports in mm rename the inch keys (and mils) _mm, in mm."""

import pytest

from hydroservo.errors import InputError
from hydroservo.io import units
from hydroservo.model.design import Design
from hydroservo.model.machine import load_machine

LIMITS = (
    "max_velocity_in_per_s",
    "max_acceleration_in_per_s2",
    "max_jerk_in_per_s3",
    "blend_tolerance_in",
)
# one value in each spelling: 2 in/s, 20 in/s^2, 500 in/s^3, 0.001 in
SPELLINGS = {
    "in": {
        "max_velocity_in_per_s": 2.0,
        "max_acceleration_in_per_s2": 20.0,
        "max_jerk_in_per_s3": 500.0,
        "blend_tolerance_in": 0.001,
    },
    "mm": {
        "max_velocity_mm_per_s": 50.8,
        "max_acceleration_mm_per_s2": 508.0,
        "max_jerk_mm_per_s3": 12700.0,
        "blend_tolerance_mm": 0.0254,
    },
    "m": {
        "max_velocity_m_per_s": 0.0508,
        "max_acceleration_m_per_s2": 0.508,
        "max_jerk_m_per_s3": 12.7,
        "blend_tolerance_m": 2.54e-5,
    },
    "um": {
        "max_velocity_um_per_s": 50800.0,
        "max_acceleration_um_per_s2": 508000.0,
        "max_jerk_um_per_s3": 12.7e6,
        "blend_tolerance_um": 25.4,
    },
    "per minute": {
        "max_velocity_mm_per_min": 3048.0,
        "max_acceleration_mm_per_s2": 508.0,
        "max_jerk_in_per_s3": 500.0,
        "blend_tolerance_mm": 0.0254,
    },
    "in per minute": {
        "max_velocity_in_per_min": 120.0,
        "max_acceleration_in_per_s2": 20.0,
        "max_jerk_in_per_s3": 500.0,
        "blend_tolerance_in": 0.001,
    },
}


def _machine_file(tmp_path, lines: dict, tables: str = "") -> str:
    text = 'base = "paper"\n' + "".join(f"{k} = {v!r}\n" for k, v in lines.items()) + tables
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("spelling", sorted(SPELLINGS))
def test_every_spelling_of_the_motion_limits_reads_to_the_same_inch_values(tmp_path, spelling):
    machine = load_machine(_machine_file(tmp_path, SPELLINGS[spelling]))
    inch = SPELLINGS["in"]
    for axis in machine.axes:
        for key in LIMITS:
            assert getattr(axis, key) == pytest.approx(inch[key], rel=1e-12), (spelling, key)


def test_the_inch_spelling_is_read_bit_for_bit(tmp_path):
    machine = load_machine(_machine_file(tmp_path, {"max_velocity_in_per_s": 0.1 + 0.2}))
    assert machine.x.max_velocity_in_per_s == 0.1 + 0.2


def test_a_per_axis_table_may_override_in_another_spelling(tmp_path):
    path = _machine_file(
        tmp_path, {"max_velocity_in_per_s": 2.0}, "[y]\nmax_velocity_mm_per_s = 25.4\n"
    )
    machine = load_machine(path)
    assert machine.x.max_velocity_in_per_s == 2.0
    assert machine.y.max_velocity_in_per_s == pytest.approx(1.0, rel=1e-12)


def test_geometric_errors_read_in_mm(tmp_path):
    inch = _machine_file(
        tmp_path, {}, "[geometric_errors]\ncyclic_x_amplitude_in = 1e-4\ncyclic_x_pitch_in = 0.2\n"
    )
    a = load_machine(inch).geometric_errors
    (tmp_path / "mm.toml").write_text(
        'base = "paper"\n[geometric_errors]\ncyclic_x_amplitude_um = 2.54\n'
        "cyclic_x_pitch_mm = 5.08\n",
        encoding="utf-8",
    )
    b = load_machine(tmp_path / "mm.toml").geometric_errors
    assert b.cyclic_x_amplitude_in == pytest.approx(a.cyclic_x_amplitude_in, rel=1e-12)
    assert b.cyclic_x_pitch_in == pytest.approx(a.cyclic_x_pitch_in, rel=1e-12)


def test_backlash_and_quadrant_limit_of_a_design_read_in_mm():
    base = {"K1": 5.882, "T1": 0.2499, "T2": 0.02863, "K3": 457.3, "Lm": 0.002301}
    inch = Design.from_mapping({**base, "backlash_in": 0.004, "quadrant_max_in_per_s": 0.5})
    mm = Design.from_mapping({**base, "backlash_mm": 0.1016, "quadrant_max_mm_per_min": 762.0})
    assert mm.backlash_in == pytest.approx(inch.backlash_in, rel=1e-12)
    assert mm.quadrant_max_in_per_s == pytest.approx(inch.quadrant_max_in_per_s, rel=1e-12)


@pytest.mark.parametrize(
    "lines, message",
    [
        (
            {"max_velocity_in_per_s": 2.0, "max_velocity_mm_per_s": 50.8},
            "keys 'max_velocity_in_per_s' and 'max_velocity_mm_per_s' are one value in two",
        ),
        ({"blend_tolerance_cm": 0.01}, "key 'blend_tolerance_cm': unknown unit 'cm'"),
        ({"max_velocity_ft_per_s": 1.0}, "unknown unit 'ft'"),
        ({"max_velocity_in_per_h": 1.0}, "unknown unit 'h'"),
        ({"max_velocity_mm": 1.0}, "max_velocity is a speed, not a length"),
        ({"max_jerk_mm_per_min3": 1.0}, "unknown unit 'min3'"),
    ],
)
def test_two_spellings_or_an_unknown_unit_are_refused_in_one_line(tmp_path, cli, lines, message):
    path = _machine_file(tmp_path, lines)
    with pytest.raises(InputError, match=message):
        load_machine(path)
    result = cli("evaluate", "--design", "A", "--machine", path)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and message in result.stderr, result


def test_two_spellings_in_a_design_are_refused():
    base = {"K1": 5.882, "T1": 0.2499, "T2": 0.02863, "K3": 457.3, "Lm": 0.002301}
    with pytest.raises(InputError, match="'backlash_in' and 'backlash_mm'"):
        Design.from_mapping({**base, "backlash_in": 0.004, "backlash_mm": 0.1})


def test_a_key_that_is_no_spelling_is_left_to_the_model():
    data = {"K1": 1.0, "backlash_ramp_s": 0.01, "squareness_urad": 4.0}
    known = ("K1", "backlash_in", "backlash_ramp_s")
    assert units.accept_spellings(data, known, "f") == data


def test_the_mm_report_renames_inch_and_mil_keys_mm_in_mm():
    inch = {
        "t_f_s": 0.8,
        "max_abs_error_mils": 2.0,
        "peaks": [{"t_s": 0.1, "error_mils": -1.0}],
        "limits": {"max_velocity_in_per_s": [2.0, None], "blend_tolerance_in": 0.001},
        "mean_radius_change": {"in": 1e-4, "method": "text"},
        "G_b": 1e-3,
        "completed": True,
    }
    mm = units.report_dict(inch, "mm", lengths=("G_b",))
    assert mm == {
        "t_f_s": 0.8,
        "max_abs_error_mm": 2.0 * 0.0254,
        "peaks": [{"t_s": 0.1, "error_mm": -0.0254}],
        "limits": {"max_velocity_mm_per_s": [2.0 * 25.4, None], "blend_tolerance_mm": 0.0254},
        "mean_radius_change": {"mm": 1e-4 * 25.4, "method": "text"},
        "G_b": 1e-3 * 25.4,
        "completed": True,
    }
    assert units.report_dict(inch, "in") is inch


def test_report_units_in_force_and_refused_values():
    assert units.current_report_units().name == "in"
    with units.report_units("mm") as shown:
        assert units.current_report_units() is shown and shown.small_label == "um"
        assert shown.key("following_error_in") == "following_error_mm"
    assert units.current_report_units().name == "in"
    with pytest.raises(InputError, match="--units: must be mm or in, got 'cm'"):
        units.check_report_units("cm")
    with pytest.raises(InputError, match="key 'units': must be one of"):
        units.check_system("metric", "m.toml")


def test_the_shipped_mm_example_is_the_inch_one():
    from pathlib import Path

    examples = Path(__file__).parents[2] / "examples"
    inch = load_machine(examples / "machine-limits.toml")
    mm = load_machine(examples / "machine-limits-mm.toml")
    for key in LIMITS:
        assert getattr(mm.x, key) == pytest.approx(getattr(inch.x, key), rel=1e-12), key
