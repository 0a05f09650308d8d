"""The valve-controlled cylinder, compiled: its state derivatives and the force on its
piston (:mod:`hydroservo.model.plants.cylinder` has the model, its values and slots)."""

from __future__ import annotations

import math

from numba import njit

from hydroservo.model.kernels import friction as kf
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.cylinder import (
    P_AA,
    P_AB,
    P_BETA,
    P_HALF,
    P_K,
    P_LEAK,
    P_PS,
    P_PT,
    P_VA0,
    P_VB0,
    P_WV,
    P_ZV,
    S_PA,
    S_PB,
    S_WV,
    S_XV,
)
from hydroservo.model.plants.friction import S_V, S_X

__all__ = ["drive_force", "rhs", "motor_position", "current"]


@njit(cache=True, inline="always", error_model="numpy")
def _root(drop):
    """sqrt of a pressure drop, negative for a reversed one."""
    return math.sqrt(drop) if drop >= 0.0 else -math.sqrt(-drop)


@njit(cache=True, inline="always", error_model="numpy")
def drive_force(s, p):
    """The chambers' force on the piston (N)."""
    return s[S_PA] * p[P_AA] - s[S_PB] * p[P_AB]


@njit(cache=True, inline="always", error_model="numpy")
def rhs(s, mode, p, u):
    """State derivatives under the valve command u (1 = rated opening)."""
    command = min(max(u, -1.0), 1.0)
    xv = s[S_XV]
    wv = p[P_WV]
    d_wv = wv * wv * (command - xv) - 2.0 * p[P_ZV] * wv * s[S_WV]
    k, pa, pb = p[P_K], s[S_PA], s[S_PB]
    if xv >= 0.0:
        qa = k * xv * _root(p[P_PS] - pa)
        qb = -k * xv * _root(pb - p[P_PT])
    else:
        qa = k * xv * _root(pa - p[P_PT])
        qb = -k * xv * _root(p[P_PS] - pb)
    ql = p[P_LEAK] * (pa - pb)
    x, v = s[S_X], s[S_V]
    va = p[P_VA0] + p[P_AA] * (p[P_HALF] + x)
    vb = p[P_VB0] + p[P_AB] * (p[P_HALF] - x)
    d_pa = p[P_BETA] / va * (qa - p[P_AA] * v - ql)
    d_pb = p[P_BETA] / vb * (qb + p[P_AB] * v + ql)
    if mode == 0:
        return (0.0, 0.0, d_pa, d_pb, s[S_WV], d_wv)
    dv = (drive_force(s, p) - kf.friction_force(v, mode, p)) * p[fr.P_INV_MASS]
    return (v, dv, d_pa, d_pb, s[S_WV], d_wv)


@njit(cache=True, inline="always", error_model="numpy")
def motor_position(s):
    """The piston's position, m (what its feedback reads)."""
    return s[S_X]


@njit(cache=True, inline="always", error_model="numpy")
def current(s):
    """The spool's opening (1 = rated)."""
    return s[S_XV]
