"""The time-step check: a run at dt compared with the same run at dt/4.

One check for every command: the optimizers' optimum must pass it
(:func:`hydroservo.studies.optimize.verify_time_step`), and a user-given ``--dt`` or an
anticipated command is reported with it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_DT", "TimeStepCheck", "check_time_step", "evaluate_checked"]

# s; converged: see tests/simulation/test_convergence.py (here, not in evaluate, so that
# the command line can name it without importing the compiled kernels)
DEFAULT_DT = 2e-4


@dataclass(frozen=True)
class TimeStepCheck:
    """The index at dt and at dt/4, and whether they agree within the tolerance.

    Attributes
    ----------
    dt : float
        The time step checked, s.
    value, value_dt_over_4 : float
        The index at dt and at dt/4 (inf if that run did not complete).
    relative_difference : float
        |value - value_dt_over_4| / |value_dt_over_4| (inf if not comparable).
    tolerance : float
        The relative difference allowed (0.01).
    passed : bool
    """

    dt: float
    value: float
    value_dt_over_4: float
    relative_difference: float
    tolerance: float
    passed: bool

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TimeStepCheck:
        """The check :meth:`to_dict` (or ``verify_time_step``) gave; None reads as inf."""

        def num(key):
            return math.inf if data[key] is None else float(data[key])

        return cls(
            float(data["dt"]),
            num("value"),
            num("value_dt_over_4"),
            num("relative_difference"),
            float(data["tolerance"]),
            bool(data["passed"]),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (non-finite values as None)."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }

    def summary(self) -> str:
        """One line: what was compared and the verdict."""
        return (
            f"time step dt = {self.dt:g} s checked against dt/4: the index differs by "
            f"{100 * self.relative_difference:.3g} % (allowed {100 * self.tolerance:g} %): "
            f"{'passed' if self.passed else 'FAILED'}"
        )

    def warning(self, what_ran: str = "--dt") -> str | None:
        """The ``warning: ...`` line for a failed check (None if it passed)."""
        if self.passed:
            return None
        fine = self.dt / 4
        a, b = self.value, self.value_dt_over_4
        if math.isfinite(a) and math.isfinite(b):
            what = (
                f"the index is {a:.6g} at dt and {b:.6g} at dt/4 = {fine:g} s, "
                f"{100 * self.relative_difference:.3g} % apart (the check allows "
                f"{100 * self.tolerance:g} %)"
            )
        else:
            what = (
                f"the run {'at dt' if not math.isfinite(a) else f'at dt/4 = {fine:g} s'} "
                f"did not complete, the other did"
            )
        return (
            f"warning: {what_ran} {self.dt:g} s fails the time-step check: {what}; "
            f"the result is not converged, use a smaller --dt"
        )

    def __repr__(self) -> str:
        return (
            f"TimeStepCheck(dt={self.dt:g}, {100 * self.relative_difference:.3g} % apart, "
            f"{'passed' if self.passed else 'FAILED'})"
        )


def check_time_step(design, simulation, command=None, coarse=None) -> TimeStepCheck:
    """Check a run at the simulation's dt against dt/4
    (:func:`hydroservo.studies.optimize.verify_time_step`, the index compared).

    Parameters
    ----------
    design : Design
    simulation : Simulation
    command : CommandTable, optional
        A command followed instead of the contour's own.
    coarse : Evaluation, optional
        The run at dt if already done.

    Returns
    -------
    TimeStepCheck
    """
    from hydroservo.studies.optimize import verify_time_step

    return TimeStepCheck.from_dict(
        verify_time_step(design, simulation, command=command, coarse=coarse)
    )


def evaluate_checked(
    design,
    *,
    machine="paper",
    contour="paper",
    index=None,
    dt: float | None = None,
    command=None,
    trace: str | Path | None = None,
    keep_trace: bool | None = None,
    states: bool = False,
) -> tuple[Any, TimeStepCheck | None]:
    """Evaluate a design and, for a time step other than the default, check it against dt/4.

    Parameters
    ----------
    design, machine, contour, index, command
        As for :func:`hydroservo.evaluate` (``command`` a table or a CSV path).
    dt : float, optional
        Time step, s; None: the converged default (not checked).
    trace : path, optional
        Write the run's samples there (:meth:`Evaluation.write_trace`).
    keep_trace : bool, optional
        Keep the samples of a long run (:class:`hydroservo.Simulation`); implied by
        ``trace``.
    states : bool
        Keep the servo states in the trace (:meth:`hydroservo.Simulation.run`).

    Returns
    -------
    Evaluation, TimeStepCheck or None
    """
    from hydroservo.motion.command import CommandTable, load_command
    from hydroservo.simulation.evaluate import DEFAULT_DT, Simulation, evaluate

    if command is not None and not isinstance(command, CommandTable):
        command = load_command(command)
    step = DEFAULT_DT if dt is None else dt
    if trace is not None:
        keep_trace = True
    ev = evaluate(
        design,
        machine=machine,
        contour=contour,
        index=index,
        dt=step,
        command=command,
        keep_trace=keep_trace,
        states=states,
    )
    if trace is not None:
        ev.write_trace(trace)
    if dt is None or dt == DEFAULT_DT:
        return ev, None
    sim = Simulation(machine, contour, index, step)
    return ev, check_time_step(ev.design, sim, command=command, coarse=ev)
