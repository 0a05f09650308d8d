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
from hydroservo.motion.speed_profile import SpeedProfile, speed_profile

__all__ = ["Chain", "build_chain", "segment_tolerances"]

# A join turns (is a corner) when its tangents differ by more than this.
CORNER_TURN = 1e-9
# Pieces shorter than this (in) are left out of the speed profile.
SHORTEST_PIECE = 1e-12
# Path positions this close (in) are one (the phases' sums round).
POSITION_EPS = 1e-12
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

    def _segments_of(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The program segments a point at path position s lies near: (first, last)."""
        path = self.path
        piece = np.clip(np.searchsorted(path.starts, s, side="right") - 1, 0, path.kind.size - 1)
        lo = path.segment[piece].astype(np.int64)
        hi = np.minimum(lo + (path.kind[piece] == 2), len(self.contour.segments) - 1)
        return lo, hi

    def deviations(self, x: np.ndarray, y: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Each point's distance from the program (in): from the segments it lies near."""
        lo, hi = self._segments_of(s)
        return _distances(x, y, lo, hi, _geometry(self.contour))

    def allowed(self, s: np.ndarray) -> np.ndarray:
        """The tolerance at each path position s, in."""
        lo, _ = self._segments_of(s)
        return self.tolerances[lo]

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
    i, (feed, allowed) = min(clamped.items(), key=lambda c: c[1][1] / c[1][0])
    return (
        f"planner: feed clamped to the axis velocity limits on {len(clamped)} segment(s) "
        f"(segment {i + 1}: {feed * 60:g} in/min to {allowed * 60:.4g} in/min)",
    )


def build_chain(
    contour: Contour,
    limits,
    *,
    exact_stop: bool,
    feed_override: float,
    rapid_override: float,
    jerk: tuple[float, float],
    grid: float | None = None,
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

    Returns
    -------
    Chain
    """
    segs = contour.segments
    tolerances = segment_tolerances(contour, limits)
    stops, holds = _stops_and_holds(contour, exact_stop)
    velocity = np.asarray(limits.velocity, dtype=float)
    feed_axes = np.minimum(velocity, np.asarray(limits.feed, dtype=float))
    a_min = min(limits.acceleration)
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
    for i, seg in enumerate(segs):
        if isinstance(seg, Arc):
            speeds[i] = min(speeds[i], math.sqrt(a_min * seg.radius))
    path = blend_path(contour, tolerances, stops, jerk=min(jerk), speeds=speeds)
    lengths = np.diff(path.starts)
    keep = np.flatnonzero(lengths > SHORTEST_PIECE)
    piece_feed = feeds[path.segment]
    blend = path.kind == 2
    nxt = np.minimum(path.segment + 1, len(segs) - 1)
    piece_feed = np.where(blend, np.minimum(piece_feed, feeds[nxt]), piece_feed)
    piece_rapid = rapid[path.segment] | (blend & rapid[nxt])
    rest, hold = _boundary_flags(path, keep, stops, holds, segs[-1].dwell)
    ridden = np.zeros(lengths.size, dtype=bool)
    for _ in range(2):  # again, the pieces it rides at their limit given the larger shares
        lim = piece_limits(
            path,
            piece_feed,
            piece_rapid,
            feed_axes,
            limits.acceleration,
            jerk,
            rapid_velocity=rapid_override * velocity,
            ridden=ridden,
        )
        profile = speed_profile(
            lengths[keep],
            lim.caps[keep],
            lim.accelerations[keep],
            lim.jerks[keep],
            cap_binding=lim.binding[keep],
            rest=rest,
            holds=hold,
            grid=grid,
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
    notices = _clamp_notices(path, keep, lim.binding[keep], lim.caps[keep], feeds)
    return Chain(
        contour=contour,
        path=path,
        keep=keep,
        profile=profile,
        tolerances=tolerances,
        corners=_corners(contour),
        holds=np.append(holds, 0.0),
        notices=notices,
    )
