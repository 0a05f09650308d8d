"""The machine parameters to fit: names, per-axis or common, start values and bounds.

A fitted parameter is a machine key (``TF``), common to both axes, or one axis's own
(``TF.x``, ``TF.y``; ``--per-axis`` makes every key two). The fit works on the logarithm
of each value, within bounds that default to a factor ``DEFAULT_BOUND_FACTOR`` either
side of the starting machine's value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.machine import MACHINE_KEYS, Machine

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
        The machine key (one of ``machine.MACHINE_KEYS``).
    axes : tuple of int
        The axes it sets: ``(0, 1)``, ``(0,)`` or ``(1,)``.
    start, low, high : float
        Starting value and bounds, in the key's unit (docs/model.md section 1).
    """

    name: str
    key: str
    axes: tuple[int, ...]
    start: float
    low: float
    high: float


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

    Raises
    ------
    InputError
        For an unknown key, a key given twice, a start outside its bounds, or a start of
        0 or inf without a bound (no factor of it makes a range).
    """
    bounds = dict(bounds or {})
    chosen: list[tuple[str, str, tuple[int, ...]]] = []
    for raw in names:
        name = raw.strip()
        key, dot, axis = name.partition(".")
        if key not in MACHINE_KEYS:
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
        values = [float(getattr(machine.axes[a], key)) for a in axes]
        start = float(np.exp(np.mean(np.log(values)))) if min(values) > 0 else min(values)
        low, high = bounds.get(name, bounds.get(key, (math.nan, math.nan)))
        if math.isnan(low):
            if not (0 < start < math.inf):
                raise InputError(
                    f"--fit {name}: the starting machine's value is {start:g}; give its "
                    f"range with --bound {name}=LOW:HIGH"
                )
            low, high = start / DEFAULT_BOUND_FACTOR, start * DEFAULT_BOUND_FACTOR
        if not (0 < start < math.inf) or not (low <= start <= high):
            start = math.sqrt(low * high)
        out.append(FitParameter(name, key, axes, start, low, high))
    return out


def machine_with(machine: Machine, parameters: Sequence[FitParameter], values) -> Machine:
    """The machine with the fitted values set (each on its axes)."""
    changes: list[dict[str, float]] = [{}, {}]
    for p, v in zip(parameters, values):
        for a in p.axes:
            changes[a][p.key] = float(v)
    return machine.model_copy(
        update={"x": machine.x.replace(**changes[0]), "y": machine.y.replace(**changes[1])}
    )
