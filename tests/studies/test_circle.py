"""The circular test (ISO 230-4): figures against linear theory, injected geometric faults
recovered, convergence in dt, speed, measured data and the command line."""

import json
import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.model.design import as_design
from hydroservo.model.linear import axis_state_space
from hydroservo.model.machine import Machine
from hydroservo.studies.circle import (
    circle_contour,
    measured_circular_test,
    parse_circle_spec,
    simulate_circular_test,
)

R, F = 1.0, 40.0
OMEGA = F / 60.0 / R


def linear_with(errors=None, x=None):
    data = {"geometric_errors": errors or {}}
    if x:
        data["x"] = x
    return Machine.from_mapping(data, source="test", base=hs.load_machine("linear"))


def closed_loop(axis, design, s):
    a, b, c, _ = axis_state_space(axis, as_design(design))
    return complex((c @ np.linalg.solve(s * np.eye(8) - a, b))[0, 0])


def ramp_lag(axis, design):
    """Steady ramp-following error / speed of the linear axis: -G'(0) = C A^-2 B, s."""
    a, b, c, _ = axis_state_space(axis, as_design(design))
    return float((c @ np.linalg.solve(a, np.linalg.solve(a, b)))[0, 0])


@pytest.fixture(scope="module")
def clean():
    return simulate_circular_test("A", linear_with(), R, F)


@pytest.fixture(scope="module")
def paper():
    return simulate_circular_test("A", "paper", R, F)


# radial size (in) of what each estimate stands for, for crosstalk
def radial_effects(f):
    return {
        "scale": R * abs(f["scale_mismatch"]["ppm"]) * 1e-6 / 2,
        "squareness": R * abs(f["squareness"]["urad"]) * 1e-6 / 2,
        "cyclic_x": f["cyclic_error"]["x_amplitude_in"],
        "cyclic_y": f["cyclic_error"]["y_amplitude_in"],
        "backlash_x": abs(f["backlash"]["x_in"]) / 2,
        "backlash_y": abs(f["backlash"]["y_in"]) / 2,
        "mismatch": R * OMEGA * abs(f["servo_mismatch_ms"]) * 1e-3 / 2,
    }


def test_command_is_lead_in_data_arc_overrun():
    for direction, turn in (("ccw", 1), ("cw", -1)):
        c = circle_contour(R, F, direction)
        assert c.segments[0].start == (R, 0.0)
        assert [round(math.degrees(s.sweep)) for s in c.segments] == [90, 360, 90]
        assert all(s.direction == direction for s in c.segments)
        assert c.segments[1].start == pytest.approx((0.0, turn * R))
        assert c.start_velocity == pytest.approx((0.0, turn * F / 60.0))


def test_mean_radius_change_is_the_closed_loop_gain(clean):
    g = closed_loop(hs.load_machine("linear").x, "A", 1j * OMEGA)
    theory = R * (abs(g) - 1.0)
    measured = clean.figures["mean_radius_change"]["in"]
    assert theory < 0 and abs(theory) > 1e-5
    assert measured == pytest.approx(theory, rel=0.01)
    # equal axes, no faults: a circle of that radius, both ways
    assert clean.figures["G_b"] < 1e-3 * abs(theory)
    assert clean.figures["F_max_ccw"] == pytest.approx(theory, rel=0.01)


def test_faster_feed_mean_radius_change():
    feed, radius = 200.0, 0.5
    result = simulate_circular_test("A", "linear", radius, feed, "ccw")
    g = closed_loop(hs.load_machine("linear").x, "A", 1j * feed / 60.0 / radius)
    theory = radius * (abs(g) - 1.0)
    assert result.figures["mean_radius_change"]["in"] == pytest.approx(theory, rel=0.01)


def test_servo_mismatch_is_the_difference_of_the_ramp_lags():
    machine = linear_with(x={"K5": 1.2 * 0.00318})  # more tachometer feedback: more lag
    lag_x, lag_y = ramp_lag(machine.x, "A"), ramp_lag(machine.y, "A")
    expected_ms = 1e3 * (lag_x - lag_y)
    assert expected_ms > 2.0
    result = simulate_circular_test("A", machine, R, F)
    assert result.figures["servo_mismatch_ms"] == pytest.approx(expected_ms, rel=0.10)
    # and the other way round: x faster than y
    machine = linear_with(x={"K5": 0.8 * 0.00318})
    expected_ms = 1e3 * (ramp_lag(machine.x, "A") - ramp_lag(machine.y, "A"))
    assert expected_ms < 0
    result = simulate_circular_test("A", machine, R, F)
    assert result.figures["servo_mismatch_ms"] == pytest.approx(expected_ms, rel=0.10)


FAULTS = {
    "scale": ({"scale_x_ppm": 20.0}, {"scale": R * 20e-6 / 2}),
    "squareness": ({"squareness_urad": -30.0}, {"squareness": R * 30e-6 / 2}),
    "cyclic": (
        {
            "cyclic_x_amplitude_in": 1e-4,
            "cyclic_x_pitch_in": 0.2,
            "cyclic_y_amplitude_in": 5e-5,
            "cyclic_y_pitch_in": 0.25,
        },
        {"cyclic_x": 1e-4, "cyclic_y": 5e-5},
    ),
}


def check_recovered(figures, errors, injected):
    effects = radial_effects(figures)
    for key, size in injected.items():
        assert effects[key] == pytest.approx(size, rel=0.05), key
    smallest = min(injected.values())
    for key, value in effects.items():
        if key not in injected:
            assert value < 0.10 * smallest, (key, value, smallest)
    if "scale_x_ppm" in errors:
        assert figures["scale_mismatch"]["ppm"] == pytest.approx(errors["scale_x_ppm"], rel=0.05)
    if "squareness_urad" in errors:
        assert figures["squareness"]["urad"] == pytest.approx(errors["squareness_urad"], rel=0.05)


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_each_geometric_fault_recovered_alone(fault):
    errors, injected = FAULTS[fault]
    result = simulate_circular_test("A", linear_with(errors), R, F)
    check_recovered(result.figures, errors, injected)


def test_geometric_faults_recovered_together():
    errors, injected = {}, {}
    for e, i in FAULTS.values():
        errors.update(e)
        injected.update(i)
    result = simulate_circular_test("A", linear_with(errors), R, F)
    check_recovered(result.figures, errors, injected)
    assert result.figures["cyclic_error"]["x_pitch_in"] == 0.2  # the machine's, given


@pytest.mark.slow
def test_cyclic_pitch_found_by_scanning_measured_data(tmp_path):
    errors, injected = FAULTS["cyclic"]
    simulated = simulate_circular_test("A", linear_with(errors), R, F)
    paths = []
    for run in simulated.runs:  # encoder files in mm, as a user would have them
        path = tmp_path / f"run-{run.direction}.csv"
        table = np.column_stack([run.t_s, run.x_in * 25.4, run.y_in * 25.4])
        np.savetxt(path, table, delimiter=",", header="t_s,x_mm,y_mm", comments="", fmt="%.12g")
        paths.append(path)
    measured = measured_circular_test(paths, R, F)
    f = measured.figures
    assert f["cyclic_error"]["x_pitch_in"] == pytest.approx(0.2, rel=0.01)
    assert f["cyclic_error"]["y_pitch_in"] == pytest.approx(0.25, rel=0.01)
    check_recovered(f, errors, injected)
    for key in ("G_b", "H", "G_ccw", "F_max_cw"):
        assert f[key] == pytest.approx(simulated.figures[key], rel=1e-6, abs=1e-9)


@pytest.mark.slow
def test_figures_converge_in_dt(paper):
    coarse = paper
    fine = simulate_circular_test("A", "paper", R, F, dt=hs.evaluate.__globals__["DEFAULT_DT"] / 4)
    for key in ("G_ccw", "G_cw", "G_b", "H", "F_max_ccw", "F_max_cw", "F_min_ccw", "F_min_cw"):
        assert coarse.figures[key] == pytest.approx(fine.figures[key], rel=0.01), key
    assert coarse.completed and fine.completed


def test_paper_machine_shows_spikes_and_lost_motion(paper):
    f = paper.figures
    spikes = f["reversal_spikes"]
    assert len(spikes) == 8
    assert {(s["direction"], s["angle_deg"]) for s in spikes} == {
        (d, a) for d in ("ccw", "cw") for a in (0.0, 90.0, 180.0, 270.0)
    }
    # friction makes outward quadrant spikes at every reversal
    assert all(s["height_in"] > 0.5 * f["F_max_ccw"] for s in spikes)
    assert all(0 < s["width_deg"] < 25 for s in spikes)
    assert f["backlash"]["x_in"] > 0 and f["backlash"]["y_in"] > 0


def test_ballbar_angle_dr_and_t_dr_data(tmp_path, paper):
    simulated = paper
    ccw, cw = simulated.runs
    a = tmp_path / "ccw.csv"
    np.savetxt(
        a,
        np.column_stack([np.degrees(ccw.theta), ccw.dr_in * 25.4e3]),
        delimiter=",",
        header="angle_deg,dr_um",
        comments="",
        fmt="%.12g",
    )
    b = tmp_path / "run-cw.csv"
    np.savetxt(
        b,
        np.column_stack([cw.t_s - cw.t_s[0], cw.dr_in]),
        delimiter=",",
        header="t,dr",
        comments="",
        fmt="%.12g",
    )
    measured = measured_circular_test([b, a], R, F)
    assert measured.directions == ("ccw", "cw")
    for key in ("G_ccw", "F_max_ccw", "F_min_ccw"):
        assert measured.figures[key] == pytest.approx(simulated.figures[key], rel=1e-3)
    # t,dr is placed in angle at the nominal feed: the servo's lag shifts it slightly
    assert measured.figures["H"] == pytest.approx(simulated.figures["H"], rel=0.05)


def test_one_direction_says_what_it_cannot_estimate():
    result = simulate_circular_test("A", "linear", R, F, "cw")
    d = result.to_dict()
    assert d["servo_mismatch_ms"] is None and "needs both" in d["servo_mismatch_method"]
    assert d["H"] is None and "G_ccw" not in d
    assert "one direction" in d["squareness"]["method"]


def test_circle_spec():
    assert parse_circle_spec("circle:R=1,F=40") == (1.0, 40.0, ("ccw",))
    r, f, d = parse_circle_spec("circle:R=25.4,F=1016,units=mm,dir=both")
    assert (r, f, d) == (pytest.approx(1.0), pytest.approx(40.0), ("ccw", "cw"))
    assert parse_circle_spec("paper") is None
    for bad in ("circle:R=0", "circle:Q=1", "circle:R=x", "circle:dir=up", "circle:R"):
        with pytest.raises(InputError, match="circle"):
            parse_circle_spec(bad)


@pytest.mark.slow
def test_cli_json_plot_and_out(cli, tmp_path):
    plot = tmp_path / "c.png"
    result = cli("circle", "--design", "A", "--machine", "linear", "--json", "--plot", str(plot))
    assert result.returncode == 0, result
    data = json.loads(result.stdout)
    for key in (
        "F_max_ccw",
        "F_min_ccw",
        "F_max_cw",
        "F_min_cw",
        "G_ccw",
        "G_cw",
        "G_b",
        "H",
        "servo_mismatch_ms",
        "reversal_spikes",
        "backlash",
        "squareness",
        "scale_mismatch",
        "cyclic_error",
        "mean_radius_change",
    ):
        assert key in data, key
    for key in ("backlash", "squareness", "scale_mismatch", "cyclic_error", "mean_radius_change"):
        assert data[key]["method"]
    assert plot.stat().st_size > 10_000
    out = tmp_path / "out"
    mm = cli(
        "circle",
        "--design",
        "A",
        "--units",
        "mm",
        "--radius",
        "25.4",
        "--feed",
        "1016",
        "--out",
        str(out),
    )
    assert mm.returncode == 0, mm
    assert "mils" not in mm.stdout and "um" in mm.stdout
    saved = json.loads((out / "circle.json").read_text())  # in mm, as asked
    assert saved["radius_mm"] == pytest.approx(25.4) and saved["feed_mm_per_min"] == pytest.approx(
        1016
    )
    assert saved["units"].startswith("lengths in mm") and "G_b" in saved
    assert (out / "circle.png").is_file()


@pytest.mark.slow
def test_cli_measured_with_compare(cli, tmp_path, paper):
    simulated = paper
    paths = []
    for run in simulated.runs:
        path = tmp_path / f"{run.direction}.csv"
        np.savetxt(
            path,
            np.column_stack([run.t_s, run.x_in, run.y_in]),
            delimiter=",",
            header="t,x,y",
            comments="",
            fmt="%.12g",
        )
        paths += ["--data", str(path)]
    result = cli("circle", *paths, "--compare", "B", "--json")
    assert result.returncode == 0, result
    data = json.loads(result.stdout)
    assert data["G_b"] == pytest.approx(simulated.figures["G_b"], rel=1e-6)
    assert data["compare"]["source"].startswith("design B")
    assert data["compare"]["G_b"] != pytest.approx(data["G_b"], rel=1e-3)


@pytest.mark.parametrize(
    "args, message",
    [
        (("--design", "A", "--radius", "0"), "--radius"),
        (("--design", "A", "--feed", "nan"), "--feed"),
        (("--design", "A", "--units", "cm"), "--units"),
        (("--design", "A", "--directions", "up"), "directions"),
        (("--design", "A", "--plot", "c.txt"), "--plot"),
        (("--compare", "A"), "--compare"),
        (("--data", "missing.csv"), "no such file"),
        (("--design", "A", "--scale", "-1"), "--scale"),
    ],
)
def test_cli_bad_options(cli, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    result = cli("circle", *args)
    assert result.returncode == 2, result
    assert result.stderr.startswith("error: ") and message in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_result_repr_and_plot(clean):
    assert "G_b=" in repr(clean) and "um" in repr(clean)
    drawn = clean.plot()
    assert len(drawn.axes) == 2 and len(drawn.artists) == 2


def test_circle_contour_spec_loads_like_any_contour():
    from hydroservo.motion.loaders import load_contour

    both = load_contour("circle:R=0.5,F=30,dir=both")
    assert len(both.segments) == 6
    assert both.segments[0].start == (0.5, 0.0)
    assert both.segments[3].start == pytest.approx((-0.5, 0.0))  # cw starts where ccw ends
    assert [s.direction for s in both.segments] == ["ccw"] * 3 + ["cw"] * 3
    assert both.segments[-1].end == pytest.approx((0.5, 0.0), abs=1e-12)
    ev = hs.evaluate("A", machine="linear", contour="circle:R=1,F=40")
    assert ev.completed and ev.t_f == pytest.approx(1.5 * 2 * math.pi / (40 / 60), rel=0.01)


def test_circle_gb_index_scores_the_circular_test(paper):
    ev = hs.evaluate("A", machine="paper", contour="circle:R=1,F=40,dir=both", index="circle-gb")
    test = paper
    assert ev.completed and ev.index_name == "circle-gb"
    assert ev.index == pytest.approx(test.figures["G_b"], rel=1e-3)
    assert ev.index != pytest.approx(sum(ev.terms.values()), rel=0.1)  # not the integral
    with pytest.raises(InputError, match="has none"):
        hs.evaluate("A", index="circle-gb")  # the paper's contour has no full circle


def test_circle_gb_index_from_the_command_line(cli, paper):
    args = ("--design", "A", "--contour", "circle:R=1,F=40,dir=both", "--index", "circle-gb")
    result = cli("evaluate", *args, "--json")
    assert result.returncode == 0, result
    index = json.loads(result.stdout)["index"]
    assert index == pytest.approx(paper.figures["G_b"], rel=1e-3)
    bad = cli("evaluate", "--design", "B", "--index", "circle-gb")
    assert bad.returncode == 2 and "full circles" in bad.stderr


def test_planned_circle_on_a_machine_with_motion_limits(tmp_path):
    limited = tmp_path / "limited.toml"
    limited.write_text(
        'base = "paper"\nmax_velocity_in_per_s = 2.0\nmax_acceleration_in_per_s2 = 20.0\n'
        "max_jerk_in_per_s3 = 2000.0\nblend_tolerance_in = 0.001\n"
    )
    planned = simulate_circular_test("A", limited, R, F, "ccw")
    run = planned.runs[0]
    assert run.theta[-1] - run.theta[0] == pytest.approx(2 * math.pi, rel=1e-3)  # the data arc
    assert run.t_s[0] > circle_contour(R, F, "ccw").times[1]  # the planned start is slower
    # the feed is within the limits: after the lead-in the servo sees the same circle
    unplanned = simulate_circular_test("A", "paper", R, F, "ccw")
    assert planned.figures["G_ccw"] == pytest.approx(unplanned.figures["G_ccw"], rel=0.01)
    ev = hs.evaluate("A", machine=limited, contour="circle:R=1,F=40", index="circle-gb")
    assert ev.index == pytest.approx(planned.figures["G_ccw"], rel=0.01)


GEOMETRY = {
    "scale_x_ppm": 50.0,
    "scale_y_ppm": -20.0,
    "squareness_urad": 80.0,
    "cyclic_x_amplitude_in": 2e-4,
    "cyclic_x_pitch_in": 0.2,
}


def test_geometric_layer_maps_slides_to_tool():
    errors = linear_with(GEOMETRY).geometric_errors
    xs, ys = np.array([0.3, -0.7]), np.array([0.5, 0.1])
    vx, vy = np.array([1.0, 0.0]), np.array([0.0, 2.0])
    x, y, ux, uy = errors.apply(xs, ys, vx, vy)
    k = 2 * math.pi / 0.2
    assert x == pytest.approx(xs * (1 + 50e-6) + 2e-4 * np.sin(k * xs) + 80e-6 * ys, abs=1e-15)
    assert y == pytest.approx(ys * (1 - 20e-6), abs=1e-15)
    assert ux == pytest.approx(vx * (1 + 50e-6 + 2e-4 * k * np.cos(k * xs)) + 80e-6 * vy)
    assert uy == pytest.approx(vy * (1 - 20e-6))
    none = hs.load_machine("paper").geometric_errors
    assert not none.active and none.apply(xs, ys, vx, vy)[0] is xs  # off: untouched


def test_geometric_errors_kept_by_machine_copies_and_left_out_of_dumps():
    machine = linear_with(GEOMETRY)
    for copy in (machine.linear_limit(), machine.replace(JL=0.02), machine.scaled("JL", 2.0)):
        assert copy.geometric_errors == machine.geometric_errors
    assert "geometric_errors" in machine.model_dump()
    assert "geometric_errors" not in hs.load_machine("paper").model_dump()


def test_geometric_layer_in_one_piece_and_streamed_runs():
    machine = linear_with(GEOMETRY)
    contour = circle_contour(R, F, "ccw")
    whole = hs.Simulation(machine, contour, "reversals").run("A")
    streamed = hs.Simulation(machine, contour, "reversals", chunk_steps=20000, keep_trace=True)
    assert streamed.streamed
    chunked = streamed.run("A")
    plain = hs.Simulation("linear", contour, "reversals").run("A").trace
    # (the run with errors goes on until the tool, not the slides, passes the end)
    n = min(len(whole.trace), len(chunked.trace), len(plain))
    assert np.abs(chunked.trace.x[:n] - whole.trace.x[:n]).max() < 1e-9
    assert np.abs(chunked.trace.y[:n] - whole.trace.y[:n]).max() < 1e-9
    shift = whole.trace.x[:n] - plain.x[:n]
    assert np.abs(shift).max() > 1e-4  # the errors are there: 2e-4 in of cyclic error alone


def test_a_design_that_diverges_is_a_flagged_result_not_an_error(cli, tmp_path):
    diverging = {**hs.load_design("B").as_dict(), "ccc_gain": 1e300}
    result = simulate_circular_test(diverging, "paper", directions="ccw")
    assert not result.completed and result.runs == () and "diverged" in result.reasons["ccw"]
    run = cli("circle", "--design", "B", "--set", "ccc_gain=1e300", "--out", tmp_path / "c")
    assert run.returncode == 1 and "did not complete" in run.stdout, run.stderr
    data = json.loads((tmp_path / "c" / "circle.json").read_text())
    assert data["completed"] is False and not (tmp_path / "c" / "circle.png").exists()
