"""Optimization of the design parameters: the paper's hill climbing and modern methods.

Each method is one module of :mod:`hydroservo.studies.optimize.methods` implementing the
:class:`~hydroservo.studies.optimize.methods.Optimizer` protocol; ``METHODS`` lists the registry.

>>> import hydroservo as hs
>>> result = hs.optimize("A", method="hill-climb", max_evals=300)     # doctest: +SKIP
>>> result.design, result.fun, result.success                         # doctest: +SKIP
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.runfolder import source_label
from hydroservo.model.axes import as_drive_design
from hydroservo.model.design import DESIGN_KEYS, Design, as_design
from hydroservo.model.machine import load_machine
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.progress import ProgressCallback
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.margins import margins
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT, verify_time_step
from hydroservo.studies.optimize.methods import Optimizer, get, method_names, register
from hydroservo.studies.optimize.methods.cma_es import CMASettings
from hydroservo.studies.optimize.methods.hill_climb import HillClimbSettings
from hydroservo.studies.optimize.methods.scipy_methods import ScipySettings
from hydroservo.studies.optimize.problem import Problem, SimulationLike, Trial, index_objective
from hydroservo.studies.optimize.result import OptimizationResult
from hydroservo.studies.optimize.space import (
    ParameterSpace,
    compensation_extra,
    parse_bounds,
    parse_options,
)

if TYPE_CHECKING:
    from hydroservo.io.runfolder import RunFolder

__all__ = [
    "optimize",
    "METHODS",
    "OptimizationResult",
    "ParameterSpace",
    "Problem",
    "Trial",
    "Optimizer",
    "register",
    "SimulationLike",
    "HillClimbSettings",
    "ScipySettings",
    "CMASettings",
    "StabilityRequirement",
    "parse_bounds",
    "optimize_folder",
]


def __getattr__(name: str):
    # METHODS is read from the registry each time, so a method registered later is in it
    if name == "METHODS":
        return method_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


VERIFY_CANDIDATES = 10  # best feasible trials tried in turn by the time-step check
DEFAULT_STABILITY = StabilityRequirement()  # 6 dB, 45 deg on both loops (frozen)
MIN_EVALS = 7  # the smallest budget: the start and a step along each axis


def optimize_folder(
    out: str | Path,
    space: ParameterSpace,
    method: str,
    simulation,
    stability: StabilityRequirement,
    max_evals: int,
    seed: int | None,
    labels: Mapping[str, Any] | None = None,
    objective=index_objective,
    option: str = "--out",
    bound_factor: float | None = None,
    bounds: Mapping | None = None,
) -> RunFolder:
    """The run folder of an :func:`optimize` run: its settings and fingerprint (nothing is
    written; call ``check(resume, history=("history.jsonl",))`` then ``create()``).

    The fingerprint holds the start design, method, seed, bounds, margins, the contents
    of the simulation's machine, contour and index, dt, the objective's name and what the
    simulation adds (``simulation.run_settings()``, e.g. the robust statistic and the
    uncertainty). The budget may change on resume.
    """
    from hydroservo.io.runfolder import RunFolder

    labels = dict(labels or {})
    settings: dict[str, Any] = {
        "design": space.start.as_dict(),
        "method": method,
        "max_evals": max_evals,
        "seed": seed,
        "bound_factor": bound_factor,
        "bound": {
            k: list(b) for k, b in (bounds if bounds is not None else space.bounds_dict()).items()
        },
        "no_stability": not stability.enabled,
        "gm_min": stability.gain_margin_db,
        "pm_min": stability.phase_margin_deg,
        "machine": labels.get("machine"),
        "contour": labels.get("contour"),
        "index": labels.get("index"),
        "dt": simulation.dt,
        "objective": getattr(objective, "__name__", type(objective).__name__),
        "extra": [list(e) for e in space.extra],
    }
    if space.keys != DESIGN_KEYS:  # an SI drive's controller values (a paper run as before)
        settings["parameters"] = list(space.keys)
    content = {
        "machine": simulation.machine,
        "contour": getattr(simulation, "contour", None),
        "index": getattr(simulation, "index", None),
    }
    if hasattr(simulation, "run_settings"):
        more, more_content = simulation.run_settings()
        settings.update(more)
        content.update(more_content)
    return RunFolder(out, "optimize", settings, content, free=("max_evals",), option=option)


def _input_labels(machine, contour, index) -> dict[str, str]:
    """Where a run's machine, contour and index came from, as run.json names them."""
    return {name: source_label(value) for name, value in zip(INPUTS, (machine, contour, index))}


INPUTS = ("machine", "contour", "index")


def optimize(
    start: Design | Mapping[str, float] | str | Path | None = None,
    method: str = "hill-climb",
    *,
    space: ParameterSpace | None = None,
    simulation: SimulationLike | None = None,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    bound_factor: float = 10.0,
    compensations: Sequence[str] = (),
    parameters: Sequence[str] | None = None,
    stability: StabilityRequirement | None = DEFAULT_STABILITY,
    max_evals: int = 2000,
    seed: int | None = 0,
    settings: Any = None,
    objective: Callable[[Evaluation], float] = index_objective,
    command_builder: Callable | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    history_path: str | Path | None = None,
    progress: ProgressCallback | None = None,
    stage: str = "optimize",
    folder_option: str = "--out",
) -> OptimizationResult:
    """Tune the design (K1, T1, T2, K3, Lm and any extra parameters) to minimise the index.

    Parameters
    ----------
    start : Design, mapping or str, optional
        The start design (also the centre of the default bounds); not needed with ``space``.
    method : str
        A registered method (``METHODS``): ``hill-climb`` (the paper's, with gradient
        projection on the margins), ``nelder-mead``, ``powell``, ``l-bfgs-b`` (these four
        deterministic: the seed is recorded and changes nothing) or ``cma-es``.
    space : ParameterSpace, optional
        The search space (start, bounds, extra parameters); default
        ``ParameterSpace.from_bounds(start, bounds, bound_factor)``.
    simulation : SimulationLike, optional
        What evaluates a design: default ``Simulation(machine, contour, index, dt)``; a
        :class:`hydroservo.studies.robust.RobustSimulation` optimizes a statistic over machines.
    machine, contour, index, dt
        As for :func:`hydroservo.evaluate` (with ``simulation``, ``machine``, ``contour``
        and ``index`` only name in run.json where its inputs came from).
    bounds : mapping, optional
        ``{key: (low, high)}`` per design parameter; others get ``bound_factor`` either way.
    bound_factor : float
        Others' bounds: start value / factor to start value * factor (no unit; default 10).
    compensations : sequence of str, optional
        The controller's compensations to tune too (``design.COMPENSATION_OPTIONS``:
        ``ff``, ``backlash``, ``quadrant``, ``ccc``; docs/model.md section 12), as extra
        linear coordinates (``space.compensation_extra``); not with ``space``.
    parameters : sequence of str, optional
        On SI drive axes, the controller values tuned (default Kv, Kp, Tn), the start
        :func:`hydroservo.model.axes.as_drive_design`'s (None: the machine's values).
    stability : StabilityRequirement or None
        Margins every reported optimum must meet (default 6 dB, 45 deg on both loops);
        None or ``StabilityRequirement(enabled=False)`` switches the constraint off.
    max_evals : int
        Simulation budget.
    seed : int, optional
        Seed of a stochastic method (CMA-ES: the same seed repeats the run exactly).
    settings : object, optional
        The method's settings (``HillClimbSettings``, ``ScipySettings``, ``CMASettings``:
        the method's ``settings_type``); default its defaults.
    objective : callable
        Evaluation -> float to minimise (default: the index).
    command_builder : callable, optional
        ``(design, extras) -> CommandTable`` for a space with extra parameters (e.g. a
        feedforward gain, see ``hydroservo.anticipate``).
    out : path, optional
        Run folder: ``run.json`` (settings, fingerprint), ``history.jsonl`` (every
        evaluation as it finishes), then ``best.toml`` and ``result.json``. A folder
        holding another run is refused (``InputError``).
    resume : bool
        Continue the stopped run in ``out`` (same settings; finished evaluations are not
        repeated and the run ends where an uninterrupted one would).
    history_path : path, optional
        A bare JSON-lines history without a run folder (for callers that own the folder,
        such as :func:`hydroservo.calibrate`); ``resume`` then continues it.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after every evaluation (``item``
        the Trial, ``best`` the best feasible objective, ``total`` the budget).
    stage : str
        The stage name in the progress events.
    folder_option : str
        The command-line option that named ``out`` (``--out``, ``--resume``), for messages.

    Returns
    -------
    OptimizationResult
        The best trial that meets the margins and passes the time-step check (I at dt
        and dt/4 within 1 %). If none does, ``success`` is False and ``x`` is None.

    Raises
    ------
    InputError
        Unknown method, wrong settings type, bad bounds, a start outside its bounds, an
        unreadable design, a run folder of another run or a resume with other settings.
    """
    optimizer = get(method)
    settings = _checked_settings(optimizer, method, stability, max_evals, seed, settings)
    space, given_bounds, factor = _search_space(
        start, space, bounds, bound_factor, compensations, simulation, machine, parameters
    )
    stability = stability or StabilityRequirement(enabled=False)
    if simulation is None:
        simulation = Simulation(machine, contour, index, dt)
    folder = None
    if out is not None:
        folder = optimize_folder(
            out,
            space,
            method,
            simulation,
            stability,
            max_evals,
            seed,
            _input_labels(machine, contour, index),
            objective,
            folder_option,
            factor,
            given_bounds,
        )
        folder.check(resume, history=("history.jsonl",), refuse_existing=True)
        folder.create()
        history_path = folder.file("history.jsonl")
    try:
        problem = Problem(
            simulation,
            space,
            objective,
            stability,
            Path(history_path) if history_path else None,
            resume,
            progress,
            max_evals,
            command_builder,
            stage,
        )
        result = _run(optimizer, problem, method, seed, settings, simulation, objective)
        if folder is not None:
            result.save(folder.path)
            folder.finish()
    finally:
        if folder is not None:
            folder.release()  # a run that did not finish: the folder stays marked
    return result


def _run(
    optimizer: Optimizer,
    problem: Problem,
    method: str,
    seed: int | None,
    settings: Any,
    simulation: SimulationLike,
    objective,
) -> OptimizationResult:
    """The method run on ``problem`` until it stops or the budget is used up."""
    began = time.perf_counter()
    try:
        message = optimizer.run(problem, seed, settings)
    except Problem.Budget:
        message = "evaluation budget used up"
    finally:
        problem.close()
    return _result(
        problem, method, message, simulation, objective, time.perf_counter() - began, seed
    )


def _checked_settings(
    optimizer: Optimizer,
    method: str,
    stability: StabilityRequirement | None,
    max_evals: int,
    seed: int | None,
    settings: Any,
) -> Any:
    """The method's settings (its defaults when None), after the stability requirement,
    the budget and the seed are checked; a wrong type or value raises ``InputError``."""
    if not isinstance(stability, (StabilityRequirement, type(None))):
        raise InputError(
            f"stability: expected a StabilityRequirement or None, got {type(stability).__name__}"
        )
    options.count(max_evals, "max_evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "seed")
    settings = optimizer.settings_type() if settings is None else settings
    if not isinstance(settings, optimizer.settings_type):
        raise InputError(
            f"settings: {method} takes {optimizer.settings_type.__name__}, "
            f"got {type(settings).__name__}"
        )
    return settings


def _search_space(
    start: Design | Mapping[str, float] | str | Path | None,
    space: ParameterSpace | None,
    bounds: Mapping[str, tuple[float, float]] | None,
    bound_factor: float,
    compensations: Sequence[str],
    simulation: SimulationLike | None,
    machine,
    parameters: Sequence[str] | None = None,
) -> tuple[ParameterSpace, dict | None, float | None]:
    """The space searched: ``space`` as given, or the one around ``start`` (its bounds,
    the tuned compensations); with the bounds and the factor given (None with ``space``)."""
    if space is not None and (start is not None or bounds is not None or compensations):
        raise InputError(
            "optimize: give a start design (and bounds) or a ParameterSpace, "
            "not both (the space holds its start and bounds)"
        )
    if space is not None:
        return space, None, None
    loaded = (
        simulation.machine
        if simulation is not None
        else (machine if hasattr(machine, "axes") else load_machine(machine))
    )
    if loaded.drive:  # an SI drive's controller: the machine completes the start
        start = as_drive_design(loaded, start)
    elif start is None:
        raise InputError("optimize: give a start design or a ParameterSpace")
    elif parameters is not None:
        raise InputError("optimize: parameters: the paper's design tunes its five keys")
    start = as_design(start)
    tuned = compensation_extra(parse_options(",".join(compensations)), start, loaded)
    keys = None if parameters is None else tuple(parameters)
    space = ParameterSpace.around(start, bounds, bound_factor, tuned, keys)
    return space, dict(bounds or {}), bound_factor


def _result(
    problem: Problem,
    method: str,
    message: str,
    simulation: SimulationLike,
    objective,
    seconds: float,
    seed: int | None,
) -> OptimizationResult:
    history = problem.history
    accepted = None
    dt_check: dict[str, Any] = {}
    for trial in problem.best_feasible()[:VERIFY_CANDIDATES]:
        u = np.asarray(trial.u)
        command = (
            problem.command_builder(problem.space.design(u), problem.space.command_extras(u))
            if problem.space.command_extra
            else None
        )
        dt_check = verify_time_step(problem.space.design(u), simulation, objective, command)
        if dt_check["passed"]:
            accepted = trial
            break
    if accepted is None:
        reason = (
            "no evaluated design met the stability requirement and the time-step check"
            if history
            else "nothing was evaluated"
        )
        return OptimizationResult(
            x=None,
            names=problem.space.names,
            fun=math.inf,
            nfev=len(history),
            nit=_iterations(history),
            success=False,
            message=f"{message}; {reason}",
            history=history,
            margins=[],
            dt_check=dt_check,
            method=method,
            seed=seed,
            seconds=seconds,
            trial=None,
        )
    u = np.asarray(accepted.u)
    design = problem.space.design(u)
    axis_margins = [m.to_dict() for m in margins(design, simulation.machine)]
    return OptimizationResult(
        x=problem.space.values(u),
        names=problem.space.names,
        fun=accepted.value,
        nfev=len(history),
        nit=_iterations(history),
        success=True,
        message=f"{message}; optimum is evaluation {accepted.n}, "
        f"margins met, I at dt and dt/4 within "
        f"{dt_check['relative_difference']:.1e}",
        history=history,
        margins=axis_margins,
        dt_check=dt_check,
        method=method,
        seed=seed,
        seconds=seconds,
        trial=accepted,
    )


def _iterations(history: list[Trial]) -> int:
    """Number of times the best feasible value improved."""
    best, count = math.inf, 0
    for trial in history:
        if trial.feasible and trial.value < best:
            best, count = trial.value, count + 1
    return count
