"""The valve-controlled hydraulic cylinder: a four-way servo valve feeding the two
chambers of a single-rod (``area_b < area_a``) or double-rod (equal areas) cylinder.

State ``[x, v, p_a, p_b, x_v, w_v]``: the piston's position from mid-stroke (m) and
velocity (m/s), the chamber pressures (Pa), the spool's opening (1 = rated) and its rate.
With ``K = valve_rated_flow/sqrt(valve_rated_drop)`` (orifice flow per edge proportional
to the opening and the square root of the drop across it, a critically lapped spool)::

    x_v >= 0:  Q_a = K x_v sqrt(p_s - p_a),   Q_b = -K x_v sqrt(p_b - p_t)
    x_v <  0:  Q_a = K x_v sqrt(p_a - p_t),   Q_b = -K x_v sqrt(p_s - p_b)
    V_a = dead_volume_a + area_a (stroke/2 + x),  V_b = dead_volume_b + area_b (stroke/2 - x)
    dp_a/dt = bulk_modulus/V_a (Q_a - area_a v - Q_l)
    dp_b/dt = bulk_modulus/V_b (Q_b + area_b v + Q_l)
    Q_l = leakage (p_a - p_b)
    mass dv/dt = p_a area_a - p_b area_b - friction(v)              (stuck: v = 0)
    d2x_v/dt2 = w^2 (clip(u, +-1) - x_v) - 2 valve_damping w dx_v/dt,  w = 2 pi valve_bandwidth_hz

(a square root of a negative drop is taken as -sqrt(|drop|): reverse flow). The chamber
volumes follow the piston, so the hydraulic stiffness and natural frequency change along
the stroke; with the valve closed the piston's mass rings at
``sqrt(bulk_modulus (area_a^2/V_a + area_b^2/V_b)/mass)``, for equal areas
``sqrt(bulk_modulus A^2 (1/V_a + 1/V_b)/mass)``. Extending and retracting differ: a
single-rod cylinder's flow gains and pressures differ with the direction of the flow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import parameter
from hydroservo.model.plants import friction as fr
from hydroservo.model.plants.friction import S_V, S_X, Friction

__all__ = ["Cylinder", "KIND"]

KIND = 3  # the plant's kind in the compiled drive kernel
(P_AA, P_AB, P_HALF, P_VA0, P_VB0, P_BETA, P_PS, P_PT, P_K, P_WV, P_ZV, P_LEAK) = range(
    fr.P_OWN, fr.P_OWN + 12
)
S_PA, S_PB, S_XV, S_WV = 2, 3, 4, 5


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cylinder(Friction):
    """The cylinder plant's parameters (SI), see the module docstring."""

    # The registry's declarations (see BallScrew's). The oil's effective bulk modulus
    # (entrained air, hoses, temperature) is the least known value: 20 %. identify fits it
    # and the seals' friction by default; the moving mass (known from the drawings) only
    # when asked, within bounds: positions show the oil's stiffness only over the mass.
    CONTROLLERS = ("p_ff",)
    CONTROLLERS_WHY = (
        "its command is the servo valve's opening, not a motor current (cascade and pid "
        "command a current)"
    )
    PERTURBED = (
        ("mass", 0.1),
        ("bulk_modulus", 0.2),
        ("friction_coulomb", 0.1),
        ("supply_pressure", 0.1),
    )
    IDENTIFIED = ("bulk_modulus", "friction_coulomb")

    area_a: float = parameter("m^2", 0.0, 1.0, low_open=True, doc="piston side area")
    area_b: float = parameter("m^2", 0.0, 1.0, low_open=True, doc="rod side area")
    stroke: float = parameter("m", 0.0, 10.0, low_open=True, doc="stroke")
    dead_volume_a: float = parameter(
        "m^3", 0.0, 1.0, low_open=True, doc="A's volume at x = -stroke/2"
    )
    dead_volume_b: float = parameter(
        "m^3", 0.0, 1.0, low_open=True, doc="B's volume at x = +stroke/2"
    )
    bulk_modulus: float = parameter("Pa", 0.0, 1e10, low_open=True, doc="effective bulk modulus")
    mass: float = parameter("kg", 0.0, 1e6, low_open=True, doc="moving mass")
    supply_pressure: float = parameter("Pa", 0.0, 1e8, low_open=True, doc="supply pressure")
    tank_pressure: float = parameter("Pa", 0.0, 1e7, default=0.0, doc="tank pressure")
    valve_rated_flow: float = parameter("m^3/s", 0.0, 1.0, low_open=True, doc="rated flow")
    valve_rated_drop: float = parameter(
        "Pa", 0.0, 1e8, default=35e5, low_open=True, doc="rated drop per edge"
    )
    valve_bandwidth_hz: float = parameter("Hz", 0.0, 1e4, low_open=True, doc="spool bandwidth")
    valve_damping: float = parameter(
        "1", 0.0, 10.0, default=0.7, low_open=True, doc="spool damping"
    )
    leakage: float = parameter("m^3/(s Pa)", 0.0, 1e-8, default=0.0, doc="across the piston")

    def check(self) -> str | None:
        """What does not fit together (None if all does)."""
        if self.tank_pressure >= self.supply_pressure:
            return "key 'tank_pressure': must be below the supply pressure"
        return None

    @property
    def rotary(self) -> bool:
        """The actuator moves linearly."""
        return False

    @property
    def current_per_acceleration(self) -> float:
        """No current: a valve's command needs no acceleration feedforward (0)."""
        return 0.0

    @property
    def orifice(self) -> float:
        """K, m^3/s per sqrt(Pa) at full opening."""
        return self.valve_rated_flow / math.sqrt(self.valve_rated_drop)

    def pack(self) -> np.ndarray:
        """The packed plant block (``friction.NPLANT`` floats)."""
        p = np.zeros(fr.NPLANT)
        for slot, value in self.friction_slots().items():
            p[slot] = value
        p[fr.P_INV_MASS] = 1.0 / self.mass
        p[fr.P_IMAX] = 1.0  # the valve's command is its opening, at most the rated one
        p[fr.P_MOTOR_PER_TABLE] = 1.0
        p[P_AA], p[P_AB], p[P_HALF] = self.area_a, self.area_b, 0.5 * self.stroke
        p[P_VA0], p[P_VB0] = self.dead_volume_a, self.dead_volume_b
        p[P_BETA], p[P_PS], p[P_PT] = self.bulk_modulus, self.supply_pressure, self.tank_pressure
        p[P_K] = self.orifice
        p[P_WV], p[P_ZV] = 2.0 * math.pi * self.valve_bandwidth_hz, self.valve_damping
        p[P_LEAK] = self.leakage
        return p

    def linear_limit(self) -> Cylinder:
        """Without Coulomb and Stribeck friction (the orifice law is linearised about the
        operating point by :meth:`state_space`)."""
        return dataclasses.replace(self, friction_coulomb=0.0, friction_stribeck=0.0)

    def volumes(self, position: float) -> tuple[float, float]:
        """The chamber volumes with the piston at ``position`` from mid-stroke, m^3."""
        half = 0.5 * self.stroke
        return (
            self.dead_volume_a + self.area_a * (half + position),
            self.dead_volume_b + self.area_b * (half - position),
        )

    def natural_frequency(self, position: float = 0.0) -> float:
        """The piston's ring with the valve closed, rad/s (no leakage or friction)."""
        va, vb = self.volumes(position)
        stiffness = self.bulk_modulus * (self.area_a**2 / va + self.area_b**2 / vb)
        return math.sqrt(stiffness / self.mass)

    def softest_position(self) -> float:
        """Where along the stroke the oil columns are softest, m from mid-stroke: the
        piston position of the lowest natural frequency. The stiffness
        ``bulk_modulus (area_a^2/V_a + area_b^2/V_b)`` is convex in the position, least
        where ``V_a/V_b = (area_a/area_b)^(3/2)`` (mid-stroke for equal areas and dead
        volumes; towards the extended end for a single rod), clamped to the stroke."""
        half = 0.5 * self.stroke
        ratio = (self.area_a / self.area_b) ** 1.5
        position = (
            ratio * (self.dead_volume_b + self.area_b * half)
            - self.dead_volume_a
            - self.area_a * half
        ) / (self.area_a + ratio * self.area_b)
        return min(max(position, -half), half)

    def resonance(self) -> tuple[float]:
        """The hydraulic natural frequency at mid-stroke, rad/s (as the ball screw's
        ``resonance``: what a chirp must pass to show the oil's stiffness)."""
        return (self.natural_frequency(0.0),)

    def operating_pressures(self, velocity: float, direction: int = 1) -> tuple[float, float]:
        """The chamber pressures (Pa) moving steadily at ``velocity`` (m/s; at rest: in
        the limit of a slow move in ``direction``, +1 extending, -1 retracting), leakage
        left out: the flows' ratio fixes the drops' ratio, the force the rest."""
        ps, pt = self.supply_pressure, self.tank_pressure
        r2 = (self.area_a / self.area_b) ** 2
        force = self.friction_force(velocity)
        aa, ab = self.area_a, self.area_b
        if (velocity > 0.0) or (velocity == 0.0 and direction >= 0):  # ps -> A, B -> tank
            pb = (aa * (ps + r2 * pt) - force) / (r2 * aa + ab)
            return ps - r2 * (pb - pt), pb
        pb = (aa * (pt + r2 * ps) - force) / (r2 * aa + ab)  # ps -> B, A -> tank
        return pt + r2 * (ps - pb), pb

    def steady_state(
        self, velocity: float, table_position: float, direction: int = 1
    ) -> tuple[np.ndarray, int]:
        """The state moving steadily at ``velocity`` (m/s) at ``table_position`` (m from
        mid-stroke): the pressures of :meth:`operating_pressures`, the spool opened for
        the piston's flow.

        Returns
        -------
        state : ndarray, shape (friction.NPSTATE,)
        mode : int
        """
        mode = self.start_mode(velocity)
        pa, pb = self.operating_pressures(velocity, direction)
        s = np.zeros(fr.NPSTATE)
        s[S_X], s[S_V] = table_position, velocity if mode != 0 else 0.0
        s[S_PA], s[S_PB] = pa, pb
        drop = self.supply_pressure - pa if velocity >= 0.0 else pa - self.tank_pressure
        s[S_XV] = self.area_a * s[S_V] / (self.orifice * math.sqrt(max(drop, 0.0)) or 1.0)
        return s, mode

    def rated_velocity(self, direction: int = 1) -> float:
        """The piston's velocity per unit opening at rest, m/s (the flow gain over the
        area, at the pressures of a slow move in ``direction``)."""
        pa, _ = self.operating_pressures(0.0, direction)
        drop = self.supply_pressure - pa if direction >= 0 else pa - self.tank_pressure
        return self.orifice * math.sqrt(drop) / self.area_a

    def state_space(self, position: float = 0.0, direction: int = 1):
        """The state space linearised at rest at ``position`` (m from mid-stroke), in the
        limit of a slow move in ``direction`` (+1 extending, -1 retracting): the flow
        gains of the edges that open, no pressure-flow coefficient (the spool closed).

        Returns
        -------
        A : ndarray, shape (6, 6)
        B : ndarray, shape (6, 1)
            From the valve's command (1 = rated opening).
        C : ndarray, shape (2, 6)
            Rows: the piston position, and again (what a feedback reads).
        """
        pa, pb = self.operating_pressures(0.0, direction)
        k, ps, pt = self.orifice, self.supply_pressure, self.tank_pressure
        gain_a = k * math.sqrt(ps - pa if direction >= 0 else pa - pt)
        gain_b = k * math.sqrt(pb - pt if direction >= 0 else ps - pb)
        va, vb = self.volumes(position)
        beta, aa, ab, leak = self.bulk_modulus, self.area_a, self.area_b, self.leakage
        wv = 2.0 * math.pi * self.valve_bandwidth_hz
        A = np.zeros((6, 6))
        A[S_X, S_V] = 1.0
        A[S_V, S_V] = -self.friction_viscous / self.mass
        A[S_V, S_PA], A[S_V, S_PB] = aa / self.mass, -ab / self.mass
        A[S_PA] = beta / va * np.array([0.0, -aa, -leak, leak, gain_a, 0.0])
        A[S_PB] = beta / vb * np.array([0.0, ab, leak, -leak, -gain_b, 0.0])
        A[S_XV, S_WV] = 1.0
        A[S_WV, S_XV], A[S_WV, S_WV] = -wv * wv, -2.0 * self.valve_damping * wv
        B = np.zeros((6, 1))
        B[S_WV, 0] = wv * wv
        C = np.zeros((2, 6))
        C[0, S_X], C[1, S_X] = 1.0, 1.0
        return A, B, C

    @property
    def neutral_modes(self) -> int:
        """Poles of the linearised plant at 0 that no position sees: a closed critically
        lapped spool holds a level of the chambers' pressures that pushes the piston no
        way (1, unless leakage across an unequal-area piston moves it)."""
        return 1 if self.leakage == 0.0 or self.area_a == self.area_b else 0

    def integration_rate(self) -> float:
        """The fastest rate of the linearised plant over the stroke, 1/s (the
        stiffest position: 5 % of the stroke from an end)."""
        rates = []
        for position in (-0.45 * self.stroke, 0.0, 0.45 * self.stroke):
            a = self.linear_limit().state_space(position)[0]
            rates.append(float(np.max(np.abs(np.linalg.eigvals(a)))))
        return max(rates)

    def motor_position(self, state: np.ndarray) -> float:
        """The position a feedback reads (m): the piston's."""
        return float(state[S_X])

    def current(self, state: np.ndarray) -> float:
        """The spool's opening (1 = rated), where a motor has its current."""
        return float(state[S_XV])
