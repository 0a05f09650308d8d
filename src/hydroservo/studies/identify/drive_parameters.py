"""The values an identification can fit on an SI drive axis: its plant's and its
controller's (:mod:`hydroservo.model.axes`).

A drive axis's fittable keys are the numbers of its plant's contract (``mass``,
``k_axial``, ``friction_coulomb``, ``J_motor`` of a ball screw, ...) and of its
controller's (``Kv``, ``Kp``, ``Tn`` of the cascade, ...), each within the physical range
its contract declares (:mod:`hydroservo.model.contracts`). The sampling periods are the
drive's settings, not fitted; lists (notches) and choices (``position_feedback``) are not
numbers to fit. A fitted plant value is set on the machine's axis; a fitted controller
value on the axis's controller start (the machine file's controller values), which every
experiment's design then takes in place of its own (the value the drive really ran with,
unknown to the design: :class:`~hydroservo.studies.identify.drive_model.DriveExperiment`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

from hydroservo.errors import InputError
from hydroservo.model.axes import CONTROLLERS, PLANTS
from hydroservo.model.machine import Machine

__all__ = [
    "PLANT",
    "CONTROLLER",
    "drive_default_fit",
    "fittable_keys",
    "check_key",
    "key_range",
    "key_unit",
    "start_value",
    "drive_machine_with",
]

PLANT, CONTROLLER = "plant", "controller"


def drive_default_fit(machine: Machine) -> tuple[str, ...]:
    """What ``identify`` fits by default on a drive machine: what its plant class
    declares (``IDENTIFIED``: the mechanics and the friction)."""
    return tuple(PLANTS[machine.x.plant_name][0].IDENTIFIED)


def _numbers(cls) -> dict[str, dataclasses.Field]:
    """The fields of a contract that are one number each (no list, no choice)."""
    return {
        f.name: f
        for f in dataclasses.fields(cls)
        if "choices" not in f.metadata and not f.metadata.get("items")
    }


def _contracts(machine: Machine) -> dict[str, tuple[str, dataclasses.Field]]:
    """Every fittable key of the machine's x axis: (plant or controller, its field)."""
    axis = machine.x
    out = {
        key: (CONTROLLER, f)
        for key, f in _numbers(CONTROLLERS[axis.controller_name][0]).items()
        if key not in CONTROLLERS[axis.controller_name][0].PERIODS
    }
    out.update({key: (PLANT, f) for key, f in _numbers(PLANTS[axis.plant_name][0]).items()})
    return out


def fittable_keys(machine: Machine) -> dict[str, str]:
    """The keys ``identify --fit`` takes on a drive machine: ``{key: "plant" or
    "controller"}`` (the plant's first)."""
    found = _contracts(machine)
    return {k: found[k][0] for k in sorted(found, key=lambda k: (found[k][0] != PLANT,))}


def check_key(machine: Machine, key: str) -> str:
    """Whether ``key`` is fitted on the machine's plant or controller (``PLANT``,
    ``CONTROLLER``).

    Raises
    ------
    InputError
        One line: a key neither of them has (naming those they have), or a sampling
        period.
    """
    axis = machine.x
    if key in CONTROLLERS[axis.controller_name][0].PERIODS:
        raise InputError(
            f"--fit {key}: a sampling period of controller {axis.controller_name} is the "
            f"drive's setting, not a value to fit"
        )
    keys = fittable_keys(machine)
    if key not in keys:
        plant = ", ".join(k for k, where in keys.items() if where == PLANT)
        controller = ", ".join(k for k, where in keys.items() if where == CONTROLLER)
        raise InputError(
            f"--fit: {key!r} is not a value of plant {axis.plant_name} (its keys: {plant}) "
            f"nor of controller {axis.controller_name} (its keys: {controller})"
        )
    return keys[key]


def key_range(machine: Machine, key: str) -> tuple[float, float, bool]:
    """The physical range of a key: ``(low, high, low_open)`` (its contract's)."""
    meta = _contracts(machine)[key][1].metadata
    return float(meta["low"]), float(meta["high"]), bool(meta["low_open"])


def key_unit(machine: Machine, key: str) -> str:
    """A key's SI unit as its contract names it (``"kg"``, ``"N/m"``); of a unit that
    depends on the motor (``"A s/rad (rotary), A s/m (linear)"``), the machine's."""
    unit = str(_contracts(machine)[key][1].metadata["unit"])
    kinds = {}  # "A s/rad (rotary)" -> {"rotary": "A s/rad"}
    for part in unit.split(","):
        name, _, kind = part.strip().partition(" (")
        if kind:
            kinds[kind.rstrip(")")] = name
    if {"rotary", "linear"} <= kinds.keys():
        return kinds["rotary" if machine.x.plant.rotary else "linear"]
    return unit


def start_value(machine: Machine, key: str, axis: int, design=None) -> float:
    """A key's starting value on one axis: the plant's, or the controller's of ``design``
    (a :class:`~hydroservo.model.axes.DriveDesign`; else the machine's controller start,
    NaN if it gives none)."""
    drive = machine.axes[axis]
    if fittable_keys(machine)[key] == PLANT:
        return float(getattr(drive.plant, key))
    if design is not None:
        return float(getattr(design.axes[axis], key))
    return float(dict(drive.controller_start).get(key, math.nan))


def drive_machine_with(machine: Machine, changes: Sequence[Mapping[str, float]]) -> Machine:
    """The drive machine with per-axis values set (``changes[0]`` on x, ``[1]`` on y):
    plant values on the plant (checked), controller values on its controller start."""
    updated = {}
    keys = fittable_keys(machine)
    for name, axis, values in zip(("x", "y"), machine.axes, changes):
        plant = {k: v for k, v in values.items() if keys[k] == PLANT}
        controller = {k: v for k, v in values.items() if keys[k] == CONTROLLER}
        if plant:
            axis = axis.replace(**plant)
        if controller:
            start = {**dict(axis.controller_start), **controller}
            axis = dataclasses.replace(axis, controller_start=tuple(sorted(start.items())))
        updated[name] = axis
    return machine.model_copy(update=updated)
