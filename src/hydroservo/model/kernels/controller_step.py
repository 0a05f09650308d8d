"""The compiled controller functions by kind, for the drive kernel
(:mod:`hydroservo.model.kernels.drive`); the kind is a constant of the compiled kernel."""

from __future__ import annotations

from numba import njit

from hydroservo.model.controllers import cascade as cascade_controller
from hydroservo.model.kernels import cascade

__all__ = ["CASCADE", "sample"]

CASCADE = cascade_controller.KIND


@njit(cache=True, inline="always", error_model="numpy")
def sample(kind, plant, s, m, p, xc, position_sample):
    """One cycle of controller ``kind`` on plant ``plant`` (its set point, held)."""
    return cascade.sample(plant, s, m, p, xc, position_sample)
