"""Robust design: a statistic of the index over sampled machines (common random numbers).

``RobustSimulation`` stands in for a Simulation in the optimizers: running a design
evaluates it on the same sampled machines every time and reports, as its index, a
percentile or mean + k std of the per-machine indices (an incomplete sample counts as
+inf, so a design that fails on any machine scores inf). The stability constraint is that
of the nominal machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .batch import BatchRunner
from .evaluate import Simulation
from .machine import Machine

__all__ = ["RobustSimulation", "RobustResult", "robust_statistic"]


def robust_statistic(indices: np.ndarray, statistic: str) -> float:
    """``"p90"`` (any percentile ``pNN``) or ``"mean+2std"`` (any ``mean+Kstd``)."""
    if not np.all(np.isfinite(indices)):
        return math.inf
    if statistic.startswith("p"):
        return float(np.percentile(indices, float(statistic[1:])))
    if statistic.startswith("mean+") and statistic.endswith("std"):
        k = float(statistic[5:-3] or 1)
        return float(indices.mean() + k * indices.std(ddof=1))
    raise ValueError(f"unknown robust statistic {statistic!r} (use pNN or mean+Kstd)")


@dataclass
class RobustResult:
    """What the optimizers need of an evaluation."""

    design: object
    index: float
    completed: bool
    reason: str
    indices: np.ndarray


class RobustSimulation:
    """Evaluate designs on a fixed set of machines and score a statistic of the index."""

    def __init__(self, simulation: Simulation, machines: list[Machine], statistic: str = "p90",
                 runner: BatchRunner | None = None):
        robust_statistic(np.ones(3), statistic)            # validates the name
        self.nominal = simulation
        self.machine = simulation.machine
        self.contour, self.index, self.dt = simulation.contour, simulation.index, simulation.dt
        self.time_limit = simulation.time_limit
        self.machines = machines
        self.statistic = statistic
        self.runner = runner or BatchRunner(simulation, workers=1)

    def with_dt(self, dt: float) -> "RobustSimulation":
        return RobustSimulation(self.nominal.with_dt(dt), self.machines, self.statistic)

    def run(self, design, command=None) -> RobustResult:
        results = self.runner([(design, m) for m in self.machines])
        indices = np.array([r["index"] if r["completed"] else math.inf for r in results])
        value = robust_statistic(indices, self.statistic)
        failed = int(np.sum(~np.isfinite(indices)))
        return RobustResult(design, value, math.isfinite(value),
                            "completed" if not failed else f"{failed} sampled machines failed",
                            indices)
