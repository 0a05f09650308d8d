"""A plain reference implementation of the servo model with scipy's solve_ivp.

Written independently of the numba kernel from MODEL.md section 1: one Python
right-hand side for both axes (16 states), Coulomb friction by solve_ivp's terminal
events (restart in the new mode), the corners of the command as integration
boundaries, and a finish event at the end of the contour. Its samples go through the
same path-error and index code as ``evaluate`` so that the two can be compared.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from hydroservo.scoring.index import integrate_index
from hydroservo.scoring.path_error import path_errors
from hydroservo.simulation.run import Simulation


def _axis_rhs(xc, s, mode, m, d):
    ef, z, iv, pr, wm, thm, wl, thl = s
    ve = d.K1 * ef - m.K5 * wm
    dz = (ve - z) / d.T1
    ull = z + d.T2 * dz
    qv = min(max(m.K4 * iv, -m.SQ), m.SQ)
    dp = (m.KQ * qv - m.dm * wm - d.Lm * pr) * m.B / m.V
    if (pr >= m.SH and dp > 0) or (pr <= -m.SH and dp < 0):
        dp = 0.0
    twist = thm - thl
    td = (
        m.KS * (twist - m.thetaD)
        if twist > m.thetaD
        else (m.KS * (twist + m.thetaD) if twist < -m.thetaD else 0.0)
    )
    load = td + m.alphaB * (wm - wl)
    dwl = 0.0 if mode == 0 else (load - m.TF * mode) / m.JL
    return [
        ((xc - m.KG * thl) - ef) / m.Trf,
        dz,
        (d.K3 * ull - iv) / m.TV,
        dp,
        (m.dm * pr - m.alpha * wm - load) / m.JM,
        wm,
        dwl,
        0.0 if mode == 0 else wl,
    ], load


def evaluate_reference(design, sim: Simulation | None = None, rtol=1e-8, atol=1e-12):
    """Index, terms and t_f of a design by solve_ivp (RK45 with tight tolerances)."""
    sim = sim or Simulation()
    machine = sim.machine
    params = sim.parameters(design)
    y0, modes = sim.initial_state(params)
    ct, cx, cy = sim._command_t, sim._command_xy[0], sim._command_xy[1]
    fx, fy, ux, uy, t_check = sim._finish
    axes = machine.axes

    def rhs(t, y, mx, my):
        xc, yc = np.interp(t, ct, cx), np.interp(t, ct, cy)
        dx, _ = _axis_rhs(xc, y[:8], mx, axes[0], design)
        dy, _ = _axis_rhs(yc, y[8:], my, axes[1], design)
        return dx + dy

    def make_event(axis, mode):
        m = axes[axis]

        def event(t, y, mx, my):
            s = y[8 * axis : 8 * axis + 8]
            if mode == 0:
                twist = s[5] - s[7]
                td = (
                    m.KS * (twist - m.thetaD)
                    if twist > m.thetaD
                    else (m.KS * (twist + m.thetaD) if twist < -m.thetaD else 0.0)
                )
                return abs(td + m.alphaB * (s[4] - s[6])) - m.TF
            return -s[6] * mode

        event.terminal = True
        event.direction = 1
        return event

    def finish(t, y, mx, my):
        if t < t_check:
            return -1.0
        return (m0.KG * y[7] - fx) * ux + (m1.KG * y[15] - fy) * uy

    finish.terminal = True
    finish.direction = 1
    m0, m1 = axes

    grid = np.arange(0.0, sim.time_limit + sim.dt, sim.dt)
    boundaries = [b for b in sim._breaks if b < sim.time_limit] + [sim.time_limit]
    y = np.concatenate([y0[0], y0[1]])
    mode = [int(modes[0]), int(modes[1])]
    t = 0.0
    pieces = []  # (t0, t1, dense solution)
    t_f = math.nan
    while t < sim.time_limit - 1e-12 and math.isnan(t_f):
        t_end = next(b for b in boundaries if b > t + 1e-12)
        events = [make_event(0, mode[0]), make_event(1, mode[1]), finish]
        sol = solve_ivp(
            rhs,
            (t, t_end),
            y,
            method="RK45",
            rtol=rtol,
            atol=atol,
            dense_output=True,
            events=events,
            args=tuple(mode),
        )
        pieces.append((t, sol.t[-1], sol.sol))
        y = sol.y[:, -1].copy()
        t = sol.t[-1]
        if sol.status == 1:
            if sol.t_events[2].size:
                t_f = sol.t_events[2][0]
                break
            for axis in (0, 1):
                if sol.t_events[axis].size:
                    m = axes[axis]
                    s = y[8 * axis : 8 * axis + 8]
                    if mode[axis] != 0:
                        s[6] = 0.0  # a sliding load reached wL = 0
                    _, load = _axis_rhs(0.0, s, 0, m, design)
                    if mode[axis] == 0 or abs(load) > m.TF:
                        mode[axis] = 1 if load > 0 else -1  # breakaway (or slides through)
                    else:
                        mode[axis] = 0
    grid = grid[grid <= (t_f if not math.isnan(t_f) else t)]
    grid = np.append(grid, t_f) if not math.isnan(t_f) and grid[-1] < t_f else grid
    states = np.empty((16, grid.size))
    for i, tau in enumerate(grid):
        for t0, t1, dense in pieces:
            if t0 - 1e-15 <= tau <= t1 + 1e-15:
                states[:, i] = dense(tau)
                break
    x, yy = m0.KG * states[7], m1.KG * states[15]
    vx, vy = m0.KG * states[6], m1.KG * states[14]
    n = grid.size
    err, xd, yd, vxd, vyd, sd = np.empty((6, n))
    seg = np.empty(n, dtype=np.int64)
    path_errors(x, yy, sim._geometry, err, xd, yd, vxd, vyd, seg, sd)
    terms = np.empty(4)
    integrate_index(
        grid,
        err,
        xd,
        vx,
        vy,
        vxd,
        vyd,
        n,
        t_f,
        sim._seg_t0,
        sim._sides,
        sim._counted,
        sim._windows,
        sim._weights,
        terms,
    )
    return float(terms.sum()), terms, t_f
