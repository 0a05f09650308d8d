"""The tuner's linear view of an SI drive axis: its discrete loops' frequency responses
(open velocity and position loops, :mod:`hydroservo.model.stability.drive_linear`) and the
step response of its closed position loop, cycle by cycle. Plain arrays: the tuner
(:mod:`hydroservo.app.model`) makes its curves of them."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops, linear_response
from hydroservo.model.stability.operating import operating_arguments

__all__ = ["loop_response", "closed_step", "MAX_STEP_CYCLES"]

MAX_STEP_CYCLES = 40_000  # the longest step response drawn, cycles (5 s at 125 us)


@lru_cache(maxsize=16)
def _loops(plant, controller, operating=None):
    """The axis's discrete loops (matrix exponentials: once per frame for both loops), a
    cylinder's at its operating point (default mid-stroke, extending)."""
    point = operating_arguments(plant, operating)
    return drive_loops(plant, controller, point)


def loop_response(
    axis, controller, omega: np.ndarray, loop: str, operating=None
) -> tuple[np.ndarray, np.ndarray]:
    """The open loop ``loop`` ("velocity" or "position") of a drive axis at the
    frequencies ``omega`` (rad/s) below its Nyquist frequency: (those frequencies, L)."""
    loops = _loops(axis.plant, controller, operating)
    system = loops.velocity if loop == "velocity" else loops.position
    below = omega[omega < math.pi / float(system.dt)]
    return below, frequency_response(system, below)


def closed_step(
    axis, controller, duration: float, samples: int, operating=None
) -> tuple[np.ndarray, np.ndarray]:
    """The table's response to a unit step of the command (from rest), at ``samples``
    times over ``duration`` s (on the velocity cycles): (t, position per unit step); a
    cylinder's at its operating point."""
    cycle = controller.cycle_velocity
    count = min(max(round(duration / cycle), 2), MAX_STEP_CYCLES)
    command = np.ones(count)
    command[0] = 0.0  # at rest at 0, the step from the first cycle on
    point = operating_arguments(axis.plant, operating)
    position = linear_response(axis.plant, controller, command * 1e-3, operating=point) / 1e-3
    picked = np.unique(np.linspace(0, count - 1, samples).round().astype(np.int64))
    return picked * cycle, position[picked]
