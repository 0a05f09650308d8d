"""The layout of a drive axis's packed parameters and state for the compiled drive kernel
(:mod:`~hydroservo.model.kernels.drive`): the plant's block, the controller's, the common
slots; the plant's state, the controller's memory. Plain numbers (no numba): the machine
and its designs pack themselves without compiling anything."""

from __future__ import annotations

from hydroservo.model.controllers import cascade
from hydroservo.model.plants import friction

__all__ = [
    "NPAR",
    "NSTATE",
    "NPS",
    "NCONTROLLER",
    "NCSTATE",
    "K_UNIT",
    "K_CYCLE",
    "K_RATIO",
    "K_COMPENSATION",
    "NCOMPENSATION",
]

NCONTROLLER = cascade.NCONTROLLER  # every controller's block has this many slots
NCSTATE = cascade.NCSTATE  # and its memory this many
NPLANT = friction.NPLANT
NPS = friction.NPSTATE
# The common slots after the controller's block: the contour's length unit in m, the
# controller's cycle (s) and position cycles per velocity cycle, the kinds.
K_UNIT, K_CYCLE, K_RATIO, K_PLANT, K_CONTROLLER = range(
    NPLANT + NCONTROLLER, NPLANT + NCONTROLLER + 5
)
# Then the compensations (``model.axes.DriveCompensation``, all 0 = off): the backlash
# compensation (m) and its ramp (s), the quadrant pulse's gain (s), time constant (s),
# hold (s) and height limit (m/s), cross-coupling's gains (1, 1/s), and 1.0 where the
# position loop reads the motor (the backlash offset then goes to its set point).
K_COMPENSATION = NPLANT + NCONTROLLER + 5
(
    K_BACKLASH,
    K_BACKLASH_RAMP,
    K_QGAIN,
    K_QTAU,
    K_QHOLD,
    K_QMAX,
    K_CCC,
    K_CCC_I,
    K_AT_MOTOR,
) = range(K_COMPENSATION, K_COMPENSATION + 9)
NCOMPENSATION = 8  # the values a design gives (K_AT_MOTOR is the controller's)
NPAR = K_COMPENSATION + 9
NSTATE = NPS + NCSTATE
