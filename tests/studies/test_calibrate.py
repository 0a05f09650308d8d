"""Calibration to the paper's Table 1: a paper-like start is found by fitting."""

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.studies.calibrate import (
    CalibrationResult,
    PeakFit,
    calibrate,
    load_peak_table,
    peak_fit,
    peak_mismatch,
)

TABLE = load_peak_table("table1-initial")
A = hs.load_design("A").as_array()
SHIPPED_TABLE = tomllib.loads(
    (Path(hs.__file__).parent / "data" / "peaks" / "table1-initial.toml").read_text()
)


def test_design_a_against_table_1():
    fit = peak_fit(hs.evaluate("A"), TABLE)
    assert fit.rms_mils == pytest.approx(0.24, abs=0.01)
    assert fit.max_time_miss == pytest.approx(0.009, abs=0.001)


@pytest.mark.slow
@pytest.mark.parametrize("signs", [(1, -1, 1, -1, 1), (-1, 1, -1, 1, -1), (1, 1, -1, -1, 1)])
def test_calibrate_from_a_factor_2_away(signs):
    start = dict(zip(hs.DESIGN_KEYS, A * 2.0 ** np.array(signs)))
    # 1,500 evaluations instead of the default 3,600: measured RMS 0.237-0.247 mil for these
    # starts (0.28 at 1,100), each within the 0.3 mil the calibration promises
    result = calibrate(TABLE, start, max_evals=1200, polish_evals=300)
    assert result.fit.rms_mils <= 0.3
    assert result.fit.max_time_miss <= 0.01
    assert result.nfev <= 1200 + 300


@pytest.mark.slow
def test_calibrate_cli_json_against_the_shipped_table(cli, tmp_path):
    result = cli("calibrate", "--max-evals", "200", "--json", "--out", tmp_path)
    assert result.returncode == 0, result
    data = json.loads(result.stdout)
    # the target is the shipped file's table, read here without the library
    assert [[p["t_s"], p["error_mils"]] for p in data["target"]] == SHIPPED_TABLE["peaks"]
    # the RMS is that of the printed peak differences, computed here by hand
    diffs = [p["error_mils"] - q["error_mils"] for p, q in zip(data["peaks"], data["target"])]
    assert data["fit"]["rms_mils"] == pytest.approx(math.sqrt(np.mean(np.square(diffs))))
    assert data["fit"]["rms_mils"] <= 0.25 and len(data["peaks"]) == 6
    assert data["nfev"] <= 200 + 600 and data["method"] == "cma-es" and data["seed"] == 0
    # a better fit than design A's (its RMS 0.24 mil, but a 9 ms peak-time miss)
    mismatch = peak_mismatch(TABLE)
    assert mismatch(hs.evaluate(hs.Design(**data["design"]))) < 0.9 * mismatch(hs.evaluate("A"))
    assert hs.load_design(tmp_path / "calibrated.toml").as_dict() == pytest.approx(data["design"])
    assert (
        CalibrationResult.from_dict(json.loads((tmp_path / "result.json").read_text())).to_dict()
        == data
    )


def test_calibration_result_round_trips():
    result = CalibrationResult(
        hs.load_design("A"),
        PeakFit(0.2, 0.004, (0.1, -0.2), (0.0, 0.004)),
        ((0.13, 1.4), (0.17, -1.2)),
        ((0.13, 1.3), (0.169, -1.0)),
        "table1-initial",
        1.37,
        812,
        "cma-es",
        0,
        "done",
    )
    back = CalibrationResult.from_dict(json.loads(json.dumps(result.to_dict(), allow_nan=False)))
    assert back == result
    assert "\n" not in repr(result) and "rms_mils=0.2" in repr(result)
    assert len(result.plot().artists) == 2


def test_calibrate_progress_has_a_polish_stage():
    events = []
    result = calibrate(TABLE, "A", max_evals=20, polish_evals=30, progress=events.append)
    stages = [e.stage for e in events]
    assert stages[0] == "calibrate" and stages[-1] == "polish"
    assert {e.total for e in events if e.stage == "calibrate"} == {20}
    assert {e.total for e in events if e.stage == "polish"} == {30}
    assert result.nfev == len(events) <= 50


def test_bad_peak_table(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("peaks = [[0.1, 1.0], [0.2]]\n")
    with pytest.raises(hs.InputError, match=r"t\.toml: key 'peaks'"):
        load_peak_table(path)
