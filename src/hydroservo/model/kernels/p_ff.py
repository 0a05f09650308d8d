"""The cylinder's P + feedforward controller, compiled: one cycle
(:mod:`hydroservo.model.controllers.p_ff` has the controller, its values and slots)."""

from __future__ import annotations

from numba import njit

from hydroservo.model.controllers.p_ff import (
    C_AF,
    C_FFV,
    C_INV_VR,
    C_KV,
    C_PG,
    C_RB,
    C_STATIC,
    C_T,
    X_HELD,
    X_LP,
    X_NEXT,
    X_XCP,
)
from hydroservo.model.plants.cylinder import S_PA, S_PB
from hydroservo.model.plants.friction import S_X

__all__ = ["sample"]


@njit(cache=True, error_model="numpy")
def sample(s, m, p, xc, offset, speed_add):
    """One cycle at the cylinder's state ``s``, the command at ``xc`` (m): updates the
    memory ``m`` and returns the valve command in effect until the next cycle.

    The compensations (:mod:`.compensation`) add ``offset`` (m) to the position error and
    ``speed_add`` (m/s) to the velocity the valve is opened for: a servo valve's opening sets
    the piston's speed, so its command is this loop's speed set point, where a quadrant
    pulse goes."""
    v_ff = (xc - m[X_XCP]) / p[C_T]
    m[X_XCP] = xc
    load = s[S_PA] - p[C_RB] * s[S_PB]
    if p[C_STATIC] != 0.0:
        feedback = load
    else:
        feedback = load - m[X_LP]
        m[X_LP] += p[C_AF] * (load - m[X_LP])
    u = (p[C_KV] * (xc + offset - s[S_X]) + p[C_FFV] * v_ff + speed_add) * p[C_INV_VR]
    u -= p[C_PG] * feedback
    m[X_HELD] = m[X_NEXT]
    m[X_NEXT] = u
    return m[X_HELD]
