"""Tolerances of a circular test (``accept --tolerances T.toml``): the limits of G, G_b,
H and F per feed and per machine class, and the limits of each diagnosis.

A file (examples/accept-tolerances.toml)::

    source = "where the numbers come from"
    [classes.precision]
    [[classes.precision.feeds]]
    feed_mm_per_min = 1000       # the feed these limits are for (leave out: any feed)
    G_um = 12.0                  # circular deviation of each direction
    G_b_um = 15.0                # bidirectional circular deviation
    H_um = 6.0                   # circular hysteresis
    F_um = 8.0                   # radial deviation: the largest |F_max|, |F_min|
    [classes.precision.diagnosis]
    backlash_um = 4.0            # the diagnoses by name, each with its unit
    servo_mismatch_ms = 0.5

Lengths take any unit spelling (``_um``, ``_mm``, ``_mils``, ``_in``); the model keeps
inches. A test is judged by its class's row of the nearest feed (a tie: the lower feed,
the stricter as a rule). A figure or a diagnosis without a limit is reported, not judged.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.units import accept_spellings

__all__ = [
    "DIAGNOSIS_UNITS",
    "FIGURES",
    "FeedLimits",
    "Tolerances",
    "checked_numbers",
    "load_model",
    "load_tolerances",
]

Limit = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]

# The figures judged, each against its limit (in).
FIGURES = ("G", "G_b", "H", "F")
# The diagnoses, each with the unit of its value and of its limit in the model: lengths in
# inches; the others as their keys name them.
DIAGNOSIS_UNITS = {
    "backlash": "in",
    "reversal_spikes": "in",
    "lateral_play": "in",
    "cyclic_error": "in",
    "servo_mismatch": "ms",
    "squareness": "urad",
    "straightness": "in",
    "scale_mismatch": "ppm",
}


class FeedLimits(BaseModel):
    """The figures' limits at one feed (in; None: not judged)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    feed_in_per_min: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    G_in: Limit | None = None
    G_b_in: Limit | None = None
    H_in: Limit | None = None
    F_in: Limit | None = None

    def limit(self, figure: str) -> float | None:
        """The limit of ``figure`` (one of :data:`FIGURES`), in, or None."""
        return getattr(self, f"{figure}_in")


DiagnosisLimits = create_model(
    "DiagnosisLimits",
    __config__=ConfigDict(extra="forbid", frozen=True),
    __doc__="The diagnoses' limits, each keyed by its name and the unit of DIAGNOSIS_UNITS.",
    **{f"{name}_{unit}": (Limit | None, None) for name, unit in DIAGNOSIS_UNITS.items()},
)


class MachineClass(BaseModel):
    """One machine class: the figures' limits per feed and the diagnoses' limits."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    feeds: tuple[FeedLimits, ...]
    diagnosis: DiagnosisLimits = DiagnosisLimits()

    @model_validator(mode="after")
    def _one_row_per_feed(self):
        feeds = [f.feed_in_per_min for f in self.feeds]
        if not feeds:
            raise ValueError("feeds: give at least one row ([[classes.NAME.feeds]])")
        if None in feeds and len(feeds) > 1:
            raise ValueError("feeds: a row without feed_* applies to every feed: give it alone")
        if len(set(feeds)) < len(feeds):
            raise ValueError("feeds: two rows for one feed")
        return self


class Tolerances(BaseModel):
    """A tolerance file: where its numbers come from, and its machine classes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    source: Annotated[str, Field(min_length=1, max_length=2000)]
    classes: dict[str, MachineClass] = Field(min_length=1)
    path: str = ""

    def chosen(
        self, machine_class: str | None, asked: str = "the conditions' machine_class"
    ) -> tuple[str, MachineClass]:
        """The class to judge by: the one named (by ``asked``, for messages), or the file's
        only one.

        Raises
        ------
        InputError
            A name the file does not have, or none given where it has several.
        """
        names = ", ".join(self.classes)
        if machine_class is None:
            if len(self.classes) == 1:
                return next(iter(self.classes.items()))
            raise InputError(
                f"{self.path}: classes {names}: give machine_class in the conditions "
                "(--conditions) to choose one"
            )
        if machine_class not in self.classes:
            raise InputError(
                f"{asked}: {self.path} has no class {machine_class!r} (classes: {names})"
            )
        return machine_class, self.classes[machine_class]

    def limits(self, machine_class: str | None, feed_in_per_min: float):
        """The class's name, its row for this feed (the nearest; a tie: the lower) and its
        diagnoses' limits."""
        name, chosen = self.chosen(machine_class)

        def distance(row: FeedLimits):
            if row.feed_in_per_min is None:
                return (0.0, 0.0)
            return (abs(math.log(row.feed_in_per_min / feed_in_per_min)), row.feed_in_per_min)

        return name, min(chosen.feeds, key=distance), chosen.diagnosis


def checked_numbers(table: dict, where: str, keys, minimum: float = 0.0, strict=False) -> None:
    """Refuse, by the key as the user spelled it (before any unit is converted), a value
    of ``keys`` (all keys if None) that is not a finite number at least (``strict``: above)
    ``minimum``."""
    for key, value in table.items():
        if keys is not None and not key.startswith(tuple(keys)):
            continue
        number = isinstance(value, int | float) and not isinstance(value, bool)
        low = number and (value <= minimum if strict else value < minimum)
        if not number or not math.isfinite(value) or low:
            bound = f"{'>' if strict else '>='} {minimum:g}"
            raise InputError(f"{where}: key '{key}': a number {bound} (got {files.shown(value)})")


def _spelled(data: dict, path: Path) -> dict:
    """Length keys in inches, in each feed row and the diagnosis table."""
    feed_keys = tuple(FeedLimits.model_fields)
    diagnosis_keys = tuple(DiagnosisLimits.model_fields)
    classes = data.get("classes")
    if not isinstance(classes, dict):
        return data
    out = dict(data, classes={})
    for name, table in classes.items():
        if not isinstance(table, dict):
            out["classes"][name] = table
            continue
        where = f"{path} [classes.{name}"
        table = dict(table)
        if isinstance(table.get("feeds"), list):
            rows = []
            for k, row in enumerate(table["feeds"]):
                if isinstance(row, dict):
                    checked_numbers(row, f"{where}.feeds] row {k + 1}", None)
                    row = accept_spellings(row, feed_keys, f"{where}.feeds] row {k + 1}", False)
                rows.append(row)
            table["feeds"] = rows
        if isinstance(table.get("diagnosis"), dict):
            checked_numbers(table["diagnosis"], f"{where}.diagnosis]", None)
            table["diagnosis"] = accept_spellings(
                table["diagnosis"], diagnosis_keys, f"{where}.diagnosis]", tables=False
            )
        out["classes"][name] = table
    return out


def load_model(path: str | Path, model, prepare):
    """A TOML file read into a pydantic ``model`` that keeps the file's ``path`` (for
    messages): ``prepare(data, path)`` checks and converts the keys first.

    Raises
    ------
    InputError
        One line naming the file and the key.
    """
    path = Path(path)
    data = files.read_toml(path)
    if "path" in data:
        raise InputError(f"{path}: unknown key 'path'")
    return files.validate(model, {**prepare(data, path), "path": str(path)}, str(path))


def load_tolerances(path: str | Path) -> Tolerances:
    """Read a tolerance TOML file.

    Raises
    ------
    InputError
        One line naming the file and the key.
    """
    return load_model(path, Tolerances, _spelled)
