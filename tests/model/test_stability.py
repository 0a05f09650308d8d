"""Linear analysis: the loops of docs/model.md section 7 and their margins."""

import control
import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.stability.loops import loops
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.simulation.margins import margins
from loop_algebra import loops_by_block_algebra, spring_loops_by_block_algebra

MACHINE = hs.load_machine()


@pytest.mark.parametrize("name", ["A", "B"])
def test_loops_match_block_algebra(name):
    d = hs.load_design(name)
    w = np.logspace(0, 4, 50)
    for ours, ref in zip(loops(MACHINE.x, d), loops_by_block_algebra(MACHINE.x, d)):
        a = np.squeeze(control.frequency_response(ours, w).complex)
        b = np.squeeze(control.frequency_response(ref, w).complex)
        assert np.allclose(a, b, rtol=1e-9)
        gm_a, pm_a, *_ = control.stability_margins(ours)
        gm_b, pm_b, *_ = control.stability_margins(ref)
        assert gm_a == pytest.approx(gm_b, rel=1e-6) and pm_a == pytest.approx(pm_b, rel=1e-6)


def test_design_a_is_a_stable_classical_design():
    (axis,) = margins(hs.load_design("A"), MACHINE)
    assert axis.velocity.closed_loop_stable and axis.position.closed_loop_stable
    assert StabilityRequirement().met([axis])
    assert 10 < axis.velocity.gain_crossover < 1000


@pytest.mark.parametrize("name", ["A", "B"])
def test_spring_loops_match_two_inertia_block_algebra(name):
    d = hs.load_design(name)
    w = np.logspace(0, 4, 60)
    for ours, ref in zip(
        loops(MACHINE.x, d, spring=True), spring_loops_by_block_algebra(MACHINE.x, d)
    ):
        a = np.squeeze(control.frequency_response(ours, w).complex)
        b = np.squeeze(control.frequency_response(ref, w).complex)
        assert np.allclose(a, b, rtol=1e-7)


@pytest.mark.parametrize("name", ["A", "B"])
def test_shaft_spring_changes_margins_by_at_most_2_db(name):
    """The spring (its resonance far above the crossovers) moves no gain margin by 2 dB or
    more, and no phase margin by 1 deg or more (B's velocity loop: 1.93 dB)."""
    d = hs.load_design(name)
    (rigid,), (spring,) = margins(d, MACHINE), margins(d, MACHINE, spring=True)
    for loop in ("velocity", "position"):
        r, k = getattr(rigid, loop), getattr(spring, loop)
        assert abs(r.gain_margin_db - k.gain_margin_db) < 2.0, loop
        assert abs(r.phase_margin_deg - k.phase_margin_deg) < 1.0, loop


def test_unstable_design_fails_the_requirement():
    d = hs.load_design("A").model_copy(update={"K3": 50000.0})
    assert not StabilityRequirement().met(margins(d, MACHINE))
    assert StabilityRequirement(enabled=False).met(margins(d, MACHINE))


def test_margins_take_names_and_paths_like_evaluate(tmp_path):
    from hydroservo.model.design import write_design

    by_name = margins("A")
    path = tmp_path / "a.toml"
    write_design(hs.load_design("A"), path)
    machine_file = hs.io.files.resolve("paper", "machines")
    assert margins(path, machine_file) == by_name == margins(hs.load_design("A"), MACHINE)
    assert by_name.meets_requirement and len(by_name) == 1
    assert by_name.to_dict()["rigid"]["x"]["position"]["meets_requirement"] is True


def test_margins_result_round_trips_per_axis_and_loop():
    import json

    from hydroservo.model.stability.result import MarginsResult

    paper = hs.load_machine("paper")
    machine = paper.model_copy(update={"y": paper.y.replace(JL=0.06, Trf=4 * paper.x.Trf)})
    result = margins("B", machine, compare=True, requirement=StabilityRequirement(6, 40))
    assert result.axis_names == ("x", "y") and len(result) == 2
    again = MarginsResult.from_dict(json.loads(json.dumps(result.to_dict())))
    assert again == result and again.to_dict() == result.to_dict()
    # the y loops are the y axis's own (its Trf and JL), not the x axis's
    gm_y = control.stability_margins(loops(machine.y, hs.load_design("B"))[1])[0]
    assert result.loop("y", "position").gain_margin_db == pytest.approx(
        20 * np.log10(gm_y), rel=1e-9
    )
    assert result.loop("y", "position") != result.loop("x", "position")


def test_margins_cli_reports_against_the_given_minimum(cli):
    strict = cli("margins", "--design", "A", "--pm-min", "80", "--json")
    assert strict.returncode == 0, strict.stderr
    import json

    data = json.loads(strict.stdout)
    assert data["requirement"]["phase_margin_deg"] == 80 and data["meets_requirement"] is False
    pm = data["rigid"]["x"]["velocity"]["phase_margin_deg"]
    assert data["rigid"]["x"]["velocity"]["meets_requirement"] is (pm >= 80)
    loose = cli("margins", "--design", "A", "--gm-min", "1", "--pm-min", "10")
    assert loose.returncode == 0 and "meets 1 dB / 10 deg on both loops: yes" in loose.stdout
    bad = cli("margins", "--design", "A", "--gm-min", "-1")
    assert bad.returncode == 2 and bad.stderr.startswith("error: --gm-min")


def test_time_step_check_round_trips_and_reads_inf_back():
    from hydroservo.simulation.timestep import TimeStepCheck, check_time_step

    check = check_time_step(hs.load_design("A"), hs.Simulation(dt=0.05))
    assert not check.passed and check.relative_difference > 0.05
    assert TimeStepCheck.from_dict(check.to_dict()) == check
    failed = TimeStepCheck(0.05, float("inf"), 1.0, float("inf"), 0.01, False)
    assert TimeStepCheck.from_dict(failed.to_dict()) == failed
    assert "at dt did not complete" in failed.warning()


# --- closed-loop figures: each value against an independent computation -------------------

PER_AXIS_MACHINE = """base = "paper"
name = "per-axis"
[y]
JL = 0.06
Trf = 0.016
"""


def first_crossing_by_bisection(T, level, low=1e-3, high=1e6):
    """The lowest w where |T(jw)| < level: a scan of python-control's frequency response
    brackets it, bisection on log w (with control.evalfr) finds it."""
    grid = np.logspace(np.log10(low), np.log10(high), 4000)
    gain = np.abs(np.squeeze(control.frequency_response(T, grid).complex))
    k = int(np.flatnonzero(gain < level)[0])
    a, b = np.log(grid[k - 1]), np.log(grid[k])
    for _ in range(60):
        mid = 0.5 * (a + b)
        below = abs(complex(control.evalfr(T, 1j * np.exp(mid)))) < level
        a, b = (a, mid) if below else (mid, b)
    return np.exp(0.5 * (a + b))


def independent_figures(L):
    """Kv (control.dcgain of s L), L(0), the -3 dB bandwidth of T = L/(1+L) by bisection,
    and the disk margins on a dense grid, all with python-control objects."""
    s = control.tf("s")
    T = control.feedback(L, 1)
    kv = float(np.real(control.dcgain(control.minreal(s * L, verbose=False))))
    t0 = abs(complex(control.evalfr(T, 1e-9j)))
    bandwidth = first_crossing_by_bisection(T, t0 * 10 ** (-3 / 20))
    disk = control.disk_margins(L, np.logspace(0, 4, 4000))
    return kv, t0, bandwidth, disk


@pytest.mark.parametrize("name", ["A", "B"])
def test_closed_loop_figures_match_python_control(name):
    d = hs.load_design(name)
    result = margins(d, MACHINE)
    for loop, L in zip(("velocity", "position"), loops_by_block_algebra(MACHINE.x, d)):
        ours = result.closed_loop("x", loop)
        kv, t0, bandwidth, (alpha, disk_gm, disk_pm) = independent_figures(L)
        assert ours.bandwidth == pytest.approx(bandwidth, rel=1e-6)
        assert ours.bandwidth_hz == pytest.approx(bandwidth / (2 * np.pi), rel=1e-6)
        assert ours.disk_margin == pytest.approx(alpha, rel=2e-3)
        assert ours.disk_gain_margin_db == pytest.approx(disk_gm, rel=2e-3)
        assert ours.disk_phase_margin_deg == pytest.approx(disk_pm, rel=2e-3)
        if loop == "position":  # one integrator: Kv finite, L(0) unbounded
            assert ours.kv == pytest.approx(kv, rel=1e-9) and ours.dc_gain == np.inf
            assert result.following_error_in("x") == pytest.approx(0.4 / kv, rel=1e-9)
        else:  # no integrator: Kv = 0, L(0) = Lv(0)
            dc = float(np.real(control.dcgain(L)))
            assert ours.kv == 0.0 and ours.dc_gain == pytest.approx(dc, rel=1e-9)
            assert t0 == pytest.approx(dc / (1 + dc), rel=1e-9)


def test_resonance_peak_is_the_maximum_of_the_closed_loop_gain():
    """Design B's velocity loop peaks (2.4 dB): the peak is the dense-grid maximum of
    |T(jw)| / |T(0)| computed by python-control; a design with no peak reports none."""
    d = hs.load_design("B")
    (peak,) = margins(d, MACHINE).closed_loop("x", "velocity").resonance_peaks
    T = control.feedback(loops_by_block_algebra(MACHINE.x, d)[0], 1)
    w = np.logspace(1, 4, 20001)
    gain = np.abs(np.squeeze(control.frequency_response(T, w).complex))
    t0 = abs(complex(control.evalfr(T, 1e-9j)))
    k = int(np.argmax(gain))
    assert peak.frequency == pytest.approx(w[k], rel=1e-3)
    assert peak.gain_db == pytest.approx(20 * np.log10(gain[k] / t0), abs=1e-4)
    assert peak.gain_db > 2.0
    assert margins("A", MACHINE).closed_loop("x", "position").resonance_peaks == ()


def test_unstable_closed_loop_has_no_bandwidth_or_disk_margin():
    d = hs.load_design("A").model_copy(update={"K3": 50000.0})
    figures = margins(d, MACHINE).closed_loop("x", "velocity")
    assert np.isnan(figures.bandwidth) and figures.resonance_peaks == ()
    assert figures.disk_margin == 0.0 and figures.kv == 0.0


@pytest.mark.slow
def test_margins_json_has_figures_for_both_loops_and_axes(cli, tmp_path):
    """The acceptance: ``margins --json`` gives bandwidth, Kv, following error and Hz
    crossovers for both loops and both axes of a per-axis machine; each value is the
    y axis's own (its Trf and JL), checked against python-control."""
    import json

    machine_file = tmp_path / "per-axis.toml"
    machine_file.write_text(PER_AXIS_MACHINE)
    run = cli("margins", "--design", "A", "--machine", str(machine_file), "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["feed_in_per_s"] == pytest.approx(0.4)
    machine = hs.load_machine(machine_file)
    d = hs.load_design("A")
    for variant in ("rigid", "spring"):
        assert set(data[variant]) == {"x", "y"}
    for axis_name, axis in (("x", machine.x), ("y", machine.y)):
        lv, lp = loops_by_block_algebra(axis, d)
        for loop, L in (("velocity", lv), ("position", lp)):
            entry = data["rigid"][axis_name][loop]
            *_, wpc, wgc, _ = control.stability_margins(L)
            assert entry["gain_crossover_hz"] == pytest.approx(wgc / (2 * np.pi), rel=1e-6)
            assert entry["phase_crossover_hz"] == pytest.approx(wpc / (2 * np.pi), rel=1e-6)
            kv, _, bandwidth, _ = independent_figures(L)
            assert entry["bandwidth_rad_s"] == pytest.approx(bandwidth, rel=1e-6)
            assert entry["bandwidth_hz"] == pytest.approx(bandwidth / (2 * np.pi), rel=1e-6)
            assert entry["kv_per_s"] == pytest.approx(kv, rel=1e-9, abs=1e-12)
            assert {"disk_margin", "disk_gain_margin_db", "disk_phase_margin_deg"} <= set(entry)
            assert isinstance(entry["resonance_peaks"], list)
        error = data["rigid"][axis_name]["position"]["following_error_in"]
        assert error == pytest.approx(0.4 / independent_figures(lp)[0], rel=1e-9)
        assert data["rigid"][axis_name]["position"]["following_error_mil"] == pytest.approx(
            1e3 * error
        )
        assert "bandwidth_hz" in data["spring"][axis_name]["position"]
    # the y axis's own loops (its slower ripple filter, heavier load), not x's
    x_bw, y_bw = (data["rigid"][a]["position"]["bandwidth_hz"] for a in ("x", "y"))
    assert abs(y_bw / x_bw - 1) > 0.05


def test_following_error_is_at_the_contour_feed(cli, tmp_path):
    """--contour sets the feed: a contour at 12 in/min halves the paper's following error."""
    import json

    text = hs.io.files.resolve("paper", "contours").read_text()
    slow = tmp_path / "slow.toml"
    slow.write_text(text.replace("feed_in_per_min = 24.0", "feed_in_per_min = 12.0"))
    paper = json.loads(cli("margins", "--design", "A", "--json").stdout)
    half = json.loads(cli("margins", "--design", "A", "--contour", str(slow), "--json").stdout)
    assert half["feed_in_per_s"] == pytest.approx(0.2)
    e_paper = paper["rigid"]["x"]["position"]["following_error_mil"]
    assert half["rigid"]["x"]["position"]["following_error_mil"] == pytest.approx(e_paper / 2)
    bad = cli("margins", "--design", "A", "--contour", str(tmp_path / "none.toml"), "--json")
    assert bad.returncode == 2 and bad.stderr.startswith("error:") and bad.stdout == ""


def test_the_feed_is_the_callers_and_read_when_first_asked_for(tmp_path):
    """The model loads no contour: margins_at_feed takes the feed (a value, or a function
    called once, when a following error is first asked for); hydroservo.margins passes
    its contour's, so a contour is read only then."""
    from hydroservo.errors import InputError
    from hydroservo.model.stability.result import margins_at_feed

    fixed = margins_at_feed("A", feed=0.2)
    assert fixed.feed_in_per_s == 0.2
    asked = []
    lazy = margins_at_feed("A", feed=lambda: asked.append("feed") or 0.4)
    assert asked == []
    assert lazy.following_error_in("x") == pytest.approx(2 * fixed.following_error_in("x"))
    lazy.to_dict()
    assert asked == ["feed"]
    unread = margins("A", contour=tmp_path / "none.toml")
    assert unread.meets_requirement  # the margins need no contour
    with pytest.raises(InputError, match=r"none\.toml"):
        unread.following_error_in("x")
    with pytest.raises(ValueError, match="no feed"):
        margins_at_feed("A").following_error_in("x")


def test_margins_table_in_hz(cli):
    rad = cli("margins", "--design", "A")
    in_hz = cli("margins", "--design", "A", "--hz")
    assert rad.returncode == 0 and in_hz.returncode == 0
    assert "gain crossover (rad/s)" in rad.stdout and "gain crossover (Hz)" in in_hz.stdout
    w_gc = margins("A")[0].position.gain_crossover
    assert f"{w_gc:.4g}" in rad.stdout and f"{w_gc / (2 * np.pi):.4g}" in in_hz.stdout
    kv = margins("A").closed_loop("x", "position").kv
    assert f"{kv:.4g}" in rad.stdout and "following error at 24 in/min (mil)" in rad.stdout
    error_mil = 1e3 * margins("A").following_error_in("x")
    assert f"{error_mil:.4g}" in rad.stdout


def test_closed_loop_figures_round_trip_through_json():
    import json

    from hydroservo.model.stability.result import MarginsResult

    result = margins("B", compare=True)
    again = MarginsResult.from_dict(json.loads(json.dumps(result.to_dict())))
    assert again.machine is None  # nothing to recompute from: the figures are read back
    assert again.closed_loop("x", "velocity") == result.closed_loop("x", "velocity")
    assert again.following_error_in("x", "spring") == result.following_error_in("x", "spring")
    assert again.to_dict() == result.to_dict()


@pytest.mark.slow
def test_bode_plot_marks_margins_and_overlays_designs():
    from hydroservo.model.stability.bode import bode_plot

    drawn = bode_plot("A", MACHINE, spring=False, hz=True, closed_loop=True)
    position = margins("A")[0].position
    bars = [line for line in drawn.axes[0].get_lines() if len(line.get_xdata()) == 2]
    # the gain-margin bar of the position loop: at its phase crossover (Hz), GM long
    (bar,) = [b for b in bars if b.get_xdata()[0] == pytest.approx(position.phase_crossover_hz)]
    assert -bar.get_ydata()[0] == pytest.approx(position.gain_margin_db)
    assert drawn.axes[1].get_xlabel() == "frequency (Hz)"
    labels = {line.get_label() for line in drawn.artists}
    assert labels == {
        "velocity loop",
        "position loop",
        "velocity loop closed",
        "position loop closed",
    }
    both = bode_plot({"start": "A", "optimum": "B"}, MACHINE, spring=False)
    assert {line.get_label() for line in both.artists} == {
        f"{who}: {loop} loop" for who in ("start", "optimum") for loop in ("velocity", "position")
    }


def test_acceptance_margins_json_of_design_a(cli):
    """``hydroservo margins --design A --json``: bandwidth, Kv, following error and Hz
    crossovers for both loops and both axes (the paper's axes are one machine: y repeats
    x, and reads back as one axis)."""
    import json

    from hydroservo.model.stability.result import MarginsResult

    run = cli("margins", "--design", "A", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["axes_identical"] is True
    keys = {"bandwidth_hz", "bandwidth_rad_s", "kv_per_s", "gain_crossover_hz"}
    keys |= {"phase_crossover_hz", "resonance_peaks", "disk_margin"}
    for variant in ("rigid", "spring"):
        for axis in ("x", "y"):
            for loop in ("velocity", "position"):
                assert keys <= set(data[variant][axis][loop]), (variant, axis, loop)
            assert data[variant][axis]["position"]["following_error_mil"] > 0
        assert data[variant]["y"] == data[variant]["x"]
    again = MarginsResult.from_dict(data)
    assert again.axis_names == ("x",) and again == hs.margins("A", compare=True)
    assert again.to_dict() == data
