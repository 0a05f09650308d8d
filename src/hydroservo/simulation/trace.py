"""The samples of one run on its time grid: :class:`Trace` (read-only arrays, CSV out)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files

__all__ = ["Trace"]


def _frozen_array(values: np.ndarray) -> np.ndarray:
    array = np.asarray(values)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False, repr=False)
class Trace:
    """The samples of one run on the time grid (read-only arrays of equal length).

    Attributes
    ----------
    t : ndarray
        Time, s.
    x, y : ndarray
        Tool position, in.
    xc, yc : ndarray
        Command position, in.
    path_error : ndarray
        e_p, in (> 0: the tool lies left of the path; docs/model.md section 3). While the
        command is on a rapid move the path error is not counted and reads 0.
    vx, vy : ndarray
        Tool velocity, in/s.
    xd, yd : ndarray
        Nearest point of the path, in.
    vxd, vyd : ndarray
        Desired velocity at the nearest point, in/s.
    seg : ndarray of int
        Segment of the nearest point.
    path_position : ndarray
        Path position of the nearest point (distance along the contour), in.
    states : dict or None
        The servo states of a run asked for them (``Simulation.run(..., states=True)``),
        by ``kernel.STATE_OUTPUT_NAMES``: load pressure ``px, py`` (psi), valve current
        ``ix, iy`` (ma), flow-limit flags ``qsat_x, qsat_y`` (1 while the valve's flow is
        saturated) and friction modes ``mode_x, mode_y`` (0 stuck, +-1 sliding); None
        otherwise.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    xc: np.ndarray
    yc: np.ndarray
    path_error: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    xd: np.ndarray
    yd: np.ndarray
    vxd: np.ndarray
    vyd: np.ndarray
    seg: np.ndarray
    path_position: np.ndarray
    states: Any = None

    # CSV columns of ``write_csv``: (header with its unit, attribute).
    CSV_COLUMNS = (
        ("t_s", "t"),
        ("x_in", "x"),
        ("y_in", "y"),
        ("xc_in", "xc"),
        ("yc_in", "yc"),
        ("e_p_in", "path_error"),
    )
    # The further columns of a trace with states: (header with its unit, state name).
    STATE_CSV_COLUMNS = (
        ("vx_in_per_s", "vx"),
        ("vy_in_per_s", "vy"),
        ("px_psi", "px"),
        ("py_psi", "py"),
        ("ix_ma", "ix"),
        ("iy_ma", "iy"),
        ("qsat_x", "qsat_x"),
        ("qsat_y", "qsat_y"),
        ("mode_x", "mode_x"),
        ("mode_y", "mode_y"),
    )

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            if name != "states":
                object.__setattr__(self, name, _frozen_array(getattr(self, name)))
        if self.states is not None:
            frozen = {k: _frozen_array(v) for k, v in self.states.items()}
            object.__setattr__(self, "states", frozen)

    def column(self, name: str) -> np.ndarray:
        """One sampled signal by attribute or state name (``"x"``, ``"px"``, ...)."""
        if self.states is not None and name in self.states:
            return self.states[name]
        return getattr(self, name)

    def stick_intervals(self, axis: str) -> list[tuple[float, float]]:
        """The intervals (start, end), s, in which the load of axis ``"x"`` or ``"y"``
        was stuck by friction (mode 0), from the samples of a trace with states."""
        if self.states is None:
            raise InputError("stick_intervals needs a trace with states (states=True)")
        stuck = np.concatenate([[False], self.states[f"mode_{axis}"] == 0, [False]])
        edges = np.flatnonzero(np.diff(stuck.astype(np.int8)))
        t = self.t
        return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]

    def __len__(self) -> int:
        return int(self.t.size)

    def __repr__(self) -> str:
        if not len(self):
            return "Trace(0 samples)"
        return f"Trace({len(self)} samples, t = {self.t[0]:g} .. {self.t[-1]:g} s)"

    def write_csv(self, path: str | Path) -> None:
        """Write t, x, y, xc, yc, e_p as CSV with the header
        ``t_s,x_in,y_in,xc_in,yc_in,e_p_in`` (seconds, inches); a trace with states adds
        ``STATE_CSV_COLUMNS`` (velocity in/s, pressure psi, current ma, flow-limit flag,
        friction mode)."""
        columns = self.CSV_COLUMNS + (() if self.states is None else self.STATE_CSV_COLUMNS)
        data = np.column_stack([self.column(name) for _, name in columns])
        with files.written(path) as staged:
            np.savetxt(
                staged,
                data,
                delimiter=",",
                header=",".join(h for h, _ in columns),
                comments="",
                fmt="%.10g",
            )
