"""The ball-screw feed drive: a servo motor and screw (one inertia) driving the table
through the screw's axial stiffness, a two-mass system with its resonance.

State ``[x, v, theta, omega, i]``: table position (m) and velocity (m/s), motor angle
(rad) and speed (rad/s), motor current (A). With ``r = lead/(2 pi)`` (m/rad) the nut is
at ``r*theta``; the screw's deflection ``d = r*theta - x`` carries (outside a backlash
gap of ``backlash``, half of it each side)::

    F = k_axial*(d -+ backlash/2) + c_axial*(r*omega - v)          (0 inside the gap)
    J_motor domega/dt = torque_constant*i - r*F
    mass dv/dt        = F - friction(v)                              (stuck: v = 0)
    di/dt             = 2 pi current_bandwidth_hz (clip(i_cmd, +-current_max) - i)

The current loop is a first-order lag of the drive's current-loop bandwidth, its set
point limited to ``current_max``. In the linear limit (no Coulomb or Stribeck friction,
no backlash, no current limit) the motor's speed over its torque has the antiresonance
``sqrt(k_axial/mass)`` and the resonance ``sqrt(k_axial (1/mass + r^2/J_motor))``
(undamped; ``c_axial`` damps both).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import parameter
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.electric import CurrentDriven
from hydroservo.model.plants.friction import S_V, S_X, Friction

__all__ = ["BallScrew"]

KIND = 1  # the plant's kind in the compiled drive kernel
P_R, P_INV_J, P_K, P_C, P_GAP = range(fr.P_OWN, fr.P_OWN + 5)
S_TH, S_W, S_I = 2, 3, 4


@dataclasses.dataclass(frozen=True, kw_only=True)
class BallScrew(CurrentDriven, Friction):
    """The ball-screw plant's parameters (SI), see the module docstring."""

    CURRENT_STATE = S_I
    # The registry's declarations every plant makes (hydroservo.model.axes): its
    # controllers (the first its default) and why no other, what differs between machines
    # of one build and over a machine's life (key, relative spread: the studies' perturbed
    # machines), what ``identify`` fits by default (the mechanics and the friction).
    CONTROLLERS = ("cascade", "pid")
    CONTROLLERS_WHY = "a motor's current is its command (p_ff opens a valve)"
    PERTURBED = (
        ("mass", 0.1),
        ("k_axial", 0.1),
        ("J_motor", 0.1),
        ("friction_coulomb", 0.1),
        ("backlash", 0.2),
    )
    IDENTIFIED = ("mass", "k_axial", "friction_coulomb", "J_motor")

    J_motor: float = parameter(
        "kg m^2", 0.0, 10.0, low_open=True, doc="motor, coupling and screw inertia"
    )
    lead: float = parameter("m/rev", 0.0, 0.2, low_open=True, doc="screw lead")
    mass: float = parameter("kg", 0.0, 1e5, low_open=True, doc="table (and workpiece) mass")
    k_axial: float = parameter(
        "N/m", 0.0, 1e11, low_open=True, doc="axial stiffness of screw, nut and bearings"
    )
    c_axial: float = parameter("N s/m", 0.0, 1e7, default=0.0, doc="axial damping")
    backlash: float = parameter("m", 0.0, 1e-3, default=0.0, doc="lost motion of nut and bearings")
    torque_constant: float = parameter("N m/A", 0.0, 100.0, low_open=True, doc="motor k_T")
    current_max: float = parameter(
        "A", 0.0, 1e4, default=math.inf, low_open=True, off_inf=True, doc="current limit"
    )
    current_bandwidth_hz: float = parameter(
        "Hz", 0.0, 1e5, default=2000.0, low_open=True, doc="current-loop bandwidth"
    )

    @property
    def radius(self) -> float:
        """Table travel per motor radian, m/rad (``lead/(2 pi)``)."""
        return self.lead / (2.0 * math.pi)

    @property
    def rotary(self) -> bool:
        """The motor turns (its velocity loop works in rad/s)."""
        return True

    def pack(self) -> np.ndarray:
        """The packed plant block (``friction.NPLANT`` floats)."""
        r = self.radius
        p = np.zeros(fr.NPLANT)
        for slot, value in self.friction_slots().items():
            p[slot] = value
        p[fr.P_INV_MASS] = 1.0 / self.mass
        p[fr.P_IMAX] = self.current_max
        p[fr.P_OMEGA_C] = 2.0 * math.pi * self.current_bandwidth_hz
        p[fr.P_FORCE_GAIN] = self.torque_constant
        p[fr.P_MOTOR_PER_TABLE] = 1.0 / r
        p[fr.P_CURRENT_PER_ACCEL] = self.current_per_acceleration
        p[P_R], p[P_INV_J], p[P_K], p[P_C] = r, 1.0 / self.J_motor, self.k_axial, self.c_axial
        p[P_GAP] = 0.5 * self.backlash
        return p

    @property
    def current_per_acceleration(self) -> float:
        """Current that accelerates the rigid axis by 1 m/s^2, A (motor and table)."""
        r = self.radius
        return (self.J_motor + self.mass * r * r) / (r * self.torque_constant)

    def linear_limit(self) -> BallScrew:
        """This plant without its nonlinearities: no Coulomb or Stribeck friction, no
        backlash, no current limit (viscous friction and damping stay: they are linear)."""
        return dataclasses.replace(
            self, friction_coulomb=0.0, friction_stribeck=0.0, backlash=0.0, current_max=math.inf
        )

    def state_space(self):
        """The linear limit's continuous state space from the current set point (A).

        Returns
        -------
        A : ndarray, shape (5, 5)
            States ``[x, v, theta, omega, i]``.
        B : ndarray, shape (5, 1)
        C : ndarray, shape (2, 5)
            Rows: the table position (m) and the motor position (rad).
        """
        r, k, c, m, J = self.radius, self.k_axial, self.c_axial, self.mass, self.J_motor
        wc = 2.0 * math.pi * self.current_bandwidth_hz
        A = np.zeros((5, 5))
        A[S_X, S_V] = 1.0
        A[S_V] = np.array([-k, -c - self.friction_viscous, k * r, c * r, 0.0]) / m
        A[S_TH, S_W] = 1.0
        A[S_W] = np.array([k * r, c * r, -k * r * r, -c * r * r, self.torque_constant]) / J
        A[S_I, S_I] = -wc
        B = np.zeros((5, 1))
        B[S_I, 0] = wc
        C = np.zeros((2, 5))
        C[0, S_X], C[1, S_TH] = 1.0, 1.0
        return A, B, C

    def resonance(self) -> tuple[float, float]:
        """(antiresonance, resonance) of the undamped two-mass system, rad/s."""
        k, r = self.k_axial, self.radius
        return math.sqrt(k / self.mass), math.sqrt(k * (1.0 / self.mass + r * r / self.J_motor))

    def steady_state(self, velocity: float, table_position: float) -> tuple[np.ndarray, int]:
        """The state of the axis moving steadily at ``velocity`` (m/s) with its table at
        ``table_position`` (m): the screw deflected by the friction force (the backlash
        taken up in the direction of motion), the motor torque holding it.

        Returns
        -------
        state : ndarray, shape (friction.NPSTATE,)
        mode : int
        """
        force = self.friction_force(velocity)
        mode = self.start_mode(velocity)
        gap = 0.5 * self.backlash * (math.copysign(1.0, velocity) if velocity != 0.0 else 0.0)
        r = self.radius
        s = np.zeros(fr.NPSTATE)
        s[S_X], s[S_V] = table_position, velocity if mode != 0 else 0.0
        s[S_TH] = (table_position + force / self.k_axial + gap) / r
        s[S_W] = s[S_V] / r
        s[S_I] = r * force / self.torque_constant
        return s, mode

    def motor_position(self, state: np.ndarray) -> float:
        """The motor's position (rad), what a motor encoder reads."""
        return float(state[S_TH])
