"""The optimization problem: objective, stability constraint, evaluation cache and history.

Every evaluation (a *trial*) is recorded, appended to a JSON-lines file as it finishes,
and cached by its exact coordinates; the n-th line is trial n. A point the optimizer asks
for again is the same trial, returned without a new line or any budget. Resuming a run
replays the (deterministic, seeded) optimizer from the start: trials already in the file
are returned from the cache
without simulating, so a resumed run ends exactly where an uninterrupted one would.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hydroservo.io.files import json_ready
from hydroservo.io.runfolder import JsonLines
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.progress import ProgressCallback, Reporter
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.margins import constraint_margins
from hydroservo.studies.optimize.space import ParameterSpace

__all__ = ["Trial", "Problem", "SimulationLike", "index_objective"]


@runtime_checkable
class SimulationLike(Protocol):
    """What the optimizers need of a simulation set-up.

    :class:`hydroservo.simulation.run.Simulation` (one machine) and
    :class:`hydroservo.studies.robust.RobustSimulation` (a statistic over sampled machines)
    satisfy it.

    Attributes
    ----------
    machine : Machine
        The (nominal) machine: the stability constraint is computed on it.
    dt : float
        Time step, s.
    """

    machine: Any
    dt: float

    def run(self, design, command=None) -> Evaluation:
        """Simulate ``design`` (following ``command`` if given); an object with at least
        ``design``, ``index``, ``completed``, ``reason`` and ``oscillating``."""
        ...

    def with_dt(self, dt: float) -> SimulationLike:
        """The same set-up at another time step (for the dt/4 check)."""
        ...


SLACK_CAP = 1e300


def index_objective(ev: Evaluation) -> float:
    """The performance index (inf if the run did not complete)."""
    return ev.index


@dataclass
class Trial:
    """One evaluation of the problem at scaled coordinates u."""

    n: int
    u: list[float]
    design: dict[str, float]
    value: float  # objective (inf if the simulation did not complete)
    index: float
    completed: bool
    reason: str
    slack: list[float]  # normalised constraint values, >= 0 when met
    feasible: bool  # completed, not oscillating, stability met (or not required)
    seconds: float
    oscillating: bool = False  # completed in a sustained oscillation (Evaluation.oscillating)
    cached: bool = field(default=False, repr=False)

    def to_json(self) -> str:
        keys = (
            "n",
            "u",
            "design",
            "value",
            "index",
            "completed",
            "oscillating",
            "reason",
            "slack",
            "feasible",
            "seconds",
        )
        data = {k: getattr(self, k) for k in keys}
        # JSON has no inf: an unbounded slack (no stability requirement) keeps its sign
        data["slack"] = [min(max(s, -SLACK_CAP), SLACK_CAP) for s in self.slack]
        return json.dumps(json_ready(data))

    @classmethod
    def from_json(cls, line: str) -> Trial:
        """The trial of one history line (see :meth:`to_json`)."""
        return cls.from_dict(json.loads(line))

    @classmethod
    def from_dict(cls, data: dict) -> Trial:
        """The trial of one parsed history record."""
        data = dict(data)
        inf = math.inf
        data["value"] = inf if data["value"] is None else data["value"]
        data["index"] = inf if data["index"] is None else data["index"]
        data["slack"] = [(-inf if s is None else s) for s in data["slack"]]
        return cls(**data, cached=True)


class Problem:
    """Minimise an objective of the evaluation over a parameter space.

    Parameters
    ----------
    simulation : SimulationLike
    space : ParameterSpace
    objective : callable
        Evaluation -> float to minimise (default: the index).
    stability : StabilityRequirement
        Margins required of every design reported as the optimum.
    history_path : Path, optional
        JSON-lines file each trial is appended to as it finishes.
    resume : bool
        Load the trials already in ``history_path`` into the cache first.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after each trial (``item`` the
        Trial, ``best`` the best feasible objective so far, ``total`` the budget).
    max_evals : int
        Trials beyond this raise ``Budget`` (the optimizers stop on it).
    command_builder : callable, optional
        ``(design, extras) -> CommandTable`` for spaces with extra parameters.
    """

    class Budget(Exception):
        """The evaluation budget is used up."""

    def __init__(
        self,
        simulation: SimulationLike,
        space: ParameterSpace,
        objective: Callable[[Evaluation], float] = index_objective,
        stability: StabilityRequirement | None = None,
        history_path: Path | None = None,
        resume: bool = False,
        progress: ProgressCallback | None = None,
        max_evals: int = 2000,
        command_builder: Callable | None = None,
        stage: str = "optimize",
    ):
        self.simulation = simulation
        self.space = space
        self.objective = objective
        self.stability = StabilityRequirement() if stability is None else stability
        self.progress = Reporter(progress, total=max_evals, stage=stage)
        self.max_evals = max_evals
        self.command_builder = command_builder
        self.history: list[Trial] = []
        self._cache: dict[tuple, Trial] = {}
        self._slack_cache: dict[tuple, np.ndarray] = {}
        self._seen: dict[tuple, Trial] = {}  # the trials of this run, by coordinates
        self.repeats = 0  # requests for a point already evaluated
        self._file = None
        if history_path is not None:
            # a line cut off when the run was killed is dropped (runfolder.JsonLines)
            self._file = JsonLines(history_path).open(resume)
            for record in self._file.records:
                try:
                    trial = Trial.from_dict(record)
                    self._cache[tuple(float(x) for x in trial.u)] = trial
                except (ValueError, TypeError, KeyError):
                    continue  # not a trial of this version: evaluated again

    def close(self) -> None:
        """Close the history file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    @staticmethod
    def _key(u: np.ndarray) -> tuple:
        return tuple(float(x) for x in u)

    def slack(self, u: np.ndarray) -> np.ndarray:
        """Normalised stability-constraint values at u (>= 0 when met; on a cylinder the
        least over its stroke and directions:
        :func:`~hydroservo.simulation.margins.constraint_margins`); cheap, no simulation."""
        key = self._key(u)
        if key not in self._slack_cache:
            if not self.stability.enabled:
                self._slack_cache[key] = np.full(4, np.inf)
            else:
                every = constraint_margins(self.space.design(u), self.simulation.machine)
                self._slack_cache[key] = np.min([self.stability.slack(m) for m in every], 0)
        return self._slack_cache[key]

    def trial(self, u: np.ndarray) -> Trial:
        """Evaluate (or recall) the design at u and record it in the history."""
        u = np.asarray(u, dtype=float)
        key = self._key(u)
        if key in self._seen:
            # Asked again for a point of this run (scipy re-evaluates its start, the hill
            # climbing returns to its base point): the same evaluation, not a new one, so
            # it takes no budget and no line of the history.
            self.repeats += 1
            if self.repeats > self.max_evals:
                raise Problem.Budget()
            return self._seen[key]
        if len(self.history) >= self.max_evals:
            raise Problem.Budget()
        if key in self._cache:
            cached = self._cache[key]
            trial = Trial(**{**cached.__dict__, "n": len(self.history)})
            trial.cached = True
        else:
            start = time.perf_counter()
            slack = self.slack(u)
            design = self.space.design(u)
            command = None
            if self.space.command_extra:
                command = self.command_builder(design, self.space.command_extras(u))
            ev = self.simulation.run(design, command)
            value = float(self.objective(ev)) if ev.completed else math.inf
            met = bool(np.all(slack >= 0.0))
            oscillating = bool(getattr(ev, "oscillating", False))
            trial = Trial(
                n=len(self.history),
                u=list(key),
                design={**ev.design.as_dict(), **self.space.extras(u)},
                value=value,
                index=float(ev.index),
                completed=ev.completed,
                reason=ev.reason,
                slack=[float(s) for s in slack],
                feasible=(ev.completed and not oscillating and met and math.isfinite(value)),
                seconds=time.perf_counter() - start,
                oscillating=oscillating,
            )
            self._cache[key] = trial
            if self._file is not None:
                self._file.append(trial.to_json())
        self.history.append(trial)
        self._seen[key] = trial
        self.progress(trial, best=trial.value if trial.feasible else None)
        return trial

    def best_feasible(self) -> list[Trial]:
        """Feasible trials, best objective first."""
        return sorted((t for t in self.history if t.feasible), key=lambda t: (t.value, t.n))

    def penalized(self, u: np.ndarray, reference: float) -> float:
        """Objective plus a quadratic penalty for violated margins (for the scipy and
        CMA-ES methods); an incomplete run scores 100 x the reference."""
        trial = self.trial(u)
        violation = float(np.sum(np.minimum(np.asarray(trial.slack), 0.0) ** 2))
        violation = min(violation, 1e6)
        value = trial.value if math.isfinite(trial.value) else 100.0 * reference
        return value + 100.0 * reference * violation
