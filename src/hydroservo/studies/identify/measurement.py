"""Measured traces of a machine: the reader of ``hydroservo identify``.

Any table is read through a column map (``--columns``, :mod:`.reading` with
:mod:`hydroservo.io.column_map`, :mod:`hydroservo.io.table` and
:mod:`hydroservo.io.time_column`: time in s or ms, epoch or ISO 8601 timestamps, or rows
evenly spaced; scales; a row range and a time window); without one, the header names the
columns as follows.

A measurement is a CSV file with a header row. Required columns: ``t`` (s), ``xc, yc``
(the commanded slide positions) and ``x, y`` (the measured ones); optional: ``vx, vy``
(slide velocity), ``px, py`` (load pressure) and ``ix, iy`` (valve current; a drive's
motor current, in A as ``ix_a``), each fitted when present. A column name may carry its
unit as a suffix, as the tool's own traces write them (``t_s``, ``x_in``, ``x_mm``,
``vx_in_per_s``, ``px_psi``, ``ix_ma``); or the second row may give the units
(``s,in,in,mm,mm``); or ``units="mm"`` (``--units mm``) says that positions and
velocities are in millimetres. The columns the tool's traces also write but the model
does not fit (``e_p``, ``qsat_x``, ``mode_x``, ...) are read past.

What a real measurement holds is handled: uneven sampling (the simulation is read at the
measured times), a gap (a notice: the command is taken as linear across it), an empty or
NaN cell (that sample is left out of the fit; a row without its command leaves the
command interpolated), quantised values (each signal's resolution is found,
:mod:`hydroservo.io.quantisation`, and sets the least noise it is fitted with), a signal
that never changes on an axis that does not move (left out, with a notice), and
outliers (an isolated spike, :mod:`hydroservo.io.spikes`, is left out with a notice; more
than 1 % of a signal refuses the file, naming that cause). Everything else (no header,
an unknown column, a non-number, time not increasing, a position that stays put while
its command moves, a file over the size limit) is refused with the line.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError, Notice
from hydroservo.io import files
from hydroservo.io.data_files import check_data_file_size
from hydroservo.io.quantisation import Resolution, detect_resolution
from hydroservo.io.spikes import isolated_spikes
from hydroservo.io.table import table_rows
from hydroservo.motion.command import CommandTable
from hydroservo.studies.identify.reading import GAP_FACTOR, Reading, read_mapped, summary
from hydroservo.studies.identify.signals import KIND, REQUIRED, SIGNAL_UNITS, SIGNALS, UNITS, factor

__all__ = [
    "Measurement",
    "Reading",
    "load_measurement",
    "noise_level",
    "SIGNALS",
    "SIGNAL_UNITS",
]

# Columns of the tool's own traces (``evaluate --trace --trace-states``) not fitted.
READ_PAST = ("e_p", "qsat_x", "qsat_y", "mode_x", "mode_y")
MIN_ROWS = 10
NOISE_FLOOR = 1e-7  # of a signal's range: the noise of a noise-free (simulated) signal
OUTLIER_FLOOR = 5e-3  # a spike is at least this fraction of the signal's range off
MAX_OUTLIER_FRACTION = 0.01
# each signal's axis: its command, which tells a still axis from a stuck sensor
_AXIS = {name: f"{name[-1]}c" for name in SIGNALS}


def noise_level(values: np.ndarray) -> float:
    """The noise level (standard deviation) of a densely sampled smooth signal.

    The third difference of the samples removes a smooth signal (to its third derivative
    times the step cubed) and leaves the noise, its variance multiplied by 20; the
    median absolute deviation makes the estimate robust to kinks (friction events,
    corners) and outliers.

    Parameters
    ----------
    values : ndarray
        The samples (NaN left out).

    Returns
    -------
    float
        Same unit as the samples; 0.0 for fewer than 8 finite samples.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 8:
        return 0.0
    d3 = np.diff(v, 3)
    mad = np.median(np.abs(d3 - np.median(d3)))
    return float(1.4826 * mad / math.sqrt(20.0))


@dataclass(frozen=True, eq=False)
class Measurement:
    """One measured experiment, in inches, seconds, psi and ma, time from its first row.

    Attributes
    ----------
    source : str
        The file it was read from.
    t : ndarray
        Times of the rows, s, from 0 (the first row's time ``t0_s`` subtracted).
    xc, yc : ndarray
        Commanded positions, in (NaN where a row had none).
    signals : dict
        Measured signals by name (of ``SIGNALS``), NaN where a sample is missing or was
        left out as an outlier.
    lines : ndarray of int
        The file line of each row, for messages.
    t0_s : float
        The time of the first row in the file, s.
    notes : tuple of str
        What was handled on reading (gaps, outliers, NaN samples, quantisation).
    resolution : dict
        Each signal's :class:`~hydroservo.io.quantisation.Resolution`, found in the file's
        own unit on reading; a signal without one (a measurement made in code) has it
        found from its values when asked (:meth:`resolutions`).
    read : dict
        How the file was read: its data rows (``file_rows``), the part read
        (``selection``), how the rows are timed (``time``), each signal's column, unit
        and scale (``columns``); :meth:`summary` adds what the rows show.
    """

    source: str
    t: np.ndarray
    xc: np.ndarray
    yc: np.ndarray
    signals: dict[str, np.ndarray]
    lines: np.ndarray
    t0_s: float = 0.0
    notes: tuple[str, ...] = field(default=())
    resolution: dict[str, Resolution] = field(default_factory=dict)
    read: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        names = ",".join(self.signals)
        return (
            f"Measurement({Path(self.source).name}: {self.t.size} rows, "
            f"t = 0 .. {self.duration:g} s, signals {names})"
        )

    @property
    def duration(self) -> float:
        """Time from the first to the last row, s."""
        return float(self.t[-1])

    def command(self) -> CommandTable:
        """The measured command as a table (the rows that have it), to simulate from."""
        keep = np.isfinite(self.xc) & np.isfinite(self.yc)
        return CommandTable(self.t[keep], self.xc[keep], self.yc[keep])

    def resolutions(self) -> dict[str, Resolution]:
        """Each signal's resolution: as read, else found from its values."""
        return {
            name: self.resolution.get(name) or detect_resolution(v)
            for name, v in self.signals.items()
        }

    def noise(self) -> dict[str, float]:
        """The noise level of each signal: estimated from its samples
        (:func:`noise_level`), and at least the quantisation noise ``q / sqrt(12)`` of its
        finest resolution ``q``."""
        out = {}
        for name, resolution in self.resolutions().items():
            v = self.signals[name]
            floor = resolution.noise_floor(v)
            floor = floor[floor > 0]
            out[name] = max(noise_level(v), float(floor.min()) if floor.size else 0.0)
        return out

    def noise_per_sample(self) -> dict[str, np.ndarray]:
        """Each sample's noise level: the signal's :meth:`noise`, or the quantisation
        noise of that sample's own resolution where it is coarser (values kept to a
        number of significant figures are coarser where they are larger)."""
        levels = self.noise()
        return {
            name: np.maximum(levels[name], resolution.noise_floor(self.signals[name]))
            for name, resolution in self.resolutions().items()
        }

    def summary(self) -> dict[str, Any]:
        """What was read: rows, rate (or its spread), span, resolution per signal in the
        units read, gaps (:func:`hydroservo.studies.identify.reading.summary`)."""
        return summary(self)

    def to_dict(self) -> dict[str, Any]:
        """What was read, JSON-ready (no samples)."""
        return files.json_ready(
            {
                "source": self.source,
                "rows": int(self.t.size),
                "duration_s": self.duration,
                "t0_s": self.t0_s,
                "signals": list(self.signals),
                "resolution": {
                    name: r.to_dict(self.signals[name]) for name, r in self.resolutions().items()
                },
                "notes": list(self.notes),
                "read": self.summary(),
            }
        )


def _column(name: str, unit_row: str | None, units: str | None, where: str):
    """The base name of a header cell, its factor to the unit inside and that unit."""
    base, suffix = name, None
    if name not in KIND and name not in READ_PAST:
        for known in sorted((*KIND, *READ_PAST), key=len, reverse=True):
            if name.startswith(known + "_"):
                base, suffix = known, name[len(known) + 1 :]
                break
    if base in READ_PAST:
        return base, math.nan, ""
    if base not in KIND:
        expected = ", ".join((*REQUIRED, *SIGNALS[2:]))
        raise InputError(
            f"{where}: unknown column {name!r} (expected {expected}; a file of other "
            f"columns: map them with --columns SIGNAL=COLUMN,...)"
        )
    unit = suffix if suffix is not None else unit_row
    return (base, *factor(base, unit, units, f"{where}: column {name!r}"))


def _number(text: str) -> float:
    """A cell's value: empty or NaN is NaN (a missing sample); else a float."""
    text = text.strip()
    if not text or text.lower() in ("nan", "na", "-nan"):
        return math.nan
    return float(text)


def load_measurement(
    path: str | Path, units: str | None = None, reading: Reading | None = None
) -> Measurement:
    """Read a measurement: a CSV named as the module says, or any table with a column map.

    Parameters
    ----------
    path : str or Path
    units : {None, "in", "mm"}, optional
        The unit of positions and velocities without a unit of their own (default in;
        over a column map's ``units``).
    reading : Reading, optional
        A column map (``--columns``), a sample period for a file without time, scales,
        the rows or time window read (:class:`~hydroservo.studies.identify.reading.Reading`).

    Returns
    -------
    Measurement

    Raises
    ------
    InputError
        One line naming the file and the line of the first problem, or the option.
    """
    if units not in (None, "in", "mm"):
        raise InputError(f"--units: must be in or mm, got {units!r}")
    path = Path(path)
    reading = reading or Reading()
    if reading.columns is not None:
        columns, values, lines, header_line, facts = read_mapped(path, units, reading)
    else:
        columns, values, lines, header_line, facts = _read_named(path, units, reading)
    facts["file_rows"] = int(lines.size)
    facts["selection"] = reading.selection.describe()
    if reading.selection:
        i, to_seconds = columns["t"]
        t = (values[:, i] - values[0, i]) * to_seconds if lines.size else values[:, i]
        keep = reading.selection.keep(t, str(path))
        values, lines = values[keep], lines[keep]
    return _measurement(path, columns, values, lines, header_line, facts)


def _read_named(path: Path, units: str | None, reading: Reading):
    """A CSV whose header names its columns (``t,xc,yc,x,y``, with unit suffixes or a
    row of units): its columns, values, lines, header line and what was read."""
    check_data_file_size(path, "measurement")
    text = files.read_text(path, "CSV")
    rows = table_rows(text, ",", path)
    first = next(rows, None)
    if first is None:
        raise InputError(f"{path}: line 1: empty file; expected the header t,xc,yc,x,y")
    header_line, header = first
    names = [c.strip() for c in header]
    unit_row: list[str | None] = [None] * len(names)
    pending = next(rows, None)
    if pending is not None and _is_unit_row(pending[1]):
        unit_line, cells = pending
        if len(cells) != len(names):
            raise InputError(
                f"{path}: line {unit_line}: {len(cells)} units for {len(names)} columns"
            )
        unit_row = [c.strip() or None for c in cells]
        pending = None
    columns: dict[str, tuple[int, float]] = {}
    described = {}
    for i, name in enumerate(names):
        base, to_inside, unit = _column(name, unit_row[i], units, f"{path}: line {header_line}")
        if base in columns:
            raise InputError(f"{path}: line {header_line}: column {base!r} given twice")
        scale = reading.scale(base)
        columns[base] = (i, to_inside * scale)
        if base not in READ_PAST:
            described[base] = {"column": name, "unit": unit, "scale": scale}
    unknown = sorted(set(reading.scales) - set(described))
    if unknown:
        raise InputError(f"--scale {unknown[0]}: {path} has no signal {unknown[0]!r}")
    period = reading.period
    if period is not None and "t" in columns:
        raise InputError(
            f"{path}: line {header_line}: has a time column t; --sample-period and --rate "
            f"are for files without one"
        )
    missing = [c for c in REQUIRED if c not in columns and not (c == "t" and period)]
    if missing:
        raise InputError(
            f"{path}: line {header_line}: missing column(s) {', '.join(missing)} "
            f"(expected the header t,xc,yc,x,y with optional vx,vy,px,py,ix,iy; without a "
            f"time column give --sample-period; other names: --columns)"
        )
    # the rows parsed one at a time into one array (a row is never more than a line)
    most = text.count("\n") + 1
    del text
    width = len(names) + (period is not None)
    values = np.empty((most, width))
    lines = np.empty(most, dtype=np.int64)
    k = 0
    for number, row in rows if pending is None else _chain(pending, rows):
        if len(row) != len(names):
            raise InputError(
                f"{path}: line {number}: expected {len(names)} values ({','.join(names)}), "
                f"got {len(row)}"
            )
        try:
            values[k, : len(names)] = [_number(c) for c in row]
        except ValueError:
            raise InputError(
                f"{path}: line {number}: not a number in {','.join(row)[:60]!r}"
            ) from None
        lines[k] = number
        k += 1
    values, lines = values[:k], lines[:k]
    if period is not None:
        values[:, -1] = np.arange(k) * period
        columns["t"] = (width - 1, 1.0)
        time = f"no time column: rows every {period:g} s"
    else:
        time = f"column {described['t']['column']!r}, in {described['t']['unit']}"
    infinite = np.flatnonzero(np.isinf(values).any(axis=1))
    if infinite.size:
        raise InputError(f"{path}: line {lines[infinite[0]]}: values must be finite numbers")
    return columns, values, lines, header_line, {"time": time, "columns": described}


def _chain(first, rest):
    yield first
    yield from rest


def _is_unit_row(cells: list[str]) -> bool:
    """A row of unit names: no cell is a number, and some are known units."""
    known = {u for kind in UNITS.values() for u in kind}
    words = [c.strip().strip("[]()").strip().lower() for c in cells]
    for word in words:
        try:
            float(word)
            return False
        except ValueError:
            pass
    return any(w in known for w in words)


def _measurement(path, columns, values, lines, header_line, read=None) -> Measurement:
    """Checks on the rows read and what is handled (gaps, NaN, outliers)."""
    if len(lines) < MIN_ROWS:
        last = int(lines[-1]) if len(lines) else header_line
        raise InputError(f"{path}: line {last}: needs at least {MIN_ROWS} rows, got {len(lines)}")

    def col(name):
        i, factor = columns[name]
        return values[:, i] * factor

    t = col("t")
    if np.any(np.isnan(t)):
        k = int(np.flatnonzero(np.isnan(t))[0])
        raise InputError(f"{path}: line {lines[k]}: no time t in this row")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise InputError(
            f"{path}: line {lines[k]}: time {t[k]:g} s does not increase "
            f"(previous row {t[k - 1]:g} s)"
        )
    from hydroservo.motion.segments import MAX_COORDINATE

    notes = []
    xc, yc = col("xc"), col("yc")
    with np.errstate(invalid="ignore"):
        far = np.abs(np.concatenate([xc, yc])) > MAX_COORDINATE
    if np.any(far):
        k = int(np.flatnonzero(far)[0]) % len(lines)
        raise InputError(f"{path}: line {lines[k]}: command beyond +-{MAX_COORDINATE:g} in")
    commanded = np.isfinite(xc) & np.isfinite(yc)
    if commanded.sum() < 2:
        raise InputError(f"{path}: line {lines[0]}: fewer than two rows have the command xc, yc")
    if not commanded[0]:
        raise InputError(
            f"{path}: line {lines[0]}: the first row needs the command xc, yc (the "
            f"experiment starts from it)"
        )
    if not commanded.all():
        notes.append(
            f"{int((~commanded).sum())} row(s) without the command (first line "
            f"{lines[np.flatnonzero(~commanded)[0]]}): the command is interpolated there"
        )
    median = float(np.median(steps))
    gaps = np.flatnonzero(steps > GAP_FACTOR * median)
    if gaps.size:
        k = int(gaps[0]) + 1
        notes.append(
            f"{gaps.size} gap(s) in the samples, the first {steps[k - 1]:.4g} s before line "
            f"{lines[k]} (median spacing {median:.3g} s): the command is taken as linear "
            f"across it, the samples either side are fitted"
        )
    signals, resolution = {}, {}
    for name in SIGNALS:
        if name not in columns:
            continue
        i, factor = columns[name]
        v = values[:, i] * factor
        finite = np.isfinite(v)
        if finite.sum() < MIN_ROWS:
            raise InputError(
                f"{path}: column {name!r}: fewer than {MIN_ROWS} samples are numbers "
                f"(an empty column: leave it out)"
            )
        if not finite.all():
            notes.append(
                f"{name}: {int((~finite).sum())} sample(s) empty or NaN (first line "
                f"{lines[np.flatnonzero(~finite)[0]]}): left out of the fit"
            )
        command = xc if _AXIS[name] == "xc" else yc
        if np.ptp(v[finite]) == 0:
            _constant(path, name, float(v[finite][0]), command, lines, notes)
        else:
            resolution[name] = detect_resolution(values[finite, i], factor)
            v = _without_spikes(path, name, t, v, lines, resolution[name], notes)
        signals[name] = v
    if not resolution and np.ptp(xc[commanded]) == 0 and np.ptp(yc[commanded]) == 0:
        raise InputError(
            f"{path}: line {lines[0]}: nothing moves: the command and every measured "
            f"signal keep one value in every row, so there is nothing to identify"
        )
    for name, r in resolution.items():
        v = signals[name]
        quantum = float(r.noise_floor(v).max())
        if quantum > max(noise_level(v), NOISE_FLOOR * float(np.nanmax(v) - np.nanmin(v))):
            notes.append(
                f"{name}: its values lie on {r.describe(v, SIGNAL_UNITS[name])}: the "
                f"quantisation noise (step / sqrt(12)) sets its noise level"
            )
    for note in notes:
        warnings.warn(f"{path}: {note}", Notice, stacklevel=3)
    return Measurement(
        source=str(path),
        t=t - t[0],
        xc=xc,
        yc=yc,
        signals=signals,
        lines=lines,
        t0_s=float(t[0]) + (read or {}).get("t_origin_s", 0.0),
        notes=tuple(notes),
        resolution=resolution,
        read=read or {},
    )


def _constant(path, name: str, value: float, command, lines, notes: list[str]) -> None:
    """A signal with one value in every row: a stuck or wrong column if its axis's
    command moves (refused), else an axis that stands still (left out of the fit)."""
    axis = _AXIS[name]
    moved = float(np.nanmax(command) - np.nanmin(command))
    if moved > 0:
        raise InputError(
            f"{path}: line {lines[0]}: column {name!r} keeps one value ({value:g} "
            f"{SIGNAL_UNITS[name]}) in every row while its command {axis} moves "
            f"{moved:.3g} in: it is not this axis's signal (a wrong column, or a sensor "
            f"that was not logged)"
        )
    notes.append(
        f"{name}: one value in every row, on an axis that does not move: left out of the "
        f"fit (it holds nothing to fit)"
    )


def _without_spikes(path, name: str, t, v, lines, resolution: Resolution, notes: list[str]):
    """The signal with its isolated spikes (:mod:`hydroservo.io.spikes`) left out (NaN),
    with a notice; more than ``MAX_OUTLIER_FRACTION`` of them refuses the file."""
    from hydroservo.io.spikes import SIGMAS

    finite = np.isfinite(v)
    count = int(finite.sum())
    sigma = np.maximum(noise_level(v), resolution.noise_floor(v))
    floor = OUTLIER_FLOOR * float(np.ptp(v[finite]))
    most = int(MAX_OUTLIER_FRACTION * count)
    bad = isolated_spikes(t, v, sigma, floor, most)
    if bad.size > most:
        raise InputError(
            f"{path}: line {lines[bad[0]]}: column {name!r}: {bad.size} of {count} samples "
            f"are outliers, more than {100 * MAX_OUTLIER_FRACTION:g} %: isolated spikes, "
            f"each more than {SIGMAS:g} noise levels ({np.median(sigma[finite]):.3g} "
            f"{SIGNAL_UNITS[name]}) off "
            f"the smooth curve through its neighbours, which agree with it. The sensor or "
            f"its logging glitches: clean the column, or leave it out"
        )
    if bad.size == 0:
        return v
    v = v.copy()
    v[bad] = math.nan
    notes.append(
        f"{name}: {bad.size} outlier(s) (isolated spikes) left out of the fit (line "
        f"{', '.join(str(lines[b]) for b in bad[:5])}{', ...' if bad.size > 5 else ''})"
    )
    return v
