"""The trajectory planner: command the motion as a CNC does, within the machine's limits.

:func:`plan` turns a contour into a timed command (:class:`~hydroservo.motion.command.CommandTable`)
whose per-axis velocity, acceleration and jerk stay within the limits and whose path stays
within a tolerance of the programmed one.

The method, time-optimal within the limits (issue 25; :func:`plan`'s notes, and
docs/design/planner-25.md):

1. The path: the program's corners blended within the tolerance (G64 P) and its curvature
   steps smoothed, by curvature-continuous quintic pieces
   (:mod:`hydroservo.motion.blended_path`); sharp at exact stops, rapids and dwells.
2. The limits along it: each piece's speed limit (the feed times the override, a rapid's
   velocity, the axis velocities on the tangent, the centripetal and curvature-rate
   limits) and the path acceleration and jerk that keep every axis within its own
   (:mod:`hydroservo.motion.path_limits`).
3. The fastest jerk-limited speed profile over the whole path (look-ahead to its end),
   from rest to rest (:mod:`hydroservo.motion.speed_profile`): ruckig's time-optimal
   motion on a straight move; sampled exactly every h <= 1 ms.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hydroservo.errors import InputError, Notice
from hydroservo.io import limits as run_limits
from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour, build_contour
from hydroservo.motion.plan_chain import build_chain, segment_tolerances
from hydroservo.motion.segments import Line

__all__ = [
    "MOTION_LIMIT_BOUNDS",
    "MotionLimits",
    "PlannedCommand",
    "plan",
    "planned_command",
    "with_lead_out",
    "DEFAULT_TOLERANCE",
    "FEED_OVERRIDE_RANGE",
    "RAPID_OVERRIDE_RANGE",
    "segment_tolerances",
    "table_extremes",
]

# Path blending tolerance when neither the call nor the machine gives one, in.
DEFAULT_TOLERANCE = 0.001
# Largest command-table spacing, s.
DEFAULT_SPACING = 1e-3
# Lead-out planned past the end for a simulation (s at the last feed; evaluate's own).
LEAD_OUT_S = 0.7
# The largest motion limits an option may set (a value, its unit): far beyond any machine.
MOTION_LIMIT_BOUNDS = {
    "velocity": (1e4, "in/s"),
    "acceleration": (1e7, "in/s^2"),
    "jerk": (1e10, "in/s^3"),
    "tolerance": (1.0, "in"),
}
# The planner checks its own table: a limit exceeded by more than this share (the issue's
# 0.5 %; the table keeps them to rounding) stops the plan at the joins near it, up to
# RECHECKS times.
LIMIT_SLACK = 0.002
RECHECKS = 3
# Points of a plan's plot at most (a longer plan is drawn from every n-th point).
PLOT_POINTS = 50_000
# The operator's overrides a plan takes (shares of the programmed feed, of the rapid
# velocity), as a CNC's: feed 1 % to 200 %, rapid 1 % to 100 %.
FEED_OVERRIDE_RANGE = (0.01, 2.0)
RAPID_OVERRIDE_RANGE = (0.01, 1.0)
# Peak memory of a plan per sample of its time grid, bytes (tracemalloc: 179 on a 44 s and
# on a 176 s zig-zag of 100 and 400 lines, its blends included; a margin above).
BYTES_PER_PLAN_SAMPLE = 250.0


@dataclass(frozen=True)
class MotionLimits:
    """Per-axis motion limits (x, y) and the path blending tolerance.

    Attributes
    ----------
    velocity : (float, float)
        Largest axis velocity, in/s (inf: none; then rapids move at their own speed).
    acceleration : (float, float)
        Largest axis acceleration, in/s^2.
    jerk : (float, float)
        Largest axis jerk, in/s^3.
    tolerance : float
        Largest distance of the command from the programmed path at a blend, in (G64 P).
    feed : (float, float)
        Largest axis velocity on a feed move, in/s (a CNC's cutting-feed limit; inf: the
        velocity limit). Rapids move at ``velocity`` (the rapid traverse rate).
    """

    velocity: tuple[float, float] = (math.inf, math.inf)
    acceleration: tuple[float, float] = (math.inf, math.inf)
    jerk: tuple[float, float] = (math.inf, math.inf)
    tolerance: float = DEFAULT_TOLERANCE
    feed: tuple[float, float] = (math.inf, math.inf)

    def __post_init__(self):
        for name in ("velocity", "acceleration", "jerk", "feed"):
            value = tuple(float(v) for v in np.broadcast_to(getattr(self, name), (2,)))
            if not all(v > 0 and not math.isnan(v) for v in value):
                raise InputError(f"motion limits: {name} must be positive numbers, got {value}")
            object.__setattr__(self, name, value)
        for name in ("acceleration", "jerk"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise InputError(
                    f"motion limits: the planner needs a finite {name} limit on both axes"
                )
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise InputError(
                f"motion limits: tolerance must be a positive number, got {self.tolerance}"
            )

    @classmethod
    def from_machine(cls, machine, **overrides: Any) -> MotionLimits | None:
        """Read the limits a machine gives (its ``max_*`` and ``blend_tolerance_in`` keys).

        Parameters
        ----------
        machine : Machine
            The machine (both axes' values).
        **overrides
            ``velocity`` (in/s), ``acceleration`` (in/s²), ``jerk`` (in/s³) and
            ``tolerance`` (in) to use instead of the machine's, on both axes; None: the
            machine's.

        Returns
        -------
        MotionLimits or None
            The limits; None when, after the overrides, no acceleration or jerk limit is
            given (a machine without motion limits is commanded as programmed).
        """
        keys = {
            "feed": "max_feed_in_per_s",
            "velocity": "max_velocity_in_per_s",
            "acceleration": "max_acceleration_in_per_s2",
            "jerk": "max_jerk_in_per_s3",
        }
        values: dict[str, Any] = {}
        for name, key in keys.items():
            given = overrides.get(name)
            if given is not None:
                values[name] = given
                continue
            axes = [getattr(axis, key, None) for axis in machine.axes]
            if all(v is None for v in axes):
                continue
            if any(v is None for v in axes):
                raise InputError(
                    f"machine {machine.name}: key '{key}': given for one axis only; "
                    "give it for both"
                )
            values[name] = tuple(axes)
        if "acceleration" not in values or "jerk" not in values:
            return None
        tolerance = overrides.get("tolerance")
        if tolerance is None:
            tols = [t for t in (machine.x.blend_tolerance_in, machine.y.blend_tolerance_in) if t]
            tolerance = min(tols) if tols else DEFAULT_TOLERANCE
        return cls(tolerance=tolerance, **values)

    def to_dict(self) -> dict[str, Any]:
        """The limits as plain numbers.

        Returns
        -------
        dict
            ``max_velocity_in_per_s``, ``max_acceleration_in_per_s2``,
            ``max_jerk_in_per_s3`` (per axis; no limit as None) and ``tolerance_in``.
        """

        from hydroservo.io.files import json_ready

        return {
            "max_velocity_in_per_s": [json_ready(float(v)) for v in self.velocity],
            "max_feed_in_per_s": [json_ready(float(v)) for v in self.feed],
            "max_acceleration_in_per_s2": list(self.acceleration),
            "max_jerk_in_per_s3": list(self.jerk),
            "tolerance_in": self.tolerance,
        }


def _planned_what(contour: Contour, limits: MotionLimits) -> str:
    """The plan named in a message: the program and the limits it is planned within."""
    name = getattr(contour, "source", "") or f"contour {contour.name}"

    def pair(values) -> str:
        return "/".join(f"{v:g}" for v in values)

    return (
        f"{name} planned within velocity {pair(limits.velocity)} in/s, acceleration "
        f"{pair(limits.acceleration)} in/s^2, jerk {pair(limits.jerk)} in/s^3"
    )


# --- the result ----------------------------------------------------------------------------


def _differences(t, x):
    """Finite-difference velocity, acceleration and jerk of x on the grid t."""
    v = np.diff(x) / np.diff(t)
    tv = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v) / np.diff(tv)
    ta = 0.5 * (tv[1:] + tv[:-1])
    j = np.diff(a) / np.diff(ta)
    return v, a, j


def table_extremes(table: CommandTable) -> dict[str, list[float]]:
    """Largest per-axis |velocity|, |acceleration| and |jerk| of a command table, from its
    finite differences (in/s, in/s^2, in/s^3; x then y)."""
    out: dict[str, list[float]] = {"velocity": [], "acceleration": [], "jerk": []}
    for values in (table.xc, table.yc):
        for name, d in zip(out, _differences(table.t, values)):
            out[name].append(float(np.max(np.abs(d))) if d.size else 0.0)
    return out


@dataclass(frozen=True)
class PlannedCommand:
    """A planned command: the timed positions of both axes and what they reach.

    Attributes
    ----------
    contour : Contour
        The programmed path.
    limits : MotionLimits
        The limits it was planned within.
    exact_stop : bool
        Whether it stops at every corner (G61).
    t, xc, yc : ndarray
        The command on its own time grid (spacing ``spacing``, <= 1 ms).
    spacing : float
        Time step of the grid, s.
    deviation : ndarray
        Distance of each command point from the programmed path, in.
    corner_times : ndarray
        Times at which the command passes each corner (blended or stopped), s.
    notices : tuple of str
        What the planner changed of the program (a feed clamped to an axis limit).
    segment_starts : ndarray
        Time at which the command starts along each segment, s (0 for the first): at a
        join where the plan stops (at a rapid, an exact stop, a dwell), the moment it moves
        off the join, after any dwell; at a blended join, when it passes the blend's middle.
    path_position : ndarray
        Arc length along the blended path at each point of the grid, in.
    binding : ndarray of int
        What limits the speed at each point of the grid: a code of
        :data:`~hydroservo.motion.speed_profile.BINDING_NAMES`.
    feed_override, rapid_override : float
        The overrides planned with (shares of the feed and of the rapid velocity).
    jerk_limited : bool
        Whether the jerk was limited.
    end_time : float
        When the command reaches the program's end, s (the table goes on a step or two,
        held there; NaN: the table's last time).
    stop_positions : ndarray
        Arc length along the blended path of each stop inside it (an exact stop, a corner
        stopped at, a rapid's end, a dwell), in.
    """

    contour: Contour
    limits: MotionLimits
    exact_stop: bool
    t: np.ndarray
    xc: np.ndarray
    yc: np.ndarray
    spacing: float
    deviation: np.ndarray
    corner_times: np.ndarray
    notices: tuple[str, ...] = ()
    segment_starts: np.ndarray = field(default_factory=lambda: np.zeros(1))
    path_position: np.ndarray = field(default_factory=lambda: np.zeros(0))
    binding: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    feed_override: float = 1.0
    rapid_override: float = 1.0
    jerk_limited: bool = True
    end_time: float = math.nan
    stop_positions: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def cycle_time(self) -> float:
        """Time from the start to the stop at the program's end, s."""
        return float(self.end_time) if math.isfinite(self.end_time) else float(self.t[-1])

    @property
    def max_deviation(self) -> float:
        """Largest distance of the command from the programmed path, in."""
        return float(np.max(self.deviation))

    def to_command_table(self, max_spacing_s: float = DEFAULT_SPACING) -> CommandTable:
        """The command as a table for ``--command`` or ``evaluate(command=...)``.

        Parameters
        ----------
        max_spacing_s : float
            The most time between two rows, s: every m-th point of the plan's grid, the end
            held so that the last row is on the grid (a finer spacing plans again).

        Returns
        -------
        CommandTable
            The timed command (s, in).
        """
        if not (math.isfinite(max_spacing_s) and max_spacing_s > 0):
            raise InputError(f"max_spacing_s: must be a positive number, got {max_spacing_s}")
        if max_spacing_s < self.spacing * (1 - 1e-9):
            finer = plan(
                self.contour,
                self.limits,
                exact_stop=self.exact_stop,
                h=max_spacing_s,
                feed_override=self.feed_override,
                rapid_override=self.rapid_override,
                jerk_limited=self.jerk_limited,
            )
            return finer.to_command_table(max_spacing_s)
        m = max(1, math.floor(max_spacing_s / self.spacing * (1 + 1e-9)))
        n = self.t.size
        extra = (-(n - 1)) % m
        xc = np.concatenate([self.xc, np.full(extra, self.xc[-1])])[::m]
        yc = np.concatenate([self.yc, np.full(extra, self.yc[-1])])[::m]
        t = self.spacing * m * np.arange(xc.size)
        return CommandTable(t, xc, yc)

    @property
    def extremes(self) -> dict[str, list[float]]:
        """Largest per-axis velocity, acceleration and jerk of the 1 ms table."""
        return table_extremes(self.to_command_table())

    def to_dict(self) -> dict[str, Any]:
        """The plan's numbers, JSON-ready (``hydroservo plan --json``).

        Returns
        -------
        dict
            Cycle time (s), the largest velocity, acceleration and jerk per axis, the
            largest deviation from the path (in) and the largest tolerance in effect (in:
            the limits' or a program's G64 P), corners, the limits and the notices.
        """
        ext = self.extremes
        return {
            "contour": self.contour.name,
            "cycle_time_s": self.cycle_time,
            "max_velocity_in_per_s": ext["velocity"],
            "max_acceleration_in_per_s2": ext["acceleration"],
            "max_jerk_in_per_s3": ext["jerk"],
            "max_deviation_in": self.max_deviation,
            "max_tolerance_in": float(np.max(segment_tolerances(self.contour, self.limits))),
            "corners": int(self.corner_times.size),
            "exact_stop": self.exact_stop,
            "limits": self.limits.to_dict(),
            "notices": [*self.contour.notices, *self.notices],  # the program's, the plan's
            "feed_override": self.feed_override,
            "rapid_override": self.rapid_override,
            "jerk_limited": self.jerk_limited,
            "binding_shares": self.binding_shares(),
        }

    def binding_shares(self) -> dict[str, float]:
        """The share of the cycle time each limit binds.

        Returns
        -------
        dict
            Per limit that binds somewhere (``speed_profile.BINDING_NAMES``): the share of
            the table's points at which it binds (the shares sum to 1).
        """
        from hydroservo.motion.speed_profile import BINDING_NAMES

        if self.binding.size == 0:
            return {}
        counts = np.bincount(self.binding, minlength=len(BINDING_NAMES))
        return {name: float(c / self.binding.size) for name, c in zip(BINDING_NAMES, counts) if c}

    def plot(self, path=None, *, ax=None):
        """Plot the speed along the path coloured by the limit that binds, and the path.

        Parameters
        ----------
        path : str or Path, optional
            Write the figure here (format by suffix).
        ax : sequence of two matplotlib Axes, optional
            Draw here (else on a new figure): the speed, then the path in the plane.

        Returns
        -------
        plots.Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.io.units import current_report_units
        from hydroservo.motion.speed_profile import BINDING_NAMES

        shown = current_report_units()  # in/min, or mm/min
        fig, (speed_ax, plane) = figure_and_axes(
            ax, (1, 2), (11, 4), gridspec_kw={"width_ratios": [2.2, 1]}
        )
        size = shown.length
        speed = np.hypot(np.diff(self.xc), np.diff(self.yc)) / self.spacing * size * 60.0
        along = 0.5 * (self.path_position[1:] + self.path_position[:-1]) * size
        binding = self.binding[:-1] if self.binding.size else np.zeros(speed.size, dtype=int)
        x, y = self.xc[:-1], self.yc[:-1]
        every = max(1, speed.size // PLOT_POINTS)  # a long plan drawn from every n-th point
        speed, along, binding, x, y = (q[::every] for q in (speed, along, binding, x, y))
        colours = {
            "feed": "tab:blue",
            "axis velocity": "tab:cyan",
            "centripetal acceleration": "tab:red",
            "curvature rate (jerk)": "tab:purple",
            "rapid": "tab:gray",
            "acceleration": "tab:orange",
            "jerk": "tab:green",
            "stop": "black",
        }
        artists = []
        for code, name in enumerate(BINDING_NAMES):
            mask = binding == code
            if not mask.any():
                continue
            shown_speed = np.where(mask, speed, np.nan)  # gaps where another binds
            artists += speed_ax.plot(along, shown_speed, lw=1.6, color=colours[name], label=name)
            colour = colours[name]
            artists.append(plane.scatter(x[mask] * size, y[mask] * size, s=1.0, color=colour))
        # where it comes to rest inside the path (a stop at a corner, a rapid, a dwell)
        rest = _stops_along(self)
        if rest.size:
            artists.append(
                speed_ax.scatter(
                    self.path_position[rest] * size,
                    np.zeros(rest.size),
                    marker="v",
                    s=28,
                    color="black",
                    zorder=3,
                    label="stop" if "stop" not in binding_names(binding) else None,
                )
            )
            artists.append(
                plane.scatter(self.xc[rest] * size, self.yc[rest] * size, marker="v", s=28,
                              color="black", zorder=3)
            )  # fmt: skip
        speed_ax.set_xlabel(f"along the path, {shown.length_label}")
        speed_ax.set_ylabel(f"path speed, {shown.speed_label('min')}")
        speed_ax.set_title(
            f"{self.contour.name}: {self.cycle_time:.3f} s, coloured by the limit that binds",
            fontsize="medium",
        )
        speed_ax.legend(loc="best", fontsize="small")
        speed_ax.set_ylim(bottom=0.0)
        plane.set_aspect("equal", adjustable="datalim")
        plane.set_xlabel(f"x, {shown.length_label}")
        plane.set_ylabel(f"y, {shown.length_label}")
        plane.set_title("the path, same colours", fontsize="medium")
        return finish(fig, [speed_ax, plane], artists, path=path, own=ax is None)


def plan(
    contour: Contour,
    limits: MotionLimits,
    tolerance: float | None = None,
    exact_stop: bool = False,
    h: float = DEFAULT_SPACING,
    *,
    feed_override: float = 1.0,
    rapid_override: float = 1.0,
    jerk_limited: bool = True,
) -> PlannedCommand:
    """Plan the time-optimal, jerk-limited motion along a contour within per-axis limits.

    Parameters
    ----------
    contour : Contour
        The programmed path (feeds, arcs, rapids, dwells).
    limits : MotionLimits
        Per-axis velocity, acceleration and jerk limits and the blending tolerance.
    tolerance : float, optional
        Blending tolerance, in (overrides ``limits.tolerance``). A segment's own
        ``blend_tolerance`` (the program's G64 P) overrides both at its end.
    exact_stop : bool
        Stop at every corner (G61) instead of blending it; a segment's ``exact_stop``
        (the program's G61/G61.1) stops at its end.
    h : float
        The time step of the plan's grid, s (at most 1 ms; a coarser table:
        ``to_command_table(max_spacing_s)``).
    feed_override : float
        The operator's feed override, a share of the programmed feeds (1: 100 %), from
        ``FEED_OVERRIDE_RANGE``; the axes' feed limits still hold.
    rapid_override : float
        The rapid override, a share of the rapid velocities, from ``RAPID_OVERRIDE_RANGE``.
    jerk_limited : bool
        Limit the jerk (the default). False plans within velocity and acceleration only,
        to show what the jerk limit costs (TOPP-RA's problem).

    Returns
    -------
    PlannedCommand

    Notes
    -----
    The method (:mod:`hydroservo.motion.blended_path`, :mod:`~hydroservo.motion.path_limits`,
    :mod:`~hydroservo.motion.speed_profile`): the program's corners are blended within the
    tolerance and its curvature steps smoothed by curvature-continuous pieces; each piece
    gets the speed limit, path acceleration and jerk that keep every axis within its
    limits; the fastest jerk-limited speed profile over the pieces, from rest to rest and
    at rest at exact stops, rapids and dwells, is sampled every ``h`` along the path. A
    feed that an axis cannot reach is clamped to that axis's limit and said once (a
    :class:`~hydroservo.errors.Notice`).
    """
    if tolerance is not None:
        limits = replace(limits, tolerance=tolerance)
    if not (math.isfinite(h) and 0 < h <= DEFAULT_SPACING * (1 + 1e-9)):
        raise InputError(
            f"planner: time step must be a positive number up to {DEFAULT_SPACING:g} s, got {h}"
        )
    for name, value, (low, high) in (
        ("feed override", feed_override, FEED_OVERRIDE_RANGE),
        ("rapid override", rapid_override, RAPID_OVERRIDE_RANGE),
    ):
        if not (math.isfinite(value) and low <= value <= high):
            raise InputError(
                f"planner: {name} must be from {low:.0%} to {high:.0%}, got {value:.4g}"
            )
    what = _planned_what(contour, limits)
    jerk = limits.jerk if jerk_limited else (math.inf, math.inf)
    stops_at = np.zeros(max(len(contour.segments) - 1, 0), dtype=bool)
    for attempt in range(RECHECKS + 1):
        chain = build_chain(
            contour,
            limits,
            exact_stop=exact_stop,
            feed_override=feed_override,
            rapid_override=rapid_override,
            jerk=jerk,
            grid=h,
            stops_at=stops_at,
        )
        profile = chain.profile
        run_limits.check_motion_time(
            profile.duration, what, advice="check the program's feeds and the limits"
        )
        run_limits.check_samples(math.ceil(profile.duration / h) + 2, BYTES_PER_PLAN_SAMPLE, what)
        t, s, speed, acceleration, phase = profile.sample(h)
        del speed, acceleration  # the table is the positions
        xc, yc = chain.positions(s)
        # the written table's own divided differences, the planner's check of itself: a
        # join near a point that leaves a limit is stopped at, and the plan made again
        ratios = _ratios(xc, yc, h, limits, jerk_limited)
        over = ratios > 1.0 + LIMIT_SLACK
        joins = chain.joins_near(s[over]) if over.any() else np.zeros(0, dtype=np.int64)
        joins = joins[~stops_at[joins]] if joins.size else joins
        if not over.any() or attempt == RECHECKS or joins.size == 0:
            break
        stops_at = stops_at.copy()
        stops_at[joins] = True
    if over.any():
        warnings.warn(
            f"planner: {contour.name}: the command leaves its limits by up to "
            f"{100.0 * (float(ratios.max()) - 1.0):.3g} % near "
            f"{s[over][0]:.4g} in along the path",
            Notice,
            stacklevel=2,
        )
    deviation = chain.deviations(xc, yc, s)
    if chain.beyond_tolerance(deviation, s):
        warnings.warn(
            f"planner: {contour.name}: the command leaves the blending tolerance "
            f"(deviation {deviation.max():.3g} in)",
            Notice,
            stacklevel=2,
        )
    notices = chain.notices
    for message in notices:
        warnings.warn(message, Notice, stacklevel=2)
    return PlannedCommand(
        contour=contour,
        limits=limits,
        exact_stop=exact_stop,
        t=t,
        xc=xc,
        yc=yc,
        spacing=h,
        deviation=deviation,
        corner_times=chain.corner_times(),
        notices=tuple(notices),
        segment_starts=chain.segment_starts(),
        path_position=s,
        binding=profile.binding[phase].astype(np.int8),
        feed_override=feed_override,
        rapid_override=rapid_override,
        jerk_limited=jerk_limited,
        end_time=profile.duration,
        stop_positions=_stop_positions(profile),
    )


def _stop_positions(profile) -> np.ndarray:
    """The path positions of the profile's stops inside the path (its holds at rest), in."""
    from hydroservo.motion.speed_profile import BINDING_NAMES

    _, s0, _ = profile.phase_starts()
    held = profile.binding == BINDING_NAMES.index("stop")
    return np.unique(s0[:-1][held])


def binding_names(binding: np.ndarray) -> set[str]:
    """The names of the limits that bind somewhere in ``binding`` (codes)."""
    from hydroservo.motion.speed_profile import BINDING_NAMES

    return {BINDING_NAMES[int(c)] for c in np.unique(binding)}


def _stops_along(planned: PlannedCommand) -> np.ndarray:
    """The table's points where the command is at rest inside the path (a stop at a
    corner, at a rapid's end, a dwell): the first point at or past each stop's position."""
    stops = np.asarray(planned.stop_positions, dtype=float)
    if stops.size == 0 or planned.path_position.size == 0:
        return np.zeros(0, dtype=np.int64)
    k = np.searchsorted(planned.path_position, stops - 1e-12)
    return np.unique(np.clip(k, 0, planned.path_position.size - 1))


def _ratios(xc, yc, h: float, limits: MotionLimits, jerk_limited: bool) -> np.ndarray:
    """Per point of the table, the largest per-axis |v|, |a| (and |j|) by divided
    differences over its limit (a difference counted at each point it spans)."""
    out = np.zeros(xc.size)
    orders = (1, 2, 3) if jerk_limited else (1, 2)
    for values, axis in ((xc, 0), (yc, 1)):
        for order, name in zip(orders, ("velocity", "acceleration", "jerk")):
            ratio = np.abs(np.diff(values, order)) / h**order / getattr(limits, name)[axis]
            for shift in range(order + 1):
                out[shift : shift + ratio.size] = np.maximum(out[shift : shift + ratio.size], ratio)
    return out


def with_lead_out(contour: Contour, seconds: float = LEAD_OUT_S) -> Contour:
    """The contour and a straight lead-out along its last tangent, ``seconds`` long at the
    last feed (the contour's own command goes on so past its end: a simulation sees the
    tool cross the end instead of creeping up to a command stopped there)."""
    last = contour.segments[-1]
    ux, uy = last.tangent(True)
    length = last.speed * seconds
    end = (last.end[0] + ux * length, last.end[1] + uy * length)
    return build_contour(
        contour.source or contour.name,
        [*contour.segments, Line(last.end, end, last.speed)],
        notices=contour.notices,
        name=contour.name,
        description=contour.description,
        peaks=contour.peaks,
    )


def planned_command(
    contour: Contour, machine, max_spacing_s: float = DEFAULT_SPACING, lead_out: bool = True
) -> CommandTable | None:
    """The planned command table of a contour on a machine, or None when the machine has no
    motion limits (then the contour is commanded as programmed). The hook for a simulation
    that commands the motion like a CNC: ``Simulation.run(design, command=...)``.

    Parameters
    ----------
    contour : Contour
    machine : Machine
    max_spacing_s : float
        Largest spacing of the table's rows, s.
    lead_out : bool
        Plan through the end along the last tangent (:func:`with_lead_out`), as the
        contour's own command goes on, so that the simulated tool crosses the end.

    Returns
    -------
    CommandTable or None
    """
    limits = MotionLimits.from_machine(machine)
    if limits is None:
        return None
    path = with_lead_out(contour) if lead_out else contour
    return plan(path, limits).to_command_table(max_spacing_s)
