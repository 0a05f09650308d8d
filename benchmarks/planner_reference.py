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

import itertools
import math

import numpy as np
from scipy.spatial import cKDTree

from hydroservo.motion.planner import MotionLimits, PlannedCommand, table_extremes

# Spacing of the program's points that find the candidate segments of the distance check,
# in (the distance to each candidate is exact).
PROGRAM_SPACING = 2e-4
# TOPP-RA's path and grid: the table's points at least the path length / GRID_POINTS apart,
# and at least every KEEP_TURN (rad) of turn where they are KEEP_GAP (in) apart (a blend
# shorter than the grid's spacing keeps its curvature). TOPP-RA's time as the grid doubles
# from 2,500 to 40,000 (with the sharp-path stub of blended_path, 2026-12-22; jerk-limited
# plan, then jerk-unlimited): star 2.86629 2.86617 2.86617 2.86617 2.86617 s, lines and
# arcs 3.77051 then 3.77049 s, part.ngc 9.85626 9.85446 9.85433 9.85422 9.85422 s and
# 9.85556 9.85464 9.85449 9.85432 9.85431 s: at 10,000 within 2e-5 of 40,000.
GRID_POINTS = 10_000
KEEP_TURN = math.radians(1.0)
KEEP_GAP = 1e-5
# A sharp corner of the table's path where the plan stops: at a join, the plan slower than
# REST_SPEED (in/s) next to it, its direction over CORNER_SPAN (in) before and after
# turning by more than CORNER_TURN (rad). TOPP-RA runs rest to rest between them (a spline
# through a sharp corner rings: its time then changes by 0.3 % as GRID_POINTS doubles).
# Such a turn (curvature > 400 1/in) allows at most sqrt(20 in/s^2 / 400 1/in) = 0.2 in/s,
# so a cut there costs TOPP-RA next to nothing even where the plan does not quite stop.
REST_SPEED = 0.1
CORNER_SPAN = 1e-4
CORNER_TURN = math.radians(5.0)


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
    """The path speed limit the program sets (in/s) at each row of the plan's grid: the
    feed of the segment the command is on by the plan's segment start times, times the
    plan's feed override (a rapid: unlimited, the axes limit it)."""
    feeds = np.array(
        [
            math.inf if seg.rapid else seg.speed * planned.feed_override
            for seg in planned.contour.segments
        ]
    )
    return feeds[_segment_at(planned)]


def _segment_at(planned: PlannedCommand) -> np.ndarray:
    """The segment the command is on at each row of the plan's grid (by segment_starts)."""
    k = np.searchsorted(planned.segment_starts, planned.t, side="right") - 1
    return np.clip(k, 0, len(planned.contour.segments) - 1)


def axis_velocity_bounds(planned: PlannedCommand) -> np.ndarray:
    """The per-axis velocity limit at each row of the plan's grid, in/s (rows, 2): on a
    feed move the smaller of the velocity and the cutting-feed limit, on a rapid the
    velocity times the rapid override (the planner's own, ``plan_chain.build_chain``)."""
    limits = planned.limits
    feed_axes = np.minimum(limits.velocity, limits.feed)
    rapid_axes = planned.rapid_override * np.asarray(limits.velocity)
    rapid = np.array([seg.rapid for seg in planned.contour.segments])[_segment_at(planned)]
    return np.where(rapid[:, None], rapid_axes, feed_axes)


def speed_on_arcs(planned: PlannedCommand) -> float:
    """The median path speed of the plan on the program's arcs, in/s (NaN: no arc)."""
    from hydroservo.motion.segments import Arc

    arcs = np.array([isinstance(seg, Arc) for seg in planned.contour.segments])
    k = np.searchsorted(planned.segment_starts, planned.t[1:], side="right") - 1
    on_arc = arcs[np.clip(k, 0, arcs.size - 1)]
    speed = np.hypot(np.diff(planned.xc), np.diff(planned.yc)) / planned.spacing
    return float(np.median(speed[on_arc])) if on_arc.any() else math.nan


def _turn_cosines(x, y, s_all, rows, span) -> np.ndarray:
    """The cosine of the turn at each row between the directions over ``span`` (in) of
    path before and after it (1: straight; NaN: at rest on one side)."""
    before = np.clip(np.searchsorted(s_all, s_all[rows] - span) - 1, 0, x.size - 1)
    after = np.clip(np.searchsorted(s_all, s_all[rows] + span), 0, x.size - 1)
    u = np.column_stack([x[rows] - x[before], y[rows] - y[before]])
    w = np.column_stack([x[after] - x[rows], y[after] - y[rows]])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(u * w, axis=1) / (np.hypot(*u.T) * np.hypot(*w.T))


def _corner_stop_rows(planned: PlannedCommand, s_all: np.ndarray) -> np.ndarray:
    """The table's rows where the plan stops at a sharp corner of its own path (as every
    traversal must): at a join's start time (``segment_starts``), slower than REST_SPEED,
    the directions over CORNER_SPAN (in) before and after turning by more than
    CORNER_TURN; of the two rows either side of that time, the one nearer the corner."""
    x, y = planned.xc, planned.yc
    after = np.clip(np.searchsorted(planned.t, planned.segment_starts[1:]), 2, x.size - 3)
    step_speed = np.diff(s_all) / np.diff(planned.t)
    slow = np.min([step_speed[after + k] for k in (-2, -1, 0, 1)], axis=0) < REST_SPEED
    pair = np.column_stack([after - 1, after])
    sharp = np.fmin(*(_turn_cosines(x, y, s_all, pair[:, k], CORNER_SPAN) for k in (0, 1)))
    near = np.column_stack(
        [_turn_cosines(x, y, s_all, pair[:, k], 0.1 * CORNER_SPAN) for k in (0, 1)]
    )
    rows = pair[np.arange(after.size), np.argmin(np.nan_to_num(near, nan=2.0), axis=1)]
    return np.unique(rows[slow & (sharp < math.cos(CORNER_TURN))])


def _headings(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The direction of each step of the table, unwrapped (rad); a step shorter than
    1e-9 in (at rest) keeps the direction before it."""
    dx, dy = np.diff(x), np.diff(y)
    moving = np.hypot(dx, dy) > 1e-9
    angle = np.arctan2(dy, dx)
    last = np.maximum.accumulate(np.where(moving, np.arange(angle.size), 0))
    angle = angle[last]
    return np.unwrap(angle) if angle.size else angle


def _path_of(planned: PlannedCommand, grid_points: int):
    """The table's path by arc length: positions s (in), points, at each the per-axis
    velocity limits and the feed (in/s; columns x, y, feed), the points thinned to at
    least the path length / ``grid_points`` apart (at rest the table's points crowd, and
    a spline through them is ill-conditioned) but at least every KEEP_TURN of turn (the
    spline's curvature at a short blend), and the indices of the kept points that
    cut it into smooth pieces (its ends and the sharp corners where the plan stops)."""
    x, y = planned.xc, planned.yc
    s_all = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    corners = _corner_stop_rows(planned, s_all)
    gap = s_all[-1] / grid_points
    heading = _headings(x, y)
    keep = [0]
    next_corner = iter([*corners.tolist(), -1])
    corner = next(next_corner)
    cuts = [0]
    for k in range(1, s_all.size):
        step = s_all[k] - s_all[keep[-1]]
        if k == corner:
            if step < 0.5 * gap and cuts[-1] != len(keep) - 1:
                keep[-1] = k  # the corner itself, the last kept point moved onto it
            else:
                keep.append(k)
            cuts.append(len(keep) - 1)
            corner = next(next_corner)
        elif step >= gap or (
            step >= KEEP_GAP and abs(heading[k - 1] - heading[max(keep[-1] - 1, 0)]) > KEEP_TURN
        ):
            keep.append(k)
    if s_all[-1] - s_all[keep[-1]] < gap and keep[-1] != s_all.size - 1:
        keep[-1] = s_all.size - 1  # the end itself, the last kept point moved onto it
    if cuts[-1] != len(keep) - 1:
        cuts.append(len(keep) - 1)
    idx = np.array(keep)
    # the smallest speed limits over the steps since the last kept point
    bounds = np.column_stack([axis_velocity_bounds(planned), segment_feeds(planned)])
    low = np.minimum.reduceat(bounds, idx, axis=0)
    low = np.vstack([low[:1], low[:-1]])
    return s_all[idx], np.column_stack([x[idx], y[idx]]), low, np.unique(cuts)


def toppra_time(planned: PlannedCommand, grid_points: int | None = None) -> float:
    """TOPP-RA's time along the planned table's own path, s (rest to rest).

    The constraints are the planner's own: each axis's velocity (on a feed move the
    smaller of the velocity and the cutting-feed limit; on a rapid the velocity times the
    rapid override) and acceleration (its centripetal part included, as TOPP-RA's
    JointAccelerationConstraint holds the whole of it), and the path speed held to the
    feed times the feed override. No jerk limit: a lower bound of every jerk-limited
    traversal of that path.

    Parameters
    ----------
    planned : PlannedCommand
        The plan: its points (the blended path, a cubic spline through them by arc length),
        its limits and overrides, and its program (the feed).
    grid_points : int, optional
        TOPP-RA's grid (and the spline's points): the table's points at least the path
        length / ``grid_points`` apart (default ``GRID_POINTS``).

    Returns
    -------
    float
        The time-optimal traversal's time without a jerk limit, s, and the program's
        dwells held.
    """
    import toppra

    toppra.setup_logging("WARNING")
    s_all, points_all, bounds_all, cuts = _path_of(planned, grid_points or GRID_POINTS)
    # the program's dwells (G4, a rapid's settle), held as the planner holds them
    total = sum(seg.dwell for seg in planned.contour.segments)
    for lo, hi in itertools.pairwise(cuts):
        s, points = s_all[lo : hi + 1] - s_all[lo], points_all[lo : hi + 1]
        bounds = np.vstack([bounds_all[lo + 1 : lo + 2], bounds_all[lo + 1 : hi + 1]])
        total += _toppra_piece(s, points, bounds, planned.limits.acceleration)
    return total


def _toppra_piece(s, points, bounds, acceleration) -> float:
    """TOPP-RA's rest-to-rest time along one smooth piece (positions s, in; points; the
    per-axis velocity limits and the feed at each, in/s), s."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    # a third coordinate, the arc length itself: its velocity is the path speed
    path = toppra.SplineInterpolator(s, np.column_stack([points, s]))
    bounds = np.minimum(bounds, 1e6)  # no limit: a bound TOPP-RA's solver can hold
    ax, ay = acceleration

    def velocity_bounds(at: float) -> np.ndarray:
        top = bounds[min(np.searchsorted(s, at), s.size - 1)]
        return np.column_stack([-top, top])

    constraints = [
        constraint.JointVelocityConstraintVarying(velocity_bounds),
        constraint.JointAccelerationConstraint(np.array([[-ax, ax], [-ay, ay], [-1e9, 1e9]])),
    ]
    solver = algo.TOPPRA(constraints, path, gridpoints=s, parametrizer="ParametrizeConstAccel")
    _, sd, _ = solver.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError(f"TOPP-RA: no parametrization of a piece of {s[-1]:.4g} in")
    return float(np.sum(2.0 * np.diff(s) / np.maximum(sd[1:] + sd[:-1], 1e-300)))


def _distance_to_segment(seg, points: np.ndarray) -> np.ndarray:
    """Exact distance of points (rows x, y) from a line or an arc, in."""
    from hydroservo.motion.segments import Arc

    start, end = np.asarray(seg.start, dtype=float), np.asarray(seg.end, dtype=float)
    to_ends = np.minimum(np.hypot(*(points - start).T), np.hypot(*(points - end).T))
    if isinstance(seg, Arc):
        rel = points - np.asarray(seg.center, dtype=float)
        angle = np.arctan2(rel[:, 1], rel[:, 0])
        along = ((angle - seg.start_angle) * seg.orient) % (2.0 * math.pi)
        on_arc = along <= seg.sweep
        return np.where(on_arc, np.abs(np.hypot(*rel.T) - seg.radius), to_ends)
    ab = end - start
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return to_ends
    lam = np.clip((points - start) @ ab / length2, 0.0, 1.0)
    return np.hypot(*(points - start - lam[:, None] * ab).T)


def distance_from_program(planned: PlannedCommand, spacing: float = PROGRAM_SPACING) -> float:
    """Largest distance of the plan's points from the program's lines and arcs, in (exact).

    The program's points every ``spacing`` in (at most, along each segment) find the
    candidates: a segment whose nearest point to a plan's point is at distance d has a
    sampled point within d + spacing / 2, so every sample within the nearest sample's
    distance + spacing / 2 names all the segments that can be nearest; the distance to
    each candidate is then exact (a line's projection, an arc's radius within its sweep).
    """
    parts, owner = [], []
    for i, seg in enumerate(planned.contour.segments):
        n = max(2, math.ceil(seg.length / spacing) + 1)
        parts.append(np.column_stack(seg.point_at(np.linspace(0.0, seg.length, n))))
        owner.append(np.full(n, i))
    program, owner_of = np.concatenate(parts), np.concatenate(owner)
    points = np.column_stack([planned.xc, planned.yc])
    tree = cKDTree(program)
    nearest, _ = tree.query(points)
    balls = tree.query_ball_point(points, nearest + 0.5 * spacing * (1 + 1e-9) + 1e-12)
    sizes = np.fromiter((len(b) for b in balls), dtype=np.int64, count=len(balls))
    which = np.repeat(np.arange(points.shape[0]), sizes)
    pairs = np.unique(
        np.column_stack(
            [owner_of[np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])], which]
        ),
        axis=0,
    )
    best = np.full(points.shape[0], np.inf)
    starts = np.searchsorted(pairs[:, 0], np.arange(len(planned.contour.segments) + 1))
    for i, seg in enumerate(planned.contour.segments):
        rows = pairs[starts[i] : starts[i + 1], 1]
        if rows.size:
            best[rows] = np.minimum(best[rows], _distance_to_segment(seg, points[rows]))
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
