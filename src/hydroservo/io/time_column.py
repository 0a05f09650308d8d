"""The times of a measured table's rows, and the part of it that is read.

A row's time comes from a time column, in seconds or milliseconds (``t=Time:ms``), as
numbers counted from any origin (an epoch time stamp is such a number), or as ISO 8601
timestamps (``2024-05-01T10:00:00.125``, with or without a time-zone offset, all alike);
or the file has no time column and its rows are evenly spaced at a sample period
(``--sample-period 0.1`` or ``--rate 10``).

The part read is a row range (``--rows 10:900``: data rows 10 to 899, counted from 0,
the end excluded as in Python) and/or a time window (``--window 3:35``: the rows from 3 s
to 35 s, both included, counted from the file's first data row). Each is refused in one
line when it is malformed or lies outside the file.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from hydroservo.errors import InputError

__all__ = [
    "TIME_UNITS",
    "MAX_ROWS",
    "Selection",
    "describe_numbers",
    "is_timestamp",
    "parse_rows",
    "parse_window",
    "sample_period",
    "timestamps",
]

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
MAX_ROWS = 100_000_000  # a row index of --rows
MAX_WINDOW_S = 1e7  # s, an end of --window (about 116 days)
EPOCH_S = 1e8  # a number of seconds this large is a time stamp (after 1973)


def _iso(text: str) -> datetime:
    stamp = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    return stamp if stamp.tzinfo is not None else stamp.replace(tzinfo=UTC)


def timestamps(cells: Sequence[str], where: str, lines: Sequence[int]) -> tuple[np.ndarray, float]:
    """ISO 8601 timestamps as seconds from the first.

    Parameters
    ----------
    cells : sequence of str
        One timestamp per row (a naive one is taken as UTC).
    where : str
        The file and column, for messages.
    lines : sequence of int
        Each row's line in the file.

    Returns
    -------
    t : ndarray
        Seconds from the first row's timestamp (exact to the microsecond).
    t0 : float
        The first timestamp, seconds since 1970-01-01 UTC.
    """
    out = np.empty(len(cells))
    first = None
    for k, text in enumerate(cells):
        try:
            stamp = _iso(text)
        except ValueError:
            raise InputError(
                f"{where}: line {lines[k]}: {text.strip()[:40]!r} is neither a number nor an "
                f"ISO 8601 timestamp"
            ) from None
        if first is None:
            first = stamp
        out[k] = (stamp - first).total_seconds()
    return out, (first.timestamp() if first is not None else 0.0)


def is_timestamp(text: str) -> bool:
    """Whether a cell is an ISO 8601 timestamp (not a plain number)."""
    try:
        float(text)
        return False
    except ValueError:
        pass
    try:
        _iso(text)
    except ValueError:
        return False
    return True


def describe_numbers(first: float, unit: str) -> str:
    """How numeric times read: ``"column Time, ms"`` or an epoch time stamp."""
    seconds = first * TIME_UNITS[unit]
    if seconds >= EPOCH_S:
        stamp = datetime.fromtimestamp(seconds, UTC).isoformat(timespec="milliseconds")
        return f"epoch time stamps in {unit} (the first {stamp})"
    return f"in {unit}"


def sample_period(period: float | None, rate: float | None) -> float | None:
    """The seconds between rows of ``--sample-period`` or ``--rate`` (bounded), or None."""
    from hydroservo.io.column_map import MAX_RATE, MAX_SAMPLE_PERIOD
    from hydroservo.io.options import positive

    if period is not None and rate is not None:
        raise InputError("--sample-period: give --sample-period or --rate, not both")
    if period is not None:
        return positive(period, "--sample-period", MAX_SAMPLE_PERIOD, "s")
    if rate is not None:
        return 1.0 / positive(rate, "--rate", MAX_RATE, "Hz")
    return None


def _pair(text: str, option: str, example: str) -> tuple[str, str]:
    start, sep, stop = text.partition(":")
    if not sep or not start.strip() or not stop.strip():
        raise InputError(f"{option} {text!r}: expected START:STOP, e.g. {option} {example}")
    return start.strip(), stop.strip()


def parse_rows(text: str | None, option: str = "--rows") -> tuple[int, int] | None:
    """``"10:900"`` -> ``(10, 900)``: data rows 10 .. 899 (from 0, the end excluded)."""
    if text is None:
        return None
    start, stop = _pair(text, option, "10:900")
    try:
        a, b = int(start), int(stop)
    except ValueError:
        raise InputError(f"{option} {text!r}: START and STOP must be whole numbers") from None
    if not 0 <= a < b <= MAX_ROWS:
        raise InputError(f"{option} {text!r}: needs 0 <= START < STOP <= {MAX_ROWS}")
    return a, b


def parse_window(text: str | None, option: str = "--window") -> tuple[float, float] | None:
    """``"3:35"`` -> ``(3.0, 35.0)``: seconds from the file's first data row."""
    if text is None:
        return None
    start, stop = _pair(text, option, "3:35")
    try:
        a, b = float(start), float(stop)
    except ValueError:
        raise InputError(f"{option} {text!r}: START and STOP must be numbers (s)") from None
    if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b <= MAX_WINDOW_S):
        raise InputError(f"{option} {text!r}: needs 0 <= START < STOP <= {MAX_WINDOW_S:g} s")
    return a, b


@dataclass(frozen=True)
class Selection:
    """The rows of a table that are read: a row range and a time window.

    Attributes
    ----------
    rows : (int, int) or None
        Data rows ``start .. stop - 1``, counted from 0.
    window : (float, float) or None
        Seconds from the first data row, both ends included.
    """

    rows: tuple[int, int] | None = None
    window: tuple[float, float] | None = None

    def __bool__(self) -> bool:
        return self.rows is not None or self.window is not None

    def describe(self) -> str:
        """``"rows 10:900, window 3:35 s"`` (empty: the whole file)."""
        parts = []
        if self.rows is not None:
            parts.append(f"rows {self.rows[0]}:{self.rows[1]}")
        if self.window is not None:
            parts.append(f"window {self.window[0]:g}:{self.window[1]:g} s")
        return ", ".join(parts)

    def keep(self, t: np.ndarray, where: str) -> np.ndarray:
        """The indices of the rows read.

        Parameters
        ----------
        t : ndarray
            Every data row's time, s, from the first (NaN allowed where a row has none).
        where : str
            The file, for messages.

        Raises
        ------
        InputError
            A row range beyond the file's rows, or a window outside its time span.
        """
        index = np.arange(t.size)
        if self.rows is not None:
            a, b = self.rows
            if b > t.size:
                raise InputError(
                    f"{where}: --rows {a}:{b} is beyond the file's {t.size} data rows (0:{t.size})"
                )
            index = index[a:b]
        if self.window is not None:
            a, b = self.window
            span = (float(np.nanmin(t)), float(np.nanmax(t))) if t.size else (0.0, 0.0)
            if a > span[1] or b < span[0]:
                raise InputError(
                    f"{where}: --window {a:g}:{b:g} s is outside the data, which spans "
                    f"{span[0]:g} .. {span[1]:g} s"
                )
            with np.errstate(invalid="ignore"):
                inside = (t[index] >= a) & (t[index] <= b)
            index = index[inside]
        return index
