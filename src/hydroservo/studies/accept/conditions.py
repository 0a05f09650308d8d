"""The conditions of a circular test as ISO 230-4 asks them to be stated (``accept
--conditions C.toml``): the machine, the axes and plane, the centre, radius and feed, the
capture arc and overrun, the date, the operator and, if given, the temperature.

Lengths are keys with their unit (``radius_mm`` or ``radius_in``, ``centre_x_mm``...),
the feed ``feed_mm_per_min`` (or ``_in_per_min``); the model keeps them in inches. Bad
input is one line naming the file and the key.
"""

from __future__ import annotations

import datetime as dt
import math
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from hydroservo.io import files
from hydroservo.io.units import accept_spellings
from hydroservo.studies.accept.tolerances import checked_numbers, load_model

__all__ = ["TestConditions", "load_conditions"]

Text = Annotated[str, Field(min_length=1, max_length=200)]
PLANES = ("XY", "YZ", "ZX", "XZ")


class TestConditions(BaseModel):
    """What ISO 230-4 asks a circular test's report to state (lengths in inches).

    Attributes
    ----------
    machine : str
        The machine tested (its name, type, serial number).
    machine_class : str or None
        The tolerance file's class to judge it by (``[classes.NAME]``).
    plane : str
        The plane of the test, XY, YZ or ZX; ``axes`` the two axes moved (default from it).
    centre_x_in, centre_y_in : float or None
        The circle's centre in machine coordinates, in.
    radius_in, feed_in_per_min : float or None
        The programmed radius (in) and feed (in/min); else the command's or the data's.
    capture_arc_deg, overrun_deg : float
        The data arc (360 deg) and the arc run before and after it.
    date : datetime.date
    operator : str
    temperature_C : float or None
        The air (or machine) temperature during the test, deg C.
    instrument, controller, compensation, notes : str or None
        The measuring instrument, the CNC in use, the compensations active, remarks.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    machine: Text
    machine_class: Text | None = None
    plane: str = "XY"
    axes: tuple[Text, Text] | None = None
    centre_x_in: float | None = None
    centre_y_in: float | None = None
    radius_in: float | None = Field(default=None, gt=0.0, le=100.0)
    feed_in_per_min: float | None = Field(default=None, gt=0.0, le=1e4)
    capture_arc_deg: float = Field(default=360.0, ge=360.0, le=720.0)
    overrun_deg: float = Field(default=0.0, ge=0.0, le=360.0)
    date: dt.date
    operator: Text
    temperature_C: float | None = Field(default=None, ge=-40.0, le=80.0)
    instrument: Text | None = None
    controller: Text | None = None
    compensation: Text | None = None
    notes: Annotated[str, Field(max_length=2000)] | None = None
    path: str = Field(default="", exclude=True)  # the file read (for messages)

    @field_validator("axes", mode="before")
    @classmethod
    def _two_axes(cls, value):
        if value is not None and (not isinstance(value, list | tuple) or len(value) != 2):
            raise ValueError('two axes, such as ["X", "Y"]')
        return value

    @field_validator("plane")
    @classmethod
    def _plane(cls, value: str) -> str:
        if value.upper() not in PLANES:
            raise ValueError(f"one of {', '.join(PLANES)}")
        return value.upper()

    @property
    def moved_axes(self) -> tuple[str, str]:
        """The two axes moved: ``axes``, else the plane's letters."""
        return self.axes or (self.plane[0], self.plane[1])

    def stated(self, units) -> list[tuple[str, str]]:
        """The conditions as (name, text) rows for a report in ``units`` (a
        :class:`~hydroservo.io.units.ReportUnits`); what is not given says so."""

        def length(value):
            return "not stated" if value is None else units.length_text(value, ".6g")

        centre = (
            "not stated"
            if self.centre_x_in is None or self.centre_y_in is None
            else f"({self.centre_x_in * units.length:.6g}, "
            f"{self.centre_y_in * units.length:.6g}) {units.length_label}"
        )
        feed = (
            "not stated"
            if self.feed_in_per_min is None
            else f"{self.feed_in_per_min * units.length:.6g} {units.length_label}/min"
        )
        temperature = "not stated" if self.temperature_C is None else f"{self.temperature_C:g} C"
        rows = [
            ("machine", self.machine),
            ("plane, axes", f"{self.plane}, {' and '.join(self.moved_axes)}"),
            ("centre", centre),
            ("radius", length(self.radius_in)),
            ("feed", feed),
            ("capture arc", f"{self.capture_arc_deg:g} deg"),
            ("overrun", f"{self.overrun_deg:g} deg"),
            ("date", self.date.isoformat()),
            ("operator", self.operator),
            ("temperature", temperature),
        ]
        for name in ("machine_class", "instrument", "controller", "compensation", "notes"):
            value = getattr(self, name)
            if value:
                rows.append((name.replace("_", " "), value))
        return rows

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the date as ISO 8601 text), lengths in inches."""
        data = self.model_dump()
        data["date"] = self.date.isoformat()
        data["axes"] = list(self.moved_axes)
        return files.json_ready(data)


_LENGTH_KEYS = ("centre_x_in", "centre_y_in", "radius_in", "feed_in_per_min")


def load_conditions(path: str | Path) -> TestConditions:
    """Read a conditions TOML file (examples/accept-conditions.toml).

    Raises
    ------
    InputError
        One line naming the file and the key.
    """
    return load_model(path, TestConditions, _spelled)


def _spelled(data: dict, path: Path) -> dict:
    checked_numbers(data, str(path), ("radius_", "feed_"), strict=True)
    checked_numbers(data, str(path), ("centre_",), -math.inf)
    return accept_spellings(data, _LENGTH_KEYS, str(path), tables=False)
