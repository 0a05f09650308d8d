"""Issue 9, "wrong numbers and misleading output": each number checked against a physical or
geometric fact (not against the code's own earlier output)."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.model.design import as_design
from hydroservo.motion.gcode.interpreter import read_gcode
from hydroservo.motion.segments import Arc, Line
from hydroservo.scoring.index import load_index

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
CONTOURS = Path(__file__).parent / "data" / "contours"
CIRCLE_CCW_CW = CONTOURS / "circle-50mm-ccw-cw.nc"
TWO_PASSES = CONTOURS / "two-passes.nc"
PAPER_PROGRAMS = ("paper.nc", "paper-mm.nc", "paper-incremental.nc")


# --- f4 of the reversals index ------------------------------------------------------------


def test_reversals_index_scores_no_f4_on_a_contour_without_arcs():
    # The star has only straight lines: no axis reverses on an arc, so there is no flat-spot
    # window at all and f4 must be exactly zero (it was 1032 of I = 1034: the "no window"
    # placeholder [[1, 0]] was read as a window over the first inch of path).
    star = hs.load_contour(EXAMPLES / "star.nc")
    assert all(isinstance(s, Line) for s in star.segments)
    assert load_index("reversals").windows(star).shape == (0, 2)
    ev = hs.evaluate("B", contour=star, index="reversals")
    assert ev.completed
    assert ev.terms["f4"] == 0.0
    assert ev.index == pytest.approx(ev.terms["f1"] + ev.terms["f2"] + ev.terms["f3"], rel=1e-12)
    assert ev.goal_metrics()["flat"] == 0.0


def test_reversals_windows_of_a_full_circle_are_its_four_axis_reversals():
    # A full circle has an axis reversal every quarter turn: four windows, a quarter of the
    # circumference apart.
    circle = hs.load_contour(EXAMPLES / "circle.nc")
    (arc,) = [s for s in circle.segments if isinstance(s, Arc)]
    windows = load_index("reversals").windows(circle)
    assert len(windows) in (3, 4)  # 3 if the circle starts exactly at a reversal
    gaps = np.diff(windows[:, 0])
    assert gaps == pytest.approx(np.full(gaps.size, arc.length / 4), rel=1e-9)


# --- the default index fits the contour -----------------------------------------------------


@pytest.mark.parametrize(
    "contour, expected",
    [
        ("paper", "paper"),
        *((EXAMPLES / name, "paper") for name in PAPER_PROGRAMS),
        (EXAMPLES / "star.nc", "reversals"),
        (EXAMPLES / "circle.nc", "reversals"),
    ],
)
def test_default_index_is_the_one_that_fits_the_contour(contour, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("error", Notice)  # the default never needs a notice
        assert hs.Simulation(contour=contour).index.name == expected
        assert hs.Simulation(contour=contour, index="auto").index.name == expected


def test_a_shifted_paper_contour_is_not_the_paper_contour():
    text = (EXAMPLES / "paper.nc").read_text().replace("X-0.100310", "X-0.100110")
    moved = hs.motion.gcode.interpreter.parse_gcode(text, "moved.nc")
    assert not moved.is_paper
    assert hs.load_contour(EXAMPLES / "paper-mm.nc").is_paper


def test_explicit_paper_index_on_another_contour_says_what_it_does(cli):
    with pytest.warns(Notice, match="0 <= x <= 0.056 in"):
        hs.Simulation(contour=EXAMPLES / "star.nc", index="paper")
    run = cli(
        "evaluate", "--design", "B", "--contour", EXAMPLES / "star.nc", "--index", "paper", "--json"
    )
    assert run.returncode == 0
    notices = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(notices) == 1 and notices[0].startswith("notice: index 'paper'")
    assert json.loads(run.stdout)["index_weights"] == "paper"
    default = cli("evaluate", "--design", "B", "--contour", EXAMPLES / "star.nc", "--json")
    assert default.returncode == 0 and default.stderr == ""
    assert json.loads(default.stdout)["index_weights"] == "reversals"
    on_paper = cli("evaluate", "--design", "B", "--index", "paper", "--json")
    assert on_paper.returncode == 0 and on_paper.stderr == ""


# --- the paper's contour as a program gives the six Table-1 peaks ------------------------------


@pytest.mark.parametrize("name", PAPER_PROGRAMS)
def test_paper_program_gives_the_six_table_1_peaks(name, reference, cli):
    # The six peaks of docs/model.md's independent reference implementation, within the 0.006
    # mil the built-in contour meets (tests/simulation/test_golden.py); in mils (a G21
    # program reports in mm unless told: --units in).
    run = cli(
        "evaluate", "--design", "A", "--contour", EXAMPLES / name, "--index", "paper", "--json",
        "--units", "in",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    peaks = json.loads(run.stdout)["peaks"]
    assert len(peaks) == 6
    for got, (_, e_ref) in zip(peaks, reference["A"]["peaks"]):
        assert got["error_mils"] == pytest.approx(e_ref, abs=0.006)
    ev = hs.evaluate("B", contour=EXAMPLES / name)
    assert [e * 1e3 for _, e in ev.peaks()] == pytest.approx(
        [e for _, e in reference["B"]["peaks"]], abs=0.006
    )


# --- limit cycles -------------------------------------------------------------------------


@pytest.mark.parametrize("design", ["A", "B"])
def test_designs_a_and_b_on_the_paper_contour_do_not_oscillate(design):
    ev = hs.evaluate(design)
    assert ev.completed and not ev.oscillating and ev.reason == "completed"


def test_ringing_that_dies_out_is_not_a_limit_cycle():
    # Design B rings for ~0.3 s after the star's sharp corners, with the valve saturating
    # in turn, but it settles before each next corner and at the end.
    ev = hs.evaluate("B", contour=EXAMPLES / "star.nc")
    assert ev.completed and not ev.oscillating


def test_limit_cycle_on_a_circle_and_back_is_flagged(cli):
    # The case: a 50 mm circle CCW then CW at F1000. Design B completes it in a
    # flow-limited limit cycle (max |e_p| 600+ mils); design A follows it (about 1 mil).
    ev = hs.evaluate("B", contour=CIRCLE_CCW_CW)
    assert ev.completed and ev.oscillating
    assert ev.max_abs_error > 0.1
    assert "limit cycle" in ev.reason and "y-axis" in ev.reason
    # flow-limited: the swing is of the order of the slide speed the valve's flow limit
    # allows (SQ KQ KG / dm), far above the 0.66 in/s feed
    from hydroservo.studies.anticipate.base import flow_limited_speed

    amplitude = float(ev.reason.split("swings by ")[1].split(" in/s")[0])
    limit = flow_limited_speed(hs.Simulation(contour=CIRCLE_CCW_CW))[1]
    assert 0.5 * limit < amplitude < limit + 1000 / 25.4 / 60
    good = hs.evaluate("A", contour=CIRCLE_CCW_CW)
    assert good.completed and not good.oscillating and good.max_abs_error < 0.005
    run = cli("evaluate", "--design", "B", "--contour", CIRCLE_CCW_CW, "--json")
    data = json.loads(run.stdout)
    assert data["completed"] is True and data["oscillating"] is True
    assert "limit cycle" in data["reason"]
    text = cli("evaluate", "--design", "B", "--contour", CIRCLE_CCW_CW).stdout
    assert "oscillating" in text and "YES" in text


def test_growing_oscillation_of_an_unstable_loop_is_flagged():
    # K1 = 1e5 makes the position loop unstable: the run wanders past the end "completed".
    ev = hs.evaluate({**as_design("A").as_dict(), "K1": 1e5})
    assert ev.completed and ev.oscillating and "growing" in ev.reason


def test_limit_cycle_after_a_rapid_is_flagged():
    # A rapid commanded as a velocity step (no acceleration limit) throws design B into a
    # limit cycle that is still swinging at the end of the 0.2 s settle; the default
    # 5 in/s^2 rapid profile does not.
    step = hs.evaluate("B", contour=read_gcode(TWO_PASSES, rapid_accel=0.0))
    assert step.oscillating
    clean = hs.evaluate("B", contour=read_gcode(TWO_PASSES))
    assert clean.completed and not clean.oscillating


def test_oscillating_trial_is_not_feasible_and_is_counted_like_diverged():
    from hydroservo.studies.montecarlo import statistics
    from hydroservo.studies.optimize import ParameterSpace, Problem

    sim = hs.Simulation(contour=CIRCLE_CCW_CW)
    problem = Problem(sim, ParameterSpace.around(as_design("B")))
    trial = problem.trial(np.zeros(5))
    assert trial.completed and trial.oscillating and not trial.feasible
    assert json.loads(trial.to_json())["oscillating"] is True
    from hydroservo.simulation.batch import summarize

    kept = summarize(sim.run(as_design("B")))  # what a Monte Carlo sample keeps
    assert kept["completed"] is True and kept["oscillating"] is True
    ok = {
        "index": 1.0,
        "completed": True,
        "oscillating": False,
        "max_abs_error_mils": 1.0,
        "peaks_mils": [1.0],
        "goals": {},
    }
    stats = statistics([ok, {**ok, "oscillating": True, "index": 1e26}])
    assert stats["completed"] == 1 and stats["diverged"] == 1 and stats["oscillating"] == 1
    assert stats["index"]["max"] == 1.0
    assert math.isfinite(stats["index"]["mean"])


# --- the magnified path -----------------------------------------------------------------


def _path_lines(fig):
    """The lines drawn on the magnified-path axes (legend stubs left out)."""
    return [line for line in fig.axes[1].get_lines() if np.asarray(line.get_xdata()).size]


def test_magnified_path_leaves_rapids_unmagnified_and_fits_the_contour(tmp_path):
    # Two passes joined by a rapid: the tool on the rapid is not drawn magnified (it was a
    # loop of +-5 in around a 0.3 in part), the rapid itself is a thin dashed line.
    ev = hs.evaluate("B", contour=TWO_PASSES)
    fig = ev.plot()
    lines = _path_lines(fig)
    tool = lines[0]
    m = float(tool.get_label().split("error x")[1])
    x, y = np.asarray(tool.get_xdata()), np.asarray(tool.get_ydata())
    drawn = np.isfinite(x)
    assert not drawn.all()  # gaps: the rapid and its settle
    # every drawn point is within the magnified largest error of the contour's box
    reach = m * ev.max_abs_error * 1.001
    assert x[drawn].min() >= 0.0 - reach and x[drawn].max() <= 0.3 + reach
    assert y[drawn].min() >= 0.0 - reach and y[drawn].max() <= 0.1 + reach
    dashed = [line for line in lines if line.get_linestyle() == "--"]
    assert dashed and all(line.get_linewidth() < 1.0 for line in dashed)


def test_automatic_magnification_follows_the_error_and_the_contour_size():
    # The largest error is drawn at 10-25 % of the contour's size (1-2-5 rounding): on the
    # 50 mm circle (1.97 in across, about 1.3 mil of error) that is some 200x, not 40x.
    from hydroservo.io.plots import auto_magnification, contour_size

    for design, contour in (("A", CIRCLE_CCW_CW), ("A", "paper"), ("B", "paper")):
        ev = hs.evaluate(design, contour=contour)
        m = auto_magnification([ev])
        share = m * ev.max_abs_error / contour_size(ev.contour)
        assert 0.1 <= share <= 0.25, (design, contour, m)
    assert contour_size(hs.load_contour(CIRCLE_CCW_CW)) == pytest.approx(50 / 25.4, rel=1e-4)
    huge = hs.evaluate("B", contour=CIRCLE_CCW_CW)  # 600 mils: drawn to scale
    assert auto_magnification([huge]) == 1.0


@pytest.mark.slow
def test_magnification_can_be_set(cli, tmp_path):
    import matplotlib

    backend = matplotlib.get_backend()
    fig = hs.evaluate("A").plot(magnification=7)
    assert "error x7" in _path_lines(fig)[0].get_label()
    png = tmp_path / "a.png"
    run = cli("evaluate", "--design", "A", "--plot", png, "--magnification", "300")
    assert run.returncode == 0 and png.stat().st_size > 0
    assert "magnified 300x" in run.stdout
    assert matplotlib.get_backend() == backend  # plotting never switches it
    bad = cli("evaluate", "--design", "A", "--magnification", "3")
    assert bad.returncode == 2 and bad.stderr.startswith("error: --magnification")


# --- per-axis machines ------------------------------------------------------------------


def _per_axis_machine():
    from hydroservo.model.machine import load_machine

    paper = load_machine("paper")
    return paper.model_copy(update={"y": paper.y.replace(JL=0.06, Trf=4 * paper.x.Trf)})


def test_bode_plot_of_a_per_axis_machine_shows_both_axes():
    import control

    from hydroservo.model.stability.bode import bode_plot
    from hydroservo.model.stability.loops import loops

    machine = _per_axis_machine()
    fig = bode_plot(as_design("B"), machine, spring=False)  # a Drawn: .axes like a figure
    labels = [
        line.get_label()
        for line in fig.axes[0].get_lines()
        if np.asarray(line.get_xdata()).size > 2
    ]
    assert sorted(labels) == [
        "x position loop",
        "x velocity loop",
        "y position loop",
        "y velocity loop",
    ]
    # the y position loop drawn is the y axis's: its gain at 100 rad/s is |Lp_y(100j)|
    curve = next(line for line in fig.axes[0].get_lines() if line.get_label() == "y position loop")
    w, g = curve.get_xdata(), curve.get_ydata()
    k = int(np.argmin(np.abs(w - 100.0)))
    lp_y = loops(machine.y, as_design("B"))[1]
    expected = 20 * np.log10(abs(complex(control.evalfr(lp_y, 1j * w[k]))))
    assert g[k] == pytest.approx(expected, abs=1e-9)
    # the same through the result object, drawn on axes the caller gives
    from matplotlib.figure import Figure

    given = Figure().subplots(2, 1)
    drawn = hs.margins("B", machine).plot(ax=given, spring=False)
    assert drawn.axes == tuple(given) and len(drawn.artists) == 8
    assert {line.get_label() for line in drawn.artists} == set(labels)


def test_command_speed_through_each_axis_own_ripple_filter():
    # A command step h through 1/(1 + Trf s) rises at h/Trf at first: with Trf_y = 4 Trf_x
    # the y axis sees a quarter of the x axis's speed.
    from hydroservo.motion.command import CommandTable
    from hydroservo.studies.anticipate.base import Reference

    h, dt = 0.001, 1e-5
    t = np.arange(0.0, 0.05, dt)
    step = np.where(t >= 0.01, h, 0.0)
    table = CommandTable(t, step, step)
    vx, vy = table.servo_speed((0.004, 0.016))
    assert vx == pytest.approx(h / 0.004, rel=2e-3)
    assert vy == pytest.approx(h / 0.016, rel=2e-3)
    # within_speed filters each axis with its own Trf: the y axis, filtered 4x slower,
    # meets a limit just above its own speed (with the x axis's Trf it would not)
    machine = _per_axis_machine()
    ref = Reference(hs.Simulation(machine=machine), 0.9)
    grid = np.vstack([np.interp(ref.t, t, 10 * step), np.interp(ref.t, t, 10 * step)])
    sx, sy = ref.table(grid).servo_speed((machine.x.Trf, machine.y.Trf))
    assert sy < 0.5 * sx
    assert ref.within_speed(grid, (1.01 * sx, 1.01 * sy))
    assert not ref.within_speed(grid, (1.01 * sx, 0.99 * sy))


# --- the time step ----------------------------------------------------------------------


def test_a_coarse_time_step_is_checked_against_dt_over_4(cli):
    run = cli("evaluate", "--design", "A", "--dt", "0.05", "--json")
    assert run.returncode == 0
    check = json.loads(run.stdout)["dt_check"]
    assert check["dt"] == 0.05 and not check["passed"]
    assert check["relative_difference"] > 0.05  # some 10 % apart
    warning = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(warning) == 1 and warning[0].startswith("warning: --dt 0.05 s fails")
    assert "dt/4 = 0.0125 s" in warning[0] and "%" in warning[0]
    fine = cli("evaluate", "--design", "A", "--dt", "1e-4", "--json")
    assert fine.returncode == 0 and fine.stderr == ""
    assert json.loads(fine.stdout)["dt_check"]["passed"]
    default = cli("evaluate", "--design", "A", "--json")
    assert "dt_check" not in json.loads(default.stdout)


# --- small things -----------------------------------------------------------------------


@pytest.mark.slow
def test_calibrate_progress_total_is_its_whole_budget(cli):
    from hydroservo.studies.calibrate import CALIBRATE_EVALS, evaluation_budget

    assert evaluation_budget("cma-es", 3000) == CALIBRATE_EVALS == 3600
    assert evaluation_budget("nelder-mead", 3000) == 3000  # no polish after it
    run = cli("calibrate", "--max-evals", "20", "--seed", "1")
    assert run.returncode == 0, run.stderr
    # two bars: the search (of 20) and the polish (of 600), its own stage
    bars = {
        line.split()[0]: tuple(map(int, word.split("/")))
        for line in run.stderr.splitlines()
        for word in line.split()
        if word.count("/") == 1 and word.replace("/", "").isdigit()
    }
    assert set(bars) == {"calibrate", "polish"}
    assert bars["calibrate"] == (20, 20) and bars["polish"][1] == 600
    nfev = int(run.stdout.split(" evaluations")[0].split()[-1])
    assert nfev == bars["calibrate"][0] + bars["polish"][0]  # the bars and the summary agree


def test_bare_scipy_status_is_explained():
    from hydroservo.studies.optimize.methods.scipy_methods import scipy_message

    text = scipy_message("l-bfgs-b", "ABNORMAL: ")
    assert text.startswith("l-bfgs-b stopped (ABNORMAL): the line search")
    assert (
        scipy_message("powell", "Optimization terminated successfully.")
        == "Optimization terminated successfully."
    )


def test_index_ratio_words_say_higher_when_worse():
    from hydroservo.cli.common import _ratio_words

    assert _ratio_words(2.58) == "2.58x lower"
    assert _ratio_words(0.83) == "1.20x higher"
    assert _ratio_words(1.0) == "unchanged"
    assert _ratio_words(None).startswith("not comparable")


def test_a_command_that_changes_nothing_does_not_beat_no_anticipation():
    # The contour's own command moved by 1e-7 in (0.0001 mil): the largest error on every
    # perturbed machine falls in its last digits (0.007 %), which is no improvement; the
    # reversal method's "beats no anticipation on 10/10 (worst cut 0.0 %)" was such a case.
    from hydroservo.motion.command import CommandTable
    from hydroservo.studies.anticipate import robustness

    sim = hs.Simulation()
    t, x, y = sim.contour.command_table(sim.time_limit)
    rows = robustness(sim, as_design("B"), CommandTable(t, x - 1e-7, y))
    assert all(r["max_error_with_mils"] < r["max_error_without_mils"] for r in rows)
    assert all(abs(r["max_error_cut_percent"]) < 0.05 for r in rows)
    assert not any(r["beats_no_anticipation"] for r in rows)
    assert not any(r["lowers_index"] for r in rows)


@pytest.mark.slow
def test_history_has_every_evaluation_once_in_order(tmp_path):
    # scipy evaluates its start point again, the hill climbing returns to base points:
    # those are the same evaluation, not new lines (the file had gaps in n and the start
    # twice).
    for method in ("nelder-mead", "hill-climb", "l-bfgs-b"):
        path = tmp_path / f"{method}.jsonl"
        result = hs.optimize("A", method=method, max_evals=40, history_path=path)
        lines = [json.loads(line) for line in path.read_text().splitlines()]
        assert (
            [line["n"] for line in lines]
            == list(range(len(lines)))
            == [t.n for t in result.history]
        )
        assert len({tuple(line["u"]) for line in lines}) == len(lines)
        assert result.nfev == len(lines) <= 40


def test_sensitivity_plot_says_it_was_written(cli, tmp_path):
    png = tmp_path / "tornado.png"
    run = cli("sensitivity", "--design", "B", "--plot", png)
    assert run.returncode == 0 and png.stat().st_size > 0
    assert f"tornado plot written to {png}" in " ".join(run.stdout.split())


def test_a_search_that_finds_nothing_is_not_bad_input(cli, tmp_path, monkeypatch):
    # Joint feedforward tuning that finds no stable design is a result of the search,
    # not bad input: one line, exit status 1 (it was reported like bad input, status 2);
    # a calibration that finds no stable design says so (it reported the start as the fit).
    import sys

    from hydroservo.studies.optimize.result import OptimizationResult

    opt = sys.modules["hydroservo.studies.optimize"]

    def nothing(*args, **kwargs):
        return OptimizationResult(
            x=None,
            fun=math.inf,
            nfev=7,
            nit=0,
            success=False,
            message="evaluation budget used up; no evaluated design met the stability requirement",
            history=[],
            margins=[],
            dt_check={},
            method="nelder-mead",
            seconds=0.0,
        )

    monkeypatch.setattr(opt, "optimize", nothing)
    run = cli(
        "anticipate",
        "--design",
        "B",
        "--method",
        "feedforward",
        "--joint",
        "--no-robust",
        "--out",
        tmp_path / "ant",
    )
    assert run.returncode == 1
    lines = [line for line in run.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "found no design that meets the stability" in lines[0]
    assert "Traceback" not in run.stderr
    fit = cli("calibrate", "--max-evals", "20")
    assert fit.returncode == 1 and "fitted design" not in fit.stdout
    lines = [line for line in fit.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "nothing fitted" in lines[0]
