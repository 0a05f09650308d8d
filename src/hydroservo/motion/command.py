"""Timed command tables (t, xc, yc): the servos' position commands as a first-class input.

A table is interpolated linearly between its rows. Before its first row the command is
its first row; after its last row the command holds its last row (the machine stops
there), so a table that ends short of the contour leaves the run incomplete. Tables are
written as CSV with the header ``t_s,xc_in,yc_in`` (seconds, inches; ``t_s,xc_mm,yc_mm``
in mm) and read with such a header (any length unit of :mod:`hydroservo.io.units`) or the
older ``t,xc,yc`` (inches).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.units import LENGTHS, MM_PER_IN, parse_spelling

__all__ = ["CommandTable", "load_command", "command_from_contour"]


@dataclass(frozen=True)
class CommandTable:
    """Command positions of both axes at increasing times: what the servo is told to
    follow, interpolated linearly and held after its last row (``hydroservo evaluate
    --command``, :func:`load_command`).

    Parameters
    ----------
    t : ndarray
        Times, s, strictly increasing.
    xc, yc : ndarray
        Commands of the x and y axis, in.
    """

    t: np.ndarray
    xc: np.ndarray
    yc: np.ndarray

    def __post_init__(self):
        t, xc, yc = (np.asarray(a, dtype=float) for a in (self.t, self.xc, self.yc))
        if t.ndim != 1 or t.size < 2 or xc.shape != t.shape or yc.shape != t.shape:
            raise InputError("command table: needs at least two rows of t, xc, yc")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(xc)) and np.all(np.isfinite(yc))):
            raise InputError("command table: values must be finite numbers")
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise InputError(
                f"command table: times must increase (row {k + 2}: {t[k + 1]} after {t[k]})"
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xc", xc)
        object.__setattr__(self, "yc", yc)

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interpolate the commands at some times.

        Parameters
        ----------
        times : ndarray
            Times, s; before the first row and after the last the command holds.

        Returns
        -------
        xc, yc : ndarray
            The x and y commands at ``times``, in.
        """
        return np.interp(times, self.t, self.xc), np.interp(times, self.t, self.yc)

    def start_velocity(self) -> tuple[float, float]:
        """The command's velocity over its first interval (the servo starts in the steady
        state of following it).

        Returns
        -------
        vx, vy : float
            Velocities of the x and y command, in/s.
        """
        h = self.t[1] - self.t[0]
        return ((self.xc[1] - self.xc[0]) / h, (self.yc[1] - self.yc[0]) / h)

    def max_axis_speed(self) -> tuple[float, float]:
        """The command's largest axis speeds, from its finite differences.

        Returns
        -------
        vx, vy : float
            Largest |dxc/dt| and |dyc/dt| over the table, in/s.
        """
        h = np.diff(self.t)
        return (
            float(np.max(np.abs(np.diff(self.xc) / h))),
            float(np.max(np.abs(np.diff(self.yc) / h))),
        )

    def servo_speed(self, ripple_time_constant: float | tuple[float, float]) -> tuple[float, float]:
        """Largest axis speeds of the command as the position loop sees it, after the
        ripple filter 1/(1 + Trf s) (a command step becomes a finite-speed exponential).

        Parameters
        ----------
        ripple_time_constant : float or (float, float)
            Trf, s: one for both axes, or the x and the y axis's own.

        Returns
        -------
        (float, float)
            The x and y speeds, in/s.
        """
        from scipy.signal import lfilter

        h = np.diff(self.t)
        if np.ptp(h) > 1e-9 * h.mean():
            grid = np.arange(self.t[0], self.t[-1], h.min())
            xc, yc = self.at(grid)
            h0 = h.min()
        else:
            grid, xc, yc, h0 = self.t, self.xc, self.yc, h.mean()
        trf = np.broadcast_to(np.asarray(ripple_time_constant, dtype=float), (2,))
        speeds = []
        for values, time_constant in zip((xc, yc), trf):
            a = np.exp(-h0 / time_constant)
            filtered = lfilter([1 - a], [1, -a], values - values[0]) + values[0]
            speeds.append(float(np.max(np.abs(np.diff(filtered))) / h0))
        return tuple(speeds)

    def write_csv(self, path: str | Path, units: str = "in") -> None:
        """Write the table as CSV with the header ``t_s,xc_in,yc_in`` (s, in; in mm with
        ``units="mm"``: ``t_s,xc_mm,yc_mm``), put in place with the other outputs
        (:func:`hydroservo.io.files.written`).

        Parameters
        ----------
        path : str or Path
            The CSV file to write; :func:`load_command` reads it back.
        units : {"in", "mm"}
            The units of the positions written (the header names them).
        """
        from hydroservo.io.files import written

        scale = 1.0 if units == "in" else MM_PER_IN
        with written(path) as staged:
            np.savetxt(
                staged,
                np.column_stack([self.t, self.xc * scale, self.yc * scale]),
                delimiter=",",
                header=",".join(HEADER if units == "in" else ["t_s", f"xc_{units}", f"yc_{units}"]),
                comments="",
                fmt="%.12g",
            )


# The header written, with units; the unit-less header of earlier versions is read too.
HEADER = ["t_s", "xc_in", "yc_in"]
HEADERS = (HEADER, ["t", "xc", "yc"])


def _header_scale(header: list[str]) -> float | None:
    """Inches per unit of a header's commands: 1 for ``t,xc,yc`` and ``t_s,xc_in,yc_in``,
    1/25.4 for ``t_s,xc_mm,yc_mm`` (any length unit of :mod:`hydroservo.io.units`); None
    for any other header."""
    if header in HEADERS:
        return 1.0
    if len(header) != 3 or header[0] != "t_s":
        return None
    x, y = (parse_spelling(name) for name in header[1:])
    if x is None or y is None or (x.stem, y.stem) != ("xc", "yc") or x.length != y.length:
        return None
    if not (x.known and x.power == 0):
        return None
    return LENGTHS[x.length] / LENGTHS["in"]


def load_command(path: str | Path) -> CommandTable:
    """Read a command table CSV (UTF-8, a byte-order mark allowed).

    The first line is the header ``t_s,xc_in,yc_in`` (or ``t,xc,yc``); then one row per
    time: seconds from the
    start of the run (0 or later, strictly increasing) and the x and y commands in inches
    (finite, within the contour coordinate range). Blank lines are skipped.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Returns
    -------
    CommandTable
        The table, checked.

    Raises
    ------
    InputError
        One line naming the file and the line of the first problem.
    """
    from hydroservo.motion.segments import MAX_COORDINATE

    path = Path(path)
    rows = files.read_csv_rows(path)
    if not rows:
        raise InputError(f"{path}: line 1: empty file; expected the header t,xc,yc")
    header = [c.strip() for c in rows[0]]
    scale = _header_scale(header)
    if scale is None:
        raise InputError(
            f"{path}: line 1: expected the header t,xc,yc or t_s,xc_in,yc_in, "
            f"got {','.join(rows[0])[:60]!r} (or in mm: t_s,xc_mm,yc_mm)"
        )
    values, lines = [], []
    last_line = 1
    for number, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        last_line = number
        if len(row) != 3:
            raise InputError(f"{path}: line {number}: expected 3 values (t,xc,yc), got {len(row)}")
        try:
            numbers = [float(c) for c in row]
        except ValueError:
            raise InputError(
                f"{path}: line {number}: not a number in {','.join(row)[:60]!r}"
            ) from None
        if not all(math.isfinite(v) for v in numbers):
            raise InputError(f"{path}: line {number}: values must be finite numbers")
        if numbers[0] < 0:
            raise InputError(
                f"{path}: line {number}: time {numbers[0]} s is negative (the run starts at t = 0)"
            )
        if scale != 1.0:
            numbers[1:] = [v * scale for v in numbers[1:]]
        if max(abs(numbers[1]), abs(numbers[2])) > MAX_COORDINATE:
            raise InputError(f"{path}: line {number}: command beyond +-{MAX_COORDINATE:g} in")
        if values and numbers[0] <= values[-1][0]:
            raise InputError(
                f"{path}: line {number}: time {numbers[0]} does not increase "
                f"(previous row {values[-1][0]})"
            )
        values.append(numbers)
        lines.append(number)
    if len(values) < 2:
        raise InputError(
            f"{path}: line {last_line}: needs at least two rows of t,xc,yc, got {len(values)}"
        )
    data = np.array(values)
    h = np.diff(data[:, 0])
    with np.errstate(over="ignore"):
        speed = np.abs(np.diff(data[:, 1:], axis=0)) / h[:, None]
    if not np.all(np.isfinite(speed)):
        k = int(np.flatnonzero(~np.all(np.isfinite(speed), axis=1))[0])
        raise InputError(
            f"{path}: line {lines[k + 1]}: the command speed between two rows is not "
            f"finite (times too close for the step)"
        )
    return CommandTable(data[:, 0], data[:, 1], data[:, 2])


def command_from_contour(contour, t_end: float, dt: float | None = None) -> CommandTable:
    """The contour's own command as a table: its exact breakpoints, or a grid of step dt."""
    ct, cx, cy = contour.command_table(t_end)
    if dt is None:
        return CommandTable(ct, cx, cy)
    t = dt * np.arange(math.ceil(t_end / dt) + 1)
    return CommandTable(t, np.interp(t, ct, cx), np.interp(t, ct, cy))
