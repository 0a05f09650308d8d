"""The machine parameters to fit: names, per-axis or common, start values and bounds.

A fitted parameter is a machine key (``TF``), common to both axes, or one axis's own
(``TF.x``, ``TF.y``; ``--per-axis`` makes every key two). The fit works on the logarithm
of each value, within bounds that default to a factor ``DEFAULT_BOUND_FACTOR`` either
side of the starting machine's value. On an SI drive machine the keys are its plant's and
its controller's (:mod:`.drive_parameters`), in SI, and the bounds stay within each
key's physical range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.machine import MACHINE_KEYS, Machine
from hydroservo.studies.identify import drive_parameters as drive

__all__ = ["FitParameter", "fit_parameters", "parse_bounds", "machine_with", "DEFAULT_FIT"]

DEFAULT_FIT = ("TF", "thetaD", "JL", "B")
DEFAULT_BOUND_FACTOR = 10.0
AXES = ("x", "y")


@dataclass(frozen=True)
class FitParameter:
    """One fitted value.

    Attributes
    ----------
    name : str
        ``KEY`` (both axes) or ``KEY.x`` / ``KEY.y`` (one axis).
    key : str
        The machine key (one of ``machine.MACHINE_KEYS``; on a drive machine a key of its
        plant or controller).
    axes : tuple of int
        The axes it sets: ``(0, 1)``, ``(0,)`` or ``(1,)``.
    start, low, high : float
        Starting value and bounds, in the key's unit (docs/model.md section 1; SI on a
        drive machine).
    unit : str
        A drive key's SI unit ("" for the paper's keys, whose units docs/model.md gives).
    """

    name: str
    key: str
    axes: tuple[int, ...]
    start: float
    low: float
    high: float
    unit: str = ""


def parse_bounds(items: Sequence[str] | None) -> dict[str, tuple[float, float]]:
    """``["TF=5:80", "JL.x=0.01:0.05"]`` -> ``{"TF": (5.0, 80.0), ...}`` (refused if
    malformed, not positive or not increasing)."""
    bounds: dict[str, tuple[float, float]] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        low_text, colon, high_text = text.partition(":")
        name = name.strip()
        if not sep or not colon or not name:
            raise InputError(f"--bound {item!r}: expected NAME=LOW:HIGH, e.g. TF=5:80")
        try:
            low, high = float(low_text), float(high_text)
        except ValueError:
            raise InputError(f"--bound {item!r}: LOW and HIGH must be numbers") from None
        if not (0 < low < high < math.inf):
            raise InputError(
                f"--bound {item!r}: needs 0 < LOW < HIGH, finite (the fit works on the "
                f"logarithm of the value)"
            )
        bounds[name] = (low, high)
    return bounds


def fit_parameters(
    names: Sequence[str],
    machine: Machine,
    per_axis: bool = False,
    bounds: dict[str, tuple[float, float]] | None = None,
    design=None,
) -> list[FitParameter]:
    """The parameters to fit, from their names on a starting machine.

    Parameters
    ----------
    names : sequence of str
        Machine keys (``TF``), or one axis's (``TF.x``).
    machine : Machine
        The starting values.
    per_axis : bool
        Fit each key of ``names`` given without an axis on x and y separately.
    bounds : dict, optional
        ``{name: (low, high)}``; a key's bound applies to both its axes unless an
        axis's own is given.
    design : DriveDesign, optional
        On a drive machine: the design whose controller values start a fitted
        controller key (default the machine's controller start).

    Raises
    ------
    InputError
        For an unknown key, a key given twice, a start outside its bounds, or a start of
        0 or inf without a bound (no factor of it makes a range); on a drive machine a
        bound outside the key's physical range.
    """
    bounds = dict(bounds or {})
    chosen: list[tuple[str, str, tuple[int, ...]]] = []
    for raw in names:
        name = raw.strip()
        key, dot, axis = name.partition(".")
        if machine.drive:
            drive.check_key(machine, key)
        elif key not in MACHINE_KEYS:
            raise InputError(
                f"--fit: unknown machine key {key!r} (known: {', '.join(MACHINE_KEYS)})"
            )
        if dot and axis not in AXES:
            raise InputError(f"--fit {name!r}: the axis must be x or y")
        if dot:
            chosen.append((name, key, (AXES.index(axis),)))
        elif per_axis:
            chosen += [(f"{key}.{a}", key, (i,)) for i, a in enumerate(AXES)]
        else:
            chosen.append((key, key, (0, 1)))
    seen: dict[tuple[str, int], str] = {}
    for name, key, axes in chosen:
        for a in axes:
            if (key, a) in seen:
                raise InputError(f"--fit: {key} on the {AXES[a]} axis is fitted twice")
            seen[(key, a)] = name
    names_used = {c[0] for c in chosen} | {c[1] for c in chosen}
    for name in bounds:
        if name not in names_used:
            raise InputError(f"--bound {name}: not a fitted parameter (give it in --fit)")
    out = []
    for name, key, axes in chosen:
        if machine.drive:
            values = [drive.start_value(machine, key, a, design) for a in axes]
        else:
            values = [float(getattr(machine.axes[a], key)) for a in axes]
        start = float(np.exp(np.mean(np.log(values)))) if min(values) > 0 else min(values)
        low, high = bounds.get(name, bounds.get(key, (math.nan, math.nan)))
        given = not math.isnan(low)
        if not given:
            if not (0 < start < math.inf):
                raise InputError(
                    f"--fit {name}: the starting machine's value is {start:g}; give its "
                    f"range with --bound {name}=LOW:HIGH"
                )
            low, high = start / DEFAULT_BOUND_FACTOR, start * DEFAULT_BOUND_FACTOR
        unit = ""
        if machine.drive:
            low, high = _within_range(machine, name, key, low, high, given)
            unit = drive.key_unit(machine, key)
        if not (0 < start < math.inf) or not (low <= start <= high):
            start = math.sqrt(low * high)
        out.append(FitParameter(name, key, axes, start, low, high, unit))
    return out


def _within_range(
    machine: Machine, name: str, key: str, low: float, high: float, given: bool
) -> tuple[float, float]:
    """A drive key's bounds within its physical range: a default bound cut to it, a
    given one refused beyond it."""
    least, most, open_low = drive.key_range(machine, key)
    inside = (low > least if open_low else low >= least) and high <= most
    if given and not inside:
        unit = drive.key_unit(machine, key)
        bound = f"> {least:g}" if open_low else f">= {least:g}"
        raise InputError(
            f"--bound {name}={low:g}:{high:g}: outside its physical range ({bound} and "
            f"<= {most:g} {unit})"
        )
    low = max(low, least)
    if open_low and low <= least:
        low = math.nextafter(least, math.inf)
    return low, min(high, most)


def machine_with(machine: Machine, parameters: Sequence[FitParameter], values) -> Machine:
    """The machine with the fitted values set (each on its axes; on a drive machine the
    plant's on its plant, the controller's on its controller start)."""
    changes: list[dict[str, float]] = [{}, {}]
    for p, v in zip(parameters, values):
        for a in p.axes:
            changes[a][p.key] = float(v)
    if machine.drive:
        return drive.drive_machine_with(machine, changes)
    return machine.model_copy(
        update={"x": machine.x.replace(**changes[0]), "y": machine.y.replace(**changes[1])}
    )
