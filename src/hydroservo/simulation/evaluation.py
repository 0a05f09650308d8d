"""The result of one run: :class:`Evaluation` (the index, its terms, t_f, how the run
ended, the trace) and the goal metrics and peaks it finds in its samples."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.files import json_ready
from hydroservo.model.design import Design
from hydroservo.model.typed_arrays import inputs
from hydroservo.motion.contour import Contour, PeakWindow
from hydroservo.scoring import one_pass as scoring
from hydroservo.scoring.peaks import held_span, window_peaks, window_peaks_reference
from hydroservo.simulation.trace import Trace

__all__ = [
    "Evaluation",
    "ERROR_WINDOWS",
    "GOAL_NAMES",
    "zero_goals",
    "goal_maxima",
    "goal_maxima_fused",
]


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


def zero_goals() -> dict[str, float]:
    """The goal metrics before any sample: 0 for each of ``GOAL_NAMES``."""
    return dict.fromkeys(GOAL_NAMES, 0.0)


def goal_maxima(tr, t_end, contour, f4_window, f4_windows, goals, times=None) -> dict[str, float]:
    """``goals`` raised to the goal metrics of some samples (``Evaluation.goal_metrics``),
    step by step in numpy: the reference of :func:`goal_maxima_fused`.

    Parameters
    ----------
    tr : Trace or anything with its attributes
        The samples (a whole run, or a streamed run's chunk).
    t_end : float
        End of the scored run, s: later samples do not count.
    contour : Contour
        Its segments' overshoot sides and which segments count (rapids do not).
    f4_window : {"x", "path"}
        What the f4 windows measure: the nearest point's x or the path position, in.
    f4_windows : array_like of (float, float)
        The index's f4 (flat-spot) windows, in.
    goals : dict
        The maxima so far, by ``GOAL_NAMES`` (:func:`zero_goals` at a run's start).
    times : ndarray, optional
        The segment times on the run's clock, s (default the contour's).

    Returns
    -------
    dict
        ``overshoot``, ``undershoot`` (in), ``velocity_error`` (in/s) and ``flat`` (in):
        each the larger of ``goals``' and the samples'.
    """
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


def goal_maxima_fused(tr, t_end, contour, f4_window, f4_windows, goals, times=None):
    """:func:`goal_maxima` in one compiled pass (``scoring.one_pass.goal_maxima``): the
    same arguments and, bit for bit, the same result."""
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
        The design simulated: the servo's five parameters ``K1, T1, T2, K3, Lm``.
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
        """For each of :meth:`peaks`, the time span over which its value is held.

        An axis stuck by friction holds e_p constant for a while, so its peak has no single
        time; the span shows how long it lasts. Needs the run's samples (a long run keeps
        them only with ``keep_trace``).

        Returns
        -------
        list of (float, float)
            The first and last time, s, at which each peak's e_p is held, in the order
            of :meth:`peaks`: ``(t, t)`` for an ordinary peak at t, ``(nan, nan)`` for a
            window the run never reached.
        """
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
        return (goal_maxima_fused if self.fused else goal_maxima)(
            self.trace,
            self.t_end,
            self.contour,
            self.f4_window,
            self.f4_windows,
            zero_goals(),
            self.segment_times,
        )

    def write_trace(self, path: str | Path) -> None:
        """Write the run's samples as a CSV file (:meth:`Trace.write_csv`).

        The header is ``t_s,x_in,y_in,xc_in,yc_in,e_p_in``: time (s), the tool and the
        command (in), and the path error e_p (in), one row per sample.

        Parameters
        ----------
        path : str or Path
            The CSV file to write (its folder must exist; an existing file is replaced).

        Raises
        ------
        InputError
            If the run kept no samples (a long run without ``keep_trace``).
        """
        self._need_trace("write_trace")
        self.trace.write_csv(path)

    def save(self, folder: str | Path) -> Path:
        """Write the result into a folder: ``evaluation.json`` and ``trace.csv``.

        ``evaluation.json`` holds :meth:`to_dict`; ``trace.csv`` the samples
        (:meth:`write_trace`), left out for a long run that kept none.

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created, with its parents, if needed; files of the
            same names are replaced).

        Returns
        -------
        Path
            ``folder``.

        Examples
        --------
        >>> import hydroservo as hs
        >>> folder = hs.evaluate("A").save("out/design-a")  # doctest: +SKIP
        >>> sorted(p.name for p in folder.iterdir())  # doctest: +SKIP
        ['evaluation.json', 'trace.csv']
        """
        folder = Path(folder)
        with files.outputs():
            text = json.dumps(self.to_dict(), indent=2) + "\n"
            files.write_text(folder / "evaluation.json", text)
            if len(self.trace):
                self.write_trace(folder / "trace.csv")
        return folder

    def to_dict(self) -> dict[str, Any]:
        """The result's summary as plain values that :func:`json.dumps` accepts.

        Non-finite numbers become None, so ``index`` is None for a run that did not
        complete. A run planned within a machine's motion limits says so
        (``"command": "planned"``).

        Returns
        -------
        dict
            ``design`` (the five parameters), ``index``, ``terms`` (the integrals of
            f1..f4), ``t_f_s`` (s), ``completed``, ``oscillating``, ``reason``,
            ``index_weights`` (their name), ``max_abs_error_mils`` (mils), ``peaks`` (each
            ``{"t_s": s, "error_mils": mils}``), ``events`` (friction events), ``dt_s``
            (s) and ``notices`` (what the contour's reader said). Keys carry their unit
            where they have one.

        Examples
        --------
        >>> import hydroservo as hs
        >>> summary = hs.evaluate("A").to_dict()
        >>> summary["completed"], round(summary["t_f_s"], 3)
        (True, 0.833)
        """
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
        """Plot the path error against time and the contour with the error magnified.

        The left panel draws e_p(t) in mils; the right one the contour and the tool, at
        the nearest point plus ``magnification`` times the error. Needs the run's samples
        (a long run keeps them only with ``keep_trace``).

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there (PNG, SVG or PDF, by suffix); None: only draw it.
        **options
            Passed to :func:`hydroservo.io.plots.plot_evaluations`: ``labels`` (the legend
            entry), ``magnification`` (of the error on the path; default from the largest
            error and the contour's size), ``reference_peaks`` (``(t_s, mils)`` pairs to
            mark, e.g. the paper's Table 1), ``reference_label``, ``title`` and ``ax`` (a
            pair of matplotlib Axes to draw on).

        Returns
        -------
        Drawn
            The figure, its two axes and the lines drawn
            (:class:`hydroservo.io.plots.Drawn`).

        Examples
        --------
        >>> import hydroservo as hs
        >>> drawn = hs.evaluate("A").plot("design-a.png")  # doctest: +SKIP
        """
        from hydroservo.io.plots import plot_evaluations

        self._need_trace("plot")
        return plot_evaluations([self], path=path, **options)
