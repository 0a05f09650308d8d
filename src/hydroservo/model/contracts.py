"""Parameter contracts of the plants and controllers: frozen dataclasses of SI values.

Each plant (:mod:`hydroservo.model.plants`) and controller
(:mod:`hydroservo.model.controllers`) is a frozen dataclass whose fields are declared with
:func:`parameter`: a unit, a physical range (about a hundred times what a real machine
shows, so no real machine is refused and a typing error, mm for m, is), a default or
none (then the key is required), and whether ``inf`` switches it off. :func:`from_table`
reads one from a machine file's axis table (or a design) with these checks; every
problem is one :class:`~hydroservo.errors.InputError` line naming the source and the key.
The compiled kernels take the values packed into float64 arrays by each family's own
``pack`` (the index of every value looked up by name).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from hydroservo.errors import InputError

__all__ = [
    "parameter",
    "choice",
    "from_table",
    "keys",
    "required_keys",
    "describe",
    "values",
    "replace_checked",
    "partial_table",
    "number",
]


def parameter(
    unit: str,
    low: float,
    high: float,
    *,
    default: Any = dataclasses.MISSING,
    low_open: bool = False,
    off_inf: bool = False,
    items: int = 0,
    doc: str = "",
) -> Any:
    """A contract field: a number of ``unit`` within ``low .. high``.

    Parameters
    ----------
    unit : str
        Its SI unit, as messages and docs show it.
    low, high : float
        The physical range (``low`` excluded if ``low_open``).
    default : float or tuple, optional
        Without one the key is required.
    off_inf : bool
        ``inf`` is allowed (and switches the value's effect off, e.g. no current limit).
    items : int
        If > 0: a list of up to this many numbers (a number alone is a list of one),
        stored as a tuple (e.g. several notch filters).
    doc : str
        What the value is (one line).
    """
    if items and default is dataclasses.MISSING:
        default = ()
    return dataclasses.field(
        default=default,
        metadata={
            "unit": unit,
            "low": low,
            "high": high,
            "low_open": low_open,
            "off_inf": off_inf,
            "items": items,
            "doc": doc,
        },
    )


def choice(options: tuple[str, ...], default: str, doc: str = "") -> Any:
    """A contract field that is one of the strings ``options``."""
    return dataclasses.field(default=default, metadata={"choices": options, "doc": doc})


def keys(cls) -> tuple[str, ...]:
    """The keys of a contract, in the order of its fields."""
    return tuple(f.name for f in dataclasses.fields(cls))


def required_keys(cls) -> tuple[str, ...]:
    """The keys of a contract that have no default."""
    return tuple(
        f.name
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )


def describe(cls) -> dict[str, str]:
    """Each key's unit, range and meaning, one line each (for docs and messages)."""
    lines = {}
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if "choices" in meta:
            lines[f.name] = f"one of {', '.join(meta['choices'])}: {meta['doc']}"
            continue
        bracket = "(" if meta["low_open"] else "["
        lines[f.name] = (
            f"{meta['unit']}, {bracket}{meta['low']:g}, {meta['high']:g}]: {meta['doc']}"
        )
    return lines


def values(obj) -> dict[str, Any]:
    """A contract's values by key (tuples as lists: ready for TOML)."""
    return {
        f.name: list(v) if isinstance(v := getattr(obj, f.name), tuple) else v
        for f in dataclasses.fields(obj)
    }


def _number(value: Any, key: str, meta: Mapping[str, Any], where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: key '{key}': must be a number ({meta['unit']}), got {value!r}")
    value = float(value)
    if math.isnan(value):
        raise InputError(f"{where}: key '{key}': must be a number, not NaN")
    if math.isinf(value) and value > 0 and meta["off_inf"]:
        return value
    low, high, unit = meta["low"], meta["high"], meta["unit"]
    below = value <= low if meta["low_open"] else value < low
    if below or value > high:
        bound = f"> {low:g}" if meta["low_open"] else f">= {low:g}"
        off = " (or inf: off)" if meta["off_inf"] else ""
        raise InputError(
            f"{where}: key '{key}': {value:g} {unit} is not physical: allowed {bound} and "
            f"<= {high:g} {unit}{off}"
        )
    return value


def number(
    value: Any,
    key: str,
    where: str,
    unit: str = "",
    low: float = 0.0,
    high: float = math.inf,
    low_open: bool = False,
) -> float:
    """A number checked to lie within ``low .. high`` (InputError naming ``where``, ``key``)."""
    meta = {"unit": unit, "low": low, "high": high, "low_open": low_open, "off_inf": False}
    return _number(value, key, meta, where)


def _field_value(f: dataclasses.Field, value: Any, where: str) -> Any:
    meta = f.metadata
    if "choices" in meta:
        if value not in meta["choices"]:
            options = ", ".join(repr(c) for c in meta["choices"])
            raise InputError(f"{where}: key '{f.name}': must be one of {options}, got {value!r}")
        return value
    if meta["items"]:
        items = value if isinstance(value, (list, tuple)) else [value]
        if len(items) > meta["items"]:
            raise InputError(
                f"{where}: key '{f.name}': at most {meta['items']} values, got {len(items)}"
            )
        return tuple(_number(v, f.name, meta, where) for v in items)
    return _number(value, f.name, meta, where)


def from_table(cls, table: Mapping[str, Any], where: str, what: str):
    """A contract ``cls`` from a table of values, checked.

    Parameters
    ----------
    cls : type
        A frozen dataclass whose fields are :func:`parameter` / :func:`choice` fields.
    table : mapping
        Its values by key (numbers; lists for list fields; strings for choices).
    where : str
        The source named in messages (a file and table, ``"--set"``).
    what : str
        The contract's name in messages (``"plant ballscrew"``).

    Raises
    ------
    InputError
        One line naming ``where`` and the key: an unknown key, a missing one, a value that
        is not a number or outside its physical range, or values that do not fit together
        (the contract's ``check`` method).
    """
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in known:
            raise InputError(
                f"{where}: key '{key}': not a key of {what} (its keys: {', '.join(known)})"
            )
    for key in required_keys(cls):
        if key not in table:
            unit = known[key].metadata.get("unit", "")
            raise InputError(f"{where}: key '{key}': missing ({what} needs it, {unit})")
    checked = {key: _field_value(known[key], value, where) for key, value in table.items()}
    obj = cls(**checked)
    problem = obj.check() if hasattr(obj, "check") else None
    if problem:
        raise InputError(f"{where}: {problem}")
    return obj


def replace_checked(obj, changes: Mapping[str, Any], where: str, what: str):
    """A copy of a contract with some values changed, checked as :func:`from_table`."""
    return from_table(type(obj), {**_table(obj), **changes}, where, what)


def _table(obj) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def partial_table(cls, table: Mapping[str, Any], where: str, what: str) -> dict[str, Any]:
    """Some values of a contract ``cls``, each checked as :func:`from_table` checks it (no
    key required): a controller's start values in a machine file, which a design
    completes."""
    known = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in known:
            raise InputError(
                f"{where}: key '{key}': not a key of {what} (its keys: {', '.join(known)})"
            )
    return {key: _field_value(known[key], value, where) for key, value in table.items()}
