"""The ball-screw plant, compiled: its state derivatives and the force on its table
(:mod:`hydroservo.model.plants.ballscrew` has the model, its values and their slots)."""

from __future__ import annotations

from numba import njit

from hydroservo.model.kernels import friction as kf
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.ballscrew import P_C, P_GAP, P_INV_J, P_K, P_R, S_I, S_TH, S_W
from hydroservo.model.plants.friction import S_V, S_X

__all__ = ["spring_force", "rhs", "motor_position", "current"]


@njit(cache=True, inline="always", error_model="numpy")
def spring_force(s, p):
    """The force of screw and nut on the table (N): stiffness and damping outside the gap."""
    r = p[P_R]
    d = r * s[S_TH] - s[S_X]
    gap = p[P_GAP]
    if d > gap:
        d -= gap
    elif d < -gap:
        d += gap
    else:
        return 0.0
    return p[P_K] * d + p[P_C] * (r * s[S_W] - s[S_V])


@njit(cache=True, inline="always", error_model="numpy")
def rhs(s, mode, p, u):
    """State derivatives under the current set point u (A), friction mode ``mode``."""
    command = min(max(u, -p[fr.P_IMAX]), p[fr.P_IMAX])
    di = (command - s[S_I]) * p[fr.P_OMEGA_C]
    force = spring_force(s, p)
    dw = (p[fr.P_FORCE_GAIN] * s[S_I] - p[P_R] * force) * p[P_INV_J]
    if mode == 0:
        return (0.0, 0.0, s[S_W], dw, di, 0.0)
    dv = (force - kf.friction_force(s[S_V], mode, p)) * p[fr.P_INV_MASS]
    return (s[S_V], dv, s[S_W], dw, di, 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def motor_position(s):
    """Motor angle, rad."""
    return s[S_TH]


@njit(cache=True, inline="always", error_model="numpy")
def current(s):
    """Motor current, A."""
    return s[S_I]
