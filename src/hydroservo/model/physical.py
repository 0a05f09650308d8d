"""The physical ranges of machine and design values, where a physical range exists.

Most servo values (inertias, gains, volumes) have no natural upper bound and are only
required to be positive. Some are small by nature: a machine's geometric errors, its gear
backlash, a backlash compensation's offset, a feedforward's fraction of the ideal. A value
far outside what any machine has is a typing error (ppm for percent, inches for mils), and
a run with it would give an absurd index as though it meant something. Each bound below is
about a hundred times the worst a real machine shows, so no real machine is refused:

- ``scale_x_ppm``, ``scale_y_ppm``: within +-1e4 ppm. Linear scale errors are tens of
  ppm (steel grows 12 ppm/K); 1 % is a wrong lead screw.
- ``squareness_urad``: within +-1e4 urad (0.57 deg). Axes are square to tens of urad.
- ``cyclic_x_amplitude_in``, ``cyclic_y_amplitude_in``: at most 0.01 in. A lead screw's
  periodic error is about 1e-4 in.
- ``thetaD`` (half the gear backlash): at most pi rad. A gap of a whole turn meshes no
  teeth.
- ``backlash_in`` (the compensation's offset): at most 0.1 in. A machine's lost motion is
  thousandths of an inch (the paper's: 0.004 in).
- ``FF1``, ``FF2``: within +-10, fractions of the ideal feedforward (1: ideal).

The types below (``Annotated`` pydantic types) carry these bounds: a value outside is
refused with the key, the bound and the reason, in the one line ``files.validate`` makes.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, Field
from pydantic_core import PydanticCustomError

__all__ = [
    "BacklashCompensationIn",
    "CyclicAmplitudeIn",
    "FeedforwardFraction",
    "HalfBacklashRad",
    "ScalePpm",
    "SquarenessUrad",
    "BACKLASH_COMPENSATION_IN",
    "CYCLIC_AMPLITUDE_IN",
    "FEEDFORWARD_FRACTION",
    "HALF_BACKLASH_RAD",
    "SCALE_PPM",
    "SQUARENESS_URAD",
    "bounded",
]

SCALE_PPM = 1e4
SQUARENESS_URAD = 1e4
CYCLIC_AMPLITUDE_IN = 0.01
HALF_BACKLASH_RAD = math.pi
BACKLASH_COMPENSATION_IN = 0.1
FEEDFORWARD_FRACTION = 10.0


def _check(low: float, high: float, unit: str, why: str):
    message = f"not physical: allowed {low:g} to {high:g} {unit} ({why})"

    def check(value: float) -> float:
        if not low <= value <= high:
            raise PydanticCustomError("physical_range", message)
        return value

    return check


def bounded(low: float, high: float, unit: str, why: str, ge: float | None = None):
    """A strict finite number in [low, high] (``unit`` and ``why`` for the message);
    ``ge``: the type's own lower limit (a value below it is refused as before, e.g. a
    negative length), checked before the physical range."""
    return Annotated[
        float,
        Field(strict=True, allow_inf_nan=False, ge=ge),
        AfterValidator(_check(low, high, unit, why)),
    ]


ScalePpm = bounded(-SCALE_PPM, SCALE_PPM, "ppm", "linear scale errors are tens of ppm")
SquarenessUrad = bounded(
    -SQUARENESS_URAD, SQUARENESS_URAD, "urad", "axes are square to tens of urad"
)
CyclicAmplitudeIn = bounded(
    0.0, CYCLIC_AMPLITUDE_IN, "in", "a lead screw's periodic error is about 1e-4 in", ge=0
)
HalfBacklashRad = bounded(
    0.0, HALF_BACKLASH_RAD, "rad", "half the gear backlash: a gap of a turn meshes no teeth", ge=0
)
BacklashCompensationIn = bounded(
    0.0,
    BACKLASH_COMPENSATION_IN,
    "in",
    "a machine's lost motion is thousandths of an inch",
    ge=0,
)
FeedforwardFraction = bounded(
    -FEEDFORWARD_FRACTION,
    FEEDFORWARD_FRACTION,
    "of the ideal",
    "a feedforward is a fraction of the ideal, 1",
)
