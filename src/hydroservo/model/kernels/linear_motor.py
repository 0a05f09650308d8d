"""The linear-motor plant, compiled: its state derivatives and the force on its table
(:mod:`hydroservo.model.plants.linear_motor` has the model, its values and their slots)."""

from __future__ import annotations

import math

from numba import njit

from hydroservo.model.kernels import friction as kf
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.friction import S_V, S_X
from hydroservo.model.plants.linear_motor import P_COG_F, P_COG_K, S_I

__all__ = ["drive_force", "rhs", "motor_position", "current"]


@njit(cache=True, inline="always", error_model="numpy")
def drive_force(s, p):
    """The motor's force on the table with the cogging (N)."""
    force = p[fr.P_FORCE_GAIN] * s[S_I]
    if p[P_COG_F] == 0.0:
        return force
    return force - p[P_COG_F] * math.sin(p[P_COG_K] * s[S_X])


@njit(cache=True, inline="always", error_model="numpy")
def rhs(s, mode, p, u):
    """State derivatives under the current set point u (A), friction mode ``mode``."""
    command = min(max(u, -p[fr.P_IMAX]), p[fr.P_IMAX])
    di = (command - s[S_I]) * p[fr.P_OMEGA_C]
    if mode == 0:
        return (0.0, 0.0, di, 0.0, 0.0, 0.0)
    dv = (drive_force(s, p) - kf.friction_force(s[S_V], mode, p)) * p[fr.P_INV_MASS]
    return (s[S_V], dv, di, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def motor_position(s):
    """The motor's position, m (the table's)."""
    return s[S_X]


@njit(cache=True, inline="always", error_model="numpy")
def current(s):
    """Motor current, A."""
    return s[S_I]
