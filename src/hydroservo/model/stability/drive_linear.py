"""The linearisation of an SI drive axis under its sampled cascade controller: discrete,
exact for the linear limit (no Coulomb or Stribeck friction, no backlash, no current
limit, no cogging).

The plant's continuous state space (``plant.state_space()``) is held over each velocity
cycle (zero-order hold, the matrix exponential); the controller's equations
(:mod:`hydroservo.model.controllers.cascade`, written here again as matrices, not taken
from the compiled kernel, so the two check each other) update its memory at each cycle.
One velocity cycle is an affine map of ``[plant state, controller memory, xc, w]``, with
the command ``xc`` (m) sampled at the cycle and ``w`` a signal injected where a loop is
cut; a position cycle is ``ratio`` velocity cycles, the first one with the position
loop's update (:func:`cycle_maps`). The loops:

- velocity loop, cut at the current set point (between the velocity controller and its
  computation delay), the position loop open: linear time-invariant at the velocity
  cycle, ``L_v(z) = -z/w``;
- position loop, cut at the velocity set point, the velocity loop closed: lifted to the
  position cycle, ``L_p(z) = -z/w``;
- the closed position loop from ``xc`` to the table position, at the position cycle.

Frequencies are in rad/s; a discrete loop's poles are given as ``log(z)/T`` (1/s), so
they read as a continuous loop's (stable: real part < 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.model.controllers import cascade as cc
from hydroservo.model.controllers.p_ff import PFF
from hydroservo.model.controllers.pid import Pid

__all__ = [
    "DriveLoops",
    "drive_loops",
    "drive_margins",
    "drive_closed_loop",
    "cycle_maps",
    "linear_response",
    "loop_names",
    "RigidScrew",
    "rigid_screw_margins",
]

NC = cc.NCSTATE


def _hold(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (Ad, Bd) of x' = A x + B u over ``period``."""
    from scipy.linalg import expm

    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * period, b * period
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def cycle_maps(plant, controller, cut: str | None = None, operating=None):
    """One velocity cycle of the linear axis as affine maps.

    Parameters
    ----------
    plant : BallScrew or LinearMotor
        Its linear limit is used.
    controller : Cascade
    cut : {None, "velocity", "position"}
        Where the loop is cut: the current set point (``"velocity"``) or the velocity set
        point (``"position"``) is then the injected ``w``, and the signal the controller
        computed for it is the output ``z``.
    operating : mapping, optional
        The operating point of a plant linearised about one (the cylinder's ``position``
        from mid-stroke and ``direction``, +1 extending, -1 retracting: its
        ``state_space`` arguments).

    Returns
    -------
    with_position, without_position : ndarray, shape (n + 2, n + 2)
        The cycle with the position loop's update and without it, on
        ``[plant state (n_p), memory (NCSTATE), xc, w]`` (xc, w held).
    z_rows : (ndarray, ndarray)
        The output ``z`` of each (a row on the same vector; zero without a cut).
    n_plant : int
    """
    plant = plant.linear_limit()
    a, b, c_out = plant.state_space(**dict(operating or {}))
    tv = controller.cycle_velocity
    ad, bd = _hold(a, b, tv)
    n_p = a.shape[0]
    n = n_p + NC
    maps, zs = [], []
    cycle = {Pid: _pid_cycle, PFF: _pff_cycle}.get(type(controller), _cycle)
    for position in (True, False):
        rows, z = cycle(plant, controller, ad, bd, c_out, n_p, n, position, cut)
        maps.append(rows)
        zs.append(z)
    return maps[0], maps[1], (zs[0], zs[1]), n_p


def _cycle(plant, controller, ad, bd, c_out, n_p, n, position, cut):
    """The rows of one velocity cycle (see :func:`cycle_maps`); each signal is a row
    vector over ``[X, xc, w]``."""
    size = n + 2
    XC, W = n, n + 1

    def var(i):
        e = np.zeros(size)
        e[i] = 1.0
        return e

    def mem(i):
        return var(n_p + i)

    gain = cc.motor_per_table(plant)
    tv, tp = controller.cycle_velocity, controller.ratio * controller.cycle_velocity
    table = np.append(c_out[0], [0.0] * (NC + 2))
    motor = np.append(c_out[1], [0.0] * (NC + 2))
    measured = motor / gain if controller.position_feedback == "motor" else table
    new = [var(i) for i in range(size)]
    z = np.zeros(size)
    if position:
        v_ff = (var(XC) - mem(cc.X_XCP)) / tp
        a_ff = (v_ff - mem(cc.X_VFFP)) / tp
        v_set, i_ff = mem(cc.X_VSN), mem(cc.X_IFN)
        v_next = controller.Kv * (var(XC) - measured) + controller.ff_velocity * v_ff
        if cut == "position":
            z, v_next = v_next, var(W)
        new[n_p + cc.X_VSET], new[n_p + cc.X_IFF] = v_set, i_ff
        new[n_p + cc.X_VSN] = v_next
        new[n_p + cc.X_IFN] = controller.ff_accel * plant.current_per_acceleration * a_ff
        new[n_p + cc.X_XCP], new[n_p + cc.X_VFFP] = var(XC), v_ff
    else:
        v_set, i_ff = mem(cc.X_VSET), mem(cc.X_IFF)
    speed = (motor - mem(cc.X_PP)) / tv
    new[n_p + cc.X_PP] = motor
    wf = mem(cc.X_WF) + controller.setpoint_coefficient * (gain * v_set - mem(cc.X_WF))
    new[n_p + cc.X_WF] = wf
    e = wf - speed
    integral = mem(cc.X_INT) + tv * e
    new[n_p + cc.X_INT] = integral
    inv_tn = 0.0 if math.isinf(controller.Tn) else 1.0 / controller.Tn
    x = controller.Kp * (e + inv_tn * integral) + i_ff
    for k, (b0, b1, b2, a1, a2) in enumerate(controller.notches()):
        z1, z2 = n_p + cc.X_NOTCH0 + 2 * k, n_p + cc.X_NOTCH0 + 2 * k + 1
        y = b0 * x + var(z1)
        new[z1] = b1 * x - a1 * y + var(z2)
        new[z2] = b2 * x - a2 * y
        x = y
    if cut == "velocity":
        z, x = x, var(W)
    applied = mem(cc.X_IN)
    new[n_p + cc.X_IA], new[n_p + cc.X_IN] = applied, x
    plant_rows = np.zeros((n_p, size))
    plant_rows[:, :n_p] = ad
    plant_rows += np.outer(bd[:, 0], applied)
    rows = np.vstack([plant_rows, np.array(new[n_p:])])
    return rows, z


def _pid_cycle(plant, controller, ad, bd, c_out, n_p, n, position, cut):
    """The rows of one servo period of LinuxCNC's PID (its deadband and output limit, the
    nonlinearities, left out); the loop is cut at its output (``cut`` "velocity" or
    "position" alike: it has one loop). See :func:`_cycle`."""
    from hydroservo.model.controllers import pid

    size = n + 2
    XC, W = n, n + 1

    def var(i):
        e = np.zeros(size)
        e[i] = 1.0
        return e

    def mem(i):
        return var(n_p + i)

    period = controller.servo_period
    gain = cc.motor_per_table(plant)
    table = np.append(c_out[0], [0.0] * (NC + 2))
    motor = np.append(c_out[1], [0.0] * (NC + 2))
    measured = motor / gain if controller.position_feedback == "motor" else table
    new = [var(i) for i in range(size)]
    e = var(XC) - measured
    integral = mem(pid.X_INT) + period * e
    e_d = (e - mem(pid.X_E)) / period
    c_d = (var(XC) - mem(pid.X_CMD)) / period
    c_dd = (c_d - mem(pid.X_CMD_D)) / period
    c_ddd = (c_dd - mem(pid.X_CMD_DD)) / period
    new[n_p + pid.X_INT], new[n_p + pid.X_E] = integral, e
    new[n_p + pid.X_CMD], new[n_p + pid.X_CMD_D], new[n_p + pid.X_CMD_DD] = var(XC), c_d, c_dd
    c = controller
    out = c.P * e + c.I * integral + c.D * e_d
    out = out + c.FF0 * var(XC) + c.FF1 * c_d + c.FF2 * c_dd + c.FF3 * c_ddd
    z = np.zeros(size)
    if cut is not None:
        z, out = out, var(W)
    new[n_p + pid.X_HELD] = out
    plant_rows = np.zeros((n_p, size))
    plant_rows[:, :n_p] = ad
    plant_rows += np.outer(bd[:, 0], out)  # applied at once, held over the period
    return np.vstack([plant_rows, np.array(new[n_p:])]), z


def _pff_cycle(plant, controller, ad, bd, c_out, n_p, n, position, cut):
    """The rows of one cycle of the cylinder's P + feedforward controller (its load
    pressure's feedback linear as it is); the loop is cut at its output (both cuts alike:
    it has one loop). See :func:`_cycle`."""
    from hydroservo.model.controllers import p_ff
    from hydroservo.model.plants.cylinder import S_PA, S_PB

    size = n + 2
    XC, W = n, n + 1

    def var(i):
        e = np.zeros(size)
        e[i] = 1.0
        return e

    def mem(i):
        return var(n_p + i)

    c = controller
    table = np.append(c_out[0], [0.0] * (NC + 2))
    new = [var(i) for i in range(size)]
    v_ff = (var(XC) - mem(p_ff.X_XCP)) / c.cycle
    new[n_p + p_ff.X_XCP] = var(XC)
    load = var(S_PA) - plant.area_b / plant.area_a * var(S_PB)
    if c.pressure_filter_s <= 0.0:
        feedback = load
    else:
        feedback = load - mem(p_ff.X_LP)
        new[n_p + p_ff.X_LP] = mem(p_ff.X_LP) + c.filter_coefficient * (load - mem(p_ff.X_LP))
    rated = plant.rated_velocity(1)
    u = (c.Kv * (var(XC) - table) + c.ff_velocity * v_ff) / rated - c.pressure_gain * feedback
    z = np.zeros(size)
    if cut is not None:
        z, u = u, var(W)
    applied = mem(p_ff.X_NEXT)
    new[n_p + p_ff.X_HELD], new[n_p + p_ff.X_NEXT] = applied, u
    plant_rows = np.zeros((n_p, size))
    plant_rows[:, :n_p] = ad
    plant_rows += np.outer(bd[:, 0], applied)
    return np.vstack([plant_rows, np.array(new[n_p:])]), z


class RigidScrew:
    """A ball screw's linear limit with its screw, nut and bearings infinitely stiff:
    motor, screw and table one inertia ``J_motor + mass r^2`` (``r = lead/(2 pi)``), the
    table's viscous friction ``r^2 friction_viscous`` at the motor; states
    ``[theta, omega, i]``, the table at ``r theta``. What ``margins`` compares the
    two-mass model with (how much the axial compliance costs). Every other value is the
    screw's."""

    def __init__(self, screw):
        self.screw = screw.linear_limit()

    def __getattr__(self, name: str):
        return getattr(self.screw, name)

    def linear_limit(self) -> RigidScrew:
        return self

    def state_space(self):
        """The rigid axis's state space from the current set point (A).

        Returns
        -------
        A : ndarray, shape (3, 3)
        B : ndarray, shape (3, 1)
        C : ndarray, shape (2, 3)
            Rows: the table position (m) and the motor position (rad).
        """
        p = self.screw
        r = p.radius
        inertia = p.J_motor + p.mass * r * r
        wc = 2.0 * math.pi * p.current_bandwidth_hz
        A = np.zeros((3, 3))
        A[0, 1] = 1.0
        A[1, 1] = -p.friction_viscous * r * r / inertia
        A[1, 2] = p.torque_constant / inertia
        A[2, 2] = -wc
        B = np.array([[0.0], [0.0], [wc]])
        C = np.array([[r, 0.0, 0.0], [1.0, 0.0, 0.0]])
        return A, B, C


def rigid_screw_margins(plant, controller):
    """The margins of a ball-screw axis were its screw rigid (:class:`RigidScrew`); None
    for the other plants (their one model has no axial compliance to compare)."""
    from hydroservo.model.plants.ballscrew import BallScrew

    if not isinstance(plant, BallScrew):
        return None
    return drive_margins(RigidScrew(plant), controller)


def loop_names(controller) -> tuple[str, ...]:
    """The loops a drive controller closes: the cascade's velocity and position loops;
    LinuxCNC's PID and the cylinder's P + feedforward close one, on the position."""
    return ("position",) if isinstance(controller, (Pid, PFF)) else ("velocity", "position")


@dataclass(frozen=True)
class DriveLoops:
    """The discrete loops of one drive axis (python-control systems).

    Attributes
    ----------
    velocity : control.StateSpace
        ``L_v`` at the velocity cycle (the position loop open).
    position : control.StateSpace
        ``L_p`` at the position cycle (the velocity loop closed).
    closed : control.StateSpace
        From the command (m, sampled at the position cycle) to the table position (m).
    """

    velocity: object
    position: object
    closed: object
    velocity_closed_a: np.ndarray = None  # the closed velocity loop's matrix (position open)


def _lift(first: np.ndarray, rest: np.ndarray, ratio: int) -> np.ndarray:
    """One position cycle: the first velocity cycle, then ``ratio - 1`` without update."""
    lifted = first
    for _ in range(ratio - 1):
        lifted = rest @ lifted
    return lifted


def _system(m: np.ndarray, z_row: np.ndarray, n: int, column: int, period: float, c=None):
    """A discrete system of the affine map ``m`` from input ``column`` to output ``-z``
    (a loop) or to ``c`` (given)."""
    import control

    a, b = m[:n, :n], m[:n, column : column + 1]
    if c is None:
        return control.ss(a, b, -z_row[None, :n], -z_row[None, column : column + 1], period)
    return control.ss(a, b, c[None, :n], np.zeros((1, 1)), period)


def drive_loops(plant, controller, operating=None) -> DriveLoops:
    """The loops of one drive axis in its linear limit (see the module docstring), a
    cylinder's at its ``operating`` point (:func:`cycle_maps`; default mid-stroke,
    extending)."""
    ratio = controller.ratio
    tv = controller.cycle_velocity
    tp = ratio * tv
    _, rest, (_, z_rest), n_p = cycle_maps(plant, controller, "velocity", operating)
    n = n_p + NC
    velocity = _system(rest, z_rest, n, n + 1, tv)
    first, rest, (z_first, _), _ = cycle_maps(plant, controller, "position", operating)
    position = _system(_lift(first, rest, ratio), z_first, n, n + 1, tp)
    first, rest, _, _ = cycle_maps(plant, controller, None, operating)
    table = np.zeros(n)
    table[:n_p] = plant.linear_limit().state_space(**dict(operating or {}))[2][0]
    closed = _system(_lift(first, rest, ratio), None, n, n, tp, c=table)
    return DriveLoops(velocity, position, closed, _free_of_held(rest[:n, :n]))


def _free_of_held(a: np.ndarray) -> np.ndarray:
    """``a`` without the states it only holds (rows that are unit vectors: the position
    loop's registers while it is open, the memory of notches not used); their poles at
    z = 1 are not the loop's."""
    held = [i for i in range(a.shape[0]) if a[i, i] == 1.0 and np.count_nonzero(a[i]) == 1]
    keep = [i for i in range(a.shape[0]) if i not in held]
    return a[np.ix_(keep, keep)]


def drive_margins(plant, controller, operating=None):
    """The margins of both loops of one drive axis in its linear limit.

    Returns
    -------
    AxisMargins
        The velocity loop at the velocity cycle (the position loop open; its free
        position, the pole at z = 1, left out of its stability), the position loop at the
        position cycle (see :func:`~hydroservo.model.stability.discrete.discrete_margins`);
        for the PID, its one loop (cut at its output) in both.
    """
    from hydroservo.model.stability.discrete import discrete_margins
    from hydroservo.model.stability.margins import AxisMargins

    loops = drive_loops(plant, controller, operating)
    neutral = getattr(plant, "neutral_modes", 0)  # poles at z = 1 no position sees
    position = discrete_margins(
        loops.position, _free_of_held(np.asarray(loops.closed.A)), rigid=neutral
    )
    if isinstance(controller, (Pid, PFF)):  # one loop: both entries are it
        return AxisMargins(position, position)
    return AxisMargins(
        discrete_margins(loops.velocity, loops.velocity_closed_a, rigid=1),
        position,
    )


def linear_response(
    plant, controller, command: np.ndarray, start=None, operating=None
) -> np.ndarray:
    """The table position (m) of the linear axis at each velocity cycle, following the
    command ``command`` (m, one value per cycle, from cycle 0: a position cycle).

    Parameters
    ----------
    start : ndarray, optional
        The state ``[plant, memory]`` at cycle 0 (default: all at rest at 0).

    Returns
    -------
    ndarray
        The table position at the start of each cycle (before its sample acts).
    """
    first, rest, _, n_p = cycle_maps(plant, controller, None, operating)
    n = n_p + NC
    x = np.zeros(n + 2)
    if start is not None:
        x[:n] = start
    table = plant.linear_limit().state_space(**dict(operating or {}))[2][0]
    out = np.empty(command.size)
    for j, xc in enumerate(command):
        out[j] = table @ x[:n_p]
        x[n] = xc
        x = (first if j % controller.ratio == 0 else rest) @ x
    return out


def _error_constants(loop) -> tuple[float, float]:
    """L(0) and lim s->0 s L(s) of a discrete loop, from its response two and three
    decades below its lowest crossover scale (inf for more integrators than one)."""
    from hydroservo.model.stability.discrete import frequency_response

    nyquist = math.pi / float(loop.dt)
    w1, w2 = nyquist * 1e-7, nyquist * 1e-6
    l1, l2 = frequency_response(loop, [w1, w2])
    s1, s2 = w1 * abs(l1), w2 * abs(l2)
    if s1 > 5.0 * s2:  # s L grows toward 0: two integrators or more
        return math.inf, math.inf
    if s1 < 0.2 * s2:  # s L vanishes: no integrator
        return float(l1.real), 0.0
    return math.inf, float(s1)


def drive_closed_loop(plant, controller, loop: str, stable: bool, operating=None):
    """The closed-loop figures (:class:`~hydroservo.model.stability.closed_loop.
    ClosedLoopFigures`) of one loop of a drive axis, ``loop`` "velocity" or "position",
    from its discrete frequency response up to the Nyquist frequency."""
    from hydroservo.model.stability.closed_loop import response_figures
    from hydroservo.model.stability.discrete import frequency_response, grid

    loops = drive_loops(plant, controller, operating)
    system = loops.velocity if loop == "velocity" else loops.position
    dc, kv = _error_constants(system)
    return response_figures(
        lambda w: frequency_response(system, w), grid(float(system.dt)), dc, kv, stable
    )
