"""The compensations every drive controller (cascade, PID, P + feedforward) takes, as the
paper's controller takes its own (docs/model.md section 12): backlash compensation,
quadrant (friction) compensation and cross-coupled contour control, in SI, all 0 = off.

They are design keys (a design file, ``--set``), the same on both axes, packed into the
drive kernel's common slots (``drive_layout.K_BACKLASH`` ..) and computed at each
controller cycle (:func:`hydroservo.model.kernels.drive._compensation`):

* **backlash compensation** (``backlash_m``, ``backlash_ramp_s``): at each reversal of
  the axis's command an offset of +-``backlash_m``/2 (by the command's direction),
  moved over ``backlash_ramp_s`` (within one cycle at least), is added to the position
  set point, as a CNC adds it (LinuxCNC's BACKLASH, Siemens' MD32450), where the
  position loop reads the motor (``position_feedback = "motor"``): the motor is moved
  across the gap the table lags it by. Where the loop reads the table (a linear scale)
  an offset would move the table itself; the offset's rate goes to the speed set point
  instead, turning the motor across the gap without the position loop seeing it (as
  in the paper's servo, whose loop is closed at the load).
* **quadrant compensation** (``quadrant_gain_s``, ``quadrant_tau_s``,
  ``quadrant_hold_s``, ``quadrant_max_m_per_s``): the paper's pulse, of height
  ``quadrant_gain_s`` times the command's filtered acceleration (at most
  ``quadrant_max_m_per_s``; 0: no limit), held ``quadrant_hold_s`` after the reversal,
  then decaying with ``quadrant_tau_s``, a speed (m/s) added to the speed set point:
  the cascade's (Siemens' quadrant error compensation), the PID's output through its
  velocity gain ``D``, the cylinder's valve command (its opening is a speed).
* **cross-coupling** (``ccc_gain``, ``ccc_integral_per_s``): the contour error, from the
  tool to the nearest point of the command's polyline, fed back to both axes' position
  set points along the path's normal through a PI (Koren), as the paper's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydroservo.model.contracts import parameter

__all__ = ["DriveCompensation", "COMPENSATION_OPTIONS"]

# The keys each option of ``optimize --compensations`` tunes on a drive.
COMPENSATION_OPTIONS = {
    "backlash": ("backlash_m",),
    "quadrant": ("quadrant_gain_s", "quadrant_tau_s", "quadrant_hold_s", "quadrant_max_m_per_s"),
    "ccc": ("ccc_gain", "ccc_integral_per_s"),
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class DriveCompensation:
    """A drive design's compensations (SI, all 0 = off), see the module docstring."""

    backlash_m: float = parameter("m", 0.0, 1e-3, default=0.0, doc="backlash compensation")
    backlash_ramp_s: float = parameter(
        "s", 0.0, 10.0, default=0.0, doc="the backlash offset's ramp (0: one cycle)"
    )
    quadrant_gain_s: float = parameter(
        "s", 0.0, 100.0, default=0.0, doc="quadrant pulse per command acceleration"
    )
    quadrant_tau_s: float = parameter("s", 0.0, 10.0, default=0.0, doc="quadrant pulse decay")
    quadrant_hold_s: float = parameter("s", 0.0, 10.0, default=0.0, doc="quadrant pulse hold")
    quadrant_max_m_per_s: float = parameter(
        "m/s", 0.0, 10.0, default=0.0, doc="quadrant pulse height limit (0: none)"
    )
    ccc_gain: float = parameter("1", 0.0, 100.0, default=0.0, doc="cross-coupling gain")
    ccc_integral_per_s: float = parameter(
        "1/s", 0.0, 1e4, default=0.0, doc="cross-coupling integral gain"
    )

    def check(self) -> str | None:
        """What does not fit together (None if all does)."""
        if self.quadrant_gain_s > 0.0 and self.quadrant_tau_s <= 0.0:
            return "key 'quadrant_gain_s': > 0 needs a quadrant_tau_s > 0 (the pulse's width)"
        return None

    def on(self) -> dict[str, float]:
        """The keys that are on (non-zero), with their values."""
        return {
            f.name: float(getattr(self, f.name))
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != 0.0
        }

    def pack(self) -> np.ndarray:
        """The values in the order of the kernel's slots (``drive_layout.K_BACKLASH`` ..)."""
        return np.array([getattr(self, f.name) for f in dataclasses.fields(self)])
