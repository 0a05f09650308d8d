"""LinuxCNC's PID, compiled: one servo period (:mod:`hydroservo.model.controllers.pid` has
the controller, its values and slots)."""

from __future__ import annotations

from numba import njit

from hydroservo.model.controllers.pid import (
    C_D,
    C_DEADBAND,
    C_FF0,
    C_FF1,
    C_FF2,
    C_FF3,
    C_I,
    C_MAX,
    C_MOTOR_FEEDBACK,
    C_P,
    C_PERIOD,
    C_TABLE_PER_MOTOR,
    X_CMD,
    X_CMD_D,
    X_CMD_DD,
    X_E,
    X_HELD,
    X_INT,
    X_LIMIT,
)
from hydroservo.model.kernels import plant_step
from hydroservo.model.plants import friction as fr

__all__ = ["sample"]


@njit(cache=True, error_model="numpy")
def sample(kind, s, m, p, xc, offset, speed_add):
    """One servo period at the plant's state ``s`` (plant ``kind``), the command at
    ``xc`` (m): updates the memory ``m`` and returns the current set point (A).

    The compensations (:mod:`.compensation`) add ``offset`` (m) to the error (not to the
    command the feedforward differentiates) and ``speed_add`` (m/s) to its output through
    ``D``: the output is the torque set point, and ``D`` (A s/m) the loop's velocity gain
    (LinuxCNC's current-mode tuning), so a speed pulse acts on the torque as it does
    through a cascade's velocity loop (its proportional part), the place of a CNC's
    quadrant compensation; without ``D`` a pulse does nothing."""
    if p[C_MOTOR_FEEDBACK] != 0.0:
        xm = plant_step.motor_position(kind, s) * p[C_TABLE_PER_MOTOR]
    else:
        xm = s[fr.S_X]
    e = xc + offset - xm
    band = p[C_DEADBAND]
    if e > band:
        e -= band
    elif e < -band:
        e += band
    else:
        e = 0.0
    period = p[C_PERIOD]
    if e * m[X_LIMIT] <= 0.0:  # LinuxCNC: no wind-up while the output is at its limit
        m[X_INT] += e * period
    e_d = (e - m[X_E]) / period
    m[X_E] = e
    c_d = (xc - m[X_CMD]) / period
    c_dd = (c_d - m[X_CMD_D]) / period
    c_ddd = (c_dd - m[X_CMD_DD]) / period
    m[X_CMD], m[X_CMD_D], m[X_CMD_DD] = xc, c_d, c_dd
    out = p[C_P] * e + p[C_I] * m[X_INT] + p[C_D] * e_d
    out += p[C_FF0] * xc + p[C_FF1] * c_d + p[C_FF2] * c_dd + p[C_FF3] * c_ddd
    out += p[C_D] * speed_add
    limit = p[C_MAX]
    m[X_LIMIT] = 0.0
    if out > limit:
        out, m[X_LIMIT] = limit, 1.0
    elif out < -limit:
        out, m[X_LIMIT] = -limit, -1.0
    m[X_HELD] = out
    return out
