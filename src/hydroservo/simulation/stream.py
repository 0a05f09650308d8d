"""A long run, simulated and scored chunk by chunk: :class:`StreamedRun`.

A run of more than ``chunk_steps`` time steps (:class:`~hydroservo.simulation.run.Simulation`)
is simulated from the state the last chunk ended in, and its samples scored as they come:
its memory does not grow with its length, and its results are those of the run in one
piece (to rounding of the lead-out).
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.model import kernel
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour
from hydroservo.scoring import oscillation as osc
from hydroservo.scoring.peaks import window_peaks, window_peaks_reference
from hydroservo.simulation.evaluation import (
    ERROR_WINDOWS,
    Evaluation,
    goal_maxima,
    goal_maxima_fused,
    zero_goals,
)
from hydroservo.simulation.limit_cycle import (
    SETTLE_EDGE_STEPS,
    lead_out_end,
    lead_out_oscillation,
    settle_oscillation,
)
from hydroservo.simulation.prepared import MAX_DEVIATION, PreparedRun, path_history_steps
from hydroservo.simulation.trace import Trace

__all__ = ["StreamedRun"]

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


class StreamedRun:
    """One evaluation of a long run, simulated and scored chunk by chunk.

    Each chunk is simulated from the state the last one ended in, on a command table
    built for its own segments; its path errors continue the nearest-point search, the
    index integral and the goal maxima run on, and every peak window keeps its best
    sample so far with its two neighbours (all a window's peak refinement uses). A
    chunk's last sample waits for the next chunk, which has its right neighbour.

    Parameters
    ----------
    sim : PreparedRun
        The set-up (a :class:`~hydroservo.simulation.run.Simulation` whose run is longer
        than its ``chunk_steps``).
    design : Design
    command : CommandTable or None
        A command followed instead of the contour's own (None: the contour's, built
        chunk by chunk).
    states : bool
        Keep the servo states in the trace (with a kept trace).
    fused : bool
        Score in the compiled steps (default), or step by step in Python (the reference).
    """

    def __init__(
        self,
        sim: PreparedRun,
        design: Design,
        command: CommandTable | None,
        states: bool = False,
        fused: bool = True,
    ):
        self.sim, self.design, self.command = sim, design, command
        self.states = states
        self.fused = fused  # scored by the compiled steps (False: the reference, in Python)
        self.state_rows = sim.axes.state_output_names if states else ()
        contour = sim.contour
        self.windows = list(sim._peak_windows) + list(ERROR_WINDOWS)
        self.starts = np.array([w.start for w in self.windows], dtype=np.float64)
        self.ends = np.array(
            [math.inf if w.end is None else w.end for w in self.windows], dtype=np.float64
        )
        self.best: list[tuple[float, _Samples] | None] = [None] * len(self.windows)
        self.goals = zero_goals()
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
        kept = np.empty((len(self.state_rows), sim._chunk + 1)) if self.states else None
        events = 0
        while True:
            k_stop = k0 + sim._chunk
            ct, cxy, grid, breaks, path = self._command(k0, k_stop, t_end)
            n, status, ev = sim.axes.simulate(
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
        """Simulate the run chunk by chunk, score it, and return its Evaluation (its
        ``summary`` holds the peaks, max |e_p|, goal metrics and end time gathered on the
        way; its trace holds the samples only if the set-up keeps them)."""
        sim, design, command = self.sim, self.design, self.command
        params = sim.parameters(design)
        if command is None:
            velocity, start = sim.contour.start_velocity, sim.contour.segments[0].start
        else:
            velocity = command.start_velocity()
            start = (float(command.xc[0]), float(command.yc[0]))
        y0, modes = sim.initial_state(params, velocity, start, design)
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
            raise_goals = goal_maxima_fused if self.fused else goal_maxima
            self.goals = raise_goals(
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
                    return settle_oscillation(axis, float(amp[k]), h, dwell, stop)
        for axis in osc.AXES:
            half = self.rev[axis].swinging(t_end)
            if half is None:
                continue
            t_to = lead_out_end(t_end, half)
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
            found = lead_out_oscillation(
                axis, a, t_end, t_to, status, ext.t, ext.vx, ext.vy, ext.xc, ext.yc
            )
            if found is not None:
                return found
        return None
