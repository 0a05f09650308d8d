"""Optimal commands: the command correction that minimises the index and the largest path
error together on the nonlinear simulation (Levenberg-Marquardt least squares).

The command is the start command (the contour's own, by default), advanced in time by a
variable, plus a correction that is piecewise linear between knots every ``knot_s``
seconds on both axes (hat functions; on a machine with jerk limits a cubic B-spline on the
same knots, ``basis``). The residuals (``residuals``) are the samples of
the index's integrand, so their squares sum to the index, and hinge rows
``max(0, E/e_ref - s)`` on each sample interval's largest |e_p| E (the cusp at a corner,
which the samples miss, included), with the bound ``s`` itself a variable weighted by
``max_weight * s^2`` (an epigraph of the largest |e_p|). Each axis's command stays below
its flow-limited speed (and the machine's velocity, acceleration and jerk limits when it
has them) through hinge rows on the command's velocity, acceleration and jerk; a step that
leaves the flow limit, or goes further over the machine's limits than the start command,
is refused.

Robust (``robust_machines = N``): the residuals of N machines sampled from an uncertainty
file (common random machines: the same ones at every step, as ``hydroservo.studies.robust``;
spread to the uncertainty's edges by default, ``sampling``) are optimised together with
the nominal machine's; their largest |e_p|, each relative to that machine's own without
anticipation, have a bound of their own (a minimax over them), and by default only that
bound counts for them (``robust_index_weight = 0``). Their Jacobians are borrowed from
the nominal machine's (``shared_jacobian``).

Jacobians by finite differences, one simulation per knot and axis, each resumed from the
nominal run's state saved at the knot before (a hat changes nothing before it) and run
for ``window_s`` seconds (``rollout``); ``window_s = 0`` runs every column to the end;
``broyden = K`` makes K rank-1 updates between full Jacobians. docs/model.md, section
"Optimal commands".
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse

from hydroservo.errors import InputError
from hydroservo.io import limits, options
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import MethodOutput, Reference, flow_limited_speed
from hydroservo.studies.anticipate.learning import learn
from hydroservo.studies.anticipate.panels import PanelJacobian
from hydroservo.studies.anticipate.residuals import HINGE_ROW, ROWS, SampleResiduals
from hydroservo.studies.anticipate.robustness import perturbations_of
from hydroservo.studies.anticipate.rollout import Rollout, Samples
from hydroservo.studies.machine_values import axis_value, value_keys

__all__ = ["Optimal", "OptimalSettings", "optimize_command"]

LAMBDA_START = 1e-2
LAMBDA_MAX = 1e7
BOUND_START = 0.9  # the bounds start at this share of the start's largest |e_p|
DAMPING_FLOOR = 1e-2  # least damping scale, a share of the median of diag(J'J)
LEAD_STEP = 1e-5  # s: the finite difference of the advance
LIMIT_WEIGHT = 1e3  # weight of the speed and acceleration hinge rows
BASES = ("auto", "hat", "cubic")
# s: the machine's acceleration and jerk limits are held on differences over this span (the
# planner's table spacing): a polyline's finer grid differences see its kinks, not its motion
LIMIT_SPAN_S = 0.001
SAMPLINGS = ("random", "spread", "vertices")
VERTEX_SIGMAS = 2.0  # a normal's range for sampling "vertices", standard deviations
SPREAD_CANDIDATES = 32  # draws per sampled machine that sampling "spread" picks from
# machine keys whose sampled values the side-by-side rows report (as factors)
NORMAL_MATRIX_BYTES = 24.0  # per entry of J'J: it, its factor and the step's system
SAMPLED_KEYS = ("JL", "TF", "thetaD", "B", "V", "JM", "KS", "alpha", "alphaB")
DEFAULT_UNCERTAINTY = "perturbations"


@dataclass(frozen=True)
class OptimalSettings:
    """Settings of optimal commands.

    Attributes
    ----------
    iterations : int
        Levenberg-Marquardt iterations at most (one Jacobian each).
    knot_s : float
        Spacing of the correction's knots, s (rounded to whole time steps).
    start : {"learning", "reference"}
        The command the correction is added to: the learned one or the contour's own.
    max_weight : float
        Weight W of the bound's term W s^2 (s: the largest |e_p| as a share of the
        largest |e_p| without anticipation).
    hinge_weight : float
        Weight rho of the hinge rows (per second of |e_p| above the bound).
    max_error_target : float
        A fixed bound instead: hold the largest |e_p| below this share of the largest
        |e_p| without anticipation (0: the bound is a variable weighted by
        ``max_weight``).
    robust_target : float
        The same for the sampled machines, each against its own (0: a variable).
    robust_machines : int
        Sampled machines optimised together with the nominal one (0: nominal only).
    uncertainty : str
        Uncertainty file or shipped name the machines are sampled from (default
        ``perturbations``: the robustness report's spread; on an SI drive its plant's,
        :func:`drive_spread`).
    sampling : {"random", "spread", "vertices"}
        How the machines are drawn: at random from the uncertainty; spread out (of
        ``SPREAD_CANDIDATES`` random draws per machine, each in turn the one farthest
        from those picked before and from the nominal machine: the edges of the
        uncertainty first); or the same among the corners of the uncertainty's box.
    seed : int
        Seed of the sampled machines.
    robust_weight : float
        Weight of the sampled machines' terms (their mean index and their bound) against
        the nominal machine's.
    robust_index_weight : float
        Share of the sampled machines' index in their terms (0: only their largest
        |e_p|, through their bound, counts).
    warm_start : bool
        With sampled machines: optimise on the nominal machine first, then on all of
        them from there.
    shared_jacobian : bool
        The sampled machines' Jacobian columns from the nominal machine's sensitivities
        (each machine's own run plus the change the nominal run's trial made), which
        saves 2 N simulations per sampled machine and Jacobian; false: their own.
    window_s : float
        Each Jacobian column is simulated this long after its knot, s (0: to the end).
    broyden : int
        Rank-1 (Broyden) updates of the Jacobian between full ones.
    delta_in : float
        Finite-difference step of a knot, in.
    smoothing : float
        Weight of the correction's second differences (per (0.1 mil)^2).
    speed_margin : float
        Share of each axis's flow-limited speed the command may ask for.
    advance : bool
        Let the start command lead in time by a variable of its own (the tool then
        keeps to the contour's clock and reaches the end sooner).
    tolerance : float
        Stop when an iteration lowers the objective by less than this share, twice.
    basis : {"auto", "hat", "cubic"}
        The correction between knots: piecewise linear (``hat``) or a cubic B-spline
        (``cubic``: continuous acceleration, bounded jerk, each knot reaching two knots
        either way); ``auto`` takes ``cubic`` on a machine with jerk limits, whose hinge
        rows then hold the command's jerk too, else ``hat``.
    """

    iterations: int = 60
    knot_s: float = 0.005
    start: str = "reference"
    max_weight: float = 0.12
    hinge_weight: float = 1000.0
    max_error_target: float = 0.0
    robust_target: float = 0.0
    robust_machines: int = 0
    uncertainty: str = DEFAULT_UNCERTAINTY
    sampling: str = "spread"
    seed: int = 1
    robust_weight: float = 1.0
    robust_index_weight: float = 0.0
    warm_start: bool = False
    shared_jacobian: bool = True
    window_s: float = 0.2
    broyden: int = 0
    delta_in: float = 2e-6
    smoothing: float = 0.0
    speed_margin: float = 0.9
    tolerance: float = 1e-4
    advance: bool = True
    basis: str = "auto"

    def __post_init__(self):
        options.count(self.iterations, "iterations", 1, options.MAX_ITERATIONS)
        for name in ("knot_s", "max_weight", "hinge_weight", "delta_in", "speed_margin"):
            options.positive(getattr(self, name), name)
        for name in (
            "robust_weight",
            "robust_index_weight",
            "window_s",
            "smoothing",
            "tolerance",
            "max_error_target",
            "robust_target",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or not (
                math.isfinite(value) and value >= 0
            ):
                raise InputError(f"{name}: must be a number >= 0, got {value!r}")
        for name in ("robust_machines", "broyden"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                raise InputError(f"{name}: must be a whole number >= 0, got {value!r}")
        # each sampled machine is a simulation of its own in every Jacobian
        options.count(self.robust_machines, "robust_machines", 0, options.MAX_ROBUST_MACHINES)
        options.non_negative(self.robust_weight, "robust_weight", options.MAX_WEIGHT)
        options.seed(self.seed, "seed")
        for name in ("advance", "shared_jacobian", "warm_start"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name}: true or false, got {getattr(self, name)!r}")
        if self.basis not in BASES:
            raise InputError(f"basis: one of {', '.join(BASES)}, got {self.basis!r}")
        if self.sampling not in SAMPLINGS:
            raise InputError(f"sampling: one of {', '.join(SAMPLINGS)}, got {self.sampling!r}")
        if self.start not in ("learning", "reference"):
            raise InputError(f"start: 'learning' or 'reference', got {self.start!r}")
        if not isinstance(self.uncertainty, str):
            raise InputError(f"uncertainty: a file or shipped name, got {self.uncertainty!r}")
        from hydroservo.studies.uncertainty import load_uncertainty

        load_uncertainty(self.uncertainty)  # a bad file is refused before anything runs


def drive_spread(machine):
    """The default uncertainty of an SI drive's sampled machines: uniform over the
    robustness report's perturbations of its plant (``robustness.perturbations_of``), as
    the shipped ``perturbations`` file is the paper servo's."""
    from hydroservo.studies.uncertainty import Distribution, Uncertainty

    percent: dict[str, float] = {}
    for key, factor in perturbations_of(machine):
        percent[key] = max(percent.get(key, 0.0), 100 * abs(factor - 1.0))
    return Uncertainty(
        {k: Distribution(distribution="uniform", percent=v) for k, v in percent.items()},
        name=f"{machine.x.plant_name} perturbations",
    )


class Optimal:
    """Optimal commands: least squares on the nonlinear simulation."""

    name = "optimal"
    settings_type = OptimalSettings

    def compute(
        self, reference: Reference, design: Design, settings: OptimalSettings, progress
    ) -> MethodOutput:
        command, details = optimize_command(reference, design, settings, progress)
        return MethodOutput(command, details)


registry.register(Optimal())


def _sampled_machines(simulation: Simulation, settings: OptimalSettings) -> list:
    if settings.robust_machines == 0:
        return []
    from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

    machine = simulation.machine
    if machine.drive and settings.uncertainty == DEFAULT_UNCERTAINTY:
        spread = drive_spread(machine)  # the robustness report's, as the paper's default
    else:
        spread = load_uncertainty(settings.uncertainty)
    n = settings.robust_machines
    if settings.sampling == "random":
        values = spread.sample(machine, n, settings.seed)
    else:
        candidates = spread.sample(machine, SPREAD_CANDIDATES * n, settings.seed)
        if settings.sampling == "vertices":
            candidates = _vertices(spread, machine) + candidates
        values = [candidates[i] for i in _spread_out(candidates, machine, n)]
    return sample_machines(machine, values)


def _vertices(spread, machine) -> list[dict]:
    """The corners of the uncertainty's box: each parameter at the ends of its range (a
    uniform's bounds; mean or median -+ ``VERTEX_SIGMAS`` standard deviations of a
    normal or lognormal, within its bounds)."""
    ends = {}
    for name, key, axes in spread.variables():  # one axis's own key (TF.x) on it alone
        dist = spread.parameters[name]
        for axis in axes[:1]:  # a key both axes share: about x's value
            nominal = axis_value(getattr(machine, axis), key)
            if dist.distribution == "uniform":
                p = (dist.percent or 0.0) / 100
                low = nominal * (1 - p) if dist.lower is None else dist.lower
                high = nominal * (1 + p) if dist.upper is None else dist.upper
            else:
                centre = dist.mean if dist.distribution == "normal" else dist.median
                centre = nominal if centre is None else centre
                if dist.distribution == "normal":
                    std = dist.std if dist.std is not None else abs(centre) * dist.std_percent / 100
                    low, high = centre - VERTEX_SIGMAS * std, centre + VERTEX_SIGMAS * std
                else:
                    sigma = (
                        dist.sigma if dist.sigma is not None else math.log1p(dist.std_percent / 100)
                    )
                    low, high = (centre * math.exp(k * VERTEX_SIGMAS * sigma) for k in (-1, 1))
                low = low if dist.lower is None else max(low, dist.lower)
                high = high if dist.upper is None else min(high, dist.upper)
            ends[axes, key] = (low, high)
    corners = []
    for choice in itertools.product((0, 1), repeat=len(ends)):
        corner: dict[str, dict[str, float]] = {"x": {}, "y": {}}
        for (axes, key), pick in zip(ends, choice):
            for axis in axes:
                corner[axis][key] = ends[axes, key][pick]
        corners.append(corner)
    return corners


def _spread_out(candidates: list[dict], machine, n: int) -> list[int]:
    """n of the candidates, each in turn the one farthest from those picked before and
    from the nominal machine (greedy maximin, in each parameter's relative deviation over
    its spread among the candidates): the edges of the uncertainty first."""
    keys = [(axis, key) for axis in ("x", "y") for key in candidates[0][axis]]
    points = np.array(
        [
            [c[axis][key] / axis_value(getattr(machine, axis), key) - 1.0 for axis, key in keys]
            for c in candidates
        ]
    )
    scale = points.std(axis=0)
    points = points[:, scale > 0] / scale[scale > 0]
    # the distance to the nominal machine (the origin) counts twice: the first pick is the
    # farthest from it, and a pick's opposite is as far from it as from the nominal
    nearest = 2 * np.linalg.norm(points, axis=1)
    picked: list[int] = []
    for _ in range(n):
        i = int(np.argmax(nearest))
        picked.append(i)
        nearest = np.minimum(nearest, np.linalg.norm(points - points[i], axis=1))
    return picked


def _hat_basis(n: int, knot_steps: int) -> sparse.csr_matrix:
    """(n, N) hat functions on the grid: column j peaks at step j*knot_steps."""
    return _basis(n, knot_steps, 1, lambda u: 1.0 - u)


def _cubic_basis(n: int, knot_steps: int) -> sparse.csr_matrix:
    """(n, N) uniform cubic B-splines on the grid: column j peaks at step j*knot_steps
    and reaches two knots either way (continuous acceleration, piecewise constant jerk)."""

    def spline(u):
        return np.where(u < 1.0, (4.0 - 6.0 * u**2 + 3.0 * u**3) / 6.0, (2.0 - u) ** 3 / 6.0)

    return _basis(n, knot_steps, 2, spline)


def _basis(n: int, knot_steps: int, reach: int, shape) -> sparse.csr_matrix:
    """(n, N) columns ``shape(|k - j*knot_steps| / knot_steps)`` for |.| < ``reach``."""
    knots = math.ceil((n - 1) / knot_steps) + 1
    rows, cols, vals = [], [], []
    for j in range(knots):
        k = np.arange(max(0, (j - reach) * knot_steps + 1), min(n, (j + reach) * knot_steps))
        rows.append(k)
        cols.append(np.full(k.size, j))
        vals.append(shape(np.abs(k - j * knot_steps) / knot_steps))
    return sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, knots)
    )


def _difference(n: int, span: int, order: int, dt: float) -> sparse.csr_matrix:
    """The ``order``-th difference over ``span`` grid steps, divided by (span*dt)^order:
    rows n - order*span, one per first sample."""
    op = sparse.identity(n, format="csr")
    for _ in range(order):
        m = op.shape[0] - span
        step = sparse.diags([-np.ones(m), np.ones(m)], [0, span], (m, op.shape[0])).tocsr()
        op = (step @ op).tocsr() / (span * dt)
    return op


class _Machine:
    """One machine of the problem: its simulation, rollout and residual rows."""

    def __init__(
        self, sim, design, ref, knot_steps, e_ref, rho, weight, bound_index, index_weight=1.0
    ):
        self.sim, self.design = sim, design
        self.rollout = Rollout(sim, design, ref.t.size, knot_steps)
        self.res = SampleResiduals(sim, e_ref, rho, index_weight)
        self.root = math.sqrt(weight)
        self.bound_index = bound_index
        self.e_ref = e_ref


class _Problem:
    """Variables x = [knot values of x (N), of y (N), bounds (1 or 2)], residuals, Jacobian."""

    def __init__(self, ref, design, settings, base, machines, counters):
        self.ref, self.design, self.settings, self.base = ref, design, settings, base
        self.machines = machines
        self.n = ref.t.size
        self.knot_steps = max(1, round(settings.knot_s / ref.dt))
        machine = ref.simulation.machine
        jerk_limited = any(axis.max_jerk_in_per_s3 for axis in machine.axes)
        self.cubic = settings.basis == "cubic" or (settings.basis == "auto" and jerk_limited)
        self.reach = 2 if self.cubic else 1  # knots a column reaches either way
        make = _cubic_basis if self.cubic else _hat_basis
        self.basis = make(self.n, self.knot_steps)
        self.N = self.basis.shape[1]
        self.bounds = 1 + any(m.bound_index for m in machines)
        self.lead = 2 * self.N + self.bounds  # the advance of the start command, s
        self.size = self.lead + 1
        # the normal matrix J'J is dense (size^2, with the solve's copies): before any run
        limits.check_samples(
            float(self.size) ** 2,
            NORMAL_MATRIX_BYTES,
            f"optimal commands with {self.N} knots per axis (knot_s = {settings.knot_s:g} s)",
            "use a larger knot_s",
        )
        self.targets = [settings.max_error_target, settings.robust_target][: self.bounds]
        self.counters = counters
        self.block = ROWS * self.n
        self._limit_rows(settings)
        self._smooth_rows(settings.smoothing)
        self.fixed_rows = self._fixed(np.zeros(self.size), base)[0].size
        self.start_excess = self._limit_excess(base)

    # -- the fixed parts: command limits and smoothing, linear in the knots ----------------
    def _limit_rows(self, settings):
        sim = self.ref.simulation
        dt = self.ref.dt
        d1 = (
            sparse.diags(
                [-np.ones(self.n - 1), np.ones(self.n - 1)], [0, 1], (self.n - 1, self.n)
            ).tocsr()
            / dt
        )
        span = max(1, round(LIMIT_SPAN_S / dt))
        flow = settings.speed_margin * np.asarray(flow_limited_speed(sim))
        operators = {}  # by order: (on the command, on the knots), the same for both axes

        def operator(order):
            if order not in operators:
                op = d1 if order == 1 else _difference(self.n, span, order, dt)
                operators[order] = (op, (op @ self.basis).tocsr())
            return operators[order]

        self.limits = []  # (axis, operator on the command, operator on the knots, limit)
        for a, axis in enumerate(sim.machine.axes):
            speed = min(flow[a], axis.max_velocity_in_per_s or math.inf)
            self.limits.append((a, *operator(1), speed))
            for order, limit in (
                (2, axis.max_acceleration_in_per_s2),
                (3, axis.max_jerk_in_per_s3 if self.cubic else None),
            ):
                if limit and self.n > order * span:
                    self.limits.append((a, *operator(order), limit))
        self.limit_root = math.sqrt(LIMIT_WEIGHT * dt)

    def _smooth_rows(self, weight):
        if weight <= 0:
            self.smooth = None
            return
        second = sparse.diags(
            [np.ones(self.N - 2), -2 * np.ones(self.N - 2), np.ones(self.N - 2)],
            [0, 1, 2],
            (self.N - 2, self.N),
        )
        block = math.sqrt(weight) / 1e-4 * second
        self.smooth = sparse.block_diag([block, block]).tocsr()

    def _limit_excess(self, command: np.ndarray) -> float:
        """Largest share by which the command's grid velocity or acceleration exceeds
        the machine's limits (0 within them)."""
        worst = 0.0
        for a, on_command, _, limit in self.limits:
            if math.isfinite(limit):
                worst = max(worst, float(np.abs(on_command @ command[a]).max()) / limit - 1)
        return worst

    def command(self, x: np.ndarray) -> np.ndarray:
        """The start command advanced by x[lead] seconds plus the knots' correction."""
        t = self.ref.t
        lead = x[self.lead]
        base = (
            self.base
            if lead == 0
            else np.vstack([np.interp(t + lead, t, self.base[a]) for a in range(2)])
        )
        return base + np.vstack([self.basis @ x[: self.N], self.basis @ x[self.N : 2 * self.N]])

    def _fixed(self, x: np.ndarray, command: np.ndarray):
        """Rows of the bounds, limits and smoothing, and their Jacobian (sparse)."""
        values, jac = [], []
        w = [self.settings.max_weight]
        if self.bounds == 2:
            w.append(self.settings.max_weight * self.settings.robust_weight)
        for i, wi in enumerate(w):
            root = 0.0 if self.targets[i] else math.sqrt(wi)  # a fixed bound costs nothing
            values.append(np.array([root * x[2 * self.N + i]]))
            row = sparse.csr_matrix(([root], ([0], [2 * self.N + i])), (1, self.size))
            jac.append(row)
        for a, on_command, on_knots, limit in self.limits:
            if not math.isfinite(limit):
                continue
            rate = on_command @ command[a]
            excess = np.maximum(0.0, np.abs(rate) - limit)
            values.append(self.limit_root * excess / limit)
            slope = sparse.diags(self.limit_root * np.sign(rate) * (excess > 0) / limit)
            part = slope @ on_knots
            pad = [sparse.csr_matrix((part.shape[0], self.N))] * 2
            pad[a] = part
            jac.append(
                sparse.hstack(
                    [*pad, sparse.csr_matrix((part.shape[0], self.size - 2 * self.N))]
                ).tocsr()
            )
        if self.smooth is not None:
            values.append(self.smooth @ x[: 2 * self.N])
            jac.append(
                sparse.hstack(
                    [self.smooth, sparse.csr_matrix((self.smooth.shape[0], self.size - 2 * self.N))]
                ).tocsr()
            )
        return np.concatenate(values), sparse.vstack(jac).tocsr()

    # -- residuals ----------------------------------------------------------------------------
    def evaluate(self, x: np.ndarray):
        """Simulate every machine: (residual vector, evaluations, per-machine weights),
        or None if a run fails or the command leaves the flow limit."""
        command = self.command(x)
        speed_limit = self.settings.speed_margin * np.asarray(
            flow_limited_speed(self.ref.simulation)
        )
        if not self.ref.within_speed(command, speed_limit):
            return None
        if self._limit_excess(command) > self.start_excess + 1e-12:
            return None  # further over the machine's limits than the start command
        table = self.ref.table(command)
        parts, evs, weights = [], [], []
        for m in self.machines:
            ev = m.sim.run(m.design, table, run_until=self.ref.horizon)
            self.counters["simulations"] += 1
            evs.append(ev)
            if not ev.completed or ev.trace.t.size < self.n:
                return None
            w = m.res.weights(ev.trace.t[: self.n], ev.t_f)
            weights.append(w)
            bound = x[2 * self.N + m.bound_index]
            parts.append(m.root * m.res.of_trace(ev.trace, w, bound).ravel())
        fixed, _ = self._fixed(x, command)
        return np.concatenate([*parts, fixed]), evs, weights

    # -- Jacobian -----------------------------------------------------------------------------
    def _column(self, m: _Machine, samples, view, finish, window: int):
        """(first sample, the column's residual differences / delta) of one machine's
        trial samples from grid step ``samples.k0`` on."""
        nominal, bound, w, last, base_rows = view
        k0 = samples.k0
        if samples.diverged:
            return k0, np.zeros(ROWS * samples.t.size)
        wj = w
        i = last - k0
        if 0 <= i < samples.t.size - 1:
            crossed = _crossing(samples, i, finish)
            if crossed is not None:
                wj = m.res.weights(nominal.t, crossed)
        before = nominal.e[k0 - 1] if k0 > 0 else None
        end = k0 + samples.t.size
        diff = m.res.of_samples(samples, wj, bound, before) - base_rows[k0:end]
        if end < self.n:  # the last two intervals' cusps need samples beyond
            diff[-2:, HINGE_ROW] = 0.0
        return k0, diff.ravel() * (m.root / self.settings.delta_in)

    def jacobian(self, x: np.ndarray, weights, finish_times) -> PanelJacobian:
        """Finite differences through resumed runs (see the module docstring); a column
        whose run reaches t_f moves t_f (the tool's crossing of the finish line) and
        with it the trapezoid weights of the last samples."""
        s = self.settings
        command = self.command(x)
        table = self.ref.table(command)
        window = (
            self.n
            if s.window_s <= 0
            else round(s.window_s / self.ref.dt) + 2 * self.reach * self.knot_steps
        )
        rows, cols, vals = [], [], []
        total = len(self.machines) * self.block
        panels = PanelJacobian(total + self.fixed_rows, self.size, self.N, ROWS * self.knot_steps)
        basis = self.basis.tocsc()
        finish = self.ref.simulation.contour.finish_line
        cxy = np.vstack([table.xc, table.yc])
        shared = s.shared_jacobian and len(self.machines) > 1
        runs = [m.rollout.nominal(table) for m in self.machines]
        self.counters["simulations"] += len(runs)
        views = []  # per machine: (its run, bound, weights, last sample, its rows)
        for mi, m in enumerate(self.machines):
            nominal = runs[mi]
            bound = x[2 * self.N + m.bound_index]
            w, t_f = weights[mi], finish_times[mi]
            last = int(np.searchsorted(nominal.t, t_f, side="right")) - 1
            views.append((nominal, bound, w, last, m.res.of_samples(nominal, w, bound)))
        simulated = [0] if shared else range(len(self.machines))
        for mi in simulated:
            m = self.machines[mi]
            targets = range(len(self.machines)) if shared else (mi,)
            for j in range(self.N):
                lo, hi = basis.indptr[j], basis.indptr[j + 1]
                k, h = basis.indices[lo:hi], basis.data[lo:hi]
                columns = {ti: [] for ti in targets}
                for a in range(2):
                    trial = cxy.copy()
                    trial[a, k] += s.delta_in * h
                    if k[0] <= 1:  # the start's state follows the first interval
                        moved = CommandTable(table.t, trial[0], trial[1])
                        samples = m.rollout.restarted(moved, window)
                    else:
                        samples = m.rollout.resumed(trial, table.t, j - self.reach, window)
                    self.counters["column_steps"] += samples.t.size - 1
                    for ti in targets:
                        own = samples if ti == mi else _shifted(samples, runs[mi], runs[ti])
                        columns[ti].append(
                            self._column(self.machines[ti], own, views[ti], finish, window)
                        )
                for ti in targets:
                    k0 = columns[ti][0][0]
                    block = np.column_stack([c[1] for c in columns[ti]])
                    panels.add(j, ti * self.block + ROWS * k0, block, ti)
            self.counters["simulations"] += 2 * self.N
        for mi, m in enumerate(self.machines):
            nominal, bound, w, last, base_rows = views[mi]
            offset = mi * self.block
            if s.advance:  # the advance: one run from the start
                xp = x.copy()
                xp[self.lead] += LEAD_STEP
                samples = m.rollout.restarted(self.ref.table(self.command(xp)), self.n)
                self.counters["simulations"] += 1
                if not samples.diverged:
                    crossed = _crossing(samples, last, finish) if last < self.n - 1 else None
                    wl = w if crossed is None else m.res.weights(nominal.t, crossed)
                    diff = (m.res.of_samples(samples, wl, bound) - base_rows).ravel()
                    nz = np.flatnonzero(diff)
                    rows.append(offset + nz)
                    cols.append(np.full(nz.size, self.lead))
                    vals.append(diff[nz] * (m.root / LEAD_STEP))
            slope = m.root * m.res.hinge_slope(nominal.e, w, bound)
            if self.targets[m.bound_index]:
                slope[:] = 0.0  # a fixed bound is no variable
            nz = np.flatnonzero(slope)
            rows.append(offset + ROWS * nz + HINGE_ROW)
            cols.append(np.full(nz.size, 2 * self.N + m.bound_index))
            vals.append(slope[nz])
        top = sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(total, self.size),
        )
        _, fixed = self._fixed(x, command)
        panels.set_rest(sparse.vstack([top, fixed]))
        self.counters["jacobians"] += 1
        return panels


def optimize_command(
    ref: Reference, design: Design, settings: OptimalSettings, progress=None
) -> tuple[np.ndarray, dict]:
    """The optimal command (2, n) on the reference grid and the record of the search."""
    sim = ref.simulation
    clock = {"start": time.perf_counter(), "jacobian_s": 0.0, "trials_s": 0.0}
    counters = {"simulations": 0, "jacobians": 0, "column_steps": 0}
    notify = progress or (lambda ev: None)
    if settings.start == "learning":
        base, _ = learn(ref, design, error="path", speed_margin=settings.speed_margin)
    else:
        base = ref.r.copy()
    sims = [sim] + [sim.with_machine(mm) for mm in _sampled_machines(sim, settings)]
    without = [s.run(design) for s in sims]
    for ev in without:
        if not ev.completed:
            raise InputError(f"method 'optimal': the design does not complete ({ev.reason})")
    members = [
        _Machine(
            s,
            design,
            ref,
            max(1, round(settings.knot_s / ref.dt)),
            ev.max_abs_error,
            settings.hinge_weight,
            1.0 if i == 0 else settings.robust_weight / (len(sims) - 1),
            0 if i == 0 else 1,
            1.0 if i == 0 else settings.robust_index_weight,
        )
        for i, (s, ev) in enumerate(zip(sims, without))
    ]
    history: list[dict] = []
    stages = [members[:1], members] if settings.warm_start and len(members) > 1 else [members]
    x = None
    for group in stages:
        problem = _Problem(ref, design, settings, base, group, counters)
        x = _start_point(problem, x, notify)
        x = _levenberg_marquardt(problem, x, settings, notify, clock, history)
    command = problem.command(x)
    details = {
        "iterations": len(history) - len(stages),
        "index_history": [h["index"] for h in history],
        "max_abs_error_history_mils": [h["max_abs_error_mils"] for h in history],
        "objective_history": [h["objective"] for h in history],
        "knot_s": problem.knot_steps * ref.dt,
        "basis": "cubic" if problem.cubic else "hat",
        "knots_per_axis": problem.N,
        "bounds": [float(b) for b in x[2 * problem.N : problem.lead]],
        "advance_s": float(x[problem.lead]),
        "jacobians": counters["jacobians"],
        "simulations": counters["simulations"],
        "jacobian_column_steps": counters["column_steps"],
        "seconds": {
            "total": time.perf_counter() - clock["start"],
            "jacobians": clock["jacobian_s"],
            "trials": clock["trials_s"],
        },
    }
    if len(members) > 1:
        details["sampled_machines"] = _machine_rows(members, without, problem.evaluate(x)[1])
    return command, details


def _shifted(samples: Samples, nominal: Samples, other: Samples) -> Samples:
    """Another machine's samples moved by the change the nominal machine's trial made
    (its sensitivities borrowed: one simulation fewer per column and machine)."""
    lo, hi = samples.k0, samples.k0 + samples.t.size
    moved = {
        key: getattr(other, key)[lo:hi] + (getattr(samples, key) - getattr(nominal, key)[lo:hi])
        for key in ("x", "y", "vx", "vy", "e", "xd", "yd", "vxd", "vyd", "position")
    }
    return Samples(lo, samples.t, seg=samples.seg, diverged=samples.diverged, **moved)


def _start_point(problem: _Problem, previous, notify) -> np.ndarray:
    """The variables a stage starts from: the previous stage's knots and advance (zero
    at first) with each bound just below its machines' largest |e_p| there."""
    x = np.zeros(problem.size)
    if previous is not None:
        x[: 2 * problem.N] = previous[: 2 * problem.N]
        x[problem.lead] = previous[-1]
    first = problem.evaluate(x)
    if first is None:
        raise InputError("method 'optimal': the start command fails on a machine")
    evs = first[1]
    notify(evs[0])
    for i in range(problem.bounds):
        group = [k for k, m in enumerate(problem.machines) if m.bound_index == i]
        largest = max(evs[k].max_abs_error / problem.machines[k].e_ref for k in group)
        x[2 * problem.N + i] = problem.targets[i] or BOUND_START * largest
    return x


def _levenberg_marquardt(problem: _Problem, x, settings, notify, clock, history) -> np.ndarray:
    """Iterate from ``x`` (one Jacobian per iteration, the damping raised until a step
    lowers the objective) until the objective stalls twice; the accepted commands'
    nominal runs are appended to ``history``."""
    r, evs, weights = problem.evaluate(x)
    objective = float(r @ r)
    history.append(_record(evs[0], objective))
    lam, stalls, jac, since_full = LAMBDA_START, 0, None, 0
    for _ in range(settings.iterations):
        t0 = time.perf_counter()
        if jac is None or since_full >= settings.broyden:
            jac = problem.jacobian(x, weights, [ev.t_f for ev in evs])
            since_full = 0
            if settings.broyden:  # rank-1 updates need it whole
                jac = jac.toarray()
        else:
            since_full += 1
        clock["jacobian_s"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        if isinstance(jac, PanelJacobian):
            a, g = jac.normal(), jac.rmatvec(r)
        else:
            a, g = jac.T @ jac, jac.T @ r
        # Marquardt's scaling, floored: a knot the residuals barely see (after t_f) is
        # damped like a typical one instead of being free to run off.
        diagonal = np.diag(a)
        scale = np.maximum(diagonal, DAMPING_FLOOR * max(np.median(diagonal), 1e-300))
        accepted = None
        while lam < LAMBDA_MAX:
            step = np.linalg.solve(a + lam * np.diag(scale), -g)
            trial = problem.evaluate(x + step)
            if trial is not None and float(trial[0] @ trial[0]) < objective:
                accepted = step, trial
                break
            lam *= 4.0
        clock["trials_s"] += time.perf_counter() - t0
        if accepted is None:
            break
        step, (r_new, evs, weights) = accepted
        if settings.broyden:
            jac += np.outer(r_new - r - jac @ step, step) / float(step @ step)
        x, r = x + step, r_new
        notify(evs[0])  # the accepted command's nominal run: "best" is its index
        new = float(r @ r)
        lam = max(lam / 3.0, 1e-7)
        stalls = stalls + 1 if objective - new < settings.tolerance * objective else 0
        objective = new
        history.append(_record(evs[0], objective))
        if stalls >= 2:
            break
    return x


def _crossing(samples, i: int, finish: np.ndarray) -> float | None:
    """When the tool crosses the finish line between samples i and i + 1, s (None if it
    does not): as ``Simulation`` finds t_f."""
    px, py, ux, uy = finish
    g0, g1 = ((samples.x[k] - px) * ux + (samples.y[k] - py) * uy for k in (i, i + 1))
    if g1 == g0:
        return None
    frac = -g0 / (g1 - g0)
    if not 0.0 <= frac <= 1.0:
        return None
    return float(samples.t[i] + frac * (samples.t[i + 1] - samples.t[i]))


def _record(ev: Evaluation, objective: float) -> dict:
    return {
        "index": ev.index,
        "max_abs_error_mils": ev.max_abs_error * 1e3,
        "objective": objective,
    }


def _machine_rows(members, without, with_) -> list[dict]:
    """Nominal and sampled machines side by side: the sampled values (as factors of the
    nominal x axis's), largest |e_p| and index without and with the command."""
    machine = members[0].sim.machine
    nominal = machine.x
    keys = value_keys(machine) if machine.drive else SAMPLED_KEYS
    rows = []
    for i, (m, a, b) in enumerate(zip(members, without, with_)):
        axis = m.sim.machine.x
        factors = {
            key: axis_value(axis, key) / axis_value(nominal, key)
            for key in keys
            if axis_value(nominal, key) and axis_value(axis, key) != axis_value(nominal, key)
        }
        rows.append(
            {
                "machine": "nominal" if i == 0 else f"sample {i}",
                "factors": factors,
                "max_error_without_mils": a.max_abs_error * 1e3,
                "max_error_with_mils": b.max_abs_error * 1e3,
                "max_error_cut_percent": 100 * (1 - b.max_abs_error / a.max_abs_error),
                "index_without": a.index,
                "index_with": b.index,
            }
        )
    return rows
