"""The options of commands that read measured traces: which column is which signal, how
the rows are timed, scales, and the part of the file read (``identify --columns ...``)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import typer

from hydroservo.errors import InputError
from hydroservo.io.column_map import (
    MAX_RATE,
    MAX_SAMPLE_PERIOD,
    column_map,
    own_map,
    parse_scales,
)
from hydroservo.io.time_column import MAX_ROWS, Selection, parse_rows, parse_window, sample_period

if TYPE_CHECKING:  # the study loads the fit's libraries: imported when a file is read
    from hydroservo.studies.identify.reading import Reading

__all__ = [
    "ColumnsOption",
    "SamplePeriodOption",
    "RateOption",
    "ScaleOption",
    "WindowOption",
    "RowsOption",
    "for_file",
    "reading",
]

ColumnsOption = typer.Option(
    None,
    "--columns",
    help="Which column of the file is which signal: t=Time,xc=X1_CommandPosition,"
    "x=X1_ActualPosition:mm,yc=...,y=... (a unit after ':'; t in s or ms, or ISO 8601 "
    "timestamps), or a TOML column map, or a shipped map's name (michigan_mill).",
)
SamplePeriodOption = typer.Option(
    None,
    "--sample-period",
    help=f"Seconds between rows of a file without a time column, up to {MAX_SAMPLE_PERIOD:g}.",
)
RateOption = typer.Option(
    None,
    "--rate",
    help=f"Rows per second of a file without a time column, Hz, up to {MAX_RATE:g}.",
)
ScaleOption = typer.Option(
    None, "--scale", help="SIGNAL=FACTOR on the file's values, e.g. x=0.001 (repeatable)."
)
WindowOption = typer.Option(
    None,
    "--window",
    help="START:STOP, s from the file's first row: the rows read (both ends included).",
)
RowsOption = typer.Option(
    None,
    "--rows",
    help=f"START:STOP, data rows from 0 (STOP excluded, up to {MAX_ROWS}): the rows read.",
)


def for_file(reading: Reading, path) -> Reading:
    """The reading of one file: a shipped measurement without ``--columns`` is read with
    its own shipped map (``michigan_mill_01``: ``michigan_mill``)."""
    own = own_map(path)
    if reading.columns is not None or own is None:
        return reading
    mapping = column_map(own)
    parse_scales([f"{k}={v}" for k, v in reading.scales.items()], mapping)  # mapped signals
    return replace(reading, columns=mapping)


def reading(
    columns: str | None,
    period: float | None,
    rate: float | None,
    scale: list[str] | None,
    window: str | None,
    rows: str | None,
) -> Reading:
    """The options' :class:`~hydroservo.studies.identify.reading.Reading` (each checked:
    one line naming the option)."""
    from hydroservo.studies.identify.reading import Reading

    if columns is not None and not columns.strip():
        raise InputError("--columns: give SIGNAL=COLUMN,..., a .toml map or a shipped map")
    mapping = None if columns is None else column_map(columns)
    return Reading(
        columns=mapping,
        sample_period=sample_period(period, rate),
        scales=parse_scales(scale, mapping),
        selection=Selection(parse_rows(rows), parse_window(window)),
    )
