"""The ballbar on synthetic tests with known faults (tests/studies/ballbar_files.py): the step and
the spike at each axis reversal told apart, coarse data analysed with its resolution
stated, what a file sweeps said right, figures below the resolution printed as 0, and the
polar plot's legend clear of the spike labels."""

import json
import math

import numpy as np
import pytest
from ballbar_files import ballbar_run, write_angle_dr, write_xy

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.studies.circle import measured_circular_test, simulate_circular_test

R, F = 1.0, 40.0
UM = 25400.0


def ballbar_files(folder, name, quantum_um=0.001, xy=False, **faults):
    """Both directions of a synthetic test, as files; their paths."""
    paths = []
    for direction in ("ccw", "cw"):
        angle, x, y, dr = ballbar_run(direction, R, **faults)
        path = folder / f"{name}-{direction}.csv"
        paths.append(write_xy(path, x, y) if xy else write_angle_dr(path, angle, dr, quantum_um))
    return paths


def reversals(result):
    """(step um, spike um, width deg, resolved) of each of the eight reversals."""
    spikes = result.figures["reversal_spikes"]
    assert len(spikes) == 8
    heights = [s["height_in"] * UM for s in spikes]  # before the step (new): what was wrong
    return [(s["step_in"] * UM, h, s["width_deg"], s["resolved"]) for s, h in zip(spikes, heights)]


def test_a_pure_backlash_step_is_a_step_not_a_spike(tmp_path):
    # 5 um of lost motion in each axis: the old analysis called it eight 4.1-4.3 um
    # spikes, 17-18 deg wide
    result = measured_circular_test(ballbar_files(tmp_path, "step", backlash_um=(5, 5)), R, F)
    heights = [s["height_in"] * UM for s in result.figures["reversal_spikes"]]
    assert len(heights) == 8 and max(abs(h) for h in heights) < 0.02
    for step, _, _, _ in reversals(result):
        assert step == pytest.approx(5.0, abs=0.02)
    backlash = result.figures["backlash"]
    assert backlash["x_in"] * UM == pytest.approx(5.0, abs=0.02)
    assert backlash["y_in"] * UM == pytest.approx(5.0, abs=0.02)


def test_a_pure_stick_slip_spike_is_a_spike_not_a_step(tmp_path):
    paths = ballbar_files(tmp_path, "spike", spike_um=4.0, rise_deg=0.5, decay_deg=3.0)
    result = measured_circular_test(paths, R, F)
    for step, spike, width, resolved in reversals(result):
        assert abs(step) < 0.05
        assert spike == pytest.approx(4.0, abs=0.05)
        assert 2.0 < width < 5.0 and resolved
    backlash = result.figures["backlash"]
    assert abs(backlash["x_in"]) * UM < 0.02 and abs(backlash["y_in"]) * UM < 0.02


@pytest.mark.parametrize(
    "shape",
    [dict(rise_deg=0.5, decay_deg=3.0), dict(rise_deg=2.0, decay_deg=8.0)],
    ids=["sharp", "wide"],
)
def test_a_step_and_a_spike_together_are_both_found(tmp_path, shape):
    # the old analysis added them up: 8 um spikes
    paths = ballbar_files(tmp_path, "both", backlash_um=(5, 5), spike_um=4.0, **shape)
    result = measured_circular_test(paths, R, F)
    for step, spike, _, _ in reversals(result):
        assert step == pytest.approx(5.0, abs=0.1)
        assert spike == pytest.approx(4.0, abs=0.1)


def test_unequal_faults_are_told_to_their_axes(tmp_path):
    paths = ballbar_files(tmp_path, "xonly", backlash_um=(6, 2), spike_um=3.0)
    result = measured_circular_test(paths, R, F)
    for s in result.figures["reversal_spikes"]:
        expected = 6.0 if s["axis"] == "x" else 2.0
        assert s["step_in"] * UM == pytest.approx(expected, abs=0.1), s
        assert s["height_in"] * UM == pytest.approx(3.0, abs=0.1), s


def test_noisy_quantised_reading(tmp_path):
    # a ballbar's reading: 0.1 um steps, 0.2 um of noise
    faults = dict(quantum_um=0.1, noise_um=0.2)
    step = measured_circular_test(ballbar_files(tmp_path, "s", backlash_um=(5, 5), **faults), R, F)
    assert step.figures["resolution"]["radial_in"] * UM == pytest.approx(0.1)
    for s in step.figures["reversal_spikes"]:
        assert s["step_in"] * UM == pytest.approx(5.0, abs=0.2)
        # no spike: what is left is the noise (the largest of a few hundred samples)
        assert abs(s["height_in"]) < 5 * s["noise_in"] and s["noise_in"] * UM < 0.3
    both = ballbar_files(tmp_path, "b", backlash_um=(5, 5), spike_um=4.0, **faults)
    for step, spike, _, _ in reversals(measured_circular_test(both, R, F)):
        assert step == pytest.approx(5.0, abs=0.25)
        assert spike == pytest.approx(4.0, abs=0.6)


def test_coarse_data_is_analysed_with_its_resolution_stated(tmp_path):
    # 1 deg apart, the first angle not repeated (0..359): refused before ("they sweep
    # 359.0 deg")
    paths = ballbar_files(
        tmp_path, "coarse", spacing_deg=1.0, sweep_deg=359.0, backlash_um=(5, 5), spike_um=4.0
    )
    result = measured_circular_test(paths, R, F)
    limits = result.figures["resolution"]
    assert limits["spacing_deg"] == pytest.approx(1.0)
    assert limits["spike_width_deg"] == pytest.approx(3.0)
    assert limits["cyclic_pitch_in"] > 0.1 * R  # no pitch shorter than 8 samples looked for
    for step, spike, _, _ in reversals(result):
        assert step == pytest.approx(5.0, abs=0.2)
        assert spike == pytest.approx(4.0, abs=0.3)
    # a spike narrower than the spacing: found, said to be unresolved, its height a bound
    narrow = ballbar_files(
        tmp_path,
        "narrow",
        spacing_deg=1.0,
        sweep_deg=359.0,
        spike_um=4.0,
        rise_deg=0.05,
        decay_deg=0.4,
    )
    for s in measured_circular_test(narrow, R, F).figures["reversal_spikes"]:
        assert not s["resolved"] and 0.2 < s["height_in"] * UM <= 4.0


def test_very_coarse_data_says_what_it_cannot_resolve(cli, tmp_path):
    # 20 readings, 18 deg apart: too few near each reversal for its fit, too far apart for
    # any cyclic pitch; the rest is analysed and drawn
    paths = ballbar_files(
        tmp_path, "sparse", quantum_um=0.1, spacing_deg=18.0, sweep_deg=342.0, backlash_um=(5, 5)
    )
    plot = tmp_path / "sparse.png"
    run = cli("circle", "--data", paths[0], "--data", paths[1], "--plot", plot, "--json")
    assert run.returncode == 0, run
    data = json.loads(run.stdout)
    assert data["resolution"]["spacing_deg"] == pytest.approx(18.0)
    assert data["resolution"]["cyclic_pitch_in"] is None
    assert data["cyclic_error"]["x_amplitude_in"] is None
    assert "too far apart" in data["cyclic_error"]["method"]
    assert all(s["step_in"] is None and s["height_in"] is None for s in data["reversal_spikes"])
    assert data["backlash"]["x_in"] * UM == pytest.approx(5.0, abs=0.5)
    assert plot.stat().st_size > 10_000
    printed = cli("circle", "--data", paths[0], "--data", paths[1])
    assert "too far apart for any cyclic pitch" in printed.stdout, printed


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_a_coarse_whole_test_of_540_deg_is_read(tmp_path, direction):
    # encoder positions 0.7 deg apart over lead-in, data arc and overrun
    _, x, y, _ = ballbar_run(
        direction, R, spacing_deg=0.7, sweep_deg=540.4, backlash_um=(5, 5), spike_um=4.0
    )
    path = write_xy(tmp_path / f"whole-{direction}.csv", x, y)
    run = measured_circular_test([path], R, F).runs[0]
    assert run.direction == direction
    swept = run.turn * (run.theta[-1] - run.theta[0])
    assert 2 * math.pi - math.radians(0.7) < swept <= 2 * math.pi
    # the data arc starts at the first sample from 90 deg on (the tool's angle: the command's
    # but for the lost motion across the travel, 2.5 um on 1 in)
    start = math.degrees(run.turn * run.theta[0]) % 360
    assert start == pytest.approx(90.3, abs=0.01)


@pytest.mark.parametrize("direction, sweep", [("ccw", 180.0), ("cw", 180.0), ("cw", 300.0)])
def test_a_short_file_is_refused_with_what_it_sweeps(tmp_path, direction, sweep):
    angle, _, _, dr = ballbar_run(direction, R, spacing_deg=2.0, sweep_deg=sweep)
    path = write_angle_dr(tmp_path / f"short-{direction}.csv", angle, dr)
    with pytest.raises(InputError, match=f"{direction}: they sweep {sweep:.1f} deg"):
        measured_circular_test([path], R, F)


def test_a_file_that_turns_back_is_refused_at_its_line(tmp_path):
    angle, _, _, dr = ballbar_run("ccw", R, spacing_deg=1.0, sweep_deg=400.0)
    angle = np.concatenate([angle, angle[::-1][1:]])  # and back again, in one file
    dr = np.concatenate([dr, dr[::-1][1:]])
    path = write_angle_dr(tmp_path / "both-ways.csv", angle, dr)
    with pytest.raises(InputError, match=r"line 403: the polar angle turns back .*one file per"):
        measured_circular_test([path], R, F)


def test_figures_below_the_resolution_print_as_zero(cli, tmp_path):
    from hydroservo.studies.circle.resolution import decimal_quantum, figure_text

    assert figure_text(2.4e-14, 1e-9) == "0" and figure_text(-3e-9, 1e-9, 1e3) == "-3e-06"
    assert figure_text(math.nan, 1.0) == "-"
    assert decimal_quantum([2.5, 0.0125, 3.0, 1.25]) == pytest.approx(0.01)
    paths = ballbar_files(tmp_path, "step", backlash_um=(5, 5))
    run = cli("circle", "--data", paths[0], "--data", paths[1])
    assert run.returncode == 0, run
    assert "squareness: 0 urad" in run.stdout and "scale mismatch (x - y): 0 ppm" in run.stdout
    assert "e-1" not in run.stdout  # no round-off shown as a figure (was 1.572e-14 urad)
    assert "resolution: samples up to 0.1 deg apart" in run.stdout
    data = measured_circular_test(paths, R, F).to_dict()
    assert data["resolution"]["radial_in"] == pytest.approx(0.001 / UM)
    assert "step_in" in data["reversal_spikes"][0] and data["reversal_method"]


def test_backlash_is_said_to_be_the_step_the_ballbar_sees():
    from hydroservo.cli.circle import console, print_result

    machine = hs.load_machine("paper")
    gap = 2 * machine.x.thetaD * machine.x.KG
    result = simulate_circular_test("A", machine, R, F, "ccw")
    backlash = result.figures["backlash"]
    assert backlash["gear_gap_x_in"] == pytest.approx(gap) and gap * UM > 100
    assert 0 < backlash["x_in"] < 0.05 * gap  # the loop takes most of the gap up
    assert "as the ballbar sees it" in backlash["method"]
    assert "not a gear gap" in backlash["method"]
    with console.capture() as printed:
        print_result(result, "in")
    text = " ".join(printed.get().split())
    assert "the machine's gear gap is x 101.6 um" in text, text
    assert "the step (x, y) is what the tool still loses" in text


@pytest.mark.slow
def test_a_drives_gear_gap_is_its_plants_backlash():
    """On an SI drive the gap beside the ballbar's step is the plant's own ``backlash``
    (not the paper's 2 thetaD KG), taken up by a loop on the table, not by one at the
    motor; a plant without a gap says so."""
    from hydroservo.model import axes
    from hydroservo.studies.circle.result import gear_gap_method

    paper = gear_gap_method(hs.load_machine("paper"), hs.load_design("A"))
    assert "2 thetaD KG" in paper and "closed on the slide, takes it up" in paper
    screw = hs.load_machine("ballscrew")
    at_table = gear_gap_method(screw, axes.drive_design(screw))
    at_motor = gear_gap_method(screw, axes.drive_design(screw, {"position_feedback": "motor"}))
    for text in (at_table, at_motor):
        assert "plant ballscrew's backlash" in text and "thetaD" not in text
    assert "closed on the table (a linear scale), takes it up" in at_table
    assert "closed at the motor" in at_motor and "does not see it" in at_motor
    assert "backlash_m" in at_motor  # what takes it out there
    motor = hs.load_machine("linear_motor")
    assert "has no gap" in gear_gap_method(motor, axes.drive_design(motor))


@pytest.mark.slow  # over a second of the fast suite
def test_compare_legend_is_clear_of_the_spike_labels(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from hydroservo.studies.circle.result import with_compare

    faults = dict(backlash_um=(2, 2), spike_um=30.0)
    measured = measured_circular_test(ballbar_files(tmp_path, "m", **faults), R, F)
    other = measured_circular_test(ballbar_files(tmp_path, "o", spike_um=12.0), R, F)
    drawn = with_compare(measured, other).plot(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 10_000
    polar = drawn.axes[0]
    renderer = FigureCanvasAgg(polar.figure).get_renderer()
    view = polar.get_window_extent(renderer)
    legend = polar.get_legend().get_window_extent(renderer)
    labels = [t.get_window_extent(renderer) for t in polar.texts if "\u00b5m" in t.get_text()]
    spikes = [box for box in labels if box.y0 > view.y0]
    assert len(spikes) == 8  # the eight spike labels, all drawn
    assert all(not legend.overlaps(box) for box in spikes)
    assert legend.y1 <= view.y0 + 1  # below the polar view
    figure = polar.figure.bbox
    for text in polar.texts:  # the figures and the diagnosis are inside the picture
        box = text.get_window_extent(renderer)
        assert box.y0 >= figure.y0 - 1 and box.x1 <= figure.x1 + 1, text.get_text()
