"""Evaluate a servo design on a contour: simulate, measure the path error, score the index."""

from __future__ import annotations

import copy
import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError, Notice
from hydroservo.io import files, limits
from hydroservo.io.files import json_ready
from hydroservo.model import kernel
from hydroservo.model.compilation import announce_compilation
from hydroservo.model.design import Design, as_design
from hydroservo.model.linear import fastest_rate
from hydroservo.model.machine import Machine, load_machine
from hydroservo.model.typed_arrays import inputs
from hydroservo.motion.command import CommandTable, load_command
from hydroservo.motion.contour import Contour, PeakWindow
from hydroservo.motion.loaders import load_contour
from hydroservo.scoring import one_pass as scoring
from hydroservo.scoring import oscillation as osc
from hydroservo.scoring.index import (
    AUTO,
    TERM_NAMES,
    IndexWeights,
    integrate_index,
    resolve_index,
    score_index,
)
from hydroservo.scoring.path_error import path_errors
from hydroservo.scoring.peaks import held_span, window_peaks, window_peaks_reference
from hydroservo.simulation.outcome import run_outcome
from hydroservo.simulation.planned_clock import planned_timing
from hydroservo.simulation.timestep import DEFAULT_DT

__all__ = ["Simulation", "Evaluation", "Trace", "evaluate", "DEFAULT_DT"]

# A run of more time steps than this is simulated and scored in chunks of this many steps
# (26 s at the default dt; see ``Simulation``): its memory does not grow with its length.
CHUNK_STEPS = 2**17
LEAD_OUT_TIME = 0.7  # s beyond the contour's duration before a run counts as incomplete
MAX_DEVIATION = 1.0  # in between command and tool: beyond it the run has diverged
# The command before a chunk that cross-coupling may still find the tool nearest, s (its
# lag: ~25 times design B's ramp lag), and in steps of dt
PATH_HISTORY_S = 0.4


def path_history_steps(dt: float) -> int:
    """Steps of the command before a chunk that cross-coupling's path keeps (``PATH_HISTORY_S``)."""
    return math.ceil(PATH_HISTORY_S / dt)


# The tool is done once it passes the end point along the last tangent, looked for only
# after the command is this far through the last segment (a closed contour ends where it
# starts; a single full circle would otherwise seem done half-way).
FINISH_CHECK_FRACTION = 0.75
# A rapid's settle is checked for a limit cycle up to this many steps before it ends: a
# sample nearer the end has the next segment's start in its command-velocity difference.
SETTLE_EDGE_STEPS = 2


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


def _in_windows(q: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """Whether each q lies in one of the windows [low, high] (rows of ``windows``).

    Windows sorted by both edges (as the index's are) are searched by bisection; any
    others are tested one by one.
    """
    lows, highs = windows[:, 0], windows[:, 1]
    if np.all(np.diff(lows) >= 0) and np.all(np.diff(highs) >= 0):
        # The last window starting at or before q is the one with the largest high of
        # those (highs sorted): q is in some window iff it is in that one.
        m = np.searchsorted(lows, q, side="right") - 1
        ok = m >= 0
        mm = np.clip(m, 0, max(len(lows) - 1, 0))
        return ok & (q <= highs[mm]) if len(lows) else np.zeros(q.shape, dtype=bool)
    inside = np.zeros(q.shape, dtype=bool)
    for low, high in windows:
        inside |= (q >= low) & (q <= high)
    return inside


# The windows of max |e_p|: the whole scored run, largest and most negative.
ERROR_WINDOWS = (PeakWindow(0.0, None, "max"), PeakWindow(0.0, None, "min"))
GOAL_NAMES = ("overshoot", "undershoot", "velocity_error", "flat")


def _zero_goals() -> dict[str, float]:
    return dict.fromkeys(GOAL_NAMES, 0.0)


def _goal_maxima(tr, t_end, contour, f4_window, f4_windows, goals, times=None) -> dict[str, float]:
    """``goals`` raised to the goal metrics of the samples ``tr`` (anything with the
    Trace's attributes) up to t_end (``Evaluation.goal_metrics``); ``times``: the segment
    times on the run's clock (default the contour's)."""
    keep = tr.t <= t_end
    times = contour.times if times is None else times
    seg = np.clip(
        np.searchsorted(times, tr.t[keep], side="right") - 1, 0, len(contour.segments) - 1
    )
    signed = contour.overshoot_sides[seg] * tr.path_error[keep]
    speed_error = np.hypot(tr.vx[keep] - tr.vxd[keep], tr.vy[keep] - tr.vyd[keep])
    counted = contour.counted[seg] > 0
    q = (tr.xd if f4_window == "x" else tr.path_position)[keep]
    in_window = _in_windows(q, np.asarray(f4_windows, dtype=np.float64).reshape(-1, 2))
    flat = np.abs(tr.path_error[keep])[in_window & counted]
    found = {
        "overshoot": float(max(signed[counted].max(initial=0.0), 0.0)),
        "undershoot": float(max((-signed[counted]).max(initial=0.0), 0.0)),
        "velocity_error": float(speed_error[counted].max(initial=0.0)),
        "flat": float(flat.max(initial=0.0)),
    }
    return {k: max(goals[k], found[k]) for k in GOAL_NAMES}


def _goal_maxima_fused(tr, t_end, contour, f4_window, f4_windows, goals, times=None):
    """``_goal_maxima`` (its reference, step by step in numpy) in one compiled pass
    (``scoring.goal_maxima``): the same arguments and, bit for bit, the same result."""
    found = np.array([goals[k] for k in GOAL_NAMES], dtype=np.float64)
    scoring.goal_maxima(
        *inputs(
            tr.t,
            tr.path_error,
            tr.vx,
            tr.vy,
            tr.vxd,
            tr.vyd,
            tr.xd if f4_window == "x" else tr.path_position,
            dtype=np.float64,
        ),
        float(t_end),
        np.asarray(contour.times if times is None else times, dtype=np.float64),
        contour.overshoot_sides,
        contour.counted,
        np.asarray(f4_windows, dtype=np.float64).reshape(-1, 2),
        found,
    )
    return dict(zip(GOAL_NAMES, map(float, found)))


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The result of one evaluation: the index, its terms, and the trace (frozen).

    Every attribute is in inches and seconds.

    Attributes
    ----------
    design : Design
    index : float
        The performance index I (``inf`` if the run did not complete; docs/model.md
        section 4).
    terms : dict
        The integrals of f1..f4 (up to t_f, or up to the end of an incomplete run).
    t_f : float
        Time at which the tool first passed the end of the contour, s (``nan`` if never).
    completed : bool
        False if the tool never reached the end in time, the simulation diverged, or the
        result is flagged as meaningless (an index that overflowed, a path error larger
        than the contour itself): see :mod:`hydroservo.simulation.outcome`.
    reason : str
        Why the run ended ("completed", "diverged", "time limit reached", ...); it
        begins with "completed" exactly when ``completed`` is True.
    trace : Trace
        The samples: time, tool, command, path error, nearest point, velocities.
    events : int
        Number of friction (stick/slip) events located during the run.
    dt : float
        Time step, s.
    contour : Contour
        The contour the path error refers to.
    f4_window : str
        What the index's f4 windows measure: ``"x"`` (the nearest point's x, in) or the
        path position (in).
    f4_windows : sequence of (float, float)
        The f4 (flat-spot) windows of the index on this contour, in.
    oscillating : bool
        True if the run ends in a sustained oscillation (a limit cycle; ``reason`` says
        where and how large, see :mod:`hydroservo.scoring.oscillation`): the index of such a run
        scores the oscillation, not the design's contouring.
    index_name : str
        Name of the index weights the run was scored with.
    segment_times : ndarray or None
        When the command enters each segment and reaches the end, s, on the run's clock:
        a planned command (a machine with motion limits) keeps its own time; None: the
        contour's ``times``.
    peak_windows : tuple of PeakWindow or None
        The contour's peak windows on the run's clock (None: ``contour.peak_windows``).
    fused : bool
        Whether the run was scored in one compiled pass (``hydroservo.scoring.one_pass``; its
        peaks and goal metrics are found compiled too), or step by step in Python, the
        reference path of ``Simulation.run(..., fused=False)``: the same results.
    summary : dict or None
        For a long run simulated in chunks (:class:`Simulation`, ``keep_trace``): the
        peaks, max |e_p|, goal metrics and end time, gathered chunk by chunk; ``trace``
        then holds no samples unless the run was asked to keep them.
    """

    design: Design
    index: float
    terms: dict[str, float]
    t_f: float
    completed: bool
    reason: str
    trace: Trace
    events: int
    dt: float
    contour: Contour
    f4_window: str = "x"
    f4_windows: Any = ()
    oscillating: bool = False
    index_name: str = ""
    summary: Any = None
    segment_times: Any = None
    peak_windows: Any = None
    fused: bool = True

    def __repr__(self) -> str:
        design = " ".join(f"{k}={v:.4g}" for k, v in self.design.as_dict().items())
        return (
            f"Evaluation({design}: index={self.index:.6g}, t_f={self.t_f:.5g} s, "
            f"{self.reason}{', oscillating' if self.oscillating else ''}, "
            f"{len(self.trace)} samples)"
        )

    @property
    def t_end(self) -> float:
        """End of the scored run, s: t_f, or the last sample of an incomplete run."""
        if self.summary is not None:
            return self.summary["t_end"]
        return self.t_f if self.completed else float(self.trace.t[-1])

    def _need_trace(self, what: str) -> None:
        if not len(self.trace):
            raise InputError(
                f"{what} needs the samples of the run, which a long run does not keep "
                f"by default: simulate it with Simulation(..., keep_trace=True) (the "
                f"CLI's evaluate --trace and --plot keep it)"
            )

    def _window_peaks(self, windows) -> list[tuple[float, float]]:
        # Each window sees only its own samples (and one either side, which the peak's
        # refinement may use), found by bisection: a program with a corner per segment
        # costs the length of the trace once, not once per corner.
        tr = self.trace
        t_end = self.t_end
        geometry = self.contour.geometry
        if self.fused:  # the same cut to each window's samples, in the compiled search
            args = (tr.t, tr.x, tr.y, tr.vx, tr.vy, tr.path_error, tr.seg, geometry)
            return window_peaks(*args, windows, t_end)
        result = []
        for window in windows:
            end = t_end if window.end is None else window.end
            a = max(int(np.searchsorted(tr.t, window.start, side="left")) - 1, 0)
            b = min(int(np.searchsorted(tr.t, end, side="right")) + 1, len(tr.t))
            part = slice(a, b)
            result += window_peaks_reference(
                tr.t[part],
                tr.x[part],
                tr.y[part],
                tr.vx[part],
                tr.vy[part],
                tr.path_error[part],
                tr.seg[part],
                geometry,
                [window],
                t_end,
            )
        return result

    @cached_property
    def _peaks(self) -> tuple[tuple[float, float], ...]:
        if self.summary is not None:
            return tuple(self.summary["peaks"])
        windows = self.contour.peak_windows if self.peak_windows is None else self.peak_windows
        return tuple(self._window_peaks(windows))

    def peaks(self) -> list[tuple[float, float]]:
        """The error peaks in the contour's peak windows, as ``(t_s, e_in)``.

        For the paper's contour these are the six peaks of Table 1: the largest e_p in
        [0.10, 0.15) s, the most negative in [0.15, 0.20), and so on (docs/model.md
        section 6); a contour without peak windows gets one per corner
        (``Contour.peak_windows``). Peaks are located between samples (see
        :mod:`hydroservo.scoring.peaks`); a window the run never reached gives ``(nan, nan)``.

        Returns
        -------
        list of (float, float)
            Time (s) and e_p (in; multiply by 1e3 for the paper's mils) of each peak.
        """
        return list(self._peaks)

    def peak_spans(self) -> list[tuple[float, float]]:
        """For each peak, the first and last time (s) its value is held: an axis stuck
        by friction holds e_p constant; ``(t, t)`` for an ordinary peak."""
        self._need_trace("peak_spans")
        tr = self.trace
        return [held_span(tr.t, tr.path_error, t, e, self.t_end) for t, e in self.peaks()]

    @cached_property
    def max_abs_error(self) -> float:
        """Largest |e_p| up to t_f (or the end of an incomplete run), in, located between
        samples like the peaks."""
        if self.summary is not None:
            return self.summary["max_abs_error"]
        return max(abs(e) for _, e in self._window_peaks(ERROR_WINDOWS))

    def goal_metrics(self) -> dict[str, float]:
        """The quantities of the paper's Fig. 3 goals, up to t_f (docs/model.md section 6).

        Returns
        -------
        dict
            ``overshoot`` and ``undershoot``: the largest e_p (in) on and against the
            overshoot side of the commanded segment; ``velocity_error``: the largest
            |v - v_d| (in/s); ``flat``: the largest |e_p| (in) in the f4 (flat-spot)
            windows. Samples on a rapid move do not count.
        """
        if self.summary is not None:
            return dict(self.summary["goals"])
        return (_goal_maxima_fused if self.fused else _goal_maxima)(
            self.trace,
            self.t_end,
            self.contour,
            self.f4_window,
            self.f4_windows,
            _zero_goals(),
            self.segment_times,
        )

    def write_trace(self, path: str | Path) -> None:
        """Write the samples as CSV (``Trace.write_csv``: header
        ``t_s,x_in,y_in,xc_in,yc_in,e_p_in``)."""
        self._need_trace("write_trace")
        self.trace.write_csv(path)

    def save(self, folder: str | Path) -> Path:
        """Write ``evaluation.json`` (``to_dict``) and ``trace.csv`` into ``folder``
        (created if needed; no trace.csv for a long run that kept no samples); returns
        the folder."""
        folder = Path(folder)
        with files.outputs():
            text = json.dumps(self.to_dict(), indent=2) + "\n"
            files.write_text(folder / "evaluation.json", text)
            if len(self.trace):
                self.write_trace(folder / "trace.csv")
        return folder

    def to_dict(self) -> dict[str, Any]:
        """Summary as plain JSON-ready values (non-finite numbers as None, so ``index``
        is None if not completed); keys carry their unit where they have one. A run
        planned within a machine's motion limits says so (``"command": "planned"``)."""
        planned = {} if self.segment_times is None else {"command": "planned"}
        return json_ready(
            {
                **planned,
                "design": self.design.as_dict(),
                "index": float(self.index),
                "terms": {k: float(v) for k, v in self.terms.items()},
                "t_f_s": float(self.t_f),
                "completed": self.completed,
                "oscillating": self.oscillating,
                "reason": self.reason,
                "index_weights": self.index_name,
                "max_abs_error_mils": float(self.max_abs_error * 1e3),
                "peaks": [{"t_s": float(t), "error_mils": float(e * 1e3)} for t, e in self.peaks()],
                "events": self.events,
                "dt_s": self.dt,
                "notices": list(self.contour.notices),  # what the contour's reader said
            }
        )

    def plot(self, path: str | Path | None = None, **options: Any):
        """Plot path error against time and the contour with the error magnified.

        See :func:`hydroservo.io.plots.plot_evaluations`.
        """
        from hydroservo.io.plots import plot_evaluations

        self._need_trace("plot")
        return plot_evaluations([self], path=path, **options)


class Simulation:
    """A machine, a contour, index weights and a time step, prepared once for many designs.

    Parameters
    ----------
    machine, contour : object or str or Path
        A loaded object, a shipped name or a file path. Defaults: the paper's.
    index : IndexWeights, str, Path or None
        Weights, a shipped name or a path; None or ``"auto"`` (the default): the index
        that fits the contour (``hydroservo.scoring.index.resolve_index``: the paper's on the
        paper's contour, ``reversals`` on any other).
    dt : float
        Time step, s. The corners of the contour are also made step boundaries.
    time_limit : float, optional
        Longest simulated time, s (default: the contour's duration + 0.7 s).
    max_time : float, optional
        Refuse a run longer than this, s of simulated time (default: the limit in force,
        4 h unless set with ``hydroservo.io.limits.max_time_limit``); a run too large for
        this machine's memory is refused too (see :mod:`hydroservo.io.limits`).
    keep_trace : bool, optional
        Keep every sample of a long run in ``Evaluation.trace`` (default: only for a run
        of at most ``chunk_steps`` steps, which is simulated in one piece and always
        keeps its trace). A longer run is simulated, scored and its peaks found chunk by
        chunk, in memory that does not grow with its length; without the trace its
        Evaluation still has the index, terms, t_f, peaks, max |e_p| and goal metrics.
    chunk_steps : int, optional
        Time steps per chunk (default ``CHUNK_STEPS``); a run of more steps is streamed.
        The results are those of the run in one piece (to rounding of the lead-out).

    Raises
    ------
    InputError
        If an input is invalid, or the run would exceed ``max_time`` or the memory: the
        message gives the simulated time, steps and memory it would need.
    """

    def __init__(
        self,
        machine: Machine | str | Path = "paper",
        contour: Contour | str | Path = "paper",
        index: IndexWeights | str | Path | None = None,
        dt: float = DEFAULT_DT,
        time_limit: float | None = None,
        max_time: float | None = None,
        keep_trace: bool | None = None,
        chunk_steps: int | None = None,
    ):
        self.machine = machine if isinstance(machine, Machine) else load_machine(machine)
        self.contour = contour if isinstance(contour, Contour) else load_contour(contour)
        self.index = resolve_index(index, self.contour)
        if not (
            isinstance(dt, (int, float))
            and not isinstance(dt, bool)
            and math.isfinite(dt)
            and dt > 0
        ):
            raise InputError(f"time step dt must be a positive number, got {dt!r}")
        self.dt = float(dt)
        # A machine with motion limits is commanded by the trajectory planner (with a
        # lead-out along the last tangent, as the contour's own command has); the path
        # error and index still refer to the programmed contour.
        self.max_time = limits.current_max_time() if max_time is None else max_time
        if chunk_steps is not None and not (
            isinstance(chunk_steps, int) and not isinstance(chunk_steps, bool) and chunk_steps >= 2
        ):
            raise InputError(f"chunk_steps must be a whole number >= 2, got {chunk_steps!r}")
        self._chunk = CHUNK_STEPS if chunk_steps is None else chunk_steps
        if time_limit is None and _limits_of(self.machine) is not None:
            # before planning: a program refused as programmed is refused planned (slower)
            limits.check_run_size(
                self.contour,
                self.dt,
                self.contour.duration + LEAD_OUT_TIME,
                self.max_time,
                self.contour.command_rows(),
                stream_steps=None if keep_trace else self._chunk,
            )
        self.planned = _plan_for(self.contour, self.machine)
        self.planned_table = None if self.planned is None else self.planned.to_command_table()
        self._time_limit_given = time_limit
        if time_limit is None and self.planned_table is not None:
            time_limit = float(self.planned_table.t[-1])
        elif time_limit is None:
            time_limit = self.contour.duration + LEAD_OUT_TIME
        if not (
            isinstance(time_limit, (int, float))
            and not isinstance(time_limit, bool)
            and math.isfinite(time_limit)
            and time_limit > 0
        ):
            raise InputError(f"time_limit must be a positive number, got {time_limit!r}")
        self.time_limit = float(time_limit)
        self._n_max = math.ceil(self.time_limit / self.dt) + 2
        self.streamed = self._n_max > self._chunk
        self.keep_trace = (not self.streamed) if keep_trace is None else bool(keep_trace)
        self.keep_trace |= self.index.score != "integral"  # a G_b index needs the samples
        # Before anything is allocated: refuse a run too long or too large (see limits).
        limits.check_run_size(
            self.contour,
            self.dt,
            self.time_limit,
            self.max_time,
            self.contour.command_rows()
            if self.planned_table is None
            else self.planned_table.t.size,
            stream_steps=self._chunk if self.streamed and not self.keep_trace else None,
        )
        self._breaks = self.contour.corner_times
        times = self.contour.times
        last = len(self.contour.segments) - 1
        self._finish = np.concatenate(
            [
                self.contour.finish_line,
                [times[last] + FINISH_CHECK_FRACTION * (times[last + 1] - times[last])],
            ]
        )
        self._machine_rows = kernel.machine_rows(self.machine)
        self._geometry = self.contour.geometry
        self._seg_t0 = np.ascontiguousarray(times[:-1])
        self._sides = np.ascontiguousarray(self.contour.overshoot_sides)
        self._counted = self.contour.counted
        self._pass_start = _pass_starts(self._counted)
        self._rapids = not bool(self._counted.all())  # the command's segment matters then
        self._last_substeps: tuple | None = None  # (machine, parameter bytes, substeps)
        self._windows = self.index.windows(self.contour)
        self._weights = self.index.as_array()
        self.duration = self.contour.duration
        # The segment times and peak windows on the clock of the command the run follows.
        self._times, self._peak_windows = times, self.contour.peak_windows
        if self.planned_table is not None:
            self._seg_t0, self._finish[4], self.duration = planned_timing(
                self.contour, self.planned, self.planned_table, FINISH_CHECK_FRACTION
            )
            self._times = np.append(self._seg_t0, self.duration)
            self._peak_windows = tuple(
                PeakWindow(
                    self.retime(w.start), None if w.end is None else self.retime(w.end), w.kind
                )
                for w in self._peak_windows
            )
        if not self.streamed:  # a streamed run builds its command chunk by chunk
            ct, cx, cy = self.contour.command_table(self.time_limit)
            self._command_t = ct
            self._command_xy = np.ascontiguousarray(np.vstack([cx, cy]))
            self._grid_command = kernel.grid_command(ct, self._command_xy, self.dt, self._n_max)
        announce_compilation()  # one line on a terminal if the kernels will compile

    def _pass_floor(self, on: np.ndarray | None) -> np.ndarray | None:
        """Per sample, the first segment of the pass the command is on (None without
        rapids): the nearest-point search never stays on a pass the command has left.
        ``on``: the segment the command is on at each sample (``_command_segments``)."""
        if on is None:
            return None
        return self._pass_start[np.clip(on, 0, self._pass_start.size - 1)]

    def locate(self, t, x, y, hint, last, err, xd, yd, vxd, vyd, seg, sd, fused=True):
        """The path errors of samples (t, x, y) as every run scores them, into ``err`` (in),
        the nearest points, desired velocities, segments and path positions
        (``scoring.locate``; ``fused=False``: step by step, the reference): on a contour
        with rapids the search stays on the pass the command is on, and a sample while the
        command is on a rapid reads 0. ``hint`` and ``last`` (segment, e_p in) continue an
        earlier search (0, 0.0 at a run's start).

        Returns
        -------
        hint, last : int, float
            Where the next chunk's search starts.
        """
        if fused:
            return scoring.locate(
                t,
                x,
                y,
                self._geometry,
                self._seg_t0,
                self._pass_start,
                self._counted,
                self._rapids,
                hint,
                last,
                err,
                xd,
                yd,
                vxd,
                vyd,
                seg,
                sd,
            )
        if t.size == 0:
            return hint, last
        on = self._command_segments(t)
        floor, rapid = self._pass_floor(on), self._on_rapid(on)
        path_errors(x, y, self._geometry, err, xd, yd, vxd, vyd, seg, sd, hint, last, floor, rapid)
        hint, last = int(seg[-1]), float(err[-1])
        if rapid is not None:
            if rapid[-1]:  # the next chunk starts pinned as well
                hint, last = int(floor[-1]), 0.0
            err[rapid] = 0.0  # not counted on rapids
        return hint, last

    def integrate(self, t, err, q, vx, vy, vxd, vyd, n, t_end, terms, accumulate=False) -> None:
        """The index's four terms over the first ``n`` samples up to ``t_end`` (s), into
        ``terms`` (added to them with ``accumulate``), with this contour's segments,
        overshoot sides, f4 windows and weights (``index.integrate_index``)."""
        integrate_index(
            t,
            err,
            q,
            vx,
            vy,
            vxd,
            vyd,
            n,
            t_end,
            self._seg_t0,
            self._sides,
            self._counted,
            self._windows,
            self._weights,
            terms,
            accumulate,
        )

    def _on_rapid(self, on: np.ndarray | None) -> np.ndarray | None:
        """Per sample, whether the command is on a rapid (None without rapids)."""
        if on is None:
            return None
        return self._counted[np.clip(on, 0, self._counted.size - 1)] == 0

    def _command_segments(self, t: np.ndarray) -> np.ndarray | None:
        """The contour segment the command is on at each time (None when every segment is
        counted: nothing depends on it then)."""
        if self._counted.all():
            return None
        return np.searchsorted(self._seg_t0, t, side="right") - 1

    def with_machine(self, machine: Machine) -> Simulation:
        """The same contour, index and step on another machine (shares the prepared command)."""
        if _limits_of(machine) != _limits_of(self.machine):  # another plan
            return Simulation(
                machine,
                self.contour,
                self.index,
                self.dt,
                self._time_limit_given,
                self.max_time,
                self.keep_trace if self.streamed else None,
                self._chunk,
            )
        other = copy.copy(self)
        other.machine = machine
        other._machine_rows = kernel.machine_rows(machine)
        return other

    def retime(self, t: float) -> float:
        """A time of the contour's own clock on the clock of the run's command (the same
        unless the machine's motion limits have it planned): piecewise linear between
        the segments' times."""
        if self.planned_table is None:
            return float(t)
        times = self.contour.times
        if t >= times[-1]:
            return float(self._times[-1] + (t - times[-1]))
        return float(np.interp(t, times, self._times))

    def command_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The command a run follows by default, as (t, xc, yc) up to the time limit: the
        planned command on a machine with motion limits, else the contour's own."""
        if self.planned_table is None:
            return self.contour.command_table(self.time_limit)
        table = self.planned_table
        return table.t, table.xc, table.yc

    def with_dt(self, dt: float) -> Simulation:
        """The same set-up at another time step."""
        return Simulation(
            self.machine,
            self.contour,
            self.index,
            dt,
            self.time_limit,
            self.max_time,
            self.keep_trace if self.streamed else None,
            None if self._chunk == CHUNK_STEPS else self._chunk,
        )

    def parameters(self, design: Design) -> np.ndarray:
        """The kernel's parameter table (2, NPAR) for a design on this machine.

        Row 0 holds the x axis, row 1 the y axis, in the order of
        ``kernel.PARAMETER_NAMES`` (filled by name, see ``kernel.parameter_rows``).
        """
        return kernel.parameter_rows(design, base=self._machine_rows)

    def substeps(self, design: Design, params: np.ndarray, reuse: bool = True) -> int:
        """RK4 steps per time step for a design (``kernel.stable_substeps`` of the fastest
        rate of the linearised axes, ``linear.fastest_rate``).

        The eigenvalues cost more than the rest of a run's Python around the kernel, so
        the last design's count is kept (``reuse``): a design run again with another
        command (learning, a command's Jacobian) reuses it. It is keyed by the kernel's
        parameter table ``params`` (design and machine values) and this machine.
        """
        key = params.tobytes()
        last = self._last_substeps
        if reuse and last is not None and last[0] is self.machine and last[1] == key:
            return last[2]
        machine = self.machine
        axes = machine.axes if machine.x != machine.y else (machine.x,)
        rate = max(fastest_rate(axis, design) for axis in axes)
        substeps = kernel.stable_substeps(rate, self.dt)
        self._last_substeps = (machine, key, substeps)
        return substeps

    def initial_state(
        self, params: np.ndarray, velocity=None, start=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state start (docs/model.md section 1) of both axes: states and friction modes.

        By default the axes follow the contour's first segment from its start point.
        """
        velocity = self.contour.start_velocity if velocity is None else velocity
        start = self.contour.segments[0].start if start is None else start
        y0 = np.empty((2, kernel.NSTATE))
        modes = np.empty(2, dtype=np.int64)
        for a in range(2):
            y0[a], modes[a] = kernel.steady_state(params[a], velocity[a], start[a])
        return y0, modes

    def run(
        self,
        design: Design | Mapping[str, float] | str | Path,
        command: CommandTable | None = None,
        run_until: float | None = None,
        states: bool = False,
        fused: bool = True,
    ) -> Evaluation:
        """Evaluate one design.

        Parameters
        ----------
        design : Design, mapping or str
        command : CommandTable, optional
            Command the servos follow instead of the contour's own; path error, desired
            velocity, overshoot side and index still refer to the contour.
        run_until : float, optional
            Simulate to this time even after the tool has passed the end (t_f and the
            index are still taken at the first pass); used by learning methods.
        states : bool, optional
            Keep the servo states in the trace too (``Trace.states``: pressure, valve
            current, flow-limit flag, friction mode per axis); off by default, when the
            kernel records none of them.
        fused : bool, optional
            Score the samples in one compiled pass (``hydroservo.scoring.one_pass``, the default).
            False: step by step in Python as before that pass existed, the reference
            that ``benchmarks/bench_evaluate.py`` and ``tests/scoring/test_fused.py`` compare it
            with (the same results, bit for bit).

        Raises
        ------
        InputError
            If the design has a missing or unknown key or an invalid value.
        """
        design = as_design(design)
        if command is None:
            command = self.planned_table  # None: the contour's own command
        if self.streamed and run_until is None:
            return _Stream(self, design, command, states, fused).evaluation()
        t_max = self.time_limit if run_until is None else min(float(run_until), self.time_limit)
        t, x, y, vx, vy, xc, yc, status, events, *kept = self._trajectory(
            design, command, t_max, run_until is None, states, reuse_substeps=fused
        )
        # the tool, from the slides through the machine's geometric errors (if any)
        x, y, vx, vy = self.machine.geometric_errors.apply(x, y, vx, vy)
        n = t.size
        derived = np.empty((6, n))
        seg = np.empty(n, dtype=np.int64)
        err, xd, yd, vxd, vyd, sd = derived
        terms = np.empty(4)
        # Ended at the finish (an incomplete run is integrated to its last sample).
        finished = status == kernel.COMPLETED or (
            run_until is not None and status == kernel.TIMEOUT
        )
        if fused:
            t_f = scoring.score_run(
                t,
                x,
                y,
                vx,
                vy,
                self._geometry,
                self._seg_t0,
                self._pass_start,
                self._counted,
                self._rapids,
                self._finish,
                finished,
                self.index.f4_window == "x",
                self._sides,
                self._windows,
                self._weights,
                err,
                xd,
                yd,
                vxd,
                vyd,
                seg,
                sd,
                terms,
            )
        else:
            t_f = self._score_reference(t, x, y, vx, vy, finished, derived, seg, terms)
        t_f = float(t_f)
        if run_until is not None and status == kernel.TIMEOUT and math.isfinite(t_f):
            status = kernel.COMPLETED
        completed = status == kernel.COMPLETED and math.isfinite(t_f)
        t_end = t_f if completed else float(t[n - 1])
        oscillation = None
        if run_until is None and status in (kernel.COMPLETED, kernel.TIMEOUT):
            oscillation = self._oscillation(design, command, t, vx, vy, xc, yc, t_end)
        trace = Trace(
            t=t,
            x=x,
            y=y,
            xc=xc,
            yc=yc,
            path_error=err,
            vx=vx,
            vy=vy,
            xd=xd,
            yd=yd,
            vxd=vxd,
            vyd=vyd,
            seg=seg,
            path_position=sd,
            states=kept[0] if states else None,
        )
        return self._evaluation(design, status, t_f, terms, oscillation, trace, events, fused=fused)

    def _score_reference(self, t, x, y, vx, vy, finished, derived, seg, terms) -> float:
        """``scoring.score_run`` step by step, as ``run`` scored a run before that pass
        existed (``fused=False``): the reference it is measured and tested against.
        ``derived`` holds the rows e_p, xd, yd, vxd, vyd and path position to fill."""
        err, xd, yd, vxd, vyd, sd = derived
        self.locate(t, x, y, 0, 0.0, err, xd, yd, vxd, vyd, seg, sd, fused=False)
        t_f = self._finish_time(t, x, y)
        n = t.size
        t_end = t_f if finished and math.isfinite(t_f) else float(t[n - 1])
        q = xd if self.index.f4_window == "x" else sd
        self.integrate(t, err, q, vx, vy, vxd, vyd, n, t_end, terms)
        return t_f

    def _evaluation(
        self, design, status, t_f, terms, oscillation, trace, events, summary=None, fused=True
    ) -> Evaluation:
        """The Evaluation of a finished run (one piece or streamed): the index, and the
        state it ended in (``outcome.run_outcome``: completed, or why not; a limit cycle)
        with the set-up it ran on."""
        planned = self.planned_table is not None

        def evaluation(completed: bool, index: float, reason: str) -> Evaluation:
            return Evaluation(
                design=design,
                index=index,
                terms=dict(zip(TERM_NAMES, map(float, terms))),
                t_f=t_f if status == kernel.COMPLETED else math.nan,
                completed=completed,
                reason=reason,
                trace=trace,
                events=int(events),
                dt=self.dt,
                contour=self.contour,
                f4_window=self.index.f4_window,
                f4_windows=self._windows,
                oscillating=oscillation is not None,
                index_name=self.index.name,
                summary=summary,
                segment_times=self._times if planned else None,
                peak_windows=self._peak_windows if planned else None,
                fused=fused,
            )

        ended = run_outcome(
            status,
            t_f,
            oscillation,
            index=lambda: score_index(self.index, terms, trace, self.contour),
            largest_error_in=lambda: evaluation(True, 0.0, "").max_abs_error,
            size_in=self.contour.size,
        )
        return evaluation(ended.completed, ended.index, ended.reason)

    def _oscillation(
        self,
        design: Design,
        command: CommandTable | None,
        t: np.ndarray,
        vx: np.ndarray,
        vy: np.ndarray,
        xc: np.ndarray,
        yc: np.ndarray,
        t_end: float,
    ) -> osc.Oscillation | None:
        """A sustained oscillation of the run, or None (see :mod:`hydroservo.scoring.oscillation`):
        at the end of every rapid's settle, and at the end of the run (confirmed by
        simulating on into the lead-out, only when the run still swings at its end)."""
        a = osc.threshold(self.contour)
        signals = (("x", vx, xc), ("y", vy, yc))
        times = self._times  # on the clock of the command
        for i, seg in enumerate(self.contour.segments):
            stop = float(times[i + 1])
            if not seg.rapid or seg.dwell <= 0 or stop > t_end:
                continue
            # the settle's last half, short of the samples whose velocity difference
            # already sees the next segment's start
            edge = stop - SETTLE_EDGE_STEPS * self.dt
            late = (t <= edge) & (t >= stop - 0.5 * seg.dwell)
            for k, (axis, v, c) in enumerate(signals):
                half = osc.swinging(t, v, c, a, edge, since=stop - seg.dwell)
                if half is None:
                    continue
                u = osc.velocity_errors(t, vx, vy, xc, yc)[k]
                amplitude = float(np.abs(u[late]).max(initial=0.0))
                if amplitude >= a:
                    return osc.Oscillation(
                        axis,
                        amplitude,
                        2.0 * half,
                        f"at the end of the {seg.dwell:g} s settle after "
                        f"the rapid that ends at t = {stop:.4g} s",
                    )
        for axis, v, c in signals:
            half = osc.swinging(t, v, c, a, t_end)
            if half is None:
                continue
            t_to = t_end + max(osc.MIN_EXTENSION, osc.EXTENSION_HALF_PERIODS * half)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Notice)  # said once already
                longer = Simulation(self.machine, self.contour, self.index, self.dt, t_to)
            te, _, _, vxe, vye, xce, yce, status, _ = longer._trajectory(
                design, command, t_to, stop_at_finish=False
            )
            if status == kernel.DIVERGED:
                return osc.Oscillation(
                    axis,
                    math.nan,
                    math.nan,
                    f"{MAX_DEVIATION:g} in off the command "
                    f"{te[-1] - t_end:.3g} s after the end of the run",
                )
            ue = dict(zip(osc.AXES, osc.velocity_errors(te, vxe, vye, xce, yce)))[axis]
            found = osc.sustained_after(te, ue, a, 0.5 * (t_end + t_to), t_to)
            if found is not None:
                return osc.Oscillation(
                    axis,
                    *found,
                    f"{t_to - t_end:.3g} s after the end "
                    f"of the run, with nothing left to excite it",
                )
        return None

    def follow(
        self,
        design: Design,
        command: CommandTable,
        t_end: float,
        states: bool = False,
        start_velocity: tuple[float, float] | None = None,
        initial=None,
    ) -> tuple[dict[str, np.ndarray], str]:
        """The slides' samples following a command to ``t_end`` (no finish, no scoring):
        what a measured experiment is compared with (:mod:`hydroservo.studies.identify`).
        ``start_velocity`` (in/s per axis): the steady state the run starts in (default
        the command's first interval's); ``initial``: instead, a function of the
        kernel's parameter rows (2, NPAR) giving the start states and friction modes.

        Returns
        -------
        samples : dict
            ``t, x, y, vx, vy, xc, yc`` (s, in, in/s; the slides, without the machine's
            geometric errors) and, with ``states``, the rows of
            ``kernel.STATE_OUTPUT_NAMES``.
        status : str
            How the run ended (``kernel.STATUS``): "time limit reached" when it ran to
            ``t_end``, "diverged", ...
        """
        t_max = min(float(t_end), self.time_limit)
        *rows, status, _events, kept = (
            *self._trajectory(
                design,
                command,
                t_max,
                False,
                states=states,
                start_velocity=start_velocity,
                initial=initial,
            ),
            *(() if states else ({},)),
        )
        samples = dict(zip(("t", "x", "y", "vx", "vy", "xc", "yc"), rows))
        return {**samples, **kept}, kernel.STATUS[status]

    def _trajectory(
        self,
        design: Design,
        command: CommandTable | None,
        t_max: float,
        stop_at_finish: bool = True,
        states: bool = False,
        start_velocity: tuple[float, float] | None = None,
        reuse_substeps: bool = True,
        initial=None,
    ) -> tuple:
        """Simulate both axes up to ``t_max`` (or until the tool passes the end), from the
        steady state of ``start_velocity`` if given (a command's own otherwise), or from
        ``initial(params)`` (states, modes); ``reuse_substeps``: as :meth:`substeps` (the
        reference path computes them anew).

        Returns
        -------
        t, x, y, vx, vy, xc, yc : ndarray
            The samples (s, in, in/s).
        status : int
            A key of ``kernel.STATUS``.
        events : int
            Friction events located.
        states : dict
            Only with ``states=True``: the rows of ``kernel.STATE_OUTPUT_NAMES``.
        """
        if self.streamed:  # sized as streamed, chunk by chunk: this keeps every step
            limits.check_run_size(self.contour, self.dt, self.time_limit, self.max_time)
        params = self.parameters(design)
        if command is None:
            command = self.planned_table
        if command is None and self.streamed:  # run_until on a long run: all at once
            ct, cx, cy = self.contour.command_table(t_max)
            cxy = np.ascontiguousarray(np.vstack([cx, cy]))
            grid = kernel.grid_command(ct, cxy, self.dt, self._n_max)
            breaks = self._breaks
            velocity = self.contour.start_velocity
            start = self.contour.segments[0].start
        elif command is None:
            ct, cxy = self._command_t, self._command_xy
            grid, breaks = self._grid_command, self._breaks
            velocity = self.contour.start_velocity
            start = self.contour.segments[0].start
        else:
            ct = np.ascontiguousarray(command.t, dtype=np.float64)  # one compiled layout
            cxy = np.ascontiguousarray(np.vstack([command.xc, command.yc]))
            grid = kernel.grid_command(ct, cxy, self.dt, self._n_max)
            breaks = np.empty(0)
            velocity = command.start_velocity() if start_velocity is None else start_velocity
            start = (float(command.xc[0]), float(command.yc[0]))
        y0, modes = self.initial_state(params, velocity, start)
        finish = self._slide_finish()
        if not stop_at_finish:
            finish = finish.copy()
            finish[4] = math.inf
        if initial is not None:  # a start state of the caller's (a measured experiment's)
            y0, modes = initial(params)
        n_max = self._n_max
        out = np.empty((kernel.NOUT, n_max))
        substeps = self.substeps(design, params, reuse_substeps)
        kept = np.empty((kernel.NSTATE_OUT, n_max)) if states else None
        n, status, events = kernel.simulate(
            params,
            y0,
            modes,
            ct,
            cxy,
            grid,
            breaks,
            self.dt,
            substeps,
            t_max,
            finish,
            MAX_DEVIATION,
            out,
            0,  # k0, k_stop, memory and path passed as the chunks pass them: one
            -1,  # compiled signature (with or without the states)
            kept,
            np.zeros((3, kernel.NMEMORY)),
            grid,
        )
        t, x, y, vx, vy, xc, yc = (
            out[kernel.OUTPUT_NAMES.index(name), :n]
            for name in ("t", "x", "y", "vx", "vy", "xc", "yc")
        )
        if kept is None:
            return t, x, y, vx, vy, xc, yc, status, events
        rows = dict(zip(kernel.STATE_OUTPUT_NAMES, kept[:, :n]))
        return t, x, y, vx, vy, xc, yc, status, events, rows

    def _slide_finish(self) -> np.ndarray:
        """The finish check as the kernel sees it, for the slides: the tool's
        (``_finish``) through the machine's geometric errors
        (``GeometricErrors.slide_finish``)."""
        return self.machine.geometric_errors.slide_finish(self._finish)

    def _finish_time(self, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
        """First time the tool passes the finish line after t_check (nan if never)."""
        px, py, ux, uy, t_check = self._finish
        progress = (x - px) * ux + (y - py) * uy
        passed = np.flatnonzero((t >= t_check) & (progress >= 0.0))
        if passed.size == 0:
            return math.nan
        k = int(passed[0])
        if k == 0:
            return float(t[0])
        g0, g1 = progress[k - 1], progress[k]
        frac = 1.0 if g1 == g0 else min(max(-g0 / (g1 - g0), 0.0), 1.0)
        return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _limits_of(machine: Machine):
    from hydroservo.motion.planner import MotionLimits

    return MotionLimits.from_machine(machine)


def _plan_for(contour: Contour, machine: Machine):
    """The planned command of the contour and a lead-out on a machine with motion limits
    (its ``blend_tolerance_in``; the G-code reader records no G64 P or G61, so neither
    reaches the planner), or None."""
    from hydroservo.motion.planner import plan, with_lead_out

    motion = _limits_of(machine)
    if motion is None:
        return None
    return plan(with_lead_out(contour), motion)


@lru_cache(maxsize=8)
def _default_simulation(
    machine: str, contour: str, index: str, dt: float, time_limit: float | None, max_time: float
) -> Simulation:
    return Simulation(machine, contour, index, dt, time_limit, max_time)


def evaluate(
    design: Design | Mapping[str, float] | str | Path,
    *,
    machine: Machine | str | Path = "paper",
    contour: Contour | str | Path = "paper",
    index: IndexWeights | str | Path | None = None,
    dt: float = DEFAULT_DT,
    time_limit: float | None = None,
    command: CommandTable | str | Path | None = None,
    max_time: float | None = None,
    keep_trace: bool | None = None,
    states: bool = False,
) -> Evaluation:
    """Simulate a design on a contour and score it with the performance index.

    Parameters
    ----------
    design : Design, mapping or str
        The five parameters ``K1, T1, T2, K3, Lm`` (a dict, a Design, or a design file).
    machine, contour, index : object, name or path, optional
        Defaults: the paper's machine (Sec. V) and test contour (Fig. 2); the index that
        fits the contour (None or ``"auto"``: the paper's weights on the paper's contour,
        ``reversals`` on any other; see :class:`Simulation`).
    dt : float, optional
        Time step, s.
    time_limit : float, optional
        Longest simulated time, s.
    command : CommandTable or path, optional
        A timed command table (CSV path or object) the servos follow instead of the
        contour's own command; the path error and index still refer to the contour.
    max_time : float, optional
        Refuse a run of more simulated time than this, s (default: the limit in force,
        4 h; see :mod:`hydroservo.io.limits`).
    keep_trace : bool, optional
        Keep every sample of a long run (see :class:`Simulation`; a short run always
        keeps them).
    states : bool, optional
        Keep the servo states in the trace (``Trace.states``; see :meth:`Simulation.run`).

    Returns
    -------
    Evaluation

    Examples
    --------
    >>> import hydroservo as hs
    >>> ev = hs.evaluate("A")
    >>> round(ev.index, 2)
    1.37
    """
    design = as_design(design)
    if command is not None and not isinstance(command, CommandTable):
        command = load_command(command)
    if command is not None and time_limit is None:
        # a command that ends after the run would (a planned one, slower than programmed)
        # is followed to its end and the lead-out after it
        programmed = contour if isinstance(contour, Contour) else load_contour(contour)
        if command.t[-1] > programmed.duration + LEAD_OUT_TIME:
            time_limit = float(command.t[-1]) + LEAD_OUT_TIME
    names = (machine, contour, AUTO if index is None else index)
    if keep_trace is None and all(isinstance(v, (str, Path)) for v in names):
        limit = limits.current_max_time() if max_time is None else max_time
        sim = _default_simulation(*(str(v) for v in names), float(dt), time_limit, limit)
    else:
        sim = Simulation(machine, contour, index, dt, time_limit, max_time, keep_trace)
    return sim.run(design, command, states=states)


# --- long runs, chunk by chunk ------------------------------------------------------------

_KERNEL_ROWS = ("t", "x", "y", "vx", "vy", "xc", "yc")
_DERIVED = ("path_error", "xd", "yd", "vxd", "vyd", "path_position")
_SNAPSHOT = ("t", "x", "y", "vx", "vy", "path_error", "seg")


class _Part:
    """Segments i .. j-1 of a contour, as ``Contour.command_table`` reads them (with the
    contour's own times, so its rows are those of the whole table)."""

    def __init__(self, contour: Contour, i: int, j: int):
        self.segments = contour.segments[i:j]
        self.times = contour.times[i : j + 1]
        self.duration = float(self.times[-1])


class _Samples:
    """Arrays by ``Trace`` attribute name: a piece of a run."""

    def __init__(self, arrays: dict[str, np.ndarray]):
        self.__dict__.update(arrays)
        self.names = tuple(arrays)

    def __len__(self) -> int:
        return int(self.t.size)

    def part(self, lo: int, hi: int) -> _Samples:
        return _Samples({k: getattr(self, k)[lo:hi].copy() for k in self.names})

    @staticmethod
    def join(a: _Samples | None, b: _Samples) -> _Samples:
        if a is None:
            return b
        return _Samples({k: np.concatenate([getattr(a, k), getattr(b, k)]) for k in b.names})


class _Reversals:
    """The reversal count of u = v - dc/dt of one axis, taken sample by sample as
    ``oscillation.swinging`` does over the whole run (count, last two times, state)."""

    def __init__(self, a: float):
        self.a = a
        self.count, self.t_last, self.t_prev, self.state = 0, math.nan, math.nan, 0

    def scan(self, t: np.ndarray, u: np.ndarray) -> None:
        a = self.a
        sides = np.where(u >= a, 1, np.where(u <= -a, -1, 0))
        nz = np.flatnonzero(sides)
        if not nz.size:
            return
        s = sides[nz]
        prev = np.concatenate([[self.state], s[:-1]])
        counted = (s != prev) & (prev != 0)
        times = t[nz][counted]
        self.count += int(times.size)
        if times.size >= 2:
            self.t_prev, self.t_last = float(times[-2]), float(times[-1])
        elif times.size == 1:
            self.t_prev, self.t_last = self.t_last, float(times[-1])
        self.state = int(s[-1])

    def swinging(self, t_end: float, since: float = -math.inf) -> float | None:
        return osc.swinging_after(self.count, self.t_last, self.t_prev, t_end, since)


def _centered_u(s: _Samples, v: np.ndarray, c: np.ndarray, lo: int, hi: int, first, last):
    """u = v - dc/dt at samples lo .. hi-1 of ``s`` as ``oscillation`` takes it (centred,
    one-sided at the run's first and last sample)."""
    t = s.t
    k = np.arange(lo, hi)
    before = np.maximum(k - 1, 0)
    after = np.minimum(k + 1, len(t) - 1)
    if first and lo == 0:
        before[0] = 0
    if last and hi == len(t):
        after[-1] = len(t) - 1
    return v[k] - (c[after] - c[before]) / (t[after] - t[before])


class _Stream:
    """One evaluation of a long run, simulated and scored chunk by chunk.

    Each chunk is simulated from the state the last one ended in, on a command table
    built for its own segments; its path errors continue the nearest-point search, the
    index integral and the goal maxima run on, and every peak window keeps its best
    sample so far with its two neighbours (all a window's peak refinement uses). A
    chunk's last sample waits for the next chunk, which has its right neighbour.
    """

    def __init__(
        self,
        sim: Simulation,
        design: Design,
        command: CommandTable | None,
        states: bool = False,
        fused: bool = True,
    ):
        self.sim, self.design, self.command = sim, design, command
        self.states = states
        self.fused = fused  # scored by the compiled steps (False: the reference, in Python)
        self.state_rows = kernel.STATE_OUTPUT_NAMES if states else ()
        contour = sim.contour
        self.windows = list(sim._peak_windows) + list(ERROR_WINDOWS)
        self.starts = np.array([w.start for w in self.windows], dtype=np.float64)
        self.ends = np.array(
            [math.inf if w.end is None else w.end for w in self.windows], dtype=np.float64
        )
        self.best: list[tuple[float, _Samples] | None] = [None] * len(self.windows)
        self.goals = _zero_goals()
        self.terms = np.zeros(4)
        self.a = osc.threshold(contour)
        self.rev = {"x": _Reversals(self.a), "y": _Reversals(self.a)}
        times = sim._times
        self.settles = [
            (i, float(times[i + 1]), seg.dwell)
            for i, seg in enumerate(contour.segments)
            if seg.rapid and seg.dwell > 0
        ]
        self.settle_stops = np.array([s[1] for s in self.settles], dtype=np.float64)
        self.settle_from = np.array([s[1] - 0.5 * s[2] for s in self.settles], dtype=np.float64)
        self.settle_to = self.settle_stops - SETTLE_EDGE_STEPS * sim.dt
        self.settle_start = np.array([s[1] - s[2] for s in self.settles], dtype=np.float64)
        self.settle_half: list[dict[str, float | None]] = [{} for _ in self.settles]
        self.settle_amp = np.zeros((len(self.settles), 2))
        self.next_settle = 0
        self.kept: list[_Samples] | None = [] if sim.keep_trace else None
        self.carry: _Samples | None = None
        self.hint, self.last_error = 0, 0.0
        self.t_pass = math.nan  # when the tool passed the end, s (nan: not yet)

    # -- command ----------------------------------------------------------------------------
    def _command(self, k0: int, k_stop: int, t_end: float):
        """The chunk's command table, grid samples, corners and cross-coupling's path (the
        grid samples with ``PATH_HISTORY_S`` of steps before the chunk)."""
        sim = self.sim
        dt = sim.dt
        history = min(k0, path_history_steps(dt))
        t0, t1, margin = (k0 - history) * dt, k_stop * dt, 2.0 * dt
        if self.command is not None:
            full = self.command.t
            a = max(int(np.searchsorted(full, t0 - margin, side="right")) - 2, 0)
            b = min(int(np.searchsorted(full, t1 + margin, side="left")) + 2, full.size)
            ct = np.ascontiguousarray(full[a:b])
            cxy = np.ascontiguousarray(np.vstack([self.command.xc[a:b], self.command.yc[a:b]]))
            breaks = np.empty(0)
        else:
            contour = sim.contour
            times, n = contour.times, len(contour.segments)
            i = min(max(int(np.searchsorted(times, t0 - margin, side="right")) - 1, 0), n - 1)
            j = min(max(int(np.searchsorted(times, t1 + margin, side="left")), i + 1), n)
            ct, cx, cy = Contour.command_table(_Part(contour, i, j), t_end)  # type: ignore[arg-type]
            cxy = np.ascontiguousarray(np.vstack([cx, cy]))
            br = sim._breaks
            lo = int(np.searchsorted(br, k0 * dt + 1e-12, side="right"))
            hi = int(np.searchsorted(br, t1 + margin, side="right"))
            breaks = np.ascontiguousarray(br[lo:hi])
        path = kernel.grid_command(ct, cxy, dt, k_stop - k0 + history, k0 - history)
        grid = np.ascontiguousarray(path[:, 2 * history :])
        return ct, cxy, grid, breaks, path

    def _simulate(self, params, y0, modes, memory, substeps, k0, t_max, finish, t_end, take):
        """Chunks from step k0 until the kernel stops; ``take(samples, final, status)``.
        ``y0``, ``modes`` and the compensations' ``memory`` carry over from chunk to chunk."""
        sim = self.sim
        out = np.empty((kernel.NOUT, sim._chunk + 1))
        kept = np.empty((kernel.NSTATE_OUT, sim._chunk + 1)) if self.states else None
        events = 0
        while True:
            k_stop = k0 + sim._chunk
            ct, cxy, grid, breaks, path = self._command(k0, k_stop, t_end)
            n, status, ev = kernel.simulate(
                params,
                y0,
                modes,
                ct,
                cxy,
                grid,
                breaks,
                sim.dt,
                substeps,
                t_max,
                finish,
                MAX_DEVIATION,
                out,
                k0,
                k_stop,
                kept,
                memory,
                path,
            )
            events += ev
            first = 1 if k0 > 0 else 0  # a later chunk's first sample ended the last one
            rows = {
                name: out[kernel.OUTPUT_NAMES.index(name), first:n].copy() for name in _KERNEL_ROWS
            }
            for i, name in enumerate(self.state_rows):
                rows[name] = kept[i, first:n].copy()
            tool = sim.machine.geometric_errors.apply(rows["x"], rows["y"], rows["vx"], rows["vy"])
            rows["x"], rows["y"], rows["vx"], rows["vy"] = tool  # the tool, as in Simulation.run
            final = status != kernel.RUNNING
            take(_Samples(rows), final, status)
            if final:
                return status, events, k0 + n - 1
            k0 = k_stop

    # -- the run ----------------------------------------------------------------------------
    def evaluation(self) -> Evaluation:
        sim, design, command = self.sim, self.design, self.command
        params = sim.parameters(design)
        if command is None:
            velocity, start = sim.contour.start_velocity, sim.contour.segments[0].start
        else:
            velocity = command.start_velocity()
            start = (float(command.xc[0]), float(command.yc[0]))
        y0, modes = sim.initial_state(params, velocity, start)
        self.substeps = sim.substeps(design, params, self.fused)
        self.status = kernel.RUNNING
        self.memory = np.zeros((3, kernel.NMEMORY))
        status, events, k_last = self._simulate(
            params,
            y0,
            modes,
            self.memory,
            self.substeps,
            0,
            sim.time_limit,
            sim._slide_finish(),
            sim.time_limit,
            self._take,
        )
        t_f, t_end = self.t_f, self.t_end
        terms = self.terms
        oscillation = None
        if status in (kernel.COMPLETED, kernel.TIMEOUT):
            oscillation = self._oscillation(params, y0, modes, k_last, t_end)
        peaks = []
        for window, best in zip(self.windows, self.best):
            if best is None:
                peaks.append((math.nan, math.nan))
                continue
            s = best[1]
            peaks += (window_peaks if self.fused else window_peaks_reference)(
                s.t, s.x, s.y, s.vx, s.vy, s.path_error, s.seg, sim._geometry, [window], t_end
            )
        n_peaks = len(self.windows) - len(ERROR_WINDOWS)
        summary = {
            "t_end": float(t_end),
            "peaks": peaks[:n_peaks],
            "max_abs_error": max(abs(e) for _, e in peaks[n_peaks:]),
            "goals": dict(self.goals),
        }
        if self.kept is not None:
            whole = _Samples(
                {k: np.concatenate([getattr(p, k) for p in self.kept]) for k in self.kept[0].names}
            )
        else:
            whole = _Samples(
                {
                    k: np.empty(0, dtype=np.int64 if k == "seg" else np.float64)
                    for k in _KERNEL_ROWS + _DERIVED + ("seg",) + self.state_rows
                }
            )
        fields = {
            name: getattr(whole, name) for name in Trace.__dataclass_fields__ if name != "states"
        }
        states = {name: getattr(whole, name) for name in self.state_rows} if self.states else None
        trace = Trace(**fields, states=states)
        return sim._evaluation(
            design, status, t_f, terms, oscillation, trace, events, summary, self.fused
        )

    def _take(self, fresh: _Samples, final: bool, status: int) -> None:
        """Score one chunk's new samples (path error, index, goals, peaks, reversals)."""
        sim = self.sim
        m = len(fresh)
        derived = np.empty((6, m))
        seg = np.empty(m, dtype=np.int64)
        err, xd, yd, vxd, vyd, sd = derived
        if m:
            self.hint, self.last_error = sim.locate(
                fresh.t,
                fresh.x,
                fresh.y,
                self.hint,
                self.last_error,
                err,
                xd,
                yd,
                vxd,
                vyd,
                seg,
                sd,
                fused=self.fused,
            )
        for name, values in zip(_DERIVED, derived):
            fresh.__dict__[name] = values
        fresh.__dict__["seg"] = seg
        fresh.names = _KERNEL_ROWS + _DERIVED + ("seg",) + self.state_rows
        if self.kept is not None and m:
            self.kept.append(fresh)
        s = _Samples.join(self.carry, fresh)
        first_round = self.carry is None
        c0 = 0 if first_round else 1
        c1 = len(s) if final else len(s) - 1
        if math.isnan(self.t_pass) and len(s):
            # the tool's first pass of the end: the last chunk's, unless the machine's
            # geometric errors have the kernel stop the slides later
            self.t_pass = sim._finish_time(s.t, s.x, s.y)
        t_end = self.t_pass if math.isfinite(self.t_pass) else math.inf
        if final:
            self.t_f = self.t_pass
            self.completed = status == kernel.COMPLETED and math.isfinite(self.t_f)
            self.t_end = t_end = self.t_f if self.completed else float(s.t[-1])
        # The index: every interval from the last round's last sample on.
        i0 = 0 if first_round else 1
        q = s.xd if sim.index.f4_window == "x" else s.path_position
        part = slice(i0, len(s))
        sim.integrate(
            s.t[part],
            s.path_error[part],
            q[part],
            s.vx[part],
            s.vy[part],
            s.vxd[part],
            s.vyd[part],
            len(s) - i0,
            t_end,
            self.terms,
            accumulate=True,
        )
        if c1 > c0:
            cand = s.part(c0, c1)
            goal_maxima = _goal_maxima_fused if self.fused else _goal_maxima
            self.goals = goal_maxima(
                cand, t_end, sim.contour, sim.index.f4_window, sim._windows, self.goals, sim._times
            )
            self._peaks(s, c0, c1, t_end)
            self._reversals(s, c0, c1, t_end, first_round, final)
        self.carry = s.part(max(len(s) - 2, 0), len(s))

    def _peaks(self, s: _Samples, c0: int, c1: int, t_end: float) -> None:
        tc = s.t[c0:c1]
        ends = np.minimum(self.ends, t_end)
        hit = np.flatnonzero((self.starts <= tc[-1]) & (ends >= tc[0]))
        for w in hit:
            window = self.windows[w]
            closed = window.end is None
            lo = int(np.searchsorted(tc, window.start, side="left"))
            if closed:
                hi = int(np.searchsorted(tc, t_end, side="right"))
            else:
                hi = int(np.searchsorted(tc, window.end, side="left"))
            if hi <= lo:
                continue
            e = s.path_error[c0 + lo : c0 + hi]
            if window.kind == "abs":
                score_all = np.abs(e)
            else:
                score_all = e if window.kind == "max" else -e
            k = int(np.argmax(score_all))
            score = float(score_all[k])
            best = self.best[w]
            if best is None or score > best[0]:
                kk = c0 + lo + k
                self.best[w] = (
                    score,
                    _Samples({n: getattr(s, n)[max(kk - 1, 0) : kk + 2].copy() for n in _SNAPSHOT}),
                )

    def _reversals(self, s: _Samples, c0: int, c1: int, t_end: float, first: bool, last: bool):
        """Reversal scans up to t_end, stopped at every rapid's settle end on the way, and
        the settles' velocity-error amplitudes."""
        tc = s.t[c0:c1]
        keep = int(np.searchsorted(tc, t_end, side="right"))
        signals = (("x", s.vx, s.xc), ("y", s.vy, s.yc))
        us = {axis: _centered_u(s, v, c, c0, c0 + keep, first, last) for axis, v, c in signals}
        if self.settles:
            ug = osc.velocity_errors(s.t, s.vx, s.vy, s.xc, s.yc)
            near = (self.settle_stops >= tc[0]) & (self.settle_from <= tc[-1])
            for i in np.flatnonzero(near):
                a = int(np.searchsorted(tc, self.settle_from[i], side="left"))
                b = int(np.searchsorted(tc, self.settle_to[i], side="right"))
                for k in range(2):
                    if b > a:
                        amp = float(np.abs(ug[k][c0 + a : c0 + b]).max())
                        self.settle_amp[i, k] = max(self.settle_amp[i, k], amp)
        done = 0
        while self.next_settle < len(self.settles):
            i = self.next_settle
            edge = self.settle_to[i]
            pos = int(np.searchsorted(tc[:keep], edge, side="right"))
            if pos >= keep and not last:
                break
            for axis in ("x", "y"):
                self.rev[axis].scan(tc[done:pos], us[axis][done:pos])
                self.settle_half[i][axis] = self.rev[axis].swinging(edge, self.settle_start[i])
            done = max(done, pos)
            self.next_settle += 1
        for axis in ("x", "y"):
            self.rev[axis].scan(tc[done:keep], us[axis][done:keep])

    def _oscillation(self, params, y0, modes, k_last: int, t_end: float) -> osc.Oscillation | None:
        """As ``Simulation._oscillation``, from the chunks' reversal counts; the lead-out
        is simulated on from the state the run ended in."""
        a = self.a
        for (_i, stop, dwell), half, amp in zip(self.settles, self.settle_half, self.settle_amp):
            if stop > t_end:
                continue
            for k, axis in enumerate(osc.AXES):
                h = half.get(axis)
                if h is None:
                    continue
                if amp[k] >= a:
                    return osc.Oscillation(
                        axis,
                        float(amp[k]),
                        2.0 * h,
                        f"at the end of the {dwell:g} s settle after "
                        f"the rapid that ends at t = {stop:.4g} s",
                    )
        for axis in osc.AXES:
            half = self.rev[axis].swinging(t_end)
            if half is None:
                continue
            t_to = t_end + max(osc.MIN_EXTENSION, osc.EXTENSION_HALF_PERIODS * half)
            pieces: list[_Samples] = []
            finish = self.sim._slide_finish().copy()
            finish[4] = math.inf
            status, _, _ = self._simulate(
                params,
                y0.copy(),
                modes.copy(),
                self.memory.copy(),
                self.substeps,
                k_last,
                t_to,
                finish,
                t_to,
                lambda fresh, final, status, into=pieces: into.append(fresh),
            )
            ext = _Samples(
                {k: np.concatenate([getattr(p, k) for p in pieces]) for k in _KERNEL_ROWS}
            )
            if status == kernel.DIVERGED:
                return osc.Oscillation(
                    axis,
                    math.nan,
                    math.nan,
                    f"{MAX_DEVIATION:g} in off the command "
                    f"{ext.t[-1] - t_end:.3g} s after the end of the run",
                )
            ue = dict(zip(osc.AXES, osc.velocity_errors(ext.t, ext.vx, ext.vy, ext.xc, ext.yc)))[
                axis
            ]
            found = osc.sustained_after(ext.t, ue, a, 0.5 * (t_end + t_to), t_to)
            if found is not None:
                return osc.Oscillation(
                    axis,
                    *found,
                    f"{t_to - t_end:.3g} s after the end "
                    f"of the run, with nothing left to excite it",
                )
        return None


def _pass_starts(counted: np.ndarray) -> np.ndarray:
    """For each segment, the first counted segment of its pass: passes are separated by
    rapids (``counted == 0``), and a rapid belongs to the pass it leads into."""
    n = counted.size
    start = np.zeros(n, dtype=np.int64)
    first = 0
    for i in range(n):
        if not counted[i]:
            first = min(i + 1, n - 1)
        start[i] = first
    return start
