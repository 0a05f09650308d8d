"""One direction of a circular test as data: the polar angle and radial deviation of the
data arc's samples (simulated, or read from a measured file)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["CircleRun", "GRID_STEP_DEG"]

# The polar-angle grid the hysteresis and the diagnostics are taken on, deg.
GRID_STEP_DEG = 0.1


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
        travel (increasing for ccw, decreasing for cw), spanning 360 deg.
    dr_in : ndarray
        Radial deviation |(x, y)| - R about the nominal centre, in.
    x_in, y_in : ndarray
        The positions, in ((R + dr) (cos, sin) theta for ballbar data).
    t_s : ndarray or None
        Sample times, s, when known.
    """

    direction: str
    radius_in: float
    theta: np.ndarray
    dr_in: np.ndarray
    x_in: np.ndarray
    y_in: np.ndarray
    t_s: np.ndarray | None = None
    label: str = field(default="")

    @property
    def turn(self) -> float:
        """+1 for ccw, -1 for cw."""
        return 1.0 if self.direction == "ccw" else -1.0

    def __repr__(self) -> str:
        return (
            f"CircleRun({self.direction}, {self.theta.size} samples, "
            f"dr {1e6 * self.dr_in.min() * 0.0254:.3g}..{1e6 * self.dr_in.max() * 0.0254:.3g} um)"
        )

    @classmethod
    def from_xy(cls, direction, radius_in, x, y, t=None, label="") -> CircleRun:
        """From positions (in) about the nominal centre: the samples must sweep 360 deg."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        theta = np.unwrap(np.arctan2(y, x))
        dr = np.hypot(x, y) - radius_in
        return cls._checked(direction, radius_in, theta, dr, x, y, t, label)

    @classmethod
    def from_dr(cls, direction, radius_in, theta, dr, t=None, label="") -> CircleRun:
        """From polar angles (rad, along the travel) and radial deviations (in)."""
        theta, dr = np.asarray(theta, dtype=float), np.asarray(dr, dtype=float)
        r = radius_in + dr
        return cls._checked(
            direction, radius_in, theta, dr, r * np.cos(theta), r * np.sin(theta), t, label
        )

    @classmethod
    def _checked(cls, direction, radius_in, theta, dr, x, y, t, label) -> CircleRun:
        where = label or f"{direction} run"
        if theta.size < 16:
            raise InputError(f"{where}: {theta.size} samples; a circular test needs more")
        turn = 1.0 if direction == "ccw" else -1.0
        sweep = turn * (theta[-1] - theta[0])
        if np.any(turn * np.diff(theta) < 0) or sweep < 2 * math.pi * 0.999:
            raise InputError(
                f"{where}: the samples must go once round the circle {direction} "
                f"(polar angle steadily {'increasing' if turn > 0 else 'decreasing'}, "
                f"360 deg in all); they sweep {math.degrees(sweep):.1f} deg"
            )
        if np.any(np.abs(dr) > 0.5 * radius_in):
            raise InputError(
                f"{where}: radial deviations up to {np.abs(dr).max():.4g} in on a radius of "
                f"{radius_in:g} in: not a circle about the origin of this radius (check "
                "--radius and the units)"
            )
        if t is not None:
            t = np.asarray(t, dtype=float)
        return cls(direction, float(radius_in), theta, dr, x, y, t, label)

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
