"""Which column of a measured table is which signal: the column map of ``--columns``.

A column map names, for each signal the tool reads (``t, xc, yc, x, y, vx, ...``), the
column of the user's file that holds it, optionally with the column's unit and a scale
factor. It is given inline::

    --columns t=Time:ms,xc=X1_CommandPosition:mm,x=X1_ActualPosition:mm,yc=...,y=...

or as a small TOML file (``--columns map.toml``, or the name of a shipped one)::

    sample_period = 0.1      # s: no time column, rows evenly spaced (or rate = 10, Hz)
    units = "mm"             # the unit of positions and speeds without a unit of their own

    [columns]
    xc = "X1_CommandPosition"
    x = "X1_ActualPosition:mm"
    vx = { column = "X1_ActualVelocity", unit = "mm/s", scale = 1.0 }

    [scale]                  # optional: a factor per signal, applied to the file's values
    x = 1.0

A column's name is everything before the last ``:``, so a name may hold spaces or
colons as long as a unit follows (``t=Time (s):s``). What the signals and their units
are is the reader's business (:mod:`hydroservo.studies.identify.measurement`): this module
reads the map, and refuses in one line, naming the option or the file and key, what is
malformed in itself: an entry without ``=``, a signal mapped twice, one column given to
two signals, a scale that is not a finite non-zero number, an unknown key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files

__all__ = [
    "ColumnMap",
    "MappedColumn",
    "MAX_RATE",
    "MAX_SAMPLE_PERIOD",
    "MAX_SCALE",
    "column_map",
    "parse_scales",
    "own_map",
    "shipped_maps",
    "shipped_measurement",
    "shipped_measurements",
]

MAX_ENTRIES = 32  # signals a map may name (the tool reads a dozen)
MAX_SPEC_CHARS = 4000  # an inline --columns
MAX_MAP_BYTES = 64 * 1024  # a column-map TOML file
MAX_SCALE = 1e9  # |scale| and 1/|scale|
MAX_SAMPLE_PERIOD = 3600.0  # s
MAX_RATE = 1e7  # Hz
KEYS = ("columns", "scale", "units", "sample_period", "rate")
SHIPPED = "measurements"  # the shipped maps' folder under hydroservo/data


@dataclass(frozen=True)
class MappedColumn:
    """One signal's column.

    Attributes
    ----------
    column : str
        The column's name in the file's header.
    unit : str or None
        The column's unit as given in the map (None: the reader's default).
    scale : float
        A factor applied to the file's values (before the unit's conversion).
    where : str
        Where it was given, for messages (``"--columns"``, ``"map.toml: columns.x"``).
    """

    column: str
    unit: str | None = None
    scale: float = 1.0
    where: str = "--columns"


@dataclass(frozen=True)
class ColumnMap:
    """A file's columns by signal, and how its rows are timed.

    Attributes
    ----------
    columns : dict
        ``{signal: MappedColumn}``, in the order given.
    sample_period : float or None
        Seconds between rows when the file has no time column (the map's
        ``sample_period``, or ``1 / rate``).
    units : str or None
        The unit of positions and speeds without one of their own (``"mm"``, ``"in"``).
    source : str
        Where the map came from (``"--columns"`` or the file), for messages.
    """

    columns: dict[str, MappedColumn]
    sample_period: float | None = None
    units: str | None = None
    source: str = "--columns"
    scales: dict[str, float] = field(default_factory=dict)

    def scale(self, signal: str) -> float:
        """The factor applied to a signal's values: ``--scale`` or the map's."""
        if signal in self.scales:
            return self.scales[signal]
        mapped = self.columns.get(signal)
        return mapped.scale if mapped is not None else 1.0

    def with_scales(self, scales: dict[str, float]) -> ColumnMap:
        """The map with ``scales`` (``--scale``) over its own factors."""
        return replace(self, scales={**self.scales, **scales})

    def describe(self) -> str:
        """``"t=Time:ms, x=X1_ActualPosition:mm (x0.001)"``: the map in one line."""
        parts = []
        for signal, m in self.columns.items():
            text = f"{signal}={m.column}" + (f":{m.unit}" if m.unit else "")
            scale = self.scale(signal)
            parts.append(text + (f" (x{scale:g})" if scale != 1.0 else ""))
        return ", ".join(parts)


def _scale(value, where: str) -> float:
    """A scale factor: a finite number, not zero, within ``MAX_SCALE`` either way."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise InputError(f"{where}: scale {value!r} is not a number") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: scale must be a finite number, got {value!r}")
    if value == 0 or not 1 / MAX_SCALE <= abs(value) <= MAX_SCALE:
        raise InputError(
            f"{where}: scale {value!r} must be non-zero, from {1 / MAX_SCALE:g} to "
            f"{MAX_SCALE:g} in size"
        )
    return float(value)


def _column_and_unit(text: str, where: str) -> tuple[str, str | None]:
    """``"X1_ActualPosition:mm"`` -> ``("X1_ActualPosition", "mm")``."""
    name, sep, unit = text.rpartition(":")
    if not sep:
        name, unit = text, ""
    name, unit = name.strip(), unit.strip()
    if not name:
        raise InputError(f"{where}: {text!r} names no column (expected COLUMN or COLUMN:UNIT)")
    return name, unit or None


def _add(columns: dict[str, MappedColumn], signal: str, mapped: MappedColumn) -> None:
    """Add one signal's column, refusing a signal or a column given twice."""
    if not signal:
        raise InputError(f"{mapped.where}: an entry names no signal (expected SIGNAL=COLUMN)")
    if signal in columns:
        raise InputError(
            f"{mapped.where}: signal {signal!r} is mapped twice ({columns[signal].column!r} "
            f"and {mapped.column!r})"
        )
    for other, m in columns.items():
        if m.column == mapped.column:
            raise InputError(
                f"{mapped.where}: column {mapped.column!r} is given to both {other!r} and "
                f"{signal!r}"
            )
    if len(columns) >= MAX_ENTRIES:
        raise InputError(f"{mapped.where}: more than {MAX_ENTRIES} signals mapped")
    columns[signal] = mapped


def _inline(spec: str, option: str) -> ColumnMap:
    """``t=Time:ms,x=X1:mm,...`` -> a map."""
    if len(spec) > MAX_SPEC_CHARS:
        raise InputError(f"{option}: longer than {MAX_SPEC_CHARS} characters")
    columns: dict[str, MappedColumn] = {}
    for entry in spec.split(","):
        if not entry.strip():
            continue
        signal, sep, text = entry.partition("=")
        if not sep:
            raise InputError(
                f"{option}: {entry.strip()!r} is not SIGNAL=COLUMN (e.g. x=X1_ActualPosition:mm)"
            )
        name, unit = _column_and_unit(text, f"{option} {signal.strip()}")
        _add(columns, signal.strip(), MappedColumn(name, unit, 1.0, option))
    if not columns:
        raise InputError(f"{option}: maps no column (expected e.g. t=Time,xc=...,x=...)")
    return ColumnMap(columns, source=option)


def _period(data: dict, where: str) -> float | None:
    """The map's ``sample_period`` (s) or ``rate`` (Hz), as a period."""
    from hydroservo.io.options import positive

    if "sample_period" in data and "rate" in data:
        raise InputError(f"{where}: give sample_period or rate, not both")
    if "sample_period" in data:
        return positive(data["sample_period"], f"{where}: sample_period", MAX_SAMPLE_PERIOD, "s")
    if "rate" in data:
        return 1.0 / positive(data["rate"], f"{where}: rate", MAX_RATE, "Hz")
    return None


def _from_toml(path: Path) -> ColumnMap:
    """A column-map TOML file (see the module's description)."""
    from hydroservo.io.data_files import check_data_file_size

    check_data_file_size(path, "column-map", MAX_MAP_BYTES)
    try:
        data = tomllib.loads(files.read_text(path, "TOML"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r} (known: {', '.join(KEYS)})")
    table = data.get("columns")
    if not isinstance(table, dict) or not table:
        raise InputError(f'{path}: needs a [columns] table, e.g. x = "X1_ActualPosition"')
    columns: dict[str, MappedColumn] = {}
    for signal, entry in table.items():
        where = f"{path}: columns.{signal}"
        if isinstance(entry, str):
            name, unit = _column_and_unit(entry, where)
            scale = 1.0
        elif isinstance(entry, dict):
            extra = sorted(set(entry) - {"column", "unit", "scale"})
            if extra or not isinstance(entry.get("column"), str):
                raise InputError(
                    f'{where}: expected {{ column = "NAME", unit = "mm", scale = 1.0 }}'
                )
            name, unit = entry["column"].strip(), entry.get("unit")
            if not name or (unit is not None and not isinstance(unit, str)):
                raise InputError(f"{where}: column must be a name and unit a word")
            scale = _scale(entry.get("scale", 1.0), where)
        else:
            raise InputError(f"{where}: expected a column name, got {entry!r}")
        _add(columns, signal, MappedColumn(name, unit, scale, where))
    scales = data.get("scale", {})
    if not isinstance(scales, dict):
        raise InputError(f"{path}: scale must be a table of SIGNAL = FACTOR")
    units = data.get("units")
    if units is not None and units not in ("in", "mm"):
        raise InputError(f'{path}: units: must be "in" or "mm", got {units!r}')
    out = ColumnMap(columns, _period(data, str(path)), units, str(path))
    return out.with_scales(_checked_scales(scales, out, f"{path}: scale"))


def _checked_scales(scales: dict, mapping: ColumnMap | None, where: str) -> dict[str, float]:
    out = {}
    for signal, value in scales.items():
        if mapping is not None and signal not in mapping.columns:
            known = ", ".join(mapping.columns)
            raise InputError(f"{where}: {signal!r} is not a mapped signal ({known})")
        out[signal] = _scale(value, f"{where} {signal}")
    return out


def shipped_maps() -> list[str]:
    """The names of the shipped column maps (``data/measurements/*.toml``)."""
    folder = resources.files("hydroservo") / "data" / SHIPPED
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def shipped_measurement(name: str) -> Path | None:
    """The file of a shipped measurement's name (``michigan_mill_01``), or None."""
    if not name or "/" in name or "\\" in name:
        return None
    shipped = resources.files("hydroservo") / "data" / SHIPPED / f"{name}.csv"
    return Path(str(shipped)) if shipped.is_file() else None


def shipped_measurements() -> list[str]:
    """The names of the shipped measurements (``data/measurements/*.csv``)."""
    folder = resources.files("hydroservo") / "data" / SHIPPED
    return sorted(p.name[:-4] for p in folder.iterdir() if p.name.endswith(".csv"))


def own_map(path: str | Path) -> str | None:
    """The shipped column map a shipped measurement is read with: the shipped map whose
    name, with ``_``, begins the measurement's (``michigan_mill`` for
    ``michigan_mill_01``); None for any other file."""
    path = Path(path)
    if shipped_measurement(path.stem) != path:
        return None
    names = [n for n in shipped_maps() if path.stem.startswith(n + "_")]
    return max(names, key=len) if names else None


def column_map(spec: str, option: str = "--columns") -> ColumnMap:
    """The column map of ``--columns``: inline, a TOML file, or a shipped map's name.

    Parameters
    ----------
    spec : str
        ``SIGNAL=COLUMN[:UNIT],...``; or the path of a ``.toml`` file; or the name of a
        shipped map (``michigan_mill``).
    option : str
        The option named in messages.

    Returns
    -------
    ColumnMap

    Raises
    ------
    InputError
        One line naming the option or the file and key.
    """
    spec = spec.strip()
    path = Path(spec)
    if "=" not in spec:
        if path.suffix.lower() == ".toml" or path.is_file():
            if not path.is_file():
                raise InputError(f"{option} {spec}: no such column-map file")
            return _from_toml(path)
        shipped = resources.files("hydroservo") / "data" / SHIPPED / f"{spec}.toml"
        if shipped.is_file():
            return _from_toml(Path(str(shipped)))
        raise InputError(
            f"{option} {spec!r}: not SIGNAL=COLUMN,..., a .toml file, or a shipped map "
            f"({', '.join(shipped_maps())})"
        )
    return _inline(spec, option)


def parse_scales(
    items: list[str] | None, mapping: ColumnMap | None = None, option: str = "--scale"
) -> dict[str, float]:
    """``["x=0.001", ...]`` (``--scale``) -> ``{"x": 0.001}``; with a map, each signal
    must be one it maps."""
    pairs = {}
    for item in items or []:
        signal, sep, text = item.partition("=")
        signal = signal.strip()
        if not sep or not signal:
            raise InputError(f"{option} {item!r}: expected SIGNAL=FACTOR, e.g. x=0.001")
        if signal in pairs:
            raise InputError(f"{option}: signal {signal!r} is scaled twice")
        pairs[signal] = text.strip()
    return _checked_scales(pairs, mapping, option)
