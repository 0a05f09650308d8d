"""Synthetic ballbar tests with known faults, written as the files a user would have.

The model is physical and independent of the analysis in ``hydroservo.studies.circle``: the
command goes round a circle of radius R about the origin; each slide follows it with

- lost motion ``b`` (backlash): the slide is ``b/2`` behind its direction of motion, so its
  position jumps by ``b`` at each of its reversals and stays there (a step);
- stick-slip at the reversal: the slide sticks where it turned and catches up, an error
  along the axis, against the new direction of motion, of height ``h`` (at its peak) that
  rises over ``rise_deg`` and decays over ``decay_deg`` of travel (a spike);
- optionally white noise on the radial reading and a reading quantum.

The ballbar reads the distance of the tool from the centre; ``dr = |(x, y)| - R``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

UM_PER_IN = 25400.0


def spike_shape(travel_deg: np.ndarray, rise_deg: float, decay_deg: float) -> np.ndarray:
    """A transient that starts at the reversal: (1 - e^(-u/rise)) e^(-u/decay), scaled to
    a peak of 1 (u the travel since the reversal, deg; 0 before it)."""
    u = np.maximum(np.asarray(travel_deg, dtype=float), 0.0)
    if rise_deg <= 0:
        g = np.exp(-u / decay_deg)
    else:
        g = (1.0 - np.exp(-u / rise_deg)) * np.exp(-u / decay_deg)
        peak_at = rise_deg * math.log1p(decay_deg / rise_deg)
        g /= (1.0 - math.exp(-peak_at / rise_deg)) * math.exp(-peak_at / decay_deg)
    return np.where(np.asarray(travel_deg) > 0, g, 0.0)


def ballbar_run(
    direction: str = "ccw",
    radius_in: float = 1.0,
    spacing_deg: float = 0.1,
    backlash_um: tuple[float, float] = (0.0, 0.0),
    spike_um: float = 0.0,
    rise_deg: float = 0.5,
    decay_deg: float = 3.0,
    sweep_deg: float = 360.0,
    start_deg: float = 0.0,
    noise_um: float = 0.0,
    seed: int = 0,
):
    """The samples of one run: polar angle of the command (deg, along the travel),
    tool positions x, y (in) and the radial deviation dr (in).

    The run starts at ``start_deg`` and sweeps ``sweep_deg`` (a 540 deg test has its
    lead-in and overrun); samples every ``spacing_deg`` of the command, the last one at
    the end of the sweep.
    """
    turn = 1.0 if direction == "ccw" else -1.0
    count = round(sweep_deg / spacing_deg)
    travel = np.linspace(0.0, sweep_deg, count + 1)
    angle = np.radians(start_deg + turn * travel)
    xc, yc = radius_in * np.cos(angle), radius_in * np.sin(angle)
    # the direction of motion of each slide (d/dt of R cos, R sin along the travel)
    vx, vy = -turn * np.sin(angle), turn * np.cos(angle)
    errors = []
    for axis, (v, b_um) in enumerate(zip((vx, vy), backlash_um)):
        error = -0.5 * (b_um / UM_PER_IN) * np.sign(v)
        if spike_um:
            # the axis reverses every 180 deg of polar angle: x at 0 and 180, y at 90, 270
            since = np.mod(turn * (np.degrees(angle) - 90.0 * axis), 180.0)
            against = -np.sign(v)  # the error is against the new direction of motion
            error = error + spike_um / UM_PER_IN * against * spike_shape(since, rise_deg, decay_deg)
        errors.append(error)
    x, y = xc + errors[0], yc + errors[1]
    dr = np.hypot(x, y) - radius_in
    if noise_um:
        dr = dr + np.random.default_rng(seed).normal(0.0, noise_um / UM_PER_IN, dr.size)
        scale = (radius_in + dr) / np.hypot(x, y)
        x, y = x * scale, y * scale
    return np.degrees(angle), x, y, dr


def write_angle_dr(path: Path, angle_deg, dr_in, quantum_um: float | None = None) -> Path:
    """An ``angle_deg,dr_um`` ballbar file (dr rounded to ``quantum_um`` if given)."""
    dr_um = np.asarray(dr_in) * UM_PER_IN
    if quantum_um:
        dr_um = np.round(dr_um / quantum_um) * quantum_um
    table = np.column_stack([angle_deg, dr_um])
    np.savetxt(path, table, delimiter=",", header="angle_deg,dr_um", comments="", fmt="%.10g")
    return path


def write_xy(path: Path, x_in, y_in) -> Path:
    """An encoder file ``x_in,y_in``."""
    table = np.column_stack([x_in, y_in])
    np.savetxt(path, table, delimiter=",", header="x_in,y_in", comments="", fmt="%.12g")
    return path
