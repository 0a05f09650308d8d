"""The one progress event of every long operation, and the callback type that receives it.

Every long-running function of the library (``optimize``, ``calibrate``, ``reproduce``,
``anticipate``, ``montecarlo``, ``sensitivity``, ...) takes ``progress=`` a callable of one
:class:`Progress` argument and calls it after each unit of work, so one display (the
CLI's bar, a notebook widget, the tuner's page) serves them all.

>>> events = []
>>> notify = Reporter(events.append, total=3, stage="demo")
>>> notify(best=2.0); notify(best=1.0)
>>> events[-1].done, events[-1].total, events[-1].best
(2, 3, 1.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Progress", "ProgressCallback", "Reporter"]


@dataclass(frozen=True)
class Progress:
    """One step of a long operation.

    Attributes
    ----------
    done : int
        Units of work finished so far (evaluations, samples, iterations), this stage.
    total : int or None
        Units expected in this stage, None when open-ended.
    stage : str
        What is running (``"optimize"``, ``"polish"``, ``"robustness"``, ...).
    best : float or None
        Best objective value so far (lower is better), when the operation has one.
    item : object
        The unit just finished (a ``Trial``, an ``Evaluation``, a sample summary), or None.
    """

    done: int
    total: int | None = None
    stage: str = ""
    best: float | None = None
    item: Any = None


#: What a long operation's ``progress=`` takes: a callable that receives each
#: :class:`Progress` event (``print`` will do).
ProgressCallback = Callable[[Progress], None]


class Reporter:
    """Counts units of work and sends a :class:`Progress` to a callback after each.

    Parameters
    ----------
    callback : callable or None
        Receives every event; None makes the reporter silent.
    total : int, optional
        Units expected.
    stage : str
        Name of the stage.
    done : int
        Units already finished (a resumed run).
    """

    def __init__(
        self,
        callback: ProgressCallback | None,
        total: int | None = None,
        stage: str = "",
        done: int = 0,
    ):
        self.callback, self.total, self.stage, self.done = callback, total, stage, done
        self.best: float | None = None

    def __call__(self, item: Any = None, best: float | None = None, advance: int = 1) -> None:
        """Count ``advance`` finished units (``item`` the last one) and notify."""
        self.done += advance
        if best is not None and math.isfinite(best) and (self.best is None or best < self.best):
            self.best = float(best)
        if self.callback is not None:
            self.callback(Progress(self.done, self.total, self.stage, self.best, item))

    def stage_to(self, stage: str, total: int | None = None) -> None:
        """Start a new stage (its count starts at zero)."""
        self.stage, self.total, self.done = stage, total, 0
