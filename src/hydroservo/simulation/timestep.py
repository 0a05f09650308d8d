"""The time-step check: a run at dt compared with the same run at dt/4.

One check for every command: the optimizers' optimum must pass it
(:func:`verify_time_step`), and a user-given ``--dt`` or an anticipated command is
reported with it (:func:`check_time_step`, :class:`TimeStepCheck`). It runs any set-up
with ``dt``, ``with_dt`` and ``run`` (a :class:`~hydroservo.simulation.run.Simulation`,
or a robust set-up over several machines), so this module imports no run of its own:
the command line names ``DEFAULT_DT`` without loading the compiled kernels.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

__all__ = [
    "DEFAULT_DT",
    "DT_CHECK_TOLERANCE",
    "TimeStepCheck",
    "check_time_step",
    "verify_time_step",
]

# s; converged: see tests/simulation/test_convergence.py (here, not with the run, so that
# the command line can name it without importing the compiled kernels)
DEFAULT_DT = 2e-4
DT_CHECK_TOLERANCE = 0.01  # the objective at dt and dt/4 must agree this closely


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


def verify_time_step(
    design,
    simulation,
    objective: Callable[[Any], float] = operator.attrgetter("index"),
    command=None,
    coarse=None,
) -> dict:
    """Objective at the simulation's dt and at dt/4, and whether they agree within 1 %.

    Parameters
    ----------
    design : Design
    simulation : Simulation or SimulationLike
        The set-up at the time step to check (anything with ``dt``, ``with_dt`` and
        ``run``).
    objective : callable
        Evaluation -> float compared (default: the index).
    command : CommandTable, optional
        A command the servos follow instead of the contour's own.
    coarse : Evaluation, optional
        The run at the simulation's dt if it is already done (it is not repeated).

    Returns
    -------
    dict
        ``dt`` (s), ``value`` and ``value_dt_over_4`` (inf if a run did not complete),
        ``relative_difference`` (|value - value_dt_over_4| / |value_dt_over_4|),
        ``tolerance`` (``DT_CHECK_TOLERANCE``) and ``passed``.
    """
    fine = simulation.with_dt(simulation.dt / 4)
    coarse_ev = coarse if coarse is not None else simulation.run(design, command)
    fine_ev = fine.run(design, command)
    a = objective(coarse_ev) if coarse_ev.completed else math.inf
    b = objective(fine_ev) if fine_ev.completed else math.inf
    diff = abs(a - b) / abs(b) if math.isfinite(a) and math.isfinite(b) and b != 0 else math.inf
    return {
        "dt": simulation.dt,
        "value": a,
        "value_dt_over_4": b,
        "relative_difference": diff,
        "tolerance": DT_CHECK_TOLERANCE,
        "passed": diff <= DT_CHECK_TOLERANCE,
    }


def check_time_step(design, simulation, command=None, coarse=None) -> TimeStepCheck:
    """Check a run at the simulation's dt against dt/4 (:func:`verify_time_step`, the
    index compared).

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
    return TimeStepCheck.from_dict(
        verify_time_step(design, simulation, command=command, coarse=coarse)
    )
