"""LinuxCNC's PID (the HAL ``pid`` component) closing the position loop on the current
set point, once per servo period.

At each ``servo_period`` (from t = 0) it reads the command ``xc`` and the measured
position ``xm`` (the table's, or the motor's through the screw, ``position_feedback``)::

    e   = xc - xm, less the deadband (0 within +-deadband)
    e_i += e servo_period          (held while the output is at max_output and e drives
                                    it further, LinuxCNC's limit_state)
    e_d = (e - e_last)/servo_period
    c_d, c_dd, c_ddd: the command's first three backward differences
    i   = P e + I e_i + D e_d + FF0 xc + FF1 c_d + FF2 c_dd + FF3 c_ddd,
          clipped to +-max_output

and sets the current loop's set point ``i`` (A) at once (LinuxCNC reads the encoder,
computes and writes in one servo thread), held over the period. SI units: P in A/m, I in
A/(m s), D in A s/m, FF0 in A/m, FF1 in A s/m, FF2 in A s^2/m, FF3 in A s^3/m, the
deadband in m; ``max_output`` inf (the default) is LinuxCNC's 0: no limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import choice, parameter
from hydroservo.model.controllers import cascade
from hydroservo.model.plants import friction as fr

__all__ = ["Pid", "KIND"]

KIND = 2  # the controller's kind in the compiled drive kernel
_C = fr.NPLANT
(
    C_P,
    C_I,
    C_D,
    C_FF0,
    C_FF1,
    C_FF2,
    C_FF3,
    C_DEADBAND,
    C_MAX,
    C_PERIOD,
    C_MOTOR_FEEDBACK,
    C_TABLE_PER_MOTOR,
) = range(_C, _C + 12)

# The memory (a row of the kernel's controller memory, the held set point where the
# cascade's is, so the kernel reads either the same way).
X_E, X_INT, X_CMD, X_CMD_D, X_CMD_DD, X_LIMIT = range(6)
X_HELD = cascade.X_IA
assert X_HELD >= 6 and cascade.NCSTATE > X_HELD


@dataclasses.dataclass(frozen=True, kw_only=True)
class Pid:
    """LinuxCNC's PID on the current set point (SI), see the module docstring."""

    # The registry's declarations (see Cascade's): its feedforward is gains (FF1, FF2).
    PERIODS = ("servo_period",)
    LOOP_GAINS = ("P", "I", "D")
    FEEDFORWARD = None
    POSITION_GAIN = None  # none: a PID on the current lags by its gains and plant together

    P: float = parameter("A/m", 0.0, 1e9, doc="proportional gain")
    I: float = parameter("A/(m s)", 0.0, 1e12, default=0.0, doc="integral gain")
    D: float = parameter("A s/m", 0.0, 1e7, default=0.0, doc="derivative gain")
    FF0: float = parameter("A/m", 0.0, 1e9, default=0.0, doc="command feedforward")
    FF1: float = parameter("A s/m", 0.0, 1e7, default=0.0, doc="velocity feedforward")
    FF2: float = parameter("A s^2/m", 0.0, 1e5, default=0.0, doc="acceleration feedforward")
    FF3: float = parameter("A s^3/m", 0.0, 1e3, default=0.0, doc="jerk feedforward")
    deadband: float = parameter("m", 0.0, 1e-3, default=0.0, doc="error deadband")
    max_output: float = parameter(
        "A", 0.0, 1e4, default=math.inf, low_open=True, off_inf=True, doc="output limit"
    )
    servo_period: float = parameter(
        "s", 0.0, 0.1, default=1e-3, low_open=True, doc="servo thread period"
    )
    position_feedback: str = choice(("table", "motor"), "table", "where the position is read")

    @property
    def cycle_velocity(self) -> float:
        """Its one cycle, s (the kernel's controller cycle)."""
        return self.servo_period

    @property
    def ratio(self) -> int:
        """Cycles per position cycle: 1, every cycle closes the position loop."""
        return 1

    def pack(self, plant) -> np.ndarray:
        """The packed controller block (``cascade.NCONTROLLER`` floats) for ``plant``."""
        c = np.zeros(cascade.NCONTROLLER)
        values = (self.P, self.I, self.D, self.FF0, self.FF1, self.FF2, self.FF3)
        c[: len(values)] = values
        c[C_DEADBAND - _C], c[C_MAX - _C] = self.deadband, self.max_output
        c[C_PERIOD - _C] = self.servo_period
        c[C_MOTOR_FEEDBACK - _C] = 1.0 if self.position_feedback == "motor" else 0.0
        c[C_TABLE_PER_MOTOR - _C] = 1.0 / cascade.motor_per_table(plant)
        return c

    def steady_memory(self, plant, velocity: float, command: float):
        """The PID and plant following a ramp at ``velocity`` (m/s) since long, the
        command at ``command`` (m) now (see ``Cascade.steady_memory``).

        Returns
        -------
        memory, state, mode
        """
        probe, _ = plant.steady_state(velocity, 0.0)
        current = plant.current(probe)
        feedforward = self.FF0 * command + self.FF1 * velocity
        if self.I > 0.0:  # the integral holds the current: no error (within the deadband)
            error, integral = 0.0, (current - feedforward) / self.I
        elif self.P > 0.0:
            error, integral = (current - feedforward) / self.P, 0.0
        else:
            error, integral = 0.0, 0.0
        lag = error + math.copysign(self.deadband, error) if error != 0.0 else 0.0
        offset = cascade.measured_position(plant, probe, self.position_feedback)
        state, mode = plant.steady_state(velocity, command - lag - offset)
        m = np.zeros(cascade.NCSTATE)
        period = self.servo_period
        m[X_E], m[X_INT] = error, integral
        m[X_CMD], m[X_CMD_D] = command - velocity * period, velocity
        m[X_HELD] = current
        return m, state, mode
