"""The paper's hill climbing (OPTIM, Fig. 8; docs/model.md section 5), with gradient projection.

At a base point the gradient of the objective is taken by perturbing each scaled
coordinate in turn (forward differences). The step goes along the negative gradient by
the length that would, to first order, lower the objective by a fraction lambda of its
value. The actual change is compared with the desired one: the greater the improvement,
the more lambda grows (``lambda *= 1 + ratio``, capped); no change leaves it; a worse point is
not kept and lambda shrinks. The search ends when the improvement stalls.

Constraints (the stability margins and the bounds) are handled so that the search can move
along them (docs/model.md section 6: a plain penalty stalls on the margin boundary): the step
direction is the negative gradient projected onto the tangent of the active constraints
(Rosen's gradient projection, releasing constraints whose multiplier says the gradient
points into the feasible side), and a trial point that leaves the feasible region is
brought back onto it by Newton steps on the violated margins before it is simulated.
``constraints="penalty"`` gives the plain quadratic-penalty variant for comparison.

The method is deterministic: the seed is recorded with the result and changes nothing.
Its step is computed with :mod:`hydroservo.studies.optimize.exact` rather than the BLAS, so that
it is the same on every machine (the BLAS's kernels, chosen per CPU, round differently).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.studies.optimize import exact
from hydroservo.studies.optimize.methods import register
from hydroservo.studies.optimize.problem import Problem

__all__ = ["HillClimb", "HillClimbSettings", "hill_climb"]


@dataclass(frozen=True)
class HillClimbSettings:
    """Settings of the paper's hill climbing.

    Attributes
    ----------
    perturbation : float
        Relative parameter perturbation for the gradient (0.01 = 1 %).
    lambda0 : float
        Initial desired fractional improvement per step (0.1).
    lambda_min, lambda_max : float
        The search stops when lambda falls below lambda_min; lambda never exceeds lambda_max.
    grow_max : float
        Largest factor by which lambda grows after one step.
    shrink : float
        Factor applied to lambda after a worse point.
    max_step : float
        Largest change of any scaled coordinate in one step (ln 1.65 = 0.5).
    active_tolerance : float
        A normalised margin slack below this counts as an active constraint.
    stall_iterations, stall_tolerance : int, float
        Stop when the last ``stall_iterations`` accepted steps together improved the
        objective by less than this fraction.
    constraints : {"projection", "penalty"}
        How the stability constraint is handled.
    """

    perturbation: float = 0.01
    lambda0: float = 0.1
    lambda_min: float = 1e-4
    lambda_max: float = 1.0
    grow_max: float = 2.0
    shrink: float = 0.5
    max_step: float = 0.5
    active_tolerance: float = 0.02
    stall_iterations: int = 15
    stall_tolerance: float = 1e-3
    constraints: str = "projection"


def _project(g: np.ndarray, normals: list[np.ndarray]) -> np.ndarray:
    """-g projected onto the tangent of the active constraints (normals point inward),
    dropping constraints that do not block the descent (negative multipliers)."""
    active = list(normals)
    while True:
        if not active:
            return -g
        N = np.column_stack(active)
        # Multipliers of g = N mu; a constraint with mu < 0 does not hold the descent back.
        mu = exact.least_squares(N, g)
        if np.all(mu >= -1e-12):
            return -(g - exact.matvec(N, mu))
        active.pop(int(np.argmin(mu)))


def hill_climb(problem: Problem, settings: HillClimbSettings = HillClimbSettings()) -> str:
    """Run the hill climbing on ``problem`` from u = 0; returns why it stopped."""
    space = problem.space
    s = settings
    use_projection = s.constraints == "projection" and problem.stability.enabled
    n = space.dimension
    u = np.zeros(n)

    def value(trial):
        if use_projection or not problem.stability.enabled:
            return trial.value
        violation = float(np.sum(np.minimum(np.asarray(trial.slack), 0.0) ** 2))
        return trial.value + 100.0 * reference * violation

    m = len(problem.slack(u))  # number of constraints
    base = problem.trial(u)
    if use_projection and not base.feasible:
        # Move the start onto the margins first (constraint evaluations only).
        J = np.zeros((m, n))
        c = problem.slack(u)
        for i in range(n):
            ui = u.copy()
            ui[i] += math.log1p(s.perturbation)
            J[:, i] = (problem.slack(ui) - c) / math.log1p(s.perturbation)
        restored = _restore(problem, u, J, iterations=20)
        if restored is None:
            return "the start design breaks the margins and could not be moved onto them"
        u = restored
        base = problem.trial(u)
    if not base.completed:
        return "the start design does not complete the contour"
    reference = base.value
    f0 = value(base)
    c0 = np.asarray(base.slack)
    lam = s.lambda0
    delta = math.log1p(s.perturbation)
    accepted: list[float] = [f0]
    while True:
        # Gradient of the objective and Jacobian of the margins, one coordinate at a time.
        g = np.zeros(n)
        J = np.zeros((m, n))
        for i in range(n):
            step = delta if u[i] + delta <= space.upper[i] else -delta
            ui = u.copy()
            ui[i] += step
            t = problem.trial(ui)
            g[i] = (value(t) - f0) / step if math.isfinite(t.value) else math.inf * np.sign(step)
            if use_projection:
                J[:, i] = (np.asarray(t.slack) - c0) / step
        if not np.all(np.isfinite(g)):
            g = np.where(np.isfinite(g), g, np.sign(g) * 1e3 * abs(f0))
        normals = []
        if use_projection:
            normals += [J[j] for j in range(m) if c0[j] <= s.active_tolerance and np.any(J[j])]
        for i in range(n):
            if u[i] >= space.upper[i] - 1e-9:
                normals.append(-np.eye(n)[i])
            elif u[i] <= space.lower[i] + 1e-9:
                normals.append(np.eye(n)[i])
        d = _project(g, normals)
        if exact.norm(d) < 1e-12 * max(1.0, exact.norm(g)):
            return "converged: the projected gradient vanishes (a constrained stationary point)"
        while True:
            step_vec = lam * f0 * d / exact.dot(d, d)
            biggest = np.max(np.abs(step_vec))
            if biggest > s.max_step:
                step_vec *= s.max_step / biggest
            trial_u = space.clip(u + step_vec)
            if use_projection:
                trial_u = _restore(problem, trial_u, J)
            trial = problem.trial(trial_u) if trial_u is not None else None
            f_new = value(trial) if trial is not None else math.inf
            ok = trial is not None and trial.completed and (trial.feasible or not use_projection)
            if ok and f_new < f0:
                ratio = (f0 - f_new) / (lam * f0)
                lam = min(lam * (1.0 + min(ratio, s.grow_max - 1.0)), s.lambda_max)
                u, f0, c0 = trial_u, f_new, np.asarray(trial.slack)
                accepted.append(f0)
                break
            lam *= s.shrink
            if lam < s.lambda_min:
                return f"converged: step size lambda fell below {s.lambda_min:g}"
        if len(accepted) > s.stall_iterations:
            old = accepted[-1 - s.stall_iterations]
            if (old - f0) < s.stall_tolerance * old:
                return (
                    f"converged: the last {s.stall_iterations} steps improved the index by "
                    f"less than {s.stall_tolerance:.0e}"
                )


def _restore(problem: Problem, u: np.ndarray, J: np.ndarray, iterations: int = 6):
    """Move u back into the region where the margins are met (Newton steps on the violated
    constraints, with the Jacobian of the base point); None if that fails."""
    space = problem.space
    for _ in range(iterations):
        c = problem.slack(u)
        violated = [j for j in range(len(c)) if c[j] < 0.0]
        if not violated:
            return u
        A = J[violated]
        if not np.any(A):
            return None
        # Smallest move with A du = -c (plus a small margin into the feasible side).
        du = exact.least_squares(A, -(c[violated] - 1e-4))
        u = space.clip(u + du)
    return u if np.all(problem.slack(u) >= 0.0) else None


class HillClimb:
    """The paper's hill climbing as a registered method (deterministic: seed ignored)."""

    name = "hill-climb"
    stochastic = False
    settings_type = HillClimbSettings

    def run(self, problem: Problem, seed: int | None, settings: HillClimbSettings) -> str:
        try:
            return hill_climb(problem, settings)
        except Problem.Budget:
            return "evaluation budget used up"


register(HillClimb())
