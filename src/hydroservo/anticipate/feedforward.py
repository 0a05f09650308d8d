"""Velocity feedforward into the velocity-error junction, as a command for the unchanged servo.

A feedforward u_ff = Kff * K5 * v / KG (the tachometer signal the commanded velocity v
would give; Kff = 1 is full velocity feedforward) added where the velocity error is
formed is the same, for the servo, as the command xc + (1 + Trf s) u_ff / K1: the ripple
filter and K1 are linear. So the result is a command table, and Kff is a parameter that
the optimizers tune alone or jointly with the five servo parameters.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from ..command import CommandTable
from ..design import Design
from .base import Reference

__all__ = ["feedforward_command", "tune_gain", "KFF_BOUNDS"]

KFF_BOUNDS = (0.0, 1.5)


def feedforward_command(ref: Reference, design: Design, gain: float) -> np.ndarray:
    """The equivalent command (2, n) of velocity feedforward with gain ``gain``."""
    out = np.empty_like(ref.r)
    for a, axis in enumerate(ref.simulation.machine.axes):
        v = np.gradient(ref.r[a], ref.dt)
        dv = np.gradient(v, ref.dt)
        u_ff_per_k1 = gain * axis.K5 / (axis.KG * design.K1)
        out[a] = ref.r[a] + u_ff_per_k1 * (v + axis.Trf * dv)
    return out


def builder(ref: Reference):
    """``(design, {"Kff": g}) -> CommandTable`` for the optimizers' extra parameter."""
    def build(design: Design, extras: dict) -> CommandTable:
        return ref.table(feedforward_command(ref, design, extras["Kff"]))
    return build


def tune_gain(ref: Reference, design: Design, progress=None) -> tuple[np.ndarray, dict]:
    """The feedforward gain that minimises the index for a fixed design (bounded search)."""
    sim = ref.simulation

    def index(gain: float) -> float:
        ev = sim.run(design, ref.table(feedforward_command(ref, design, gain)))
        if progress:
            progress(ev)
        return ev.index if ev.completed else 1e9
    best = minimize_scalar(index, bounds=KFF_BOUNDS, method="bounded", options={"xatol": 1e-3})
    return feedforward_command(ref, design, best.x), {"Kff": float(best.x)}
