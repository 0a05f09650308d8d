"""The compiled plant functions by kind, for the drive kernel
(:mod:`~hydroservo.model.kernels.drive`): each takes the plant's kind (a constant of the
compiled kernel, so every branch but one folds away) and calls that plant's own."""

from __future__ import annotations

import math

from numba import njit

from hydroservo.model.kernels import ballscrew, cylinder, linear_motor
from hydroservo.model.kernels import friction as kf
from hydroservo.model.plants import ballscrew as ballscrew_plant
from hydroservo.model.plants import cylinder as cylinder_plant
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants import linear_motor as linear_motor_plant

__all__ = [
    "BALLSCREW",
    "LINEAR_MOTOR",
    "CYLINDER",
    "rhs",
    "drive_force",
    "motor_position",
    "current",
    "with_current",
    "current_decay",
    "current_loop",
]

BALLSCREW, LINEAR_MOTOR = ballscrew_plant.KIND, linear_motor_plant.KIND
CYLINDER = cylinder_plant.KIND


@njit(cache=True, inline="always", error_model="numpy")
def rhs(kind, s, mode, p, u):
    """State derivatives of plant ``kind`` under its set point u."""
    if kind == BALLSCREW:
        return ballscrew.rhs(s, mode, p, u)
    if kind == CYLINDER:
        return cylinder.rhs(s, mode, p, u)
    return linear_motor.rhs(s, mode, p, u)


@njit(cache=True, inline="always", error_model="numpy")
def drive_force(kind, s, p):
    """The force that drives the table against its friction (N)."""
    if kind == BALLSCREW:
        return ballscrew.spring_force(s, p)
    if kind == CYLINDER:
        return cylinder.drive_force(s, p)
    return linear_motor.drive_force(s, p)


@njit(cache=True, inline="always", error_model="numpy")
def motor_position(kind, s):
    """The motor's position (rad for a rotary motor, m for a linear one)."""
    if kind == BALLSCREW:
        return ballscrew.motor_position(s)
    if kind == CYLINDER:
        return cylinder.motor_position(s)
    return linear_motor.motor_position(s)


@njit(cache=True, inline="always", error_model="numpy")
def current(kind, s):
    """The motor current (A)."""
    if kind == BALLSCREW:
        return ballscrew.current(s)
    if kind == CYLINDER:
        return cylinder.current(s)
    return linear_motor.current(s)


@njit(cache=True, inline="always", error_model="numpy")
def event(kind, s, mode, p):
    """> 0 once the friction mode must change (``friction.event``)."""
    return kf.event(s[fr.S_V], mode, drive_force(kind, s, p), p)


@njit(cache=True, inline="always", error_model="numpy")
def with_current(kind, s, i):
    """The state s with its motor current set to i (A); a cylinder's as it is (its valve
    is integrated with the rest)."""
    if kind == CYLINDER:
        return s
    if kind == BALLSCREW:
        return (s[0], s[1], s[2], s[3], i, s[5])
    return (s[0], s[1], i, s[3], s[4], s[5])


@njit(cache=True, inline="always", error_model="numpy")
def current_decay(p, h):
    """The current loop's decay over half a step h: exp(-omega_c h / 2)."""
    return math.exp(-0.5 * h * p[fr.P_OMEGA_C])


@njit(cache=True, inline="always", error_model="numpy")
def current_loop(kind, s, p, u, decay):
    """The current loop over a step under the held set point u, exactly (a first-order
    lag; ``decay`` its :func:`current_decay` over the step, computed once for a run of
    equal steps): the current at the step's start, middle and end, A. The Runge-Kutta
    stages of the mechanics take these (the loop is the plant's fastest mode, 2 pi 1-2
    kHz: exact, it leaves the steps to the mechanics)."""
    target = min(max(u, -p[fr.P_IMAX]), p[fr.P_IMAX])
    start = current(kind, s)
    return start, target + (start - target) * decay, target + (start - target) * decay * decay
