"""Faults, with real processes: a killed command leaves no worker behind; a Dask run
survives the loss of a worker with the same numbers, and the loss of every worker ends in
one line, keeps what finished and resumes.

Every process a test starts is in a session of its own and is killed in ``finally``.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

import hydroservo as hs
from conftest import run_cli
from hydroservo.simulation.batch import BatchRunner

# real scheduler and worker processes, started and killed: the slow step of CI
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SPREAD = ROOT / "examples" / "uncertainty-10pct.toml"
SAMPLES = 2000  # ~1.5 s of work on two workers: long enough to kill them midway
GRACE = 3  # s the client waits for a worker of a cluster that has none
SEED = 7
START = 90  # s allowed for a process to come up (a loaded CI machine)


def _montecarlo_args(samples: int, *extra) -> list[str]:
    return [
        sys.executable,
        "-m",
        "hydroservo.cli",
        "montecarlo",
        "--design",
        "B",
        "--uncertainty",
        str(SPREAD),
        "--samples",
        str(samples),
        "--seed",
        str(SEED),
        *map(str, extra),
    ]


def _spawn(args: list[str], log: Path) -> subprocess.Popen:
    """Start a process in a session of its own, its output to ``log``."""
    env = {**os.environ, "DASK_HYDROSERVO__WORKER_GRACE": str(GRACE)}
    with open(log, "wb") as f:
        return subprocess.Popen(
            args,
            stdout=f,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            cwd=ROOT,
            env=env,
        )


def _kill(proc: subprocess.Popen | None) -> None:
    """SIGKILL a process started by :func:`_spawn` and everything in its session."""
    if proc is None:
        return
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)


def _alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    """Those still running (a zombie waiting for its new parent to reap it is dead)."""
    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def _lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def _wait_for(
    condition,
    timeout: float,
    what: str,
    proc: subprocess.Popen | None = None,
    log: Path | None = None,
):
    """Poll ``condition()`` until it is true; fail naming ``what`` (and ``proc``'s output)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            break
        time.sleep(0.05)
    output = log.read_text(errors="replace")[-2000:] if log is not None and log.exists() else ""
    pytest.fail(f"timed out waiting for {what}\n{output}")


def _stats(path: Path) -> dict:
    return json.loads((path / "summary.json").read_text())


def _sample_index_values(path: Path) -> list[float | None]:
    rows = [json.loads(line) for line in (path / "samples.jsonl").read_text().splitlines()]
    return [r["result"]["index"] for r in sorted(rows, key=lambda r: r["i"])]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An undisturbed run (the local pool) of the same samples and seed: its summary.json."""
    out = tmp_path_factory.mktemp("reference") / "mc"
    result = subprocess.run(
        _montecarlo_args(SAMPLES, "--workers", 2, "--out", out, "--json"),
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stderr
    return out


# --- local worker processes die with their parent ------------------------------------------


def test_sigkill_of_montecarlo_leaves_no_worker(tmp_path):
    out, log = tmp_path / "mc", tmp_path / "mc.log"
    proc = _spawn(_montecarlo_args(20000, "--workers", 2, "--out", out), log)
    children: list[psutil.Process] = []
    try:
        _wait_for(lambda: _lines(out / "samples.jsonl") > 0, START, "the first samples", proc, log)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 2, "expected the two worker processes"
        assert _lines(out / "samples.jsonl") < 20000, "the run ended before the kill"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        killed = time.monotonic()
        while _alive(children) and time.monotonic() - killed < 5:
            time.sleep(0.02)
        alive = _alive(children)
        assert not alive, f"workers alive 5 s after their parent was killed: {alive}"
    finally:
        for child in _alive(children):
            child.kill()
        _kill(proc)


def test_a_killed_local_worker_ends_the_run_in_one_line_and_resume_finishes(tmp_path, reference):
    out, log = tmp_path / "mc", tmp_path / "mc.log"
    args = _montecarlo_args(SAMPLES, "--workers", 2, "--out", out, "--json")
    proc = _spawn(args, log)
    try:
        _wait_for(lambda: _lines(out / "samples.jsonl") > 0, START, "the first samples", proc, log)
        os.kill(psutil.Process(proc.pid).children()[0].pid, signal.SIGKILL)
        code = proc.wait(timeout=60)
    finally:
        _kill(proc)
    text = log.read_text().strip()
    kept = _lines(out / "samples.jsonl")
    assert code == 3, text[-2000:]
    assert text == (
        f"error: a local worker process died (killed by a signal, or out of memory); "
        f"{kept} of {SAMPLES} samples finished and are kept in "
        f"{out / 'samples.jsonl'}; run again with --resume to finish"
    )
    assert 0 < kept < SAMPLES
    again = subprocess.run(
        [*args, "--resume"], check=False, capture_output=True, text=True, timeout=180, cwd=ROOT
    )
    assert again.returncode == 0, again.stderr
    assert _stats(out) == _stats(reference)


_ORPHAN_SCRIPT = """
import sys, threading, time
import hydroservo as hs
from hydroservo.simulation.batch import BatchRunner
from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

sim = hs.Simulation()
machines = sample_machines(sim.machine, load_uncertainty(sys.argv[1]).sample(sim.machine, 20000, 1))
tasks = [(hs.load_design("B"), m) for m in machines]

def work():
    with BatchRunner(sim, workers=2) as run:
        run(tasks, lambda i, s: print(i, flush=True))

worker = threading.Thread(target=work)
worker.start()
worker.join()
"""


def test_workers_started_from_a_thread_die_with_their_parent(tmp_path):
    """Forked from a thread other than the main one, the workers rely on their parent watch
    (the parent-death signal follows the forking thread, so it is not asked for)."""
    log = tmp_path / "orphan.log"
    proc = _spawn([sys.executable, "-c", _ORPHAN_SCRIPT, str(SPREAD)], log)
    children: list[psutil.Process] = []
    try:
        _wait_for(lambda: _lines(log) > 0, START, "the first results", proc, log)
        children = psutil.Process(proc.pid).children(recursive=True)
        assert len(children) >= 2
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        killed = time.monotonic()
        while _alive(children) and time.monotonic() - killed < 5:
            time.sleep(0.02)
        assert not _alive(children)
    finally:
        for child in _alive(children):
            child.kill()
        _kill(proc)


# --- a real Dask cluster on 127.0.0.1 --------------------------------------------------------


class Cluster:
    """A ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, each a process."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.address = ""

    def start(self, workers: int) -> Cluster:
        info = self.folder / "scheduler.json"
        log = self.folder / "scheduler.log"
        self.scheduler = _spawn(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(info),
            ],
            log,
        )

        def address():
            try:
                return json.loads(info.read_text())["address"]
            except (FileNotFoundError, ValueError, KeyError):
                return None

        self.address = _wait_for(address, START, "the Dask scheduler", self.scheduler, log)
        for _ in range(workers):
            self.add_worker()
        self.wait_workers(workers)
        return self

    def add_worker(self) -> subprocess.Popen:
        name = f"worker-{len(self.workers)}"
        log = self.folder / f"{name}.log"
        worker = _spawn(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_worker",
                self.address,
                "--name",
                name,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--memory-limit",
                "0",
                "--death-timeout",
                "60",
            ],
            log,
        )
        self.workers.append(worker)
        return worker

    def wait_workers(self, n: int) -> None:
        from distributed import Client

        with Client(self.address, timeout=30, set_as_default=False) as client:
            _wait_for(lambda: len(client.nthreads()) >= n, START, f"{n} Dask workers")

    def close(self) -> None:
        for worker in self.workers:
            _kill(worker)
        _kill(self.scheduler)


@pytest.fixture
def cluster(tmp_path):
    made = Cluster(tmp_path)
    try:
        yield made
    finally:
        made.close()


def _simulation_holder(watch, samples: Path):
    """A condition for :func:`_wait_for`: the worker holding the simulation the chunks need,
    once it is the only one holding it (the moment the run depends on that worker alone;
    Dask's memory manager drops extra copies every 2 s), or any holder once results have
    been arriving for 5 s."""
    first: list[float] = []

    def holder() -> str | None:
        if not first and _lines(samples):
            first.append(time.monotonic())
        late = bool(first) and time.monotonic() - first[0] > 5
        for key, where in watch.who_has().items():
            if not str(key).startswith("_run_chunk") and (len(where) == 1 or (where and late)):
                return where[0]
        return None

    return holder


def test_dask_run_survives_the_loss_of_a_worker(tmp_path, cluster, reference):
    """Kill the worker holding the simulation a few seconds in, while it is the only one
    holding it (a scattered input died with it: 'lost dependencies'); the other worker
    finishes the run, with the same numbers as an undisturbed run."""
    from distributed import Client

    cluster.start(2)
    out, log = tmp_path / "mc", tmp_path / "mc.log"
    proc = _spawn(_montecarlo_args(SAMPLES, "--scheduler", cluster.address, "--out", out), log)
    try:
        with Client(cluster.address, timeout=30, set_as_default=False) as watch:
            holder = _wait_for(
                _simulation_holder(watch, out / "samples.jsonl"),
                START,
                "the simulation on a worker",
                proc,
                log,
            )
            name = watch.scheduler_info()["workers"][holder]["name"]
        victim = cluster.workers[int(name.split("-")[1])]
        at_kill = _lines(out / "samples.jsonl")
        os.kill(victim.pid, signal.SIGKILL)
        assert proc.wait(timeout=120) == 0, log.read_text()[-2000:]
    finally:
        _kill(proc)
    assert at_kill < SAMPLES, "the run ended before a worker was killed"
    assert "Traceback" not in log.read_text()
    assert _stats(out) == _stats(reference)
    assert _sample_index_values(out) == _sample_index_values(reference)


def test_dask_run_that_loses_every_worker_says_so_keeps_its_samples_and_resumes(
    tmp_path, cluster, reference
):
    cluster.start(2)
    out, log = tmp_path / "mc", tmp_path / "mc.log"
    args = _montecarlo_args(SAMPLES, "--scheduler", cluster.address, "--out", out, "--json")
    proc = _spawn(args, log)  # --json: no progress bar around the error
    try:
        _wait_for(lambda: _lines(out / "samples.jsonl") > 0, START, "the first samples", proc, log)
        for worker in cluster.workers:
            os.kill(worker.pid, signal.SIGKILL)
        code = proc.wait(timeout=120)
    finally:
        _kill(proc)
    text = log.read_text()
    kept = _lines(out / "samples.jsonl")
    assert code == 3, text[-2000:]
    assert len(text.strip().splitlines()) == 1, text[-2000:]  # one line: what happened
    last = text.strip()
    assert last.startswith(
        f"error: the Dask cluster at {cluster.address} lost all its workers (none for {GRACE} s); "
    ), last
    assert (
        f"{kept} of {SAMPLES} samples finished and are kept in "
        f"{out / 'samples.jsonl'}; run again with --resume to finish" in last
    ), last
    assert 0 < kept < SAMPLES
    cluster.add_worker()
    cluster.wait_workers(1)
    again = subprocess.run(
        [*args, "--resume"], check=False, capture_output=True, text=True, timeout=180, cwd=ROOT
    )
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["samples"] == SAMPLES
    assert _stats(out) == _stats(reference)
    assert _sample_index_values(out) == _sample_index_values(reference)


def test_a_scheduler_that_does_not_answer_fails_fast(tmp_path):
    """Something listens at the address but is no Dask scheduler: refused within the
    connection timeout, in one line (InputError), never a hang."""
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
    try:
        start = time.monotonic()
        with (
            pytest.raises(hs.InputError, match="cannot connect to the Dask scheduler") as info,
            BatchRunner(hs.Simulation(), scheduler=address, connect_timeout=2),
        ):
            pass
        assert time.monotonic() - start < 15
        assert address in str(info.value) and "\n" not in str(info.value)
    finally:
        silent.close()


def test_an_unreachable_scheduler_fails_fast_with_one_line(tmp_path):
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    out = tmp_path / "mc"
    start = time.monotonic()
    result = run_cli(
        *_montecarlo_args(20, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", out)[3:]
    )  # in-process: no process needed
    assert time.monotonic() - start < 30
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in result.stderr
    assert f"127.0.0.1:{port}" in lines[0]
    assert not out.exists()


def test_montecarlo_with_a_port_that_is_no_dask_scheduler_writes_nothing(tmp_path):
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen(8)
    address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
    out = tmp_path / "mc"
    try:
        start = time.monotonic()
        result = run_cli(*_montecarlo_args(20, "--scheduler", address, "--out", out)[3:])
        assert time.monotonic() - start < 40
    finally:
        silent.close()
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: scheduler " + address), lines
    assert "no answer within" in lines[0]
    assert not out.exists()


def test_dask_run_that_loses_its_scheduler_says_so_and_keeps_its_samples(tmp_path, cluster):
    cluster.start(1)
    out, log = tmp_path / "mc", tmp_path / "mc.log"
    proc = _spawn(
        _montecarlo_args(SAMPLES, "--scheduler", cluster.address, "--out", out, "--json"), log
    )
    try:
        _wait_for(lambda: _lines(out / "samples.jsonl") > 0, START, "the first samples", proc, log)
        os.kill(cluster.scheduler.pid, signal.SIGKILL)
        code = proc.wait(timeout=120)
    finally:
        _kill(proc)
    text = log.read_text().strip()
    kept = _lines(out / "samples.jsonl")
    assert code == 3, text[-2000:]
    assert len(text.splitlines()) == 1, text[-2000:]
    assert text.startswith(f"error: lost the connection to the Dask scheduler at {cluster.address}")
    assert text.endswith(
        f"; {kept} of {SAMPLES} samples finished and are kept in "
        f"{out / 'samples.jsonl'}; run again with --resume to finish"
    )
    assert 0 < kept < SAMPLES
