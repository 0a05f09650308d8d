"""The table's friction, compiled: the sliding force and the stick/slip events
(:mod:`hydroservo.model.plants.friction` has the model and the packed slots)."""

from __future__ import annotations

import math

from numba import njit

from hydroservo.model.plants.friction import P_FC, P_FS, P_FSTATIC, P_FV, P_INV_VS

__all__ = ["friction_force", "event", "new_mode"]

# (v/stribeck_velocity)**2 beyond which the Stribeck term is left out: exp(-40) = 4e-18
# of friction_stribeck, below the round-off of the forces it would be added to (the
# exponential is most of a sliding step's cost, and a table on a contour slides well
# beyond its Stribeck velocity most of the time)
NEGLIGIBLE_STRIBECK = 40.0


@njit(cache=True, inline="always", error_model="numpy")
def friction_force(v, mode, p):
    """Sliding friction (N) at velocity v in direction ``mode``."""
    excess = v * p[P_INV_VS]
    squared = excess * excess
    if squared > NEGLIGIBLE_STRIBECK:
        return mode * p[P_FC] + p[P_FV] * v
    return mode * (p[P_FC] + p[P_FS] * math.exp(-squared)) + p[P_FV] * v


@njit(cache=True, inline="always", error_model="numpy")
def event(v, mode, drive, p):
    """> 0 once the friction mode must change: breakaway when stuck (|drive| beyond the
    static friction), the velocity through 0 when sliding; never without static friction."""
    if p[P_FSTATIC] == 0.0:
        return -1.0
    if mode == 0:
        return abs(drive) - p[P_FSTATIC]
    return -v * mode


@njit(cache=True, inline="always", error_model="numpy")
def new_mode(drive, p):
    """The mode of a table at rest under the force ``drive`` (N)."""
    if abs(drive) <= p[P_FSTATIC]:
        return 0
    return 1 if drive > 0.0 else -1
