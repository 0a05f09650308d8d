"""scipy's Nelder-Mead, Powell and L-BFGS-B as registered methods.

These methods minimise the objective plus a quadratic penalty on violated margins
(``Problem.penalized``) in the bounded scaled coordinates; whatever they end on, the
reported optimum is the best trial that meets the margins (see ``optimize``). All three
are deterministic: the seed is recorded with the result and changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize as sciopt

from hydroservo.studies.optimize.methods import register
from hydroservo.studies.optimize.problem import Problem

__all__ = ["ScipyMethod", "ScipySettings", "run_scipy", "scipy_message", "SCIPY_METHODS"]

SCIPY_METHODS = {"nelder-mead": "Nelder-Mead", "powell": "Powell", "l-bfgs-b": "L-BFGS-B"}
INITIAL_STEP = 0.1  # scaled-coordinate size of the first simplex / finite differences


@dataclass(frozen=True)
class ScipySettings:
    """Settings of the scipy methods.

    Attributes
    ----------
    initial_step : float
        Scaled-coordinate size of Nelder-Mead's first simplex (0.1: about 10 %).
    finite_difference_step : float
        L-BFGS-B's finite-difference step in scaled coordinates (the index is not smooth
        at the scale of rounding, so a fraction of a percent, not scipy's 1e-8).
    """

    initial_step: float = INITIAL_STEP
    finite_difference_step: float = 1e-3


def run_scipy(problem: Problem, method: str, settings: ScipySettings = ScipySettings()) -> str:
    """Run one scipy method from u = 0; returns scipy's message."""
    n = problem.space.dimension
    reference = problem.trial(np.zeros(n)).value
    bounds = list(zip(problem.space.lower, problem.space.upper))
    options: dict = {"maxfev": problem.max_evals} if method != "l-bfgs-b" else {}
    if method == "nelder-mead":
        simplex = np.vstack([np.zeros(n), settings.initial_step * np.eye(n)])
        options.update(initial_simplex=simplex, xatol=1e-4, fatol=1e-6 * reference)
    elif method == "l-bfgs-b":
        options.update(eps=settings.finite_difference_step, maxfun=problem.max_evals)
    elif method == "powell":
        options.update(xtol=1e-3, ftol=1e-6)
    try:
        result = sciopt.minimize(
            problem.penalized,
            np.zeros(n),
            args=(reference,),
            method=SCIPY_METHODS[method],
            bounds=bounds,
            options=options,
        )
    except Problem.Budget:
        return "evaluation budget used up"
    return scipy_message(method, str(result.message))


# What scipy's bare status words mean (scipy >= 1.15 reports L-BFGS-B's abnormal stop as
# "ABNORMAL: " with no detail).
STATUS_MEANINGS = {
    "ABNORMAL": "the line search found no lower value along the search direction within "
    "its 20 trials (the penalized index is not smooth enough at the "
    "finite-difference step for a gradient method); the best design found "
    "so far is kept",
}


def scipy_message(method: str, message: str) -> str:
    """scipy's stop message, with a bare status word (``"ABNORMAL: "``) explained."""
    status, _, detail = message.partition(":")
    if not detail.strip() and status.strip() in STATUS_MEANINGS:
        return f"{method} stopped ({status.strip()}): {STATUS_MEANINGS[status.strip()]}"
    return message


class ScipyMethod:
    """One scipy method as a registered method (deterministic: the seed is ignored)."""

    stochastic = False
    settings_type = ScipySettings

    def __init__(self, name: str):
        self.name = name

    def run(self, problem: Problem, seed: int | None, settings: ScipySettings) -> str:
        return run_scipy(problem, self.name, settings)


for _name in SCIPY_METHODS:
    register(ScipyMethod(_name))
