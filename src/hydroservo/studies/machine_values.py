"""The machine values a study varies (uncertainty, sensitivity, perturbations, the tuner),
by key, for every kind of axis: the paper's servo
(:data:`hydroservo.model.machine.MACHINE_KEYS`, inch-lb-s) or an SI drive plant (its
contract's numeric values, SI).

:func:`value_keys` lists the keys of a machine, :func:`axis_value` reads one,
:func:`valid_range` gives its lowest allowed value, :func:`check_keys` refuses in one line
a key the machine's plant does not have (a paper key on a ball screw, ``k_axial`` on a
linear motor).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

from hydroservo.errors import InputError
from hydroservo.model import machine as paper
from hydroservo.model.axes import PLANTS, DriveAxis

__all__ = [
    "PLANT_KEYS",
    "ALL_KEYS",
    "value_keys",
    "axis_value",
    "valid_range",
    "check_keys",
    "plant_name",
]


def _numeric_fields(cls) -> dict[str, dataclasses.Field]:
    """A plant contract's number fields (not its choices or lists) by key."""
    return {
        f.name: f
        for f in dataclasses.fields(cls)
        if "choices" not in f.metadata and not f.metadata.get("items")
    }


# Each SI plant's values by plant name; every key any plant has; every key of any axis.
PLANT_KEYS: dict[str, tuple[str, ...]] = {
    name: tuple(_numeric_fields(cls)) for name, (cls, _) in PLANTS.items()
}
ALL_KEYS: tuple[str, ...] = tuple(
    dict.fromkeys((*paper.MACHINE_KEYS, *(k for keys in PLANT_KEYS.values() for k in keys)))
)


def plant_name(machine) -> str:
    """The machine's plant: ``"paper"`` or an SI plant's name (x axis's: both axes share
    one kind, see ``Machine.from_mapping``)."""
    axis = machine.x
    return axis.plant_name if isinstance(axis, DriveAxis) else "paper"


def value_keys(machine) -> tuple[str, ...]:
    """The keys of the machine's values a study may vary: the paper's ``MACHINE_KEYS``, or
    its SI plant's numeric values."""
    return PLANT_KEYS[machine.x.plant_name] if machine.drive else paper.MACHINE_KEYS


def axis_value(axis, key: str) -> float:
    """One machine value of an axis by key (an SI drive's from its plant)."""
    return float(getattr(axis.plant if isinstance(axis, DriveAxis) else axis, key))


def valid_range(key: str, machine=None) -> tuple[float, bool]:
    """The lowest value ``key`` may take and whether that value is allowed itself (the
    paper's machine-file rule, or the SI plant contract's lower bound).

    Parameters
    ----------
    key : str
        A key of :data:`ALL_KEYS`.
    machine : Machine, optional
        Whose plant the key is of (default: the paper's servo, then any SI plant).
    """
    if machine is None or not machine.drive:
        if key in paper.MACHINE_KEYS:
            return paper.valid_range(key)
        names = tuple(PLANTS)
    else:
        names = (machine.x.plant_name,)
    for name in names:
        field = _numeric_fields(PLANTS[name][0]).get(key)
        if field is not None:
            return float(field.metadata["low"]), not field.metadata["low_open"]
    return -math.inf, True


def check_keys(machine, keys: Iterable[str], where: str) -> None:
    """Refuse (one InputError line naming ``where``) a key the machine's axes do not have.

    Raises
    ------
    InputError
        A paper key on an SI plant, a plant's key on another plant or on the paper's servo.
    """
    known = value_keys(machine)
    for key in keys:
        if key not in known:
            plant = plant_name(machine)
            what = "the paper's servo" if plant == "paper" else f"plant {plant}"
            raise InputError(
                f"{where}: key '{key}' is not a value of {what} of machine {machine.name} "
                f"(its values: {', '.join(known)})"
            )


# --- a design's values, for the paper's servo or an SI drive's controllers -------------
# A drive controller's sampling periods are the drive's, not values to vary.
PERIOD_KEYS = ("cycle_position", "cycle_velocity", "servo_period", "cycle")  # p_ff: "cycle"


def design_keys(design) -> tuple[str, ...]:
    """The keys of a design's values a study may vary: the paper's ``DESIGN_KEYS``, or an
    SI drive controller's numeric values but its sampling periods."""
    from hydroservo.model.design import DESIGN_KEYS, Design

    if isinstance(design, Design):
        return DESIGN_KEYS
    return tuple(k for k in _numeric_fields(type(design.x)) if k not in PERIOD_KEYS)


def design_value(design, key: str) -> float:
    """A design's value by key (an SI drive design's: its x axis's controller's)."""
    from hydroservo.model.design import Design

    return float(getattr(design if isinstance(design, Design) else design.x, key))


def scaled_design(design, key: str, factor: float):
    """The design with value ``key`` times ``factor`` (an SI drive design's on each axis,
    checked against the controller's range)."""
    from hydroservo.model.axes import DriveDesign
    from hydroservo.model.contracts import replace_checked
    from hydroservo.model.design import Design

    if isinstance(design, Design):
        return design.model_copy(update={key: getattr(design, key) * factor})
    what = f"controller {design.controller}"
    x, y = (
        replace_checked(c, {key: getattr(c, key) * factor}, "design", what) for c in design.axes
    )
    return DriveDesign(design.controller, x, y)


def design_from_dict(values: dict):
    """A design a result's JSON gives back: the paper's Design, or (an SI drive
    controller's values, which need their machine to be a design) the mapping itself."""
    from hydroservo.model.design import Design

    return Design(**values) if "K1" in values else dict(values)
