"""The fit: weighted least squares of the measured signals over machine parameters.

Residuals are ``(simulated - measured) / noise`` of every measured signal of every
experiment (the noise level of each signal estimated from its samples, or given; a
quantised signal's samples at least the quantisation noise of their own resolution), so
the cost is a chi-square. The parameters are fitted as logarithms within their bounds:
a global stage (CMA-ES over the whole box, so that a start a factor 2 off still finds
the basin), then a local finish (``scipy.optimize.least_squares``, trust-region
reflective) from the global best and from the start, the better kept. How the
simulations are spent on a long record is a :class:`FitStrategy`: by default in two
threads, the global stage on the first ``GLOBAL_WINDOW_S`` of each experiment and one
local fit from the better of its best and the start, stopped at ``TOLERANCE_CHI2``, at a
time step chosen from the data and checked at the optimum (:func:`time_step_shift`);
``REFERENCE_STRATEGY`` is the fit as it was before (one thread, the global stage on the
whole record, two local fits to 1e-10, the default step).

Coulomb friction and backlash make the simulated signals piecewise smooth in TF and
thetaD (a friction event comes and goes as a parameter moves), so the Jacobian is taken
by central differences over a step of ``FD_STEP`` in the logarithm (0.1 %), wide enough
to average over those kinks and small against the 1 % the estimates are wanted to.

Uncertainty: the covariance from the Jacobian at the optimum, ``s^2 (J^T J)^-1`` with
the residual variance ``s^2`` of the fit, widened by the residuals' lag-one
autocorrelation (an AR(1) estimate of the samples that are really independent). The
interval is trusted where the true cost at its two ends (moving the other parameters
along with it, as the profile does) rises as the quadratic model says; where it does
not, the interval is found by profile likelihood instead (the parameter fixed, the others
fitted again, until the cost has risen by the chi-square quantile).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hydroservo.errors import InputError
from hydroservo.io.units import current_report_units
from hydroservo.model import kernel
from hydroservo.model.machine import Machine
from hydroservo.studies.identify.measurement import NOISE_FLOOR
from hydroservo.studies.identify.model import Experiment
from hydroservo.studies.identify.parameters import FitParameter, machine_with
from hydroservo.studies.identify.start import GAP_GRID, GAP_SIDES, PRESSING

__all__ = [
    "Fit",
    "fit",
    "FitStrategy",
    "REFERENCE_STRATEGY",
    "CHI2_95",
    "FD_STEP",
    "BUDGET_PER_PARAMETER",
]

FD_STEP = 1e-3  # central-difference step in log(value): 0.1 %
SINGULAR = 1e-8  # a singular value below this fraction of the largest is none
GAP_SEARCH_STEPS = 8  # golden-section steps of a motor's place in the backlash
CHI2_95 = 3.841458820694124  # chi-square quantile, 1 degree of freedom, 95 %
Z_95 = 1.959963984540054
# the interval is trusted if the cost at its ends rises within this factor of 3.84
TRUST_RANGE = (0.5, 2.0)
DIVERGED_RESIDUAL = 1e6  # per sample of a run that diverged before the end


# the local stage stops once a step changes the chi-square by less than this (absolute,
# in units of the residual variance): far inside the 3.84 an interval's end rises by
TOLERANCE_CHI2 = 0.01
# time steps tried for a fit (multiples of the default, the largest first), at most the
# data's sample period; the step's error may move the fitted values by at most
# TIME_STEP_SHIFT of their standard deviations (near the start to choose it; at the
# optimum, else the fit is made again at half the step)
TIME_STEP_FACTORS = (8, 4, 2)
TIME_STEP_SHIFT = 0.1
# the global stage searches this much of each experiment's start, s (its moves show the
# basin; the local fit on the whole record then finds the optimum)
GLOBAL_WINDOW_S = 20.0
# the simulations a fit may spend, per fitted value (``FitStrategy.budget_per_parameter``);
# a local stage whose best point presses on a bound may spend this fraction of them (a
# fit whose values run to their bounds cannot reach the data inside them), then stops
BUDGET_PER_PARAMETER = 150
AT_BOUND_BUDGET = 0.25


@dataclass(frozen=True)
class FitStrategy:
    """How a fit spends its simulations.

    Attributes
    ----------
    workers : int
        Simulations run at once, in threads (the compiled kernels release the GIL): the
        Jacobian's columns and the global stage's population.
    global_window_s : float or None
        The global stage (CMA-ES) searches the first this many seconds of each
        experiment, then one local fit on the whole runs from the best of its best and
        the start; None: the global stage on the whole, then local fits from its best
        and from the start, the better kept.
    tolerance : {"intervals", "tight"}
        The local stage's stop: "intervals", once a step changes the chi-square by less
        than ``TOLERANCE_CHI2`` (a hundredth of a sigma's worth); "tight", at 1e-10 of it.
    choose_time_step : bool
        When no time step is given: the largest of ``TIME_STEP_FACTORS`` times the
        default (at most the sample period) whose run on the starting machine agrees with
        the run at a quarter of it (:meth:`Fit.choose_time_step`); else the default.
    reuse_grid : bool
        Sample each experiment's command on the simulation grid once, not at every run.
    budget_per_parameter : int or None
        The simulations the fit may spend, per fitted value (None: no limit): once its
        local stage has spent them (or ``AT_BOUND_BUDGET`` of them of its own while its
        best point presses on a bound), the fit stops where it is, its intervals the Jacobian's
        there, and says so (``Fit.stopped``).
    """

    workers: int = 2
    global_window_s: float | None = GLOBAL_WINDOW_S
    tolerance: str = "intervals"
    choose_time_step: bool = True
    reuse_grid: bool = True
    budget_per_parameter: int | None = BUDGET_PER_PARAMETER


# The fit as it was before issue 23 (benchmarks/bench_identify_long.py times it).
REFERENCE_STRATEGY = FitStrategy(
    workers=1,
    global_window_s=None,
    tolerance="tight",
    choose_time_step=False,
    reuse_grid=False,
    budget_per_parameter=None,
)


class Fit:
    """The residual function of a set of experiments and the fit's machinery.

    Parameters
    ----------
    experiments : sequence of Experiment
    machine : Machine
        The starting machine (values not fitted stay as they are).
    parameters : sequence of FitParameter
    noise : dict, optional
        A given noise level per signal name (``{"x": 2e-6}``, in the signal's unit);
        the others estimated from each experiment's samples.
    strategy : FitStrategy, optional
        How the simulations are spent (default ``FitStrategy()``).
    """

    def __init__(
        self,
        experiments: Sequence[Experiment],
        machine: Machine,
        parameters: Sequence[FitParameter],
        noise: dict[str, float] | None = None,
        strategy: FitStrategy | None = None,
    ):
        self.strategy = FitStrategy() if strategy is None else strategy
        self.experiments = list(experiments)
        for e in self.experiments:
            e.reuse_grid = self.strategy.reuse_grid
        self.machine = machine
        self.parameters = list(parameters)
        self.low = np.log([p.low for p in self.parameters])
        self.high = np.log([p.high for p in self.parameters])
        self.start = np.log([p.start for p in self.parameters])
        self.noise: list[dict[str, float]] = []
        self.sigmas: list[dict[str, np.ndarray]] = []
        self.masks: list[dict[str, np.ndarray]] = []
        given = noise or {}
        self.given_noise = dict(given)
        for e in self.experiments:
            levels, sigmas, masks = {}, {}, {}
            estimates = e.measurement.noise()
            per_sample = e.measurement.noise_per_sample()
            for name, values in e.measurement.signals.items():
                ok = np.isfinite(values)
                span = float(np.ptp(values[ok])) if ok.any() else 0.0
                floor = NOISE_FLOOR * span
                if name in given:
                    levels[name] = float(given[name])
                    sigma = np.full(values.shape, levels[name])
                else:
                    levels[name] = max(estimates[name], floor)
                    sigma = np.maximum(per_sample[name], floor)
                # a signal without noise or range (one value throughout) tells nothing
                ok &= sigma > 0
                levels[name] = levels[name] if ok.any() else 0.0
                masks[name] = ok
                sigmas[name] = sigma[ok]
            self.noise.append(levels)
            self.sigmas.append(sigmas)
            self.masks.append(masks)
        self.size = sum(int(m.sum()) for masks in self.masks for m in masks.values())
        if self.size == 0:
            raise InputError(
                "identify: nothing to fit: every measured signal keeps one value throughout"
            )
        self.evaluations = 0
        per = self.strategy.budget_per_parameter
        self.budget = None if per is None else per * len(self.parameters)
        # why the fit stopped at its budget ("" while it has not)
        self.stopped = ""
        self.choose_start_gaps(self.start)

    def _axis_costs(self, n: int, machine: Machine, gaps: dict[str, float]) -> dict:
        """Experiment ``n`` simulated with the motors of axes at rest at ``gaps`` in the
        backlash: the chi-square of each of those axes' signals."""
        e = self.experiments[n]
        sim, status = e.with_gaps({a: (g, "") for a, g in gaps.items()}).simulate(machine)
        out = {}
        for axis in gaps:
            total = 0.0
            for name, measured in e.measurement.signals.items():
                ok = self.masks[n][name]
                if name[-1] == axis and ok.any():
                    r = (sim[name][ok] - measured[ok]) / self.sigmas[n][name]
                    total += float(r @ r) if np.all(np.isfinite(r)) else math.inf
            out[axis] = math.inf if status == "diverged" else total
        return out

    def choose_start_gaps(self, theta: np.ndarray, refine: bool = False) -> float:
        """For each axis that starts at rest, where its motor is in the backlash (-1 ..
        +1 of thetaD, :mod:`.start`), or pressing: the place whose simulation at
        ``theta`` fits that axis's signals best (the axes at once, each judged by its own
        signals).

        Parameters
        ----------
        theta : ndarray
            Where (log-values).
        refine : bool
            False: of the two sides and the centre only (far apart, so that a starting
            machine far off still tells them apart; where the place lies between them
            is what the other values, wrong there, would bend it to). True (on a fitted
            machine): ``GAP_GRID``, then a golden-section search between the best
            place's neighbours.

        Returns
        -------
        float
            The largest change of a place (0 if none changed; always on a drive machine,
            whose start is its steady state).
        """
        if self.machine.drive:
            return 0.0
        machine = self.machine_at(theta)
        moved = 0.0
        for n, e in enumerate(self.experiments):
            rows = kernel.parameter_rows(e.design, machine)
            sliding = {
                s.axis: (
                    s.gap,
                    f"sliding at its command's creep of "
                    f"{current_report_units().speed_text(s.creep)} (its lag "
                    f"holds more pressure than friction)",
                )
                for a, s in enumerate(e.starts)
                if s.sliding(rows[a])
            }
            axes = [s.axis for s in e.starts if s.at_rest and s.axis not in sliding]
            if not axes:
                self.experiments[n] = e.with_gaps(sliding)
                continue
            best = dict.fromkeys(axes, (0.0, math.inf))
            grid: dict[str, set[float]] = {axis: set() for axis in axes}
            for gap in GAP_GRID if refine else GAP_SIDES:  # ties: the nearest the centre
                for axis, cost in self._axis_costs(n, machine, dict.fromkeys(axes, gap)).items():
                    grid[axis].add(cost)
                    if cost < best[axis][1] or (
                        cost == best[axis][1] and abs(gap) < abs(best[axis][0])
                    ):
                        best[axis] = (gap, cost)
            step = GAP_GRID[1] - GAP_GRID[0]
            searches = {  # an axis whose place changes nothing (never moves) is left
                axis: GoldenSection(max(gap - step, -1.0), min(gap + step, 1.0))
                for axis, (gap, _cost) in best.items()
                if len(grid[axis]) > 1
            }
            for _ in range(GAP_SEARCH_STEPS if searches and refine else 0):
                trial = {axis: search.next() for axis, search in searches.items()}
                for axis, cost in self._axis_costs(n, machine, trial).items():
                    searches[axis].tell(trial[axis], cost)
                    if cost < best[axis][1]:
                        best[axis] = (trial[axis], cost)
            # a settled rest, pressing on the side of the lag, if friction holds it
            pressing = [s.axis for s in e.starts if s.at_rest and s.lag != 0.0]
            if pressing:
                for axis, cost in self._axis_costs(
                    n, machine, dict.fromkeys(pressing, PRESSING)
                ).items():
                    if cost < best[axis][1]:
                        best[axis] = (PRESSING, cost)
            update = {}
            for axis, (gap, _cost) in best.items():
                previous = next(s.gap for s in e.starts if s.axis == axis)
                moved = max(moved, abs(gap - previous))
                where = (
                    "pressing on the side of its lag"
                    if gap == PRESSING
                    else f"at {gap:+.2f} of the backlash (-1, +1: taken up on that side)"
                )
                update[axis] = (
                    gap,
                    f"at rest, the motor {where}: where its first motion fits best",
                )
            self.experiments[n] = e.with_gaps({**update, **sliding})
        return moved

    def choose_time_step(self, default: float) -> float:
        """The time step the fit simulates with (``FitStrategy.choose_time_step``): the
        largest of ``TIME_STEP_FACTORS`` times ``default``, at most the finest sample
        period of the data, whose error would move values fitted near the start by at
        most ``TIME_STEP_SHIFT`` of their standard deviations (:func:`time_step_shift`
        at the start, its Jacobian there, the noise levels as estimated); ``default`` if
        none does. The experiments are set to it (the optimum is checked again:
        :func:`converged_in_time_step`).

        The step the data need is set by what they resolve: a coarse record's residuals
        do not see the fast modes a fine step resolves, while its simulation still has
        as many Runge-Kutta sub-steps as stability needs (``kernel.stable_substeps``).
        """
        period = min(float(np.median(np.diff(e.measurement.t))) for e in self.experiments)
        original = self.experiments
        for factor in TIME_STEP_FACTORS:
            dt = default * factor
            if dt > period * (1 + 1e-9):
                continue
            self._set_experiments([e.at_dt(dt) for e in original])
            r, jac = self.residuals(self.start), self.jacobian(self.start)
            cov = np.linalg.pinv(jac.T @ jac)
            if time_step_shift(self, self.start, r, jac, cov) <= TIME_STEP_SHIFT:
                return dt
        self._set_experiments(original)
        return default

    def window(self, seconds: float) -> Fit:
        """The same problem on the first ``seconds`` of each experiment (its starts and
        time step; itself if none is longer)."""
        if all(e.measurement.duration <= seconds for e in self.experiments):
            return self
        experiments = [e.window(seconds) for e in self.experiments]
        return Fit(experiments, self.machine, self.parameters, self.given_noise, self.strategy)

    def _set_experiments(self, experiments: Sequence[Experiment]) -> None:
        for e in experiments:
            e.reuse_grid = self.strategy.reuse_grid
        self.experiments = list(experiments)

    def machine_at(self, theta: np.ndarray) -> Machine:
        """The machine with the parameters at log-values ``theta``."""
        return machine_with(self.machine, self.parameters, np.exp(theta))

    def simulated(self, theta: np.ndarray) -> list[tuple[dict[str, np.ndarray], str]]:
        """Every experiment simulated at ``theta`` (signals at the measured times, status)."""
        self.evaluations += 1
        return self._simulated(theta)

    def _simulated(self, theta: np.ndarray) -> list[tuple[dict[str, np.ndarray], str]]:
        machine = self.machine_at(theta)
        return [e.simulate(machine) for e in self.experiments]

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Weighted residuals of every measured sample, ``(simulated - measured) / noise``."""
        self.evaluations += 1
        return self._residuals(theta)

    def residuals_many(self, thetas: Sequence[np.ndarray]) -> list[np.ndarray]:
        """:meth:`residuals` at several points, ``strategy.workers`` of them at once."""
        self.evaluations += len(thetas)
        if self.strategy.workers < 2 or len(thetas) < 2:
            return [self._residuals(theta) for theta in thetas]
        return list(_pool(self.strategy.workers).map(self._residuals, thetas))

    def _residuals(self, theta: np.ndarray, experiments=None) -> np.ndarray:
        experiments = self.experiments if experiments is None else experiments
        machine = self.machine_at(theta)
        simulated = [e.simulate(machine) for e in experiments]
        parts = []
        for e, (sim, status), sigmas, masks in zip(experiments, simulated, self.sigmas, self.masks):
            for name, measured in e.measurement.signals.items():
                ok = masks[name]
                r = (sim[name][ok] - measured[ok]) / sigmas[name]
                if status == "diverged" or not np.all(np.isfinite(r)):
                    r = np.full(r.shape, DIVERGED_RESIDUAL)
                parts.append(r)
        return np.concatenate(parts)

    def cost(self, theta: np.ndarray) -> float:
        """The chi-square at ``theta``."""
        r = self.residuals(theta)
        return float(r @ r)

    def jacobian(self, theta: np.ndarray, free: Sequence[int] | None = None) -> np.ndarray:
        """d residuals / d log(value) by central differences over ``FD_STEP`` (the
        columns of ``free`` only, if given; the runs ``strategy.workers`` at once)."""
        free = range(theta.size) if free is None else free
        points = []
        for i in free:
            up, down = theta.copy(), theta.copy()
            up[i] += FD_STEP
            down[i] -= FD_STEP
            points += [up, down]
        r = self.residuals_many(points)
        columns = [(r[2 * k] - r[2 * k + 1]) / (2 * FD_STEP) for k in range(len(r) // 2)]
        return np.column_stack(columns)

    # -- stages ---------------------------------------------------------------------------
    def global_start(self, evaluations: int, seed: int | None = 0) -> tuple[np.ndarray, float]:
        """CMA-ES over the bounds box (scaled to [0, 1] per parameter) from the start:
        the best point found within ``evaluations`` cost evaluations."""
        import cma

        span = self.high - self.low
        z0 = (self.start - self.low) / span
        options = {
            "bounds": [0.0, 1.0],
            "maxfevals": int(evaluations),
            "verbose": -9,
            "seed": (seed or 0) + 1,
            "tolfun": 1e-9,
        }
        if span.size == 1:
            # cma 4.6 keeps the std within a bound-derived maximum by a per-coordinate
            # scaling that is never set up in one dimension (ValueError "not yet
            # initialized" once the search presses on a bound): no maximum there
            options["maxstd"] = math.inf
        best_z, best = z0, self.cost(self.start)
        if evaluations < 2:
            return self.start.copy(), best
        es = cma.CMAEvolutionStrategy(z0, 0.2, options)
        while not es.stop():
            zs = es.ask()
            rs = self.residuals_many([self.low + np.asarray(z) * span for z in zs])
            costs = [float(r @ r) for r in rs]
            es.tell(zs, costs)
            k = int(np.argmin(costs))
            if costs[k] < best:
                best_z, best = np.asarray(zs[k]), costs[k]
        return self.low + best_z * span, best

    def local(self, theta0: np.ndarray, fixed: dict[int, float] | None = None):
        """``least_squares`` from ``theta0`` (parameters of ``fixed`` held at their values).

        Returns
        -------
        theta : ndarray
            The optimum (all parameters).
        cost : float
            Its chi-square.
        residuals, jacobian : ndarray or None
            At the optimum (the Jacobian of the free parameters), as the solver left
            them; None if every parameter was fixed.
        """
        fixed = fixed or {}
        free = [i for i in range(theta0.size) if i not in fixed]
        if not free:
            theta = theta0.copy()
            for i, v in fixed.items():
                theta[i] = v
            return theta, self.cost(theta), None, None

        def full(u):
            theta = theta0.copy()
            theta[free] = u
            for i, v in fixed.items():
                theta[i] = v
            return theta

        lo, hi = self.low[free], self.high[free]
        u0 = np.clip(theta0[free], lo + 1e-12, hi - 1e-12)

        best: list = [math.inf, u0, None]  # the cost, where, its residuals
        started = self.evaluations

        def residuals(u):
            self._spend(1, full(best[1]), started)
            r = self.residuals(full(u))
            if float(r @ r) < best[0]:
                best[:] = [float(r @ r), u, r]
            return r

        def jac(u):
            self._spend(2 * len(free), full(best[1]), started)
            return self.jacobian(full(u), free)

        if self.strategy.tolerance == "tight":
            tolerances = {"xtol": 1e-9, "ftol": 1e-10, "gtol": 1e-10}
        else:  # a step that changes the chi-square by TOLERANCE_CHI2 or less: done
            ftol = min(1e-6, TOLERANCE_CHI2 / max(self.size, 1))
            tolerances = {"xtol": 1e-8, "ftol": ftol, "gtol": 1e-10}
        try:
            result = least_squares(
                residuals,
                u0,
                jac=jac,
                bounds=(lo, hi),
                method="trf",
                x_scale=1.0,
                max_nfev=60,
                **tolerances,
            )
        except BudgetSpent:  # where it was best
            if best[2] is None:
                return theta0.copy(), self.cost(theta0), None, None
            return full(best[1]), best[0], best[2], None
        return full(result.x), float(2 * result.cost), result.fun, result.jac

    def _spend(self, simulations: int, theta: np.ndarray, started: int) -> None:
        """Raise ``BudgetSpent`` (and say why in ``stopped``) if a local stage's next
        ``simulations`` would spend more than the budget, or, while its best point
        ``theta`` presses on a bound, more than ``AT_BOUND_BUDGET`` of it since it
        ``started`` (the fit's count then); once stopped, the fit's finishing runs are
        not limited."""
        if self.budget is None or self.stopped:
            return
        pressing = [
            p.name
            for p, v, low, high in zip(self.parameters, theta, self.low, self.high)
            if min(v - low, high - v) <= 1e-6 * (high - low)
        ]
        limit = self.budget
        if pressing:
            limit = min(limit, started + AT_BOUND_BUDGET * self.budget)
        if self.evaluations + simulations <= limit:
            return
        self.stopped = (
            f"the fit stopped at {self.evaluations} simulations, its budget "
            f"({self.strategy.budget_per_parameter} per fitted value"
            + (
                f", a quarter of it in its local stage with {', '.join(pressing)} run to "
                f"their bounds: the "
                f"model with these values free cannot reach the data inside them"
                if pressing
                else ""
            )
            + ")"
        )
        raise BudgetSpent(self.stopped)

    def covariance(
        self, theta: np.ndarray, r: np.ndarray | None = None, jac: np.ndarray | None = None
    ) -> tuple[np.ndarray, float, float, np.ndarray]:
        """Covariance of log(values) at the optimum (``r`` and ``jac`` there, if known).

        Returns
        -------
        cov : ndarray, shape (p, p)
            ``s^2 (J^T J)^-1`` times the autocorrelation factor (inf on the diagonal of a
            direction the data do not determine).
        s2 : float
            Residual variance (chi-square per degree of freedom).
        factor : float
            The AR(1) widening ``(1 + rho) / (1 - rho)`` (1 for rho <= 0).
        residuals : ndarray
        """
        r = self.residuals(theta) if r is None else r
        jac = self.jacobian(theta) if jac is None else jac
        dof = max(r.size - theta.size, 1)
        s2 = float(r @ r) / dof
        rho = lag_one_correlation(r)
        factor = (1 + rho) / (1 - rho) if 0 < rho < 1 else 1.0
        _u, sv, vt = np.linalg.svd(jac, full_matrices=False)
        # a direction whose singular value is within the differences' rounding (an ulp of
        # a friction event's time moves residuals by 1e-9 of their size) has none
        tiny = sv <= sv.max(initial=0.0) * SINGULAR
        inv = np.where(tiny, np.inf, 1.0 / np.where(tiny, 1.0, sv) ** 2)
        with np.errstate(invalid="ignore"):
            finite_inv = np.where(tiny, 0.0, inv)
            cov = (vt.T * finite_inv) @ vt
        if tiny.any():
            # a direction without information: its parameters' variance is unbounded
            bad = np.abs(vt[tiny]).max(axis=0) > 1e-6
            cov[bad, :] = np.inf
            cov[:, bad] = np.inf
        with np.errstate(invalid="ignore"):  # an undetermined direction of a perfect fit
            scaled = cov * (s2 * factor)
        scaled[np.isnan(scaled)] = np.inf
        return scaled, s2, factor, r

    def profile_ratio(self, theta: np.ndarray, cov: np.ndarray, i: int, scale: float, base):
        """The cost rise at both ends of parameter i's Jacobian interval (the others moved
        along the profile direction) over the quadratic model's 3.84; ``base`` the cost
        at ``theta``."""
        sd = math.sqrt(cov[i, i])
        direction = cov[:, i] / sd
        ends = [np.clip(theta + sign * Z_95 * direction, self.low, self.high) for sign in (-1, 1)]
        return [float(r @ r - base) / scale / CHI2_95 for r in self.residuals_many(ends)]

    def profile_interval(
        self, theta: np.ndarray, cov: np.ndarray, i: int, scale: float, steps: int = 6
    ) -> tuple[float, float]:
        """Profile-likelihood 95 % interval of parameter i in log(value): where the
        chi-square, the others re-fitted, has risen by ``CHI2_95 * scale``."""
        base = self.cost(theta)
        sd = math.sqrt(cov[i, i]) if math.isfinite(cov[i, i]) else 0.1
        ends = []
        for sign in (-1.0, 1.0):
            limit = self.low[i] if sign < 0 else self.high[i]

            def rise(delta, sign=sign):
                value = theta[i] + sign * delta
                guess = theta + sign * delta * (cov[:, i] / cov[i, i] if sd > 0 else 0)
                guess = np.clip(guess, self.low, self.high)
                c = self.local(guess, {i: value})[1]
                return (c - base) / scale - CHI2_95

            a, fa = 0.0, -CHI2_95
            b = min(Z_95 * sd, abs(limit - theta[i]))
            fb = rise(b) if b > 0 else -CHI2_95
            grow = 0
            while fb < 0 and grow < steps and b < abs(limit - theta[i]) - 1e-12:
                a, fa = b, fb
                b = min(2 * b, abs(limit - theta[i]))
                fb = rise(b)
                grow += 1
            if fb < 0:  # the bound is reached without the cost rising enough
                ends.append(limit)
                continue
            for _ in range(steps):  # regula falsi on the bracket [a, b]
                m = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
                fm = rise(m)
                if abs(fm) < 0.05 * CHI2_95:
                    b = m
                    break
                if fm < 0:
                    a, fa = m, fm
                else:
                    b, fb = m, fm
            ends.append(theta[i] + sign * b)
        return ends[0], ends[1]


class BudgetSpent(Exception):
    """A fit's local stage would spend more simulations than its budget
    (``FitStrategy.budget_per_parameter``)."""


class GoldenSection:
    """A golden-section search of a minimum in [low, high], asked one point at a time
    (:meth:`next`, then :meth:`tell` its value), so that several can run in step."""

    RATIO = (math.sqrt(5.0) - 1.0) / 2.0

    def __init__(self, low: float, high: float):
        self.low, self.high = float(low), float(high)
        span = self.high - self.low
        self.inner = [self.high - self.RATIO * span, self.low + self.RATIO * span]
        self.values: list[float | None] = [None, None]

    def next(self) -> float:
        """The next point to evaluate: an inner point whose value is not known yet."""
        return self.inner[0] if self.values[0] is None else self.inner[1]

    def tell(self, x: float, value: float) -> None:
        """The value at ``x`` (the point :meth:`next` gave); the bracket narrows once
        both inner points are known."""
        self.values[self.inner.index(x)] = value
        if None in self.values:
            return
        (c, d), (fc, fd) = self.inner, self.values
        if fc <= fd:  # the minimum lies in [low, d]
            self.high = d
            self.inner = [self.high - self.RATIO * (self.high - self.low), c]
            self.values = [None, fc]
        else:  # in [c, high]
            self.low = c
            self.inner = [d, self.low + self.RATIO * (self.high - self.low)]
            self.values = [fd, None]


def lag_one_correlation(r: np.ndarray) -> float:
    """The lag-one autocorrelation of a residual sequence."""
    if r.size < 3:
        return 0.0
    c = r - r.mean()
    denominator = float(c @ c)
    return float(c[1:] @ c[:-1]) / denominator if denominator > 0 else 0.0


def fit(
    problem: Fit,
    global_evaluations: int,
    seed: int | None = 0,
    theta0: np.ndarray | None = None,
    from_start: bool = True,
) -> dict:
    """Run the stages on a problem: global start, local finishes, intervals.

    Parameters
    ----------
    problem : Fit
    global_evaluations : int
        Cost evaluations of the global stage (under 2: none).
    seed : int, optional
        Its seed.
    theta0 : ndarray, optional
        Another point to finish locally from (a previous optimum).
    from_start : bool
        Also finish locally from the problem's start (False: from ``theta0`` only).

    Returns
    -------
    dict
        ``theta`` (log-values), ``cost``, ``cov``, ``s2``, ``factor``, ``residuals``,
        ``jacobian`` (of every parameter, at the optimum), ``intervals`` (log-values, per
        parameter), ``methods`` ("jacobian" or "profile"), ``global_cost``,
        ``start_cost``, ``evaluations``, ``elapsed_s``.
    """
    started = time.perf_counter()
    start_cost = problem.cost(problem.start)
    if problem.strategy.global_window_s is not None:
        candidates, global_cost = _windowed_search(
            problem, global_evaluations, seed, theta0, from_start, start_cost
        )
    else:
        theta_g, global_cost = problem.global_start(global_evaluations, seed)
        candidates = [problem.local(problem.start)] if from_start or theta0 is None else []
        for other in (theta_g, theta0):
            if other is not None and not (candidates and np.allclose(other, problem.start)):
                candidates.append(problem.local(other))
    theta, cost, r, jac = min(candidates, key=lambda c: c[1])
    jac = problem.jacobian(theta) if jac is None else jac
    cov, s2, factor, residuals = problem.covariance(theta, r, jac)
    scale = s2 * factor
    intervals, methods = [], []
    for i in range(theta.size):
        if not math.isfinite(cov[i, i]):
            intervals.append((problem.low[i], problem.high[i]))
            methods.append("none: not determined by these data")
            continue
        half = Z_95 * math.sqrt(cov[i, i])
        if problem.stopped:  # no profile: where the fit stopped is no optimum
            intervals.append((theta[i] - half, theta[i] + half))
            methods.append("jacobian (unchecked: stopped)")
            continue
        ratios = problem.profile_ratio(theta, cov, i, scale, cost)
        if all(TRUST_RANGE[0] <= q <= TRUST_RANGE[1] for q in ratios):
            intervals.append((theta[i] - half, theta[i] + half))
            methods.append("jacobian")
        else:
            intervals.append(problem.profile_interval(theta, cov, i, scale))
            methods.append("profile likelihood")
    return {
        "theta": theta,
        "cost": cost,
        "cov": cov,
        "s2": s2,
        "factor": factor,
        "residuals": residuals,
        "jacobian": jac,
        "intervals": intervals,
        "methods": methods,
        "global_cost": global_cost,
        "start_cost": start_cost,
        "evaluations": problem.evaluations,
        "elapsed_s": time.perf_counter() - started,
    }


def _windowed_search(
    problem: Fit,
    global_evaluations: int,
    seed: int | None,
    theta0,
    from_start: bool,
    start_cost: float,
) -> tuple[list, float]:
    """``FitStrategy.global_window_s``: the global stage on the first seconds of each
    experiment (:meth:`Fit.window`), then one local fit on the whole from the best, on
    the whole, of its best, the start (unless not ``from_start``) and ``theta0``.
    Returns the local fit's result (in a list) and the global best's cost on the whole
    (``start_cost`` if the global stage did not run)."""
    firsts = [problem.start] if from_start or theta0 is None else []
    if theta0 is not None:
        firsts.append(theta0)
    global_cost = start_cost
    if global_evaluations >= 2:
        window = problem.window(problem.strategy.global_window_s)
        theta_g, _ = window.global_start(global_evaluations, seed)
        if window is not problem:
            problem.evaluations += window.evaluations
        firsts.append(theta_g)
    costs = [float(r @ r) for r in problem.residuals_many(firsts)]
    if global_evaluations >= 2:
        global_cost = costs[-1]
    return [problem.local(firsts[int(np.argmin(costs))])], global_cost


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """The threads that run a fit's simulations at once (one pool per size, kept)."""
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="identify")


def time_step_difference(problem: Fit, experiments: Sequence[Experiment], machine) -> float:
    """The largest RMS difference over its noise of a measured signal between the
    ``experiments`` simulated on ``machine`` at their step and at a quarter of it (each
    its own noise levels: ``problem.sigmas``, ``problem.masks``)."""
    worst = 0.0
    for e, sigmas, masks in zip(experiments, problem.sigmas, problem.masks):
        a, _ = e.simulate(machine)
        b, _ = e.finer().simulate(machine)
        for name in e.measurement.signals:
            ok = masks[name]
            if ok.any():
                ratio = (a[name][ok] - b[name][ok]) / sigmas[name]
                worst = max(worst, float(np.sqrt(np.mean(ratio**2))))
    return worst


def time_step_shift(
    problem: Fit, theta: np.ndarray, residuals: np.ndarray, jac: np.ndarray, cov: np.ndarray
) -> float:
    """How far the time step's error moves the fitted values: the change, to first order
    (the Jacobian ``jac`` at ``theta``, where the residuals are ``residuals``), between
    fits of the simulation at the experiments' step and at a quarter of it, in standard
    deviations (``cov``'s) of the values; the largest."""
    fine = [e.finer() for e in problem.experiments]
    problem.evaluations += 1
    difference = residuals - problem._residuals(theta, fine)
    shift = np.linalg.lstsq(jac, difference, rcond=None)[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.abs(shift) / np.sqrt(np.diag(cov))
    ratio = ratio[np.isfinite(ratio)]
    return float(ratio.max(initial=0.0))


def converged_in_time_step(
    problem: Fit, found: dict, seed: int | None, finest: float, refit
) -> tuple[dict, float]:
    """A fit whose values the time step does not move (:func:`time_step_shift` at most
    ``TIME_STEP_SHIFT``): while it does, the fit is made again from its optimum
    (``refit(problem, found)``, no global stage) at half the step, down to ``finest``.

    Returns
    -------
    found : dict
        The fit (``fit``'s keys).
    dt : float
        Its time step, s.
    """
    dt = problem.experiments[0].dt
    while (
        not problem.stopped
        and dt > finest * (1 + 1e-9)
        and time_step_shift(problem, *_at(found)) > TIME_STEP_SHIFT
    ):
        dt = max(dt / 2, finest)
        problem._set_experiments([e.at_dt(dt) for e in problem.experiments])
        found = refit(problem, found)
    return found, dt


def _at(found: dict) -> tuple:
    return found["theta"], found["residuals"], found["jacobian"], found["cov"]
