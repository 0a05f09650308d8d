"""Robust design: a statistic of the index over sampled machines (common random numbers).

``RobustSimulation`` stands in for a Simulation in the optimizers: running a design
evaluates it on the same sampled machines every time and reports, as its index, a
percentile or mean + k std of the per-machine indices (an incomplete sample counts as
+inf, so a design that fails on any machine scores inf). The stability constraint is that
of the nominal machine.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.machine import Machine
from hydroservo.simulation.batch import BatchRunner
from hydroservo.simulation.run import Simulation

__all__ = ["RobustResult", "RobustSimulation", "parse_statistic", "robust_statistic"]


_PERCENTILE = re.compile(r"p([0-9]+(?:\.[0-9]+)?)")
_MEAN_STD = re.compile(r"mean(?:\+([0-9]+(?:\.[0-9]+)?)?std)?")


def parse_statistic(
    statistic: str, name: str = "statistic", samples: int | None = None
) -> tuple[str, float]:
    """Read a robust statistic: ``pNN`` (a percentile, 0 to 100) or ``mean+Kstd``.

    Parameters
    ----------
    statistic : str
        ``"p90"``, ``"p99.5"``, ``"mean"``, ``"mean+std"`` (K = 1), ``"mean+2std"``.
    name : str
        The option or parameter named in the message.
    samples : int, optional
        Sampled machines it will be computed over (``mean+Kstd`` needs at least 2).

    Returns
    -------
    tuple
        ``("p", NN)`` or ``("mean+std", K)``.

    Raises
    ------
    InputError
        For anything else, naming ``name``.
    """
    text = statistic if isinstance(statistic, str) else ""
    match = _PERCENTILE.fullmatch(text)
    if match and float(match.group(1)) <= 100:
        return "p", float(match.group(1))
    match = _MEAN_STD.fullmatch(text)
    if match:
        k = 0.0 if text == "mean" else float(match.group(1) or 1)
        if k > 0 and samples is not None and samples < 2:
            raise InputError(
                f"{name} {statistic}: the standard deviation needs at least "
                f"2 sampled machines, got {samples}"
            )
        return "mean+std", k
    raise InputError(
        f"{name}: unknown statistic {statistic!r} (use pNN, a percentile from "
        "0 to 100 such as p90, or mean+Kstd such as mean+2std)"
    )


def robust_statistic(indices: np.ndarray, statistic: str) -> float:
    """``"p90"`` (any percentile ``pNN``) or ``"mean+2std"`` (any ``mean+Kstd``)."""
    kind, value = parse_statistic(statistic)
    if not np.all(np.isfinite(indices)):
        return math.inf
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is inf, said so
        if kind == "p":
            return float(np.percentile(indices, value))
        spread = indices.std(ddof=1) if value and indices.size > 1 else 0.0
        return float(indices.mean() + value * spread)


@dataclass
class RobustResult:
    """What the optimizers need of an evaluation."""

    design: object
    index: float
    completed: bool
    reason: str
    indices: np.ndarray
    oscillating: bool = False  # oscillating machines are counted in ``indices`` as inf


class RobustSimulation:
    """Evaluate designs on a fixed set of machines and score a statistic of the index.

    Satisfies :class:`hydroservo.studies.optimize.SimulationLike`, so ``optimize(simulation=...)``
    takes it in place of a :class:`~hydroservo.simulation.run.Simulation`.

    Parameters
    ----------
    simulation : Simulation
        The nominal set-up (its machine carries the stability constraint).
    machines : list of Machine
        The sampled machines (the same ones at every evaluation: common random numbers).
    statistic : str
        ``pNN`` or ``mean+Kstd`` of the per-machine indices (see :func:`parse_statistic`).
    runner : BatchRunner, optional
        Runs the samples (default: in this process).
    uncertainty : Uncertainty, optional
        What the machines were sampled from, with ``source`` (its file) recorded in a run
        folder's settings (:meth:`run_settings`).
    """

    def __init__(
        self,
        simulation: Simulation,
        machines: list[Machine],
        statistic: str = "p90",
        runner: BatchRunner | None = None,
        uncertainty=None,
        source: str | None = None,
    ):
        parse_statistic(statistic, "statistic", len(machines))  # validates the name
        self.uncertainty, self.source = uncertainty, source
        self.nominal = simulation
        self.machine = simulation.machine
        self.contour, self.index, self.dt = simulation.contour, simulation.index, simulation.dt
        self.time_limit = simulation.time_limit
        self.machines = machines
        self.statistic = statistic
        self.runner = runner or BatchRunner(simulation, workers=1)

    @classmethod
    def sampled(
        cls,
        simulation: Simulation,
        uncertainty,
        samples: int = 32,
        statistic: str = "p90",
        seed: int = 0,
        workers: int | None = None,
        scheduler: str | None = None,
    ) -> RobustSimulation:
        """Sample ``samples`` machines from ``uncertainty`` (an Uncertainty or its file)
        around the simulation's machine, run by a pool of ``workers`` (or a Dask
        ``scheduler``). Use it as a context manager to stop the pool:

        >>> with RobustSimulation.sampled(Simulation(), "spread.toml", 8) as sim:   # doctest: +SKIP
        ...     result = optimize("B", simulation=sim)
        """
        from hydroservo.io import options
        from hydroservo.studies.uncertainty import Uncertainty, load_uncertainty, sample_machines

        options.count(samples, "robust_samples", 1, options.MAX_ROBUST_SAMPLES)
        parse_statistic(statistic, "statistic", samples)
        source = None
        if not isinstance(uncertainty, Uncertainty):
            from pathlib import Path

            source = (
                str(Path(uncertainty).resolve())
                if Path(uncertainty).is_file()
                else str(uncertainty)
            )
            uncertainty = load_uncertainty(uncertainty)
        machines = sample_machines(
            simulation.machine, uncertainty.sample(simulation.machine, samples, seed)
        )
        runner = BatchRunner(simulation, workers, scheduler)
        robust = cls(simulation, machines, statistic, runner, uncertainty, source)
        robust._owns_runner = True
        return robust

    def __enter__(self) -> RobustSimulation:
        if getattr(self, "_owns_runner", False):
            self.runner.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if getattr(self, "_owns_runner", False):
            self.runner.__exit__(*exc)

    def with_dt(self, dt: float) -> RobustSimulation:
        """The same machines and statistic at another time step (run in this process)."""
        return RobustSimulation(
            self.nominal.with_dt(dt),
            self.machines,
            self.statistic,
            uncertainty=self.uncertainty,
            source=self.source,
        )

    def run_settings(self) -> tuple[dict, dict]:
        """What a run folder records of this set-up: ``(settings, content)``, the robust
        statistic, the number of sampled machines and the uncertainty (its file as the
        setting, its contents and the sampled machines fingerprinted)."""
        return (
            {
                "uncertainty": self.source,
                "robust_samples": len(self.machines),
                "statistic": self.statistic,
            },
            {"uncertainty": (self.uncertainty, self.machines)},
        )

    def run(self, design, command=None) -> RobustResult:
        results = self.runner([(design, m) for m in self.machines])
        # a sampled machine that oscillates counts as failed, like one that diverged
        indices = np.array(
            [
                r["index"] if r["completed"] and not r.get("oscillating") else math.inf
                for r in results
            ]
        )
        value = robust_statistic(indices, self.statistic)
        failed = int(np.sum(~np.isfinite(indices)))
        if failed:
            reason = f"{failed} sampled machines failed (diverged, incomplete or oscillating)"
        elif not math.isfinite(value):  # never "completed" without a value
            reason = f"the {self.statistic} of the sampled indices is not finite (overflow)"
        else:
            reason = "completed"
        return RobustResult(design, value, math.isfinite(value), reason, indices)
