"""Column maps (--columns inline, TOML, shipped), --scale, and the rows' times and
selection (--rows, --window, ISO timestamps)."""

import numpy as np
import pytest

from hydroservo.errors import InputError
from hydroservo.io.column_map import (
    column_map,
    own_map,
    parse_scales,
    shipped_maps,
    shipped_measurement,
)
from hydroservo.io.table import read_table
from hydroservo.io.time_column import (
    Selection,
    describe_numbers,
    parse_rows,
    parse_window,
    sample_period,
    timestamps,
)


def test_an_inline_map_keeps_order_units_and_names_with_colons():
    m = column_map("t=Time:ms, xc=X1 cmd:mm,x=Pos: a:b:mm,yc=Y,y=Yp")
    assert list(m.columns) == ["t", "xc", "x", "yc", "y"]
    assert (m.columns["t"].column, m.columns["t"].unit) == ("Time", "ms")
    assert (m.columns["x"].column, m.columns["x"].unit) == ("Pos: a:b", "mm")
    assert m.columns["yc"].unit is None and m.sample_period is None
    assert m.describe().startswith("t=Time:ms, xc=X1 cmd:mm")


def test_a_toml_map_gives_units_period_and_scales(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text(
        'rate = 20\nunits = "mm"\n[columns]\nxc = "XC"\nx = { column = "X", unit = "mm", '
        'scale = 0.001 }\nyc = "YC"\ny = "Y"\n[scale]\ny = 2.0\n'
    )
    m = column_map(str(path))
    assert m.sample_period == pytest.approx(0.05) and m.units == "mm"
    assert m.scale("x") == 0.001 and m.scale("y") == 2.0 and m.scale("xc") == 1.0
    assert m.with_scales({"x": 5.0}).scale("x") == 5.0


def test_the_shipped_map_and_measurement_go_together():
    assert "michigan_mill" in shipped_maps()
    path = shipped_measurement("michigan_mill_01")
    assert path is not None and path.is_file()
    assert own_map(path) == "michigan_mill"
    assert shipped_measurement("../machines/paper") is None
    m = column_map("michigan_mill")
    assert m.sample_period == 0.1 and m.units == "mm"
    assert m.columns["x"].column == "X1_ActualPosition"


@pytest.mark.parametrize(
    "spec, message",
    [
        ("x=A,x=B", "signal 'x' is mapped twice ('A' and 'B')"),
        ("x=A,y=A", "column 'A' is given to both 'x' and 'y'"),
        ("x=A,B", "'B' is not SIGNAL=COLUMN"),
        ("=A", "an entry names no signal"),
        ("x=:mm", "names no column"),
        (",,", "not SIGNAL=COLUMN,..., a .toml file"),
        ("missing.toml", "missing.toml: no such column-map file"),
        ("nothing_shipped", "not SIGNAL=COLUMN,..., a .toml file, or a shipped map"),
        ("x=" + "A" * 5000, "longer than 4000 characters"),
    ],
)
def test_a_bad_inline_map_is_one_line(spec, message):
    with pytest.raises(InputError) as caught:
        column_map(spec)
    assert message in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[columns]\nx = 3\n", "columns.x: expected a column name, got 3"),
        ("xs = 1\n[columns]\nx = 'A'\n", "unknown key 'xs'"),
        ("sample_period = 0.1\nrate = 10\n[columns]\nx = 'A'\n", "sample_period or rate"),
        ("sample_period = -1\n[columns]\nx = 'A'\n", "sample_period: must be a positive"),
        ("units = 'furlong'\n[columns]\nx = 'A'\n", "units: must be"),
        ("[columns]\nx = { column = 'A', scale = 0 }\n", "scale 0 must be non-zero"),
        ("[columns]\nx = { column = 'A', gain = 2 }\n", "columns.x: expected"),
        ("[columns]\nx = 'A'\n[scale]\ny = 2\n", "scale: 'y' is not a mapped signal"),
        ("sample_period = 0.1\n", "needs a [columns] table"),
        ("[columns\n", "not valid TOML"),
    ],
)
def test_a_bad_toml_map_names_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "map.toml"
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        column_map(str(path))
    assert str(path) in str(caught.value) and message in str(caught.value)


def test_scales_are_checked_against_the_map():
    m = column_map("xc=A,x=B,yc=C,y=D")
    assert parse_scales(["x=1e-3"], m) == {"x": 1e-3}
    for items, message in (
        (["vx=2"], "'vx' is not a mapped signal"),
        (["x=2", "x=3"], "scaled twice"),
        (["x"], "expected SIGNAL=FACTOR"),
        (["x=abc"], "is not a number"),
        (["x=inf"], "finite number"),
        (["x=1e12"], "from 1e-09 to 1e+09"),
    ):
        with pytest.raises(InputError, match="--scale") as caught:
            parse_scales(items, m)
        assert message in str(caught.value)


def test_rows_and_window_parse_and_refuse():
    assert parse_rows("10:900") == (10, 900) and parse_rows(None) is None
    assert parse_window("3:35") == (3.0, 35.0)
    for text in ("900:10", "a:b", "5", "-1:3", "0:1000000000000"):
        with pytest.raises(InputError, match="--rows"):
            parse_rows(text)
    for text in ("35:3", "x:3", "3", "-1:2", "0:nan", "0:1e12"):
        with pytest.raises(InputError, match="--window"):
            parse_window(text)


def test_a_selection_keeps_rows_then_the_window():
    t = np.arange(100) * 0.1
    assert Selection().keep(t, "f").size == 100 and not Selection()
    kept = Selection(rows=(10, 90), window=(2.0, 3.0)).keep(t, "f")
    np.testing.assert_array_equal(kept, np.arange(20, 31))
    assert Selection((10, 90), (2.0, 3.0)).describe() == "rows 10:90, window 2:3 s"
    with pytest.raises(InputError, match="f: --rows 0:200 is beyond the file's 100 data rows"):
        Selection(rows=(0, 200)).keep(t, "f")
    with pytest.raises(InputError, match=r"outside the data, which spans 0 \.\. 9\.9 s"):
        Selection(window=(20.0, 30.0)).keep(t, "f")


def test_iso_timestamps_with_offsets_and_z_are_seconds_from_the_first():
    cells = [
        "2024-05-01T10:00:00.000Z",
        "2024-05-01 10:00:00.125+00:00",
        "2024-05-01T12:00:01+02:00",
    ]
    t, t0 = timestamps(cells, "f", [2, 3, 4])
    np.testing.assert_allclose(t, [0.0, 0.125, 1.0], atol=1e-9)
    assert t0 == pytest.approx(1714557600.0)
    with pytest.raises(InputError, match="f: line 3: 'noon' is neither a number nor an ISO"):
        timestamps(["2024-05-01T10:00:00", "noon"], "f", [2, 3])
    assert "epoch time stamps in ms" in describe_numbers(1.7e12, "ms")
    assert describe_numbers(12.5, "s") == "in s"


def test_sample_period_or_rate_bounded():
    assert sample_period(0.1, None) == 0.1 and sample_period(None, 4.0) == 0.25
    assert sample_period(None, None) is None
    for period, rate, message in (
        (0.1, 10.0, "not both"),
        (0.0, None, "--sample-period: must be a positive"),
        (1e12, None, "--sample-period: must be a positive number up to 3600 s"),
        (None, 1e12, "--rate"),
    ):
        with pytest.raises(InputError) as caught:
            sample_period(period, rate)
        assert message in str(caught.value)


@pytest.mark.parametrize("sep", [",", ";", "\t", "   "])
def test_a_table_is_read_whatever_its_separator(tmp_path, sep):
    path = tmp_path / "t.txt"
    path.write_text(f"# a logger's comment\nA{sep}B{sep}C\n1{sep}2{sep}x\n\n4{sep}5{sep}y\n")
    table = read_table(path, ["C", "A"])
    assert table.cells == {"C": ["x", "y"], "A": ["1", "4"]} and table.lines == [3, 5]
    with pytest.raises(InputError, match="no column 'D'; the file's columns are 'A', 'B', 'C'"):
        read_table(path, ["D"])
