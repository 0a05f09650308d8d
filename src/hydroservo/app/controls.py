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

A drive's compensations (``controllers.compensation.DriveCompensation``: backlash,
quadrant pulse, cross-coupling, all 0 = off) have linear sliders in a card of their own
(:data:`DRIVE_COMPENSATION_GROUPS`), over the optimizer's ranges
(``optimize.space.DRIVE_COMPENSATION_RANGES``, :func:`drive_compensation_bounds`): the
backlash offset 0 .. twice the x axis's plant ``backlash`` (``DRIVE_BACKLASH_M``, 20 um,
where it has none: a linear motor, a preloaded nut), its ramp 0 .. ``DRIVE_RAMP_S``
(0.1 s, the drive's loops are faster than the paper's 0.3 s), the pulse's gain 0 .. 1 s,
tau 1 ms .. 0.1 s, hold 0 .. 0.1 s, height limit 0 .. 5 mm/s, ``ccc_gain`` 0 .. 1 and
``ccc_integral_per_s`` 0 .. 50 1/s; a value typed outside widens them.

:func:`shown_unit` says how the page shows a value in the units the tuner reports in
(``hydroservo tune --units mm|in``): a length or a speed (a key's unit ``m``, ``m/s``,
``m/rev``, ``in``, ``in/s``) in mm or in, a small length (:data:`SMALL_LENGTHS`: a
plant's ``backlash``, its compensation's offset, :attr:`Control.small`) in um or mils,
every other value in its model's unit (a gain in A s/m, a mass in kg), so that a
slider, a field and its label say the same;
:meth:`Shown.key` names a key in the unit shown (``backlash_m`` as ``backlash_um``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from hydroservo.errors import InputError
from hydroservo.io.units import LENGTHS, ReportUnits, parse_spelling
from hydroservo.model.controllers.compensation import COMPENSATION_OPTIONS as DRIVE_OPTIONS
from hydroservo.model.controllers.compensation import DriveCompensation
from hydroservo.model.design import COMPENSATION_KEYS, COMPENSATION_OPTIONS, DESIGN_KEYS, Design
from hydroservo.studies.machine_values import design_keys, design_value
from hydroservo.studies.optimize.space import (
    COMPENSATION_RANGES,
    DRIVE_COMPENSATION_RANGES,
    compensation_extra,
)

__all__ = [
    "Control",
    "BOUND_FACTOR",
    "DESIGN_UNITS",
    "COMPENSATION_UNITS",
    "COMPENSATION_GROUPS",
    "DRIVE_COMPENSATION_UNITS",
    "DRIVE_COMPENSATION_GROUPS",
    "DRIVE_COMPENSATION_KEYS",
    "DRIVE_RAMP_S",
    "SMALL_LENGTHS",
    "ZERO_SPANS",
    "drive_compensation_bounds",
    "compensations_off",
    "quadrant_width",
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
# A drive's compensations (SI; their card's headings and keys, as the paper's card).
DRIVE_COMPENSATION_KEYS = tuple(f.name for f in dataclasses.fields(DriveCompensation))
DRIVE_COMPENSATION_UNITS = {
    "backlash_m": "m",  # shown in um or mils (``Control.small``)
    "backlash_ramp_s": "s",
    "quadrant_gain_s": "s",
    "quadrant_tau_s": "s",
    "quadrant_hold_s": "s",
    "quadrant_max_m_per_s": "m/s, 0 = no limit",
    "ccc_gain": "Kc",
    "ccc_integral_per_s": "Ki, 1/s",
}
DRIVE_COMPENSATION_GROUPS = {
    "backlash compensation": ("backlash_m", "backlash_ramp_s"),
    "quadrant (friction) compensation": DRIVE_OPTIONS["quadrant"],
    "cross-coupled contour control": DRIVE_OPTIONS["ccc"],
}
DRIVE_RAMP_S = 0.1  # s: the backlash offset's ramp slider's end (the optimizer tunes none)
# The small lengths, shown in um or mils: a plant's gap and its compensation's offset.
SMALL_LENGTHS = frozenset({"backlash", "backlash_m"})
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
    small : bool
        A small length (a drive's backlash offset): shown in um or mils.
    """

    key: str
    unit: str
    linear: bool
    group: str | None = None
    small: bool = False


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
    group_of = {k: g for g, keys in DRIVE_COMPENSATION_GROUPS.items() for k in keys}
    return _drive_controls(design, machine.x.plant) + tuple(
        Control(k, DRIVE_COMPENSATION_UNITS[k], True, group_of[k], small=k in SMALL_LENGTHS)
        for k in DRIVE_COMPENSATION_KEYS
    )


def drive_compensation_bounds(design, machine) -> dict[str, tuple[float, float]]:
    """``{key: (low, high)}`` of a drive's compensation sliders: the optimizer's ranges
    (``optimize --compensations``; the backlash offset's from the x axis's plant
    ``backlash``), the ramp's 0 .. :data:`DRIVE_RAMP_S` (see the module docstring)."""
    extra = compensation_extra(tuple(DRIVE_OPTIONS), design, machine)
    bounds = {key: (low, high) for key, (_, low, high, _) in extra.items()}
    return {"backlash_ramp_s": (0.0, DRIVE_RAMP_S), **bounds}


def quadrant_width(design) -> dict[str, float]:
    """What turning the quadrant pulse on needs besides its gain: a width (tau) where it
    has none, the optimizer's start (the paper's 0.05 s, a drive's 0.01 s); else nothing."""
    paper = isinstance(design, Design)
    if (design if paper else design.compensation).quadrant_tau_s:
        return {}
    ranges = COMPENSATION_RANGES if paper else DRIVE_COMPENSATION_RANGES
    return {"quadrant_tau_s": ranges["quadrant_tau_s"][0]}


def compensations_off(design):
    """The design with every compensation off (a paper design's five values, a drive
    design's controllers kept)."""
    if isinstance(design, Design):
        return Design(**{key: getattr(design, key) for key in DESIGN_KEYS})
    return dataclasses.replace(design, compensation=DriveCompensation())


def start_bounds(design, machine, controls) -> dict[str, tuple[float, float]]:
    """The sliders' ``{key: (low, high)}`` around a drive design's start, its
    compensations' :func:`drive_compensation_bounds` (a paper design's are the tuner's
    own: its five and the compensations' ranges)."""
    controller, plant = design.x, machine.x.plant
    bounds = drive_compensation_bounds(design, machine)
    for control in controls:
        if control.key in bounds:
            low, high = bounds[control.key]
            value = value_of(design, control.key)
            bounds[control.key] = (min(low, value), max(high, value))
            continue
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
    """A design's value by key (a drive design's: its x axis's controller's, or its
    compensations')."""
    if not isinstance(design, Design) and key in DRIVE_COMPENSATION_KEYS:
        return float(getattr(design.compensation, key))
    return design_value(design, key)


def with_value(design, key: str, number: float, **also: float):
    """A drive design with ``key`` = ``number`` (and the values ``also``) on both axes
    (checked: InputError naming the key, the design unchanged)."""
    try:
        return design.replace(**{key: number, **also})
    except InputError as exc:
        raise InputError(f"{key}: {exc}") from None


def frame_key(design) -> tuple:
    """Every value of a design: what tells frames (and circular tests) apart."""
    if isinstance(design, Design):
        return tuple(float(getattr(design, key)) for key in DESIGN_KEYS + COMPENSATION_KEYS)
    values = sorted(design.as_table().items())
    return (design.controller, *((k, tuple(v) if isinstance(v, list) else v) for k, v in values))


def tuned_keys(controls) -> tuple[str, ...]:
    """The keys the tuner's optimizer tunes of a drive design: its logarithmic sliders'
    (its compensations only as "also tune" asks)."""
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
    length: str | None = None  # the length unit shown (mm, um, in, mils), if converted

    def key(self, key: str) -> str:
        """``key`` as named in the unit shown: one that carries its unit in its name
        (``backlash_m``, ``quadrant_max_in_per_s``) in that unit (``backlash_um``,
        ``quadrant_max_mm_per_s``, accepted spellings); any other as it is."""
        spelling = parse_spelling(key)
        if self.length is None or spelling is None or not spelling.known:
            return key
        return spelling.key(self.length, spelling.time)

    def shown(self, value: float) -> float:
        """The model's value as shown (12 significant digits: 0.0123 m is 12.3 mm)."""
        return value if self.factor == 1.0 else float(f"{value * self.factor:.12g}")

    def model(self, value: float) -> float:
        """A value shown (typed, slid) as the model's."""
        return value if self.factor == 1.0 else value / self.factor


def shown_unit(unit: str, units: ReportUnits, small: bool = False) -> Shown:
    """How a value of ``unit`` (a contract's or :data:`COMPENSATION_UNITS`' text, e.g.
    ``"m/rev"``, ``"in/s, 0 = no limit"``) is shown in the report units ``units``: a length
    or speed in mm or in (a ``small`` length in um or mils), anything else as it is."""
    head, _, note = unit.partition(", ")
    length = _LENGTH_UNITS.get(head)
    if length is None:
        return Shown(unit, 1.0)
    shown = units.small_label if small and head == length else units.length_label
    label = shown + head[len(length) :] + (f", {note}" if note else "")
    return Shown(label, LENGTHS[length] / LENGTHS[shown], shown)


def machine_unit(machine, key: str) -> str:
    """The unit of one of the machine's values: an SI plant contract's (``"m/rev"``), ``""``
    for the paper's machine keys (its units are the paper's, docs/model.md section 1)."""
    if not machine.drive:
        return ""
    return _field(machine.x.plant, key).metadata["unit"]
