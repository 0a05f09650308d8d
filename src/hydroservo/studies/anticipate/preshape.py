"""Model-based pre-shaping: the command filtered through the regularised inverse of the
linearised closed loop, with a finite preview (ZPETC-style: stable, causal with a delay).

The inverse's impulse response is truncated to +-preview seconds, so the shaped command
at time t needs the program only up to t + preview: a controller with that look-ahead
can generate it in real time. Its regularisation and filter cut-off are chosen from a
small grid by the index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.model.design import Design
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import (
    MethodOutput,
    Reference,
    axis_designs,
    flow_limited_speed,
)
from hydroservo.studies.anticipate.inverse import inverse_filter

__all__ = ["preshape_command", "preshape", "Preshape", "PreshapeSettings"]

DEFAULT_PREVIEW = 0.05  # s of look-ahead
GRID = [(beta, cutoff) for beta in (1e-4, 1e-3, 1e-2) for cutoff in (30.0, 60.0, 120.0, 250.0)]


def _fir(response: np.ndarray, n: int, taps: int) -> np.ndarray:
    """The filter's impulse response, centred, truncated to 2*taps + 1 samples."""
    h = np.fft.irfft(response, n)
    h = np.concatenate([h[-taps:], h[: taps + 1]])
    return h / h.sum()  # keep the DC gain at exactly 1


def preshape_command(
    ref: Reference, design: Design, beta: float, cutoff_hz: float, preview: float = DEFAULT_PREVIEW
) -> np.ndarray:
    """Pre-shaped command (2, n) on the reference grid."""
    sim = ref.simulation
    taps = round(preview / ref.dt)
    out = np.empty_like(ref.r)
    for a, (axis, servo) in enumerate(zip(sim.machine.axes, axis_designs(design))):
        h = _fir(
            inverse_filter(axis, servo, ref.fft_length, ref.dt, beta, cutoff_hz),
            ref.fft_length,
            taps,
        )
        # The program is known beyond the grid ends: before t = 0 the axes were following
        # segment 1-2 in steady state; after the horizon the lead-out goes on.
        v0 = (ref.r[a, 1] - ref.r[a, 0]) / ref.dt
        v1 = (ref.r[a, -1] - ref.r[a, -2]) / ref.dt
        k = np.arange(1, taps + 1) * ref.dt
        padded = np.concatenate([ref.r[a, 0] - v0 * k[::-1], ref.r[a], ref.r[a, -1] + v1 * k])
        out[a] = np.convolve(padded, h[::-1], mode="valid")
    return out


def preshape(
    ref: Reference, design: Design, progress=None, preview: float = DEFAULT_PREVIEW, grid=GRID
) -> tuple[np.ndarray, dict]:
    """Best pre-shaped command over the (beta, cutoff) grid, by the index."""
    sim = ref.simulation
    limits = flow_limited_speed(sim)
    best = None
    for beta, cutoff in grid:
        command = preshape_command(ref, design, beta, cutoff, preview)
        if not ref.within_speed(command, limits):
            continue
        ev = sim.run(design, ref.table(command))
        if progress:
            progress(ev)
        if ev.completed and (best is None or ev.index < best[0]):
            best = (ev.index, command, {"beta": beta, "cutoff_hz": cutoff, "preview_s": preview})
    if best is None:
        return ref.r.copy(), {"note": "no pre-shaped command completed the contour"}
    return best[1], best[2]


@dataclass(frozen=True)
class PreshapeSettings:
    """Settings of pre-shaping.

    Attributes
    ----------
    preview_s : float
        Look-ahead of the truncated inverse, s.
    grid : tuple of (beta, cutoff_hz)
        The regularisations and filter cut-offs tried; the best by the index is kept.
    """

    preview_s: float = DEFAULT_PREVIEW
    grid: tuple = tuple(GRID)

    def __post_init__(self):
        options.positive(self.preview_s, "preview_s")
        object.__setattr__(self, "grid", tuple(tuple(map(float, pair)) for pair in self.grid))
        if not self.grid:
            raise InputError("grid: needs at least one (beta, cutoff_hz) pair")
        for beta, cutoff in self.grid:
            options.positive(beta, "grid beta")
            options.positive(cutoff, "grid cutoff_hz")


class Preshape:
    """The command filtered once through the inverse with a finite preview."""

    name = "preshape"
    settings_type = PreshapeSettings

    def compute(
        self, reference: Reference, design: Design, settings: PreshapeSettings, progress
    ) -> MethodOutput:
        return MethodOutput(
            *preshape(reference, design, progress, settings.preview_s, settings.grid)
        )


registry.register(Preshape())
