"""The cascade controller, compiled: one velocity cycle, and a position cycle with it
(:mod:`hydroservo.model.controllers.cascade` has the controller, its values and slots)."""

from __future__ import annotations

from numba import njit

from hydroservo.model.controllers.cascade import (
    C_AF,
    C_FFA,
    C_FFV,
    C_INV_TN,
    C_KP,
    C_KV,
    C_MOTOR_FEEDBACK,
    C_NOTCH0,
    C_NOTCHES,
    C_TP,
    C_TV,
    C_VEL_GAIN,
    X_IA,
    X_IFF,
    X_IFN,
    X_IN,
    X_INT,
    X_NOTCH0,
    X_PP,
    X_VFFP,
    X_VSET,
    X_VSN,
    X_WF,
    X_XCP,
)
from hydroservo.model.kernels import plant_step
from hydroservo.model.plants import friction as fr

__all__ = ["sample"]


@njit(cache=True, inline="always", error_model="numpy")
def _notches(p, m, x):
    """The set point x through the notch filters (transposed direct form II)."""
    for k in range(int(p[C_NOTCHES])):
        c = C_NOTCH0 + 5 * k
        z = X_NOTCH0 + 2 * k
        y = p[c] * x + m[z]
        m[z] = p[c + 1] * x - p[c + 3] * y + m[z + 1]
        m[z + 1] = p[c + 2] * x - p[c + 4] * y
        x = y
    return x


@njit(cache=True, error_model="numpy")
def sample(kind, s, m, p, xc, position_sample, offset, speed_add):
    """One velocity cycle of the controller at the plant's state ``s`` (plant ``kind``),
    the command at ``xc`` (m); a position cycle too if ``position_sample``. Updates the
    memory ``m`` and returns the current set point in effect until the next cycle (A).

    The compensations (:mod:`.compensation`) add ``offset`` (m) to the position set point
    (not to the command the feedforward differentiates) and ``speed_add`` (m/s) to the
    speed set point, where a CNC's quadrant (friction) compensation adds its pulse (Siemens'
    quadrant error compensation, Heidenhain's): a speed pulse at the reversal lets the
    velocity loop's own gain and integral make the torque that breaks the table loose,
    at once, instead of waiting for the position error to build up."""
    if position_sample:
        tp = p[C_TP]
        if p[C_MOTOR_FEEDBACK] != 0.0:
            xm = plant_step.motor_position(kind, s) / p[C_VEL_GAIN]
        else:
            xm = s[fr.S_X]
        v_ff = (xc - m[X_XCP]) / tp
        a_ff = (v_ff - m[X_VFFP]) / tp
        m[X_VSET], m[X_IFF] = m[X_VSN], m[X_IFN]
        m[X_VSN] = p[C_KV] * (xc + offset - xm) + p[C_FFV] * v_ff
        m[X_IFN] = p[C_FFA] * a_ff
        m[X_XCP], m[X_VFFP] = xc, v_ff
    tv = p[C_TV]
    position = plant_step.motor_position(kind, s)
    speed = (position - m[X_PP]) / tv
    m[X_PP] = position
    m[X_WF] += p[C_AF] * (p[C_VEL_GAIN] * (m[X_VSET] + speed_add) - m[X_WF])
    e = m[X_WF] - speed
    integral = m[X_INT] + tv * e
    i = _notches(p, m, p[C_KP] * (e + p[C_INV_TN] * integral) + m[X_IFF])
    limit = p[fr.P_IMAX]
    if abs(i) <= limit or e * i < 0.0:
        m[X_INT] = integral
    m[X_IA] = m[X_IN]
    m[X_IN] = i
    return m[X_IA]
