"""The controllers' compensations, compiled, shared by the paper's kernel
(:mod:`hydroservo.model.kernel`) and the drive kernel (:mod:`.drive`): the tracking of
an axis's command and its reversals, the backlash offset's ramp, the quadrant pulse
(docs/model.md section 12) and cross-coupling's contour error on the command's polyline.

Each kernel holds the values in its own units and slots and calls these with them; the
memory is the same in both, a row per axis and one for cross-coupling (``memory`` of
:func:`hydroservo.model.kernel.simulate`, carried from chunk to chunk).

Numba's cache keys each compiled function on its own file: the paper's kernel, which
inlines these, is compiled anew after a change here only once ``kernel.py`` changes too
(the drive kernel's stamp names this module, so it is).
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "NMEMORY",
    "MOVING",
    "PULSE_END",
    "start_memory",
    "pulse_area",
    "track",
    "backlash_move",
    "pulse",
    "segment_point",
    "nearest_segment",
    "contour_correction",
]

# Per-axis memory (a row of ``memory``): the command's velocity over the last step, its
# direction (+1, -1; 0 before it first moves), the backlash offset applied so far, the
# filtered command acceleration, the quadrant pulse's sign (0 while none acts) and its age
# at the step's middle (s). The kernel's units (in or m, per s).
M_V, M_DIR, M_OFFSET, M_ACC, M_PULSE, M_AGE = range(6)
NMEMORY = 6
# Row 2: cross-coupling's segment cursor, the integral of the contour error across the
# path (length s), the path's unit normal and the time of its last correction (s).
M_CURSOR, M_INTEGRAL, M_NX, M_NY, M_LAST = range(5)
MOVING = 1e-9  # a command slower than this (per s) is at rest: its direction is kept
PULSE_END = 40.0  # the quadrant pulse ends this many time constants after its reversal


@njit(cache=True, error_model="numpy")
def start_memory(mem, v, backlash):
    """Memory of an axis whose command moves at v since long: settled (its backlash
    offset ``backlash``/2 in the direction of motion)."""
    mem[M_V] = v
    mem[M_DIR] = 0.0 if abs(v) <= MOVING else (1.0 if v > 0.0 else -1.0)
    mem[M_OFFSET] = 0.5 * backlash * mem[M_DIR]
    mem[M_ACC] = 0.0
    mem[M_PULSE] = 0.0
    mem[M_AGE] = 0.0


@njit(cache=True, error_model="numpy")
def pulse_area(age, tau, hold):
    """The quadrant pulse's shape integrated from its reversal to ``age`` s after it, s
    (docs/model.md section 12): the shape is 1 for ``hold`` s, then exp(-(age - hold)/tau);
    0 before the reversal."""
    if age <= 0.0:
        return 0.0
    if age <= hold:
        return age
    return hold + tau * -math.expm1(-(age - hold) / tau)


@njit(cache=True, inline="always", error_model="numpy")
def track(mem, v, dt, gain, tau):
    """Take the command's velocity v over a step of dt: its acceleration (returned), the
    acceleration filtered over ``tau``, and a reversal of its direction, which starts a
    quadrant pulse (with ``gain`` and ``tau`` > 0) at the zero crossing, linear between
    the middles of the last step and this one."""
    v_last = mem[M_V]
    acc = (v - v_last) / dt
    mem[M_V] = v
    if tau > 0.0:
        mem[M_ACC] += (1.0 - math.exp(-dt / tau)) * (acc - mem[M_ACC])
    if abs(v) > MOVING:
        direction = 1.0 if v > 0.0 else -1.0
        if direction != mem[M_DIR]:
            if mem[M_DIR] != 0.0 and tau > 0.0 and gain > 0.0:
                crossed = v_last / (v_last - v) if v_last * v < 0.0 else 1.0
                mem[M_PULSE] = direction
                mem[M_AGE] = (1.0 - crossed) * dt  # at this step's middle
            mem[M_DIR] = direction
    return acc


@njit(cache=True, inline="always", error_model="numpy")
def backlash_move(mem, size, ramp, dt):
    """The backlash offset's move over a step of dt (it heads for ``size``/2 in the
    command's direction, at ``size`` per ``ramp`` s, within one step at least)."""
    step = size * dt / max(ramp, dt)
    move = min(max(0.5 * size * mem[M_DIR] - mem[M_OFFSET], -step), step)
    mem[M_OFFSET] += move
    return move


@njit(cache=True, inline="always", error_model="numpy")
def pulse(mem, dt, scale, gain, tau, hold, height_max):
    """``scale`` times the quadrant pulse's mean over a step of dt (a velocity, the
    kernel's length unit per s; 0 while none acts), and the pulse aged by the step: of
    height ``gain`` |a_f| (at most ``height_max``; 0: no limit), held ``hold`` s, then
    decaying with ``tau``."""
    if mem[M_PULSE] == 0.0:
        return 0.0
    age = mem[M_AGE]
    mean = (pulse_area(age + 0.5 * dt, tau, hold) - pulse_area(age - 0.5 * dt, tau, hold)) / dt
    height = gain * abs(mem[M_ACC])
    if height_max > 0.0:
        height = min(height, height_max)
    value = scale * mem[M_PULSE] * height * mean
    mem[M_AGE] += dt
    if mem[M_AGE] > hold + PULSE_END * tau:
        mem[M_PULSE] = 0.0
    return value


@njit(cache=True, error_model="numpy")
def segment_point(path, r, px, py):
    """The point of the command's polyline segment r (samples r, r+1) nearest (px, py)."""
    ax, ay = path[0, 2 * r], path[1, 2 * r]
    tx, ty = path[0, 2 * r + 2] - ax, path[1, 2 * r + 2] - ay
    length2 = tx * tx + ty * ty
    w = 0.0 if length2 == 0.0 else min(max(((px - ax) * tx + (py - ay) * ty) / length2, 0.0), 1.0)
    return ax + w * tx, ay + w * ty


@njit(cache=True, error_model="numpy")
def nearest_segment(path, r, i, px, py):
    """The segment (from r on, before sample i) of the sampled command nearest the tool at
    (px, py): r moves on while the next segment is no farther (docs/model.md section 12)."""
    qx, qy = segment_point(path, r, px, py)
    best = math.hypot(qx - px, qy - py)
    while r + 1 < i:
        qx, qy = segment_point(path, r + 1, px, py)
        d = math.hypot(qx - px, qy - py)
        if d > best:
            break
        best = d
        r += 1
    return r


@njit(cache=True, error_model="numpy")
def contour_correction(m, path, base, last, px, py, dt, h, gain, integral_gain):
    """Cross-coupling's command offsets (dx, dy) for the tool at (px, py), and its memory
    ``m`` (row 2) updated: the contour error e from the tool to the nearest point of the
    path's polyline (``path``'s samples, every dt, from step ``base`` on; segments before
    sample ``last``), its component across the path integrated over h s;
    ``gain*e + integral_gain*I*n`` (docs/model.md section 12)."""
    r = nearest_segment(path, max(int(m[M_CURSOR]) - base, 0), last, px, py)
    m[M_CURSOR] = r + base
    qx, qy = segment_point(path, r, px, py)
    tx = path[0, 2 * r + 2] - path[0, 2 * r]
    ty = path[1, 2 * r + 2] - path[1, 2 * r]
    length = math.hypot(tx, ty)
    if length > MOVING * dt:
        m[M_NX], m[M_NY] = -ty / length, tx / length
    ex, ey = qx - px, qy - py  # the contour error: tool to the nearest point of the path
    m[M_INTEGRAL] += (m[M_NX] * ex + m[M_NY] * ey) * h
    across = integral_gain * m[M_INTEGRAL]
    return gain * ex + across * m[M_NX], gain * ey + across * m[M_NY]
