"""Measured circular tests: encoder positions (``t,x,y``) or a ballbar's radial deviation
(``angle_deg,dr`` or ``t,dr``) from CSV files, in inches or millimetres; or any table
whose columns a column map names (``circle --columns t=Time:ms,x=X:mm,y=Y:mm``,
:mod:`hydroservo.io.column_map`).

A file has one header line naming its columns (``t``, ``x``, ``y``, ``angle_deg``, ``dr``,
optionally with a unit suffix such as ``x_in``, ``dr_mm``, ``t_s``), then numbers. Which
direction a file is comes from its data (the way the polar angle turns); ballbar
``t,dr`` data say nothing of the angle: the data arc is taken to start at t = 0 at 0 deg
and turn at the feed, counter-clockwise unless the file's name says ``cw``.

Data that sweep 540 deg or more are a whole test (90 deg lead-in, the data arc, the
overrun): the data arc is the 360 deg after the first 90; otherwise the first 360 deg. The
samples may be as far apart as the user's instrument logged them: the analysis states the
resolution that gives (``spacing_deg``, see :mod:`.resolution`).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.data_files import check_data_file_size
from hydroservo.motion.circle_command import MM_PER_IN
from hydroservo.studies.circle.resolution import decimal_quantum
from hydroservo.studies.circle.runs import COVERAGE_FLOOR, COVERAGE_STEPS, CircleRun

__all__ = ["nominal_from_data", "read_circle_data"]

_COLUMN = re.compile(r"^(t|x|y|angle|angle_deg|dr)(?:_(s|in|mm|deg|um))?$")


def _header(line: str, path: Path) -> list[tuple[str, str | None]]:
    names = []
    for raw in line.split(","):
        found = _COLUMN.match(raw.strip().lower())
        if found is None:
            raise InputError(
                f"{path}: line 1: column '{raw.strip()}' is not one of t, x, y, angle_deg, dr "
                "(with an optional unit: t_s, x_in, x_mm, dr_um, ...)"
            )
        name = "angle_deg" if found.group(1).startswith("angle") else found.group(1)
        names.append((name, found.group(2)))
    return names


_LENGTH = {"in": 1.0, "mm": 1.0 / MM_PER_IN, "um": 1e-3 / MM_PER_IN}
_TIME = {"s": 1.0, "ms": 1e-3, "us": 1e-6}


def _named(path: Path, text: str):
    """A file whose header names its columns: ``[(name, unit)]``, values, line numbers."""
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip()]
    if not lines:
        raise InputError(f"{path}: empty file (expected a header such as t,x,y)")
    columns = _header(lines[0][1], path)
    rows = []
    for number, line in lines[1:]:
        cells = line.split(",")
        if len(cells) != len(columns):
            raise InputError(f"{path}: line {number}: {len(cells)} values, expected {len(columns)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise InputError(f"{path}: line {number}: not a number in {line.strip()!r}") from None
    return columns, np.array(rows).reshape(len(rows), len(columns)), [n for n, _ in lines[1:]]


def _mapped(path: Path, mapping):
    """A table read through a column map (:mod:`hydroservo.io.column_map`): the signals
    t (s, ms; ISO 8601 timestamps; or the map's sample period), x, y, angle_deg, dr, each
    scaled, in the ``[(name, unit)]``, values, line numbers of :func:`_named`."""
    from hydroservo.io.table import read_table
    from hydroservo.io.time_column import is_timestamp, timestamps

    known = ("t", "x", "y", "angle_deg", "dr")
    for signal, m in mapping.columns.items():
        if signal not in known:
            raise InputError(f"{m.where}: unknown signal {signal!r} (known: {', '.join(known)})")
    table = read_table(path, [m.column for m in mapping.columns.values()], "circular-test data")
    numbers, columns, values = table.lines, [], []
    for signal, m in mapping.columns.items():
        cells, unit = table.cells[m.column], (m.unit or "").lower() or None
        accepted = _TIME if signal == "t" else {"deg": 1.0} if signal == "angle_deg" else _LENGTH
        if unit is not None and unit not in accepted:
            raise InputError(f"{m.where} {signal}: unit {unit!r} not one of {', '.join(accepted)}")
        if signal == "t" and cells and is_timestamp(cells[0]):
            column = timestamps(cells, f"{path}: column {m.column!r}", numbers)[0]
        else:
            column = np.empty(len(cells))
            for k, text in enumerate(cells):
                try:
                    column[k] = float(text)
                except ValueError:
                    raise InputError(
                        f"{path}: line {numbers[k]}: column {m.column!r} ({signal}): "
                        f"{text.strip()[:40]!r} is not a number"
                    ) from None
            column = column * mapping.scale(signal) * (_TIME[unit or "s"] if signal == "t" else 1)
        columns.append((signal, None if signal == "t" else unit))
        values.append(column)
    if mapping.sample_period is not None and "t" not in mapping.columns:
        columns.append(("t", None))
        values.append(np.arange(len(numbers)) * mapping.sample_period)
    return columns, np.column_stack(values) if values else np.empty((0, 0)), numbers


def read_circle_data(
    path: str | Path, radius_in: float, feed_in_per_min: float, units: str = "in", columns=None
):
    """One run of a measured circular test.

    Parameters
    ----------
    path : str or Path
        The CSV file (or, with ``columns``, any CSV or whitespace table).
    radius_in : float
        Nominal radius R, in.
    feed_in_per_min : float
        Feed, in/min (places ``t,dr`` samples in angle).
    units : {"in", "mm"}
        Units of lengths whose column has no unit suffix.
    columns : ColumnMap, optional
        Which column is which of t, x, y, angle_deg, dr (``circle --columns``).

    Returns
    -------
    CircleRun

    Raises
    ------
    InputError
        Naming the file and line for anything it cannot read.
    """
    path = Path(path)
    data, quantum, numbers, _ = _signals(path, units, columns)
    t = data.get("t")
    label = str(path)
    if "x" in data:
        theta = np.unwrap(np.arctan2(data["y"], data["x"]))
        turn = 1.0 if theta[-1] >= theta[0] else -1.0
        keep = _data_arc(path, theta, turn, numbers)
        direction = "ccw" if turn > 0 else "cw"
        return CircleRun.from_xy(
            direction,
            radius_in,
            data["x"][keep],
            data["y"][keep],
            None if t is None else t[keep],
            label,
            max(quantum["x"], quantum["y"]),
        )
    if "angle_deg" in data:
        theta = np.unwrap(np.radians(data["angle_deg"]))
        turn = 1.0 if theta[-1] >= theta[0] else -1.0
    else:
        turn = -1.0 if re.search(r"(^|[^c])cw", path.stem.lower()) else 1.0
        theta = turn * (feed_in_per_min / 60.0 / radius_in) * (t - t[0])
    direction = "ccw" if turn > 0 else "cw"
    keep = _data_arc(path, theta, turn, numbers)
    times = None if t is None else t[keep]
    dr = data["dr"][keep]
    return CircleRun.from_dr(direction, radius_in, theta[keep], dr, times, label, quantum["dr"])


def _signals(path: Path, units: str, columns):
    """A file's signals (lengths in inches, times in s, angles in deg), the radial
    quantum of each length signal (in), the samples' line numbers and the unit of each
    length signal in the file."""
    check_data_file_size(path, "circular-test data")
    if columns is None:
        columns, table, numbers = _named(path, files.read_text(path, "circular-test data"))
    else:
        columns, table, numbers = _mapped(path, columns)
    names = [n for n, _ in columns]
    if len(set(names)) != len(names):
        raise InputError(f"{path}: line 1: a column is named twice")
    kinds = set(names)
    if not (kinds >= {"x", "y"} or (kinds >= {"dr"} and kinds & {"t", "angle_deg"})):
        raise InputError(
            f"{path}: line 1: columns {','.join(names)}: need t,x,y (encoders) or "
            "angle_deg,dr or t,dr (ballbar)"
        )
    if not np.isfinite(table).all():
        k = int(np.flatnonzero(~np.isfinite(table).all(axis=1))[0])
        raise InputError(f"{path}: line {numbers[k]}: a value is not finite")
    if len(table) < 16:
        raise InputError(f"{path}: {len(table)} samples; a circular test needs more")
    data, quantum, given = {}, {}, {}
    for k, (name, unit) in enumerate(columns):
        scale = 1.0
        if name in ("x", "y", "dr"):
            unit = unit or units
            scale = _LENGTH.get(unit)
            if scale is None:
                raise InputError(f"{path}: line 1: {name} in {unit}? lengths are in, mm or um")
            quantum[name] = decimal_quantum(table[:, k]) * scale
            given[name] = unit
        data[name] = table[:, k] * scale
    t = data.get("t")
    if t is not None and np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: column t: times must increase from line to line")
    return data, quantum, numbers, given


def nominal_from_data(
    path: str | Path, units: str = "in", columns=None, radius_in: float | None = None
):
    """The nominal radius and feed of a measured run, found from its data where they can be.

    The radius: the median distance of encoder positions (``x``, ``y``) to the origin,
    rounded to 0.1 mm (positions in mm or um) or 0.005 in (in inches): the programmed
    radius of a test whose deviations are far smaller. The feed: the median path speed
    between samples (positions with times; or, ballbar ``angle_deg`` with ``t``, the
    angular speed times that radius), to 3 significant figures in those units per minute.
    A ballbar's ``dr`` does not give the radius, nor ``t,dr`` the feed: those are None.

    Parameters
    ----------
    path : str or Path
    units : {"in", "mm"}
        Of unlabelled columns.
    columns : ColumnMap, optional
    radius_in : float, optional
        The radius when known (in): ballbar ``angle_deg`` with ``t`` then give the feed.

    Returns
    -------
    radius_in : float or None
        Found from positions, else ``radius_in``.
    feed_in_per_min : float or None
    """
    path = Path(path)
    data, _, _, given = _signals(path, units, columns)
    per_in = 1.0 if given.get("x", given.get("dr", units)) == "in" else MM_PER_IN
    radius, feed = radius_in, None
    if "x" in data and "y" in data:
        found = float(np.median(np.hypot(data["x"], data["y"])))
        step = 0.005 if per_in == 1.0 else 0.1
        radius = round(found * per_in / step) * step / per_in or None
    t = data.get("t")
    if t is not None and len(t) > 1:
        if "x" in data and "y" in data:
            speed = np.hypot(np.diff(data["x"]), np.diff(data["y"])) / np.diff(t)
        elif "angle_deg" in data and radius is not None:
            speed = radius * np.abs(np.radians(np.diff(data["angle_deg"]))) / np.diff(t)
        else:
            speed = None
        if speed is not None and float(np.median(speed)) > 0:
            per_min = float(np.median(speed)) * 60.0 * per_in
            feed = float(f"{per_min:.3g}") / per_in
    return radius, feed


def _data_arc(path: Path, theta: np.ndarray, turn: float, numbers: list[int]) -> np.ndarray:
    """The samples of the data arc (a mask), from the polar angle of every sample (rad,
    unwrapped) and the way it turns; ``numbers`` are the samples' line numbers.

    The whole file is checked first, so that a refusal says what the file sweeps: it must
    turn one way only and go at least once round, to within 1.5 of its sample spacings
    (a file need not repeat its first angle). A file that sweeps 540 deg (to within that)
    is a whole test: its data arc is the 360 deg from its first sample at or after 90
    deg (else from the first sample).
    """
    direction = "ccw" if turn > 0 else "cw"
    swept = turn * (theta - theta[0])
    steps = np.diff(swept)
    back = np.flatnonzero(steps < 0)
    if back.size:
        k = int(back[0])
        raise InputError(
            f"{path}: line {numbers[k + 1]}: the polar angle turns back "
            f"({math.degrees(theta[k]):.6g} to {math.degrees(theta[k + 1]):.6g} deg) in a "
            f"{direction} run: the samples must go once round the circle one way (one file "
            "per direction)"
        )
    full = 2 * math.pi
    slack = max(COVERAGE_STEPS * float(np.median(steps)), COVERAGE_FLOOR * full)
    total = float(swept[-1])
    if total < full - slack:
        raise InputError(
            f"{path}: the samples must go once round the circle {direction}: they sweep "
            f"{math.degrees(total):.1f} deg (polar angle {math.degrees(theta[0]):.1f} to "
            f"{math.degrees(theta[-1]):.1f} deg, lines {numbers[0]}-{numbers[-1]}); a circular "
            f"test needs 360 deg (to within {math.degrees(slack):.3g} deg)"
        )
    start = 0.25 * full if total >= 1.5 * full - slack else 0.0
    first = swept[int(np.argmax(swept >= start - 1e-12))]  # the data arc's first sample
    return (swept >= first) & (swept <= first + full + 1e-9)
