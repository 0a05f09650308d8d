"""Outputs are all written or none (files.outputs), and an --out folder is held by one run
at a time and marked incomplete until it is written (runfolder.FolderClaim)."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hydroservo.errors import InputError
from hydroservo.io.files import STAGED_MARK, outputs, write_text, written
from hydroservo.io.runfolder import MARKER, FolderClaim, claimed

EXAMPLES = Path(__file__).parents[2] / "examples"
SRC = Path(__file__).parents[2] / "src"


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# ------------------------------------------------------------------ all outputs, or none


def _three_outputs_the_last_failing(folder: Path) -> None:
    with outputs():
        write_text(folder / "kept.txt", "after\n")
        write_text(folder / "new" / "first.txt", "first\n")
        assert _entries(folder) != ["kept.txt"]  # staged beside their places, hidden
        with written(folder / "second.txt") as path:
            path.write_text("half")
            raise RuntimeError("the second output fails")


def test_outputs_are_put_in_place_together_or_not_at_all(tmp_path):
    kept = write_text(tmp_path / "kept.txt", "before\n")
    with pytest.raises(RuntimeError):
        _three_outputs_the_last_failing(tmp_path)
    assert _entries(tmp_path) == ["kept.txt"]  # no new file, no folder, no temporary
    assert kept.read_text() == "before\n"

    with outputs():
        write_text(tmp_path / "kept.txt", "after\n")
        write_text(tmp_path / "new" / "first.txt", "first\n")
        assert kept.read_text() == "before\n"  # not yet in place
    assert kept.read_text() == "after\n"
    assert (tmp_path / "new" / "first.txt").read_text() == "first\n"
    umask = os.umask(0)
    os.umask(umask)
    assert kept.stat().st_mode & 0o777 == 0o666 & ~umask  # the usual mode, not 0600
    assert not [p for p in tmp_path.rglob("*") if STAGED_MARK in p.name]


def test_an_output_that_cannot_be_staged_is_refused_naming_it(tmp_path):
    target = tmp_path / "file.txt" / "below-a-file.txt"
    (tmp_path / "file.txt").write_text("")
    with pytest.raises(InputError, match=r"below-a-file\.txt: cannot write"):
        write_text(target, "x")


@pytest.fixture
def small_disk():
    """Files may grow to ``limit`` bytes in the block (a full disk: writing more fails)."""
    old = resource.getrlimit(resource.RLIMIT_FSIZE)
    handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a signal

    def limit(size: int):
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, old[1]))

    yield limit
    resource.setrlimit(resource.RLIMIT_FSIZE, old)
    signal.signal(signal.SIGXFSZ, handler)


@pytest.mark.slow
def test_plan_whose_plot_fails_leaves_no_table(cli, tmp_path, small_disk):
    program = tmp_path / "move.ngc"
    program.write_text("G20 G90\nG1 X0.05 F24\nM30\n")
    machine = EXAMPLES / "machine-limits.toml"
    out, plot = tmp_path / "move.csv", tmp_path / "move.png"
    assert cli("plan", program, "--machine", machine, "--out", out, "--plot", plot).returncode == 0
    table, image = out.stat().st_size, plot.stat().st_size
    assert table < image  # the table fits where the plot does not
    out.unlink()
    plot.unlink()
    small_disk((table + image) // 2)
    result = cli("plan", program, "--machine", machine, "--out", out, "--plot", plot)
    small_disk(resource.RLIM_INFINITY)
    assert result.returncode == 2, result
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "move.png: cannot write" in lines[0]
    assert _entries(tmp_path) == ["move.ngc"]  # the table that was written is not in place


# ------------------------------------------------------------------ one run per folder


def test_a_folder_another_run_holds_is_refused_and_left_as_it_is(cli, tmp_path):
    out = tmp_path / "out"
    holder = FolderClaim(out, "circle")
    holder.acquire()
    try:
        result = cli("circle", "-d", "A", "--radius", "1", "--feed", "40", "--out", out)
    finally:
        holder.complete()
    assert result.returncode == 2, result
    assert f"another run (circle, pid {os.getpid()}" in result.stderr
    assert len(result.stderr.splitlines()) == 1
    assert _entries(tmp_path) == ["out"] and _entries(out) == []  # the holder's, untouched


@pytest.mark.slow
def test_a_run_that_did_not_finish_is_said_and_its_folder_replaced(cli, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    dead = {"command": "circle", "pid": 999999999, "started": "2026-01-01T00:00:00"}
    (out / MARKER).write_text(json.dumps(dead))  # what a killed run leaves: nobody holds it
    (out / "circle.json").write_text("{half")
    (out / f".circle.png.x1y2z3{STAGED_MARK}.png").write_text("staged when it was killed")
    result = cli("circle", "-d", "A", "--radius", "1", "--feed", "40", "--out", out)
    assert result.returncode == 0, result
    assert "notice: " in result.stderr and "pid 999999999" in result.stderr
    assert "did not finish" in result.stderr
    assert _entries(out) == ["circle.json", "circle.png"]  # complete: the marker is gone
    assert json.loads((out / "circle.json").read_text())["completed"]


def _failing_run(folder: Path) -> None:
    with claimed(folder, "identify"):
        write_text(folder / "identify.json", "{}")
        assert (folder / MARKER).is_file()
        raise InputError("bad input found during the run")


def test_a_failed_run_leaves_no_folder_and_an_unfinished_one_stays_marked(tmp_path):
    fresh = tmp_path / "fresh"
    with pytest.raises(InputError, match="during the run"):
        _failing_run(fresh)
    assert _entries(tmp_path) == []

    stale = tmp_path / "stale"
    stale.mkdir()
    (stale / MARKER).write_text(json.dumps({"command": "identify", "pid": 999999999}))
    with pytest.warns(UserWarning, match="did not finish"), pytest.raises(InputError):
        _failing_run(stale)
    assert _entries(stale) == [MARKER]  # still what the killed run left: incomplete


def _run_folder_args(out: Path) -> list[str]:
    return [
        "montecarlo",
        "--design",
        "B",
        "--uncertainty",
        str(EXAMPLES / "uncertainty-10pct.toml"),
        "--samples",
        "30",
        "--workers",
        "1",
        "--out",
        str(out),
    ]


@pytest.mark.slow
def test_a_second_run_is_refused_while_the_first_runs_and_a_killed_one_is_resumed(cli, tmp_path):
    out = tmp_path / "run"
    args = _run_folder_args(out)
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    first = subprocess.Popen(
        [sys.executable, "-m", "hydroservo.cli", *args, "--json"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        samples = out / "samples.jsonl"
        deadline = time.monotonic() + 300
        while not (samples.is_file() and samples.read_text().count("\n") >= 1):
            assert first.poll() is None, "the first run ended before it could be watched"
            assert time.monotonic() < deadline
            time.sleep(0.05)
        os.kill(first.pid, signal.SIGSTOP)  # mid-run, however fast it goes: it holds the folder
        second = cli(*args)  # a second run into the folder while the first writes it
        assert second.returncode == 2, second
        assert f"another run (montecarlo, pid {first.pid}" in second.stderr
    finally:
        first.kill()
        first.wait()
    assert (out / MARKER).is_file() and not (out / "summary.json").exists()
    again = cli(*args)  # a fresh run into the killed run's folder
    assert again.returncode == 2 and f"did not finish: {MARKER}" in again.stderr, again
    resumed = cli(*args, "--resume")
    assert resumed.returncode == 0, resumed
    assert f"pid {first.pid}" in resumed.stderr and "resuming it" in resumed.stderr
    assert MARKER not in _entries(out) and (out / "summary.json").is_file()
    assert sum(1 for line in samples.read_text().splitlines() if line.strip()) == 30
