"""The axis as a choice: machine files naming a plant and a controller, their contracts'
checks, and the paper's machine unchanged by them."""

import math

import pytest

import hydroservo as hs
from hydroservo.model import axes, contracts
from hydroservo.model.controllers.cascade import Cascade, notch_coefficients
from hydroservo.model.machine import Machine, write_machine
from hydroservo.model.plants.ballscrew import BallScrew

BALLSCREW = {
    "units": "SI",
    "plant": "ballscrew",
    "controller": "cascade",
    "J_motor": 5e-3,
    "lead": 0.01,
    "mass": 500.0,
    "k_axial": 2e8,
    "torque_constant": 1.1,
    "Kv": 40.0,
    "Kp": 1.5,
    "Tn": 0.01,
}


def machine(**changes):
    return Machine.from_mapping({**BALLSCREW, **changes}, source="test.toml")


def test_the_paper_machine_is_the_default_plant_and_controller():
    paper = hs.load_machine("paper")
    assert not paper.drive and paper.units == "paper"
    same = Machine.from_mapping(
        {**paper.x.model_dump(), "plant": "paper", "controller": "paper", "units": "paper"},
        source="paper.toml",
    )
    assert same.x == paper.x and same.y == paper.y
    assert (
        paper.model_dump()
        == Machine(x=paper.x, y=paper.y, name="paper", description=paper.description).model_dump()
    )


def test_a_ballscrew_machine_file_reads_plant_and_controller_start():
    m = hs.load_machine("ballscrew")
    assert m.drive and m.units == "SI"
    assert isinstance(m.x.plant, BallScrew) and m.x == m.y
    design = axes.drive_design(m)
    assert design.x.Kv == 40.0 and design.x.position_feedback == "table"
    assert axes.drive_design(m, {"Kv": 25.0}).x.Kv == 25.0  # a design overrides the start


def test_axis_tables_override_top_level_keys():
    m = machine(x={"mass": 300.0, "Kv": 30.0})
    assert m.x.plant.mass == 300.0 and m.y.plant.mass == 500.0
    design = axes.drive_design(m)
    assert (design.x.Kv, design.y.Kv) == (30.0, 40.0)
    assert design.as_dict()["x.Kv"] == 30.0 and design.as_dict()["Kp"] == 1.5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"mass": -1.0}, "test.toml [x axis]: key 'mass': -1 kg is not physical"),
        ({"lead": 10.0}, "key 'lead': 10 m/rev is not physical"),
        ({"k_axial": "stiff"}, "key 'k_axial': must be a number (N/m)"),
        ({"J_mot": 1.0}, "key 'J_mot': not a key of plant ballscrew"),
        ({"plant": "hovercraft"}, "key 'plant': unknown plant 'hovercraft'"),
        ({"controller": "paper"}, "plant ballscrew runs under cascade"),
        ({"units": "paper"}, "plant 'ballscrew' takes units = \"SI\""),
        ({"units": "imperial"}, 'key \'units\': must be "SI" or "paper"'),
        ({"Kv": 0.0}, "key 'Kv': 0 1/s is not physical"),
        ({"position_feedback": "nut"}, "key 'position_feedback': must be one of"),
        ({"notch_hz": [100.0, 200.0, 300.0]}, "key 'notch_hz': at most 2 values"),
        ({"current_max": math.nan}, "key 'current_max': must be a number, not NaN"),
    ],
)
def test_bad_values_are_one_line_naming_file_and_key(changes, message):
    with pytest.raises(hs.InputError) as info:
        machine(**changes)
    text = str(info.value)
    assert message in text and "\n" not in text, text


def test_a_missing_plant_value_is_named():
    data = dict(BALLSCREW)
    del data["k_axial"]
    with pytest.raises(hs.InputError, match=r"key .k_axial.: missing .*N/m"):
        Machine.from_mapping(data, source="test.toml")


def test_a_missing_controller_value_is_named_when_the_design_is_made():
    data = dict(BALLSCREW)
    del data["Tn"]
    m = Machine.from_mapping(data, source="test.toml")  # a start may be partial
    with pytest.raises(hs.InputError, match="key 'Tn': missing"):
        axes.drive_design(m)
    assert axes.drive_design(m, {"Tn": 0.02}).x.Tn == 0.02


def test_values_that_do_not_fit_together_are_refused():
    with pytest.raises(hs.InputError, match="Nyquist"):
        axes.drive_design(machine(notch_hz=5000.0, notch_width_hz=100.0, notch_depth_db=20.0))
    with pytest.raises(hs.InputError, match="as many widths"):
        axes.drive_design(
            machine(notch_hz=[100.0, 200.0], notch_width_hz=20.0, notch_depth_db=20.0)
        )
    with pytest.raises(hs.InputError, match="whole number of velocity cycles"):
        axes.drive_design(machine(cycle_position=300e-6, cycle_velocity=125e-6))


def test_inf_switches_the_current_limit_off_and_the_integral():
    m = machine(current_max=math.inf, Tn=math.inf)
    assert m.x.plant.current_max == math.inf
    assert axes.drive_design(m).x.pack(m.x.plant)[2] == 0.0  # 1/Tn


def test_a_drive_machine_writes_and_reads_back(tmp_path):
    m = machine(y={"mass": 420.0}, notch_hz=[120.0], notch_width_hz=[30.0], notch_depth_db=[20.0])
    back = hs.load_machine(write_machine(m, tmp_path / "m.toml"))
    assert back.x == m.x and back.y == m.y


def test_a_machine_may_start_from_a_shipped_drive(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text('base = "ballscrew"\nmass = 900.0\nKv = 30.0\n')
    m = hs.load_machine(path)
    assert m.x.plant.mass == 900.0 and axes.drive_design(m).x.Kv == 30.0
    assert m.x.plant.k_axial == hs.load_machine("ballscrew").x.plant.k_axial


def test_the_linear_limit_switches_off_friction_backlash_and_the_current_limit():
    m = machine(friction_coulomb=100.0, backlash=5e-6, current_max=30.0).linear_limit()
    plant = m.x.plant
    assert (plant.friction_coulomb, plant.backlash, plant.current_max) == (0.0, 0.0, math.inf)


def test_the_contracts_describe_their_keys():
    lines = contracts.describe(Cascade)
    assert lines["Kv"].startswith("1/s, (0, 10000]")
    assert set(contracts.required_keys(BallScrew)) == {
        "J_motor",
        "lead",
        "mass",
        "k_axial",
        "torque_constant",
    }


def test_a_notch_has_its_depth_at_its_frequency_and_unit_gain_at_dc():
    import cmath

    period = 125e-6
    b0, b1, b2, a1, a2 = notch_coefficients(150.0, 40.0, 20.0, period)
    assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(1.0)
    z = cmath.exp(1j * 2 * math.pi * 150.0 * period)
    gain = abs((b0 * z * z + b1 * z + b2) / (z * z + a1 * z + a2))
    assert 20 * math.log10(gain) == pytest.approx(-20.0, abs=1e-9)


@pytest.mark.parametrize("name", tuple(axes.PLANTS))
def test_every_plant_declares_what_the_studies_read_of_it(name):
    """A new plant cannot be forgotten by a study: each registered plant class declares
    its controllers (and why no other), its perturbed values and its default fit, each a
    key of its own contract (the studies read these, never a table keyed by plant)."""
    cls = axes.PLANTS[name][0]
    keys = set(contracts.keys(cls))
    for attribute in axes.PLANT_DECLARES:
        assert getattr(cls, attribute, None), (name, attribute)
    assert set(cls.CONTROLLERS) <= set(axes.CONTROLLERS) and cls.CONTROLLERS_WHY
    assert {key for key, _ in cls.PERTURBED} <= keys and set(cls.IDENTIFIED) <= keys
    assert all(0 < spread < 1 for _, spread in cls.PERTURBED)


@pytest.mark.parametrize("name", tuple(axes.CONTROLLERS))
def test_every_controller_declares_its_periods_gains_and_feedforward(name):
    cls = axes.CONTROLLERS[name][0]
    keys = set(contracts.keys(cls))
    assert set(cls.PERIODS) <= keys and set(cls.LOOP_GAINS) <= keys and cls.LOOP_GAINS
    assert cls.FEEDFORWARD is None or cls.FEEDFORWARD in keys
    assert cls.POSITION_GAIN is None or cls.POSITION_GAIN in set(cls.LOOP_GAINS)
    assert any(name in plant.CONTROLLERS for plant, _ in axes.PLANTS.values())


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            {"base": "press_cylinder", "controller": "cascade"},
            "plant cylinder runs under p_ff, not 'cascade': its command is the servo valve's",
        ),
        (
            {"base": "press_cylinder", "controller": "pid"},
            "plant cylinder runs under p_ff, not 'pid': its command is the servo valve's",
        ),
        (
            {"base": "ballscrew", "controller": "p_ff"},
            "plant ballscrew runs under cascade, pid, not 'p_ff': a motor's current",
        ),
        (
            {"base": "linear_motor", "controller": "p_ff"},
            "plant linear_motor runs under cascade, pid, not 'p_ff': a motor's current",
        ),
        (
            {"base": "paper", "controller": "cascade"},
            "the paper's plant runs under the paper's controller, not 'cascade': the paper's",
        ),
    ],
)
def test_a_combination_without_physical_sense_is_refused_with_its_reason(tmp_path, table, message):
    """Refused in one line when the machine file is read (every command reads it first)."""
    path = tmp_path / "m.toml"
    path.write_text("".join(f'{k} = "{v}"\n' for k, v in table.items()))
    with pytest.raises(hs.InputError) as info:
        hs.load_machine(path)
    text = str(info.value)
    assert message in text and "\n" not in text and str(path) in text, text
