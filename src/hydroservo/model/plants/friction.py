"""What every SI plant shares: the table's friction (its contract fields and the compiled
force), and the layout of a plant's packed parameters and state.

Friction of a table sliding at v (N), in the sliding direction ``mode`` (+1, -1)::

    F = mode*(friction_coulomb + friction_stribeck*exp(-(v/stribeck_velocity)**2))
        + friction_viscous*v

A table at rest sticks (``mode`` 0) while the force that drives it stays within the static
friction ``friction_coulomb + friction_stribeck``; it breaks away beyond it and stops where
its velocity crosses zero (the kernel locates both events inside its steps). Without
Coulomb and Stribeck friction the table never sticks.
"""

from __future__ import annotations

import dataclasses
import math

from hydroservo.model.contracts import parameter

__all__ = ["Friction", "NPLANT", "NPSTATE", "S_X", "S_V"]

# The packed plant block: the slots every plant fills (its own follow from P_OWN on).
(
    P_INV_MASS,  # 1/kg of the moving table (or rod)
    P_FC,  # N
    P_FS,  # N
    P_INV_VS,  # s/m
    P_FV,  # N s/m
    P_FSTATIC,  # N, Coulomb + Stribeck: what a table at rest holds against
    P_IMAX,  # A (inf: no limit)
    P_OMEGA_C,  # rad/s, the current loop's bandwidth
    P_FORCE_GAIN,  # N m/A (rotary) or N/A (linear)
    P_MOTOR_PER_TABLE,  # motor units (rad, m) per m of table travel
    P_CURRENT_PER_ACCEL,  # A per m/s^2 of the table: the ideal acceleration feedforward
) = range(11)
P_OWN = 11
NPLANT = 24

# The plant's state (a tuple of NPSTATE floats in the kernel): table position (m) and
# velocity (m/s) first, the plant's own after them.
S_X, S_V = 0, 1
NPSTATE = 6


@dataclasses.dataclass(frozen=True, kw_only=True)
class Friction:
    """The table's friction (see the module docstring); all 0 = frictionless."""

    friction_coulomb: float = parameter("N", 0.0, 1e5, default=0.0, doc="Coulomb friction")
    friction_stribeck: float = parameter(
        "N", 0.0, 1e5, default=0.0, doc="Stribeck friction: the static excess over Coulomb"
    )
    stribeck_velocity: float = parameter(
        "m/s", 0.0, 1.0, default=1e-3, low_open=True, doc="Stribeck velocity"
    )
    friction_viscous: float = parameter("N s/m", 0.0, 1e7, default=0.0, doc="viscous friction")

    def friction_slots(self) -> dict[int, float]:
        """The friction's packed slots."""
        return {
            P_FC: self.friction_coulomb,
            P_FS: self.friction_stribeck,
            P_INV_VS: 1.0 / self.stribeck_velocity,
            P_FV: self.friction_viscous,
            P_FSTATIC: self.friction_coulomb + self.friction_stribeck,
        }

    def friction_force(self, velocity: float) -> float:
        """Sliding friction at a velocity (N; 0 at rest, where it is static)."""
        if velocity == 0.0:
            return 0.0
        sign = math.copysign(1.0, velocity)
        excess = self.friction_stribeck * math.exp(-((velocity / self.stribeck_velocity) ** 2))
        return sign * (self.friction_coulomb + excess) + self.friction_viscous * velocity

    @property
    def sticks(self) -> bool:
        """Whether a table at rest sticks (some Coulomb or Stribeck friction)."""
        return self.friction_coulomb + self.friction_stribeck > 0.0

    def start_mode(self, velocity: float) -> int:
        """The friction mode of a table moving steadily at ``velocity``."""
        if velocity > 0.0 or not self.sticks:
            return 1 if velocity >= 0.0 else -1
        return -1 if velocity < 0.0 else 0
