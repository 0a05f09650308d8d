"""The contour's segment times on the clock of a planned command.

A machine with motion limits is commanded by the trajectory planner
(:mod:`hydroservo.motion.planner`), whose clock is not the contour's own: it starts from rest,
slows at corners and stops at every rapid. Everything a run scores by the segment the
command is on (the overshoot side, whether the command is on a rapid and so e_p reads 0,
the pass the nearest-point search is held to, the rapid settles the oscillation check
looks at) needs the time at which the planned command enters each segment.

Passes (runs of counted segments) are separated by rapids, and the planner stops at both
ends of every rapid: there the times are exact, from the plan itself
(``PlannedCommand.segment_starts``). A rapid is never searched by the nearest point (its
e_p is not counted), so it could not be found from the command's rows. Within a pass, a
blended corner is entered when the nearest point of the command's rows moves onto the next
segment, the search held to that pass's rows and segments.
"""

from __future__ import annotations

import numpy as np

from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour
from hydroservo.motion.planner import PlannedCommand
from hydroservo.scoring.path_error import path_errors

__all__ = ["planned_timing"]


def _passes(counted: np.ndarray) -> list[tuple[int, int]]:
    """The passes of a contour: (first, last) segment of every run of counted segments."""
    out, first = [], None
    for i, c in enumerate(counted):
        if c and first is None:
            first = i
        elif not c and first is not None:
            out.append((first, i - 1))
            first = None
    if first is not None:
        out.append((first, len(counted) - 1))
    return out


def planned_timing(
    contour: Contour, plan: PlannedCommand, table: CommandTable, finish_fraction: float
) -> tuple[np.ndarray, float, float]:
    """The segment times, the finish check and the duration of ``contour`` on the clock
    of its planned command.

    Parameters
    ----------
    contour : Contour
        The programmed contour (the plan may have a lead-out segment after it).
    plan : PlannedCommand
        Its plan; ``plan.segment_starts`` gives the exact times at the rapids' stops.
    table : CommandTable
        The plan's command table (on the plan's clock).
    finish_fraction : float
        Share of the last segment's length the command has travelled at the finish check.

    Returns
    -------
    segment_starts : ndarray
        When the command enters each segment of the contour, s.
    t_check : float
        When it is ``finish_fraction`` through the last segment, s.
    duration : float
        When it reaches the contour's end, s.
    """
    count = len(contour.segments)
    counted = np.asarray(contour.counted)
    exact = np.asarray(plan.segment_starts, dtype=np.float64)[:count]
    t = table.t
    n = t.size
    xc, yc = np.ascontiguousarray(table.xc), np.ascontiguousarray(table.yc)
    err, xd, yd, vxd, vyd, sd = np.empty((6, n))
    seg = np.empty(n, dtype=np.int64)
    sd.fill(-np.inf)
    # the rows of each rapid: the rapid itself (its e_p is never searched)
    bounds = np.append(exact, np.inf)
    for i in np.flatnonzero(counted == 0):
        lo, hi = np.searchsorted(t, bounds[i], "left"), np.searchsorted(t, bounds[i + 1], "left")
        seg[lo:hi] = i
    # the rows of each pass: the nearest point on that pass, from its first segment
    for first, last in _passes(counted):
        lo = 0 if first == 0 else int(np.searchsorted(t, exact[first], "left"))
        hi = n if last == count - 1 else int(np.searchsorted(t, exact[last + 1], "left"))
        if hi <= lo:
            continue
        part = slice(lo, hi)
        path_errors(
            xc[part],
            yc[part],
            contour.geometry,
            err[part],
            xd[part],
            yd[part],
            vxd[part],
            vyd[part],
            seg[part],
            sd[part],
            first,
        )
        seg[part] = np.clip(seg[part], first, last)
    seg = np.maximum.accumulate(seg)
    first_rows = np.searchsorted(seg, np.arange(count), side="left")
    starts = t[np.minimum(first_rows, n - 1)].astype(np.float64)
    joins_a_rapid = np.zeros(count, dtype=bool)
    joins_a_rapid[1:] = (counted[1:] == 0) | (counted[:-1] == 0)
    starts[joins_a_rapid] = exact[joins_a_rapid]
    starts[0] = 0.0
    starts = np.maximum.accumulate(starts)
    last = count - 1
    on_last = (seg >= last) & (t >= starts[last])
    target = float(contour.path_starts[last]) + finish_fraction * float(
        contour.segments[last].length
    )
    past = np.flatnonzero(on_last & (sd >= target))
    t_check = float(t[past[0]]) if past.size else float(starts[last])
    end = float(contour.path_starts[last]) + float(contour.segments[last].length)
    done = np.flatnonzero(on_last & (sd >= end - 1e-9))
    duration = float(t[done[0]]) if done.size else float(t[-1])
    return np.ascontiguousarray(starts), t_check, duration
