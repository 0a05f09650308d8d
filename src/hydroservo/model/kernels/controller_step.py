"""The compiled controller functions by kind, for the drive kernel
(:mod:`hydroservo.model.kernels.drive`); the kind is a constant of the compiled kernel."""

from __future__ import annotations

from numba import njit

from hydroservo.model.controllers import cascade as cascade_controller
from hydroservo.model.controllers import p_ff as p_ff_controller
from hydroservo.model.controllers import pid as pid_controller
from hydroservo.model.kernels import cascade, p_ff, pid

__all__ = ["CASCADE", "PID", "P_FF", "sample"]

CASCADE, PID, P_FF = cascade_controller.KIND, pid_controller.KIND, p_ff_controller.KIND


@njit(cache=True, inline="always", error_model="numpy")
def sample(kind, plant, s, m, p, xc, position_sample, offset, speed_add):
    """One cycle of controller ``kind`` on plant ``plant`` (its set point, held); the
    compensations' ``offset`` of the position set point (m) and ``speed_add`` (m/s)."""
    if kind == PID:
        return pid.sample(plant, s, m, p, xc, offset, speed_add)
    if kind == P_FF:
        return p_ff.sample(s, m, p, xc, offset, speed_add)
    return cascade.sample(plant, s, m, p, xc, position_sample, offset, speed_add)
