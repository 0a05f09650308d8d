"""The predicted fix of a measured circular test (issue 24, studies/accept/fix.py): the
machine identified from the circle, each servo fault's setting with its simulated
before/after, the mechanical corrections."""

import json
import math

import numpy as np
import pytest

import hydroservo as hs
from drive_combinations import machine_file
from hydroservo.errors import InputError
from hydroservo.model import axes
from hydroservo.model.machine import GeometricErrors
from hydroservo.studies.accept import circle_fit, fix
from hydroservo.studies.circle.result import CircularTestResult
from hydroservo.studies.circle.runs import CircleRun

UM = 1 / 25400.0  # in per um
SLACK = "examples/ballscrew-slack.toml"  # 10 um backlash, 600 N friction, y Kv 25 (x 40)


def _slack():
    machine = hs.load_machine(SLACK)
    return machine, axes.drive_design(machine)


def _wrong_start():
    """An identified machine's start: the shipped screw read at the motor, its backlash,
    friction and y gain off the truth (5 um, 300 N, Kv 40 against 10 um, 600 N, 25)."""
    machine = hs.load_machine("ballscrew").replace(backlash=5e-6, friction_coulomb=300.0)
    return machine, axes.drive_design(machine, {"position_feedback": "motor"})


def _measured(radius_mm, feed_mm_per_min, machine=None, design=None, seed=1):
    machine, design = (machine, design) if machine else _slack()
    test = circle_fit.simulate_test(
        machine, design, radius_mm / 25.4, feed_mm_per_min / 25.4, ("ccw", "cw")
    )
    return circle_fit.sampled_test(test, 0.1, 0.05 * UM, seed)


def _stub_test(figures, directions=("ccw", "cw")):
    """A test with given figures (its runs a perfect circle), for what needs no simulation."""
    theta = np.radians(np.arange(0.0, 360.0, 1.0))
    runs = tuple(
        CircleRun.from_dr(d, 1.0, theta * (1 if d == "ccw" else -1), 0 * theta) for d in directions
    )
    return CircularTestResult(1.0, 40.0, runs, {"G_b": 0.0, **figures}, "stub")


# --- without simulation -------------------------------------------------------------------


def test_settings_go_to_their_axis_and_the_compensations_together():
    design = axes.drive_design(hs.load_machine("ballscrew"))
    settings = {"y.Kv": 55.0, **fix.PULSE, "quadrant_max_m_per_s": 1e-3, "backlash_m": 8e-6}
    changed = fix.apply_settings(design, settings)
    assert (changed.x.Kv, changed.y.Kv) == (design.x.Kv, 55.0)
    assert changed.compensation.quadrant_tau_s == fix.PULSE["quadrant_tau_s"]
    assert changed.compensation.backlash_m == 8e-6
    units = fix.settings_units(changed, settings)
    assert units["y.Kv"] == "1/s" and units["backlash_m"] == "m"
    assert units["quadrant_max_m_per_s"] == "m/s"
    with pytest.raises(InputError, match="axis is x or y"):
        fix.apply_settings(design, {"z.Kv": 1.0})
    with pytest.raises(InputError, match="Kv"):
        fix.apply_settings(design, {"y.Kv": -1.0})


def test_a_machine_the_fix_cannot_simulate_is_refused_in_one_line(tmp_path):
    test = _stub_test({})
    with pytest.raises(InputError, match="units"):
        fix.predict_fix(test, units="cm")
    assert fix.fix_unavailable(units="in") is None  # the paper's servo, taken as given
    assert fix.fix_unavailable(units="mm") is None  # the shipped ball screw
    assert fix.fix_unavailable(SLACK) is None
    pid = machine_file(tmp_path, "ballscrew", "pid")  # its lag is not one key
    assert "no single position-loop gain" in fix.fix_unavailable(pid)
    with pytest.raises(InputError, match="no single position-loop gain") as found:
        fix.predict_fix(test, pid)
    assert "\n" not in str(found.value)
    with pytest.raises(InputError, match="the paper's servo is taken as given"):
        circle_fit.fit_machine_to_circle(test, hs.load_machine("paper"), None)


def test_the_paper_servo_takes_its_own_keys():
    design = hs.load_design("A")
    settings = fix._own_keys(design, {"backlash_m": 0.0254e-3, "quadrant_max_m_per_s": 0.0254})
    assert settings == pytest.approx({"backlash_in": 1e-3, "quadrant_max_in_per_s": 1.0})
    changed = fix.apply_settings(
        design, {**settings, "quadrant_gain_s": 0.5, "quadrant_tau_s": 0.02}
    )
    assert (
        changed.backlash_in == 1e-3 and changed.quadrant_gain_s == 0.5 and changed.K1 == design.K1
    )
    assert fix.settings_units(design, settings) == {
        "backlash_in": "in",
        "quadrant_max_in_per_s": "in/s",
    }
    drive = axes.drive_design(hs.load_machine("ballscrew"))
    assert fix._own_keys(drive, {"backlash_m": 1e-5}) == {"backlash_m": 1e-5}


def test_servo_faults_are_fixed_only_above_their_floors():
    spike = {"height_in": 0.3 * UM, "width_deg": 1.0}
    over = {"servo_mismatch_ms": 0.03, "backlash": {"x_in": 0.0, "y_in": -0.3 * UM}}
    assert fix._servo_faults(_stub_test({**over, "reversal_spikes": [spike]})) == [
        "servo_mismatch",
        "backlash",
        "reversal_spikes",
    ]
    under = {"servo_mismatch_ms": 0.01, "backlash": {"x_in": 0.1 * UM, "y_in": 0.1 * UM}}
    noise = {**spike, "width_deg": 0.0}  # a spike within the noise has no width
    assert fix._servo_faults(_stub_test({**under, "reversal_spikes": [noise]})) == []
    one_way = _stub_test({"servo_mismatch_ms": math.nan}, ("ccw",))
    assert fix._servo_faults(one_way) == []


def test_mechanical_corrections_take_the_servo_share_off():
    measured = _stub_test({"squareness": {"urad": 21.0}, "scale_mismatch": {"ppm": 250.0}})
    servo = _stub_test({"squareness": {"urad": 1.0}, "scale_mismatch": {"ppm": 50.0}})
    found = fix.mechanical_corrections(measured, servo)
    assert found["squareness"]["mechanical_urad"] == pytest.approx(20.0)
    assert found["squareness"]["compensation_urad"] == pytest.approx(-20.0)
    assert found["scale_mismatch"]["x_compensation_ppm"] == pytest.approx(-200.0)
    assert {v["kind"] for v in found.values()} == {"mechanical"}
    assert "straightness" not in found  # the circle's own fit has none
    diagnosis = {"straightness": {"value": 3.0, "unit": "um"}, "squareness": {"value": 5.0}}
    found = fix.mechanical_corrections(measured, None, diagnosis)
    assert found["straightness"]["compensation_in"] == pytest.approx(-3.0 * UM)
    assert found["squareness"]["compensation_urad"] == pytest.approx(-5.0)
    with pytest.raises(InputError, match="straightness"):
        fix.mechanical_corrections(measured, None, {"straightness": {"value": 3, "unit": "s"}})


def test_the_projector_takes_out_centre_and_common_ellipses_not_the_servo_ellipse():
    q = circle_fit.servo_projector(("ccw", "cw"))
    angles = np.radians(np.arange(0.0, 360.0, 0.1))
    common = np.tile(np.cos(2 * angles) + 0.3 * np.sin(angles), 2)
    flipping = np.concatenate([np.sin(2 * angles), -np.sin(2 * angles)])
    mean = np.ones(2 * angles.size)
    for shape, kept in ((common, 0.0), (flipping, 1.0), (mean, 1.0)):
        left = shape - q @ (q.T @ shape)
        assert np.linalg.norm(left) == pytest.approx(kept * np.linalg.norm(shape), abs=1e-9)


# --- simulated (the drive kernel: CI's second step) ----------------------------------------


@pytest.fixture(scope="module")
def small():
    """A measured test of the slack machine on a small, fast circle (R 10 mm, F 2000)."""
    return _measured(10.0, 2000.0)


@pytest.mark.slow
def test_the_servo_is_identified_from_the_circle_alone(small):
    start = _wrong_start()
    found = circle_fit.fit_machine_to_circle(small, *start)
    values = found.values
    assert values["backlash_m"] == pytest.approx(10e-6, rel=0.01)
    assert values["friction_coulomb_N"] == pytest.approx(600.0, rel=0.01)
    assert values["Kv_x_per_s"] == pytest.approx(40.0, rel=0.01)
    assert values["Kv_y_per_s"] == pytest.approx(25.0, rel=0.01)
    assert found.start["friction_coulomb_N"] == 300.0  # moved, not started at the truth
    assert found.rms_um < 0.06  # the noise's 0.05 um: nothing left but it
    assert found.design.y.Kv == pytest.approx(25.0, rel=0.01)


@pytest.mark.slow
def test_each_fix_lowers_the_predicted_G_b_and_names_its_keys(small, tmp_path):
    machine, design = _slack()
    found = fix.predict_fix(small, machine, design, identify=False)
    names = [step.name for step in found]
    assert names[:2] == ["servo_mismatch", "backlash"]
    assert found.settings["y.Kv"] == design.x.Kv  # the lagging axis raised to x's
    for step in found:
        assert step.after.figures["G_b"] < step.before.figures["G_b"]
    assert found.after.figures["G_b"] < 0.1 * small.figures["G_b"]
    out = found.to_dict()
    json.dumps(out)
    backlash = out["servo"]["backlash"]
    assert backlash["settings"]["backlash_m"] > 0
    joints = backlash["linuxcnc"]
    assert set(joints) == {"JOINT_0_BACKLASH_in", "JOINT_1_BACKLASH_in"}
    mean = 0.5 * sum(joints.values())
    assert mean * 0.0254 == pytest.approx(backlash["settings"]["backlash_m"], rel=1e-9)
    assert backlash["paper_design"]["backlash_in"] * 0.0254 == backlash["settings"]["backlash_m"]
    assert out["servo"]["servo_mismatch"]["servo_mismatch_predicted_ms"] == pytest.approx(
        0.0, abs=0.05
    )
    drawn = found.plot(tmp_path / "fix.png")
    assert len(drawn.axes) == 2 * (1 + len(names)) and (tmp_path / "fix.png").stat().st_size


@pytest.mark.slow
def test_one_direction_has_no_mismatch_but_the_identified_lags_tell_it():
    machine, design = _slack()
    test = circle_fit.simulate_test(machine, design, 10 / 25.4, 2000 / 25.4, ("ccw",))
    measured = circle_fit.sampled_test(test, 0.1, 0.05 * UM, 2)
    assert math.isnan(measured.figures["servo_mismatch_ms"])
    found = fix.predict_fix(measured, *_wrong_start())
    assert found.settings["y.Kv"] == pytest.approx(40.0, rel=0.02)
    step = found.to_dict()["servo"]["servo_mismatch"]
    assert step["servo_mismatch_measured_ms"] is None
    assert step["servo_mismatch_identified_ms"] == pytest.approx(1e3 / 40 - 1e3 / 25, rel=0.02)


@pytest.mark.slow
def test_mechanical_faults_come_back_with_the_servo_share_taken_off():
    """Squareness 20 urad and scale mismatch 200 ppm (split: a scale common to the axes
    reads as a mean radius change, which the fit takes for lag) on a small, fast circle,
    where the axes' different dynamic gains read as 5000 ppm of scale."""
    machine, design = _slack()
    errors = GeometricErrors(squareness_urad=20.0, scale_x_ppm=100.0, scale_y_ppm=-100.0)
    bent = machine.model_copy(update={"geometric_errors": errors})
    measured = _measured(10.0, 2000.0, bent, design)
    assert abs(measured.figures["scale_mismatch"]["ppm"] - 200.0) > 1000.0  # the servo's share
    found = fix.predict_fix(measured, *_wrong_start())
    mechanical = found.mechanical
    assert mechanical["squareness"]["compensation_urad"] == pytest.approx(-20.0, abs=1.0)
    assert mechanical["scale_mismatch"]["x_compensation_ppm"] == pytest.approx(-200.0, rel=0.05)
    assert found.identified.values["Kv_y_per_s"] == pytest.approx(25.0, rel=0.01)
    # the machine given with its geometric errors: simulated without them (the servo's share)
    given = fix.predict_fix(measured, bent, design, identify=False).mechanical
    assert given["squareness"]["compensation_urad"] == pytest.approx(-20.0, abs=1.0)


@pytest.mark.slow
def test_applied_to_the_true_machine_the_fix_gives_the_predicted_G_b():
    """The issue's acceptance: quadrant glitches (600 N friction) and 10 um backlash, R 50
    mm, F 1000 mm/min, both directions, 0.1 deg samples, 0.05 um noise; the fix predicted
    from the measurement alone, from a start off the truth, applied to the true machine."""
    machine, design = _slack()
    measured = _measured(50.0, 1000.0, machine, design)
    found = fix.predict_fix(measured, *_wrong_start())
    assert [step.name for step in found] == ["servo_mismatch", "backlash", "reversal_spikes"]
    predicted = found.after.figures["G_b"]
    true = circle_fit.simulate_test(
        machine,
        fix.apply_settings(design, found.settings),
        measured.radius_in,
        measured.feed_in_per_min,
        measured.directions,
    )
    assert true.figures["G_b"] == pytest.approx(predicted, rel=0.10)
    assert predicted < 0.05 * measured.figures["G_b"]  # the fix does something
    out = found.to_dict()
    spikes = out["servo"]["reversal_spikes"]
    assert spikes["spike_predicted_in"] < 0.5 * spikes["spike_before_in"]
    limit = spikes["settings"]["quadrant_max_m_per_s"]
    assert spikes["paper_design"]["quadrant_max_in_per_s"] == pytest.approx(limit / 0.0254)
    mechanical = out["mechanical"]  # none on this machine: the ellipses are the servo's
    assert abs(mechanical["squareness"]["mechanical_urad"]) < 1.0
    assert abs(mechanical["scale_mismatch"]["mechanical_ppm"]) < 5.0


@pytest.mark.slow
def test_the_paper_servo_is_fixed_as_given_in_its_own_keys():
    """The worn machine's ballbar files (examples/make_measurements.py: design A on
    examples/worn.toml): the worn machine taken as given simulates the measured G_b, and
    its fix is the quadrant pulse in the paper's keys (no servo mismatch fix, and no
    backlash compensation where it would not lower G_b)."""
    from hydroservo.studies.circle import measured_circular_test

    files = ["examples/ballbar-ccw.csv", "examples/ballbar-cw.csv"]
    measured = measured_circular_test(files, radius_in=1.0, feed_in_per_min=40.0)
    found = fix.predict_fix(measured, "examples/worn.toml")
    assert found.identified is None and "as given" in found.machine
    assert found.before.figures["G_b"] == pytest.approx(measured.figures["G_b"], rel=0.05)
    names = [step.name for step in found]
    assert "servo_mismatch" not in names and "reversal_spikes" in names
    assert set(found.settings) <= set(hs.load_design("A").model_dump())  # the paper's keys
    assert "quadrant_max_in_per_s" in found.settings
    assert found.to_dict()["settings_units"]["quadrant_max_in_per_s"] == "in/s"
    for step in found:
        assert step.after.figures["G_b"] < step.before.figures["G_b"]


def test_a_mechanical_fault_below_its_floor_gets_no_correction():
    """Squareness 0.5 urad, scale 3 ppm, straightness 0.1 um: under the issue's floors (1
    urad, 5 ppm, 0.2 um), so no correction is recommended; above them, one is."""
    small = {
        "squareness": {"value": 0.5, "unit": "urad"},
        "scale_mismatch": {"value": 3.0, "unit": "ppm"},
        "straightness": {"value": 0.1, "unit": "um"},
    }
    measured = _stub_test({"squareness": {"urad": 0.0}, "scale_mismatch": {"ppm": 0.0}})
    found = fix.mechanical_corrections(measured, None, small)
    for name, key in (
        ("squareness", "compensation_urad"),
        ("scale_mismatch", "x_compensation_ppm"),
        ("straightness", "compensation_in"),
    ):
        assert found[name]["needed"] is False
        assert found[name][key] == 0.0
    large = {
        "squareness": {"value": 1.5, "unit": "urad"},
        "scale_mismatch": {"value": 6.0, "unit": "ppm"},
        "straightness": {"value": 0.3, "unit": "um"},
    }
    found = fix.mechanical_corrections(measured, None, large)
    assert found["squareness"]["compensation_urad"] == pytest.approx(-1.5)
    assert found["scale_mismatch"]["x_compensation_ppm"] == pytest.approx(-6.0)
    assert found["straightness"]["compensation_in"] == pytest.approx(-0.3 * UM)
    assert all(found[n]["needed"] for n in ("squareness", "scale_mismatch", "straightness"))
