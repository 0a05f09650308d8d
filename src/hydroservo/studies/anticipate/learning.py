"""Iterative learning on the nonlinear simulation: repeat the contour, measure the error,
correct the command.

u_{k+1} = u_k + alpha_k * Q L e_k, with e_k the tracking error of iteration k (the contour's
command minus the slide position, per axis), L the regularised inverse of the linearised
closed loop and Q a zero-phase low-pass (``inverse``). The step alpha_k is found by a line
search on the index: a correction that does not lower the index is halved, so the index
falls monotonically and the iteration converges (it stops when no step helps). docs/model.md
section 8: plain P-type learning diverges on this model; through the model inverse it
converges, and the line search keeps the nonlinear events (backlash crossings, stick at
stops) from making it diverge.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.model.design import Design
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import (
    MethodOutput,
    Reference,
    axis_designs,
    flow_limited_speed,
)
from hydroservo.studies.anticipate.inverse import apply_filter, inverse_filter

__all__ = ["learn", "Learning", "LearningSettings"]


@dataclass(frozen=True)
class LearningSettings:
    """Settings of iterative learning.

    Attributes
    ----------
    iterations : int
        Learning iterations at most (each one or more simulations).
    beta : float
        Regularisation of the inverse.
    cutoff_hz : float
        Cut-off of the zero-phase Q filter, Hz.
    min_step : float
        The line search gives up below this step.
    speed_margin : float
        Share of each axis's flow-limited speed the command may ask for.
    error : {"path", "tracking"}
        The error learned on: the geometric (path) error or the tracking error.
    """

    iterations: int = 40
    beta: float = 1e-3
    cutoff_hz: float = 30.0
    min_step: float = 1.0 / 64
    speed_margin: float = 0.9
    error: str = "path"

    def __post_init__(self):
        options.count(self.iterations, "iterations", 1, options.MAX_ITERATIONS)
        for name in ("beta", "cutoff_hz", "min_step", "speed_margin"):
            options.positive(getattr(self, name), name)
        if self.error not in ("path", "tracking"):
            raise InputError(f"error: 'path' or 'tracking', got {self.error!r}")


class Learning:
    """Iterative learning through the regularised inverse (the default method)."""

    name = "learning"
    settings_type = LearningSettings

    def compute(
        self, reference: Reference, design: Design, settings: LearningSettings, progress
    ) -> MethodOutput:
        command, details = learn(
            reference,
            design,
            iterations=settings.iterations,
            beta=settings.beta,
            cutoff_hz=settings.cutoff_hz,
            min_step=settings.min_step,
            speed_margin=settings.speed_margin,
            error=settings.error,
            progress=progress,
        )
        return MethodOutput(command, details)


registry.register(Learning())


def learn(
    ref: Reference,
    design: Design,
    initial: np.ndarray | None = None,
    iterations: int = 40,
    beta: float = 1e-3,
    cutoff_hz: float = 30.0,
    min_step: float = 1.0 / 64,
    speed_margin: float = 0.9,
    error: str = "tracking",
    progress: Callable[[Evaluation], None] | None = None,
) -> tuple[np.ndarray, dict]:
    """Learn a command (2, n) on the reference grid; returns it and the iteration record."""
    sim = ref.simulation
    filters = [
        inverse_filter(a, servo, ref.fft_length, ref.dt, beta, cutoff_hz)
        for a, servo in zip(sim.machine.axes, axis_designs(design))
    ]
    speed_limit = speed_margin * np.asarray(flow_limited_speed(sim))
    command = ref.r.copy() if initial is None else initial.copy()
    ev = sim.run(design, ref.table(command), run_until=ref.horizon)
    if progress:
        progress(ev)
    history = [ev.index]
    step = 1.0
    for _ in range(iterations):
        e = ref.tracking_error(ev) if error == "tracking" else ref.path_error_vector(ev)
        correction = np.vstack([apply_filter(e[a], filters[a], ref.fft_length) for a in range(2)])
        improved = False
        while step >= min_step:
            trial = command + step * correction
            if ref.within_speed(trial, speed_limit):
                trial_ev = sim.run(design, ref.table(trial), run_until=ref.horizon)
                if progress:
                    progress(trial_ev)
                if trial_ev.completed and trial_ev.index < ev.index:
                    command, ev, improved = trial, trial_ev, True
                    history.append(ev.index)
                    step = min(1.0, 2 * step)
                    break
            step /= 2
        if not improved:
            break
    return command, {
        "iterations": len(history) - 1,
        "index_history": history,
        "beta": beta,
        "cutoff_hz": cutoff_hz,
    }
