"""What every run of a set-up shares, prepared once: :class:`PreparedRun`.

The machine, contour, index weights and time step checked; the command planned on a
machine with motion limits; the contour's geometry, segment times, finish line and f4
windows on the clock of the run's command; and the steps every run scores its samples
with (path error, index integral, finish time) and builds its :class:`Evaluation` from.
:class:`~hydroservo.simulation.run.Simulation` runs designs on it in one piece,
:class:`~hydroservo.simulation.stream.StreamedRun` chunk by chunk.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import limits
from hydroservo.model import kernel
from hydroservo.model.compilation import announce_compilation
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.motion.contour import Contour, PeakWindow
from hydroservo.motion.loaders import load_contour
from hydroservo.scoring import one_pass as scoring
from hydroservo.scoring.index import (
    TERM_NAMES,
    IndexWeights,
    integrate_index,
    resolve_index,
    score_index,
)
from hydroservo.scoring.path_error import path_errors
from hydroservo.simulation.axis_runs import axis_runs
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.outcome import run_outcome
from hydroservo.simulation.planned_clock import planned_timing
from hydroservo.simulation.timestep import DEFAULT_DT

__all__ = [
    "PreparedRun",
    "CHUNK_STEPS",
    "LEAD_OUT_TIME",
    "MAX_DEVIATION",
    "PATH_HISTORY_S",
    "path_history_steps",
]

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


class PreparedRun:
    """The set-up of :class:`~hydroservo.simulation.run.Simulation`, prepared once for
    every design it runs, and the steps both of its runs (one piece, streamed) score
    their samples with.

    Parameters
    ----------
    machine, contour, index, dt, time_limit, max_time, keep_trace, chunk_steps
        As for :class:`~hydroservo.simulation.run.Simulation`.

    Raises
    ------
    InputError
        If an input is invalid, or the run would exceed ``max_time`` or the memory.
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
        if time_limit is None and limits_of(self.machine) is not None:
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
        self.axes = axis_runs(self.machine)  # the paper's servo or SI drives
        self._geometry = self.contour.geometry
        self._seg_t0 = np.ascontiguousarray(times[:-1])
        self._sides = np.ascontiguousarray(self.contour.overshoot_sides)
        self._counted = self.contour.counted
        self._pass_start = _pass_starts(self._counted)
        self._rapids = not bool(self._counted.all())  # the command's segment matters then
        self._last_substeps: tuple | None = None  # (machine, parameter bytes, substeps)
        # a drive's |lambda| h bound of its Runge-Kutta steps (None: ACCURATE_RATE_STEP);
        # a fit sets a coarser one and checks it against a quarter of it
        self.rate_step: float | None = None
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
        command is on a rapid reads 0.

        Parameters
        ----------
        t, x, y : ndarray
            The samples: time (s) and tool position (in).
        hint, last : int, float
            Where an earlier search ended (segment, e_p in): 0, 0.0 at a run's start.
        err, xd, yd, vxd, vyd, seg, sd : ndarray
            Filled, one value per sample: e_p (in), the nearest point (in), the desired
            velocity there (in/s), its segment and its path position (in).
        fused : bool
            The compiled search (default), or step by step in Python (the reference).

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
        """The index's four terms over the first ``n`` samples up to ``t_end``, with this
        contour's segments, overshoot sides, f4 windows and weights
        (``scoring.index.integrate_index``).

        Parameters
        ----------
        t, err, q, vx, vy, vxd, vyd : ndarray
            Time (s), e_p (in), what the f4 windows measure (in), tool and desired
            velocities (in/s), one value per sample.
        n : int
            Samples to integrate.
        t_end : float
            End of the integral, s (t_f, or the last sample of an incomplete run).
        terms : ndarray of 4
            Filled with the integrals of f1..f4 (added to with ``accumulate``).
        accumulate : bool
            Add to ``terms`` (a streamed run's chunks) instead of overwriting them.
        """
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

    def parameters(self, design: Design) -> np.ndarray:
        """The kernel's parameter table (2, NPAR) for a design on this machine.

        Row 0 holds the x axis, row 1 the y axis, in the order of
        ``kernel.PARAMETER_NAMES`` (filled by name, see ``kernel.parameter_rows``); on SI
        drive axes the drive kernel's rows (``model.axes.parameter_rows``).
        """
        return self.axes.rows(design)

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
        if self.rate_step is None:
            substeps = self.axes.substeps(design, self.dt)
        else:
            substeps = self.axes.substeps(design, self.dt, self.rate_step)
        self._last_substeps = (self.machine, key, substeps)
        return substeps

    def initial_state(
        self, params: np.ndarray, velocity=None, start=None, design=None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state start (docs/model.md section 1) of both axes: states and friction modes.

        By default the axes follow the contour's first segment from its start point. SI
        drive axes need the ``design`` (their controllers' memory starts settled too).
        """
        velocity = self.contour.start_velocity if velocity is None else velocity
        start = self.contour.segments[0].start if start is None else start
        return self.axes.initial_state(params, velocity, start, design)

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


def limits_of(machine: Machine):
    """The machine's motion limits (``MotionLimits.from_machine``), or None without any:
    a machine with them is commanded by the trajectory planner."""
    from hydroservo.motion.planner import MotionLimits

    return MotionLimits.from_machine(machine)


def _plan_for(contour: Contour, machine: Machine):
    """The planned command of the contour and a lead-out on a machine with motion limits
    (its ``blend_tolerance_in``; the G-code reader records no G64 P or G61, so neither
    reaches the planner), or None."""
    from hydroservo.motion.planner import plan, with_lead_out

    motion = limits_of(machine)
    if motion is None:
        return None
    return plan(with_lead_out(contour), motion)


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
