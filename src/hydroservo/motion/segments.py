"""The pieces of a contour: :class:`Line` and :class:`Arc`, both a :class:`Segment`.

A segment knows its own geometry (length, points and travel directions along it, where an
axis reverses on it), the motion along it (at constant feed, or a rapid's profile from
rest to rest) and its row of the compiled path-error table (the columns ``GEO``). A
:class:`~hydroservo.motion.contour.Contour` chains segments and adds what depends on
their neighbours: times, overshoot sides and path positions.

Every length is in inches, every time in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

__all__ = [
    "ARC",
    "ARC_RADIUS_TOLERANCE",
    "ARC_SAGITTA_TOLERANCE",
    "GEO",
    "GEO_COLUMNS",
    "LINE",
    "MAX_COORDINATE",
    "PATH_MATCH_SPEED",
    "PATH_MATCH_TOLERANCE",
    "Arc",
    "Line",
    "Segment",
]

# Columns of the numba geometry table (one row per segment), see ``Contour.geometry``.
GEO = dict(
    KIND=0,
    SX=1,
    SY=2,
    EX=3,
    EY=4,
    CX=5,
    CY=6,
    R=7,
    ORIENT=8,
    A0=9,
    SWEEP=10,
    LEN=11,
    T0=12,
    T1=13,
    SPEED=14,
    SIDE=15,
    TSX=16,
    TSY=17,
    TEX=18,
    TEY=19,
    RAPID=20,
    S0=21,
)
GEO_COLUMNS = len(GEO)
LINE, ARC = 0, 1

# Largest distance between an arc and the chords of its command table (in).
ARC_SAGITTA_TOLERANCE = 1e-9
# Relative mismatch allowed between an arc's start and end radii.
ARC_RADIUS_TOLERANCE = 1e-4
# Two contours are the same path (``Contour.same_path``) when their end points and arc
# centres agree within this (in; 0.01 mil, far below the peaks' 1-3 mil) and their feed
# speeds within PATH_MATCH_SPEED relative (24 in/min written as 609.6 mm/min is exact).
PATH_MATCH_TOLERANCE = 1e-5
PATH_MATCH_SPEED = 1e-6
# Largest coordinate (in) of a point or centre. Path errors are resolved to ~1e-9 in (the
# peaks to 0.006 mil); a double at 1e6 in is spaced 1.2e-10 in, so beyond this the
# geometry itself cannot hold the errors it is meant to measure.
MAX_COORDINATE = 1e6


@dataclass(frozen=True)
class Segment:
    """What every piece of a contour is: a :class:`Line` or an :class:`Arc`.

    The base holds what both share: the end points, the feed speed and the motion profile
    (a rapid's acceleration and settle). Geometry (length, points, tangents, the row of
    the compiled path-error table) is each subclass's own; no code asks which kind a
    segment is. Build a ``Line(...)`` or an ``Arc(...)``; ``Segment`` itself is not built.

    Attributes
    ----------
    start, end : tuple of float
        End points, in.
    speed : float
        Feed speed along the segment, in/s.
    rapid : bool
        A rapid (G0) move: commanded, but not contoured (no path error counted on it).
    dwell : float
        Time the command holds still at the end of the segment, s (a rapid's settle).
    accel : float
        If > 0, the command starts and ends the segment at rest with this acceleration,
        in/s^2 (a rapid's profile); otherwise it moves at constant ``speed``.
    blend_tolerance : float or None
        The program's path blending tolerance at the segment's end (G64 P), in; None: the
        machine's. Only a trajectory planner uses it.
    exact_stop : bool
        The program asks for an exact stop at the segment's end (G61, G61.1).

    Examples
    --------
    >>> from hydroservo.motion.segments import Arc, Line
    >>> line = Line((0.0, 0.0), (0.3, 0.4), 0.4)  # 0.5 in at 0.4 in/s (24 in/min)
    >>> half = Arc((1.0, 0.0), (-1.0, 0.0), 0.4, (0.0, 0.0), "ccw")  # radius 1 in
    >>> line.length, round(half.length, 4), line.motion_time
    (0.5, 3.1416, 1.25)
    """

    start: tuple[float, float]
    end: tuple[float, float]
    speed: float
    rapid: bool = field(default=False, kw_only=True)
    dwell: float = field(default=0.0, kw_only=True)
    accel: float = field(default=0.0, kw_only=True)
    blend_tolerance: float | None = field(default=None, kw_only=True)
    exact_stop: bool = field(default=False, kw_only=True)

    # The segment's code in the KIND column of the geometry table (LINE or ARC).
    geo_kind: ClassVar[int] = -1

    def __new__(cls, *args: Any, **kwargs: Any):
        if cls is Segment:
            raise TypeError(
                "Segment is the base of Line and Arc: build a Line(start, end, "
                "speed) or an Arc(start, end, speed, center, direction)"
            )
        return super().__new__(cls)

    # --- geometry: each kind's own -------------------------------------------------------
    @property
    def length(self) -> float:
        """Path length, in."""
        raise NotImplementedError

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points of the segment at some path distances from its start.

        Parameters
        ----------
        s : ndarray
            Path distances from the start, in (0 to :attr:`length`).

        Returns
        -------
        x, y : ndarray
            The points' coordinates, in, each of the shape of ``s``.

        Examples
        --------
        >>> import numpy as np
        >>> from hydroservo.motion.segments import Line
        >>> x, y = Line((0.0, 0.0), (0.3, 0.4), 0.4).point_at(np.array([0.0, 0.25, 0.5]))
        >>> x, y
        (array([0.  , 0.15, 0.3 ]), array([0. , 0.2, 0.4]))
        """
        raise NotImplementedError

    def tangent_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The direction of travel at some path distances from the start.

        Parameters
        ----------
        s : ndarray
            Path distances from the start, in (0 to :attr:`length`).

        Returns
        -------
        ux, uy : ndarray
            The unit tangent's components (no unit), each of the shape of ``s``.

        Examples
        --------
        >>> import numpy as np
        >>> from hydroservo.motion.segments import Arc
        >>> half = Arc((1.0, 0.0), (-1.0, 0.0), 0.4, (0.0, 0.0), "ccw")
        >>> ux, uy = half.tangent_at(np.array([0.0, np.pi / 2]))  # the start; the top
        >>> ux.round(6), uy.round(6)
        (array([-0., -1.]), array([1., 0.]))
        """
        raise NotImplementedError

    def tangent(self, at_end: bool) -> tuple[float, float]:
        """The direction of travel at the segment's start or its end.

        What the joins of a contour compare: the turn from one segment's end tangent to
        the next one's start tangent is a corner.

        Parameters
        ----------
        at_end : bool
            The end's direction (True) or the start's (False).

        Returns
        -------
        (float, float)
            The unit tangent ``(ux, uy)`` (no unit).

        Examples
        --------
        >>> from hydroservo.motion.segments import Line
        >>> Line((0.0, 0.0), (0.3, 0.4), 0.4).tangent(at_end=False)
        (0.6, 0.8)
        """
        raise NotImplementedError

    @property
    def own_side(self) -> float:
        """Overshoot side of the segment's own turn (``Contour.overshoot_sides``): 0 for a
        segment that does not turn, which takes its side from the joins."""
        return 0.0

    def reversal_distances(self) -> list[float]:
        """Where an axis reverses along the segment: where flat spots form.

        An axis reverses where the travel direction is parallel to the other axis: on an
        arc, where the angle about its centre is a multiple of 90 deg; never on a line.
        :meth:`Contour.reversal_points` gathers them along a contour.

        Returns
        -------
        list of float
            Path distances from the start, in, in order of travel; the segment's own ends
            excluded (empty for a line).

        Examples
        --------
        >>> from hydroservo.motion.segments import Arc
        >>> half = Arc((1.0, 0.0), (-1.0, 0.0), 0.4, (0.0, 0.0), "ccw")
        >>> half.reversal_distances()  # x reverses at the top, a quarter turn along
        [1.5707963267948966]
        """
        return []

    def chords(self) -> int:
        """How many chords stand for the segment in the command table.

        The command table (:meth:`Contour.command_table`) is interpolated linearly, so an
        arc is cut into chords that stray at most ``ARC_SAGITTA_TOLERANCE`` (1e-9 in)
        from it; a line is one chord. (A segment with a rapid's profile, ``accel`` > 0,
        is sampled in time instead.)

        Returns
        -------
        int
            The number of chords, at least 1.

        Examples
        --------
        >>> from hydroservo.motion.segments import Arc, Line
        >>> Line((0.0, 0.0), (0.3, 0.4), 0.4).chords()
        1
        >>> Arc((1.0, 0.0), (-1.0, 0.0), 0.4, (0.0, 0.0), "ccw").chords()  # radius 1 in
        35125
        """
        return 1

    def samples(self, n: int) -> np.ndarray:
        """The path distances at which to draw the segment.

        Parameters
        ----------
        n : int
            The most points to draw it with (a curve uses them all).

        Returns
        -------
        ndarray
            Path distances from the start to the end, in: ``n`` of them evenly spaced on
            an arc, the two ends on a line.

        Examples
        --------
        >>> from hydroservo.motion.segments import Line
        >>> Line((0.0, 0.0), (0.3, 0.4), 0.4).samples(100)
        array([0. , 0.5])
        """
        return np.linspace(0.0, self.length, 2)

    def geometry_row(self) -> np.ndarray:
        """The segment's row of the compiled path-error table (:attr:`Contour.geometry`).

        The compiled code that finds the path error (:mod:`hydroservo.scoring.path_error`)
        reads the segments as one float table; ``GEO`` names its columns. The segment
        fills what is its own: its kind, end points (in), length (in), speed (in/s), end
        tangents, rapid flag and, for an arc, its centre (in), radius (in), orientation,
        start angle and sweep (rad). The contour fills the columns that depend on the
        segments before it: the times T0 and T1 (s), the overshoot side SIDE and the path
        position of the start S0 (in).

        Returns
        -------
        ndarray of shape (GEO_COLUMNS,)
            The row; the columns the contour fills are 0.

        Examples
        --------
        >>> from hydroservo.motion.segments import GEO, Arc
        >>> row = Arc((1.0, 0.0), (-1.0, 0.0), 0.4, (0.0, 0.0), "ccw").geometry_row()
        >>> float(row[GEO["R"]]), float(row[GEO["SPEED"]])  # in, in/s
        (1.0, 0.4)
        """
        row = np.zeros(GEO_COLUMNS)
        row[GEO["KIND"]] = self.geo_kind
        row[GEO["SX"]], row[GEO["SY"]] = self.start
        row[GEO["EX"]], row[GEO["EY"]] = self.end
        row[GEO["LEN"]] = self.length
        row[GEO["SPEED"]] = self.speed
        row[GEO["TSX"]], row[GEO["TSY"]] = self.tangent(False)
        row[GEO["TEX"]], row[GEO["TEY"]] = self.tangent(True)
        row[GEO["RAPID"]] = 1.0 if self.rapid else 0.0
        return row

    def same_path(self, other: Segment, tolerance_in: float) -> bool:
        """Whether another segment commands the same path at the same speed.

        The same kind of segment (and an arc's direction), its end points (and an arc's
        centre) within ``tolerance_in``, its speed within ``PATH_MATCH_SPEED`` (1e-6)
        relative, and the same rapid flag, dwell and profile: how a contour written in
        other words (in mm, incremental) is recognised (:meth:`Contour.same_path`).

        Parameters
        ----------
        other : Segment
            The segment to compare with.
        tolerance_in : float
            The largest distance between corresponding points, in.

        Returns
        -------
        bool

        Examples
        --------
        >>> from hydroservo.motion.segments import Line
        >>> mm = Line((0.0, 0.0), (7.62 / 25.4, 10.16 / 25.4), 609.6 / 25.4 / 60)
        >>> Line((0.0, 0.0), (0.3, 0.4), 0.4).same_path(mm, tolerance_in=1e-5)
        True
        """
        if type(self) is not type(other) or self.rapid != other.rapid:
            return False
        if any(
            math.dist(p, q) > tolerance_in
            for p, q in zip(self._defining_points(), other._defining_points())
        ):
            return False
        return (
            abs(self.speed - other.speed) <= PATH_MATCH_SPEED * other.speed
            and abs(self.dwell - other.dwell) <= 1e-12
            and abs(self.accel - other.accel) <= 1e-12
        )

    def _defining_points(self) -> tuple[tuple[float, float], ...]:
        return (self.start, self.end)

    # --- the motion profile: the same for every kind -------------------------------------
    @property
    def motion_time(self) -> float:
        """Time the command takes along the segment: at constant speed, or (``accel`` > 0)
        from rest to rest with a trapezoidal speed profile limited to ``speed``."""
        if self.accel <= 0:
            return self.length / self.speed
        ramp = self.speed**2 / self.accel  # distance to speed up and slow down
        if self.length <= ramp:
            return 2.0 * math.sqrt(self.length / self.accel)
        return self.length / self.speed + self.speed / self.accel

    def distance_at(self, tau: np.ndarray) -> np.ndarray:
        """The path distance the command has covered some time into the segment.

        At constant ``speed``, or, for a segment with a rapid's profile (``accel`` > 0),
        along its trapezoidal speed profile from rest to rest (:attr:`motion_time`).

        Parameters
        ----------
        tau : ndarray
            Times since the command entered the segment, s (clipped to 0 ..
            :attr:`motion_time`; the dwell after it is not part of it).

        Returns
        -------
        ndarray
            Path distances from the start, in, of the shape of ``tau``.

        Examples
        --------
        >>> import numpy as np
        >>> from hydroservo.motion.segments import Line
        >>> rapid = Line((0.0, 0.0), (1.0, 0.0), 2.0, rapid=True, accel=10.0)  # in/s, in/s^2
        >>> rapid.motion_time
        0.7
        >>> rapid.distance_at(np.array([0.0, 0.1, 0.2, 0.6, 0.7]))
        array([0.  , 0.05, 0.2 , 0.95, 1.  ])
        """
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.motion_time)
        if self.accel <= 0:
            return self.speed * tau
        a, total = self.accel, self.motion_time
        v_top = min(self.speed, math.sqrt(a * self.length))
        t_ramp = v_top / a
        rise = 0.5 * a * np.minimum(tau, t_ramp) ** 2
        cruise = v_top * np.clip(tau - t_ramp, 0.0, total - 2 * t_ramp)
        fall_t = np.clip(tau - (total - t_ramp), 0.0, t_ramp)
        fall = v_top * fall_t - 0.5 * a * fall_t**2
        return np.minimum(rise + cruise + fall, self.length)


@dataclass(frozen=True)
class Line(Segment):
    """A straight segment from ``start`` to ``end`` (a rapid when ``rapid=True``)."""

    geo_kind: ClassVar[int] = LINE

    @property
    def length(self) -> float:
        """Path length, in."""
        return math.dist(self.start, self.end)

    def tangent(self, at_end: bool) -> tuple[float, float]:
        """Unit travel direction (the same at both ends)."""
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        n = math.hypot(dx, dy)
        return (dx / n, dy / n)

    def tangent_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit travel directions at path distances ``s`` (constant along a line)."""
        ux, uy = self.tangent(False)
        shape = np.shape(s)
        return np.full(shape, ux), np.full(shape, uy)

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points at path distance ``s`` (array, 0..length) from the start."""
        ux, uy = self.tangent(False)
        return self.start[0] + ux * s, self.start[1] + uy * s


@dataclass(frozen=True)
class Arc(Segment):
    """A circular arc about ``center`` from ``start`` to ``end``, in ``direction``
    (``"cw"`` or ``"ccw"``); an arc whose end is its start is a full circle.

    Attributes
    ----------
    center : tuple of float
        Arc centre, in.
    direction : {"cw", "ccw"}
        Direction of travel.
    """

    center: tuple[float, float]
    direction: Literal["cw", "ccw"]

    geo_kind: ClassVar[int] = ARC

    def __post_init__(self):
        if self.direction not in ("cw", "ccw"):
            raise ValueError(f"Arc direction must be 'cw' or 'ccw', got {self.direction!r}")

    @property
    def orient(self) -> float:
        """+1 for a counter-clockwise arc, -1 for clockwise."""
        return 1.0 if self.direction == "ccw" else -1.0

    @property
    def radius(self) -> float:
        """Arc radius, in."""
        return math.dist(self.start, self.center)

    @property
    def start_angle(self) -> float:
        """Polar angle of the arc start about its centre."""
        return math.atan2(self.start[1] - self.center[1], self.start[0] - self.center[0])

    @property
    def sweep(self) -> float:
        """Angle swept by the arc (positive, up to 2 pi; a closed arc sweeps 2 pi)."""
        end_angle = math.atan2(self.end[1] - self.center[1], self.end[0] - self.center[0])
        sweep = ((end_angle - self.start_angle) * self.orient) % (2 * math.pi)
        return sweep if sweep > 1e-12 else 2 * math.pi

    @property
    def length(self) -> float:
        """Path length, in."""
        return self.radius * self.sweep

    def tangent(self, at_end: bool) -> tuple[float, float]:
        """Unit travel direction at the start or the end."""
        px, py = self.end if at_end else self.start
        rx, ry = px - self.center[0], py - self.center[1]
        r = math.hypot(rx, ry)
        return (-self.orient * ry / r, self.orient * rx / r)

    def tangent_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit travel directions at path distances ``s`` (array, 0..length)."""
        angle = self.start_angle + self.orient * np.asarray(s, dtype=float) / self.radius
        return -self.orient * np.sin(angle), self.orient * np.cos(angle)

    def point_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points at path distance ``s`` (array, 0..length) from the start."""
        angle = self.start_angle + self.orient * s / self.radius
        return (
            self.center[0] + self.radius * np.cos(angle),
            self.center[1] + self.radius * np.sin(angle),
        )

    @property
    def own_side(self) -> float:
        """An arc turns all along: its overshoot is outside its own turn."""
        return -self.orient

    def reversal_distances(self) -> list[float]:
        """Path distances from the start (in) where an axis reverses: where the tangent is
        parallel to the other axis, i.e. the position angle is a multiple of pi/2."""
        a0, orient = self.start_angle, self.orient
        k0 = math.floor(a0 / (math.pi / 2)) if orient > 0 else math.ceil(a0 / (math.pi / 2))
        distances = []
        for step in range(0, 9):
            delta = ((k0 + orient * step) * math.pi / 2 - a0) * orient
            if 1e-9 < delta < self.sweep - 1e-9:
                distances.append(self.radius * delta)
        return distances

    def chords(self) -> int:
        """Chords within ``ARC_SAGITTA_TOLERANCE`` of the arc in the command table."""
        max_angle = math.sqrt(8 * ARC_SAGITTA_TOLERANCE / self.radius)
        return max(1, math.ceil(self.sweep / max_angle))

    def samples(self, n: int) -> np.ndarray:
        """``n`` path distances from the start to the end."""
        return np.linspace(0.0, self.length, n)

    def geometry_row(self) -> np.ndarray:
        row = super().geometry_row()
        row[GEO["CX"]], row[GEO["CY"]] = self.center
        row[GEO["R"]] = self.radius
        row[GEO["ORIENT"]] = self.orient
        row[GEO["A0"]] = self.start_angle
        row[GEO["SWEEP"]] = self.sweep
        return row

    def _defining_points(self) -> tuple[tuple[float, float], ...]:
        return (self.start, self.end, self.center)

    def same_path(self, other: Segment, tolerance_in: float) -> bool:
        return super().same_path(other, tolerance_in) and self.direction == other.direction
