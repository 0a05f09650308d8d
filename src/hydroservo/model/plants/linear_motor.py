"""The linear-motor feed drive: one mass, the motor's force acting on the table directly.

State ``[x, v, i]``: table position (m) and velocity (m/s), motor current (A)::

    mass dv/dt = force_constant*i - cogging_force*sin(2 pi x/cogging_pitch) - friction(v)
    di/dt      = 2 pi current_bandwidth_hz (clip(i_cmd, +-current_max) - i)

(stuck: v = 0 while the drive force stays within the static friction). The motor's
position is the table's: encoder and linear scale read the same.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import parameter
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.electric import CurrentDriven
from hydroservo.model.plants.friction import S_V, S_X, Friction

__all__ = ["LinearMotor"]

KIND = 2  # the plant's kind in the compiled drive kernel
P_COG_F, P_COG_K = fr.P_OWN, fr.P_OWN + 1
S_I = 2


@dataclasses.dataclass(frozen=True, kw_only=True)
class LinearMotor(CurrentDriven, Friction):
    """The linear-motor plant's parameters (SI), see the module docstring."""

    CURRENT_STATE = S_I
    # The registry's declarations (see BallScrew's).
    CONTROLLERS = ("cascade", "pid")
    CONTROLLERS_WHY = "a motor's current is its command (p_ff opens a valve)"
    PERTURBED = (
        ("mass", 0.1),
        ("force_constant", 0.1),
        ("friction_coulomb", 0.1),
        ("cogging_force", 0.2),
    )
    IDENTIFIED = ("mass", "friction_coulomb", "friction_viscous")

    mass: float = parameter("kg", 0.0, 1e5, low_open=True, doc="moving mass (slide and coil)")
    force_constant: float = parameter("N/A", 0.0, 1e4, low_open=True, doc="motor k_F")
    current_max: float = parameter(
        "A", 0.0, 1e4, default=math.inf, low_open=True, off_inf=True, doc="current limit"
    )
    current_bandwidth_hz: float = parameter(
        "Hz", 0.0, 1e5, default=2000.0, low_open=True, doc="current-loop bandwidth"
    )
    cogging_force: float = parameter("N", 0.0, 1e4, default=0.0, doc="cogging force amplitude")
    cogging_pitch: float = parameter(
        "m", 0.0, 1.0, default=0.02, low_open=True, doc="cogging period (the magnet pitch)"
    )

    @property
    def rotary(self) -> bool:
        """The motor moves linearly (its velocity loop works in m/s)."""
        return False

    @property
    def current_per_acceleration(self) -> float:
        """Current that accelerates the mass by 1 m/s^2, A."""
        return self.mass / self.force_constant

    def pack(self) -> np.ndarray:
        """The packed plant block (``friction.NPLANT`` floats)."""
        p = np.zeros(fr.NPLANT)
        for slot, value in self.friction_slots().items():
            p[slot] = value
        p[fr.P_INV_MASS] = 1.0 / self.mass
        p[fr.P_IMAX] = self.current_max
        p[fr.P_OMEGA_C] = 2.0 * math.pi * self.current_bandwidth_hz
        p[fr.P_FORCE_GAIN] = self.force_constant
        p[fr.P_MOTOR_PER_TABLE] = 1.0
        p[fr.P_CURRENT_PER_ACCEL] = self.current_per_acceleration
        p[P_COG_F] = self.cogging_force
        p[P_COG_K] = 2.0 * math.pi / self.cogging_pitch
        return p

    def linear_limit(self) -> LinearMotor:
        """Without Coulomb and Stribeck friction, cogging and current limit."""
        return dataclasses.replace(
            self,
            friction_coulomb=0.0,
            friction_stribeck=0.0,
            cogging_force=0.0,
            current_max=math.inf,
        )

    def state_space(self):
        """The linear limit's continuous state space from the current set point (A).

        Returns
        -------
        A : ndarray, shape (3, 3)
            States ``[x, v, i]``.
        B : ndarray, shape (3, 1)
        C : ndarray, shape (2, 3)
            Rows: the table position and the motor position (the same, m).
        """
        wc = 2.0 * math.pi * self.current_bandwidth_hz
        A = np.zeros((3, 3))
        A[S_X, S_V] = 1.0
        A[S_V, S_V] = -self.friction_viscous / self.mass
        A[S_V, S_I] = self.force_constant / self.mass
        A[S_I, S_I] = -wc
        B = np.zeros((3, 1))
        B[S_I, 0] = wc
        C = np.zeros((2, 3))
        C[0, S_X], C[1, S_X] = 1.0, 1.0
        return A, B, C

    def steady_state(self, velocity: float, table_position: float) -> tuple[np.ndarray, int]:
        """The state moving steadily at ``velocity`` (m/s) at ``table_position`` (m): the
        current holds the friction (cogging left out).

        Returns
        -------
        state : ndarray, shape (friction.NPSTATE,)
        mode : int
        """
        mode = self.start_mode(velocity)
        s = np.zeros(fr.NPSTATE)
        s[S_X], s[S_V] = table_position, velocity if mode != 0 else 0.0
        s[S_I] = self.friction_force(velocity) / self.force_constant
        return s, mode

    def motor_position(self, state: np.ndarray) -> float:
        """The motor's position (m): the table's."""
        return float(state[S_X])
