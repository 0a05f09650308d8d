"""Reading real files: column maps, the time forms (s, ms, ISO timestamps, epoch, none),
window, rows and scale, the summary of what was read, and the shipped Michigan record."""

import warnings
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from hydroservo.errors import InputError, Notice
from hydroservo.io.column_map import column_map, shipped_measurement
from hydroservo.io.time_column import Selection
from hydroservo.studies.identify.measurement import Reading, load_measurement
from hydroservo.studies.identify.reading import summary_lines

N = 200
T = np.arange(N) * 0.01
XC = 10.0 * np.sin(2 * np.pi * 0.5 * T)  # mm
YC = 5.0 * T
X = np.round(XC - 0.05 * np.cos(2 * np.pi * 0.5 * T), 3)
Y = np.round(YC - 0.02, 3)
MAP = "xc=Cmd X:mm,x=Act X:mm,yc=Cmd Y:mm,y=Act Y:mm"


def _write(path, time_header, times, sep=",", extra=True):
    head = [time_header] if time_header else []
    head += ["Cmd X", "Act X", "Cmd Y", "Act Y"] + (["Stage"] if extra else [])
    rows = []
    for k in range(N):
        cells = [str(times[k])] if time_header else []
        cells += [f"{XC[k]:.6f}", f"{X[k]:.3f}", f"{YC[k]:.6f}", f"{Y[k]:.3f}"]
        rows.append(sep.join(cells + (["cutting"] if extra else [])))
    path.write_text(sep.join(head) + "\n" + "\n".join(rows) + "\n")
    return path


def _read(path, spec, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return load_measurement(path, reading=Reading(columns=column_map(spec), **kw))


def test_every_time_form_reads_the_same_record(tmp_path):
    start = datetime(2024, 5, 1, 10, 0, tzinfo=UTC)
    iso = [(start + timedelta(seconds=float(t))).isoformat() for t in T]
    epoch_ms = [f"{1714557600000 + 10 * k}" for k in range(N)]
    forms = {
        "s": (_write(tmp_path / "s.csv", "Time", [f"{t:.2f}" for t in T]), "t=Time:s"),
        "ms": (_write(tmp_path / "ms.csv", "Time", [f"{1e3 * t:.0f}" for t in T]), "t=Time:ms"),
        "iso": (_write(tmp_path / "iso.csv", "Stamp", iso), "t=Stamp"),
        "epoch": (_write(tmp_path / "e.csv", "Epoch", epoch_ms), "t=Epoch:ms"),
        "none": (_write(tmp_path / "n.csv", None, None), None),
    }
    read = {}
    for name, (path, time) in forms.items():
        spec = MAP if time is None else f"{time},{MAP}"
        read[name] = _read(path, spec, sample_period=0.01 if time is None else None)
    for name, m in read.items():
        np.testing.assert_allclose(m.t, T, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(m.signals["x"], X / 25.4, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(m.yc, YC / 25.4, atol=1e-12, err_msg=name)
    assert read["epoch"].t0_s == pytest.approx(1714557600.0)
    assert (
        "ISO 8601 timestamps in column 'Stamp' (the first 2024-05-01T10:00"
        in (read["iso"].read["time"])
    )
    assert "epoch time stamps in ms" in read["epoch"].read["time"]
    assert read["none"].read["time"] == "no time column: rows every 0.01 s"


def test_a_whitespace_table_is_read_like_a_csv(tmp_path):
    a = _read(_write(tmp_path / "a.csv", "t", [f"{t:.2f}" for t in T]), f"t=t,{MAP}")
    spaced = tmp_path / "b.txt"
    spaced.write_text(
        "t  XC  X  YC  Y\n"
        + "\n".join(
            f"{T[k]:.2f}  {XC[k]:.6f}  {X[k]:.3f}  {YC[k]:.6f}  {Y[k]:.3f}" for k in range(N)
        )
    )
    b = _read(spaced, "t=t,xc=XC:mm,x=X:mm,yc=YC:mm,y=Y:mm")
    np.testing.assert_array_equal(a.signals["x"], b.signals["x"])
    assert b.read["delimiter"] == "whitespace"


def test_window_rows_and_scale(tmp_path):
    path = _write(tmp_path / "s.csv", "Time", [f"{t:.2f}" for t in T])
    spec = f"t=Time,{MAP}"
    windowed = _read(path, spec, selection=Selection(window=(0.5, 1.0)))
    assert windowed.t.size == 51 and windowed.t0_s == pytest.approx(0.5)
    assert windowed.lines[0] == 52  # the header is line 1, t = 0.5 s is data row 50
    rows = _read(path, spec, selection=Selection(rows=(10, 110), window=(0.5, 5.0)))
    assert rows.t.size == 60 and rows.t0_s == pytest.approx(0.5)
    scaled = _read(path, spec, scales={"x": 2.0})
    np.testing.assert_allclose(scaled.signals["x"], 2 * X / 25.4, atol=1e-12)
    info = scaled.summary()
    assert info["columns"]["x"] == {"column": "Act X", "unit": "mm", "scale": 2.0}
    assert info["resolution"]["x"]["step"] == pytest.approx(0.002)  # 1 um grid, x2, in mm
    # the tool's own header needs no map: window and scale apply there too
    own = tmp_path / "own.csv"
    own.write_text(
        "t_s,xc_mm,yc_mm,x_mm,y_mm\n"
        + "\n".join(f"{T[k]:.2f},{XC[k]:.6f},{YC[k]:.6f},{X[k]:.3f},{Y[k]:.3f}" for k in range(N))
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        m = load_measurement(own, reading=Reading(scales={"y": 3.0}, selection=Selection((0, 50))))
    assert m.t.size == 50
    np.testing.assert_allclose(m.signals["y"], 3 * Y[:50] / 25.4, atol=1e-12)
    with pytest.raises(InputError, match=r"--scale vx: .* has no signal 'vx'"):
        load_measurement(own, reading=Reading(scales={"vx": 3.0}))


def test_the_summary_gives_rows_rate_spread_span_resolution_and_gaps(tmp_path):
    t = T.copy()
    t[1::2] += 0.002  # uneven: 8 and 12 ms
    t[150:] += 1.0  # a gap of 1 s
    path = _write(tmp_path / "u.csv", "Time", [f"{v:.3f}" for v in t])
    info = _read(path, f"t=Time,{MAP}").summary()
    assert (info["rows"], info["file_rows"]) == (N, N)
    assert not info["even"] and info["spacing_s"]["min"] == pytest.approx(0.008)
    assert info["spacing_s"]["max"] == pytest.approx(0.012)
    assert info["span_s"] == pytest.approx(t[-1])
    assert info["gaps"]["count"] == 1 and info["gaps"]["longest_s"] == pytest.approx(1.008)
    assert info["resolution"]["x"]["step"] == pytest.approx(0.001)
    assert info["resolution"]["x"]["unit"] == "mm"
    text = "\n".join(summary_lines(info))
    assert "read u.csv: 200 of 200 rows" in text
    assert "; rate uneven, 83.33 Hz median (spacing 0.008 to 0.012 s)" in text
    assert "gaps: 1, 1.008 s in all, the longest 1.008 s before line 152" in text
    assert "x 0.001 mm" in text and "columns: xc=Cmd X (mm), x=Act X (mm)" in text


def test_a_bad_cell_or_mapping_is_refused_with_the_file_and_line(tmp_path):
    path = _write(tmp_path / "s.csv", "Time", [f"{t:.2f}" for t in T])
    for spec, kw, message in (
        (f"t=Time,{MAP}", {"sample_period": 0.1}, "maps a time column t and gives a sample"),
        (MAP, {}, "maps no t"),
        (f"t=Time,{MAP},vx=Stage", {}, "line 2: column 'Stage' (vx): 'cutting' is not a number"),
        (f"t=Time,{MAP},q=Stage", {}, "unknown signal 'q'"),
        (f"t=Time:h,{MAP}", {}, "unit 'h' not known for a time"),
    ):
        with pytest.raises(InputError) as caught:
            _read(path, spec, **kw)
        assert message in str(caught.value), str(caught.value)
    iso = _write(tmp_path / "iso.csv", "Stamp", ["2024-05-01T10:00:00"] * N)
    with pytest.raises(InputError, match="ISO 8601 timestamps, which carry their own unit"):
        _read(iso, f"t=Stamp:s,{MAP}")


def test_the_shipped_michigan_record_is_read_with_its_own_map():
    path = shipped_measurement("michigan_mill_01")
    m = _read(path, "michigan_mill")
    info = m.summary()
    assert (info["rows"], info["file_rows"]) == (1055, 1055)
    assert info["rate_hz"] == pytest.approx(10.0) and info["even"]
    assert info["span_s"] == pytest.approx(105.4) and info["gaps"]["count"] == 0
    # 3 significant figures in mm: x (141 to 198 mm) on 1 mm, y (72 to 158 mm) 0.1 to 1 mm
    assert info["resolution"]["x"]["step"] == pytest.approx(1.0)
    assert info["resolution"]["y"]["significant_figures"] == 3
    assert info["resolution"]["y"]["step"] == pytest.approx(0.1)
    assert m.signals["x"][0] == pytest.approx(198.0 / 25.4) and m.yc[1] == pytest.approx(157 / 25.4)
    layer = _read(path, "michigan_mill", selection=Selection(window=(3.0, 35.0)))
    assert layer.t.size == 321 and layer.t0_s == pytest.approx(3.0)
    assert "read michigan_mill_01.csv: 321 of 1055 rows (window 3:35 s)" in summary_lines(
        layer.summary()
    )


def test_the_guide_shows_what_is_read_of_the_shipped_window():
    from pathlib import Path

    guide = Path(__file__).parents[2] / "docs" / "guides" / "measured-machine.md"
    block = guide.read_text().split("```text\n", 1)[1].split("```", 1)[0]
    layer = _read(
        shipped_measurement("michigan_mill_01"),
        "michigan_mill",
        selection=Selection(window=(3.0, 35.0)),
    )
    assert block.splitlines() == summary_lines(layer.summary())


def test_the_tools_own_header_without_time_reads_with_a_sample_period(tmp_path):
    path = tmp_path / "untimed.csv"
    path.write_text(
        "xc_mm,yc_mm,x_mm,y_mm\n"
        + "\n".join(f"{XC[k]:.6f},{YC[k]:.6f},{X[k]:.3f},{Y[k]:.3f}" for k in range(N))
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        m = load_measurement(path, reading=Reading(sample_period=0.01))
    np.testing.assert_allclose(m.t, T, atol=1e-12)
    assert m.read["time"] == "no time column: rows every 0.01 s"
    with pytest.raises(InputError, match=r"missing column\(s\) t .*give --sample-period"):
        load_measurement(path)
