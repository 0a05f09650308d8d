"""Synthetic measured circular tests with known faults for the ``accept`` tests, written as
the encoder files (``t_s,x_mm,y_mm``) a user would have.

The model is physical, independent of the analysis: the command goes round a circle of
radius R about the origin at feed F; each slide follows it delayed by its servo lag and
behind its direction of motion by half its lost motion (backlash); the tool position then
carries the scale errors and the squareness of the axes. White noise may be added.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

MM_PER_UM = 1e-3


def encoder_run(
    direction: str = "ccw",
    radius_mm: float = 50.0,
    feed_mm_per_min: float = 1000.0,
    spacing_deg: float = 0.1,
    backlash_um: tuple[float, float] = (0.0, 0.0),
    lag_ms: tuple[float, float] = (0.0, 0.0),
    scale_ppm: tuple[float, float] = (0.0, 0.0),
    squareness_urad: float = 0.0,
    noise_um: float = 0.0,
    seed: int = 0,
):
    """The samples of one run: t (s), x and y (mm)."""
    turn = 1.0 if direction == "ccw" else -1.0
    omega = feed_mm_per_min / 60.0 / radius_mm
    count = round(360.0 / spacing_deg)
    t = np.arange(count + 1) * math.radians(spacing_deg) / omega
    position = []
    for axis, (lag, b_um) in enumerate(zip(lag_ms, backlash_um)):
        phi = turn * omega * (t - lag * 1e-3)
        command = radius_mm * (np.cos(phi) if axis == 0 else np.sin(phi))
        velocity = -turn * np.sin(phi) if axis == 0 else turn * np.cos(phi)
        position.append(command - 0.5 * b_um * MM_PER_UM * np.sign(velocity))
    xs, ys = position
    x = xs * (1 + scale_ppm[0] * 1e-6) + squareness_urad * 1e-6 * ys
    y = ys * (1 + scale_ppm[1] * 1e-6)
    if noise_um:
        rng = np.random.default_rng(seed)
        r = np.hypot(x, y)
        scale = (r + rng.normal(0.0, noise_um * MM_PER_UM, r.size)) / r
        x, y = x * scale, y * scale
    return t, x, y


def write_run(path: Path, t, x, y) -> Path:
    """An encoder file ``t_s,x_mm,y_mm``."""
    table = np.column_stack([t, x, y])
    np.savetxt(path, table, delimiter=",", header="t_s,x_mm,y_mm", comments="", fmt="%.12g")
    return path


def write_test(folder: Path, name: str = "test", **faults) -> list[Path]:
    """A ccw and a cw run of one test in ``folder`` (``NAME-ccw.csv``, ``NAME-cw.csv``)."""
    folder.mkdir(parents=True, exist_ok=True)
    return [write_run(folder / f"{name}-{d}.csv", *encoder_run(d, **faults)) for d in ("ccw", "cw")]
