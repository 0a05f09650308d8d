"""The tuner's model (hydroservo.app.Tuner, Frame) and its page logic, in-process: no
browser, no server (tests/app/test_tuner_browser.py drives the served page)."""

from __future__ import annotations

import math
import os
import socket
import threading

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.app import Tuner
from hydroservo.app.controls import BOUND_FACTOR
from hydroservo.app.model import parse_value, slider_value, step_response
from hydroservo.app.workdir import WorkingFolder, WouldOverwrite
from hydroservo.errors import InputError


@pytest.fixture(scope="module")
def tuner_a():
    return Tuner("A")


def test_a_frame_is_the_evaluation_and_margins_of_the_design(tuner_a):
    frame = tuner_a.copy().frame()
    expected = hs.evaluate("A")
    assert frame.evaluation.index == expected.index
    assert frame.evaluation.terms == expected.terms
    assert sum(frame.evaluation.terms.values()) == pytest.approx(expected.index, rel=1e-12)
    margins = hs.margins("A")
    assert frame.margins.meets_requirement == margins.meets_requirement
    assert frame.margins.to_dict() == margins.to_dict()
    data = frame.path_error()
    assert np.array_equal(data["e"], expected.trace.path_error * 1e3)
    assert frame.peaks()["e"] == [1e3 * e for _, e in expected.peaks()]
    windows = frame.peak_windows()
    assert windows["left_s"] == [w.start for w in expected.contour.peak_windows]
    assert windows["right_s"][-1] == expected.t_f  # the last window ends at t_f
    assert "Frame(index=1.37029" in repr(frame)
    assert frame.to_dict()["evaluation"]["index"] == pytest.approx(expected.index)


def test_bode_curves_cross_where_the_margins_say(tuner_a):
    frame = tuner_a.copy().frame()
    assert [(c.axis, c.loop) for c in frame.bode] == [("x", "velocity"), ("x", "position")]
    for curve in frame.bode:
        m = curve.margins
        log_w = np.log(curve.omega_rad_s)
        gain_at_gc = np.interp(math.log(m.gain_crossover), log_w, curve.magnitude_db)
        phase_at_pc = np.interp(math.log(m.phase_crossover), log_w, curve.phase_deg)
        phase_at_gc = np.interp(math.log(m.gain_crossover), log_w, curve.phase_deg)
        gain_at_pc = np.interp(math.log(m.phase_crossover), log_w, curve.magnitude_db)
        assert gain_at_gc == pytest.approx(0.0, abs=0.1)
        assert phase_at_pc == pytest.approx(-180.0, abs=0.5)
        assert phase_at_gc + 180.0 == pytest.approx(m.phase_margin_deg, abs=0.5)
        assert -gain_at_pc == pytest.approx(m.gain_margin_db, abs=0.1)
        assert curve.met


def test_step_response_matches_python_control_and_settles_at_one(tuner_a):
    import control

    from hydroservo.model.stability.loops import loops

    frame = tuner_a.copy().frame()
    (step,) = frame.step
    _, position_loop = loops(hs.load_machine("paper").x, hs.load_design("A"))
    reference = control.step_response(control.feedback(position_loop, 1), step.t_s)
    assert np.allclose(step.position, np.squeeze(reference.outputs), atol=1e-9)
    assert step.position[0] == pytest.approx(0.0, abs=1e-12)
    assert step.position[-1] == pytest.approx(1.0, abs=0.02)  # a type-1 loop: no offset


def test_step_response_of_repeated_poles_and_a_direct_term():
    t = np.linspace(0.0, 5.0, 51)
    # 1/(s+1)^2: repeated pole, the exact zero-order-hold recursion
    assert np.allclose(step_response([1.0], [1.0, 2.0, 1.0], t), 1 - np.exp(-t) * (1 + t))
    # (2s+1)/(s+1) = 2 - 1/(s+1): starts at 2, settles at 1
    assert np.allclose(step_response([2.0, 1.0], [1.0, 1.0], t), 1 + np.exp(-t))


def test_typed_values_are_checked_and_widen_the_bounds():
    tuner = Tuner("A")
    with pytest.raises(InputError, match=r"K1: 'abc' is not a number"):
        tuner.set("K1", "abc")
    with pytest.raises(InputError, match=r"T2: must be a finite number"):
        tuner.set("T2", "nan")
    with pytest.raises(InputError, match=r"K3.*greater than 0"):
        tuner.set("K3", "-5")
    with pytest.raises(InputError, match=r"unknown design parameter 'K9'"):
        tuner.set("K9", 1.0)
    assert tuner.design == hs.load_design("A")  # nothing changed
    low, high = tuner.bounds["K1"]
    assert (low, high) == pytest.approx((5.882 / BOUND_FACTOR, 5.882 * BOUND_FACTOR))
    tuner.set("K1", " 100 ")
    assert tuner.design.K1 == 100.0
    assert tuner.bounds["K1"] == (low, 100.0)
    assert parse_value(2, "x") == 2.0


def test_slider_positions_round_to_the_shown_digits():
    assert slider_value(math.log10(5.882)) == 5.882
    assert slider_value(0.5) == 3.162  # 10**0.5 to four digits
    assert slider_value(-3.0) == 0.001


def test_machine_values_per_axis_give_both_axes(tuner_a):
    tuner = tuner_a.copy()
    assert not tuner.per_axis("TV")
    with pytest.raises(InputError, match=r"TV \(y axis\).*greater than 0"):
        tuner.set_machine("TV", "0", axis="y")
    with pytest.raises(InputError, match=r"unknown machine value"):
        tuner.set_machine("XX", "1")
    tuner.set_machine("TV", "0.004", axis="y")
    assert tuner.per_axis("TV") and tuner.machine.y.TV == 0.004 and tuner.machine.x.TV == 0.002
    frame = tuner.frame()
    assert frame.margins.axis_names == ("x", "y")
    assert len(frame.bode) == 4 and len(frame.step) == 2
    expected = hs.evaluate("A", machine=tuner.machine)
    assert frame.evaluation.index == expected.index
    assert frame.margins.to_dict() == hs.margins("A", tuner.machine).to_dict()


def _working_in(tuner: Tuner, folder) -> Tuner:
    """A copy of ``tuner`` whose files lie in ``folder``."""
    copy = tuner.copy()
    copy.workdir = WorkingFolder(folder)
    return copy


def test_save_load_and_compare(tmp_path, tuner_a):
    tuner = _working_in(tuner_a, tmp_path)
    tuner.set("K1", "7.25")
    path = tuner.save("mine.toml")
    assert path == tmp_path.resolve() / "mine.toml"
    assert hs.load_design(path) == tuner.design
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]  # no partial left
    with pytest.raises(InputError, match="folder missing does not exist"):
        tuner.save("missing/x.toml")
    with pytest.raises(InputError, match="give a file name"):
        tuner.load("  ")
    tuner.load("B")
    assert tuner.design == hs.load_design("B")
    ref = tuner.compare("mine.toml")
    assert ref.evaluation.index == hs.evaluate(path).index
    assert tuner.reference_name == "mine.toml"
    with pytest.raises(InputError, match=r"nope\.toml: no such file in the working folder"):
        tuner.compare("nope.toml")
    assert tuner.compare("") is None and tuner.reference is None


@pytest.mark.slow
def test_export_writes_the_figures(tmp_path, tuner_a):
    tuner = _working_in(tuner_a, tmp_path)
    tuner.compare("B")
    paths = tuner.export("figs")  # one new folder, made
    assert paths == [tmp_path.resolve() / "figs" / name for name in ("path-error.png", "bode.png")]
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["bode.png", "path-error.png"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        tuner.export("file")


def test_optimize_from_here_improves_and_stays_within_the_sliders(tuner_a):
    tuner = tuner_a.copy()
    events = []
    result = tuner.optimize("hill-climb", max_evals=40, progress=events.append)
    assert result.success and result.nfev == len(events) <= 40
    assert [e.done for e in events] == list(range(1, len(events) + 1))
    assert result.fun < hs.evaluate("A").index
    assert tuner.design == hs.load_design("A")  # the tuner changes only when told
    tuner.use(result.design)
    for key, value in tuner.design.as_dict().items():
        low, high = tuner.bounds[key]
        assert low <= value <= high
    assert tuner.frame().margins.meets_requirement


def test_optimize_is_cancelled_by_its_event(tuner_a):
    tuner = tuner_a.copy()
    cancel = threading.Event()
    seen = []

    def progress(event):
        seen.append(event.done)
        if event.done == 5:
            cancel.set()

    result = tuner.optimize("nelder-mead", max_evals=500, progress=progress, cancel=cancel)
    assert seen[-1] == 5 and result.nfev == 5


def test_anticipation_is_kept_until_the_design_changes(tuner_a):
    tuner = tuner_a.copy()
    result = tuner.anticipate("feedforward")
    assert tuner.anticipation().result is result
    assert result.after.index < result.before.index
    tuner.set("K1", "6")
    assert tuner.anticipation() is None


@pytest.mark.slow
def test_the_page_logic_without_a_browser(tuner_a):
    from hydroservo.app.page import TunerPage

    page = TunerPage(tuner_a.copy(), circle=False)
    assert 'data-index="1.370287' in page.summary.text
    assert "meets the stability requirement" in page.figures.margins_table.text
    page.controls["K1"].slider.value = math.log10(7.0)
    assert page.tuner.design.K1 == 7.0
    assert page.controls["K1"].text.value == "7"
    index = hs.evaluate({**hs.load_design("A").as_dict(), "K1": 7.0}).index
    assert f'data-index="{index!r}"' in page.summary.text
    assert len(page.latencies_ms) == 1
    page.controls["T2"].text.value = "abc"
    assert page.message.visible and "T2: 'abc' is not a number" in page.message.object
    assert page.controls["T2"].text.value == "0.02863"
    page.controls["T2"].text.value = "1000"  # far outside: the slider's bounds widen
    assert page.tuner.bounds["T2"][1] == 1000.0 and not page.message.visible
    assert page.controls["T2"].slider.end == pytest.approx(3.0)
    field = page.machine_fields[("TV", None)]
    field.value = "-1"
    assert "TV (both axes)" in page.message.object and field.value == "0.002"
    page.file.value = "B"
    page._file_action("compare")
    assert "compared with B" in page.summary.text
    assert len(page.figures.ref_error_source.data["e"]) > 0


def test_compensations_are_set_linear_checked_and_in_the_frame_and_margins(tuner_a):
    tuner = tuner_a.copy()
    a = hs.load_design("A")
    paper = hs.load_machine("paper").x
    assert tuner.bounds["ccc_gain"] == (0.0, 1.0) and tuner.bounds["FF2"] == (-2.0, 2.0)
    # the backlash offset's slider spans 1.5 times the lost motion 2 thetaD KG
    assert tuner.bounds["backlash_in"][1] == pytest.approx(1.5 * 2 * paper.thetaD * paper.KG)
    for key, text, reason in [
        ("backlash_in", "-0.001", r"backlash_in.*greater than or equal to 0"),
        ("ccc_gain", "abc", r"ccc_gain: 'abc' is not a number"),
        ("FF1", "inf", r"FF1: must be a finite number"),
    ]:
        with pytest.raises(InputError, match=reason):
            tuner.set(key, text)
    assert tuner.design == a  # nothing changed
    tuner.set("ccc_gain", "0.3")
    design = tuner.design
    assert design.as_dict() == {**a.as_dict(), "ccc_gain": 0.3}
    frame = tuner.frame()
    expected = hs.Simulation().run(design)
    assert frame.evaluation.index == expected.index != hs.evaluate("A").index
    # the margins are those of the loop across the path, Lp (1 + Kc): the gain margin of
    # the position loop is 20 log10(1.3) dB less, the Bode magnitude as much higher
    assert frame.margins.to_dict() == hs.margins(design).to_dict()
    off = tuner.evaluate(a)
    drop = (
        off.margins.axes[0].position.gain_margin_db - frame.margins.axes[0].position.gain_margin_db
    )
    assert drop == pytest.approx(20 * math.log10(1.3), abs=1e-6)
    rise = frame.bode[1].magnitude_db - off.bode[1].magnitude_db
    assert np.allclose(rise, 20 * math.log10(1.3))
    assert np.array_equal(frame.bode[0].magnitude_db, off.bode[0].magnitude_db)  # Lv alone
    # 0 is off: the frame is design A's again (frames are told apart by compensations)
    tuner.set("ccc_gain", 0)
    assert tuner.design == a and tuner.frame().evaluation.index == hs.evaluate("A").index
    # the quadrant pulse needs a width: it gets the optimizer's start, 0.05 s
    tuner.set("quadrant_gain_s", 0.2)
    assert tuner.design.compensations == {"quadrant_gain_s": 0.2, "quadrant_tau_s": 0.05}
    with pytest.raises(InputError, match=r"quadrant_tau_s: .*needs a quadrant_tau_s > 0"):
        tuner.set("quadrant_tau_s", "0")
    tuner.set("FF2", "-3")  # outside the slider: it widens
    assert tuner.bounds["FF2"] == (-3.0, 2.0) and tuner.design.FF2 == -3.0
    assert tuner.frame().evaluation.index == hs.Simulation().run(tuner.design).index
    tuner.compensations_off()
    assert tuner.design == a
    tuner.set_machine("thetaD", 2 * paper.thetaD)  # twice the lost motion: twice the range
    assert tuner.bounds["backlash_in"][1] == pytest.approx(1.5 * 4 * paper.thetaD * paper.KG)


@pytest.mark.slow
def test_a_design_with_compensations_loads_saves_compares_and_exports(tmp_path, tuner_a):
    from hydroservo.model.design import write_design

    on = hs.model.design.Design(
        **hs.load_design("B").as_dict(),
        FF1=0.4,
        backlash_in=0.002,
        backlash_ramp_s=0.02,
        quadrant_gain_s=0.1,
        quadrant_tau_s=0.03,
        ccc_gain=0.2,
        ccc_integral_per_s=10.0,
    )
    write_design(on, tmp_path / "on.toml")
    tuner = _working_in(tuner_a, tmp_path)
    tuner.load("on.toml")
    assert tuner.design == on and tuner.design.compensations == on.compensations
    assert tuner.frame().evaluation.index == hs.Simulation().run(on).index
    assert tuner.frame().margins.to_dict() == hs.margins(on).to_dict()
    saved = tuner.save("saved.toml")
    assert hs.load_design(saved) == on
    tuner.compensations_off()
    assert tuner.compare("saved.toml").evaluation.index == hs.Simulation().run(on).index
    assert Tuner(on).design == on  # a start with compensations: its sliders hold them
    tuner.use(on)
    assert [p.name for p in tuner.export("figs")] == ["path-error.png", "bode.png"]


@pytest.mark.slow
def test_optimize_holds_the_compensations_or_tunes_them_too(tuner_a):
    tuner = tuner_a.copy()
    tuner.set("ccc_gain", 0.3)
    held = tuner.optimize("nelder-mead", max_evals=20)
    assert held.design.ccc_gain == 0.3 and held.fun < tuner.frame().evaluation.index
    assert held.fun == pytest.approx(hs.Simulation().run(held.design).index, rel=1e-12)
    tuner.compensations_off()
    tuned = tuner.optimize("nelder-mead", max_evals=30, compensations=("ccc",))
    assert set(tuned.design.compensations) <= {"ccc_gain", "ccc_integral_per_s"}
    assert tuned.design.compensations  # cross-coupling turned on
    assert tuned.fun < hs.evaluate("A").index
    assert hs.margins(tuned.design).meets_requirement  # on the loop across the path
    with pytest.raises(InputError, match="unknown compensation 'nope'"):
        tuner.optimize("nelder-mead", max_evals=10, compensations=("nope",))


class _InPlace:
    """In place of ``threading.Thread`` in the page: runs its target on ``start()``."""

    def __init__(self, target, args=(), daemon=None):
        self.target, self.args = target, args

    def start(self):
        self.target(*self.args)


@pytest.mark.slow
def test_the_compensations_card_without_a_browser(tuner_a, monkeypatch):
    from types import SimpleNamespace

    from hydroservo.app import page as app
    from hydroservo.app.controls import COMPENSATION_GROUPS
    from hydroservo.app.page import TunerPage

    monkeypatch.setattr(app, "threading", SimpleNamespace(Thread=_InPlace, Event=threading.Event))

    page = TunerPage(tuner_a.copy(), circle=False)
    grouped = [key for keys in COMPENSATION_GROUPS.values() for key in keys]
    assert sorted(grouped) == sorted(hs.model.design.COMPENSATION_KEYS)  # one control per key
    control = page.controls["ccc_gain"]
    assert (control.slider.start, control.slider.end, control.slider.value) == (0.0, 1.0, 0.0)
    control.slider.value = 0.2525  # linear: the value at the position
    assert page.tuner.design.ccc_gain == 0.2525 and control.text.value == "0.2525"
    index = hs.Simulation().run(page.tuner.design).index
    assert f'data-index="{index!r}"' in page.summary.text
    assert "compensations: ccc_gain 0.2525" in page.summary.text
    page.controls["quadrant_gain_s"].slider.value = 0.1
    assert page.controls["quadrant_tau_s"].text.value == "0.05"  # the width it was given
    assert page.controls["quadrant_tau_s"].slider.value == 0.05
    page.controls["backlash_in"].text.value = "-1"
    assert page.message.visible and "backlash_in" in page.message.object
    assert page.controls["backlash_in"].text.value == "0"
    page.compensations_off_button.clicks += 1
    assert page.tuner.design == hs.load_design("A")
    assert control.slider.value == 0.0 and control.text.value == "0"
    assert f'data-index="{hs.evaluate("A").index!r}"' in page.summary.text
    assert "compensations:" not in page.summary.text
    design_column = page.view[0].objects
    assert all(page.controls[key].view not in design_column for key in grouped)  # card only
    # optimize from the page, cross-coupling tuned too ("also tune: ccc")
    page.method.value, page.max_evals.value = "nelder-mead", "20"
    page.tune_compensations.value = ["ccc"]
    page._optimize(None)  # its thread run in place (below): the result drawn on return
    assert "the sliders moved to the optimum" in page.progress_text.object
    assert page.tuner.design.compensations and set(page.tuner.design.compensations) <= {
        "ccc_gain",
        "ccc_integral_per_s",
    }
    assert float(control.text.value) == page.tuner.design.ccc_gain


@pytest.mark.slow
def test_the_circular_test_polar_plot_is_the_circle_modules_test():
    from hydroservo.app.circle_view import polar_plot_data
    from hydroservo.studies.circle import simulate_circular_test
    from hydroservo.studies.circle.plot import BAND, NOMINAL, RINGS, UM_PER_IN

    machine = hs.load_machine("paper")
    data = polar_plot_data(hs.load_design("A"), machine, radius_in=0.5, feed=80.0)
    result = simulate_circular_test("A", machine, 0.5, 80.0)
    assert data["G_b_in"] == result.figures["G_b"]
    assert data["completed"] and set(data["runs"]) == {"ccw", "cw"}
    xs, ys = data["rings"]
    assert len(xs) == 2 * RINGS + 1
    assert np.hypot(xs[0], ys[0]) == pytest.approx(NOMINAL)  # the nominal circle first
    for run in result.runs:  # the drawn radius is the deviation magnified about it
        x, y = data["runs"][run.direction]
        gain = BAND / (RINGS * data["step_um"] / UM_PER_IN)
        drawn = (np.hypot(x, y) - NOMINAL) / gain
        assert np.max(np.abs(drawn)) == pytest.approx(np.max(np.abs(run.dr_in)), rel=0.02)


def test_the_quick_circular_test_is_the_whole_tests_runs_and_figures_without_the_fit():
    from hydroservo.app.circle_view import polar_plot_data
    from hydroservo.studies.circle import simulate_circular_test

    machine = hs.load_machine("paper")
    whole = simulate_circular_test("A", machine, 0.5, 80.0)
    quick = simulate_circular_test("A", machine, 0.5, 80.0, diagnosis=False)
    assert "reversal_spikes" not in quick.figures and "backlash" not in quick.figures
    for key in ("G_b", "G_ccw", "G_cw", "H", "F_max_ccw", "F_min_cw"):
        assert quick.figures[key] == whole.figures[key]
    for a, b in zip(quick.runs, whole.runs):
        assert np.array_equal(a.dr_in, b.dr_in) and np.array_equal(a.theta, b.theta)
    data = polar_plot_data(hs.load_design("A"), machine, 0.5, 80.0, diagnosis=False)
    assert data["G_b_in"] == whole.figures["G_b"] and data["spike_in"] is None
    data = polar_plot_data(hs.load_design("A"), machine, 0.5, 80.0)
    heights = [s["height_in"] for s in whole.figures["reversal_spikes"]]
    assert abs(data["spike_in"]) == max(abs(h) for h in heights) > 0


class _Executor:
    """In place of the worker process: records what is submitted, finishes on demand."""

    def __init__(self):
        self.submitted = []

    def submit(self, fn, design, machine, diagnosis):
        from concurrent.futures import Future

        future = Future()
        self.submitted.append((design.K1, diagnosis, future))
        return future

    def finish(self, k):
        self.submitted[k][2].set_result({"K1": self.submitted[k][0]})


class _Clock:
    """circle_view's clock and timers, moved by the test: what waits, waits whatever the
    machine's load (no wall-clock sleep decides an assertion)."""

    def __init__(self):
        self.now, self.timers = 1000.0, []

    def monotonic(self) -> float:
        return self.now

    def timer(self, wait: float, callback):
        clock = self

        class Timer:
            daemon = False

            def start(self):
                self.due, self.cancelled = clock.now + wait, False
                clock.timers.append(self)

            def cancel(self):
                self.cancelled = True

        timer = Timer()
        timer.callback = callback
        return timer

    def advance(self, seconds: float) -> None:
        self.now += seconds
        for timer in [t for t in self.timers if not t.cancelled and t.due <= self.now]:
            self.timers.remove(timer)
            timer.callback()


def test_the_circle_worker_runs_the_newest_request_never_a_queue(monkeypatch):
    from types import SimpleNamespace

    from hydroservo.app import circle_view
    from hydroservo.model.design import as_design

    executor, clock = _Executor(), _Clock()
    monkeypatch.setattr(circle_view, "_executor", lambda: executor)
    monkeypatch.setattr(circle_view, "time", SimpleNamespace(monotonic=clock.monotonic))
    monkeypatch.setattr(
        circle_view, "threading", SimpleNamespace(Timer=clock.timer, Lock=threading.Lock)
    )
    shown = []
    worker = circle_view.CircleWorker(
        lambda data, error: shown.append(data), rest_s=0.3, quick_interval_s=0.0
    )
    machine = hs.load_machine("paper")
    design = {k: hs.load_design("A").as_dict() | {"K1": k} for k in (6.0, 6.5, 7.0, 7.5)}

    def submitted():
        return [(k, d) for k, d, _ in executor.submitted]

    worker.request(as_design(design[6.0]), machine, quick=True)
    assert submitted() == [(6.0, False)]  # at once
    for k in (6.5, 7.0):  # while it runs: each replaces the one waiting
        worker.request(as_design(design[k]), machine, quick=True)
    executor.finish(0)
    assert submitted() == [(6.0, False), (7.0, False)]
    worker.request(as_design(design[7.5]), machine)  # released: the whole test...
    executor.finish(1)
    clock.advance(0.29)
    assert len(submitted()) == 2  # ...waits for the rest
    clock.advance(0.02)
    assert submitted()[2] == (7.5, True)
    worker.request(as_design(design[7.5]), machine)  # the same again: nothing new
    executor.finish(2)
    clock.advance(10.0)
    assert len(submitted()) == 3 and worker.started == 3
    assert [d["K1"] for d in shown] == [6.0, 7.0, 7.5]
    worker.quick_interval_s = 0.2  # quick tests at most this often
    worker.request(as_design(design[6.0]), machine, quick=True)
    assert len(submitted()) == 4  # at once: the last quick one was long ago
    executor.finish(3)
    worker.request(as_design(design[6.5]), machine, quick=True)
    clock.advance(0.19)
    assert len(submitted()) == 4  # the worker is free, but it waits...
    clock.advance(0.02)
    assert submitted()[4] == (6.5, False)  # ...then runs


def test_tune_refuses_bad_input_before_serving(cli):
    result = cli("tune", "--design", "Q", "--no-browser")
    assert result.returncode == 2 and result.stderr.startswith("error:")
    result = cli("tune", "--port", "70000", "--no-browser")
    assert result.returncode == 2 and "--port 70000" in result.stderr
    result = cli("tune", "--units", "cm", "--no-browser")
    assert result.returncode == 2 and "--units: must be mm or in, got 'cm'" in result.stderr
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = cli("tune", "--port", str(port), "--no-browser")
    assert result.returncode == 2 and "already in use" in result.stderr
    assert "Traceback" not in result.stderr


# --- the page's files: one working folder (hydroservo.app.workdir) -------------------


def _tree(folder) -> dict[str, bytes | str]:
    """Every entry under ``folder``: a file's bytes, a link's target, a folder's mark."""
    out: dict[str, bytes | str] = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        if path.is_symlink():
            out[key] = f"-> {os.readlink(path)}"
        elif path.is_dir():
            out[key] = "folder"
        else:
            out[key] = path.read_bytes()
    return out


@pytest.fixture
def escapes(tmp_path):
    """A working folder ``work`` beside a design file outside it, and names that reach
    out: ``(work, names)``, each name as ``(reaching an existing file, a missing one)``."""
    from hydroservo.model.design import write_design

    work = tmp_path / "work"
    (work / "sub").mkdir(parents=True)
    write_design(hs.load_design("B"), tmp_path / "outside.toml")
    (work / "link.toml").symlink_to(tmp_path / "outside.toml")
    (work / "dangling.toml").symlink_to(tmp_path / "missing.toml")
    (work / "out").symlink_to(tmp_path, target_is_directory=True)
    names = [
        (str(tmp_path / "outside.toml"), str(tmp_path / "missing.toml")),
        ("../outside.toml", "../missing.toml"),
        ("sub/../../outside.toml", "sub/../../missing.toml"),
        ("link.toml", "dangling.toml"),  # links out of the folder
        ("out/outside.toml", "out/missing.toml"),
        ("~/outside.toml", "~/missing.toml"),
    ]
    return work, names


def test_no_file_outside_the_working_folder_is_read_or_written(tmp_path, tuner_a, escapes):
    work, names = escapes
    tuner = _working_in(tuner_a, work)
    before = _tree(tmp_path)
    for existing, missing in names:
        for name in (existing, missing):
            for action, call in (
                ("load", lambda n: tuner.load(n)),
                ("compare", lambda n: tuner.compare(n)),
                ("save", lambda n: tuner.save(n)),
                ("save", lambda n: tuner.save(n, overwrite=True)),
            ):
                with pytest.raises(InputError) as refused:
                    call(name)
                message = str(refused.value)
                assert message.startswith(f"{action}: {name!r} is not a name inside the working")
        # the same words whether the file out there exists or not
        for action in ("load", "save"):
            with pytest.raises(InputError) as one:
                getattr(tuner, action)(existing)
            with pytest.raises(InputError) as other:
                getattr(tuner, action)(missing)
            assert str(one.value).replace(existing, "?") == str(other.value).replace(missing, "?")
    for folder in ("..", "../figs", str(tmp_path), str(tmp_path / "figs"), "out", "out/figs"):
        with pytest.raises(InputError, match="is not a name inside the working folder"):
            tuner.export(folder)
        with pytest.raises(InputError, match="is not a name inside the working folder"):
            tuner.export(folder, overwrite=True)
    assert tuner.design == hs.load_design("A") and tuner.reference is None
    assert _tree(tmp_path) == before  # nothing read into the tuner, nothing written
    # a link inside to a file inside is the file
    tuner.save("sub/real.toml")
    (work / "inner.toml").symlink_to(work / "sub" / "real.toml")
    assert tuner.compare("inner.toml").design == hs.load_design("A")


def test_overwriting_asks_first_and_no_chain_of_folders_is_made(tmp_path, tuner_a):
    tuner = _working_in(tuner_a, tmp_path)
    saved = tuner.save("mine.toml")
    first = saved.read_bytes()
    tuner.set("K1", "7.25")
    with pytest.raises(WouldOverwrite, match=r"save: mine\.toml exists") as asked:
        tuner.save("mine.toml")
    assert asked.value.names == ["mine.toml"] and saved.read_bytes() == first
    tuner.save("mine.toml", overwrite=True)
    assert hs.load_design(saved).K1 == 7.25
    (tmp_path / "bode.png").write_bytes(b"an old figure")  # in the working folder itself
    with pytest.raises(WouldOverwrite) as asked:
        tuner.export(".")
    assert asked.value.names == ["bode.png"]
    assert (tmp_path / "bode.png").read_bytes() == b"an old figure"
    for name in ("new/x.toml", "new/deeper/x.toml"):
        with pytest.raises(InputError, match=r"folder new(/deeper)? does not exist in the working"):
            tuner.save(name)
    with pytest.raises(InputError, match=r"folder new does not exist .*not a chain"):
        tuner.export("new/deeper")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bode.png", "mine.toml"]
    with pytest.raises(InputError, match=r"ending in \.toml"):
        tuner.save("mine.py")


def test_file_errors_say_what_is_wrong_never_what_the_file_holds(tmp_path, tuner_a):
    bad = {
        "value.toml": 'K1 = "SECRET-1"\nT1 = 0.1\nT2 = 0.1\nK3 = 1.0\nLm = 1e-4\n',
        "unknown.toml": "SECRET_2 = 1.0\n",
        "syntax.toml": "SECRET 3 = = =\n",
        "latin1.toml": 'K1 = "\xe9 SECRET-4"\n'.encode("latin-1"),
        "large.toml": "K1 = 1.0\n# " + "SECRET-5 " * 120_000,
        "notes.txt": "SECRET-6\n",
    }
    for name, text in bad.items():
        target = tmp_path / name
        target.write_bytes(text if isinstance(text, bytes) else text.encode())
    os.mkfifo(tmp_path / "fifo.toml")  # reading it would wait forever
    tuner = _working_in(tuner_a, tmp_path)
    for name in [*bad, "fifo.toml"]:
        for action in ("load", "compare"):
            with pytest.raises(InputError) as refused:
                getattr(tuner, action)(name)
            message = str(refused.value)
            assert message.startswith(f"{action}: {name}: ") and "SECRET" not in message
    with pytest.raises(InputError, match=r"value\.toml: not a valid design file \(`hydroservo"):
        tuner.load("value.toml")
    with pytest.raises(InputError, match=r"syntax\.toml: not a UTF-8 TOML file"):
        tuner.load("syntax.toml")
    assert tuner.design == hs.load_design("A")


def test_the_page_asks_before_it_overwrites(tmp_path, tuner_a):
    from hydroservo.app.page import TunerPage

    page = TunerPage(_working_in(tuner_a, tmp_path), circle=False)
    assert str(tmp_path.resolve()) in page.view[0].objects[0].object  # the folder shown
    page.file.value = "mine.toml"
    page.save_button.clicks += 1
    assert page.notice.object == "design saved to mine.toml" and not page.confirm.visible
    first = (tmp_path / "mine.toml").read_bytes()
    page.controls["K1"].text.value = "7.25"
    page.save_button.clicks += 1
    assert page.confirm.visible and "mine.toml</b> exists" in page.confirm_text.object
    assert (tmp_path / "mine.toml").read_bytes() == first
    page.keep_button.clicks += 1
    assert not page.confirm.visible and page.notice.object == "save: nothing written"
    assert (tmp_path / "mine.toml").read_bytes() == first
    page.save_button.clicks += 1
    page.file.value = "other.toml"  # typed after the question: the answer is for mine.toml
    page.overwrite_button.clicks += 1
    assert not page.confirm.visible and hs.load_design(tmp_path / "mine.toml").K1 == 7.25
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]
    page.file.value = str(tmp_path / "abs.toml")
    page.save_button.clicks += 1
    assert "is not a name inside the working folder" in page.message.object
    page.file.value = "<img src=x onerror=alert(1)>.toml"  # a name is shown as text
    page.load_button.clicks += 1
    assert "<img" not in page.message.object and "&lt;img src=x" in page.message.object
    page.file.value = "two\nlines.toml"
    page.save_button.clicks += 1
    assert "save: the name holds a control character" in page.message.object
    (tmp_path / "secret.toml").write_text("SECRET_KEY = 'SECRET-VALUE'\n")
    page.file.value = "secret.toml"
    page.load_button.clicks += 1  # the page shows the model's message: no contents
    assert page.message.object.startswith("load: secret.toml: not a valid design file")
    assert "SECRET" not in page.message.object.replace("secret.toml", "")
    (tmp_path / "secret.toml").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]


def test_tune_listens_on_this_machine_only_unless_told(cli, tmp_path, monkeypatch):
    from hydroservo.app.server import allowed_origins, listening_address

    for address in ("", "  "):
        result = cli("tune", "--address", address, "--no-browser")
        assert result.returncode == 2 and result.stderr.startswith("error: --address")
    for address in ("127.0.0.1", "localhost", "::1"):
        assert listening_address(address) is None
    for address in ("0.0.0.0", "::"):
        assert "every interface" in listening_address(address, "/work")
    assert "192.0.2.7, not this machine only" in listening_address("192.0.2.7")
    for port in (8765, 40123):
        for address in ("127.0.0.1", "0.0.0.0", "192.0.2.7"):
            origins = allowed_origins(address, port)
            assert origins and all(o.endswith(f":{port}") and "*" not in o for o in origins)
        assert allowed_origins("127.0.0.1", port) == {f"127.0.0.1:{port}", f"localhost:{port}"}
        assert allowed_origins("192.0.2.7", port) == {f"192.0.2.7:{port}"}
    result = cli("tune", "--workdir", tmp_path / "missing", "--no-browser")
    assert result.returncode == 2 and "--workdir" in result.stderr and "missing" in result.stderr
    monkeypatch.setenv("BOKEH_ALLOW_WS_ORIGIN", "*")
    result = cli("tune", "--port", "0", "--no-browser")
    assert result.returncode == 2 and "BOKEH_ALLOW_WS_ORIGIN is set" in result.stderr


def test_the_page_shows_lengths_in_the_chosen_units(tuner_a):
    """``tune --units mm`` on the paper's axis: path errors in um, the contour and the
    circular test in mm, the backlash compensation's slider in mm (its value kept in the
    model's inches); inches by default."""
    from hydroservo.app.page import TunerPage
    from hydroservo.io.units import REPORTS

    assert tuner_a.units.name == "in"
    tuner = tuner_a.copy()
    tuner.units = REPORTS["mm"]
    page = TunerPage(tuner, circle=True, connected=False)  # no circular test run
    figures = page.figures
    assert figures.error_fig.yaxis[0].axis_label == "e_p (um)"
    assert figures.path_fig.xaxis[0].axis_label == "x (mm)"
    assert figures.circle_fig.title.text == "Circular test, R 25.4 mm, F 1016 mm/min"
    frame = tuner.frame()
    trace = frame.evaluation.trace
    assert np.allclose(figures.error_source.data["e"], trace.path_error * 25400, rtol=1e-6)
    inches = frame.magnified(REPORTS["in"])["x"]
    assert np.allclose(figures.tool_source.data["x"], 25.4 * inches, rtol=1e-6, equal_nan=True)
    assert f"max |e_p| = {25400 * frame.evaluation.max_abs_error:.4g} um" in page.summary.text
    assert "mm/min, um</th>" in figures.margins_table.text
    figures.draw_circle(
        {
            "rings": ([], []),
            "runs": {},
            "G_b_in": 1e-4,
            "completed": True,
            "spike_in": None,
            "step_um": 1.0,
        },
        None,
    )
    assert figures.circle_figures.text.startswith("G_b = 2.54 µm\n")  # no mils in mm
    backlash = page.controls["backlash_in"]
    assert backlash.slider.title == "backlash_mm (mm)"
    low, high = tuner.bounds["backlash_in"]
    assert (backlash.slider.start, backlash.slider.end) == pytest.approx((25.4 * low, 25.4 * high))
    backlash.text.value = "0.0254"
    assert tuner.design.backlash_in == pytest.approx(1e-3, rel=1e-12)
    assert backlash.text.value == "0.0254" and not page.message.visible
    assert page.controls["K1"].slider.title == "K1 (ma/in)"  # the paper's design values


SERVED: list = []  # the tuners ``tune`` handed to its server (_Served)


class _Served:
    """In place of the tuner's server: keeps the tuner ``tune`` made, serves nothing."""

    def __init__(self, tuner, **options):
        SERVED.append(tuner)
        self.port = 1

    def start(self):
        pass

    def stop(self):
        pass

    class io_loop:  # the server's loop: Ctrl+C at once
        @staticmethod
        def start():
            raise KeyboardInterrupt


def test_tune_hands_its_units_to_the_page(cli, monkeypatch):
    from hydroservo.app import server

    monkeypatch.setattr(server, "serve", _Served)
    monkeypatch.setattr(server, "check_port", lambda address, port: None)
    SERVED.clear()
    for args, units in (((), "in"), (("--units", "mm"), "mm"), (("--units", "IN"), "in")):
        result = cli("tune", "--no-browser", *args)
        assert result.returncode == 0, result.stderr
        assert SERVED[-1].units.name == units
