"""How a run ended, as one state: completed or not, and the reason that says why.

A run *completes* when the kernel ran it to the finish and the tool passed the end of the
contour; its index is then the integral of its terms. Every other ending is a flagged
result, never completed, with index ``inf``:

- the kernel stopped early: the tool strayed from the command (diverged), the time limit
  was reached, or friction events chattered;
- the servos reached the end of the command but the tool never passed the end of the
  contour (the machine's geometric errors carry it elsewhere);
- the index is not finite (it overflowed);
- the path error is larger than the contour itself (``Contour.size``, the larger side of
  its bounding box): such a number measures no contouring, it says the machine or the
  design is not physical.

A run that completes in a sustained oscillation (:mod:`hydroservo.scoring.oscillation`) stays
completed and is flagged ``oscillating``. The reason begins with "completed" exactly when
the run completed, so that no summary can print a run as both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from hydroservo.model import kernel
from hydroservo.scoring.oscillation import Oscillation

__all__ = ["Outcome", "first_flag", "flagged", "run_outcome", "COMPLETED", "NEVER_PASSED"]

COMPLETED = kernel.STATUS[kernel.COMPLETED]
NEVER_PASSED = (
    "the servos reached the end of the command, but the tool never passed the end of the "
    "contour (check the machine's [geometric_errors])"
)


@dataclass(frozen=True)
class Outcome:
    """The state a run ended in.

    Attributes
    ----------
    completed : bool
    reason : str
        Why it ended; begins with "completed" exactly when ``completed``.
    index : float
        The index (``inf`` unless completed).
    """

    completed: bool
    reason: str
    index: float


def _beyond_contour(largest_error_in: float, size_in: float) -> str | None:
    """The reason a completed run's path error means nothing, or None."""
    if largest_error_in <= size_in:
        return None
    return (
        f"path error {largest_error_in:.4g} in is larger than the contour itself "
        f"({size_in:.4g} in across): the run measures no contouring (check the machine's "
        f"values and [geometric_errors] and the design's compensations)"
    )


def run_outcome(
    status: int,
    t_f: float,
    oscillation: Oscillation | None,
    index: Callable[[], float],
    largest_error_in: Callable[[], float],
    size_in: float,
) -> Outcome:
    """The state a run ended in (see the module's text).

    Parameters
    ----------
    status : int
        How the kernel ended the run (a key of ``kernel.STATUS``).
    t_f : float
        When the tool passed the end of the contour, s (nan: never).
    oscillation : Oscillation or None
        A sustained oscillation found on the run.
    index, largest_error_in : callable
        The run's index and its largest |e_p| (in), asked for only when the run reached
        the end.
    size_in : float
        The contour's size, in (``Contour.size``).

    Returns
    -------
    Outcome
    """
    reached = status == kernel.COMPLETED and math.isfinite(t_f)
    if not reached:
        reason = NEVER_PASSED if status == kernel.COMPLETED else kernel.STATUS[status]
        if oscillation is not None:
            reason = f"{reason} {oscillation.description}"
        return Outcome(False, reason, math.inf)
    value = float(index())
    if not math.isfinite(value):
        # never "completed" with an index JSON can only show as null
        reason = "index not finite (overflow): the weights are too large for this run"
        if oscillation is not None:
            reason = f"{reason}; it ended {oscillation.description}"
        return Outcome(False, reason, math.inf)
    if oscillation is not None:  # already flagged: completed, oscillating
        return Outcome(True, oscillation.reason, value)
    meaningless = _beyond_contour(float(largest_error_in()), size_in)
    if meaningless is not None:
        return Outcome(False, meaningless, math.inf)
    return Outcome(True, COMPLETED, value)


def flagged(ev) -> bool:
    """Whether an evaluation is a flagged result: it did not complete, or it oscillates."""
    return not ev.completed or bool(getattr(ev, "oscillating", False))


def first_flag(named) -> str:
    """``"<name>: <reason>"`` of the first flagged evaluation of ``(name, evaluation)``
    pairs, or "" when none is: what a summary of several runs prints beside its numbers."""
    for name, ev in named:
        if flagged(ev):
            return f"{name}: {ev.reason}"
    return ""
