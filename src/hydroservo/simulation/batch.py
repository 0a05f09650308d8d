"""Many evaluations in one call, spread over the cores or over a Dask cluster.

Each task is a (design, machine) pair. Locally the tasks go to a pool of forked worker
processes in chunks (the workers inherit the compiled kernel, so nothing is compiled
again); ``scheduler="local"`` starts a Dask LocalCluster, ``"tcp://host:port"`` uses an
existing Dask scheduler. The result of task i depends only on task i, so the same tasks
give the same numbers whatever runs them.

Faults: local workers die with the process that started them (Linux
``PR_SET_PDEATHSIG``, and a parent-pid watch elsewhere), so a killed command leaves no
worker behind. On Dask nothing is scattered: the simulation is the result of a task the
scheduler holds the input of, so a lost worker's share is recomputed on the others and a
run survives the loss of any worker while one remains, with the same numbers. A cluster
left with no worker for ``grace`` seconds, a lost scheduler or a killed local worker raise
:class:`~hydroservo.errors.WorkersLost` (the results delivered so far stand).
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Self

from hydroservo.errors import InputError, WorkersLost
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine
from hydroservo.simulation.run import Simulation

__all__ = [
    "BatchRunner",
    "default_workers",
    "die_with_parent",
    "evaluate_batch",
    "probe_scheduler",
    "summarize",
]

CHUNK = 32
CONNECT_TIMEOUT = 5.0  # s to connect to a tcp:// Dask scheduler
GRACE = 10.0  # s a Dask cluster may have no worker before the batch gives up
RETRIES = 2  # Dask retries of a chunk that raised
RESULT_TIMEOUT = 5.0  # s to fetch one finished chunk's summaries (they are small)
POLL = 0.5  # s between checks of the cluster (and of a worker's parent)
PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
_WORKER_SIM: Simulation | None = None
# what asking a scheduler that is gone raises (CommClosedError is an OSError)
_COMM_ERRORS = (OSError, TimeoutError, RuntimeError, CancelledError)


def default_workers() -> int:
    """The cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def summarize(ev) -> dict[str, Any]:
    """What a batch keeps of an Evaluation (small, JSON-ready)."""

    from hydroservo.io.files import json_ready

    def num(v):
        return json_ready(float(v))

    return {
        "index": num(ev.index),
        "completed": ev.completed,
        "oscillating": ev.oscillating,
        "reason": ev.reason,
        "t_f": num(ev.t_f),
        "max_abs_error_mils": num(ev.max_abs_error * 1e3),
        "terms": {k: num(v) for k, v in ev.terms.items()},
        "peaks_mils": [num(e * 1e3) for _, e in ev.peaks()],
        "goals": ev.goal_metrics(),
    }


def _run_chunk(sim: Simulation, tasks: Sequence[tuple[Design, Machine]]) -> list[dict]:
    out = []
    for design, machine in tasks:
        out.append(summarize(sim.with_machine(machine).run(design)))
    return out


def _load(sim: Simulation) -> Simulation:
    """A Dask task whose result is the simulation: its input stays with the scheduler, so
    the result can be computed again on another worker when the one holding it is lost."""
    return sim


def die_with_parent(parent: int, pdeathsig: bool = True) -> None:
    """Make this (worker) process end when its parent process ends, however it ends.

    On Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` has the kernel kill this process the
    moment the parent dies (strictly: the parent's thread that forked this one; so only ask
    for it when that thread lives as long as the parent, see ``pdeathsig``). A daemon
    thread also checks every ``POLL`` seconds that the parent is still ``parent`` (it
    catches what the signal cannot: other systems, a fork from a short-lived thread).

    Parameters
    ----------
    parent : int
        The parent's process id, read in the parent before the fork.
    pdeathsig : bool
        Ask the kernel for the parent-death signal (Linux only; ignored elsewhere).
    """
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watch below still works
    if os.getppid() != parent:  # the parent died before the signal was set
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(POLL)
        os._exit(1)

    threading.Thread(target=watch, name="hydroservo-parent-watch", daemon=True).start()


def _init_worker(sim: Simulation, parent: int, pdeathsig: bool) -> None:
    global _WORKER_SIM
    _WORKER_SIM = sim
    die_with_parent(parent, pdeathsig)


def _worker_chunk(tasks):
    return _run_chunk(_WORKER_SIM, tasks)


def _chunks(tasks: Sequence, size: int) -> list[Sequence]:
    return [tasks[i : i + size] for i in range(0, len(tasks), size)]


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _quiet_dask_logs() -> Callable[..., None]:
    """Silence Dask's log lines in this process (a lost worker, reconnection attempts): what
    they report surfaces as one WorkersLost line. Returns what restores the levels; after
    a cluster lost its workers asyncio stays quiet (the client's tasks that ended with
    AllExit are collected later and would log "Task exception was never retrieved" with
    their traceback)."""
    names = ["distributed", "asyncio"] + [
        n for n in logging.root.manager.loggerDict if n.startswith("distributed.")
    ]
    levels = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL)

    def restore(lost: bool = False) -> None:
        for n, level in levels.items():
            if not (lost and n == "asyncio"):
                logging.getLogger(n).setLevel(level)

    return restore


def probe_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Make sure a Dask scheduler answers at ``address`` within ``timeout`` seconds.

    ``Client(address, timeout=...)`` waits forever for a peer that accepts the connection
    but never speaks Dask (a wrong port), so the scheduler is first asked who it is, with a
    hard deadline, in a thread of its own (whatever event loop the caller runs).

    Parameters
    ----------
    address : str
        ``tcp://host:port``.
    timeout : float
        Seconds for the connection and the answer together.

    Raises
    ------
    InputError
        Nothing answered, the connection was refused, or what answered is no Dask scheduler.
    """

    async def identity():
        from distributed.comm import connect

        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    box: dict[str, Any] = {}

    def ask() -> None:
        try:
            box["reply"] = asyncio.run(asyncio.wait_for(identity(), timeout))
        except BaseException as exc:
            box["error"] = exc

    thread = threading.Thread(target=ask, name="hydroservo-scheduler-probe", daemon=True)
    thread.start()
    thread.join(timeout + 5)
    where = f"scheduler {address}: cannot connect to the Dask scheduler"
    error = box.get("error")
    if thread.is_alive() or isinstance(error, TimeoutError):
        raise InputError(f"{where} (no answer within {timeout:g} s)")
    if error is not None:
        raise InputError(f"{where} ({_one_line(error)})")
    reply = box.get("reply")
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        what = (
            f"a Dask {kind}, not a scheduler" if isinstance(kind, str) else "not a Dask scheduler"
        )
        raise InputError(f"{where} (what answers is {what})")


class BatchRunner:
    """A pool of workers kept alive across batches (``with BatchRunner(sim) as run: ...``).

    Parameters
    ----------
    simulation : Simulation
        Contour, index and time step (its machine is replaced by each task's).
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process). They are
        killed when this process dies.
    scheduler : str, optional
        ``"local"`` (a Dask LocalCluster) or a Dask scheduler address ``tcp://host:port``.
    chunk : int
        Tasks sent to a worker at a time.
    grace : float, optional
        Seconds a Dask cluster may have no worker (all lost, or a nanny restarting them)
        before the batch gives up with :class:`~hydroservo.errors.WorkersLost`. Default:
        the Dask setting ``hydroservo.worker-grace`` (environment variable
        ``DASK_HYDROSERVO__WORKER_GRACE``), else ``GRACE`` (10 s).
    connect_timeout : float
        Seconds to connect to a ``tcp://`` scheduler before giving up with
        :class:`~hydroservo.errors.InputError`.

    Notes
    -----
    A Dask run survives the loss of any worker while one remains: a lost worker's chunks,
    and the simulation it held, are computed again on the others (``RETRIES`` more tries
    for a chunk that raised), with the same numbers.
    """

    def __init__(
        self,
        simulation: Simulation,
        workers: int | None = None,
        scheduler: str | None = None,
        chunk: int = CHUNK,
        grace: float | None = None,
        connect_timeout: float = CONNECT_TIMEOUT,
    ):
        self.simulation = simulation
        self.workers = default_workers() if workers is None else max(1, int(workers))
        self.scheduler = scheduler
        self.chunk = chunk
        self.grace = grace
        if scheduler and grace is None:
            import dask

            value = dask.config.get("hydroservo.worker-grace", GRACE)
            try:
                self.grace = float(value)
            except (TypeError, ValueError):
                raise InputError(
                    f"Dask setting hydroservo.worker-grace: must be a number of "
                    f"seconds, got {value!r}"
                ) from None
        self.connect_timeout = connect_timeout
        self._pool = None
        self._client = None
        self._cluster = None
        self._sim_future = None
        self._restore_logs: Callable[..., None] | None = None

    def __enter__(self) -> Self:
        if self.scheduler:
            self._restore_logs = _quiet_dask_logs()
            try:
                self._start_dask()
            except BaseException:
                self.__exit__(*sys.exc_info())
                raise
        elif self.workers > 1:
            self._start_pool()
        return self

    def _start_dask(self) -> None:
        from dask.distributed import Client, LocalCluster

        if self.scheduler == "local":
            self._cluster = LocalCluster(
                n_workers=default_workers(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            self._client = Client(self._cluster, set_as_default=False)
        else:
            probe_scheduler(self.scheduler, self.connect_timeout)
            try:
                self._client = Client(
                    self.scheduler, timeout=self.connect_timeout, set_as_default=False
                )
            except (OSError, TimeoutError) as exc:
                raise InputError(
                    f"scheduler {self.scheduler}: cannot connect to the Dask "
                    f"scheduler within {self.connect_timeout:g} s "
                    f"({_one_line(exc)})"
                ) from None
        # not scattered: a scattered value dies with the worker holding it ("lost
        # dependencies"); a task's input stays with the scheduler and is sent again
        self._sim_future = self._client.submit(
            _load, self.simulation, key=f"hydroservo-simulation-{uuid.uuid4().hex}"
        )

    def _start_pool(self) -> None:
        # the workers are forked now, from this thread: the parent-death signal is tied
        # to the forking thread, so it is asked for only when that is the main thread
        pdeathsig = threading.current_thread() is threading.main_thread()
        self._pool = ProcessPoolExecutor(
            self.workers,
            mp_context=multiprocessing.get_context("fork"),
            initializer=_init_worker,
            initargs=(self.simulation, os.getpid(), pdeathsig),
        )
        try:
            self._pool.submit(int).result()
        except BrokenProcessPool as exc:
            self._pool.shutdown(wait=False)
            self._pool = None
            raise WorkersLost(
                f"the local worker processes did not start ({_one_line(exc)})"
            ) from None

    def __exit__(self, exc_type, *exc) -> None:
        if self._pool is not None:
            # on an error, what has not started is dropped (only running chunks are waited for)
            self._pool.shutdown(wait=True, cancel_futures=exc_type is not None)
            self._pool = None
        if self._client is not None:
            with contextlib.suppress(*_COMM_ERRORS):  # a scheduler already gone
                self._client.close(timeout=self.connect_timeout)
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        if self._restore_logs is not None:
            self._restore_logs(exc_type is not None and issubclass(exc_type, WorkersLost))
            self._restore_logs = None

    def __call__(
        self,
        tasks: Sequence[tuple[Design, Machine]],
        on_result: Callable[[int, dict], None] | None = None,
    ) -> list[dict]:
        """Evaluate the tasks; one summary per task, in task order.

        Parameters
        ----------
        tasks : sequence of (Design, Machine)
            What to evaluate.
        on_result : callable, optional
            ``on_result(i, summary)`` as the result of task i arrives (any order).

        Returns
        -------
        list of dict
            One summary (see :func:`summarize`) per task.

        Raises
        ------
        WorkersLost
            The workers were lost before every task finished (``done`` of ``total`` were
            delivered through ``on_result``).
        """
        results: list[dict | None] = [None] * len(tasks)
        pieces = _chunks(list(tasks), self.chunk)
        delivered = [0]

        def deliver(k: int, summaries: list[dict]) -> None:
            for j, summary in enumerate(summaries):
                results[k * self.chunk + j] = summary
                delivered[0] += 1
                if on_result:
                    on_result(k * self.chunk + j, summary)

        try:
            if self._client is not None:
                self._run_dask(pieces, deliver)
            elif self._pool is not None:
                self._run_pool(pieces, deliver)
            else:
                for k, piece in enumerate(pieces):
                    deliver(k, _run_chunk(self.simulation, piece))
        except WorkersLost as exc:
            raise WorkersLost(str(exc), delivered[0], len(tasks)) from None
        return results

    def _run_pool(self, pieces: list[Sequence], deliver: Callable[[int, list[dict]], None]) -> None:
        from concurrent.futures import as_completed

        try:
            futures = {self._pool.submit(_worker_chunk, p): k for k, p in enumerate(pieces)}
            for future in as_completed(futures):
                deliver(futures[future], future.result())
        except BrokenProcessPool:
            raise WorkersLost(
                "a local worker process died (killed by a signal, or out of memory)"
            ) from None

    def _run_dask(self, pieces: list[Sequence], deliver: Callable[[int, list[dict]], None]) -> None:
        client = self._client
        futures = [
            client.submit(_run_chunk, self._sim_future, p, pure=False, retries=RETRIES)
            for p in pieces
        ]
        pending = set(futures)
        try:
            with client.as_current():  # distributed.wait asks for the current client
                self._collect(futures, pending, deliver)
        finally:
            if pending:
                with contextlib.suppress(*_COMM_ERRORS):
                    client.cancel(list(pending))

    def _collect(
        self, futures: list, pending: set, deliver: Callable[[int, list[dict]], None]
    ) -> None:
        """Deliver each chunk as it finishes; ``pending`` shrinks to what is left."""
        from distributed import wait
        from distributed.client import (
            FIRST_COMPLETED,
            FutureCancelledError,
            FuturesCancelledError,
        )
        from distributed.scheduler import KilledWorker

        order = {f.key: k for k, f in enumerate(futures)}
        empty_since = None
        seen = False  # has the cluster had a worker yet?
        while pending:
            try:
                done, _ = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
            except TimeoutError:
                done = set()
            except OSError:  # the scheduler's connection broke while waiting
                self._workers()  # WorkersLost when the scheduler cannot be asked
                done = set()
            except (FuturesCancelledError, FutureCancelledError) as exc:
                raise self._lost(exc) from None
            delivered = False
            for future in done:
                try:
                    # A result whose worker dies while it is fetched goes back to the
                    # scheduler's queue: without a timeout the fetch would wait forever.
                    summaries = future.result(timeout=RESULT_TIMEOUT)
                except TimeoutError:
                    continue  # still pending; the loss checks below decide
                except OSError:
                    # the connection broke while the result was fetched (CommClosedError):
                    # the scheduler gone (WorkersLost from _workers) or the worker holding
                    # the result (the chunk is pending again; the loss checks decide)
                    if future.status == "error":
                        raise  # the task itself failed with an OSError
                    self._workers()
                    continue
                except KilledWorker as exc:
                    raise WorkersLost(
                        f"Dask workers kept dying while running one chunk of the "
                        f"batch ({_one_line(exc)})"
                    ) from None
                except (FutureCancelledError, FuturesCancelledError) as exc:
                    raise self._lost(exc) from None
                deliver(order[future.key], summaries)
                pending.discard(future)
                future.release()
                delivered = True
            if delivered:
                empty_since, seen = None, True
            elif self._workers() == 0:
                empty_since = empty_since or time.monotonic()
                if time.monotonic() - empty_since < self.grace:
                    continue
                if seen:
                    raise WorkersLost(
                        f"the Dask cluster {self._where()} lost all its "
                        f"workers (none for {self.grace:g} s)"
                    )
                raise WorkersLost(
                    f"the Dask scheduler {self._where()} has no workers "
                    f"(none for {self.grace:g} s; start them with 'dask worker "
                    f"{self.scheduler} --nthreads 1')"
                )
            else:
                empty_since, seen = None, True

    def _where(self) -> str:
        return f"at {self.scheduler}" if self.scheduler != "local" else "started here (local)"

    def _workers(self) -> int:
        """Workers the scheduler knows; WorkersLost when the scheduler cannot be asked."""
        try:
            return len(self._client.nthreads())
        except _COMM_ERRORS as exc:
            raise WorkersLost(
                f"lost the connection to the Dask scheduler {self._where()} ({_one_line(exc)})"
            ) from None

    def _lost(self, exc: BaseException) -> WorkersLost:
        """What a cancelled future means: the scheduler or every worker gone."""
        try:
            workers = len(self._client.nthreads())
        except _COMM_ERRORS:
            return WorkersLost(f"lost the connection to the Dask scheduler {self._where()}")
        if workers == 0:
            return WorkersLost(f"the Dask cluster {self._where()} lost all its workers")
        return WorkersLost(
            f"the Dask scheduler {self._where()} cancelled the batch ({_one_line(exc)})"
        )


def evaluate_batch(
    tasks: Sequence[tuple[Design, Machine]],
    simulation: Simulation,
    workers: int | None = None,
    scheduler: str | None = None,
    on_result: Callable[[int, dict], None] | None = None,
    chunk: int = CHUNK,
) -> list[dict]:
    """Evaluate (design, machine) tasks; returns one summary per task, in task order.

    See :class:`BatchRunner` for the parameters; ``on_result(i, summary)`` is called as each
    result arrives (progress, files).
    """
    with BatchRunner(simulation, workers, scheduler, chunk) as run:
        return run(tasks, on_result)
