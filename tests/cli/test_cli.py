"""The hydroservo command: one real process end to end, the rest in-process (``run_cli``)."""

import csv
import json
import subprocess
import sys

import pytest

import hydroservo as hs
from conftest import run_cli as run


@pytest.mark.slow
def test_evaluate_as_a_process_matches_the_reference(tmp_path, reference):
    # The one real `python -m hydroservo.cli` run of this file; checked against the
    # independent reference implementation (tests/data/reference_results.toml), not the API.
    trace = tmp_path / "trace.csv"
    plot = tmp_path / "plot.png"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "hydroservo.cli",
            "evaluate",
            "--design",
            "A",
            "--json",
            "--trace",
            str(trace),
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    ref = reference["A"]
    assert data["index"] == pytest.approx(ref["index"], rel=5e-4)
    assert data["terms"] == pytest.approx(ref["terms"], rel=2e-3, abs=1e-6)
    assert data["completed"] is True
    assert data["t_f_s"] == pytest.approx(ref["t_f"], abs=2e-4)
    assert [p["error_mils"] for p in data["peaks"]] == pytest.approx(
        [e for _, e in ref["peaks"]], abs=0.006
    )
    with open(trace) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "x_in", "y_in", "xc_in", "yc_in", "e_p_in"]
    t = [float(r[0]) for r in rows[1:]]
    # samples every dt (the default) up to the end of the run, which passes t_f
    assert t[0] == 0.0 and t[-1] >= ref["t_f"]
    assert t[1] - t[0] == pytest.approx(hs.DEFAULT_DT)
    # e_p of the trace at the largest peak is the peak itself (within the sample spacing)
    errors_mils = [1e3 * float(r[5]) for r in rows[1:]]
    assert max(errors_mils) == pytest.approx(max(e for _, e in ref["peaks"]), abs=0.02)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10_000


def test_evaluate_with_set_and_summary():
    args = ["evaluate"] + [f"--set={k}={v}" for k, v in hs.load_design("B").as_dict().items()]
    result = run(*args)
    assert result.returncode == 0, result.stderr
    assert "index I" in result.stdout and "0.0714" in result.stdout


def test_design_file_with_set_override(tmp_path):
    result = run(
        "evaluate", "--design", str(hs.io.files.resolve("A", "designs")), "--set", "K1=6", "--json"
    )
    assert json.loads(result.stdout)["design"]["K1"] == 6.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--design", "A", "--set", "K9=1"], "unknown key 'K9'"),
        (["--set", "K1=5"], "missing key 'T1'"),
        (["--design", "A", "--set", "T1=-0.2"], "key 'T1'"),
        (["--design", "A", "--set", "K1=nan"], "NaN"),
        (["--design", "A", "--set", "K1"], "KEY=VALUE"),
        (["--design", "nonexistent.toml"], "nonexistent.toml"),
        (["--design", "A", "--machine", "nonexistent"], "nonexistent"),
        ([], "no design"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message):
    result = run("evaluate", *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_malformed_design_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("K1 = [\n")
    result = run("evaluate", "--design", str(path))
    assert result.returncode == 2 and "bad.toml: malformed TOML" in result.stderr


def test_negative_inertia_machine(tmp_path):
    path = tmp_path / "machine.toml"
    path.write_text(
        hs.io.files.resolve("paper", "machines").read_text().replace("JL = 0.0183", "JL = -0.0183")
    )
    result = run("evaluate", "--design", "A", "--machine", str(path))
    assert result.returncode == 2 and "key 'JL'" in result.stderr


def _report_peak_rows(report: str) -> list[list[str]]:
    """The six rows of the report's Table-1 comparison, split into cells."""
    lines = report.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| # | start t (s)"))
    rows = [line.strip().strip("|").split("|") for line in lines[start + 2 : start + 8]]
    return [[cell.strip().strip("*") for cell in row] for row in rows]


@pytest.mark.slow
def test_report_table_1_holds_independent_numbers(tmp_path, reference):
    """report.md's Table-1 comparison: the start's peaks are design A's of the independent
    reference (mils), the paper's columns are the paper's Table 1 (the peak-table files),
    each reduction is the one of the row's own start and optimum errors."""
    from hydroservo.studies.calibrate import load_peak_table

    result = run("reproduce", "--out", tmp_path, "--max-evals", "20")
    assert result.returncode == 0, result
    rows = _report_peak_rows((tmp_path / "report.md").read_text())
    initial, optimized = load_peak_table("table1-initial"), load_peak_table("table1-optimized")
    assert [int(r[0]) for r in rows] == [1, 2, 3, 4, 5, 6]
    for row, (_, e_ref), paper_i, paper_o, paper_red in zip(
        rows, reference["A"]["peaks"], initial.peaks, optimized.peaks, optimized.reduction_percent
    ):
        e0, e1, red = float(row[2]), float(row[4]), float(row[5])
        assert e0 == pytest.approx(e_ref, abs=0.007)
        assert red == pytest.approx(100 * (1 - abs(e1) / abs(e0)), abs=0.15 + 50e-3 / abs(e0))
        assert [float(v) for v in row[6].split(",")] == pytest.approx(list(paper_i))
        assert [float(v) for v in row[7].split(",")] == pytest.approx(list(paper_o))
        assert float(row[8]) == pytest.approx(paper_red)
