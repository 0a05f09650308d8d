"""Anticipation: pre-compensated commands xc*(t), yc*(t) that make the tool follow the
original contour more closely (the paper's proposed next step).

Every method yields a command table for the servo, so any result can be handed to a
machine as a part program's command; path error and index are always measured against
the original contour.

Each method is one module that registers an :class:`AnticipationMethod`; adding a module
to this package that calls ``registry.register`` adds a method.

Methods
-------
learning (default)
    Iterative learning on the nonlinear simulation through the regularised inverse of the
    linearised closed loop, on the geometric error, with a line search (``learning``).
preshape
    The command filtered once through that inverse, with a finite preview (``preshape``).
reversal
    Backlash push and friction pulse at every axis reversal, sized from the machine and
    tuned (``reversal``).
feedforward
    Velocity feedforward at the velocity-error junction as its equivalent command; the
    gain alone, or jointly with the five servo parameters (``joint=True``).
optimal
    Least squares on the nonlinear simulation: a piecewise-linear command correction
    that minimises the index and the largest |e_p| together, optionally over sampled
    machines at once (``robust_machines=N``) (``optimal``).
"""

from __future__ import annotations

import dataclasses
import importlib
import pkgutil
import tempfile
from pathlib import Path
from typing import Any

from hydroservo.progress import ProgressCallback, Reporter
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import (
    AnticipationMethod,
    MethodOutput,
    Reference,
    flow_limited_speed,
    ripple_time_constants,
    settings_from,
)
from hydroservo.studies.anticipate.result import AnticipationResult
from hydroservo.studies.anticipate.robustness import PERTURBATIONS, perturbations_of, robustness

for _module in pkgutil.iter_modules(__path__):  # each method module registers itself
    importlib.import_module(f"{__name__}.{_module.name}")

__all__ = [
    "anticipate",
    "METHODS",
    "AnticipationMethod",
    "AnticipationResult",
    "MethodOutput",
    "Reference",
    "robustness",
    "PERTURBATIONS",
    "flow_limited_speed",
    "registry",
]

METHODS = tuple(registry.methods())
HORIZON_AFTER_END = 0.05  # s of learning horizon beyond the contour's duration


def _as_written(table):
    """The table exactly as ``CommandTable.write_csv`` writes it and ``load_command`` reads
    it back, so the numbers reported are those of the file."""
    from hydroservo.io.files import immediate
    from hydroservo.motion.command import load_command

    with tempfile.TemporaryDirectory() as folder, immediate():  # a scratch file, no output
        path = Path(folder) / "command.csv"
        table.write_csv(path)
        return load_command(path)


def anticipate(
    design,
    method: str = "learning",
    *,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
    settings: Any = None,
    robust: bool = False,
    progress: ProgressCallback | None = None,
    **method_options: Any,
) -> AnticipationResult:
    """Compute a pre-compensated command for a design on a contour, score it as written,
    check its time step and (``robust``) try it on perturbed machines.

    Parameters
    ----------
    design : Design, mapping or str
        The servo the command is for (a Design, the five values, or a design's name or
        path).
    method : str
        A registered method (``METHODS``: learning, preshape, reversal, feedforward,
        optimal).
    machine, contour, index, dt
        As for :func:`hydroservo.evaluate`.
    settings : settings object or mapping, optional
        The method's settings (its ``settings_type``: ``LearningSettings``,
        ``PreshapeSettings``, ``ReversalSettings``, ``FeedforwardSettings``,
        ``OptimalSettings``).
    robust : bool
        Also run the command on the perturbed machines (``PERTURBATIONS``; an SI drive's
        plant's, ``robustness.perturbations_of``).
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after every simulation (stage
        ``"anticipate (METHOD)"``, then ``"time-step check"`` and ``"robustness"``).
    **method_options
        Settings of the method by name (``iterations=20`` for learning, ``joint=True`` for
        feedforward, ...): an option of another method is refused.

    Returns
    -------
    AnticipationResult

    Raises
    ------
    InputError
        An unknown method, an option the method does not take, a bad design or option.
    SearchFailed
        ``joint``: no evaluated design met the stability requirement and the time-step
        check (not bad input: the CLI exits with status 1).
    """
    chosen = registry.get(method)
    values = settings_from(chosen, settings, **method_options)
    sim = Simulation(machine, contour, index, dt, keep_trace=True)  # methods read the trace
    design = sim.axes.design(design)  # the paper's Design, or an SI drive's controllers
    if hasattr(chosen, "check"):  # a method that cannot apply refuses before any run
        chosen.check(design, values)
    ref = Reference(sim, sim.duration + HORIZON_AFTER_END)  # planned clock if limits
    report = Reporter(progress, stage=f"anticipate ({method})")

    def simulated(ev) -> None:
        report(ev, best=ev.index if ev is not None and ev.completed else None)

    before = sim.run(design)
    simulated(before)
    output = chosen.compute(ref, design, values, simulated)
    servo = output.design or design
    table = _as_written(ref.table(output.command))
    after = sim.run(servo, table)
    simulated(after)
    report.stage_to("time-step check", 1)
    from hydroservo.simulation.timestep import check_time_step

    dt_check = check_time_step(servo, sim, command=table, coarse=after)
    report()
    speeds = list(table.servo_speed(ripple_time_constants(sim.machine)))
    limits = flow_limited_speed(sim)
    details = {
        **output.details,
        "max_command_speed_in_per_s": speeds,
        "flow_limited_speed_in_per_s": list(limits),
        "within_flow_limit": all(s <= lim for s, lim in zip(speeds, limits)),
    }
    rows = None
    if robust:
        report.stage_to("robustness", len(perturbations_of(sim.machine)))
        rows = tuple(
            robustness(sim, servo, table, baseline_design=design, progress=lambda row: report(row))
        )
    return AnticipationResult(
        method,
        dataclasses.asdict(values),
        table,
        servo,
        design,
        before.to_dict(),
        after.to_dict(),
        details,
        dt_check,
        rows,
        before,
        after,
        sim.contour,
    )
