"""The valve-controlled cylinder's controller: position P with velocity feedforward and an
optional load-pressure feedback (delta-p damping), sampled every ``cycle``.

At each cycle (from t = 0) it reads the command ``xc`` and the piston's position ``x``
and its chambers' load pressure ``p_L = p_a - (area_b/area_a) p_b``, and sets the valve's
command (1 = its rated opening)::

    v_ff = (xc - xc_last)/cycle
    u = (Kv (xc - x) + ff_velocity v_ff)/v_rated - pressure_gain p_L,hp

``v_rated`` the piston's velocity per unit opening at rest, extending
(``Cylinder.rated_velocity``), so that ``Kv`` (1/s) is the position loop's velocity gain
and ``ff_velocity = 1`` the ideal feedforward of a slow extension. ``p_L,hp`` is the load
pressure high-passed with the time constant ``pressure_filter_s`` (0: the pressure
itself, a static feedback). As the cascade's loops, its output takes effect one cycle
after its sample and is held over the cycle.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import parameter
from hydroservo.model.controllers import cascade
from hydroservo.model.plants import friction as fr

__all__ = ["PFF", "KIND"]

KIND = 3  # the controller's kind in the compiled drive kernel
_C = fr.NPLANT
C_KV, C_FFV, C_PG, C_AF, C_STATIC, C_T, C_INV_VR, C_RB = range(_C, _C + 8)
X_XCP, X_LP, X_NEXT = range(3)
X_HELD = cascade.X_IA


@dataclasses.dataclass(frozen=True, kw_only=True)
class PFF:
    """The cylinder's P + feedforward controller (SI), see the module docstring."""

    # The registry's declarations (see Cascade's): the position gain and the delta-p
    # damping's gain are the loop's.
    PERIODS = ("cycle",)
    LOOP_GAINS = ("Kv", "pressure_gain")
    FEEDFORWARD = "ff_velocity"
    POSITION_GAIN = "Kv"  # its steady following lag is about 1/Kv

    Kv: float = parameter("1/s", 0.0, 1e4, low_open=True, doc="position-loop gain")
    ff_velocity: float = parameter("1", 0.0, 2.0, default=0.0, doc="velocity feedforward")
    pressure_gain: float = parameter(
        "1/Pa", 0.0, 1e-3, default=0.0, doc="valve opening per Pa of load pressure"
    )
    pressure_filter_s: float = parameter(
        "s", 0.0, 10.0, default=0.0, doc="high-pass of the pressure feedback (0: static)"
    )
    cycle: float = parameter("s", 0.0, 0.1, default=1e-3, low_open=True, doc="sample period")

    @property
    def cycle_velocity(self) -> float:
        """Its one cycle, s (the kernel's controller cycle)."""
        return self.cycle

    @property
    def ratio(self) -> int:
        """Cycles per position cycle: 1."""
        return 1

    @property
    def filter_coefficient(self) -> float:
        """The pressure high-pass's low-pass step per cycle (0: static feedback)."""
        if self.pressure_filter_s <= 0.0:
            return 0.0
        return -math.expm1(-self.cycle / self.pressure_filter_s)

    def pack(self, plant) -> np.ndarray:
        """The packed controller block (``cascade.NCONTROLLER`` floats) for ``plant``."""
        c = np.zeros(cascade.NCONTROLLER)
        c[C_KV - _C], c[C_FFV - _C], c[C_PG - _C] = self.Kv, self.ff_velocity, self.pressure_gain
        c[C_AF - _C] = self.filter_coefficient
        c[C_STATIC - _C] = 1.0 if self.pressure_filter_s <= 0.0 else 0.0
        c[C_T - _C] = self.cycle
        c[C_INV_VR - _C] = 1.0 / plant.rated_velocity(1)
        c[C_RB - _C] = plant.area_b / plant.area_a
        return c

    def steady_memory(self, plant, velocity: float, command: float):
        """The controller and cylinder moving steadily at ``velocity`` (m/s), the command
        at ``command`` (m from mid-stroke) now.

        Returns
        -------
        memory, state, mode
        """
        probe, _ = plant.steady_state(velocity, 0.0)
        opening = plant.current(probe)
        load = probe[2] - plant.area_b / plant.area_a * probe[3]
        feedback = load if self.pressure_filter_s <= 0.0 else 0.0
        rated = plant.rated_velocity(1)
        lag = (opening + self.pressure_gain * feedback) * rated - self.ff_velocity * velocity
        lag /= self.Kv
        state, mode = plant.steady_state(velocity, command - lag)
        m = np.zeros(cascade.NCSTATE)
        m[X_XCP] = command - velocity * self.cycle
        m[X_LP] = load
        m[X_NEXT] = m[X_HELD] = opening
        return m, state, mode
