"""Reversal compensation as CNC controls do it: at each axis reversal of the command, a
backlash step and a friction (quadrant-glitch) pulse added to that axis's command.

The position feedback is taken from the slide (full closed loop), so a lasting command
offset would move the slide: the backlash compensation is a transient push of the size of
the backlash, 2 thetaD KG (an SI drive's ``backlash``), that rushes the motor across it
and then dies away (a pulse x e^(1-x) of width tau_b); the friction compensation is a
second, narrower pulse. Sized from the machine, then both heights and widths and a common
lead are tuned on the index by Nelder-Mead. The flat spot at the arc's top is exactly this error.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from hydroservo.io import options
from hydroservo.model.axes import DriveAxis
from hydroservo.model.design import Design
from hydroservo.model.machine import lost_motion_in
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import MethodOutput, Reference

__all__ = ["reversals", "reversal_command", "tune_reversal", "Reversal", "ReversalSettings"]

DEFAULTS = dict(step_scale=1.0, tau_b=0.01, pulse_mils=0.2, tau_f=0.003, lead=0.0)


def reversals(ref: Reference, axis: int) -> list[tuple[float, float]]:
    """Times and new directions (+-1) where the axis's commanded velocity changes sign."""
    v = np.diff(ref.r[axis]) / ref.dt
    moving = np.flatnonzero(np.abs(v) > 1e-9)
    found = []
    for a, b in pairwise(moving):
        if np.sign(v[a]) != np.sign(v[b]):
            # linear zero crossing of the velocity between the two moving samples
            t_r = ref.t[a] + ref.dt * (0.5 + (b - a) * abs(v[a]) / (abs(v[a]) + abs(v[b])))
            found.append((float(t_r), float(np.sign(v[b]))))
    return found


def _pulse(s: np.ndarray, width: float) -> np.ndarray:
    x = np.maximum(s, 0.0) / max(width, 1e-4)
    return x * np.exp(1.0 - x)


def reversal_command(
    ref: Reference,
    design: Design,
    step_scale: float,
    tau_b: float,
    pulse_mils: float,
    tau_f: float,
    lead: float,
) -> np.ndarray:
    """Command (2, n) with a backlash push and a friction pulse at every reversal."""
    out = ref.r.copy()
    for a, axis in enumerate(ref.simulation.machine.axes):
        backlash = (
            step_scale * lost_motion_in(axis)
            if isinstance(axis, DriveAxis)
            else step_scale * 2 * axis.thetaD * axis.KG
        )
        for t_r, direction in reversals(ref, a):
            s = ref.t - (t_r - lead)
            out[a] += direction * (
                backlash * _pulse(s, tau_b) + 1e-3 * pulse_mils * _pulse(s, tau_f)
            )
    return out


def tune_reversal(
    ref: Reference, design: Design, progress=None, max_evals: int = 300
) -> tuple[np.ndarray, dict]:
    """Size the compensation from the machine, then tune it on the index."""
    from scipy.optimize import minimize

    sim = ref.simulation
    names = list(DEFAULTS)
    x0 = np.array([DEFAULTS[k] for k in names])

    def index(x: np.ndarray) -> float:
        params = dict(zip(names, x))
        if params["tau_b"] <= 0 or params["tau_f"] <= 0 or params["step_scale"] < 0:
            return 1e9
        ev = sim.run(design, ref.table(reversal_command(ref, design, **params)))
        if progress:
            progress(ev)
        return ev.index if ev.completed else 1e9

    simplex = np.vstack([x0, x0 + np.diag([0.3, 0.005, 0.2, 0.002, 0.003])])
    result = minimize(
        index,
        x0,
        method="Nelder-Mead",
        options={"initial_simplex": simplex, "maxfev": max_evals, "xatol": 1e-4},
    )
    params = dict(zip(names, map(float, result.x)))
    return reversal_command(ref, design, **params), params


@dataclass(frozen=True)
class ReversalSettings:
    """Settings of reversal compensation.

    Attributes
    ----------
    max_evals : int
        Simulations the Nelder-Mead tuning may use.
    """

    max_evals: int = 300

    def __post_init__(self):
        options.count(self.max_evals, "max_evals", 1, options.MAX_EVALS)


class Reversal:
    """Backlash push and friction pulse at each axis reversal, tuned on the index."""

    name = "reversal"
    settings_type = ReversalSettings

    def compute(
        self, reference: Reference, design: Design, settings: ReversalSettings, progress
    ) -> MethodOutput:
        return MethodOutput(*tune_reversal(reference, design, progress, settings.max_evals))


registry.register(Reversal())
