"""The measurement reader: units, the tool's own traces, NaN, gaps and outliers."""

import warnings

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError, Notice
from hydroservo.simulation.trace import Trace
from hydroservo.studies.identify.measurement import load_measurement, noise_level

T = np.arange(400) * 1e-3
X = 0.01 * np.sin(2 * np.pi * 3 * T)
Y = 0.02 * T


def _write(path, header, columns, unit_row=None):
    lines = [header] + ([unit_row] if unit_row else [])
    lines += [",".join(f"{v:.12g}" for v in row) for row in zip(*columns)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_millimetres_by_option_unit_row_or_suffix_read_as_inches(tmp_path):
    cols = [T, X * 25.4, Y * 25.4, X * 25.4, Y * 25.4]
    a = load_measurement(_write(tmp_path / "a.csv", "t,xc,yc,x,y", cols), units="mm")
    b = load_measurement(_write(tmp_path / "b.csv", "t,xc,yc,x,y", cols, unit_row="s,mm,mm,mm,mm"))
    c = load_measurement(_write(tmp_path / "c.csv", "t_s,xc_mm,yc_mm,x_mm,y_mm", cols))
    for m in (a, b, c):
        np.testing.assert_allclose(m.signals["x"], X, atol=1e-15)
        np.testing.assert_allclose(m.yc, Y, atol=1e-15)


def test_a_unit_that_contradicts_units_mm_is_refused(tmp_path):
    path = _write(tmp_path / "a.csv", "t_s,xc_in,yc_in,x_in,y_in", [T, X, Y, X, Y])
    with pytest.raises(InputError, match="line 1: column 'xc_in' says 'in' but --units mm"):
        load_measurement(path, units="mm")


def test_the_tools_own_trace_with_states_is_read_with_every_signal(tmp_path):
    ev = hs.evaluate("A", keep_trace=True, states=True)
    ev.write_trace(tmp_path / "trace.csv")
    m = load_measurement(tmp_path / "trace.csv")
    assert set(m.signals) == {"x", "y", "vx", "vy", "px", "py", "ix", "iy"}
    np.testing.assert_allclose(m.signals["px"], ev.trace.states["px"], rtol=1e-9)
    # stuck intervals come from the friction mode column
    assert ev.trace.stick_intervals("y")


def test_nan_cells_gaps_and_an_outlier_are_handled_with_notices(tmp_path):
    rng = np.random.default_rng(3)
    x = X + rng.normal(0, 2e-6, T.size)
    x[50] = np.nan
    x[120] += 0.01  # an outlier
    t = T.copy()
    t[300:] += 0.5  # a gap of 0.5 s
    path = _write(tmp_path / "m.csv", "t,xc,yc,x,y", [t, X, Y, x, Y])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", Notice)
        m = load_measurement(path)
    text = " ".join(str(w.message) for w in caught)
    assert "line 52" in text and "line 122" in text and "gap" in text
    assert np.isnan(m.signals["x"][50]) and np.isnan(m.signals["x"][120])
    assert np.isfinite(m.signals["x"]).sum() == T.size - 2
    assert noise_level(m.signals["x"]) == pytest.approx(2e-6, rel=0.15)


def test_uneven_sampling_is_read_at_its_own_times(tmp_path):
    t = np.sort(np.random.default_rng(1).uniform(0, 0.4, 300))
    t[0] = 0.0
    m = load_measurement(_write(tmp_path / "u.csv", "t,xc,yc,x,y", [t, t, t, t, t]))
    np.testing.assert_allclose(m.t, t)
    assert m.command().t.size == 300


def test_states_change_nothing_else_and_stream_as_in_one_piece():
    sim = hs.Simulation()
    plain, kept = sim.run("A"), sim.run("A", states=True)
    assert plain.trace.states is None
    assert kept.index == plain.index
    np.testing.assert_array_equal(kept.trace.x, plain.trace.x)
    streamed = hs.Simulation(chunk_steps=1000, keep_trace=True).run("A", states=True)
    for name, values in kept.trace.states.items():
        np.testing.assert_allclose(streamed.trace.states[name], values, rtol=1e-12, atol=1e-12)
    # the load pressure holds friction at the steady-state start: (alpha*w + TF)/dm
    m = sim.machine.x
    w = sim.contour.start_velocity[0] / m.KG
    assert kept.trace.states["px"][0] == pytest.approx((m.alpha * w + m.TF) / m.dm)


def test_evaluate_trace_states_writes_the_columns_with_units(cli, tmp_path):
    trace = tmp_path / "t.csv"
    result = cli("evaluate", "--design", "A", "--trace", str(trace), "--trace-states")
    assert result.returncode == 0, result.stderr
    header = trace.read_text().splitlines()[0].split(",")
    assert header[6:] == [h for h, _ in Trace.STATE_CSV_COLUMNS]
    assert "px_psi" in header and "mode_y" in header
    refused = cli("evaluate", "--design", "A", "--trace-states")
    assert refused.returncode == 2 and "--trace" in refused.stderr


# -- real data: quantised values, high-rate noisy signals, large files (issue 20) --------


def test_the_resolution_of_a_grid_of_significant_figures_and_of_none():
    from hydroservo.io.quantisation import detect_resolution

    rng = np.random.default_rng(2)
    smooth = 0.3 + 0.01 * np.sin(2 * np.pi * 3 * T)
    counts = detect_resolution(np.round(smooth / 1e-4) * 1e-4)  # an encoder of 1e-4 in
    assert counts.step == pytest.approx(1e-4, rel=1e-9)
    assert counts.significant_figures is None
    # mm to 3 significant figures, crossing 100 mm: 0.1 mm below, 1 mm above
    mm = 99.0 + 3.0 * np.sin(2 * np.pi * 2 * T) + rng.normal(0, 0.05, T.size)
    written = np.array([float(f"{v:.3g}") for v in mm])
    figures = detect_resolution(written, 1 / 25.4)
    assert figures.significant_figures == 3
    steps = figures.steps(written / 25.4)
    np.testing.assert_allclose(steps, np.where(written >= 100, 1.0, 0.1) / 25.4, rtol=1e-9)
    noisy = detect_resolution(smooth + rng.normal(0, 2e-6, T.size))
    assert noisy.step == 0.0 and noisy.noise_floor(smooth).max() < 1e-9
    assert detect_resolution(Y).step == 0.0  # a ramp of equal steps is not a grid


def test_a_quantised_signal_reports_its_resolution_and_takes_it_as_its_noise(tmp_path):
    slow = 0.002 * np.sin(2 * np.pi * T)  # 0.13 counts a sample: d3 mostly 0
    x = np.round(slow / 1e-4) * 1e-4
    path = _write(tmp_path / "q.csv", "t,xc,yc,x,y", [T, slow, Y, x, Y])
    with pytest.warns(Notice, match=r"x: its values lie on a grid of 0.0001 in"):
        m = load_measurement(path)
    assert m.to_dict()["resolution"]["x"]["step"] == pytest.approx(1e-4)
    assert noise_level(x) < 0.1 * 1e-4 / np.sqrt(12)  # the third differences alone
    assert m.noise()["x"] == pytest.approx(1e-4 / np.sqrt(12))


def _chirp_states(rate: float, seed: int = 0):
    """Slide velocity and load pressure of a 2 s chirp (2 to 40 Hz, 0.005 in) as a servo
    with Coulomb friction gives them: the velocity sticks at every reversal (a kink),
    the pressure swings by 2 TF/dm within a millisecond; noise on both."""
    t = np.arange(0.0, 2.0, 1.0 / rate)
    phase = 2 * np.pi * (2.0 * t + 0.5 * (40.0 - 2.0) / 2.0 * t**2)
    speed = 0.005 * 2 * np.pi * (2.0 + 19.0 * t) * np.cos(phase)
    v = np.where(np.abs(speed) < 0.002, 0.0, speed - np.sign(speed) * 0.002)
    p = 156.0 * np.tanh(speed / 0.0005) + 20.0 * speed
    x = 0.005 * np.sin(phase)
    rng = np.random.default_rng(seed)
    noisy = [x + rng.normal(0, 2e-6, t.size)]
    noisy += [v + rng.normal(0, 1e-4, t.size), p + rng.normal(0, 0.5, t.size)]
    return t, x, noisy


@pytest.mark.parametrize("rate", [1000.0, 2500.0])
def test_a_noisy_chirp_logged_at_1_to_2_5_khz_is_read_with_only_its_true_spikes_left_out(
    rate, tmp_path
):
    """A friction reversal's jump or kink, a sample or two wide at these rates, is the
    signal (the simulation read at the same times has it): only isolated spikes go."""
    t, x, (xm, vx, px) = _chirp_states(rate)
    # glitches where the slide moves fastest, far from a reversal's jump (a sample at a
    # jump could be either)
    spikes = [int(np.argmin(np.abs(x) + 1e3 * ((t < a) | (t > a + 0.1)))) for a in (0.1, 0.5, 0.9)]
    px[spikes] += [40.0, -30.0, 25.0]
    y = np.random.default_rng(1).normal(0, 2e-6, t.size)
    path = _write(tmp_path / "c.csv", "t,xc,yc,x,y,vx,px", [t, x, 0 * t, xm, y, vx, px])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", Notice)
        m = load_measurement(path)
    notes = [str(w.message).split(": ", 1)[1] for w in caught]
    assert [n.split(":")[0] for n in notes if "outlier" in n] == ["px"], notes
    assert set(np.flatnonzero(np.isnan(m.signals["px"]))) == set(spikes)
    assert all(np.isfinite(m.signals[name]).all() for name in ("x", "y", "vx"))


def test_too_many_spikes_are_refused_naming_them_as_glitches(tmp_path):
    rng = np.random.default_rng(4)
    x = X + rng.normal(0, 2e-6, T.size)
    x[10::40] += 0.004  # 10 single-sample glitches in 400 samples
    path = _write(tmp_path / "g.csv", "t,xc,yc,x,y", [T, X, Y, x, Y])
    with pytest.raises(InputError) as refused:
        load_measurement(path)
    message = str(refused.value)
    assert "line 12: column 'x': 10 of 400 samples are outliers" in message
    assert "isolated spikes" in message and "glitches" in message
    assert "units" not in message


def _sparse(path, size: int):
    with open(path, "wb") as f:
        f.truncate(size)  # no disk used: the size is what is refused
    return path


def test_a_measurement_or_circle_file_over_the_size_limit_is_refused_before_reading(cli, tmp_path):
    from hydroservo.io.data_files import MAX_DATA_FILE_BYTES

    big = _sparse(tmp_path / "big.csv", 220 * 1024 * 1024)
    out = tmp_path / "out"
    result = cli("identify", "--data", big, "--design", "A", "--out", out)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"big.csv: 220 MB is more than the {MAX_DATA_FILE_BYTES // 2**20} MB" in result.stderr
    assert not out.exists()
    result = cli("circle", "--data", big, "--radius", "1", "--feed", "40")
    assert result.returncode == 2 and "big.csv: 220 MB is more than the 64 MB" in result.stderr


def test_a_measurement_is_parsed_row_by_row_not_held_as_text_cells(tmp_path):
    """Memory: the old reader held every cell as a string (13 times the file here)."""
    import tracemalloc

    n = 10_000
    t = np.arange(n) * 1e-4
    x = 0.01 * np.sin(2 * np.pi * 3 * t) + np.random.default_rng(0).normal(0, 2e-6, n)
    path = _write(tmp_path / "m.csv", "t,xc,yc,x,y", [t, x, 0.02 * t, x, 0.02 * t])
    size = path.stat().st_size
    tracemalloc.start()
    m = load_measurement(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert m.t.size == n
    assert peak < 8 * size, (peak, size)
