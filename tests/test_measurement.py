"""The measurement reader: units, the tool's own traces, NaN, gaps and outliers."""

import warnings

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError, Notice
from hydroservo.evaluate import Trace
from hydroservo.measurement import load_measurement, noise_level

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
