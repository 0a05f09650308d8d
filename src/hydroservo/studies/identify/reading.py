"""How a measured file is read (a column map, the rows' times, the part read), the reading
of a mapped table, and the summary of what was read.

A :class:`Reading` gathers ``--columns`` (:mod:`hydroservo.io.column_map`),
``--sample-period`` / ``--rate``, ``--scale``, ``--rows`` and ``--window``
(:mod:`hydroservo.io.time_column`); :func:`hydroservo.studies.identify.measurement.load_measurement`
reads a file with it. :func:`summary` says what was read (rows, rate or its spread,
time span, resolution per signal in the file's units, gaps) and :func:`summary_lines`
says it in words: the first lines of ``identify``'s output and report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io.column_map import ColumnMap
from hydroservo.io.table import read_table
from hydroservo.io.time_column import Selection, describe_numbers, is_timestamp, timestamps
from hydroservo.studies.identify.signals import KIND, REQUIRED, SIGNAL_UNITS, SIGNALS, factor

__all__ = ["Reading", "read_mapped", "summary", "summary_lines", "GAP_FACTOR", "UNEVEN"]

GAP_FACTOR = 20.0  # a sample spacing this many times the median one is a gap
UNEVEN = 0.01  # spacings this far (relative) from the median make the rate uneven


@dataclass(frozen=True)
class Reading:
    """How to read a measured file.

    Attributes
    ----------
    columns : ColumnMap or None
        Which column is which signal; None: the header names them (``t,xc,yc,x,y``).
    sample_period : float or None
        Seconds between rows of a file without a time column (over the map's own).
    scales : dict
        ``{signal: factor}`` applied to the file's values (over the map's own).
    selection : Selection
        The rows read (``--rows``, ``--window``).
    """

    columns: ColumnMap | None = None
    sample_period: float | None = None
    scales: dict[str, float] = field(default_factory=dict)
    selection: Selection = field(default_factory=Selection)

    @property
    def period(self) -> float | None:
        """The rows' spacing when they carry no time: given, else the map's."""
        if self.sample_period is not None:
            return self.sample_period
        return None if self.columns is None else self.columns.sample_period

    def scale(self, signal: str) -> float:
        """The factor on a signal's values."""
        if signal in self.scales:
            return self.scales[signal]
        return 1.0 if self.columns is None else self.columns.scale(signal)


def _signal_check(mapping: ColumnMap, period: float | None) -> None:
    """Every mapped signal known; the required ones mapped; time xor a sample period."""
    for signal, mapped in mapping.columns.items():
        if signal not in KIND:
            known = ", ".join((*REQUIRED, *SIGNALS[2:]))
            raise InputError(f"{mapped.where}: unknown signal {signal!r} (known: {known})")
    if "t" in mapping.columns and period is not None:
        raise InputError(
            f"{mapping.source}: maps a time column t and gives a sample period: the rows are "
            f"timed by one or the other"
        )
    need = [s for s in REQUIRED if s not in mapping.columns and not (s == "t" and period)]
    if need:
        raise InputError(
            f"{mapping.source}: maps no {', '.join(need)} (needed: t or a sample period, "
            f"and xc, yc, x, y; the command and position of each axis)"
        )


def _number(text: str) -> float:
    text = text.strip()
    if not text or text.lower() in ("nan", "na", "-nan"):
        return math.nan
    return float(text)


def read_mapped(path: Path, units: str | None, reading: Reading):
    """A table read with a column map.

    Returns
    -------
    columns : dict
        ``{signal: (index into values, factor to the unit inside)}``, ``t`` among them
        (seconds from the first data row).
    values : ndarray
        One row per data row of the file, one column per signal.
    lines : ndarray of int
    header_line : int
    facts : dict
        What was read, for :func:`summary`: ``time``, ``columns``, ``delimiter``.
    """
    mapping = reading.columns
    assert mapping is not None
    period = reading.period
    _signal_check(mapping, period)
    units = units or mapping.units
    table = read_table(path, [m.column for m in mapping.columns.values()])
    lines = np.asarray(table.lines, dtype=np.int64)
    names = list(mapping.columns)
    values = np.empty((lines.size, len(names) + (period is not None)))
    columns, described, t0 = {}, {}, 0.0
    where_file = f"{path}"
    for k, signal in enumerate(names):
        mapped = mapping.columns[signal]
        cells = table.cells[mapped.column]
        to_inside, unit = factor(signal, mapped.unit, units, f"{mapped.where} {signal}")
        scale = reading.scale(signal)
        if signal == "t" and cells and is_timestamp(cells[0]):
            if mapped.unit is not None:
                raise InputError(
                    f"{mapped.where} t: column {mapped.column!r} holds ISO 8601 timestamps, "
                    f"which carry their own unit: leave out {mapped.unit!r}"
                )
            values[:, k], t0 = timestamps(cells, f"{path}: column {mapped.column!r}", lines)
            first = datetime.fromtimestamp(t0, UTC).isoformat(timespec="milliseconds")
            time = f"ISO 8601 timestamps in column {mapped.column!r} (the first {first})"
            to_inside, unit, scale = 1.0, "s", 1.0
        else:
            for row, text in enumerate(cells):
                try:
                    values[row, k] = _number(text)
                except ValueError:
                    raise InputError(
                        f"{path}: line {lines[row]}: column {mapped.column!r} ({signal}): "
                        f"{text.strip()[:40]!r} is not a number"
                    ) from None
            if signal == "t":
                t0 = values[0, k] * to_inside * scale if lines.size else 0.0
                time = f"column {mapped.column!r}, {describe_numbers(t0 / to_inside, unit)}"
                values[:, k] -= values[0, k] if lines.size else 0.0  # exact for epoch times
        columns[signal] = (k, to_inside * scale)
        described[signal] = {"column": mapped.column, "unit": unit, "scale": scale}
    if period is not None:
        values[:, -1] = np.arange(lines.size) * period
        columns["t"] = (len(names), 1.0)
        time = f"no time column: rows every {period:g} s"
    infinite = np.flatnonzero(np.isinf(values).any(axis=1))
    if infinite.size:
        raise InputError(f"{where_file}: line {lines[infinite[0]]}: values must be finite numbers")
    facts = {"time": time, "columns": described, "delimiter": table.delimiter}
    facts["t_origin_s"] = float(t0) if "t" in mapping.columns else 0.0
    return columns, values, lines, table.header_line, facts


def _spacing(t: np.ndarray) -> dict:
    steps = np.diff(t)
    if steps.size == 0:
        return {"rate_hz": math.nan, "spacing_s": {"median": math.nan}, "even": True}
    median = float(np.median(steps))
    regular = steps[steps <= GAP_FACTOR * median]
    low, high = float(regular.min()), float(regular.max())
    return {
        "rate_hz": 1.0 / median if median > 0 else math.nan,
        "spacing_s": {"median": median, "min": low, "max": high},
        "even": bool(high - low <= UNEVEN * median),
    }


def _gaps(t: np.ndarray, lines: np.ndarray) -> dict:
    steps = np.diff(t)
    if steps.size == 0:
        return {"count": 0}
    median = float(np.median(steps))
    gaps = np.flatnonzero(steps > GAP_FACTOR * median)
    if gaps.size == 0:
        return {"count": 0}
    longest = int(gaps[np.argmax(steps[gaps])])
    return {
        "count": int(gaps.size),
        "total_s": float(steps[gaps].sum()),
        "longest_s": float(steps[longest]),
        "longest_before_line": int(lines[longest + 1]),
    }


def summary(m) -> dict:
    """What was read of a measurement, JSON-ready.

    Parameters
    ----------
    m : Measurement

    Returns
    -------
    dict
        ``source``, ``rows`` (read), ``file_rows``, ``selection``, ``time`` (how the rows
        are timed), ``t0_s``, ``span_s``, ``rate_hz`` and ``spacing_s`` (median, min, max:
        the spread of an uneven rate), ``even``, ``gaps``, ``columns`` and ``resolution``
        (per signal, in the unit it was read in: ``step``, ``coarsest_step``,
        ``significant_figures``, ``unit``).
    """
    read = dict(m.read)
    columns = read.get("columns", {})
    resolution = {}
    for name, r in m.resolutions().items():
        entry = r.to_dict(m.signals[name])
        read_as = columns.get(name)
        inside = abs(r.factor / read_as["scale"]) if read_as else 1.0
        for key in ("step", "coarsest_step"):
            entry[key] = entry[key] / inside
        entry["unit"] = read_as["unit"] if read_as else SIGNAL_UNITS[name]
        resolution[name] = entry
    return {
        "source": m.source,
        "rows": int(m.t.size),
        "file_rows": int(read.get("file_rows", m.t.size)),
        "selection": read.get("selection", ""),
        "time": read.get("time", "column t, in s"),
        "t0_s": m.t0_s,
        "span_s": m.duration,
        **_spacing(m.t),
        "gaps": _gaps(m.t, m.lines),
        "columns": columns,
        "resolution": resolution,
    }


def _resolution_words(entry: dict) -> str:
    unit = f" {entry['unit']}" if entry.get("unit") else ""
    if not entry["step"] and not entry["coarsest_step"]:
        return "not quantised"
    if entry["coarsest_step"] <= entry["step"] * 1.001:
        return f"{entry['step']:.3g}{unit}"
    figures = entry.get("significant_figures")
    within = f"{entry['step']:.3g} to {entry['coarsest_step']:.3g}{unit}"
    return f"{figures} significant figures ({within})" if figures else within


def summary_lines(info: dict) -> list[str]:
    """A :func:`summary` in words: what was read, its timing, resolution and gaps."""
    name = Path(info["source"]).name
    part = f" ({info['selection']})" if info.get("selection") else ""
    columns = ", ".join(
        f"{s}={c['column']} ({c['unit']}" + (f" x{c['scale']:g})" if c["scale"] != 1 else ")")
        for s, c in info.get("columns", {}).items()
        if s != "t"
    )
    lines = [f"read {name}: {info['rows']} of {info['file_rows']} rows{part}"]
    if columns:
        lines.append(f"  columns: {columns}")
    spacing = info["spacing_s"]
    if info["even"]:
        every = "" if "rows every" in info["time"] else f" (every {spacing['median']:.4g} s)"
        rate = f"{info['rate_hz']:.4g} Hz{every}"
    else:
        rate = (
            f"uneven, {info['rate_hz']:.4g} Hz median (spacing {spacing['min']:.4g} to "
            f"{spacing['max']:.4g} s)"
        )
    lines.append(
        f"  time: {info['time']}; rate {rate}; span {info['span_s']:.4g} s from "
        f"{info['t0_s']:.6g} s"
    )
    if info["resolution"]:
        lines.append(
            "  resolution: "
            + ", ".join(f"{k} {_resolution_words(v)}" for k, v in info["resolution"].items())
        )
    gaps = info["gaps"]
    if gaps["count"]:
        lines.append(
            f"  gaps: {gaps['count']}, {gaps['total_s']:.4g} s in all, the longest "
            f"{gaps['longest_s']:.4g} s before line {gaps['longest_before_line']}"
        )
    else:
        lines.append("  gaps: none")
    return lines
