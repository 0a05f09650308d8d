"""The trajectory planner: command the motion as a CNC does, within the machine's limits.

:func:`plan` turns a contour into a timed command (:class:`~hydroservo.motion.command.CommandTable`)
whose per-axis velocity, acceleration and jerk stay within the limits and whose path stays
within a tolerance of the programmed one.

The method (FIR-filter interpolation, as in Tajima & Sencer's kinematic corner smoothing):

1. The programmed path is sampled by arc length. Each sample gets a speed limit: the
   feed (a rapid: the largest axis velocity), the per-axis velocity projected on the
   tangent, on arcs the centripetal limit sqrt(a_max R) and the filter's arc-error limit,
   and at each corner a speed whose velocity step the filters round within the tolerance
   (or zero, an exact stop with a hold, for ``exact_stop``/G61 and at rapids).
2. Backward and forward passes over the whole path (look-ahead: short segments keep the
   feed) give the fastest speed profile with per-axis acceleration (the tangential part
   projected on each axis plus the centripetal v^2/R) within the limits.
3. The profile is integrated to time and sampled every h <= 1 ms, then filtered twice by
   moving averages of length T = 2 max(a_max / j_max): the first turns each corner's
   velocity step into an acceleration pulse (the blend), the second bounds the jerk by
   2 max|a| / T <= j_max. Moving averages never raise the largest velocity or
   acceleration, so the limits hold on the written table's finite differences.
4. The table's deviation from the programmed path and its acceleration are measured; where
   either exceeds its bound, the speed there is lowered and the plan redone.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numba import njit

from hydroservo.errors import InputError, Notice
from hydroservo.io import limits as run_limits
from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour, build_contour
from hydroservo.motion.segments import Arc, Line

__all__ = [
    "MOTION_LIMIT_BOUNDS",
    "MotionLimits",
    "PlannedCommand",
    "plan",
    "planned_command",
    "with_lead_out",
    "DEFAULT_TOLERANCE",
]

# Path blending tolerance when neither the call nor the machine gives one, in.
DEFAULT_TOLERANCE = 0.001
# Largest command-table spacing, s.
DEFAULT_SPACING = 1e-3
# Path samples: about this many along the whole path, at least MIN_SAMPLES per segment.
PATH_SAMPLES = 100_000
MIN_SAMPLES = 8
# Share of the tolerance the corner and arc limits aim at (the rest is margin).
TOLERANCE_SHARE = 0.8
# Lead-out planned past the end for a simulation (s at the last feed; evaluate's own).
LEAD_OUT_S = 0.7
# Passes of measure-and-slow-down at most.
MAX_PASSES = 8
# A join turns (is a corner) when its tangents differ by more than this.
CORNER_TURN = 1e-9
# The largest motion limits an option may set (a value, its unit): far beyond any machine.
MOTION_LIMIT_BOUNDS = {
    "velocity": (1e4, "in/s"),
    "acceleration": (1e7, "in/s^2"),
    "jerk": (1e10, "in/s^3"),
    "tolerance": (1.0, "in"),
}
# Peak memory of a plan per sample of its time grid, bytes (tracemalloc: 311 on a 50 s
# program, its 1e5 path samples included).
BYTES_PER_PLAN_SAMPLE = 400.0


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
    """

    velocity: tuple[float, float] = (math.inf, math.inf)
    acceleration: tuple[float, float] = (math.inf, math.inf)
    jerk: tuple[float, float] = (math.inf, math.inf)
    tolerance: float = DEFAULT_TOLERANCE

    def __post_init__(self):
        for name in ("velocity", "acceleration", "jerk"):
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
            axes = [getattr(axis, key) for axis in machine.axes]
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
            "max_acceleration_in_per_s2": list(self.acceleration),
            "max_jerk_in_per_s3": list(self.jerk),
            "tolerance_in": self.tolerance,
        }


# --- the path ------------------------------------------------------------------------------


@dataclass
class _Path:
    """The programmed path sampled by arc length."""

    s: np.ndarray  # sample positions, in (n)
    seg: np.ndarray  # segment of each interval (n - 1)
    # per interval (n - 1): |tangent| and |normal| components, curvature
    tx: np.ndarray
    ty: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    kappa: np.ndarray
    starts: np.ndarray  # path position of each segment's start (m + 1, the end last)
    join: np.ndarray  # sample index of each segment's start (m + 1)


def _sample_path(contour: Contour) -> _Path:
    segments = contour.segments
    lengths = np.array([seg.length for seg in segments])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    ds = starts[-1] / PATH_SAMPLES
    s_parts, seg_parts, t_parts, k_parts, join = [], [], [], [], [0]
    for i, seg in enumerate(segments):
        n = max(MIN_SAMPLES, math.ceil(seg.length / ds))
        local = np.linspace(0.0, seg.length, n + 1)
        s_parts.append(starts[i] + local[1:])
        mid = 0.5 * (local[1:] + local[:-1])
        tx, ty = seg.tangent_at(mid)
        t_parts.append(np.column_stack([tx, ty]))
        k_parts.append(np.full(n, 1.0 / seg.radius if isinstance(seg, Arc) else 0.0))
        seg_parts.append(np.full(n, i))
        join.append(join[-1] + n)
    t = np.concatenate(t_parts)
    return _Path(
        s=np.concatenate([[0.0], *s_parts]),
        seg=np.concatenate(seg_parts),
        tx=np.abs(t[:, 0]),
        ty=np.abs(t[:, 1]),
        nx=np.abs(t[:, 1]),
        ny=np.abs(t[:, 0]),
        kappa=np.concatenate(k_parts),
        starts=starts,
        join=np.array(join),
    )


def _positions(contour: Contour, path: _Path, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points of the programmed path at (sorted) path positions ``s``."""
    x, y = np.empty_like(s), np.empty_like(s)
    bounds = np.searchsorted(s, path.starts[1:-1], side="left")
    edges = np.concatenate([[0], bounds, [s.size]])
    for i, seg in enumerate(contour.segments):
        lo, hi = edges[i], edges[i + 1]
        if hi > lo:
            local = np.clip(s[lo:hi] - path.starts[i], 0.0, seg.length)
            x[lo:hi], y[lo:hi] = seg.point_at(local)
    return x, y


# --- the speed profile ---------------------------------------------------------------------


@njit(cache=True)
def _tangential_limit(k, v, tx, ty, nx, ny, kappa, ax, ay):
    """Largest tangential acceleration in interval k at speed v (per-axis budget)."""
    best = np.inf
    centripetal = v * v * kappa[k]
    if tx[k] > 1e-9:
        best = min(best, (ax - centripetal * nx[k]) / tx[k])
    if ty[k] > 1e-9:
        best = min(best, (ay - centripetal * ny[k]) / ty[k])
    return max(best, 0.0)


@njit(cache=True)
def _passes(s, vlim, tx, ty, nx, ny, kappa, ax, ay):
    """Backward then forward pass: the fastest speed within vlim and the accelerations."""
    n = s.size
    v = vlim.copy()
    for direction in (-1, 1):
        if direction == -1:
            order = range(n - 1, 0, -1)
        else:
            order = range(0, n - 1)
        for k in order:
            j = k + direction  # the next sample along the pass
            interval = min(k, j)
            ds = abs(s[j] - s[k])
            a = _tangential_limit(interval, v[k], tx, ty, nx, ny, kappa, ax, ay)
            guess = math.sqrt(v[k] * v[k] + 2.0 * a * ds)
            a = min(a, _tangential_limit(interval, guess, tx, ty, nx, ny, kappa, ax, ay))
            reach = math.sqrt(v[k] * v[k] + 2.0 * a * ds)
            if reach < v[j]:
                v[j] = reach
    return v


def _corner_steps(contour: Contour) -> list[tuple[int, np.ndarray, float]]:
    """Per join (index of the later segment): the tangent step and the turn sin(theta/2)."""
    out = []
    for i in range(1, len(contour.segments)):
        a, b = contour.segments[i - 1], contour.segments[i]
        step = np.subtract(b.tangent(False), a.tangent(True))
        out.append((i, step, 0.5 * float(np.hypot(*step))))
    return out


@dataclass
class _Profile:
    vlim: np.ndarray
    hold: np.ndarray  # hold time at each sample, s
    corners: list[tuple[int, float]]  # (sample index, programmed path position) of corners
    clamped: list[tuple[int, float, float]] = field(default_factory=list)


def _speed_limits(
    contour: Contour, path: _Path, limits: MotionLimits, filt: float, exact_stop: bool
) -> _Profile:
    n = path.s.size
    vx, vy = limits.velocity
    ax, ay = limits.acceleration
    a_min = min(ax, ay)
    spread = 2.0 * filt**2 / 12.0  # E[X^2] of the two filters' kernel
    mean_lag = filt / 3.0  # E|X| of the kernel (two boxes of length filt)
    tolerances = segment_tolerances(contour, limits)
    interval = np.full(n - 1, np.inf)
    clamped = []
    for i, seg in enumerate(contour.segments):
        lo, hi = path.join[i], path.join[i + 1]
        speed = seg.speed
        if seg.rapid and math.isfinite(vx) and math.isfinite(vy):
            speed = math.inf  # a rapid moves as fast as the axes allow
        with np.errstate(divide="ignore"):
            axis_limit = np.minimum(vx / path.tx[lo:hi], vy / path.ty[lo:hi])
        if not seg.rapid and np.min(axis_limit) < speed * (1 - 1e-9):
            clamped.append((i, speed, float(np.min(axis_limit))))
        limit = np.minimum(speed, axis_limit)
        if isinstance(seg, Arc):
            radius = seg.radius
            tol = TOLERANCE_SHARE * tolerances[i]
            limit = np.minimum(limit, math.sqrt(a_min * radius))
            limit = np.minimum(limit, math.sqrt(2.0 * radius * tol / spread))
        interval[lo:hi] = limit
    vlim = np.empty(n)
    vlim[0] = interval[0]
    vlim[-1] = interval[-1]
    vlim[1:-1] = np.minimum(interval[1:], interval[:-1])
    hold = np.zeros(n)
    vlim[0] = vlim[-1] = 0.0
    corners = []
    for i, step, turn in _corner_steps(contour):
        k = path.join[i]
        a, b = contour.segments[i - 1], contour.segments[i]
        if a.dwell > 0:
            vlim[k] = 0.0
            hold[k] += a.dwell
        if turn <= CORNER_TURN and not (a.rapid or b.rapid):
            continue
        corners.append((k, float(path.s[k])))
        tol = TOLERANCE_SHARE * tolerances[i - 1]  # the mode of the move that ends here
        if exact_stop or a.exact_stop or a.rapid or b.rapid:
            vlim[k] = 0.0
            hold[k] += 2.0 * filt
            continue
        with np.errstate(divide="ignore"):
            v_corner = min(
                ax * filt / abs(step[0]) if step[0] else math.inf,
                ay * filt / abs(step[1]) if step[1] else math.inf,
                tol / (mean_lag * turn),
                vlim[k],
            )
        # flat at the corner speed for the first filter's length on both sides
        reach = 1.05 * v_corner * filt + 1e-12
        lo = np.searchsorted(path.s, path.s[k] - reach, side="left")
        hi = np.searchsorted(path.s, path.s[k] + reach, side="right")
        vlim[lo:hi] = np.minimum(vlim[lo:hi], v_corner)
    last = contour.segments[-1]
    hold[-1] += last.dwell
    return _Profile(vlim=vlim, hold=hold, corners=corners, clamped=clamped)


def segment_tolerances(contour: Contour, limits: MotionLimits) -> np.ndarray:
    """Each segment's blending tolerance, in: the program's (G64 P, ``blend_tolerance``)
    where it gives one, else the limits' (the machine's or the call's)."""
    return np.array(
        [
            limits.tolerance if seg.blend_tolerance is None else seg.blend_tolerance
            for seg in contour.segments
        ]
    )


def _planned_what(contour: Contour, limits: MotionLimits) -> str:
    """The plan named in a message: the program and the limits it is planned within."""
    name = getattr(contour, "source", "") or f"contour {contour.name}"

    def pair(values) -> str:
        return "/".join(f"{v:g}" for v in values)

    return (
        f"{name} planned within velocity {pair(limits.velocity)} in/s, acceleration "
        f"{pair(limits.acceleration)} in/s^2, jerk {pair(limits.jerk)} in/s^3"
    )


def _timing(path: _Path, v: np.ndarray, hold: np.ndarray, h: float, pad: int, what: str):
    """Path position on the time grid of step h, and the arrival times of the samples;
    refused before the grid is allocated when the motion is too long (``pad`` samples are
    added to the grid later; ``what`` names the plan in the message)."""
    ds = np.diff(path.s)
    vsum = v[1:] + v[:-1]
    if np.any(vsum <= 0):
        raise InputError("planner: the speed profile stalls (a limit leaves no motion)")
    dt = 2.0 * ds / vsum
    accel = (v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds)
    arrive = np.empty(v.size)
    arrive[0] = 0.0
    arrive[1:] = np.cumsum(hold[:-1] + dt)
    leave = arrive + hold
    total = float(leave[-1])
    run_limits.check_motion_time(total, what, advice="check the program's feeds and the limits")
    steps = math.ceil(total / h - 1e-9)
    run_limits.check_samples(steps + pad, BYTES_PER_PLAN_SAMPLE, what)
    t = h * np.arange(steps + 1)
    k = np.clip(np.searchsorted(arrive, t, side="right") - 1, 0, v.size - 1)
    tau = t - leave[k]
    inside = (tau > 0) & (k < v.size - 1)
    kk = np.minimum(k, v.size - 2)
    tau = np.clip(tau, 0.0, dt[kk])
    s = np.where(inside, path.s[k] + v[k] * tau + 0.5 * accel[kk] * tau**2, path.s[k])
    s[-1] = path.s[-1]
    return np.minimum(np.maximum.accumulate(s), path.s[-1]), arrive


def _box(values: np.ndarray, n: int) -> np.ndarray:
    """Moving average over the last n samples (the first value before the start)."""
    if n <= 1:
        return values.copy()
    padded = np.concatenate([np.full(n - 1, values[0]), values])
    return np.convolve(padded, np.full(n, 1.0 / n), mode="valid")


# --- distance to the programmed path ---------------------------------------------------------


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
        join where the plan stops for at least the filters' length (at a rapid, an exact
        stop), the moment it moves off the join, after any dwell; at a blended join, when
        it passes the corner (the filters' delay after the unfiltered profile).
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

    @property
    def cycle_time(self) -> float:
        """Time from the start to the stop at the program's end, s."""
        return float(self.t[-1])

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
            finer = plan(self.contour, self.limits, exact_stop=self.exact_stop, h=max_spacing_s)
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
            largest deviation from the path (in), corners, the limits and the notices.
        """
        ext = self.extremes
        return {
            "contour": self.contour.name,
            "cycle_time_s": self.cycle_time,
            "max_velocity_in_per_s": ext["velocity"],
            "max_acceleration_in_per_s2": ext["acceleration"],
            "max_jerk_in_per_s3": ext["jerk"],
            "max_deviation_in": self.max_deviation,
            "corners": int(self.corner_times.size),
            "exact_stop": self.exact_stop,
            "limits": self.limits.to_dict(),
            "notices": [*self.contour.notices, *self.notices],  # the program's, the plan's
        }

    def plot(self, path=None, *, ax=None):
        """Plot the feed (path speed) against time, the corners marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw here (else on a new figure).
        path : str or Path, optional
            Write the figure here (format by suffix).

        Returns
        -------
        plots.Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.io.units import current_report_units

        shown = current_report_units()  # in/min, or mm/min
        fig, (axes,) = figure_and_axes(ax, (1, 1), (8, 3.5))
        speed = np.hypot(np.diff(self.xc), np.diff(self.yc)) / self.spacing * shown.length
        artists = axes.plot(0.5 * (self.t[1:] + self.t[:-1]), speed * 60.0, lw=1.0, label="feed")
        for k, tc in enumerate(self.corner_times):
            artists.append(
                axes.axvline(tc, color="0.6", lw=0.6, ls=":", label="corner" if k == 0 else None)
            )
        axes.set_xlabel("time, s")
        axes.set_ylabel(f"feed, {shown.speed_label('min')}")
        axes.set_title(f"planned feed: {self.contour.name} ({self.cycle_time:.3f} s)")
        axes.legend(loc="best", fontsize="small")
        return finish(fig, [axes], artists, path=path, own=ax is None)


def plan(
    contour: Contour,
    limits: MotionLimits,
    tolerance: float | None = None,
    exact_stop: bool = False,
    h: float = DEFAULT_SPACING,
) -> PlannedCommand:
    """Plan the motion along a contour within per-axis motion limits.

    Parameters
    ----------
    contour : Contour
        The programmed path (feeds, arcs, rapids, dwells).
    limits : MotionLimits
        Per-axis velocity, acceleration and jerk limits and the blending tolerance.
    tolerance : float, optional
        Blending tolerance, in (overrides ``limits.tolerance``). A segment's own
        ``blend_tolerance`` (the program's G64 P) overrides both at its end and along it.
    exact_stop : bool
        Stop at every corner (G61) instead of blending it; a segment's ``exact_stop``
        (the program's G61/G61.1) stops at its end.
    h : float
        Largest time step of the plan's grid, s.

    Returns
    -------
    PlannedCommand

    Notes
    -----
    A feed that an axis cannot reach along a segment is clamped to that axis's limit and
    said once (a :class:`~hydroservo.errors.Notice`).
    """
    if tolerance is not None:
        limits = replace(limits, tolerance=tolerance)
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"planner: time step must be a positive number, got {h}")
    filt_ideal = 2.0 * max(a / j for a, j in zip(limits.acceleration, limits.jerk))
    what = _planned_what(contour, limits)
    # the blend alone lasts 2 T: refused before its filters are allocated
    run_limits.check_motion_time(2.0 * filt_ideal, what, advice="check the limits")
    n_filter = max(1, math.ceil(filt_ideal / h - 1e-9))
    step = filt_ideal / n_filter
    filt = n_filter * step
    path = _sample_path(contour)
    profile = _speed_limits(contour, path, limits, filt, exact_stop)
    ax, ay = limits.acceleration
    geo = _geometry(contour)
    seg_tol = segment_tolerances(contour, limits)
    args = (path.tx, path.ty, path.nx, path.ny, path.kappa, ax, ay)
    vlim = profile.vlim
    for attempt in range(MAX_PASSES):
        v = _passes(path.s, vlim, *args)
        pad = 2 * n_filter - 2
        s_grid, arrive = _timing(path, v, profile.hold, step, pad, what)
        x, y = _positions(contour, path, s_grid)
        x = np.concatenate([x, np.full(pad, x[-1])])
        y = np.concatenate([y, np.full(pad, y[-1])])
        s_ext = np.concatenate([s_grid, np.full(pad, s_grid[-1])])
        x1, y1 = _box(x, n_filter), _box(y, n_filter)
        xc, yc = _box(x1, n_filter), _box(y1, n_filter)
        # segments that the averaging window of each point covers
        window = 2 * n_filter
        back = s_ext[np.maximum(np.arange(s_ext.size) - window, 0)]
        lo = np.clip(np.searchsorted(path.starts, back, side="right") - 2, 0, geo.shape[0] - 1)
        hi = np.clip(np.searchsorted(path.starts, s_ext, side="right"), 0, geo.shape[0] - 1)
        deviation = _distances(xc, yc, lo, hi, geo)
        allowed = np.minimum(seg_tol[lo], seg_tol[hi])
        a1 = np.stack(
            [np.abs(np.diff(x1, 2)) / (step**2 * ax), np.abs(np.diff(y1, 2)) / (step**2 * ay)]
        ).max(axis=0)
        bad_dev = deviation > 0.98 * allowed
        bad_acc = np.concatenate([[False], a1 > 1.0 - 1e-9, [False]])
        if not (bad_dev.any() or bad_acc.any()) or attempt == MAX_PASSES - 1:
            break
        factor = np.ones(s_ext.size)
        factor[bad_dev] = np.clip(0.9 * allowed[bad_dev] / deviation[bad_dev], 0.3, 0.95)
        acc_factor = np.clip(0.97 / np.maximum(a1, 1e-300), 0.3, 0.97)
        factor[1:-1][a1 > 1.0 - 1e-9] = np.minimum(
            factor[1:-1][a1 > 1.0 - 1e-9], acc_factor[a1 > 1.0 - 1e-9]
        )
        vlim = _slow_down(path, v, vlim, s_ext, back, factor)
    corner_times = np.array([arrive[k] + 0.5 * profile.hold[k] for k, _ in profile.corners]) + filt
    segment_starts = _segment_starts(arrive[path.join[:-1]], profile.hold[path.join[:-1]], filt)
    notices = _clamp_notices(profile.clamped)
    for message in notices:
        warnings.warn(message, Notice, stacklevel=2)
    if (deviation > allowed).any() or a1.max() > 1.0 + 1e-6:
        warnings.warn(
            f"planner: {contour.name}: after {MAX_PASSES} passes the command still leaves "
            f"the limits (deviation {deviation.max():.3g} in, acceleration "
            f"{a1.max():.3g} of the limit)",
            Notice,
            stacklevel=2,
        )
    t = step * np.arange(xc.size)
    return PlannedCommand(
        contour=contour,
        limits=limits,
        exact_stop=exact_stop,
        t=t,
        xc=xc,
        yc=yc,
        spacing=step,
        deviation=deviation,
        corner_times=corner_times,
        notices=tuple(notices),
        segment_starts=segment_starts,
    )


def _segment_starts(arrive: np.ndarray, hold: np.ndarray, filt: float) -> np.ndarray:
    """When the filtered command starts along each segment (s), from the unfiltered
    profile's arrival ``arrive`` at each segment's start and its hold ``hold`` there.

    The two moving averages (length ``filt`` each) make the command at t the average of
    the profile over [t - 2 filt, t]. A hold of at least 2 filt keeps the command on the
    join from ``arrive + 2 filt`` until the profile leaves it (``arrive + hold``): the
    segment starts then, after the dwell (a rapid's settle belongs to the rapid, as on the
    contour's own clock). A shorter hold (none at a blend) is passed through at the
    filters' mean delay, half-way through the hold plus ``filt``.
    """
    starts = arrive + hold + filt - 0.5 * np.minimum(hold, 2.0 * filt)
    starts[0] = 0.0
    return np.maximum.accumulate(starts)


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


def _slow_down(path, v, vlim, s_hi, s_lo, factor):
    """Lower the speed limit to factor * the planned speed over each offending window."""
    vlim = vlim.copy()
    bad = np.flatnonzero(factor < 1.0)
    # runs of consecutive offending points: one window each, the smallest factor
    breaks = np.flatnonzero(np.diff(bad) > 1)
    for run in np.split(bad, breaks + 1):
        lo = np.searchsorted(path.s, s_lo[run[0]], side="left")
        hi = np.searchsorted(path.s, s_hi[run[-1]], side="right")
        f = float(factor[run].min())
        lo, hi = max(lo - 1, 0), min(hi + 1, path.s.size)
        vlim[lo:hi] = np.minimum(vlim[lo:hi], f * v[lo:hi])
    vlim[0] = vlim[-1] = 0.0
    return vlim


def _clamp_notices(clamped) -> list[str]:
    if not clamped:
        return []
    worst = min(clamped, key=lambda c: c[2] / c[1])
    i, feed, allowed = worst
    return [
        f"planner: feed clamped to the axis velocity limits on {len(clamped)} segment(s) "
        f"(segment {i + 1}: {feed * 60:g} in/min to {allowed * 60:.4g} in/min)"
    ]
