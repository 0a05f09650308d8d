"""What the tuner's sliders are, for the controller the machine runs: the paper's five
design values and its compensations, or an SI drive controller's values (the cascade's
``Kv``, ``Kp``, ``Tn``, feedforward and filter; LinuxCNC's PID's gains and feedforward).

:func:`controls_of` lists a design's :class:`Control` (key, unit, logarithmic or linear,
the card it sits in), :func:`start_bounds` the sliders' ends, :func:`value_of` and
:func:`with_value` read and set one value, :func:`frame_key` tells designs apart. A
drive controller's value that is positive at the start has a logarithmic slider
``BOUND_FACTOR`` either way of it (within its range); a fraction (``ff_velocity``,
``ff_accel``, unit 1) and a value that starts at 0 (off) a linear one from 0, over
:data:`ZERO_SPANS` (a scale from the plant and the loop: the ideal acceleration
feedforward twice, the proportional gain times a time); its sampling periods, lists
(notches), choices and values at inf (no output limit) have none.

:func:`shown_unit` says how the page shows a value in the units the tuner reports in
(``hydroservo tune --units mm|in``): a length or a speed (a key's unit ``m``, ``m/s``,
``m/rev``, ``in``, ``in/s``) in mm or in, every other value in its model's unit (a gain
in A s/m, a mass in kg), so that a slider, a field and its label say the same.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from hydroservo.errors import InputError
from hydroservo.io.units import LENGTHS, ReportUnits
from hydroservo.model.design import COMPENSATION_KEYS, COMPENSATION_OPTIONS, DESIGN_KEYS, Design
from hydroservo.studies.machine_values import design_keys, design_value

__all__ = [
    "Control",
    "BOUND_FACTOR",
    "DESIGN_UNITS",
    "COMPENSATION_UNITS",
    "COMPENSATION_GROUPS",
    "ZERO_SPANS",
    "controls_of",
    "start_bounds",
    "value_of",
    "with_value",
    "frame_key",
    "tuned_keys",
    "Shown",
    "shown_unit",
    "machine_unit",
    "plant_unit",
]

# A logarithmic slider spans this factor either way of the start value (as the
# optimizers' default bounds); a typed value outside widens it.
BOUND_FACTOR = 10.0
DESIGN_UNITS = {"K1": "ma/in", "T1": "s", "T2": "s", "K3": "ma/V", "Lm": "(in³/s)/psi"}
# The compensations' units (their keys say most; FF1/FF2 are fractions of Kv, Ka).
COMPENSATION_UNITS = {
    "FF1": "× Kv",
    "FF2": "× Ka",
    "backlash_in": "in",
    "backlash_ramp_s": "s",
    "quadrant_gain_s": "s",
    "quadrant_tau_s": "s",
    "quadrant_hold_s": "s",
    "quadrant_max_in_per_s": "in/s, 0 = no limit",
    "ccc_gain": "Kc",
    "ccc_integral_per_s": "Ki, 1/s",
}
# The paper controller's compensation card: a heading per compensation and its keys (the
# backlash's ramp with the backlash, though ``optimize --options backlash`` tunes the
# offset only).
COMPENSATION_GROUPS = {
    "velocity and acceleration feedforward": ("FF1", "FF2"),
    "backlash compensation": ("backlash_in", "backlash_ramp_s"),
    "quadrant (friction) compensation": COMPENSATION_OPTIONS["quadrant"],
    "cross-coupled contour control": COMPENSATION_OPTIONS["ccc"],
}
DRIVE_GROUP = "feedforward, filters and what is off"  # a drive's linear sliders' card
# A drive controller's value that starts at 0: its linear slider's end, from the
# controller (its values ``c``) and the plant ``p``.
ZERO_SPANS: dict[str, Callable] = {
    "setpoint_filter_s": lambda c, p: 0.01,  # s: speed-set-point filters of 0.5 to 2 ms
    "deadband": lambda c, p: 1e-5,  # m: a few encoder counts
    "I": lambda c, p: 1e3 * c.P,  # integral time down to 1 ms
    "D": lambda c, p: 1e-2 * c.P,  # derivative time up to 10 ms
    "FF0": lambda c, p: c.P,  # the command's share of the error term
    "FF1": lambda c, p: 0.05 * c.P,  # a lag of up to 50 ms taken out
    "FF2": lambda c, p: 2.0 * p.current_per_acceleration,  # twice the ideal
    "FF3": lambda c, p: 2.0 * p.current_per_acceleration / (2 * math.pi * p.current_bandwidth_hz),
}


@dataclasses.dataclass(frozen=True)
class Control:
    """One slider of the tuner.

    Attributes
    ----------
    key : str
        The design's key.
    unit : str
    linear : bool
        A linear slider from 0 (off), else a logarithmic one.
    group : str or None
        The card it sits in (None: the design's own list).
    """

    key: str
    unit: str
    linear: bool
    group: str | None = None


def _field(controller, key: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(controller) if f.name == key)


def plant_unit(unit: str, plant) -> str:
    """A contract's unit as it is on ``plant``: of ``"A s/rad (rotary), A s/m (linear)"``
    the rotary one for a motor on a screw, the linear one for a linear motor."""
    rotary, found, linear = unit.partition(" (rotary), ")
    if not found:
        return unit
    return rotary if plant.rotary else linear.removesuffix(" (linear)")


def _drive_controls(design, plant) -> tuple[Control, ...]:
    controller = design.x
    out = []
    for key in design_keys(design):
        value, meta = getattr(controller, key), _field(controller, key).metadata
        unit = plant_unit(meta["unit"], plant)
        if not math.isfinite(value):
            continue  # off at inf (no output limit): nothing to slide
        if meta["unit"] == "1" or value == 0.0:
            if meta["unit"] != "1" and key not in ZERO_SPANS:
                continue
            out.append(Control(key, unit, True, DRIVE_GROUP))
        else:
            out.append(Control(key, unit, False))
    return tuple(out)


def controls_of(design, machine) -> tuple[Control, ...]:
    """The sliders of ``design`` on ``machine``: the paper's five values (logarithmic)
    and its compensations (linear, by card), or the drive controller's (see the module
    docstring)."""
    if isinstance(design, Design):
        own = tuple(Control(k, DESIGN_UNITS[k], False) for k in DESIGN_KEYS)
        group_of = {k: g for g, keys in COMPENSATION_GROUPS.items() for k in keys}
        return own + tuple(
            Control(k, COMPENSATION_UNITS[k], True, group_of[k]) for k in COMPENSATION_KEYS
        )
    return _drive_controls(design, machine.x.plant)


def start_bounds(design, machine, controls) -> dict[str, tuple[float, float]]:
    """The sliders' ``{key: (low, high)}`` around a drive design's start (a paper design's
    are the tuner's own: its five and the compensations' ranges)."""
    controller, plant = design.x, machine.x.plant
    bounds = {}
    for control in controls:
        meta = _field(controller, control.key).metadata
        value = getattr(controller, control.key)
        if control.linear:
            high = (
                meta["high"] if meta["unit"] == "1" else ZERO_SPANS[control.key](controller, plant)
            )
            bounds[control.key] = (0.0, max(high, value))
        else:
            low = max(value / BOUND_FACTOR, meta["low"] * (1 + 1e-9) if meta["low"] else 0.0)
            bounds[control.key] = (low, min(value * BOUND_FACTOR, meta["high"]))
    return bounds


def value_of(design, key: str) -> float:
    """A design's value by key (a drive design's: its x axis's controller's)."""
    return design_value(design, key)


def with_value(design, key: str, number: float):
    """A drive design with ``key`` = ``number`` on both axes (checked: InputError naming
    the key, the design unchanged)."""
    try:
        return design.replace(**{key: number})
    except InputError as exc:
        raise InputError(f"{key}: {exc}") from None


def frame_key(design) -> tuple:
    """Every value of a design: what tells frames (and circular tests) apart."""
    if isinstance(design, Design):
        return tuple(float(getattr(design, key)) for key in DESIGN_KEYS + COMPENSATION_KEYS)
    values = sorted(design.as_table().items())
    return (design.controller, *((k, tuple(v) if isinstance(v, list) else v) for k, v in values))


def tuned_keys(controls) -> tuple[str, ...]:
    """The keys the tuner's optimizer tunes of a drive design: its logarithmic sliders'."""
    return tuple(c.key for c in controls if not c.linear)


# A model unit that is a length (or a length per second, per revolution) and the length
# unit it is in; the rest of the unit after it.
_LENGTH_UNITS = {"m": "m", "m/s": "m", "m/rev": "m", "in": "in", "in/s": "in"}


@dataclasses.dataclass(frozen=True)
class Shown:
    """How the page shows one value: its unit's label and the factor from the model's
    value to the one shown (1: shown as the model has it)."""

    label: str
    factor: float

    def shown(self, value: float) -> float:
        """The model's value as shown (12 significant digits: 0.0123 m is 12.3 mm)."""
        return value if self.factor == 1.0 else float(f"{value * self.factor:.12g}")

    def model(self, value: float) -> float:
        """A value shown (typed, slid) as the model's."""
        return value if self.factor == 1.0 else value / self.factor


def shown_unit(unit: str, units: ReportUnits) -> Shown:
    """How a value of ``unit`` (a contract's or :data:`COMPENSATION_UNITS`' text, e.g.
    ``"m/rev"``, ``"in/s, 0 = no limit"``) is shown in the report units ``units``: a length
    or speed in mm or in, anything else as it is."""
    head, _, note = unit.partition(", ")
    length = _LENGTH_UNITS.get(head)
    if length is None:
        return Shown(unit, 1.0)
    label = units.length_label + head[len(length) :] + (f", {note}" if note else "")
    return Shown(label, LENGTHS[length] / LENGTHS[units.length_label])


def machine_unit(machine, key: str) -> str:
    """The unit of one of the machine's values: an SI plant contract's (``"m/rev"``), ``""``
    for the paper's machine keys (its units are the paper's, docs/model.md section 1)."""
    if not machine.drive:
        return ""
    return _field(machine.x.plant, key).metadata["unit"]
