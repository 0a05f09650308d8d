"""The layout of a drive axis's packed parameters and state for the compiled drive kernel
(:mod:`~hydroservo.model.kernels.drive`): the plant's block, the controller's, the common
slots; the plant's state, the controller's memory. Plain numbers (no numba): the machine
and its designs pack themselves without compiling anything."""

from __future__ import annotations

from hydroservo.model.controllers import cascade
from hydroservo.model.plants import friction

__all__ = ["NPAR", "NSTATE", "NPS", "NCONTROLLER", "NCSTATE", "K_UNIT", "K_CYCLE", "K_RATIO"]

NCONTROLLER = cascade.NCONTROLLER  # every controller's block has this many slots
NCSTATE = cascade.NCSTATE  # and its memory this many
NPLANT = friction.NPLANT
NPS = friction.NPSTATE
# The common slots after the controller's block: the contour's length unit in m, the
# controller's cycle (s) and position cycles per velocity cycle, the kinds.
K_UNIT, K_CYCLE, K_RATIO, K_PLANT, K_CONTROLLER = range(
    NPLANT + NCONTROLLER, NPLANT + NCONTROLLER + 5
)
NPAR = NPLANT + NCONTROLLER + 8
NSTATE = NPS + NCSTATE
