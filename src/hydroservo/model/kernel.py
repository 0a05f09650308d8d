"""Numba-compiled simulation of the two servo axes (docs/model.md section 1); arrays in, arrays out.

Each axis has 8 states ``[ef, z, iv, P, wM, thM, wL, thL]`` and a friction mode: 0 while
the load is stuck, +1 or -1 while it slides in that direction. The axes are integrated
with fixed-step classical Runge-Kutta on a common time grid. Coulomb friction makes the
right-hand side jump, so a fixed step that only switches mode at step ends converges at
first order; instead every stick/slip event is located inside its step (Illinois root
finding on the sub-step length) and integration restarts from it in the new mode. The
command's corners are step boundaries too (``breaks``), so RK4 never steps over a kink of
the input. Nothing is allocated per step.

The controller's compensations (docs/model.md section 12: feedforward FF1/FF2, backlash
and quadrant compensation as a velocity command added to the velocity error ve, where the
tachometer signal enters; cross-coupled contour control as a command offset) are computed
once per grid step (a digital servo at 1/dt) from the command and the positions at the
step's start, and held over the step, so the axes stay decoupled inside a step; all off
(zero) by default, when the run takes exactly the paper's path.

The kernel's parameters are one row of ``NPAR`` floats per axis, in the order of the
table ``PARAMETER_NAMES``; every index constant (``K1``, ``TF``, ...) is looked up in that
table by name, and :func:`parameter_rows` fills the rows from a design and a machine by
name, so neither depends on the order of the fields of ``Design`` or ``AxisMachine``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroservo.model.design import COMPENSATION_KEYS
from hydroservo.model.kernels import compensation
from hydroservo.model.kernels.common import (
    CHATTER,
    COMPLETED,
    DIVERGED,
    NOUT,
    O_T,
    O_VX,
    O_VY,
    O_X,
    O_XC,
    O_Y,
    O_YC,
    OUTPUT_NAMES,
    RUNNING,
    STATUS,
    TIMEOUT,
)
from hydroservo.model.kernels.common import interp as _interp
from hydroservo.model.kernels.compensation import NMEMORY

__all__ = [
    "PARAMETER_NAMES",
    "DESIGN_PARAMETERS",
    "COMPENSATION_PARAMETERS",
    "MACHINE_PARAMETERS",
    "OUTPUT_NAMES",
    "NOUT",
    "STATE_OUTPUT_NAMES",
    "parameter_rows",
    "simulate",
    "grid_command",
    "steady_state",
    "stable_substeps",
    "STATUS",
]

# THE table of kernel parameters: the five design values, then the machine values of one
# axis (docs/model.md section 1; names as in Design and AxisMachine). ``multiplier`` is
# 1.0 for the pressure-dependent valve multiplier, 0.0 for the fixed one.
DESIGN_PARAMETERS = ("K1", "T1", "T2", "K3", "Lm")
MACHINE_PARAMETERS = (
    "SQ",
    "SH",
    "K4",
    "K5",
    "KG",
    "KH",
    "KQ",
    "KS",
    "B",
    "V",
    "JM",
    "JL",
    "dm",
    "alpha",
    "alphaB",
    "thetaD",
    "TF",
    "Trf",
    "TV",
    "multiplier",
)
# The controller's compensations (docs/model.md section 12; design keys, all 0 = off):
# FF1, FF2 velocity and acceleration feedforward (fractions of the axis's ideal values),
# backlash_in the backlash compensation (in), backlash_ramp_s its ramp time, quadrant_gain_s,
# quadrant_tau_s, quadrant_hold_s and quadrant_max_in_per_s the quadrant pulse (s, s, s,
# in/s), ccc_gain and ccc_integral_per_s the cross-coupling's proportional (dimensionless)
# and integral (1/s) gains.
COMPENSATION_PARAMETERS = COMPENSATION_KEYS  # the design keys, in their order
PARAMETER_NAMES = DESIGN_PARAMETERS + MACHINE_PARAMETERS + COMPENSATION_PARAMETERS
NPAR = len(PARAMETER_NAMES)
_PAR = {name: i for i, name in enumerate(PARAMETER_NAMES)}
K1, T1, T2, K3, LM = _PAR["K1"], _PAR["T1"], _PAR["T2"], _PAR["K3"], _PAR["Lm"]
SQ, SH, K4, K5, KG = _PAR["SQ"], _PAR["SH"], _PAR["K4"], _PAR["K5"], _PAR["KG"]
KH, KQ, KS, BULK, VOL = _PAR["KH"], _PAR["KQ"], _PAR["KS"], _PAR["B"], _PAR["V"]
JM, JL, DM, ALPHA, ALPHAB = _PAR["JM"], _PAR["JL"], _PAR["dm"], _PAR["alpha"], _PAR["alphaB"]
THETAD, TF, TRF, TV, MULT = _PAR["thetaD"], _PAR["TF"], _PAR["Trf"], _PAR["TV"], _PAR["multiplier"]
FF1, FF2, BACKLASH, BACKLASH_RAMP = (
    _PAR["FF1"],
    _PAR["FF2"],
    _PAR["backlash_in"],
    _PAR["backlash_ramp_s"],
)
QGAIN, QTAU, QHOLD = _PAR["quadrant_gain_s"], _PAR["quadrant_tau_s"], _PAR["quadrant_hold_s"]
QMAX = _PAR["quadrant_max_in_per_s"]
CCC, CCC_I = _PAR["ccc_gain"], _PAR["ccc_integral_per_s"]
DESIGN_INDEX = np.array([_PAR[name] for name in DESIGN_PARAMETERS], dtype=np.int64)
COMPENSATION_INDEX = np.array([_PAR[name] for name in COMPENSATION_PARAMETERS], dtype=np.int64)

# Rows of the kernel's output array ``out`` (``kernels.common.OUTPUT_NAMES``, shape
# (NOUT, n_max)): time (s), tool position (in), tool velocity (in/s) and command (in).

# Rows of the optional state output ``states`` of :func:`simulate` (shape
# (len(STATE_OUTPUT_NAMES), n_max)), asked for by a trace that keeps the states: load
# pressure P (psi) and valve current iv (ma) of each axis, the flow-limit flag (1.0 while
# |K4*iv| >= SQ, the valve's flow saturated; else 0.0) and the friction mode (0 stuck,
# +1 or -1 sliding in that direction).
STATE_OUTPUT_NAMES = ("px", "py", "ix", "iy", "qsat_x", "qsat_y", "mode_x", "mode_y")
NSTATE_OUT = len(STATE_OUTPUT_NAMES)


def _machine_value(axis, name: str) -> float:
    value = getattr(axis, name)
    if name == "multiplier":
        return 1.0 if value == "pressure" else 0.0
    return float(value)


def machine_rows(machine) -> np.ndarray:
    """Kernel parameter rows (2, NPAR) of a machine's x and y axes with the design slots 0.

    Parameters
    ----------
    machine : Machine
        Any object with ``.axes`` (two objects with the ``MACHINE_PARAMETERS`` attributes).

    Returns
    -------
    ndarray, shape (2, NPAR)
        Fill in a design with :func:`parameter_rows` (``base=`` this array).
    """
    rows = np.zeros((2, NPAR))
    for a, axis in enumerate(machine.axes):
        for name in MACHINE_PARAMETERS:
            rows[a, _PAR[name]] = _machine_value(axis, name)
    return rows


def parameter_rows(design, machine=None, base: np.ndarray | None = None) -> np.ndarray:
    """The kernel's parameter table (2, NPAR) of a design on a machine, by name.

    Parameters
    ----------
    design : Design
        Any object with the ``DESIGN_PARAMETERS`` attributes.
    machine : Machine, optional
        The machine (``machine_rows`` of it); or give ``base``, its rows prepared once.
    base : ndarray, shape (2, NPAR), optional

    Returns
    -------
    ndarray, shape (2, NPAR)
        Row 0 for the x axis, row 1 for y, in ``PARAMETER_NAMES`` order.
    """
    rows = (machine_rows(machine) if base is None else base).copy()
    rows[:, DESIGN_INDEX] = [float(getattr(design, name)) for name in DESIGN_PARAMETERS]
    rows[:, COMPENSATION_INDEX] = [
        float(getattr(design, name, 0.0)) for name in COMPENSATION_PARAMETERS
    ]
    return rows


EF, Z, IV, P, WM, THM, WL, THL = range(8)
NSTATE = 8

# The run's statuses: ``kernels.common.STATUS``, RUNNING .. CHATTER.

MAX_EVENTS_PER_STEP = 64
EVENT_TIME_TOLERANCE = 1e-12  # s, bracket width at which an event time is taken as found


@njit(cache=True, error_model="numpy")
def _load_torque(s, p):
    """TD + TB: shaft spring through the backlash dead zone plus gearbox viscous torque."""
    d = s[THM] - s[THL]
    a = p[THETAD]
    if d > a:
        td = p[KS] * (d - a)
    elif d < -a:
        td = p[KS] * (d + a)
    else:
        td = 0.0
    return td + p[ALPHAB] * (s[WM] - s[WL])


# Derived coefficients of one axis, computed once per run so the hot path only multiplies.
# Kv, Ka: the axis's ideal velocity and acceleration feedforward, ma per in/s and per in/s^2
# (docs/model.md section 12), the scales of FF1 and FF2.
COEFFICIENT_NAMES = ("1/Trf", "1/T1", "T2/T1", "1/TV", "B/V", "1/JM", "1/JL", "1/SH", "Kv", "Ka")
(C_INV_TRF, C_INV_T1, C_T2_T1, C_INV_TV, C_B_V, C_INV_JM, C_INV_JL, C_INV_SH, C_KV, C_KA) = range(
    NPAR, NPAR + len(COEFFICIENT_NAMES)
)
NCOEF = NPAR + len(COEFFICIENT_NAMES)


@njit(cache=True, error_model="numpy")
def coefficients(p):
    """Parameters of one axis followed by the derived coefficients (C_* indices)."""
    c = np.empty(NCOEF)
    for i in range(NPAR):  # a loop, not c[:NPAR] = p: slice assignment compiles ~2 s more
        c[i] = p[i]
    c[C_INV_TRF] = 1.0 / p[TRF]
    c[C_INV_T1] = 1.0 / p[T1]
    c[C_T2_T1] = p[T2] / p[T1]
    c[C_INV_TV] = 1.0 / p[TV]
    c[C_B_V] = p[BULK] / p[VOL]
    c[C_INV_JM] = 1.0 / p[JM]
    c[C_INV_JL] = 1.0 / p[JL]
    c[C_INV_SH] = 1.0 / p[SH]
    c[C_KV], c[C_KA] = feedforward_scales(p)
    return c


@njit(cache=True, error_model="numpy")
def feedforward_scales(p):
    """The ideal feedforward of one axis (docs/model.md section 12): (Kv, Ka).

    The velocity command (ma, added to the velocity error ve ahead of the lag-lead network,
    where the tachometer signal enters) that makes the rigid linear axis (no friction,
    backlash or limits) follow the command xc(t) with ef = 0, to first order in s:
    ve_ff = Kv*dxc/dt + Ka*d2xc/dt2, Kv in ma per in/s, Ka in ma per in/s^2.
    """
    flow = p[K4] * (p[KQ] if p[MULT] == 0.0 else p[KH])
    static = p[DM] + p[LM] * p[ALPHA] / p[DM]  # motor flow + leakage of the viscous pressure
    dynamic = p[LM] * (p[JM] + p[JL]) / p[DM] + p[VOL] * p[ALPHA] / (p[BULK] * p[DM])
    kv = (p[K5] + static / (flow * p[K3])) / p[KG]
    ka = (static * (p[T1] - p[T2] + p[TV]) + dynamic) / (flow * p[K3] * p[KG])
    return kv, ka


# The state of an axis travels as an 8-tuple (kept in registers, no aliasing), the
# parameters as the ``coefficients`` array.


# Inlined (numba IR) into every RK4 stage: the compensation-free call's u = 0.0 then
# folds away, and the two axes' stages schedule together (measured: the kernel 25 % faster
# than called, results bit-identical; its first compilation takes ~3 s longer).
@njit(cache=True, inline="always", error_model="numpy")
def _rhs(xc, s, mode, p, u):
    """State derivatives of one axis with command xc in friction mode ``mode``; ``u`` (ma)
    is the compensations' velocity command (ma, added to ve; 0 without them)."""
    ef, z, iv, pr, wm, _thm, wl, thl = s
    d_ef = ((xc - p[KG] * thl) - ef) * p[C_INV_TRF]
    ve = p[K1] * ef - (p[K5] * wm - u)  # u = 0.0: exactly the paper's ve (x - 0.0 is x)
    d_z = (ve - z) * p[C_INV_T1]
    ull = z + p[C_T2_T1] * (ve - z)
    d_iv = (p[K3] * ull - iv) * p[C_INV_TV]
    qv = min(max(p[K4] * iv, -p[SQ]), p[SQ])
    if p[MULT] == 0.0:
        q = p[KQ] * qv
    else:
        sgn = 1.0 if qv >= 0.0 else -1.0
        q = p[KH] * qv * math.sqrt(max(0.0, 1.0 - sgn * pr * p[C_INV_SH]))
    d_p = (q - p[DM] * wm - p[LM] * pr) * p[C_B_V]
    if (pr >= p[SH] and d_p > 0.0) or (pr <= -p[SH] and d_p < 0.0):
        d_p = 0.0
    load = _load_torque(s, p)
    d_wm = (p[DM] * pr - p[ALPHA] * wm - load) * p[C_INV_JM]
    if mode == 0:
        return (d_ef, d_z, d_iv, d_p, d_wm, wm, 0.0, 0.0)
    return (d_ef, d_z, d_iv, d_p, d_wm, wm, (load - p[TF] * mode) * p[C_INV_JL], wl)


@njit(cache=True, error_model="numpy")
def _axpy(s, h, k):
    """s + h*k for 8-tuples."""
    return (
        s[0] + h * k[0],
        s[1] + h * k[1],
        s[2] + h * k[2],
        s[3] + h * k[3],
        s[4] + h * k[4],
        s[5] + h * k[5],
        s[6] + h * k[6],
        s[7] + h * k[7],
    )


@njit(cache=True, error_model="numpy")
def _rk4_table(t, h, s, mode, p, ct, cv, cur, u, d):
    """One Runge-Kutta step of length h with the command interpolated from the table (plus
    the cross-coupling offset d, in), velocity command u (ma, into ve)."""
    return _rk4(
        h,
        s,
        mode,
        p,
        _interp(t, ct, cv, cur) + d,
        _interp(t + 0.5 * h, ct, cv, cur) + d,
        _interp(t + h, ct, cv, cur) + d,
        u,
    )


@njit(cache=True, error_model="numpy")
def _rk4(h, s, mode, p, xc0, xc1, xc2, u):
    """One classical Runge-Kutta step of length h from s, given the command at the start,
    middle and end of the step and the velocity command u (ma, into ve) held over it; the pressure
    stays within its bounds."""
    k1 = _rhs(xc0, s, mode, p, u)
    k2 = _rhs(xc1, _axpy(s, 0.5 * h, k1), mode, p, u)
    k3 = _rhs(xc1, _axpy(s, 0.5 * h, k2), mode, p, u)
    k4 = _rhs(xc2, _axpy(s, h, k3), mode, p, u)
    w = h / 6.0
    out = (
        s[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        min(max(s[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]), -p[SH]), p[SH]),
        s[4] + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        s[5] + w * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        s[6] + w * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        s[7] + w * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
    )
    return out


@njit(cache=True, error_model="numpy")
def _event(s, mode, p):
    """> 0 once the friction mode must change: breakaway when stuck, wL through 0 when sliding."""
    if mode == 0:
        return abs(_load_torque(s, p)) - p[TF]
    return -s[WL] * mode


@njit(cache=True, error_model="numpy")
def _new_mode(s, mode, p):
    """State and friction mode after an event at s (wL = 0 where a sliding load stops)."""
    if mode != 0:
        s = (s[0], s[1], s[2], s[3], s[4], s[5], 0.0, s[7])
    load = _load_torque(s, p)
    if abs(load) <= p[TF]:
        return s, 0
    return s, (1 if load > 0.0 else -1)


@njit(cache=True, error_model="numpy")
def _advance(t0, t1, s, mode, p, ct, cv, cur, breaks, grid_cmd, k, h_max, u, d):
    """Integrate one axis from t0 to t1 (grid step k), locating friction events.

    ``grid_cmd[2k], grid_cmd[2k+1], grid_cmd[2k+2]`` hold the command at t0, the middle
    and t1, used when the whole step is taken at once. No RK4 step is longer than
    ``h_max`` (set by the fastest eigenvalue). ``u`` (ma) and ``d`` (in): the
    compensations' velocity command and command offset, held over the step. Returns
    (state, mode, events); events = -1 if they chattered.
    """
    events = 0
    t = t0
    nb = breaks.shape[0]
    while t1 - t > 1e-15:
        t_end = t1
        b = cur[1]
        while b < nb and breaks[b] <= t + 1e-12:
            b += 1
        cur[1] = b
        if b < nb and breaks[b] < t1 - 1e-12:
            t_end = breaks[b]
        if t_end - t > h_max:
            t_end = t + h_max
        h = t_end - t
        if t == t0 and t_end == t1:
            s_new = _rk4(
                h,
                s,
                mode,
                p,
                grid_cmd[2 * k] + d,
                grid_cmd[2 * k + 1] + d,
                grid_cmd[2 * k + 2] + d,
                u,
            )
        else:
            s_new = _rk4_table(t, h, s, mode, p, ct, cv, cur, u, d)
        g_hi = _event(s_new, mode, p)
        if g_hi > 0.0:
            # Illinois (modified regula falsi) on the sub-step length.
            lo, hi = 0.0, h
            g_lo = min(_event(s, mode, p), 0.0)
            side = 0
            for _ in range(100):
                if hi - lo < EVENT_TIME_TOLERANCE:
                    break
                hm = hi - g_hi * (hi - lo) / (g_hi - g_lo)
                if not (lo < hm < hi):
                    hm = 0.5 * (lo + hi)
                gm = _event(_rk4_table(t, hm, s, mode, p, ct, cv, cur, u, d), mode, p)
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
            h = hi
            s, mode = _new_mode(_rk4_table(t, h, s, mode, p, ct, cv, cur, u, d), mode, p)
            events += 1
            if events > MAX_EVENTS_PER_STEP:
                return s, mode, -1
            t = t + h
        else:
            s = s_new
            t = t_end
    return s, mode, events


@njit(cache=True, error_model="numpy")
def _compensation_current(p, mem, v, dt):
    """Velocity command (ma, added to ve) of feedforward, backlash and quadrant compensation of one
    axis over a grid step whose command moves at v (in/s); updates the axis's memory.

    docs/model.md section 12: FF1*Kv*v + FF2*Ka*a (a the command's acceleration, the change
    of v over the step); on each reversal of the command's direction the backlash offset
    moves by backlash_in (over backlash_ramp_s, at least one step) through Kv, and a pulse
    ``quadrant_gain_s*|a_f|`` (in/s; a_f the acceleration filtered over quadrant_tau_s),
    held for quadrant_hold_s after the reversal t_r (where the command's velocity crosses
    zero, linear between the middles of two steps) and then decaying with quadrant_tau_s,
    acts through Kv: its shape's mean over each step (``compensation.pulse``).
    """
    acc = compensation.track(mem, v, dt, p[QGAIN], p[QTAU])
    u = p[FF1] * p[C_KV] * v + p[FF2] * p[C_KA] * acc
    size = p[BACKLASH]
    if size != 0.0:
        u += p[C_KV] * compensation.backlash_move(mem, size, p[BACKLASH_RAMP], dt) / dt
    if mem[compensation.M_PULSE] != 0.0:
        u += compensation.pulse(mem, dt, p[C_KV], p[QGAIN], p[QTAU], p[QHOLD], p[QMAX])
    return u


@njit(cache=True, error_model="numpy")
def _controller(cx, cy, mem, grid_cmd, path, base, history, i, j, px, py, dt):
    """The compensations over grid step i (command samples at ``grid_cmd[:, j..j+2]``),
    from the tool's position (px, py) at its start (docs/model.md section 12).

    Cross-coupling looks for the nearest point in ``path``, the command's samples from
    step ``base`` on (``grid_cmd``'s, with the ``history`` steps before the chunk the tool
    may still be at); its cursor in the memory counts steps from the run's start.

    Returns
    -------
    ux, uy : float
        Velocity commands added to each axis's ve, ma.
    dxc, dyc : float
        Cross-coupling's offsets of the commands, in.
    """
    vx = (grid_cmd[0, j + 2] - grid_cmd[0, j]) / dt
    vy = (grid_cmd[1, j + 2] - grid_cmd[1, j]) / dt
    ux = _compensation_current(cx, mem[0], vx, dt)
    uy = _compensation_current(cy, mem[1], vy, dt)
    ccc, ccc_i = cx[CCC], cx[CCC_I]
    if ccc == 0.0 and ccc_i == 0.0:
        return ux, uy, 0.0, 0.0
    dxc, dyc = compensation.contour_correction(
        mem[2], path, base, i + history, px, py, dt, dt, ccc, ccc_i
    )
    return ux, uy, dxc, dyc


@njit(cache=True, error_model="numpy")
def compensated(params):
    """True if any compensation of the parameter rows (2, NPAR) is on."""
    for a in range(params.shape[0]):
        for i in COMPENSATION_INDEX:
            if params[a, i] != 0.0:
                return True
    return False


@njit(cache=True, error_model="numpy")
def _finite(s):
    ok = True
    for j in range(NSTATE):
        ok = ok and math.isfinite(s[j])
    return ok


# nogil: a fit runs simulations in threads at once (studies/identify/fit.py)
@njit(cache=True, error_model="numpy", nogil=True)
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
    """Simulate both axes on the common grid t_k = k*dt until the tool passes the finish.

    A long run is simulated in chunks: from grid step ``k0`` (state ``y0``, modes
    ``mode0``) up to the sample of step ``k_stop`` (-1: no chunk end), written to
    ``out[:, k - k0]``; ``grid_cmd`` then starts at step ``k0`` too. With ``k_stop >= 0``
    the state and modes at the last sample are written back into ``y0`` and ``mode0``, so
    the next chunk starts from step ``k_stop`` (its sample is written again there) where
    this one ended.

    This function is long because it is the compiled (numba) kernel's time loop, kept
    whole: its state lives in local scalars and tuples from one grid step to the next,
    and a split would pass them through calls on the hot path whose speed
    ``benchmarks/bench_evaluate.py`` measures.

    Parameters
    ----------
    params : ndarray, shape (2, NPAR)
        Parameters of the x and y axes in ``PARAMETER_NAMES`` order.
    y0 : ndarray, shape (2, 8)
        Initial states; ``mode0`` (int64, shape (2,)) the initial friction modes.
    ct, cxy : ndarray
        Command table: times (m,) and positions (2, m), linearly interpolated.
    grid_cmd : ndarray, shape (2, 2 n_max + 1)
        The command sampled at every grid point and half step (``grid_command``).
    breaks : ndarray
        Times at which the command has corners (made sub-step boundaries).
    dt, t_max : float
        Time step and time limit, s.
    substeps : int
        RK4 steps per grid step (> 1 for stiff designs, see ``stable_substeps``).
    finish : ndarray, shape (5,)
        ``[px, py, ux, uy, t_check]``: done once (tool - p)·u >= 0 at t >= t_check.
    max_deviation : float
        A command-to-tool distance above this (in) counts as diverged.
    out : ndarray, shape (NOUT, n_max)
        Samples written at every grid point (n_max >= t_max/dt + 2), one row per name of
        ``OUTPUT_NAMES``: t (s), x, y (in), vx, vy (in/s), xc, yc (in).
    states : ndarray, shape (NSTATE_OUT, n_max), optional
        If given, also the rows of ``STATE_OUTPUT_NAMES`` at every sample (pressure,
        valve current, flow-limit flag, friction mode). Without it (the default) the
        kernel compiles without the branch: the states cost nothing unless asked for.

    memory : ndarray, shape (3, NMEMORY), optional
        The compensations' memory (``COMPENSATION_PARAMETERS``: the command's direction,
        backlash offset, pulse, cross-coupling's integral and cursor), carried from one
        chunk to the next: written at the start (``k0 == 0``) and read at a later chunk.
        Without it the memory starts settled at each call, as if the command had moved
        at its first step's velocity since long.
    path : ndarray, shape (2, 2 (n_max + h) + 1), optional
        The command sampled as ``grid_cmd`` from step ``k0 - h`` on (``grid_command``):
        cross-coupling's path, with the h steps before the chunk that the lagging tool
        may still be nearest to (default: ``grid_cmd``, h = 0).

    Returns
    -------
    n : int
        Number of samples written.
    status : int
        A key of ``STATUS``; ``RUNNING`` if the chunk ended at ``k_stop``.
    events : int
        Number of friction events located.
    """
    cx = coefficients(params[0])
    cy = coefficients(params[1])
    cur_x = np.zeros(2, dtype=np.int64)  # [command-table cursor, corner cursor]
    cur_y = np.zeros(2, dtype=np.int64)
    sx = (y0[0, 0], y0[0, 1], y0[0, 2], y0[0, 3], y0[0, 4], y0[0, 5], y0[0, 6], y0[0, 7])
    sy = (y0[1, 0], y0[1, 1], y0[1, 2], y0[1, 3], y0[1, 4], y0[1, 5], y0[1, 6], y0[1, 7])
    mx, my = mode0[0], mode0[1]
    h_max = dt / substeps * (1.0 + 1e-9)
    nb = breaks.shape[0]
    next_break = 0  # first corner not yet passed
    cvx, cvy = cxy[0], cxy[1]
    n_max = out.shape[1]
    status = RUNNING
    events = 0
    comp = compensated(params)
    ux = uy = dxc = dyc = 0.0
    # the compensations' memory: x, y, cross-coupling; carried over from the last chunk
    if memory is None:
        mem = np.zeros((3, NMEMORY))
    else:
        mem = memory
    if path is None:
        cg = grid_cmd
    else:
        cg = path
    history = (cg.shape[1] - grid_cmd.shape[1]) // 2  # cg's steps before the chunk
    base = k0 - history  # the step of cg's first sample
    if comp and (memory is None or k0 == 0):
        mem[2, :] = 0.0
        compensation.start_memory(mem[0], (grid_cmd[0, 2] - grid_cmd[0, 0]) / dt, cx[BACKLASH])
        compensation.start_memory(mem[1], (grid_cmd[1, 2] - grid_cmd[1, 0]) / dt, cy[BACKLASH])
    k = k0
    while True:
        t = k * dt
        i = k - k0
        out[O_T, i] = t
        xc = grid_cmd[0, 2 * i]
        yc = grid_cmd[1, 2 * i]
        out[O_XC, i] = xc
        out[O_YC, i] = yc
        px = cx[KG] * sx[THL]
        py = cy[KG] * sy[THL]
        out[O_X, i] = px
        out[O_Y, i] = py
        out[O_VX, i] = cx[KG] * sx[WL]
        out[O_VY, i] = cy[KG] * sy[WL]
        if states is not None:
            states[0, i] = sx[P]
            states[1, i] = sy[P]
            states[2, i] = sx[IV]
            states[3, i] = sy[IV]
            states[4, i] = 1.0 if abs(cx[K4] * sx[IV]) >= cx[SQ] else 0.0
            states[5, i] = 1.0 if abs(cy[K4] * sy[IV]) >= cy[SQ] else 0.0
            states[6, i] = mx
            states[7, i] = my
        k += 1
        if status != RUNNING:
            break
        if not (_finite(sx) and _finite(sy)) or math.hypot(xc - px, yc - py) > max_deviation:
            status = DIVERGED
            break
        if t >= finish[4] and (px - finish[0]) * finish[2] + (py - finish[1]) * finish[3] >= 0.0:
            status = COMPLETED
            break
        if k - 1 == k_stop:
            break
        if t >= t_max or k - k0 >= n_max:
            status = TIMEOUT
            break
        t_next = k * dt
        j = 2 * (k - 1 - k0)
        if comp:  # the digital controller, once per grid step
            ux, uy, dxc, dyc = _controller(
                cx, cy, mem, grid_cmd, cg, base, history, i, j, px, py, dt
            )
        # Fast path: both axes in one step (two independent chains the CPU overlaps), when
        # the step needs no sub-steps, holds no corner and no friction event.
        if substeps == 1 and (next_break >= nb or breaks[next_break] >= t_next - 1e-12):
            gx, gy = grid_cmd[0], grid_cmd[1]
            if comp:
                sx_new = _rk4(dt, sx, mx, cx, gx[j] + dxc, gx[j + 1] + dxc, gx[j + 2] + dxc, ux)
                sy_new = _rk4(dt, sy, my, cy, gy[j] + dyc, gy[j + 1] + dyc, gy[j + 2] + dyc, uy)
            else:  # the paper's servo: no compensation terms in the hot path
                sx_new = _rk4(dt, sx, mx, cx, gx[j], gx[j + 1], gx[j + 2], 0.0)
                sy_new = _rk4(dt, sy, my, cy, gy[j], gy[j + 1], gy[j + 2], 0.0)
            if _event(sx_new, mx, cx) <= 0.0 and _event(sy_new, my, cy) <= 0.0:
                sx, sy = sx_new, sy_new
                continue
        sx, mx, ev_x = _advance(
            t, t_next, sx, mx, cx, ct, cvx, cur_x, breaks, grid_cmd[0], k - 1 - k0, h_max, ux, dxc
        )
        sy, my, ev_y = _advance(
            t, t_next, sy, my, cy, ct, cvy, cur_y, breaks, grid_cmd[1], k - 1 - k0, h_max, uy, dyc
        )
        while next_break < nb and breaks[next_break] <= t_next + 1e-12:
            next_break += 1
        if ev_x < 0 or ev_y < 0:
            status = CHATTER
        else:
            events += ev_x + ev_y
    if k_stop >= 0:  # a chunk: the next one starts from here
        for j in range(NSTATE):
            y0[0, j] = sx[j]
            y0[1, j] = sy[j]
        mode0[0], mode0[1] = mx, my
    return k - k0, status, events


# |lambda| h at most this in RK4 (its real-axis stability limit is 2.785).
RK4_STABLE_RATE_STEP = 2.0


# More sub-steps than this are not taken: a design that stiff integrates unstably and is
# reported as diverged instead of running for hours.
MAX_SUBSTEPS = 64


def stable_substeps(rate: float, dt: float) -> int:
    """RK4 steps per grid step so that the fastest rate times the step stays stable."""
    if not np.isfinite(rate):
        return MAX_SUBSTEPS
    return int(min(MAX_SUBSTEPS, max(1, np.ceil(rate * dt / RK4_STABLE_RATE_STEP))))


def grid_command(ct, cxy, dt, n_max, k0=0):
    """The command table sampled at t = j*dt/2, j = 2 k0 .. 2 (k0 + n_max) (shape
    (2, 2 n_max + 1)): from grid step ``k0`` on, for a chunk of a long run."""
    times = 0.5 * dt * np.arange(2 * k0, 2 * (k0 + n_max) + 1)
    return np.vstack([np.interp(times, ct, cxy[0]), np.interp(times, ct, cxy[1])])


def steady_state(p: np.ndarray, velocity: float, position: float) -> tuple[np.ndarray, int]:
    """State of one axis following a ramp at ``velocity`` with its command at ``position``.

    docs/model.md section 1: motor and load turn at w = v/KG, the backlash is taken up in the
    direction of motion, TD = TF*sign(w), the pressure holds friction and viscous torque,
    the valve passes the motor flow plus the leakage, and the position lag e_ss follows.
    An axis at rest starts centred and stuck.

    Returns
    -------
    y : ndarray, shape (8,)
    mode : int
    """
    y = np.zeros(NSTATE)
    w = velocity / p[KG]
    sgn = float(np.sign(w))
    td = p[TF] * sgn
    pressure = (p[ALPHA] * w + td) / p[DM]
    iv = (p[DM] * w + p[LM] * pressure) / (p[K4] * p[KQ])
    ve = iv / p[K3]
    e_ss = (ve + p[K5] * w) / p[K1]
    y[EF], y[Z], y[IV], y[P], y[WM], y[WL] = e_ss, ve, iv, pressure, w, w
    y[THL] = (position - e_ss) / p[KG]
    y[THM] = y[THL] + sgn * (p[THETAD] + p[TF] / p[KS])
    return y, int(sgn)
