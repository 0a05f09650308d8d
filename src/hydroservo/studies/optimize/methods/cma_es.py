"""CMA-ES (the ``cma`` package) as a registered method: stochastic, the seed repeats a run.

It minimises the objective plus a quadratic penalty on violated margins
(``Problem.penalized``) in the bounded scaled coordinates; the reported optimum is the best
trial that meets the margins (see ``optimize``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydroservo.studies.optimize.methods import register
from hydroservo.studies.optimize.problem import Problem

__all__ = ["CMAES", "CMASettings", "run_cma"]


@dataclass(frozen=True)
class CMASettings:
    """Settings of CMA-ES.

    Attributes
    ----------
    sigma0 : float
        Initial step size in scaled coordinates (0.3: about 35 %).
    popsize : int, optional
        Population per generation (default: the package's, 4 + 3 ln n).
    """

    sigma0: float = 0.3
    popsize: int | None = None


def run_cma(
    problem: Problem, seed: int | None = None, sigma0: float = 0.3, popsize: int | None = None
) -> str:
    """Run CMA-ES (the ``cma`` package) from u = 0 with bounds; returns its stop reason."""
    import cma

    n = problem.space.dimension
    reference = problem.trial(np.zeros(n)).value
    options = {
        "bounds": [list(problem.space.lower), list(problem.space.upper)],
        "seed": 1 if seed is None else int(seed) + 1,
        "verbose": -9,
        "maxfevals": problem.max_evals,
        "tolfun": 1e-6 * reference,
    }
    if popsize:
        options["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(np.zeros(n), sigma0, options)
    try:
        while not es.stop():
            candidates = es.ask()
            es.tell(candidates, [problem.penalized(np.asarray(c), reference) for c in candidates])
    except Problem.Budget:
        return "evaluation budget used up"
    return ", ".join(f"{k}={v}" for k, v in es.stop().items())


class CMAES:
    """CMA-ES as a registered method (stochastic: the same seed repeats the run exactly)."""

    name = "cma-es"
    stochastic = True
    settings_type = CMASettings

    def run(self, problem: Problem, seed: int | None, settings: CMASettings) -> str:
        return run_cma(problem, seed, settings.sigma0, settings.popsize)


register(CMAES())
