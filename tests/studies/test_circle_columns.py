"""circle --data with --columns: a ballbar or encoder log of another layout reads as the
tool's own CSV does."""

import csv
from pathlib import Path

import pytest

from hydroservo.errors import InputError
from hydroservo.io.column_map import column_map
from hydroservo.studies.circle import measured_circular_test

EXAMPLES = Path(__file__).parents[2] / "examples"


def _relabelled(tmp_path, name):
    """examples/NAME as a whitespace table: angle in a column 'Winkel', the deviation in
    mm (not um) in 'Abw', a text column."""
    rows = list(csv.DictReader((EXAMPLES / name).open()))
    path = tmp_path / f"{name}.txt"
    lines = ["Winkel  Abw  Kommentar"]
    lines += [f"{r['angle_deg']}  {float(r['dr_um']) * 1e-3:.6g}  ok" for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_mapped_ballbar_log_gives_the_same_test(tmp_path):
    names = ("ballbar-ccw.csv", "ballbar-cw.csv")
    own = measured_circular_test([EXAMPLES / n for n in names], 1.0, 40.0)
    mapping = column_map("angle_deg=Winkel,dr=Abw:mm")
    mapped = measured_circular_test(
        [_relabelled(tmp_path, n) for n in names], 1.0, 40.0, columns=mapping
    )
    assert mapped.figures["G_b"] == pytest.approx(own.figures["G_b"], rel=1e-6)
    assert mapped.figures["mean_radius_change"]["in"] == pytest.approx(
        own.figures["mean_radius_change"]["in"], rel=1e-6
    )
    assert [r.direction for r in mapped.runs] == ["ccw", "cw"]


def test_a_circle_map_refuses_signals_and_units_it_does_not_know(tmp_path):
    path = _relabelled(tmp_path, "ballbar-ccw.csv")
    for spec, message in (
        ("angle_deg=Winkel,xc=Abw", "unknown signal 'xc' (known: t, x, y, angle_deg, dr)"),
        ("angle_deg=Winkel,dr=Abw:furlong", "unit 'furlong' not one of in, mm, um"),
        ("angle_deg=Winkel,dr=Kommentar", "line 2: column 'Kommentar' (dr): 'ok' is not a"),
        ("angle_deg=Winkel,dr=Nope", "no column 'Nope'; the file's columns are 'Winkel'"),
    ):
        with pytest.raises(InputError) as caught:
            measured_circular_test([path], 1.0, 40.0, columns=column_map(spec))
        assert message in str(caught.value), str(caught.value)
