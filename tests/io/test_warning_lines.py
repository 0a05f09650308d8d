"""No library warning reaches the user raw: notices and hydroservo's warnings as one line
each, other libraries' numerical warnings not shown (hydroservo.io.warning_lines)."""

import io
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from hydroservo.io.warning_lines import ENVIRONMENT, routed

EXAMPLES = Path(__file__).parents[2] / "examples"
SRC = Path(__file__).parents[2] / "src"
RAW = re.compile(r"^\S+:\d+: \w*Warning: ")  # how Python prints a warning: file:line: Category


def _third_party_warnings() -> None:
    """What numpy, scipy and numba warn about inside a valid computation."""
    from numba.core.errors import NumbaPerformanceWarning
    from scipy import stats

    np.array([1e308]) * 10.0  # overflow
    np.mean(np.array([]))  # mean of an empty slice
    stats.pearsonr(np.ones(5), np.arange(5.0))  # a constant input
    warnings.warn("parallel=True without a parallel loop", NumbaPerformanceWarning, stacklevel=1)


def test_other_libraries_warnings_are_not_shown(monkeypatch):
    monkeypatch.delenv(ENVIRONMENT, raising=False)
    stream = io.StringIO()
    with routed(stream):
        _third_party_warnings()
    assert stream.getvalue() == ""


def test_they_are_shown_as_one_line_each_or_made_errors_when_asked(monkeypatch):
    monkeypatch.setenv(ENVIRONMENT, "show")
    stream = io.StringIO()
    with routed(stream):
        _third_party_warnings()
        once = stream.getvalue()
        _third_party_warnings()  # each distinct one once
    assert stream.getvalue() == once
    lines = once.splitlines()
    assert len(lines) >= 4 and all(line.startswith("warning: ") for line in lines), lines
    assert not any("\x1b" in line for line in lines)  # numba's terminal colours stripped
    assert any("RuntimeWarning" in line and "overflow" in line for line in lines)
    assert not any(RAW.match(line) for line in lines)
    monkeypatch.setenv(ENVIRONMENT, "error")
    with routed(io.StringIO()), pytest.raises(RuntimeWarning, match="overflow"):
        np.array([1e308]) * 10.0


def test_a_notice_is_one_line_once(monkeypatch):
    from hydroservo.motion.loaders import load_contour
    from hydroservo.motion.planner import MotionLimits, plan

    monkeypatch.delenv(ENVIRONMENT, raising=False)
    contour = load_contour(EXAMPLES / "paper.nc")
    limits = MotionLimits(velocity=0.2, acceleration=20.0, jerk=500.0)
    stream = io.StringIO()
    with routed(stream):
        plan(contour, limits)  # the feed clamped to the velocity limit: a notice
        plan(contour, limits)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("notice: planner: feed clamped"), lines


@pytest.mark.slow
def test_a_command_whose_library_warns_prints_no_raw_warning(tmp_path):
    """identify on a measurement whose positions never change: numpy overflows inside the
    fit (what the fit makes of such data, an answer or an error, is the identify module's:
    only the warnings are looked at here). A real process: pytest records the warnings of
    the tests' own."""
    rows = [f"{k * 0.001:.3f},{k * 4e-4:.6f},{k * 1e-4:.6f},0,0" for k in range(200)]
    data = tmp_path / "still.csv"
    data.write_text("\n".join(["t,xc,yc,x,y", *rows]) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in (ENVIRONMENT, "PYTHONWARNINGS")}
    env["PYTHONPATH"] = str(SRC)
    command = ["identify", "--data", str(data), "--design", "A", "--fit", "TF"]
    result = subprocess.run(
        [sys.executable, "-m", "hydroservo.cli", *command],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    raw = [line for line in result.stderr.splitlines() if RAW.match(line)]
    assert raw == [], raw


@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "--design", "A"],
        ["margins", "--design", "A"],
        pytest.param(["response", "--design", "A", "--kind", "frequency"], marks=pytest.mark.slow),
        pytest.param(["circle", "--design", "A"], marks=pytest.mark.slow),
        pytest.param(
            ["plan", EXAMPLES / "paper.nc", "--machine", EXAMPLES / "machine-limits.toml"],
            marks=pytest.mark.slow,
        ),
    ],
    ids=lambda a: a[0],
)
def test_commands_run_with_other_libraries_warnings_made_errors(cli, tmp_path, monkeypatch, args):
    monkeypatch.setenv(ENVIRONMENT, "error")
    if args[0] == "plan":
        args = [*args, "--out", tmp_path / "table.csv"]
    result = cli(*args)
    assert result.returncode == 0, result
