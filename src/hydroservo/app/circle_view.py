"""The tuner's circular-test polar plot (ISO 230-4, :mod:`hydroservo.studies.circle`).

A circular test is two whole circles (9.4 s of motion each at the default R = 1 in,
F = 40 in/min) and its analysis: about half a second, too long for a frame. It runs in
one worker process (the simulation holds the interpreter's lock, so a thread would stall
the page) while the rest of the page redraws live. While a slider moves, the worker runs
the quick test (the two runs and G_b, without the diagnosis: about a third of the time),
at most every ``QUICK_INTERVAL_S``, with the newest slider state, never a queue; once the
design rests for ``REST_S``, the whole test (its reversal spikes too).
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

from hydroservo.app.controls import frame_key

__all__ = ["polar_plot_data", "CircleWorker", "shutdown", "RADIUS_IN", "FEED_IN_PER_MIN"]

RADIUS_IN = 1.0  # the circle module's defaults: the test the README and CLI show
FEED_IN_PER_MIN = 40.0
POINTS_PER_RUN = 2000  # a run's samples drawn (of ~47,000)
REST_S = 0.3  # the whole test runs once no newer request came for this long
# quick tests start at most this often: each takes a core for 50-100 ms, which the live
# frames of the other plots need too (measured, dragged continuously: 4.2-4.7 frames a
# second with 2 polar plots a second, 4.5-5.1 without the polar plot, 3.9-4.2 with one
# quick test after another, about 4 a second)
QUICK_INTERVAL_S = 0.5


def polar_plot_data(
    design, machine, radius_in: float = RADIUS_IN, feed=FEED_IN_PER_MIN, diagnosis: bool = True
) -> dict:
    """The polar plot of a simulated circular test, as :func:`hydroservo.studies.circle.plot`
    draws it: the radial deviation magnified about the nominal circle, with rings.

    Parameters
    ----------
    diagnosis : bool
        False: the quick test (no reversal spikes; ``spike_in`` is None).

    Returns
    -------
    dict
        ``runs``: ``{direction: (x, y)}`` plot coordinates; ``rings``: ``(xs, ys)`` lists
        of ring polylines (the nominal circle first); ``step_um``: deviation per ring, um;
        ``G_b_in``, ``G_in`` (per direction), ``spike_in`` (the largest reversal spike's
        height, signed, in, or None), ``completed``, ``source``, ``seconds`` (to compute).
    """
    from hydroservo.studies.circle import simulate_circular_test
    from hydroservo.studies.circle.plot import BAND, NOMINAL, RINGS, UM_PER_IN, nice_step

    began = time.perf_counter()
    result = simulate_circular_test(design, machine, radius_in, feed, diagnosis=diagnosis)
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
    spikes = result.figures.get("reversal_spikes")
    spike = max((s["height_in"] for s in spikes), key=abs) if spikes else None
    return {
        "runs": runs,
        "rings": rings,
        "step_um": step_um,
        "G_b_in": float(result.figures["G_b"]),
        "G_in": {d: float(result.figures[f"G_{d}"]) for d in result.directions},
        "spike_in": spike,
        "completed": result.completed,
        "source": result.source,
        "seconds": time.perf_counter() - began,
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
        for each finished test.
    rest_s : float
        The whole test runs once the design rested this long.

    Notes
    -----
    One slot, never a queue: a request replaces the one waiting. A quick request (a
    slider moving) starts as soon as the worker is free and ``quick_interval_s`` has
    passed since the last quick one started; the whole test of a design waits for
    ``rest_s`` without a newer request.
    """

    def __init__(
        self,
        done: Callable[[dict | None, str | None], None],
        rest_s: float = REST_S,
        quick_interval_s: float = QUICK_INTERVAL_S,
    ):
        self.done = done
        self.rest_s = rest_s
        self.quick_interval_s = quick_interval_s
        self._quick_at = -math.inf  # when the last quick test started (monotonic s)
        self._lock = threading.Lock()
        self._running: Future | None = None
        self._pending: tuple[Any, Any, bool] | None = None  # design, machine, diagnosis
        self._ready = False  # the pending request may start (quick, or rested)
        self._last: tuple | None = None
        self._timer: threading.Timer | None = None
        self.started = 0  # tests started (quick and whole)

    def request(self, design, machine, quick: bool = False) -> None:
        """Ask for the test of ``design`` on ``machine``: the quick one (``quick``: as
        soon as the worker is free) or the whole one (once no newer request came for
        ``rest_s``); nothing new if it is the last asked."""
        key = (frame_key(design), machine, quick)  # compensations too
        with self._lock:
            if key == self._last:
                return
            self._last = key
            self._pending = (design, machine, not quick)
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            wait = self.rest_s
            if quick:  # at once, unless the last quick test started too recently
                wait = self._quick_at + self.quick_interval_s - time.monotonic()
            self._ready = wait <= 0
            if not self._ready:
                self._timer = threading.Timer(wait, self._rested)
                self._timer.daemon = True
                self._timer.start()
            self._start_if_free()

    def _rested(self) -> None:
        with self._lock:
            self._timer = None
            self._ready = True
            self._start_if_free()

    def _start_if_free(self) -> None:
        """Start the pending request if it may and the worker is free (lock held)."""
        if self._running is not None or self._pending is None or not self._ready:
            return
        design, machine, diagnosis = self._pending
        self._pending = None
        self.started += 1
        if not diagnosis:
            self._quick_at = time.monotonic()
        self._running = _executor().submit(polar_plot_data, design, machine, diagnosis=diagnosis)
        self._running.add_done_callback(self._finished)

    def _finished(self, future: Future) -> None:
        try:
            data, error = future.result(), None
        except Exception as exc:  # an InputError of the test, or a lost worker
            data, error = None, f"circular test: {exc}"
        with self._lock:
            self._running = None
            self._start_if_free()
        self.done(data, error)
