"""One direction of a circular test as data: the polar angle and radial deviation of the
data arc's samples (simulated, or read from a measured file)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from hydroservo.errors import InputError

__all__ = ["CircleRun", "COVERAGE_FLOOR", "COVERAGE_STEPS", "GRID_STEP_DEG", "ROUND_OFF"]

# The polar-angle grid the hysteresis and the diagnostics are taken on, deg.
GRID_STEP_DEG = 0.1
# A run goes once round if the gap it leaves (from its last sample back to its first) is
# at most this many of its typical (median) steps, or this share of the circle (a file
# need not repeat its first angle), and its angle never falls back by more than this many
# steps (an axis stuck in its friction at a reversal while the other creeps on turns the
# tool's angle back by a fraction of a step: a single-rod cylinder's circle).
COVERAGE_STEPS = 1.5
COVERAGE_FLOOR = 0.001
# The radial resolution of simulated positions: their floating-point round-off, as a share
# of R (with margin).
ROUND_OFF = 1e-12


@dataclass(frozen=True, eq=False)
class CircleRun:
    """The data arc of one direction.

    Attributes
    ----------
    direction : {"ccw", "cw"}
    radius_in : float
        Nominal radius R, in.
    theta : ndarray
        Polar angle of each sample about the nominal centre, rad, unwrapped along the
        travel (increasing for ccw, decreasing for cw, back by at most ``COVERAGE_STEPS``
        steps where an axis sticks), spanning 360 deg.
    dr_in : ndarray
        Radial deviation |(x, y)| - R about the nominal centre, in.
    x_in, y_in : ndarray
        The positions, in ((R + dr) (cos, sin) theta for ballbar data).
    t_s : ndarray or None
        Sample times, s, when known.
    label : str
        Where the run comes from (a file's name), for messages.
    resolution_in : float or None
        The radial resolution of the reading, in: the step of the values a file gives
        (:func:`~hydroservo.studies.circle.resolution.decimal_quantum`); None for simulated
        positions (see ``radial_resolution_in``).
    """

    direction: str
    radius_in: float
    theta: np.ndarray
    dr_in: np.ndarray
    x_in: np.ndarray
    y_in: np.ndarray
    t_s: np.ndarray | None = None
    label: str = field(default="")
    resolution_in: float | None = None

    @property
    def turn(self) -> float:
        """+1 for ccw, -1 for cw."""
        return 1.0 if self.direction == "ccw" else -1.0

    @cached_property
    def spacing_deg(self) -> float:
        """The data's angular resolution: the largest step in polar angle between
        successive samples, the gap from the last sample back to the first included, deg."""
        steps = np.abs(np.diff(self.theta))
        wrap = max(2 * math.pi - abs(float(self.theta[-1] - self.theta[0])), 0.0)
        return math.degrees(max(float(steps.max()), wrap))

    @property
    def radial_resolution_in(self) -> float:
        """The smallest radial deviation the data resolve, in: ``resolution_in``, or the
        round-off of simulated positions (``ROUND_OFF`` R)."""
        return ROUND_OFF * self.radius_in if self.resolution_in is None else self.resolution_in

    def __repr__(self) -> str:
        return (
            f"CircleRun({self.direction}, {self.theta.size} samples, "
            f"dr {1e6 * self.dr_in.min() * 0.0254:.3g}..{1e6 * self.dr_in.max() * 0.0254:.3g} um)"
        )

    @classmethod
    def from_xy(cls, direction, radius_in, x, y, t=None, label="", resolution_in=None) -> CircleRun:
        """From positions (in) about the nominal centre: the samples must sweep 360 deg."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        theta = np.unwrap(np.arctan2(y, x))
        dr = np.hypot(x, y) - radius_in
        return cls._checked(direction, radius_in, theta, dr, x, y, t, label, resolution_in)

    @classmethod
    def from_dr(
        cls, direction, radius_in, theta, dr, t=None, label="", resolution_in=None
    ) -> CircleRun:
        """From polar angles (rad, along the travel) and radial deviations (in)."""
        theta, dr = np.asarray(theta, dtype=float), np.asarray(dr, dtype=float)
        r = radius_in + dr
        x, y = r * np.cos(theta), r * np.sin(theta)
        return cls._checked(direction, radius_in, theta, dr, x, y, t, label, resolution_in)

    @classmethod
    def _checked(cls, direction, radius_in, theta, dr, x, y, t, label, resolution) -> CircleRun:
        where = label or f"{direction} run"
        if theta.size < 16:
            raise InputError(f"{where}: {theta.size} samples; a circular test needs more")
        turn = 1.0 if direction == "ccw" else -1.0
        along = turn * theta
        sweep = float(along[-1] - along[0])
        spacing = float(np.median(np.diff(along)))
        allowed = max(COVERAGE_STEPS * spacing, COVERAGE_FLOOR * 2 * math.pi)
        # how far the angle falls back behind the furthest it reached: 0 on a smooth path;
        # a little where one axis sticks in its friction while the other still creeps
        back = float(np.max(np.maximum.accumulate(along) - along))
        if back > COVERAGE_STEPS * max(spacing, 0.0) or 2 * math.pi - sweep > allowed:
            raise InputError(
                f"{where}: the samples must go once round the circle {direction} "
                f"(polar angle {'increasing' if turn > 0 else 'decreasing'}, never back by "
                f"more than {COVERAGE_STEPS:g} sample spacings, 360 deg in all, to within "
                f"as many); they sweep {math.degrees(sweep):.1f} deg"
                + (f", back by {math.degrees(back):.3g} deg" if back > 0 else "")
            )
        if np.any(np.abs(dr) > 0.5 * radius_in):
            raise InputError(
                f"{where}: radial deviations up to {np.abs(dr).max():.4g} in on a radius of "
                f"{radius_in:g} in: not a circle about the origin of this radius (check "
                "--radius and the units)"
            )
        if t is not None:
            t = np.asarray(t, dtype=float)
        return cls(direction, float(radius_in), theta, dr, x, y, t, label, resolution)

    def on_grid(self, step_deg: float = GRID_STEP_DEG) -> tuple[np.ndarray, np.ndarray]:
        """The radial deviation interpolated on a polar-angle grid over [0, 360) deg.

        Returns
        -------
        angles : ndarray
            rad, 0 .. 2 pi - step.
        dr : ndarray
            in.
        """
        angles = np.radians(np.arange(0.0, 360.0, step_deg))
        phase = np.mod(self.theta, 2 * math.pi)
        order = np.argsort(phase, kind="stable")
        return angles, np.interp(angles, phase[order], self.dr_in[order], period=2 * math.pi)
