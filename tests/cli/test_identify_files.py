"""identify on a real record split into two logger files of other layouts (whitespace and
semicolon tables, epoch time stamps in ms, text columns), read with one column map: what
was read comes first, each file is its own experiment, the fit is the shipped window's."""

import csv
import json
import math
import re

import pytest

from hydroservo.io.column_map import shipped_measurement
from hydroservo.studies.identify.lag import Z_95

pytestmark = pytest.mark.slow

EPOCH_MS = 1_714_557_600_000
MAP = "t=Stamp:ms,xc=X cmd,x=X act,yc=Y cmd,y=Y act"


def _split(tmp_path):
    """Layer 1 of the shipped record (rows 31 to 350) as two files: rows 31 to 200 a
    whitespace table, rows 201 to 350 a semicolon CSV, with epoch stamps and the stage."""
    rows = list(csv.DictReader(shipped_measurement("michigan_mill_01").open(newline="")))
    names = ("X1_CommandPosition", "X1_ActualPosition", "Y1_CommandPosition", "Y1_ActualPosition")
    header = ["Stamp", "Xcmd", "Xact", "Ycmd", "Yact", "Stage"]
    out = []
    for name, sep, part in (("a.txt", "  ", range(31, 201)), ("b.csv", ";", range(201, 351))):
        lines = ["# logger export", sep.join(header)]
        for k in part:
            stage = rows[k]["Machining_Process"].replace(" ", "_")
            cells = [str(EPOCH_MS + 100 * k), *(rows[k][n] for n in names), stage]
            lines.append(sep.join(cells))
        (tmp_path / name).write_text("\n".join(lines) + "\n")
        out.append(tmp_path / name)
    return out


def test_two_logger_files_with_one_map(cli, tmp_path):
    a, b = _split(tmp_path)
    spec = MAP.replace("X cmd", "Xcmd").replace("X act", "Xact")
    spec = spec.replace("Y cmd", "Ycmd").replace("Y act", "Yact")
    out = tmp_path / "out"
    r = cli(
        "identify", "--data", a, "--data", b, "--columns", spec, "--units", "mm",
        "--machine", "ballscrew", "--fit", "Kv", "--global-evaluations", "0", "--out", out,
    )  # fmt: skip
    assert r.returncode == 0, r
    first = r.stdout.splitlines()[:2]
    assert first[0] == "read a.txt: 170 of 170 rows", first
    assert "read b.csv: 150 of 150 rows" in r.stdout
    assert "epoch time stamps in ms (the first 2024-05-01T10:00:03.100" in r.stdout
    data = json.loads((out / "identify.json").read_text())
    reads = [e["read"] for e in data["experiments"]]
    assert [x["rows"] for x in reads] == [170, 150]
    assert all(x["rate_hz"] == pytest.approx(10.0) and x["gaps"]["count"] == 0 for x in reads)
    assert reads[1]["t0_s"] == pytest.approx((EPOCH_MS + 20_100) / 1e3)
    assert reads[0]["resolution"]["x"]["step"] == pytest.approx(1.0)
    # the layer split in two is the guide's window 3:35 (Kv 132.9 [116, 152] 1/s)
    kv = data["parameters"]["Kv"]
    assert kv["value"] == pytest.approx(132.9, rel=0.01), kv
    assert (out / "report.md").read_text().startswith("# Identification report\n\n    read a.txt")


def test_the_shipped_record_read_with_columns_gives_the_datas_lag_and_its_floor(cli, tmp_path):
    """The guide's command on the shipped Michigan record, its map named by --columns: the
    identified machine's following lag agrees with the lag the data show directly (their
    difference within 1.96 standard deviations of it, each from its own uncertainty), and
    each position's residual is reported against its noise floor and its rounding's
    q/sqrt(12) (X lies on a 1 mm grid all through the layer)."""
    out = tmp_path / "mill"
    r = cli(
        "identify", "--data", "michigan_mill_01", "--columns", "michigan_mill",
        "--window", "3:35", "--machine", "ballscrew", "--fit", "Kv",
        "--global-evaluations", "0", "--units", "mm", "--out", out,
    )  # fmt: skip
    assert r.returncode == 0, r
    data = json.loads((out / "identify.json").read_text())
    info = data["experiments"][0]
    kv = data["parameters"]["Kv"]["value"]
    for axis in ("x", "y"):
        lag = info["following_lag"][axis]
        found, model = lag["data"], lag["model"]
        assert found["samples"] >= 50 and found["sd_s"] > 0, found
        spread = math.hypot(found["sd_s"], model["sd_s"])
        assert abs(model["lag_s"] - found["lag_s"]) <= Z_95 * spread, lag
        assert lag["agrees"]
        # the cascade's steady following lag is its position loop's 1/Kv, nearly
        assert model["lag_s"] == pytest.approx(1.0 / kv, rel=0.1), (model, kv)
        assert re.search(
            rf"{axis} lag [\d.]+ \+- [\d.]+ ms \(95 %\) from the data, [\d.]+ \+- "
            rf"[\d.]+ ms identified: they agree",
            r.stdout,
        ), r.stdout
        floor, rounding = info["noise_floor"][axis], info["rounding_floor"][axis]
        rms = info["residual_rms"][axis]
        assert floor >= rounding > 0
        assert info["residual_over_noise_floor"][axis] == pytest.approx(rms / floor)
        assert f"{axis} residual RMS {25.4 * rms:.3g} mm, {rms / floor:.3g}x its noise floor" in (
            r.stdout
        )
    assert info["rounding_floor"]["x"] == pytest.approx(1.0 / 25.4 / math.sqrt(12), rel=1e-6)
    report = (out / "report.md").read_text()
    assert "| axis | lag from the data | identified machine's lag | agree |" in report
    assert "rounding q/sqrt(12)" in report
