"""The tuner's circular-test polar plot (ISO 230-4, :mod:`hydroservo.circle`).

A circular test is two whole circles (9.4 s of motion each at the default R = 1 in,
F = 40 in/min) and its analysis: about half a second, too long for a frame. It runs in
one worker process (the simulation holds the interpreter's lock, so a thread would stall
the page) while the rest of the page redraws live; the newest request wins, so while a
slider moves the polar plot follows once the slider rests for ``REST_S`` (a test per slider
event would take the CPU the live plots need).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import numpy as np

__all__ = ["polar_plot_data", "CircleWorker", "shutdown", "RADIUS_IN", "FEED_IN_PER_MIN"]

RADIUS_IN = 1.0  # the circle module's defaults: the test the README and CLI show
FEED_IN_PER_MIN = 40.0
POINTS_PER_RUN = 2000  # a run's samples drawn (of ~47,000)
REST_S = 0.3  # a request runs once no newer one came for this long


def polar_plot_data(design, machine, radius_in: float = RADIUS_IN, feed=FEED_IN_PER_MIN) -> dict:
    """The polar plot of a simulated circular test, as :func:`hydroservo.circle.plot`
    draws it: the radial deviation magnified about the nominal circle, with rings.

    Returns
    -------
    dict
        ``runs``: ``{direction: (x, y)}`` plot coordinates; ``rings``: ``(xs, ys)`` lists
        of ring polylines (the nominal circle first); ``step_um``: deviation per ring, um;
        ``G_b_in``, ``G_in`` (per direction), ``completed``, ``source``.
    """
    from ..circle import simulate_circular_test
    from ..circle.plot import BAND, NOMINAL, RINGS, UM_PER_IN, nice_step

    result = simulate_circular_test(design, machine, radius_in, feed)
    largest = max(float(np.abs(run.dr_in).max()) for run in result.runs)
    step_um = nice_step(largest * UM_PER_IN / RINGS) if largest > 0 else 1.0
    gain = BAND / (RINGS * step_um / UM_PER_IN)  # plot units per inch of deviation
    runs = {}
    for run in result.runs:
        keep = np.linspace(0, run.theta.size - 1, min(POINTS_PER_RUN, run.theta.size))
        keep = keep.astype(int)
        rho = NOMINAL + run.dr_in[keep] * gain
        runs[run.direction] = (rho * np.cos(run.theta[keep]), rho * np.sin(run.theta[keep]))
    angle = np.linspace(0.0, 2 * math.pi, 361)
    order = [0] + [k for k in range(-RINGS, RINGS + 1) if k]
    rings = (
        [list((NOMINAL + k * BAND / RINGS) * np.cos(angle)) for k in order],
        [list((NOMINAL + k * BAND / RINGS) * np.sin(angle)) for k in order],
    )
    return {
        "runs": runs,
        "rings": rings,
        "step_um": step_um,
        "G_b_in": float(result.figures["G_b"]),
        "G_in": {d: float(result.figures[f"G_{d}"]) for d in result.directions},
        "completed": result.completed,
        "source": result.source,
    }


_EXECUTOR: ProcessPoolExecutor | None = None
_EXECUTOR_LOCK = threading.Lock()
PARENT_CHECK_S = 1.0  # the worker looks this often whether the server still runs


def _exit_with_parent(parent: int) -> None:
    """In the worker: end it when the server is gone (a killed server leaves its pool's
    worker waiting for work forever otherwise)."""

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _executor() -> ProcessPoolExecutor:
    global _EXECUTOR
    with _EXECUTOR_LOCK:
        if _EXECUTOR is None:
            # spawn: a fork of a process with the server's threads could inherit held locks
            _EXECUTOR = ProcessPoolExecutor(
                1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_exit_with_parent,
                initargs=(os.getpid(),),
            )
        return _EXECUTOR


def shutdown() -> None:
    """Stop the worker process now (the server is stopping): queued tests are dropped."""
    global _EXECUTOR
    with _EXECUTOR_LOCK:
        executor, _EXECUTOR = _EXECUTOR, None
    if executor is not None:
        for process in list(getattr(executor, "_processes", {}).values()):
            process.terminate()
        executor.shutdown(wait=False, cancel_futures=True)


class CircleWorker:
    """Circular tests of one page, computed one at a time in the worker process.

    Parameters
    ----------
    done : callable
        Called (from a worker-side thread) with ``(data, None)`` or ``(None, message)``
        for each finished request; the newest request pending when one finishes runs
        next, older ones are dropped.
    """

    def __init__(self, done: Callable[[dict | None, str | None], None], rest_s: float = REST_S):
        self.done = done
        self.rest_s = rest_s
        self._lock = threading.Lock()
        self._running: Future | None = None
        self._pending: tuple[Any, Any] | None = None
        self._last: tuple | None = None
        self._timer: threading.Timer | None = None

    def request(self, design, machine) -> None:
        """Ask for the test of ``design`` on ``machine``: it runs once no newer request
        came for ``rest_s`` (nothing new if it is the last asked)."""
        key = (tuple(design.as_array()), machine)
        with self._lock:
            if key == self._last:
                return
            self._last = key
            self._pending = (design, machine)
            if self._timer is not None:
                self._timer.cancel()
            self._timer = threading.Timer(self.rest_s, self._rested)
            self._timer.daemon = True
            self._timer.start()

    def _rested(self) -> None:
        with self._lock:
            self._timer = None
            if self._running is None and self._pending is not None:
                design, machine = self._pending
                self._pending = None
                self._start(design, machine)

    def _start(self, design, machine) -> None:
        self._running = _executor().submit(polar_plot_data, design, machine)
        self._running.add_done_callback(self._finished)

    def _finished(self, future: Future) -> None:
        try:
            data, error = future.result(), None
        except Exception as exc:  # an InputError of the test, or a lost worker
            data, error = None, f"circular test: {exc}"
        with self._lock:
            self._running = None
            if self._pending is not None and self._timer is None:  # rested meanwhile
                design, machine = self._pending
                self._pending = None
                self._start(design, machine)
        self.done(data, error)
