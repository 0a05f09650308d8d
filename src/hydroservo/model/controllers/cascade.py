"""The cascade controller of industrial CNC drives: a P position loop, a PI velocity loop,
velocity and acceleration feedforward, an optional speed-set-point filter and notch
filters, each loop sampled at its cycle.

Every ``cycle_position`` (a whole number of velocity cycles, from t = 0) the position
loop reads the command ``xc`` and the measured position ``xm`` (the table's, a linear
scale, or the motor's through the screw, ``position_feedback``) and computes::

    v_ff = (xc - xc_last)/cycle_position,   a_ff = (v_ff - v_ff_last)/cycle_position
    v_set = Kv (xc - xm) + ff_velocity v_ff      (m/s)
    i_ff  = ff_accel a_ff * (current per m/s^2 of the rigid axis)

Every ``cycle_velocity`` the velocity loop reads the motor position, takes its speed as
the difference over one cycle (an encoder), filters the set point (first order,
``setpoint_filter_s``; 0 = off) and computes the current set point::

    e = w_set_filtered - w,   integral += cycle_velocity e
    i = Kp (e + integral/Tn) + i_ff      -> notch filters -> the current loop

(in rad/s of the motor for a rotary motor, m/s for a linear one; the integral holds while
the current limit is reached and e drives further into it). Each loop's output takes
effect one of its cycles after its sample (the computation's delay), and is held over
the cycle: with the hold, one and a half cycles of dead time per loop.

A notch filter (``notch_hz``, ``notch_width_hz`` its -3 dB width, ``notch_depth_db``) is
the continuous ``(s^2 + 2 z w s + w^2)/(s^2 + 2 d w s + w^2)`` (``d = width/(2 f)``,
``z = d 10^(-depth/20)``) made discrete by the bilinear transform prewarped at its
frequency (:func:`notch_coefficients`), so its depth sits exactly at ``notch_hz``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.model.contracts import choice, parameter
from hydroservo.model.plants import friction as fr

__all__ = ["Cascade", "notch_coefficients", "NCONTROLLER", "NCSTATE", "MAX_NOTCHES"]

KIND = 1  # the controller's kind in the compiled drive kernel
MAX_NOTCHES = 2
NCONTROLLER = 32  # the packed controller block, after the plant's (``friction.NPLANT``)
_C = fr.NPLANT
(
    C_KV,
    C_KP,
    C_INV_TN,
    C_FFV,
    C_FFA,  # A per m/s^2 of commanded acceleration: ff_accel times the rigid axis's
    C_TV,
    C_TP,
    C_RATIO,  # velocity cycles per position cycle
    C_MOTOR_FEEDBACK,  # 1.0: position measured at the motor
    C_VEL_GAIN,  # motor units per m of table travel
    C_AF,  # the set-point filter's coefficient per velocity cycle (1: off)
    C_NOTCHES,
) = range(_C, _C + 12)
C_NOTCH0 = _C + 12  # 5 coefficients per notch: b0, b1, b2, a1, a2

# The controller's state (a row of the kernel's controller memory).
(
    X_XCP,  # the command at the last position sample, m
    X_VFFP,  # the velocity feedforward then, m/s
    X_VSET,  # the active velocity set point, m/s
    X_VSN,  # the next one (computed, not yet in effect)
    X_IFF,  # the active acceleration feedforward, A
    X_IFN,  # the next one
    X_PP,  # the motor position at the last velocity sample
    X_INT,  # the velocity loop's integral, motor units
    X_WF,  # the filtered speed set point, motor units/s
    X_IA,  # the current set point in effect, A
    X_IN,  # the next one
) = range(11)
X_NOTCH0 = 11  # 2 states per notch
NCSTATE = X_NOTCH0 + 2 * MAX_NOTCHES


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cascade:
    """The cascade controller's parameters (SI), see the module docstring."""

    # The registry's declarations every controller makes (hydroservo.model.axes): its
    # sampling periods (the drive's settings: not fitted, varied or tuned), the loop gains
    # ``optimize`` and ``compare`` tune by default, and the fraction of the ideal velocity
    # feedforward that ``anticipate --method feedforward`` tunes (None: none such).
    PERIODS = ("cycle_position", "cycle_velocity")
    LOOP_GAINS = ("Kv", "Kp", "Tn")
    FEEDFORWARD = "ff_velocity"
    POSITION_GAIN = "Kv"  # its steady following lag is about 1/Kv

    Kv: float = parameter("1/s", 0.0, 1e4, low_open=True, doc="position-loop gain")
    Kp: float = parameter(
        "A s/rad (rotary), A s/m (linear)", 0.0, 1e7, low_open=True, doc="velocity-loop gain"
    )
    Tn: float = parameter(
        "s", 0.0, 100.0, low_open=True, off_inf=True, doc="velocity-loop integral time"
    )
    ff_velocity: float = parameter("1", 0.0, 2.0, default=0.0, doc="velocity feedforward")
    ff_accel: float = parameter("1", 0.0, 2.0, default=0.0, doc="acceleration feedforward")
    setpoint_filter_s: float = parameter(
        "s", 0.0, 1.0, default=0.0, doc="speed-set-point filter time constant (0 = off)"
    )
    notch_hz: tuple = parameter("Hz", 0.0, 1e5, items=MAX_NOTCHES, low_open=True, doc="notches")
    notch_width_hz: tuple = parameter(
        "Hz", 0.0, 1e5, items=MAX_NOTCHES, low_open=True, doc="notch -3 dB widths"
    )
    notch_depth_db: tuple = parameter("dB", 0.0, 200.0, items=MAX_NOTCHES, doc="notch depths")
    cycle_position: float = parameter(
        "s", 0.0, 0.1, default=125e-6, low_open=True, doc="position-loop cycle"
    )
    cycle_velocity: float = parameter(
        "s", 0.0, 0.1, default=125e-6, low_open=True, doc="velocity-loop cycle"
    )
    position_feedback: str = choice(("table", "motor"), "table", "where the position is read")

    def check(self) -> str | None:
        """What does not fit together (None if all does)."""
        n = len(self.notch_hz)
        if len(self.notch_width_hz) != n or len(self.notch_depth_db) != n:
            return (
                "keys 'notch_hz', 'notch_width_hz', 'notch_depth_db': give as many widths "
                f"and depths as notches ({n})"
            )
        nyquist = 0.5 / self.cycle_velocity
        for f, width in zip(self.notch_hz, self.notch_width_hz):
            if f >= nyquist:
                return (
                    f"key 'notch_hz': {f:g} Hz is not below the velocity loop's Nyquist "
                    f"frequency {nyquist:g} Hz"
                )
            if width >= 2.0 * f:
                return f"key 'notch_width_hz': {width:g} Hz is not below twice its notch {f:g} Hz"
        ratio = self.cycle_position / self.cycle_velocity
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            return (
                f"key 'cycle_position': {self.cycle_position:g} s is not a whole number of "
                f"velocity cycles ({self.cycle_velocity:g} s)"
            )
        return None

    @property
    def ratio(self) -> int:
        """Velocity cycles per position cycle."""
        return round(self.cycle_position / self.cycle_velocity)

    def pack(self, plant) -> np.ndarray:
        """The packed controller block (``NCONTROLLER`` floats) for ``plant``."""
        c = np.zeros(NCONTROLLER)
        c[C_KV - _C], c[C_KP - _C] = self.Kv, self.Kp
        c[C_INV_TN - _C] = 0.0 if math.isinf(self.Tn) else 1.0 / self.Tn
        c[C_FFV - _C] = self.ff_velocity
        c[C_FFA - _C] = self.ff_accel * plant.current_per_acceleration
        c[C_TV - _C] = self.cycle_velocity
        c[C_TP - _C] = self.ratio * self.cycle_velocity
        c[C_RATIO - _C] = self.ratio
        c[C_MOTOR_FEEDBACK - _C] = 1.0 if self.position_feedback == "motor" else 0.0
        c[C_VEL_GAIN - _C] = motor_per_table(plant)
        c[C_AF - _C] = self.setpoint_coefficient
        c[C_NOTCHES - _C] = len(self.notch_hz)
        for k, values in enumerate(zip(self.notch_hz, self.notch_width_hz, self.notch_depth_db)):
            start = C_NOTCH0 - _C + 5 * k
            c[start : start + 5] = notch_coefficients(*values, self.cycle_velocity)
        return c

    @property
    def setpoint_coefficient(self) -> float:
        """The set-point filter's step per velocity cycle (1: no filter)."""
        if self.setpoint_filter_s <= 0.0:
            return 1.0
        return -math.expm1(-self.cycle_velocity / self.setpoint_filter_s)

    def notches(self) -> list[tuple[float, float, float, float, float]]:
        """Each notch's discrete coefficients ``(b0, b1, b2, a1, a2)``."""
        return [
            notch_coefficients(f, w, d, self.cycle_velocity)
            for f, w, d in zip(self.notch_hz, self.notch_width_hz, self.notch_depth_db)
        ]

    def steady_memory(self, plant, velocity: float, command: float):
        """The controller and plant following a ramp at ``velocity`` (m/s) since long,
        the command at ``command`` (m) now, at a position sample.

        Returns
        -------
        memory : ndarray, shape (NCSTATE,)
        state : ndarray, shape (friction.NPSTATE,)
            The plant's state (its table lagging by the steady following error).
        mode : int
            The friction mode.
        """
        gain = motor_per_table(plant)
        probe, _ = plant.steady_state(velocity, 0.0)
        current = plant.current(probe)
        if math.isinf(self.Tn):
            speed_error, integral = current / self.Kp, 0.0
        else:
            speed_error, integral = 0.0, current * self.Tn / self.Kp
        speed_set = velocity * gain + speed_error
        lag = (speed_set / gain - self.ff_velocity * velocity) / self.Kv
        offset = self.measured(plant, probe)  # measured position - table position
        state, mode = plant.steady_state(velocity, command - lag - offset)
        tp = self.ratio * self.cycle_velocity
        m = np.zeros(NCSTATE)
        m[X_XCP], m[X_VFFP] = command - velocity * tp, velocity
        m[X_VSET] = m[X_VSN] = speed_set / gain
        m[X_PP] = plant.motor_position(state) - velocity * gain * self.cycle_velocity
        m[X_INT], m[X_WF] = integral, speed_set
        m[X_IA] = m[X_IN] = current
        for k, (_b0, b1, b2, a1, a2) in enumerate(self.notches()):
            m[X_NOTCH0 + 2 * k + 1] = (b2 - a2) * current
            m[X_NOTCH0 + 2 * k] = (b1 - a1 + b2 - a2) * current
        return m, state, mode

    def measured(self, plant, state) -> float:
        """The position the loop reads (m): the table's or the motor's through the screw."""
        return measured_position(plant, state, self.position_feedback)


def measured_position(plant, state, feedback: str) -> float:
    """The position a loop reads (m) with ``feedback`` "table" (the table's) or "motor"
    (the motor's through the screw)."""
    if feedback == "motor":
        return plant.motor_position(state) / motor_per_table(plant)
    return float(state[fr.S_X])


def motor_per_table(plant) -> float:
    """Motor units (rad or m) per m of table travel."""
    return 1.0 / plant.radius if plant.rotary else 1.0


def notch_coefficients(f0: float, width: float, depth_db: float, period: float):
    """A notch's discrete coefficients ``(b0, b1, b2, a1, a2)`` (bilinear, prewarped).

    Parameters
    ----------
    f0, width : float
        Centre frequency and -3 dB width, Hz.
    depth_db : float
        Attenuation at ``f0``, dB.
    period : float
        Sampling period, s.
    """
    w0 = 2.0 * math.pi * f0
    zp = width / (2.0 * f0)
    zz = zp * 10.0 ** (-depth_db / 20.0)
    k = w0 / math.tan(0.5 * w0 * period)
    a0 = k * k + 2.0 * zp * w0 * k + w0 * w0
    b0 = (k * k + 2.0 * zz * w0 * k + w0 * w0) / a0
    b1 = 2.0 * (w0 * w0 - k * k) / a0
    b2 = (k * k - 2.0 * zz * w0 * k + w0 * w0) / a0
    a1 = b1  # the same: 2 (w0^2 - k^2)/a0
    a2 = (k * k - 2.0 * zp * w0 * k + w0 * w0) / a0
    return b0, b1, b2, a1, a2
