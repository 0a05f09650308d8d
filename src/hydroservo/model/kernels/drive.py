"""The compiled simulation of two sampled drive axes (a plant and a controller each, SI
inside, the contour's length unit outside); arrays in, arrays out, as
:func:`hydroservo.model.kernel.simulate` (the paper's servo) takes and gives them.

:func:`drive_kernel` builds one kernel for every plant and controller: each axis's
kinds are read from its parameter row at run time, so the kernel is compiled once (about
a minute of CPU; numba caches it on disk), not once per pair as a closure over the kinds
was (each pair a minute again: the test suite's budget on a fresh clone). A stamp of the
sources it calls, a constant of the compiled closure, keys the cache, so a changed plant
or controller compiles anew (numba's cache sees only the kernel's own file). Each axis is a
continuous plant (:mod:`hydroservo.model.plants`) under a sampled controller
(:mod:`hydroservo.model.controllers`): at each of its cycles the controller reads the
plant and the command and sets the plant's input, held over the cycle; between the
cycles and the output grid ``t_k = k dt`` the plant is integrated with classical
Runge-Kutta (steps of at most ``cycle/substeps``; the current loop, the fastest mode,
exactly), its friction events located inside
the steps (Illinois on the step length) and the mode switched there. The two axes' steps
are taken side by side while neither meets an event (:func:`_advance_pair`: the
processor overlaps the two chains of stages). The compensations
(backlash, quadrant, cross-coupling: :mod:`hydroservo.model.controllers.compensation`)
are computed at each controller cycle, once any is on, with the paper kernel's helpers
(:mod:`.compensation`). Nothing is allocated in the time loop.

Parameters of an axis: one row of ``layout.NPAR`` floats, the plant's block, the
controller's, then the common slots ``layout.K_*``; its state: one row of
``layout.NSTATE`` floats, the plant's state, then the controller's memory.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from functools import cache

import numpy as np
from numba import njit

from hydroservo.model import drive_layout as layout
from hydroservo.model.controllers import cascade as cascade_controller
from hydroservo.model.controllers import p_ff as p_ff_controller
from hydroservo.model.controllers import pid as pid_controller
from hydroservo.model.drive_layout import (
    K_AT_MOTOR,
    K_BACKLASH,
    K_BACKLASH_RAMP,
    K_CCC,
    K_CCC_I,
    K_COMPENSATION,
    K_CONTROLLER,
    K_CYCLE,
    K_PLANT,
    K_QGAIN,
    K_QHOLD,
    K_QMAX,
    K_QTAU,
    K_RATIO,
    K_UNIT,
    NCSTATE,
    NPS,
)
from hydroservo.model.kernels import (
    ballscrew,
    cascade,
    common,
    compensation,
    controller_step,
    cylinder,
    friction,
    linear_motor,
    p_ff,
    pid,
    plant_step,
)
from hydroservo.model.kernels.common import (
    CHATTER,
    COMPLETED,
    DIVERGED,
    O_T,
    O_VX,
    O_VY,
    O_X,
    O_XC,
    O_Y,
    O_YC,
    RUNNING,
    TIMEOUT,
)
from hydroservo.model.plants import ballscrew as ballscrew_plant
from hydroservo.model.plants import cylinder as cylinder_plant
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants import linear_motor as linear_motor_plant

__all__ = ["STATE_OUTPUT_NAMES", "drive_kernel"]

# Rows of the optional state output: motor current (A), the current limit reached (1.0)
# and the friction mode (0 stuck, +-1 sliding) of each axis.
STATE_OUTPUT_NAMES = ("ix", "iy", "isat_x", "isat_y", "mode_x", "mode_y")

TIME_TOLERANCE = 1e-10  # s: a cycle and a grid point closer than this are one instant
EVENT_TOLERANCE = 1e-13  # s: bracket width at which an event is taken as found
MAX_EVENTS_PER_CYCLE = 64
_interp = common.interp  # the command table's interpolation, as the paper's kernel's


@njit(cache=True, inline="always", error_model="numpy")
def _axpy(s, h, k):
    """s + h*k for the plant's state tuples."""
    return (
        s[0] + h * k[0],
        s[1] + h * k[1],
        s[2] + h * k[2],
        s[3] + h * k[3],
        s[4] + h * k[4],
        s[5] + h * k[5],
    )


@njit(cache=True, inline="always", error_model="numpy")
def _rk4(kind, h, s, mode, p, u, decay):
    """One classical Runge-Kutta step of plant ``kind`` under the held input u, its
    current loop exact (``plant_step.current_loop``, ``decay`` its decay over the step:
    each stage sees the current at its time, the step ends on the exact current)."""
    _, i_half, i_end = plant_step.current_loop(kind, s, p, u, decay)
    k1 = plant_step.rhs(kind, s, mode, p, u)
    k2 = plant_step.rhs(
        kind, plant_step.with_current(kind, _axpy(s, 0.5 * h, k1), i_half), mode, p, u
    )
    k3 = plant_step.rhs(
        kind, plant_step.with_current(kind, _axpy(s, 0.5 * h, k2), i_half), mode, p, u
    )
    k4 = plant_step.rhs(kind, plant_step.with_current(kind, _axpy(s, h, k3), i_end), mode, p, u)
    w = h / 6.0
    out = (
        s[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        s[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        s[4] + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        s[5] + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
    )
    return plant_step.with_current(kind, out, i_end)


@njit(cache=True, error_model="numpy")
def _rk4_step(kind, h, s, mode, p, u, decay):
    """:func:`_rk4`, compiled once for the paths a friction event takes (its location, the
    steps after it): only the steps side by side (:func:`_advance_pair`) copy its code
    in, which keeps the kernel's compilation as short as it was before them."""
    return _rk4(kind, h, s, mode, p, u, decay)


@njit(cache=True, inline="always", error_model="numpy")
def _switch(kind, s, mode, p):
    """State and friction mode after an event at s (a sliding table stops there)."""
    if mode != 0:
        s = (s[0], 0.0, s[2], s[3], s[4], s[5])
    return s, friction.new_mode(plant_step.drive_force(kind, s, p), p)


@njit(cache=True, error_model="numpy")
def _locate(kind, h, s, mode, p, u, g_hi):
    """The step length (<= h) at which the friction event of the step from s happens
    (Illinois, modified regula falsi); ``g_hi`` the event function at h."""
    lo, hi = 0.0, h
    g_lo = min(plant_step.event(kind, s, mode, p), 0.0)
    side = 0
    for _ in range(100):
        if hi - lo < EVENT_TOLERANCE:
            break
        hm = hi - g_hi * (hi - lo) / (g_hi - g_lo)
        if not (lo < hm < hi):
            hm = 0.5 * (lo + hi)
        decay = plant_step.current_decay(p, hm)
        gm = plant_step.event(kind, _rk4_step(kind, hm, s, mode, p, u, decay), mode, p)
        if gm > 0.0:
            hi, g_hi = hm, gm
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = hm, gm
            if side == -1:
                g_hi *= 0.5
            side = -1
    return hi


@njit(cache=True, error_model="numpy")
def _advance(kind, t0, t1, s, mode, p, u, h_max):
    """Integrate one plant from t0 to t1 under the held input u in equal steps of at most
    h_max, locating friction events (the steps after one equal again). Returns (state,
    mode, events); events = -1 if they chattered."""
    events = 0
    t = t0
    while t1 - t > EVENT_TOLERANCE:
        n = max(math.ceil((t1 - t) / h_max - 1e-9), 1)
        h = (t1 - t) / n
        decay = plant_step.current_decay(p, h)
        for j in range(n):
            s_new = _rk4_step(kind, h, s, mode, p, u, decay)
            g = plant_step.event(kind, s_new, mode, p)
            if g > 0.0:
                h_event = _locate(kind, h, s, mode, p, u, g)
                decay_event = plant_step.current_decay(p, h_event)
                s_event = _rk4_step(kind, h_event, s, mode, p, u, decay_event)
                s, mode = _switch(kind, s_event, mode, p)
                events += 1
                if events > MAX_EVENTS_PER_CYCLE:
                    return s, mode, -1
                t += h_event
                break
            s = s_new
            t = t1 if j == n - 1 else t + h
    return s, mode, events


@njit(cache=True, error_model="numpy")
def _advance_pair(kind_x, kind_y, t0, t1, sx, mx, px, ux, sy, my, py, uy, h_max):
    """Both plants from t0 to t1 (each as :func:`_advance`), their steps taken side by side
    while neither meets a friction event: the two chains of Runge-Kutta stages are
    independent, and the processor overlaps them. From a step in which either meets one,
    each goes on alone (:func:`_advance`). Returns (state, mode, events) of x, then of y."""
    n = max(math.ceil((t1 - t0) / h_max - 1e-9), 1)
    h = (t1 - t0) / n
    decay_x = plant_step.current_decay(px, h)
    decay_y = plant_step.current_decay(py, h)
    t = t0
    for j in range(n):
        nx = _rk4(kind_x, h, sx, mx, px, ux, decay_x)
        ny = _rk4(kind_y, h, sy, my, py, uy, decay_y)
        if plant_step.event(kind_x, nx, mx, px) > 0.0 or plant_step.event(kind_y, ny, my, py) > 0.0:
            sx, mx, ev_x = _advance(kind_x, t, t1, sx, mx, px, ux, h_max)
            sy, my, ev_y = _advance(kind_y, t, t1, sy, my, py, uy, h_max)
            return sx, mx, ev_x, sy, my, ev_y
        sx, sy = nx, ny
        t = t1 if j == n - 1 else t + h
    return sx, mx, 0, sy, my, 0


@njit(cache=True, error_model="numpy")
def _compensated(params):
    """True if a compensation of either axis is on (its slots, ``layout.K_BACKLASH`` ..)."""
    on = False
    for a in range(2):
        for j in range(K_COMPENSATION, K_AT_MOTOR):
            on = on or params[a, j] != 0.0
    return on


@njit(cache=True, error_model="numpy")
def _start(params, mem, grid_cmd, dt):
    """The compensations' memory settled for commands that move at their first grid
    step's velocity since long (m/s), cross-coupling's last correction one cycle ago."""
    mem[2, :] = 0.0
    mem[2, compensation.M_LAST] = -min(params[0, K_CYCLE], params[1, K_CYCLE])
    for a in range(2):
        v = (grid_cmd[a, 2] - grid_cmd[a, 0]) / dt * params[a, K_UNIT]
        compensation.start_memory(mem[a], v, params[a, K_BACKLASH])


@njit(cache=True, error_model="numpy")
def _compensation(p, mem, t, command, ct, cv, cur):
    """The backlash and quadrant compensation of one axis at its cycle at t (its command
    there ``command``, m): the offset of its position set point (m) and the speed added
    to its speed set point (m/s).

    The command's velocity over the cycle ahead (the interpolator's, known in advance)
    is tracked for its reversals (:func:`compensation.track`). The backlash offset (the
    paper's, ``compensation.backlash_move``) goes to the position set point, as a CNC
    adds it, where the loop reads the motor (``layout.K_AT_MOTOR``): the motor is moved
    across the gap the table lags it by. Where the loop reads the table (a linear scale)
    an offset would shift the table itself; there, as in the paper's servo, only the
    offset's rate goes to the speed set point, which turns the motor across the gap
    without the position loop seeing it. The quadrant pulse adds to the speed."""
    cycle, unit = p[K_CYCLE], p[K_UNIT]
    v = (_interp(t + cycle, ct, cv, cur) * unit - command) / cycle
    compensation.track(mem, v, cycle, p[K_QGAIN], p[K_QTAU])
    offset = speed = 0.0
    if p[K_BACKLASH] != 0.0:
        move = compensation.backlash_move(mem, p[K_BACKLASH], p[K_BACKLASH_RAMP], cycle)
        if p[K_AT_MOTOR] != 0.0:
            offset = mem[compensation.M_OFFSET]
        else:
            speed = move / cycle
    speed += compensation.pulse(mem, cycle, 1.0, p[K_QGAIN], p[K_QTAU], p[K_QHOLD], p[K_QMAX])
    return offset, speed


@njit(cache=True, error_model="numpy")
def _contour(p, mem, path, base, last, x, y, t, dt):
    """Cross-coupling's offsets of both axes' position set points (m) at t, the tool at
    (x, y) (the contour's unit; ``path`` its samples every ``dt``, from grid step ``base``
    on): ``compensation.contour_correction``, its integral over the time since the last
    correction (once per instant, whichever axis samples)."""
    if p[K_CCC] == 0.0 and p[K_CCC_I] == 0.0:
        return 0.0, 0.0
    h = t - mem[compensation.M_LAST]
    mem[compensation.M_LAST] = t
    dx, dy = compensation.contour_correction(
        mem, path, base, last, x, y, dt, h, p[K_CCC], p[K_CCC_I]
    )
    return dx * p[K_UNIT], dy * p[K_UNIT]


@njit(cache=True, inline="always", error_model="numpy")
def _finite(s):
    ok = True
    for j in range(NPS):
        ok = ok and math.isfinite(s[j])
    return ok


def _sources_stamp() -> int:
    """A number that changes with the source of every module the kernel calls (numba's
    cache sees only the kernel's own file)."""
    digest = hashlib.sha256()
    modules = (
        common,
        layout,
        fr,
        friction,
        ballscrew_plant,
        ballscrew,
        linear_motor_plant,
        linear_motor,
        cylinder_plant,
        cylinder,
        plant_step,
        cascade_controller,
        cascade,
        pid_controller,
        pid,
        p_ff_controller,
        p_ff,
        controller_step,
        compensation,
    )
    for module in modules:
        digest.update(inspect.getsource(module).encode())
    digest.update(inspect.getsource(_advance.py_func).encode())
    return int(digest.hexdigest()[:12], 16)


@cache
def drive_kernel():
    """The compiled kernel of two drive axes, whatever their plants and controllers (their
    kinds are read from each axis's parameter row, ``layout.K_PLANT``/``K_CONTROLLER``).

    Returns
    -------
    simulate : numba dispatcher
        With the signature and the meaning of :func:`hydroservo.model.kernel.simulate`:
        ``params`` (2, NPAR), ``y0`` (2, NSTATE), ``substeps`` Runge-Kutta steps per
        controller cycle at most; ``memory`` and ``path`` the compensations' (as the
        paper's kernel takes them: :func:`_compensation`, :func:`_contour`), ``states``
        gets the rows of ``STATE_OUTPUT_NAMES``.
    """
    return _make(_sources_stamp())


def _make(stamp):
    """The compiled kernel, its cache keyed by ``stamp`` (see :func:`drive_kernel`).

    This function is long because it holds the kernel's hot loop (``simulate``), kept
    whole, as a closure over the stamp."""

    @njit(cache=True, error_model="numpy", nogil=True)  # a fit runs it in threads
    def simulate(
        params,
        y0,
        mode0,
        ct,
        cxy,
        grid_cmd,
        breaks,
        dt,
        substeps,
        t_max,
        finish,
        max_deviation,
        out,
        k0=0,
        k_stop=-1,
        states=None,
        memory=None,
        path=None,
    ):
        """The drive axes' time loop (see :func:`drive_kernel`).

        This function is long because it is the compiled kernel's hot loop, kept whole:
        the plants' states live in local tuples from one cycle to the next."""
        if stamp == 0:  # the sources' stamp keys the cache; never 0
            return 0, DIVERGED, 0
        px, py = params[0], params[1]
        plant_x, controller_x = int(px[K_PLANT]), int(px[K_CONTROLLER])
        plant_y, controller_y = int(py[K_PLANT]), int(py[K_CONTROLLER])
        mem = y0[:, NPS:].copy()  # the controllers' memory, written back at a chunk end
        sx = (y0[0, 0], y0[0, 1], y0[0, 2], y0[0, 3], y0[0, 4], y0[0, 5])
        sy = (y0[1, 0], y0[1, 1], y0[1, 2], y0[1, 3], y0[1, 4], y0[1, 5])
        mx, my = mode0[0], mode0[1]
        # the set points held since the last cycle (the same slot for every controller)
        ux, uy = mem[0, cascade_controller.X_IA], mem[1, cascade_controller.X_IA]
        unit_x, unit_y = px[K_UNIT], py[K_UNIT]
        cycle_x, cycle_y = px[K_CYCLE], py[K_CYCLE]
        ratio_x, ratio_y = int(px[K_RATIO]), int(py[K_RATIO])
        h_max = min(cycle_x, cycle_y) / substeps
        cur_x = np.zeros(1, dtype=np.int64)
        cur_y = np.zeros(1, dtype=np.int64)
        cvx, cvy = cxy[0], cxy[1]
        comp = _compensated(params)
        if memory is None:  # the compensations' memory: x, y, cross-coupling
            cm = np.zeros((3, compensation.NMEMORY))
        else:
            cm = memory
        if path is None:
            cg = grid_cmd
        else:
            cg = path
        history = (cg.shape[1] - grid_cmd.shape[1]) // 2  # cg's steps before the chunk
        if comp and (memory is None or k0 == 0):
            _start(params, cm, grid_cmd, dt)
        off_x = off_y = speed_x = speed_y = ccc_x = ccc_y = 0.0
        # the next cycle of each axis (from t = 0; the one at the start is still due)
        t = k0 * dt
        jx = max(math.ceil(t / cycle_x - 1e-9), 0)
        jy = max(math.ceil(t / cycle_y - 1e-9), 0)
        tx, ty = jx * cycle_x, jy * cycle_y
        n_max = out.shape[1]
        status = RUNNING
        events = 0
        k = k0
        while True:
            t = k * dt
            i = k - k0
            out[O_T, i] = t
            xc = grid_cmd[0, 2 * i]
            yc = grid_cmd[1, 2 * i]
            out[O_XC, i] = xc
            out[O_YC, i] = yc
            x_out = sx[fr.S_X] / unit_x
            y_out = sy[fr.S_X] / unit_y
            out[O_X, i] = x_out
            out[O_Y, i] = y_out
            out[O_VX, i] = sx[fr.S_V] / unit_x
            out[O_VY, i] = sy[fr.S_V] / unit_y
            if states is not None:
                states[0, i] = plant_step.current(plant_x, sx)
                states[1, i] = plant_step.current(plant_y, sy)
                states[2, i] = 1.0 if abs(ux) >= px[fr.P_IMAX] else 0.0
                states[3, i] = 1.0 if abs(uy) >= py[fr.P_IMAX] else 0.0
                states[4, i] = mx
                states[5, i] = my
            k += 1
            if status != RUNNING:
                break
            if not (_finite(sx) and _finite(sy)) or math.hypot(xc - x_out, yc - y_out) > (
                max_deviation
            ):
                status = DIVERGED
                break
            if (
                t >= finish[4]
                and (x_out - finish[0]) * finish[2] + (y_out - finish[1]) * finish[3] >= 0.0
            ):
                status = COMPLETED
                break
            if k - 1 == k_stop:
                break
            if t >= t_max or k - k0 >= n_max:
                status = TIMEOUT
                break
            t_next = k * dt
            tau = t
            while t_next - tau > TIME_TOLERANCE:
                due_x, due_y = tx - tau <= TIME_TOLERANCE, ty - tau <= TIME_TOLERANCE
                if comp and (due_x or due_y):
                    ccc_x, ccc_y = _contour(
                        px,
                        cm[2],
                        cg,
                        k0 - history,
                        i + history,
                        sx[fr.S_X] / unit_x,
                        sy[fr.S_X] / unit_y,
                        tau,
                        dt,
                    )
                if due_x:
                    command = _interp(tx, ct, cvx, cur_x) * unit_x
                    if comp:
                        off_x, speed_x = _compensation(px, cm[0], tx, command, ct, cvx, cur_x)
                        off_x += ccc_x
                    ux = controller_step.sample(
                        controller_x,
                        plant_x,
                        sx,
                        mem[0],
                        px,
                        command,
                        jx % ratio_x == 0,
                        off_x,
                        speed_x,
                    )
                    jx += 1
                    tx = jx * cycle_x
                if due_y:
                    command = _interp(ty, ct, cvy, cur_y) * unit_y
                    if comp:
                        off_y, speed_y = _compensation(py, cm[1], ty, command, ct, cvy, cur_y)
                        off_y += ccc_y
                    uy = controller_step.sample(
                        controller_y,
                        plant_y,
                        sy,
                        mem[1],
                        py,
                        command,
                        jy % ratio_y == 0,
                        off_y,
                        speed_y,
                    )
                    jy += 1
                    ty = jy * cycle_y
                t_end = min(tx, ty, t_next)
                if t_next - t_end <= TIME_TOLERANCE:
                    t_end = t_next
                sx, mx, ev_x, sy, my, ev_y = _advance_pair(
                    plant_x, plant_y, tau, t_end, sx, mx, px, ux, sy, my, py, uy, h_max
                )
                if ev_x < 0 or ev_y < 0:
                    status = CHATTER
                else:
                    events += ev_x + ev_y
                tau = t_end
        if k_stop >= 0:  # a chunk: the next one starts from here
            for j in range(NPS):
                y0[0, j] = sx[j]
                y0[1, j] = sy[j]
            for j in range(NCSTATE):
                y0[0, NPS + j] = mem[0, j]
                y0[1, NPS + j] = mem[1, j]
            mode0[0], mode0[1] = mx, my
        return k - k0, status, events

    return simulate
