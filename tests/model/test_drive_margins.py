"""The linear analysis of the SI drive axes (issue 22): each controller's own loops (the
cascade's velocity and position loops, a PID's or a cylinder's position loop), no paper
servo's shaft-spring variant, a cylinder linearised at a stated and chosen piston
position and direction, and every result's JSON read back. Linear algebra only (no drive
kernel): fast."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import hydroservo as hs
from drive_combinations import COMBINATIONS, drive_machine, machine_file
from hydroservo.errors import InputError
from hydroservo.model.machine import Machine
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops
from hydroservo.model.stability.operating import OperatingPoint, parse_operating_point
from hydroservo.model.stability.result import MarginsResult

PLANTS = [*COMBINATIONS, ("cylinder", "p_ff")]


def machine_of(plant: str, controller: str) -> Machine:
    return (
        hs.load_machine("press_cylinder")
        if plant == "cylinder"
        else drive_machine(plant, controller)
    )


def double_rod(**changes) -> Machine:
    """The shipped press with equal areas, without friction: its hydraulic mode undamped."""
    press = hs.load_machine("press_cylinder")
    values = {
        "area_a": press.x.plant.area_b,
        "friction_coulomb": 0.0,
        "friction_stribeck": 0.0,
        "friction_viscous": 0.0,
        **changes,
    }
    return Machine.from_mapping(values, source="double.toml", base=press)


@pytest.mark.parametrize(("plant", "controller"), PLANTS)
def test_the_json_reads_back_for_every_plant(plant, controller):
    result = hs.margins(None, machine_of(plant, controller), compare=True)
    data = json.loads(json.dumps(result.to_dict()))
    again = MarginsResult.from_dict(data)
    assert again == result and again.to_dict() == data
    assert again.design == result.design and data["controller"] == controller
    assert data["spring"] is None  # the paper servo's variant: not a drive's
    loops = ("velocity", "position") if controller == "cascade" else ("position",)
    assert result.loops == again.loops == loops and data["loops"] == list(loops)
    assert set(data["rigid"]["x"]) == set(loops)
    figures = again.closed_loop("x", "position")
    assert figures == result.closed_loop("x", "position")
    assert again.following_error_in("x") == result.following_error_in("x")
    assert ("operating_point" in data) == (plant == "cylinder")
    assert ("rigid_screw" in data) == (plant == "ballscrew")  # its comparison
    assert again.rigid_screw == result.rigid_screw


def test_a_per_axis_drive_design_reads_back():
    machine = Machine.from_mapping(
        {"y": {"Kv": 30.0, "mass": 700.0}},
        source="per-axis.toml",
        base=hs.load_machine("ballscrew"),
    )
    result = hs.margins(None, machine, compare=True)
    data = json.loads(json.dumps(result.to_dict()))
    assert result.axis_names == ("x", "y") and (data["design"]["x.Kv"], data["design"]["y.Kv"]) == (
        40.0,
        30.0,
    )
    again = MarginsResult.from_dict(data)
    assert again == result and again.design.y.Kv == 30.0 and len(again.rigid_screw) == 2


def test_the_ball_screw_is_compared_with_its_screw_rigid():
    """The two-mass model beside the same axis with a rigid screw: the compliance costs
    the shipped screw's position loop 10 dB of gain margin, and a screw so stiff (500
    times, undamped, under a light table of 5 kg) that its resonance lies far above the
    Nyquist frequency has the rigid screw's margins within 0.1 dB and 0.1 deg."""
    machine = hs.load_machine("ballscrew")
    result = hs.margins(None, machine, compare=True)
    (screw,) = result.rigid_screw
    two_mass = result.loop("x", "position")
    assert screw.position.gain_margin_db > two_mass.gain_margin_db + 10.0
    assert hs.margins(None, machine).rigid_screw is None  # only when compared
    stiff = Machine.from_mapping(
        {"k_axial": 1e11, "c_axial": 0.0, "mass": 5.0}, source="stiff.toml", base=machine
    )
    compared = hs.margins(None, stiff, compare=True)
    for loop in ("velocity", "position"):
        rigid = getattr(compared.rigid_screw[0], loop)
        assert compared.loop("x", loop).gain_margin_db == pytest.approx(
            rigid.gain_margin_db, abs=0.1
        )
        assert compared.loop("x", loop).phase_margin_deg == pytest.approx(
            rigid.phase_margin_deg, abs=0.1
        )
    assert hs.margins(None, "linear_motor", compare=True).rigid_screw is None


def test_a_one_loop_controllers_loop_is_both_entries():
    result = hs.margins(None, "press_cylinder")
    assert result.loop("x", "velocity") == result.loop("x", "position")
    assert result.meets_requirement == result.requirement.loop_met(result.loop("x", "position"))


def test_the_cylinder_states_where_it_is_linearised():
    result = hs.margins(None, "press_cylinder")
    assert result.operating == OperatingPoint()  # mid-stroke, extending: the default
    point = result.operating_points()["x"]
    plant = result.machine.x.plant
    assert point["piston_position_fraction"] == 0.5 and point["direction"] == "extend"
    assert point["piston_position_in"] * 0.0254 == pytest.approx(0.5 * plant.stroke)
    assert point["natural_frequency_hz"] == pytest.approx(64.6, abs=0.05)  # the file's
    again = MarginsResult.from_dict(json.loads(json.dumps(result.to_dict())))
    assert again.operating == result.operating and again.operating_points() == {
        "x": point,
        "y": point,
    }


def test_position_and_direction_change_the_cylinders_loop():
    machine = hs.load_machine("press_cylinder")
    middle = hs.margins(None, machine)
    near_end = hs.margins(None, machine, operating=OperatingPoint(0.1))
    retracting = hs.margins(None, machine, operating=OperatingPoint(0.5, direction="retract"))
    by_length = hs.margins(None, machine, operating=OperatingPoint(None, 0.04))
    assert by_length.loop("x", "position") == near_end.loop("x", "position")
    gm = [r.loop("x", "position").gain_margin_db for r in (middle, near_end, retracting)]
    assert len({round(g, 6) for g in gm}) == 3
    # the single-rod press's flow gains differ with the direction: another crossover
    assert retracting.loop("x", "position").gain_crossover != pytest.approx(
        middle.loop("x", "position").gain_crossover, rel=1e-3
    )


@pytest.mark.parametrize("fraction", [0.5, 0.15])
def test_the_bode_peak_is_the_hydraulic_natural_frequency(fraction):
    """The open position loop of a frictionless double-rod cylinder peaks at
    sqrt(beta A^2 (1/V_A + 1/V_B)/m) at the piston's position, within 1 %."""
    machine = double_rod()
    plant, controller = machine.x.plant, hs.margins(None, machine).design.x
    point = OperatingPoint(fraction)
    position = point.arguments(plant)["position"]
    va, vb = plant.volumes(position)
    formula = math.sqrt(plant.bulk_modulus * plant.area_a**2 * (1 / va + 1 / vb) / plant.mass)
    loop = drive_loops(plant, controller, point.arguments(plant)).position
    omega = np.linspace(0.5 * formula, 1.5 * formula, 2001)
    gain = np.abs(frequency_response(loop, omega))
    top = omega[np.argmax(gain)]
    found = minimize_scalar(
        lambda w: -abs(frequency_response(loop, [w])[0]),
        bounds=(top - 1e-3 * formula, top + 1e-3 * formula),
        method="bounded",
    ).x
    assert found == pytest.approx(formula, rel=0.01)
    result = hs.margins(None, machine, operating=point)
    stated = result.operating_points()["x"]["natural_frequency_rad_s"]
    assert stated == pytest.approx(formula, rel=1e-12)
    if fraction != 0.5:  # stiffer near an end: the frequency moves as the formula says
        assert formula > 1.05 * plant.natural_frequency(0.0)


def test_the_operating_point_is_checked():
    plant = hs.load_machine("press_cylinder").x.plant
    for make, message in (
        (lambda: OperatingPoint(1.2), "0 \\(retracted\\) to 1"),
        (lambda: OperatingPoint(None, 0.5).arguments(plant), "outside the stroke"),
        (lambda: OperatingPoint(0.5, direction="up"), "extend, retract"),
        (lambda: OperatingPoint(None, None), "fraction of the stroke or a length"),
        (lambda: parse_operating_point("abc", None), "--piston-position: 'abc' is not"),
        (lambda: parse_operating_point("3cm", None), "unknown unit 'cm'"),
        (lambda: parse_operating_point(None, "sideways"), "--direction: must be extend"),
    ):
        with pytest.raises(InputError, match=message):
            make()
    assert parse_operating_point("100mm", "Retract") == OperatingPoint(None, 0.1, "retract")
    assert parse_operating_point("0.25", None) == OperatingPoint(0.25)
    assert OperatingPoint(0.0).arguments(plant)["position"] == -0.5 * plant.stroke  # an end
    with pytest.raises(InputError, match="cylinder axis's"):
        hs.margins(None, "ballscrew", operating=OperatingPoint())
    with pytest.raises(InputError, match="cylinder axis's"):
        hs.margins("A", operating=OperatingPoint())
    with pytest.raises(InputError, match="shaft-spring variant is the paper servo's"):
        hs.margins(None, "ballscrew", spring=True)


def test_margins_cli_names_each_controllers_loops(cli, tmp_path):
    press = cli("margins", "--machine", "press_cylinder")
    assert press.returncode == 0, press.stderr
    assert "x position" in press.stdout and "x velocity" not in press.stdout
    assert "shaft spring" not in press.stdout and "on its loop: yes" in press.stdout
    assert "piston at 200 mm from the retracted end (50 % of the stroke), extending" in (
        " ".join(press.stdout.split())
    )
    screw = cli("margins", "--machine", "ballscrew")
    assert screw.returncode == 0, screw.stderr
    assert "x velocity" in screw.stdout and "x position" in screw.stdout
    assert "shaft spring" not in screw.stdout and "rigid screw: GM (dB)" in screw.stdout
    pid = cli("margins", "--machine", machine_file(tmp_path, "linear_motor", "pid"))
    assert pid.returncode == 0 and "x velocity" not in pid.stdout
    assert "rigid screw" not in pid.stdout  # a linear motor: one mass, nothing to compare
    paper = cli("margins", "--design", "A")
    assert "shaft spring: GM (dB)" in paper.stdout and "x velocity" in paper.stdout


def test_margins_cli_takes_and_states_the_piston_position(cli):
    run = cli(
        "margins",
        "--machine",
        "press_cylinder",
        "--piston-position",
        "4in",
        "--direction",
        "retract",
        "--units",
        "in",
        "--json",
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    point = data["operating_point"]["x"]
    assert point["piston_position_in"] == pytest.approx(4.0)
    assert point["piston_position_fraction"] == pytest.approx(4 * 0.0254 / 0.4)
    assert point["direction"] == "retract"
    expected = hs.margins(None, "press_cylinder", operating=OperatingPoint(None, 0.1016, "retract"))
    assert data["rigid"]["x"]["position"]["gain_margin_db"] == pytest.approx(
        expected.loop("x", "position").gain_margin_db, rel=1e-12
    )
    mm = cli("margins", "--machine", "press_cylinder", "--piston-position", "0.25", "--json")
    data = json.loads(mm.stdout)
    assert data["operating_point"]["x"]["piston_position_mm"] == pytest.approx(100.0)
    again = MarginsResult.from_dict(data)  # a report in mm reads back too
    assert again.operating == OperatingPoint(0.25)
    assert again.feed_in_per_s == pytest.approx(0.4)
    shown = cli("margins", "--machine", "press_cylinder", "--piston-position", "0.25")
    assert "piston at 100 mm from the retracted end (25 % of the stroke)" in " ".join(
        shown.stdout.split()
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--machine", "ballscrew", "--piston-position", "0.5"), "--piston-position: applies"),
        (("--design", "A", "--direction", "retract"), "--direction: applies to a cylinder"),
        (("--machine", "press_cylinder", "--piston-position", "500mm"), "outside the stroke"),
        (("--machine", "press_cylinder", "--piston-position", "-0.1"), "0 \\(retracted\\)"),
        (("--machine", "press_cylinder", "--direction", "up"), "--direction: must be"),
    ],
)
def test_margins_cli_refuses_a_bad_operating_point(cli, args, message):
    import re

    run = cli("margins", *args)
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert re.search(message, run.stderr), run.stderr


@pytest.mark.slow  # over a second of the fast suite
def test_the_bode_plot_is_the_controllers_loops_at_the_operating_point():
    point = OperatingPoint(0.2, direction="retract")
    drawn = hs.margins(None, "press_cylinder", operating=point).plot()
    title = drawn.axes[0].get_title()
    assert "open position loop" in title and "velocity loop" not in title
    assert "piston at 20 % of the stroke, retracting" in title
    labels = [line.get_label() for line in drawn.axes[0].get_lines()]
    assert "position loop" in labels and "velocity loop" not in labels
    screw = hs.margins(None, "ballscrew").plot().axes[0]
    labels = [line.get_label() for line in screw.get_lines()]
    assert {"velocity loop", "position loop"} <= set(labels)
