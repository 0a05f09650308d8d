"""The planner's chain: the blended path, what each piece allows, the speed profile, and
the times and distances the plan reports (issue 25).

:func:`build_chain` joins the three steps of :func:`hydroservo.motion.planner.plan`:

1. the program's path blended within the tolerance, curvature-continuous
   (:func:`~hydroservo.motion.blended_path.blend_path`), with a stop at every exact stop,
   rapid and dwell;
2. each piece's speed limit, path acceleration and jerk from the per-axis limits
   (:func:`~hydroservo.motion.path_limits.piece_limits`);
3. the fastest jerk-limited profile over the pieces
   (:func:`~hydroservo.motion.speed_profile.speed_profile`).

The chain then answers what the plan reports: each table point's distance from the program,
when the command passes each corner and enters each segment, and the feeds it clamped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hydroservo.motion.blended_path import BlendedPath, blend_path
from hydroservo.motion.contour import Contour
from hydroservo.motion.path_limits import AXIS_VELOCITY, CENTRIPETAL, CURVATURE_RATE, piece_limits
from hydroservo.motion.segments import Arc
from hydroservo.motion.speed_profile import (
    SpeedProfile,
    change_distance,
    change_time,
    reach_from_rest,
    speed_profile,
)

__all__ = ["Chain", "build_chain", "segment_tolerances"]

# A join turns (is a corner) when its tangents differ by more than this.
CORNER_TURN = 1e-9
# The corner blend shapes (alpha, beta) a corner may take: each
# corner takes the fastest of them (or a stop). With a jerk limit the fastest shape is not
# the one of the smallest peak curvature (blended_path's): the jerk's kappa^2 v^3 and
# kappa' v^3 terms set the blend's speed (measured on the star and paper.nc).
# The plan with the turn's own shapes everywhere is made first and kept if faster.
CORNER_SHAPES = ((0.40, 0.35), (0.45, 0.35), (0.50, 0.30))
# Pieces shorter than this (in) are left out of the speed profile.
SHORTEST_PIECE = 1e-12
# Path positions this close (in) are one (the phases' sums round).
POSITION_EPS = 1e-12
# Points of the path evaluated at once.
EVALUATE_CHUNK = 1 << 16
# Bisection steps of a time along a phase.
_BISECTIONS = 60


def segment_tolerances(contour: Contour, limits) -> np.ndarray:
    """Each segment's blending tolerance, in: the program's (G64 P, ``blend_tolerance``)
    where it gives one, else the limits' (the machine's or the call's)."""
    return np.array(
        [
            limits.tolerance if seg.blend_tolerance is None else seg.blend_tolerance
            for seg in contour.segments
        ]
    )


def _geometry(contour: Contour) -> np.ndarray:
    rows = np.zeros((len(contour.segments), 11))
    for i, seg in enumerate(contour.segments):
        rows[i, 1:5] = (*seg.start, *seg.end)
        if isinstance(seg, Arc):
            rows[i, 0] = 1.0
            rows[i, 5:11] = (*seg.center, seg.radius, seg.orient, seg.start_angle, seg.sweep)
    return rows


@njit(cache=True)
def _distances(px, py, lo, hi, geo):
    """Distance of each point to the nearest of the segments lo..hi (inclusive)."""
    out = np.empty(px.size)
    for j in range(px.size):
        best = np.inf
        for i in range(lo[j], hi[j] + 1):
            g = geo[i]
            if g[0] == 0.0:
                dx, dy = g[3] - g[1], g[4] - g[2]
                length2 = dx * dx + dy * dy
                lam = 0.0
                if length2 > 0.0:
                    lam = ((px[j] - g[1]) * dx + (py[j] - g[2]) * dy) / length2
                lam = min(max(lam, 0.0), 1.0)
                d = math.hypot(px[j] - g[1] - lam * dx, py[j] - g[2] - lam * dy)
            else:
                rx, ry = px[j] - g[5], py[j] - g[6]
                rel = ((math.atan2(ry, rx) - g[9]) * g[8]) % (2.0 * math.pi)
                if rel <= g[10]:
                    d = abs(math.hypot(rx, ry) - g[7])
                else:
                    d = min(
                        math.hypot(px[j] - g[1], py[j] - g[2]),
                        math.hypot(px[j] - g[3], py[j] - g[4]),
                    )
            best = min(best, d)
        out[j] = best
    return out


def _times_at(profile: SpeedProfile, s: np.ndarray, leaving: bool) -> np.ndarray:
    """When the profile is at path positions ``s`` (in): the first time it gets there, or
    (``leaving``) the last time it is there (after a hold)."""
    t0, s0, v0 = profile.phase_starts()
    d, j, a = profile.durations, profile.jerks, profile.accelerations
    if leaving:  # the last phase that starts there or before
        k = np.searchsorted(s0[:-1], s + POSITION_EPS, side="right") - 1
    else:  # the first phase that ends there or after
        k = np.searchsorted(s0[1:], s - POSITION_EPS, side="left")
    k = np.clip(k, 0, d.size - 1)
    low, high = np.zeros(s.size), d[k].copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (low + high)
        reach = s0[k] + v0[k] * mid + 0.5 * a[k] * mid**2 + j[k] * mid**3 / 6.0
        below = reach < s
        low = np.where(below, mid, low)
        high = np.where(below, high, mid)
    return t0[k] + (high if not leaving else low)


@dataclass(frozen=True)
class Chain:
    """The planned path, its pieces' limits and its speed profile.

    Attributes
    ----------
    contour : Contour
        The programmed path.
    path : BlendedPath
        The blended path the command follows (its pieces, by arc length in in).
    keep : numpy.ndarray of int
        The path's pieces in the profile (the shortest left out), by index.
    profile : SpeedProfile
        The speed along the kept pieces.
    tolerances : numpy.ndarray
        Each segment's blending tolerance, in.
    corners : numpy.ndarray of int
        The joins (index of the later segment - 1) that turn or meet a rapid.
    holds : numpy.ndarray
        Time held at each join (dwell), s.
    notices : tuple of str
        The feeds clamped to an axis's velocity.
    """

    contour: Contour
    path: BlendedPath
    keep: np.ndarray
    profile: SpeedProfile
    tolerances: np.ndarray
    corners: np.ndarray
    holds: np.ndarray
    notices: tuple[str, ...]

    def positions(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The path's points at sorted arc lengths s (in), evaluated EVALUATE_CHUNK at a
        time (the arc-length map's temporaries bounded on long programs)."""
        x, y = np.empty_like(s), np.empty_like(s)
        for lo in range(0, s.size, EVALUATE_CHUNK):
            hi = min(lo + EVALUATE_CHUNK, s.size)
            x[lo:hi], y[lo:hi] = self.path.evaluate(s[lo:hi])[:2]
        return x, y

    def joins_near(self, s: np.ndarray) -> np.ndarray:
        """The joins (index of the earlier segment) of the pieces at path positions s: a
        blend's own join, and a line's or an arc's two ends."""
        path = self.path
        piece = np.clip(np.searchsorted(path.starts, s, side="right") - 1, 0, path.kind.size - 1)
        seg = path.segment[piece].astype(np.int64)
        last = len(self.contour.segments) - 2
        blend = path.kind[piece] == 2
        joins = np.concatenate([seg[blend], seg[~blend] - 1, seg[~blend]])
        return np.unique(joins[(joins >= 0) & (joins <= last)])

    def _segments_of(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The program segments a point at path position s lies near: (first, last)."""
        path = self.path
        piece = np.clip(np.searchsorted(path.starts, s, side="right") - 1, 0, path.kind.size - 1)
        lo = path.segment[piece].astype(np.int64)
        hi = np.minimum(lo + (path.kind[piece] == 2), len(self.contour.segments) - 1)
        return lo, hi

    def deviations(self, x: np.ndarray, y: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Each point's distance from the program (in): from the segments it lies near."""
        geo = _geometry(self.contour)
        out = np.empty_like(s)
        for a in range(0, s.size, EVALUATE_CHUNK):
            b = min(a + EVALUATE_CHUNK, s.size)
            lo, hi = self._segments_of(s[a:b])
            out[a:b] = _distances(x[a:b], y[a:b], lo, hi, geo)
        return out

    def beyond_tolerance(self, deviation: np.ndarray, s: np.ndarray) -> bool:
        """Whether a point is farther from the program than its tolerance."""
        for a in range(0, s.size, EVALUATE_CHUNK):
            b = min(a + EVALUATE_CHUNK, s.size)
            lo, _ = self._segments_of(s[a:b])
            if np.any(deviation[a:b] > self.tolerances[lo] * (1 + 1e-6) + 1e-12):
                return True
        return False

    def corner_times(self) -> np.ndarray:
        """When the command passes each corner (turning or at a rapid), s: at a stop, half
        way through its hold."""
        if self.corners.size == 0:
            return np.zeros(0)
        where = self.path.corner_positions[self.corners]
        return _times_at(self.profile, where, leaving=False) + 0.5 * self.holds[self.corners]

    def segment_starts(self) -> np.ndarray:
        """When the command starts along each segment, s (0 for the first): at a stop, when
        it moves off the join (after any dwell); at a blend, when it passes its middle."""
        where = np.asarray(self.path.segment_positions, dtype=float)
        starts = _times_at(self.profile, where, leaving=True)
        starts[0] = 0.0
        return np.maximum.accumulate(starts)


def _stops_and_holds(contour: Contour, exact_stop: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per join: whether the motion stops there, and the time held there (s)."""
    segs = contour.segments
    stops = np.zeros(max(len(segs) - 1, 0), dtype=bool)
    holds = np.zeros(stops.size)
    for i in range(1, len(segs)):
        a, b = segs[i - 1], segs[i]
        stops[i - 1] = exact_stop or a.exact_stop or a.rapid or b.rapid or a.dwell > 0
        holds[i - 1] = a.dwell
    return stops, holds


def _corners(contour: Contour) -> np.ndarray:
    """The joins that turn or meet a rapid."""
    segs = contour.segments
    out = []
    for i in range(1, len(segs)):
        a, b = segs[i - 1], segs[i]
        step = np.subtract(b.tangent(False), a.tangent(True))
        if 0.5 * float(np.hypot(*step)) > CORNER_TURN or a.rapid or b.rapid:
            out.append(i - 1)
    return np.array(out, dtype=np.int64)


def _boundary_flags(path: BlendedPath, keep: np.ndarray, stops, holds, last_dwell):
    """Per boundary of the kept pieces: at rest, and the time held."""
    bounds = np.concatenate([path.starts[keep], [path.starts[-1]]])
    rest = np.zeros(bounds.size, dtype=bool)
    hold = np.zeros(bounds.size)
    forced = np.zeros(stops.size, dtype=bool)
    forced[np.asarray(path.forced_stops, dtype=np.int64)] = True
    joins = np.flatnonzero(stops | forced)
    where = np.asarray(path.segment_positions, dtype=float)[joins + 1]
    k = np.clip(np.searchsorted(bounds, where), 1, bounds.size - 1)
    k = np.where(np.abs(bounds[k - 1] - where) < np.abs(bounds[k] - where), k - 1, k)
    rest[k] = True
    np.add.at(hold, k, holds[joins])
    hold[-1] += last_dwell
    return rest, hold


def _clamp_notices(path: BlendedPath, keep, binding, caps, feeds) -> tuple[str, ...]:
    """The feeds an axis velocity clamped: one line, the worst segment named."""
    clamped: dict[int, tuple[float, float]] = {}
    for k, code, cap in zip(keep, binding, caps):
        seg = int(path.segment[k])
        if code == AXIS_VELOCITY and path.kind[k] != 2 and cap < feeds[seg] * (1 - 1e-9):
            old = clamped.get(seg, (feeds[seg], math.inf))
            clamped[seg] = (feeds[seg], min(old[1], float(cap)))
    if not clamped:
        return ()
    from hydroservo.io.units import current_report_units

    shown = current_report_units()  # in/min, or mm/min
    per_min = 60.0 * shown.length
    i, (feed, allowed) = min(clamped.items(), key=lambda c: c[1][1] / c[1][0])
    unit = shown.speed_label("min")
    return (
        f"planner: feed clamped to the axis velocity limits on {len(clamped)} segment(s) "
        f"(segment {i + 1}: {feed * per_min:g} {unit} to {allowed * per_min:.4g} {unit})",
    )


@dataclass(frozen=True)
class _Setting:
    """What every build of the chain shares: the program's feeds, the axes' limits."""

    contour: Contour
    feeds: np.ndarray  # per segment, in/s (a rapid: inf where the axes limit it)
    rapid: np.ndarray  # per segment
    speeds: np.ndarray  # per segment: the speed a blend is sized for, in/s
    tolerances: np.ndarray  # per segment, in
    feed_axes: np.ndarray  # per axis, in/s
    rapid_axes: np.ndarray  # per axis, in/s
    acceleration: tuple[float, float]
    jerk: tuple[float, float]
    holds: np.ndarray  # per join, s
    grid: float | None


def _setting(contour, limits, feed_override, rapid_override, jerk, grid, holds) -> _Setting:
    segs = contour.segments
    velocity = np.asarray(limits.velocity, dtype=float)
    feed_axes = np.minimum(velocity, np.asarray(limits.feed, dtype=float))
    rapid = np.array([seg.rapid for seg in segs])
    bounded = bool(np.all(np.isfinite(velocity)))
    feeds = np.array(
        [
            (math.inf if bounded else seg.speed * rapid_override)
            if seg.rapid
            else seg.speed * feed_override
            for seg in segs
        ]
    )
    speeds = np.minimum(feeds, np.where(rapid, rapid_override * velocity.min(), feed_axes.max()))
    a_min = min(limits.acceleration)
    for i, seg in enumerate(segs):
        if isinstance(seg, Arc):
            speeds[i] = min(speeds[i], math.sqrt(a_min * seg.radius))
    return _Setting(
        contour,
        feeds,
        rapid,
        speeds,
        segment_tolerances(contour, limits),
        feed_axes,
        rapid_override * velocity,
        tuple(limits.acceleration),
        tuple(jerk),
        holds,
        grid,
    )


def _limits_on(path: BlendedPath, st: _Setting, ridden=None):
    """Each piece's limits on the path (``piece_limits``), its feed and rapid from its
    segment (a blend: the slower of the two it joins)."""
    last = len(st.contour.segments) - 1
    blend = path.kind == 2
    nxt = np.minimum(path.segment + 1, last)
    feed = np.where(
        blend, np.minimum(st.feeds[path.segment], st.feeds[nxt]), st.feeds[path.segment]
    )
    rapid = st.rapid[path.segment] | (blend & st.rapid[nxt])
    return piece_limits(
        path,
        feed,
        rapid,
        st.feed_axes,
        st.acceleration,
        st.jerk,
        rapid_velocity=st.rapid_axes,
        ridden=ridden,
    )


def _profile_on(path: BlendedPath, st: _Setting, stops: np.ndarray):
    """The speed profile on the path (the pieces it rides at their limit planned again at
    the larger shares), its pieces' limits and the pieces it keeps."""
    lengths = np.diff(path.starts)
    keep = np.flatnonzero(lengths > SHORTEST_PIECE)
    rest, hold = _boundary_flags(path, keep, stops, st.holds, st.contour.segments[-1].dwell)
    ridden = np.zeros(lengths.size, dtype=bool)
    for _ in range(2):
        lim = _limits_on(path, st, ridden)
        profile = speed_profile(
            lengths[keep],
            lim.caps[keep],
            lim.accelerations[keep],
            lim.jerks[keep],
            cap_binding=lim.binding[keep],
            rest=rest,
            holds=hold,
            grid=st.grid,
        )
        b = profile.boundary_speeds
        caps = lim.caps[keep]
        at_limit = (b[:-1] >= (1 - 1e-9) * caps) & (b[1:] >= (1 - 1e-9) * caps)
        curved = np.isin(lim.binding[keep], (CENTRIPETAL, CURVATURE_RATE))
        more = np.zeros(lengths.size, dtype=bool)
        more[keep] = at_limit & curved
        if not (more & ~ridden).any():
            break
        ridden |= more
    return profile, lim, keep


def _lost(v: float, v_to: float, a: float, j: float) -> float:
    """Time (s) a change from v to v_to and back costs against cruising its distance at v."""
    if v <= v_to:
        return 0.0
    return change_time(v - v_to, a, j) - change_distance(v, v_to, a, j) / v


def _corner_costs(path: BlendedPath, lim, corners: np.ndarray, joins: int):
    """Per join (``joins`` of them): the time a corner's blend costs, and the time a stop
    there costs, each over the blend's half-length ``ell`` on both sides and against
    cruising at each side's speed (what its piece allows and reaches from rest over its
    length); NaN where the join is no blended corner."""
    lengths = np.diff(path.starts)
    blend_cost, stop_cost = np.full(joins, np.nan), np.full(joins, np.nan)
    corner = np.zeros(joins + 1, dtype=bool)
    corner[corners] = True
    for p in np.flatnonzero(path.kind == 2):
        join = int(path.segment[p])
        if join >= joins or not corner[join] or p == 0 or p == lengths.size - 1:
            continue
        a = min(lim.accelerations[p - 1], lim.accelerations[p + 1])
        j = min(lim.jerks[p - 1], lim.jerks[p + 1])
        v_b, ell = lim.caps[p], path.half_lengths[join]
        stop, blend = 0.0, lengths[p] / v_b
        for side in (p - 1, p + 1):
            v = min(lim.caps[side], reach_from_rest(lengths[side], lim.caps[side], a, j))
            stop += _lost(v, 0.0, a, j) + ell / v
            blend += _lost(v, v_b, a, j)
        blend_cost[join], stop_cost[join] = blend, stop
    return blend_cost, stop_cost


def _corner_choices(contour, st: _Setting, stops, corners, blended):
    """Per corner, the fastest of the blend shapes ``CORNER_SHAPES`` and a stop: the stops
    to add and the shape ratios per join (NaN: the turn's own)."""
    joins = max(len(contour.segments) - 1, 0)
    costs, stop_costs = [], []
    for shape in CORNER_SHAPES:
        path = blended(stops, np.tile(shape, (joins, 1)))
        blend, stop = _corner_costs(path, _limits_on(path, st), corners, joins)
        costs.append(blend)
        stop_costs.append(stop)
    stop_cost = stop_costs[0]  # a stop's, on the first shape's path
    total = np.where(np.isnan(costs), np.inf, costs)
    best = np.argmin(total, axis=0)
    best_cost = total[best, np.arange(joins)]
    shapes = np.full((joins, 2), np.nan)
    blended_corner = np.isfinite(best_cost)
    shapes[blended_corner] = np.asarray(CORNER_SHAPES)[best[blended_corner]]
    add_stops = blended_corner & (stop_cost < best_cost)
    return add_stops, shapes


def build_chain(
    contour: Contour,
    limits,
    *,
    exact_stop: bool,
    feed_override: float,
    rapid_override: float,
    jerk: tuple[float, float],
    grid: float | None = None,
    stops_at: np.ndarray | None = None,
) -> Chain:
    """Blend the path, find what each piece allows, and plan the speed along it.

    Parameters
    ----------
    contour : Contour
        The programmed path.
    limits : MotionLimits
        The per-axis limits (in/s, in/s², in/s³) and the tolerance (in).
    exact_stop : bool
        Stop at every join (G61).
    feed_override, rapid_override : float
        Shares of the programmed feeds and of the rapid velocities.
    jerk : (float, float)
        The per-axis jerk limits to plan within, in/s³ (inf: none).
    grid : float, optional
        The table's time step, s: stops end on it (``speed_profile``'s ``grid``).
    stops_at : numpy.ndarray of bool, optional
        Per join: stop there too (the planner's own check found a limit left near it).

    Returns
    -------
    Chain
    """
    stops, holds = _stops_and_holds(contour, exact_stop)
    if stops_at is not None:
        stops = stops | stops_at
    st = _setting(contour, limits, feed_override, rapid_override, jerk, grid, holds)
    corners = _corners(contour)

    def blended(stops, shapes=None):
        return blend_path(
            contour,
            st.tolerances,
            stops,
            jerk=min(jerk),
            speeds=st.speeds,
            corner_shapes=shapes,
        )

    path = blended(stops)
    profile, lim, keep = _profile_on(path, st, stops)
    corner_blends = np.isin(path.segment[path.kind == 2], corners).any()
    add_stops, shapes = (
        _corner_choices(contour, st, stops, corners, blended)
        if corner_blends
        else (np.zeros(0, dtype=bool), np.zeros((0, 2)))
    )
    if add_stops.any() or not np.all(np.isnan(shapes)):
        # each corner's fastest choice, kept if the whole plan is faster
        chosen = stops | add_stops
        other = blended(chosen, shapes)
        planned = _profile_on(other, st, chosen)
        if planned[0].duration < profile.duration:
            path, stops, (profile, lim, keep) = other, chosen, planned
    notices = _clamp_notices(path, keep, lim.binding[keep], lim.caps[keep], st.feeds)
    return Chain(
        contour=contour,
        path=path,
        keep=keep,
        profile=profile,
        tolerances=st.tolerances,
        corners=corners,
        holds=np.append(holds, 0.0),
        notices=notices,
    )
