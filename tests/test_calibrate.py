"""Calibration to the paper's Table 1: a paper-like start is found by fitting."""

import json
import subprocess
import sys

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.calibrate import calibrate, load_peak_table, peak_fit

TABLE = load_peak_table("table1-initial")
A = hs.load_design("A").as_array()


def test_design_a_against_table_1():
    fit = peak_fit(hs.evaluate("A"), TABLE)
    assert fit.rms_mils == pytest.approx(0.24, abs=0.01)
    assert fit.max_time_miss == pytest.approx(0.009, abs=0.001)


@pytest.mark.parametrize("signs", [(1, -1, 1, -1, 1), (-1, 1, -1, 1, -1), (1, 1, -1, -1, 1)])
def test_calibrate_from_a_factor_2_away(signs):
    start = dict(zip(hs.DESIGN_KEYS, A * 2.0 ** np.array(signs)))
    design, fit, _ = calibrate(TABLE, start)
    assert fit.rms_mils <= 0.3
    assert fit.max_time_miss <= 0.01


def test_calibrate_cli_json(tmp_path):
    result = subprocess.run([sys.executable, "-m", "hydroservo.cli", "calibrate", "--max-evals",
                             "200", "--json", "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["fit"]["rms_mils"] <= 0.25 and len(data["peaks"]) == 6
    assert hs.load_design(tmp_path / "calibrated.toml").as_dict() == pytest.approx(data["design"])


def test_bad_peak_table(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("peaks = [[0.1, 1.0], [0.2]]\n")
    with pytest.raises(hs.InputError, match="t.toml: key 'peaks'"):
        load_peak_table(path)
