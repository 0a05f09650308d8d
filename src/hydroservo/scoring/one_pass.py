"""A run's samples scored in one compiled call: path error, finish time and index.

After the kernel, :meth:`hydroservo.simulation.run.Simulation.run` makes a single call,
:func:`score_run`, which

1. finds the nearest point of every sample (:func:`hydroservo.scoring.path_error.path_errors`;
   on a program with rapid moves with the pass floor and the rapids pinned to the start
   of the pass they lead into, and e_p = 0 while the command is on a rapid): :func:`locate`,
   which a long run streamed in chunks calls alone, chunk by chunk;
2. finds the time t_f the tool first passes the finish line (:func:`finish_time`);
3. integrates the index's four terms up to t_f, or to the end of an incomplete run
   (:func:`hydroservo.scoring.index.integrate_index`).

:func:`goal_maxima` gives the Fig. 3 goal metrics of samples (an Evaluation's, asked for,
or a streamed run's chunk by chunk).

Each gives, bit for bit, what the same steps gave called one by one from Python, which
``Simulation.run(..., fused=False)`` still does (the reference the benchmark
``benchmarks/bench_evaluate.py`` and ``tests/scoring/test_fused.py`` compare with).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroservo.scoring.index import integrate_index_compiled
from hydroservo.scoring.path_error import path_errors_compiled

__all__ = ["finish_time", "goal_maxima", "locate", "score_run"]


@njit(cache=True)
def locate(
    t,
    x,
    y,
    geo,
    seg_t0,
    pass_start,
    counted,
    rapids,
    hint,
    last_error,
    err,
    xd,
    yd,
    vxd,
    vyd,
    seg,
    sd,
):
    """Path error, nearest point, desired velocity, segment and path position per sample.

    Parameters
    ----------
    t, x, y : ndarray
        Sample times (s) and tool positions (in).
    geo : ndarray
        ``Contour.geometry``.
    seg_t0, pass_start, counted : ndarray
        Per segment: when the command enters it (s, on the run's clock), the first
        segment of its pass, and whether it is counted (0: a rapid).
    rapids : bool
        Whether the program has rapids (else the command's segment is not needed).
    hint, last_error : int, float
        Where the search starts: the segment and e_p (in) of the sample before (0, 0.0
        at the start of a run).
    err, xd, yd, vxd, vyd, seg, sd : ndarray
        Outputs, as :func:`hydroservo.scoring.path_error.path_errors` fills them; e_p reads 0 on
        the samples whose command is on a rapid.

    Returns
    -------
    hint, last_error : int, float
        Where the next chunk's search starts.
    """
    n = t.shape[0]
    if n == 0:
        return hint, last_error
    if not rapids:
        no_floor, no_pins = np.empty(0, dtype=np.int64), np.empty(0, dtype=np.bool_)
        path_errors_compiled(
            x, y, geo, err, xd, yd, vxd, vyd, seg, sd, hint, last_error, no_floor, no_pins
        )
        return seg[n - 1], err[n - 1]
    # The segment the command is on (the last one entered at or before t; -1 before the
    # first), the first segment of its pass, and whether it is a rapid.
    on = np.empty(n, dtype=np.int64)
    floor = np.empty(n, dtype=np.int64)
    pinned = np.empty(n, dtype=np.bool_)
    nseg = seg_t0.shape[0]
    last = pass_start.shape[0] - 1
    c = -1
    for k in range(n):
        while c + 1 < nseg and t[k] >= seg_t0[c + 1]:
            c += 1
        on[k] = c
        i = min(max(c, 0), last)
        floor[k] = pass_start[i]
        pinned[k] = counted[i] == 0.0
    path_errors_compiled(x, y, geo, err, xd, yd, vxd, vyd, seg, sd, hint, last_error, floor, pinned)
    next_hint, next_error = seg[n - 1], err[n - 1]
    if pinned[n - 1]:  # the next chunk starts pinned as well
        next_hint, next_error = floor[n - 1], 0.0
    for k in range(n):
        if counted[on[k]] == 0.0:  # (on = -1 reads the last segment, as numpy indexes)
            err[k] = 0.0  # not counted on rapids
    return next_hint, next_error


@njit(cache=True)
def finish_time(t, x, y, finish):
    """First time (s) the tool passes the finish line after the check time (nan if never).

    ``finish``: the line's point and direction and the check time, ``[px, py, ux, uy,
    t_check]``; the crossing is interpolated between the samples either side.
    """
    px, py, ux, uy, t_check = finish[0], finish[1], finish[2], finish[3], finish[4]
    for k in range(t.shape[0]):
        g1 = (x[k] - px) * ux + (y[k] - py) * uy
        if t[k] >= t_check and g1 >= 0.0:
            if k == 0:
                return t[0]
            g0 = (x[k - 1] - px) * ux + (y[k - 1] - py) * uy
            frac = 1.0 if g1 == g0 else min(max(-g0 / (g1 - g0), 0.0), 1.0)
            return t[k - 1] + frac * (t[k] - t[k - 1])
    return math.nan


@njit(cache=True)
def score_run(
    t,
    x,
    y,
    vx,
    vy,
    geo,
    seg_t0,
    pass_start,
    counted,
    rapids,
    finish,
    finished,
    f4_on_x,
    sides,
    windows,
    weights,
    err,
    xd,
    yd,
    vxd,
    vyd,
    seg,
    sd,
    terms,
):
    """Score a whole run in one call: :func:`locate`, :func:`finish_time`, the index.

    ``finished``: whether the kernel ended the run at the finish (an incomplete run is
    integrated to its last sample); ``f4_on_x``: whether the f4 windows measure the
    nearest point's x (else its path position); ``sides``, ``windows``, ``weights``: as
    :func:`hydroservo.scoring.index.integrate_index` takes them. Fills the outputs of
    :func:`locate` and ``terms`` (the integrals of f1..f4); returns t_f (s, nan if the
    tool never passed the end).
    """
    n = t.shape[0]
    # the start as typed values, not literals: locate compiled once for its callers
    hint, last_error = np.int64(0), np.float64(0.0)
    locate(
        t,
        x,
        y,
        geo,
        seg_t0,
        pass_start,
        counted,
        rapids,
        hint,
        last_error,
        err,
        xd,
        yd,
        vxd,
        vyd,
        seg,
        sd,
    )
    t_f = finish_time(t, x, y, finish)
    t_end = t_f if finished and math.isfinite(t_f) else t[n - 1]
    q = xd if f4_on_x else sd
    terms[:] = 0.0
    integrate_index_compiled(
        t, err, q, vx, vy, vxd, vyd, n, t_end, seg_t0, sides, counted, windows, weights, terms
    )
    return t_f


@njit(cache=True)
def _in_any(q, windows, lows, highs, by_bisection):
    """Whether q lies in one of the windows [low, high] (rows of ``windows``); windows
    sorted by both edges are searched by bisection: the last one starting at or before
    q has the largest high of those, so q is in some window iff it is in that one."""
    if by_bisection:
        m = np.searchsorted(lows, q, side="right") - 1
        return m >= 0 and q <= highs[m]
    for m in range(windows.shape[0]):  # noqa: SIM110 (numba has no any() of a generator)
        if windows[m, 0] <= q <= windows[m, 1]:
            return True
    return False


@njit(cache=True)
def goal_maxima(t, err, vx, vy, vxd, vyd, q, t_end, times, sides, counted, windows, goals):
    """Raise ``goals`` to the goal metrics of the samples up to ``t_end`` (s).

    ``goals``: ``[overshoot, undershoot, velocity_error, flat]`` (in, in, in/s, in),
    updated in place: the largest e_p on and against the overshoot side of the segment
    the command is on (``times``: when it enters each segment, s, and the end), the
    largest |v - v_d| and the largest |e_p| with ``q`` (the f4 window coordinate) in an
    f4 window; samples whose command is on a rapid do not count.
    """
    last = sides.shape[0] - 1
    lows = np.ascontiguousarray(windows[:, 0])
    highs = np.ascontiguousarray(windows[:, 1])
    by_bisection = lows.shape[0] > 0
    for m in range(lows.shape[0] - 1):
        if lows[m + 1] < lows[m] or highs[m + 1] < highs[m]:
            by_bisection = False
    c = -1
    for k in range(t.shape[0]):
        if not t[k] <= t_end:
            continue
        while c + 1 < times.shape[0] and t[k] >= times[c + 1]:
            c += 1
        i = min(max(c, 0), last)
        if not counted[i] > 0:
            continue
        signed = sides[i] * err[k]
        goals[0] = max(goals[0], signed)
        goals[1] = max(goals[1], -signed)
        goals[2] = max(goals[2], math.hypot(vx[k] - vxd[k], vy[k] - vyd[k]))
        if _in_any(q[k], windows, lows, highs, by_bisection):
            goals[3] = max(goals[3], abs(err[k]))
