"""The measuring stick of the planner (issue 25): ruckig and TOPP-RA on the same lines, paths
and limits, and the checks of a planned table.

- :func:`ruckig_time`: ruckig's time-optimal, jerk-limited point-to-point motion (rest to
  rest) of a straight move, s. :func:`line_limits` projects the per-axis velocity,
  acceleration and jerk on the line and holds the path speed to the feed;
  :func:`jerk_limited_time` is the same time in closed form (the test's reference).
- :func:`toppra_time`: TOPP-RA's time-optimal traversal of a planned table's own path
  (its blended corners included) under the per-axis velocity and acceleration limits, the
  feed along the path and the centripetal limit, s. TOPP-RA has no jerk limit: its time is
  a lower bound of every jerk-limited traversal of that path.
- :func:`checks`: each limit's largest exceedance by divided differences of the written
  table at its own spacing (%; negative: the limit is not reached) and the largest
  distance of the table from the program (in).

Used by benchmarks/bench_planner.py; tests/motion/test_planner_reference.py checks the
comparison functions on tiny cases.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from hydroservo.motion.planner import MotionLimits, PlannedCommand, table_extremes

# Spacing of the program's points that the distance check measures against, in (a
# polyline through them: its chord error on an R 0.05 in arc is 1e-9 in).
PROGRAM_SPACING = 2e-5
# TOPP-RA's path and grid: the table's points at least the path length / GRID_POINTS apart.
GRID_POINTS = 10_000


def line_limits(
    direction: tuple[float, float], limits: MotionLimits, feed: float
) -> tuple[float, float, float]:
    """The per-axis limits projected on a straight line, the speed held to the feed.

    Parameters
    ----------
    direction : (float, float)
        The line's direction (any length, not zero).
    limits : MotionLimits
        Per-axis velocity (in/s), acceleration (in/s²) and jerk (in/s³).
    feed : float
        The programmed feed, in/s.

    Returns
    -------
    v, a, j : float
        The largest path speed (in/s), acceleration (in/s²) and jerk (in/s³) along the
        line that keeps every axis within its limit.
    """
    u = np.asarray(direction, dtype=float)
    u = np.abs(u / np.hypot(*u))

    def along(per_axis) -> float:
        with np.errstate(divide="ignore"):
            return float(np.min(np.where(u > 0, np.asarray(per_axis) / u, np.inf)))

    return (
        min(feed, along(limits.velocity)),
        along(limits.acceleration),
        along(limits.jerk),
    )


def ruckig_time(length: float, v: float, a: float, j: float) -> float:
    """ruckig's time of a rest-to-rest move of ``length`` (in) within v (in/s), a (in/s²)
    and j (in/s³), s."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [float(length)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    trajectory = Trajectory(1)
    result = otg.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig: {result} for a move of {length} in")
    return float(trajectory.duration)


def jerk_limited_time(length: float, v: float, a: float, j: float) -> float:
    """The time-optimal jerk-limited rest-to-rest time in closed form, s (the seven-phase
    profile; its cruise, its constant-acceleration phases left out where too short)."""
    if v * j >= a * a:  # the acceleration limit is reached on the way to v
        t_acc = v / a + a / j
    else:
        t_acc = 2.0 * math.sqrt(v / j)
    if length >= v * t_acc:  # two ramps of v t_acc / 2 each, then a cruise
        return 2.0 * t_acc + (length - v * t_acc) / v
    peak = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * length / a))
    if peak >= a * a / j:  # the acceleration limit is still reached
        return 2.0 * (peak / a + a / j)
    return 4.0 * (length / (2.0 * j)) ** (1.0 / 3.0)


def segment_feeds(planned: PlannedCommand) -> np.ndarray:
    """The programmed feed (in/s) at each row of the plan's grid: the segment the command
    is on by the plan's segment start times (a rapid: unlimited, the axes limit it)."""
    feeds = np.array([math.inf if seg.rapid else seg.speed for seg in planned.contour.segments])
    k = np.searchsorted(planned.segment_starts, planned.t, side="right") - 1
    return feeds[np.clip(k, 0, feeds.size - 1)]


def speed_on_arcs(planned: PlannedCommand) -> float:
    """The median path speed of the plan on the program's arcs, in/s (NaN: no arc)."""
    from hydroservo.motion.segments import Arc

    arcs = np.array([isinstance(seg, Arc) for seg in planned.contour.segments])
    k = np.searchsorted(planned.segment_starts, planned.t[1:], side="right") - 1
    on_arc = arcs[np.clip(k, 0, arcs.size - 1)]
    speed = np.hypot(np.diff(planned.xc), np.diff(planned.yc)) / planned.spacing
    return float(np.median(speed[on_arc])) if on_arc.any() else math.nan


def _path_of(planned: PlannedCommand):
    """The table's path by arc length: positions s (in), points and the feed at each, the
    points thinned to at least the path length / GRID_POINTS apart (at rest the table's
    points crowd, and a spline through them is ill-conditioned)."""
    x, y = planned.xc, planned.yc
    s_all = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    gap = s_all[-1] / GRID_POINTS
    keep = [0]
    for k in range(1, s_all.size):
        if s_all[k] - s_all[keep[-1]] >= gap:
            keep.append(k)
    if s_all[-1] - s_all[keep[-1]] < gap:
        keep[-1] = s_all.size - 1  # the end itself, the last kept point moved onto it
    idx = np.array(keep)
    feed = segment_feeds(planned)
    # the smallest feed over the steps since the last kept point
    low = np.minimum.reduceat(feed, idx)
    return s_all[idx], np.column_stack([x[idx], y[idx]]), np.concatenate([[low[0]], low[:-1]])


def toppra_time(planned: PlannedCommand, centripetal: bool = True) -> float:
    """TOPP-RA's time along the planned table's own path, s (rest to rest).

    Parameters
    ----------
    planned : PlannedCommand
        The plan: its points (the blended path, a cubic spline through them by arc length),
        its limits (per-axis velocity and acceleration) and its program (the feed).
    centripetal : bool
        Also hold the centripetal acceleration kappa v² to the smaller axis acceleration,
        the planner's arc limit sqrt(a R).

    Returns
    -------
    float
        The time-optimal traversal's time without a jerk limit, s.
    """
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    toppra.setup_logging("WARNING")
    s, points, feed = _path_of(planned)
    # a third coordinate, the arc length itself: its velocity is the path speed
    path = toppra.SplineInterpolator(s, np.column_stack([points, s]))
    grid = s
    a_min = min(planned.limits.acceleration)
    speed_grid = feed
    if centripetal:
        d1, d2 = path(grid, 1), path(grid, 2)
        kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
        with np.errstate(divide="ignore", over="ignore"):
            speed_grid = np.minimum(feed, np.sqrt(a_min / kappa))
    vx, vy = (min(v, 1e6) for v in planned.limits.velocity)
    ax, ay = planned.limits.acceleration

    def velocity_bounds(at: float) -> np.ndarray:
        k = min(np.searchsorted(grid, at), grid.size - 1)
        top = min(float(speed_grid[k]), 1e6)
        return np.array([[-vx, vx], [-vy, vy], [-top, top]])

    constraints = [
        constraint.JointVelocityConstraintVarying(velocity_bounds),
        constraint.JointAccelerationConstraint(np.array([[-ax, ax], [-ay, ay], [-1e9, 1e9]])),
    ]
    solver = algo.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    _, sd, _ = solver.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError(f"TOPP-RA: no parametrization of {planned.contour.name}")
    return float(np.sum(2.0 * np.diff(grid) / np.maximum(sd[1:] + sd[:-1], 1e-300)))


def distance_from_program(planned: PlannedCommand, spacing: float = PROGRAM_SPACING) -> float:
    """Largest distance of the plan's points from the program's path, in: to the polyline
    through the program's points every ``spacing`` in (its chord error spacing² / 8R)."""
    parts = []
    for seg in planned.contour.segments:
        n = max(2, math.ceil(seg.length / spacing) + 1)
        parts.append(np.column_stack(seg.point_at(np.linspace(0.0, seg.length, n))))
    program = np.concatenate(parts)
    points = np.column_stack([planned.xc, planned.yc])
    _, k = cKDTree(program).query(points)
    best = np.full(points.shape[0], np.inf)
    for lo in (np.maximum(k - 1, 0), k):  # the two pieces of the polyline at the nearest
        hi = np.minimum(lo + 1, program.shape[0] - 1)
        a, b = program[lo], program[hi]
        ab = b - a
        length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-300)
        lam = np.clip(np.sum((points - a) * ab, axis=1) / length2, 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(points - a - lam[:, None] * ab).T))
    return float(best.max())


def checks(planned: PlannedCommand) -> dict[str, float]:
    """The written table's largest exceedance of each limit and its distance from the
    program.

    Parameters
    ----------
    planned : PlannedCommand

    Returns
    -------
    dict
        ``velocity_pct``, ``acceleration_pct``, ``jerk_pct``: the largest per-axis value by
        divided differences of the table (``to_command_table()``, its own spacing) over the
        axis's limit, less 1, in % (negative: not reached); ``feed_pct``: the path speed
        over the programmed feed, the same way; ``distance_in``: the largest distance from
        the program, in; ``tolerance_in``: the plan's tolerance, in.
    """
    table = planned.to_command_table()
    ext = table_extremes(table)
    limits = planned.limits
    out = {}
    for name in ("velocity", "acceleration", "jerk"):
        ratio = max(e / lim for e, lim in zip(ext[name], getattr(limits, name)))
        out[f"{name}_pct"] = 100.0 * (ratio - 1.0)
    speed = np.hypot(np.diff(table.xc), np.diff(table.yc)) / np.diff(table.t)
    feeds = segment_feeds(planned)
    feed = np.minimum(feeds[1:], feeds[:-1])[: speed.size]
    finite = np.isfinite(feed)
    out["feed_pct"] = (
        100.0 * (float(np.max(speed[finite] / feed[finite])) - 1.0) if finite.any() else -100.0
    )
    out["distance_in"] = distance_from_program(planned)
    out["tolerance_in"] = limits.tolerance
    return out
