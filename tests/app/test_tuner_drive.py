"""The tuner on the SI drive axes (issue 22): sliders for the chosen controller's values,
the frame of its own simulation and discrete linearisation, the machine's plant values,
its files, the optimizer and the page's logic, in-process (no browser, no server)."""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace

import numpy as np
import pytest

import hydroservo as hs
from drive_combinations import COMBINATIONS, drive_machine, machine_file
from hydroservo.app import Tuner
from hydroservo.app.controls import BOUND_FACTOR, DRIVE_COMPENSATION_KEYS, DRIVE_GROUP
from hydroservo.app.workdir import WorkingFolder
from hydroservo.errors import InputError
from hydroservo.model.stability.drive_linear import linear_response

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

SLIDERS = {
    "cascade": (("Kv", "Kp", "Tn"), ("ff_velocity", "ff_accel", "setpoint_filter_s")),
    "pid": (("P", "I", "D", "FF1", "FF2"), ("FF0", "FF3", "deadband")),
}


@pytest.fixture(scope="module")
def tuners():
    return {(p, c): Tuner(machine=drive_machine(p, c)) for p, c in COMBINATIONS}


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_the_sliders_are_the_controllers_values(tuners, plant, controller):
    tuner = tuners[plant, controller]
    logarithmic, linear = SLIDERS[controller]
    if plant == "ballscrew" and controller == "pid":  # no FF1, FF2 in its start: off
        logarithmic, linear = ("P", "I", "D"), ("FF0", "FF1", "FF2", "FF3", "deadband")
    assert tuple(c.key for c in tuner.controls if not c.linear) == logarithmic
    assert tuple(c.key for c in tuner.controls if c.group == DRIVE_GROUP) == linear
    compensations = tuple(c.key for c in tuner.controls if c.linear and c.group != DRIVE_GROUP)
    assert compensations == DRIVE_COMPENSATION_KEYS  # under every controller
    for key in logarithmic:
        value = tuner.value(key)
        low, high = tuner.bounds[key]
        assert low == pytest.approx(value / BOUND_FACTOR) and high <= value * BOUND_FACTOR
    assert all(tuner.bounds[key][0] == 0.0 < tuner.bounds[key][1] for key in linear)
    assert not {"cycle_position", "cycle_velocity", "servo_period"} & set(tuner.slider_keys)
    if controller == "cascade":  # the velocity loop's gain in the motor's own unit
        assert tuner.control("Kp").unit == ("A s/rad" if plant == "ballscrew" else "A s/m")


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_a_frame_is_the_drives_evaluation_margins_and_discrete_loops(tuners, plant, controller):
    tuner = tuners[plant, controller].copy()
    frame = tuner.frame()
    machine = tuner.machine
    assert frame.evaluation.index == hs.evaluate(None, machine=machine).index
    assert frame.margins.to_dict() == hs.margins(None, machine).to_dict()
    loops = ("velocity", "position") if controller == "cascade" else ("position",)
    assert [(c.axis, c.loop) for c in frame.bode] == [("x", loop) for loop in loops]
    for curve in frame.bode:  # the curves cross where the margins say
        m = curve.margins
        log_w = np.log(curve.omega_rad_s)
        assert curve.omega_rad_s.max() < math.pi / tuner.design.x.cycle_velocity
        gain_at_gc = np.interp(math.log(m.gain_crossover), log_w, curve.magnitude_db)
        phase_at_gc = np.interp(math.log(m.gain_crossover), log_w, curve.phase_deg)
        assert gain_at_gc == pytest.approx(0.0, abs=0.1)
        assert abs(((phase_at_gc + 180.0) + 180) % 360 - 180) == pytest.approx(
            m.phase_margin_deg, abs=0.5
        )
        assert curve.met == frame.margins.requirement.loop_met(m)
    (step,) = frame.step
    cycle = tuner.design.x.cycle_velocity
    command = np.ones(round(step.t_s[-1] / cycle) + 1)
    command[0] = 0.0
    expected = linear_response(machine.x.plant, tuner.design.x, command)
    picked = np.rint(step.t_s / cycle).astype(int)
    assert np.allclose(step.position, expected[picked], atol=1e-9)
    assert step.position[-1] == pytest.approx(1.0, abs=0.02)  # settled, no offset


def test_values_are_set_checked_and_widen_the_bounds(tuners):
    tuner = tuners["ballscrew", "cascade"].copy()
    tuner.set("Kv", "55")
    assert tuner.design.x.Kv == tuner.design.y.Kv == 55.0
    assert tuner.frame().evaluation.index == hs.evaluate({"Kv": 55.0}, machine="ballscrew").index
    tuner.set("Kv", 1000.0)
    assert tuner.bounds["Kv"][1] == 1000.0
    tuner.set("ff_velocity", 0.5)
    assert tuner.design.x.ff_velocity == 0.5
    for key, value, message in (
        ("Kv", "-1", "Kv: must be > 0"),
        ("ff_velocity", "5", "ff_velocity: .*not physical"),
        ("K1", "1", "unknown design parameter 'K1'"),
        ("cycle_velocity", "1e-4", "unknown design parameter"),
        ("Kp", "abc", "'abc' is not a number"),
    ):
        with pytest.raises(InputError, match=message):
            tuner.set(key, value)
    assert tuner.design.x.Kv == 1000.0 and tuner.design.x.ff_velocity == 0.5  # unchanged


def test_the_compensations_have_sliders_from_the_plant_and_reach_the_simulation(tuners):
    """backlash, the quadrant pulse and cross-coupling on a drive: linear sliders from 0
    over the optimizer's ranges (the backlash offset's up to twice the plant's gap, 20 um
    where it has none), set on both axes, in the frame as ``hs.evaluate`` runs them."""
    from hydroservo.studies.optimize.space import DRIVE_BACKLASH_M

    tuner = tuners["ballscrew", "cascade"].copy()
    assert tuner.machine.x.plant.backlash == 0.0  # a preloaded nut: the default span
    assert tuner.bounds["backlash_m"] == (0.0, 2 * DRIVE_BACKLASH_M)
    assert tuner.bounds["quadrant_max_m_per_s"] == (0.0, 0.005)
    assert tuner.bounds["backlash_ramp_s"] == (0.0, 0.1)
    assert all(tuner.control(k).linear and tuner.value(k) == 0.0 for k in DRIVE_COMPENSATION_KEYS)
    tuner.set_machine("backlash", "8e-6")
    assert tuner.bounds["backlash_m"] == (0.0, pytest.approx(16e-6))  # follows the plant's gap
    tuner.set("backlash_m", "8e-6")
    tuner.set("quadrant_gain_s", 0.2)  # a pulse needs a width: the optimizer's start
    assert tuner.design.compensation.quadrant_tau_s == 0.01
    tuner.set("ccc_gain", 0.3)
    assert tuner.design.compensations == {
        "backlash_m": 8e-6,
        "quadrant_gain_s": 0.2,
        "quadrant_tau_s": 0.01,
        "ccc_gain": 0.3,
    }
    values = tuner.design.as_table()
    assert tuner.frame().evaluation.index == hs.evaluate(values, machine=tuner.machine).index
    with pytest.raises(InputError, match="backlash_m"):
        tuner.set("backlash_m", "-1e-6")
    tuner.set("backlash_m", 1e-4)  # typed past the slider's end: it widens
    assert tuner.bounds["backlash_m"][1] == 1e-4
    kv = tuner.design.x.Kv
    tuner.compensations_off()  # the controller alone, its values kept
    assert tuner.design.compensations == {} and tuner.design.x.Kv == kv


def test_the_machine_values_are_the_plants(tuners):
    tuner = tuners["ballscrew", "cascade"].copy()
    assert "k_axial" in tuner.machine_keys() and "JL" not in tuner.machine_keys()
    tuner.set_machine("mass", "700", axis="y")
    assert tuner.per_axis("mass") and tuner.machine.y.plant.mass == 700.0
    frame = tuner.frame()
    assert frame.margins.axis_names == ("x", "y") and len(frame.bode) == 4
    assert "shaft" not in hs_page_margins(tuner, frame)
    assert frame.evaluation.index == hs.evaluate(None, machine=tuner.machine).index
    with pytest.raises(InputError, match="unknown machine value 'JL'"):
        tuner.set_machine("JL", "1")
    with pytest.raises(InputError, match=r"mass \(both axes\).*not physical"):
        tuner.set_machine("mass", "-5")


@pytest.mark.slow
def test_save_load_compare_and_export(tmp_path, tuners):
    tuner = tuners["linear_motor", "pid"].copy()
    tuner.workdir = WorkingFolder(tmp_path)
    tuner.set("P", 30000.0)
    tuner.save("tuned.toml")
    assert hs.margins(tmp_path / "tuned.toml", tuner.machine).design.x.P == 30000.0
    tuner.set("P", 20000.0)
    tuner.load("tuned.toml")
    assert tuner.design.x.P == 30000.0
    assert tuner.compare("tuned.toml").design == tuner.design
    with pytest.raises(InputError, match="compare: A: not a design of this machine's controller"):
        tuner.compare("A")
    (tmp_path / "paper.toml").write_text("K1 = 6.0\n")
    with pytest.raises(InputError, match=r"not a design .* \(key 'K1'\)"):
        tuner.load("paper.toml")
    paths = tuner.export("figures")
    assert [p.name for p in paths] == ["path-error.png", "bode.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


@pytest.mark.slow
def test_optimize_from_here_tunes_the_gains_within_the_sliders(tuners):
    tuner = tuners["ballscrew", "cascade"].copy()
    before = tuner.frame().evaluation.index
    result = tuner.optimize("nelder-mead", max_evals=12)
    assert result.success and result.fun < before
    assert set(result.design) == {"Kv", "Kp", "Tn"}
    for key, value in result.design.items():
        low, high = tuner.bounds[key]
        assert low <= value <= high
    tuner.use(result.design)
    assert tuner.frame().evaluation.index == pytest.approx(result.fun, rel=1e-12)
    tuner.set("ff_velocity", 0.9)
    tuner.set("backlash_m", 2e-6)  # held: not tuned
    tuned = tuner.optimize("nelder-mead", 8, compensations=("ccc",))  # "also tune"
    assert set(tuned.design) == {"Kv", "Kp", "Tn", "backlash_m", "ccc_gain", "ccc_integral_per_s"}
    tuner.use(tuner.optimum(tuned))  # the tuned values over the design it started from
    assert tuner.design.x.ff_velocity == 0.9 and tuner.design.compensation.backlash_m == 2e-6
    assert tuner.design.compensation.ccc_gain == tuned.design["ccc_gain"]
    assert tuner.frame().evaluation.index == pytest.approx(tuned.fun, rel=1e-12)
    with pytest.raises(InputError, match="an SI drive tunes backlash, quadrant, ccc"):
        tuner.optimize("nelder-mead", 8, compensations=("ff",))


class _InPlace:
    """In place of ``threading.Thread`` in the page: runs its target on ``start()``."""

    def __init__(self, target, args=(), daemon=None):
        self.target, self.args = target, args

    def start(self):
        self.target(*self.args)


@pytest.mark.slow
def test_the_page_logic_on_a_drive_without_a_browser(tuners, monkeypatch):
    from hydroservo.app import page as app
    from hydroservo.app.page import TunerPage

    monkeypatch.setattr(app, "threading", SimpleNamespace(Thread=_InPlace, Event=threading.Event))
    page = TunerPage(tuners["ballscrew", "cascade"].copy(), circle=False)
    assert sorted(page.controls) == sorted(page.tuner.slider_keys)
    assert page.drive_card.title.lower() == DRIVE_GROUP
    assert page.compensation_card.title == "Compensations"
    assert page.tune_compensations.options == ["backlash", "quadrant", "ccc"]
    design_column = page.view[0].objects
    assert page.controls["Kv"].view in design_column
    assert page.controls["ff_velocity"].view not in design_column  # in the card
    backlash = page.controls["backlash_m"]  # a small length: in um on an mm page
    assert backlash.slider.title == "backlash_um (um)"
    assert (backlash.slider.start, backlash.slider.end) == (0.0, 40.0)
    backlash.slider.value = 12.0
    assert page.tuner.design.compensation.backlash_m == pytest.approx(12e-6, rel=1e-12)
    assert "compensations: backlash_um 12" in page.summary.text
    assert page.controls["quadrant_max_m_per_s"].slider.title == (
        "quadrant_max_mm_per_s (mm/s, 0 = no limit)"
    )
    page._compensations_off(None)
    assert page.tuner.design.compensations == {} and backlash.slider.value == 0.0
    page.controls["Kv"].slider.value = math.log10(60.0)
    assert page.tuner.design.x.Kv == 60.0 and page.controls["Kv"].text.value == "60"
    index = hs.evaluate({"Kv": 60.0}, machine="ballscrew").index
    assert f'data-index="{index!r}"' in page.summary.text
    control = page.controls["ff_velocity"]
    assert (control.slider.start, control.slider.end, control.slider.value) == (0.0, 2.0, 0.0)
    control.slider.value = 0.8
    assert page.tuner.design.x.ff_velocity == 0.8
    page.controls["Tn"].text.value = "-2"
    assert page.message.visible and "Tn" in page.message.object
    field = page.machine_fields[("mass", None)]
    field.value = "550"
    assert page.tuner.machine.x.plant.mass == 550.0 and not page.message.visible
    page.method.value, page.max_evals.value = "nelder-mead", "8"
    page._optimize(None)  # its thread run in place: the result drawn on return
    assert "optimization finished after 8 evaluations" in page.progress_text.object


def test_tune_refuses_a_paper_design_on_a_drive_before_serving(cli, tmp_path):
    result = cli("tune", "--machine", "ballscrew", "--design", "A", "--no-browser")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "not a key of controller cascade" in result.stderr
    pid = machine_file(tmp_path, "linear_motor", "pid")
    result = cli("tune", "--machine", pid, "--set", "P=-1", "--no-browser")
    assert result.returncode == 2 and "'P'" in result.stderr


def hs_page_margins(tuner, frame) -> str:
    """The margins table the page shows for ``frame``."""
    from hydroservo.app.figures import PageFigures

    return PageFigures(tuner, circle=False)._margins_html(frame)


def test_the_page_shows_a_drives_lengths_in_the_chosen_units(tuners, tmp_path):
    """An SI machine's page in mm by default (its lead in mm/rev, a PID's deadband in
    mm), in inches with ``units="in"``; the tuner's values and its design file in SI."""
    from hydroservo.app.page import TunerPage
    from hydroservo.io.units import REPORTS

    tuner = tuners["ballscrew", "pid"].copy()
    assert tuner.units.name == "mm"
    page = TunerPage(tuner, circle=False)
    lead = page.machine_fields[("lead", None)]
    assert lead.label == "lead (mm/rev)"
    assert float(lead.value) == pytest.approx(1e3 * tuner.machine.x.plant.lead)
    lead.value = "16"
    assert tuner.machine.x.plant.lead == pytest.approx(0.016, rel=1e-12)
    assert page.machine_fields[("mass", None)].label == "mass (kg)"  # as the model has it
    gap = page.machine_fields[("backlash", None)]  # a small length, as its compensation's
    assert gap.label == "backlash (um)"
    assert "lengths and speeds in mm, backlash in um" in page.machine_card.objects[0][0].object
    gap.value = "4"
    assert tuner.machine.x.plant.backlash == pytest.approx(4e-6, rel=1e-12)
    assert tuner.bounds["backlash_m"] == (0.0, pytest.approx(8e-6))
    deadband = page.controls["deadband"]
    assert deadband.slider.title == "deadband (mm)"
    deadband.text.value = "0.002"
    assert tuner.design.x.deadband == pytest.approx(2e-6, rel=1e-12)
    assert page.controls["P"].slider.title == "P (A/m)"  # a gain: the controller's unit
    assert page.figures.error_fig.yaxis[0].axis_label == "e_p (um)"
    tuner.workdir = WorkingFolder(tmp_path)
    tuner.save("pid.toml")
    assert hs.margins(tmp_path / "pid.toml", tuner.machine).design.x.deadband == pytest.approx(
        2e-6, rel=1e-12
    )
    inches = tuners["ballscrew", "cascade"].copy()
    inches.units = REPORTS["in"]
    page = TunerPage(inches, circle=False)
    assert page.machine_fields[("lead", None)].label == "lead (in/rev)"
    assert page.figures.path_fig.xaxis[0].axis_label == "x (in)"
    assert "mils" in page.summary.text
    assert page.controls["backlash_m"].slider.title == "backlash_mils (mils)"
    assert page.controls["quadrant_max_m_per_s"].slider.title.startswith(
        "quadrant_max_in_per_s (in/s"
    )


def test_the_cylinders_page_states_its_operating_point():
    tuner = Tuner(machine="press_cylinder")
    own = {"Kv", "pressure_gain", "pressure_filter_s", "ff_velocity"}
    assert set(tuner.slider_keys) == own | set(DRIVE_COMPENSATION_KEYS)
    frame = tuner.frame()
    assert [(c.axis, c.loop) for c in frame.bode] == [("x", "position")]
    table = hs_page_margins(tuner, frame)
    assert "piston at 200 mm from the retracted end (50 % of the stroke), extending" in table
    assert "64.59 Hz" in table and "its loop" in table
