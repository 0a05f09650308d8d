"""One run of a design in one piece: :class:`Simulation`, the set-up prepared once for
many designs, simulates both axes with the compiled kernel and scores the samples; a run
too long for one piece is streamed (:mod:`hydroservo.simulation.stream`)."""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hydroservo.errors import Notice
from hydroservo.io import limits
from hydroservo.model import kernel
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine
from hydroservo.motion.command import CommandTable
from hydroservo.scoring import one_pass as scoring
from hydroservo.scoring import oscillation as osc
from hydroservo.simulation.axis_runs import axis_runs
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.limit_cycle import (
    SETTLE_EDGE_STEPS,
    lead_out_end,
    lead_out_oscillation,
    settle_oscillation,
)
from hydroservo.simulation.prepared import (
    CHUNK_STEPS,
    MAX_DEVIATION,
    PreparedRun,
    limits_of,
)
from hydroservo.simulation.stream import StreamedRun
from hydroservo.simulation.trace import Trace

__all__ = ["Simulation"]


class Simulation(PreparedRun):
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

    Examples
    --------
    >>> import hydroservo as hs
    >>> sim = hs.Simulation()  # the paper's machine, contour and index
    >>> [round(sim.run(name).index, 2) for name in ("A", "B")]
    [1.37, 0.07]
    """

    def with_machine(self, machine: Machine) -> Simulation:
        """The same contour, index and time step on another machine.

        The prepared command is shared, so swapping the machine costs nothing beside it:
        how a study runs one design on many machines (a Monte Carlo draw, an identified
        machine). A machine with other motion limits plans its own command, so it gets a
        new set-up.

        Parameters
        ----------
        machine : Machine
            The machine to simulate on (its axes' parameters in their units: in, s, psi,
            ma, ...; see :class:`hydroservo.Machine`).

        Returns
        -------
        Simulation
            A new simulation; this one is unchanged.

        Examples
        --------
        >>> import hydroservo as hs
        >>> sim = hs.Simulation()
        >>> frictionless = sim.machine.replace(TF=0.0)  # no Coulomb friction on x and y
        >>> round(sim.with_machine(frictionless).run("A").index, 2)
        0.12
        """
        if limits_of(machine) != limits_of(self.machine):  # another plan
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
        other.axes = axis_runs(machine)
        return other

    def with_dt(self, dt: float) -> Simulation:
        """The same machine, contour and index at another time step.

        Used to check a result against a finer step (:mod:`hydroservo.simulation.timestep`).

        Parameters
        ----------
        dt : float
            The time step, s.

        Returns
        -------
        Simulation
            A new simulation, prepared anew for that step; this one is unchanged.

        Examples
        --------
        >>> import hydroservo as hs
        >>> sim = hs.Simulation()
        >>> round(sim.with_dt(sim.dt / 4).run("A").index, 2)
        1.37
        """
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

    def run(
        self,
        design: Design | Mapping[str, float] | str | Path,
        command: CommandTable | None = None,
        run_until: float | None = None,
        states: bool = False,
        fused: bool = True,
    ) -> Evaluation:
        """Simulate one design on this set-up and score it with the performance index.

        Parameters
        ----------
        design : Design, mapping or str
            The five parameters ``K1, T1, T2, K3, Lm`` (a Design, a dict of them, a shipped
            design's name such as ``"A"``, or a design file's path): the servo's gains and
            time constants, in their units (docs/model.md section 2).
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

        Returns
        -------
        Evaluation
            The index, its terms, t_f (s), how the run ended, its peaks and its samples.

        Raises
        ------
        InputError
            If the design has a missing or unknown key or an invalid value.
        """
        design = self.axes.design(design)
        if command is None:
            command = self.planned_table  # None: the contour's own command
        if self.streamed and run_until is None:
            return StreamedRun(self, design, command, states, fused).evaluation()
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
                    return settle_oscillation(axis, amplitude, half, seg.dwell, stop)
        for axis, v, c in signals:
            half = osc.swinging(t, v, c, a, t_end)
            if half is None:
                continue
            t_to = lead_out_end(t_end, half)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Notice)  # said once already
                longer = Simulation(self.machine, self.contour, self.index, self.dt, t_to)
            te, _, _, vxe, vye, xce, yce, status, _ = longer._trajectory(
                design, command, t_to, stop_at_finish=False
            )
            found = lead_out_oscillation(axis, a, t_end, t_to, status, te, vxe, vye, xce, yce)
            if found is not None:
                return found
        return None

    def follow(
        self,
        design: Design,
        command: CommandTable,
        t_end: float,
        states: bool = False,
        start_velocity: tuple[float, float] | None = None,
        initial=None,
        grid: np.ndarray | None = None,
    ) -> tuple[dict[str, np.ndarray], str]:
        """The slides' samples following a command to ``t_end``, neither finished nor scored.

        What a measured experiment is compared with (:mod:`hydroservo.studies.identify`):
        the run goes on to ``t_end`` whether or not the tool passes the contour's end.

        Parameters
        ----------
        design : Design
            The five parameters ``K1, T1, T2, K3, Lm`` of the servo.
        command : CommandTable
            The timed command the servos follow (s, in).
        t_end : float
            Simulate up to this time, s (at most the set-up's ``time_limit``).
        states : bool, optional
            Also return the servo states (the rows of ``kernel.STATE_OUTPUT_NAMES``:
            pressure, psi; valve current, ma; flow-limit flag; friction mode).
        start_velocity : (float, float), optional
            The steady state the run starts in: the velocity of each axis, in/s (default:
            that of the command's first interval).
        initial : callable, optional
            Instead of a steady state: a function of the kernel's parameter rows (an array
            of shape (2, NPAR)) that returns the start states (2, NSTATE) and the friction
            modes (2,) of both axes, e.g. an axis at rest, stuck by friction.
        grid : ndarray, optional
            The command sampled on this set-up's grid (:meth:`command_grid` of it), if
            the caller keeps it: a command followed many times (a fit) is sampled once.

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
                grid=grid,
            ),
            *(() if states else ({},)),
        )
        samples = dict(zip(("t", "x", "y", "vx", "vy", "xc", "yc"), rows))
        return {**samples, **kept}, kernel.STATUS[status]

    def command_grid(self, command: CommandTable) -> np.ndarray:
        """A command sampled on this set-up's grid, every half step.

        Parameters
        ----------
        command : CommandTable
            The command, in.

        Returns
        -------
        ndarray
            Its x and y, in, every half time step (what :meth:`follow` takes as ``grid``:
            ``kernel.grid_command``).
        """
        if self.streamed:  # the grid keeps every step: sized before it is made
            limits.check_run_size(self.contour, self.dt, self.time_limit, self.max_time)
        cxy = np.vstack([command.xc, command.yc])
        return kernel.grid_command(command.t, cxy, self.dt, self._n_max)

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
        grid: np.ndarray | None = None,
    ) -> tuple:
        """Simulate both axes up to ``t_max`` (or until the tool passes the end), from the
        steady state of ``start_velocity`` if given (a command's own otherwise), or from
        ``initial(params)`` (states, modes); ``reuse_substeps``: as :meth:`substeps` (the
        reference path computes them anew); ``grid``: ``command`` sampled on the grid
        (:meth:`command_grid`), if prepared.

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
            if grid is None:
                grid = kernel.grid_command(ct, cxy, self.dt, self._n_max)
            breaks = np.empty(0)
            velocity = command.start_velocity() if start_velocity is None else start_velocity
            start = (float(command.xc[0]), float(command.yc[0]))
        y0, modes = self.initial_state(params, velocity, start, design)
        finish = self._slide_finish()
        if not stop_at_finish:
            finish = finish.copy()
            finish[4] = math.inf
        if initial is not None:  # a start state of the caller's (a measured experiment's)
            y0, modes = initial(params)
        n_max = self._n_max
        out = np.empty((kernel.NOUT, n_max))
        substeps = self.substeps(design, params, reuse_substeps)
        kept = np.empty((len(self.axes.state_output_names), n_max)) if states else None
        n, status, events = self.axes.simulate(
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
        rows = dict(zip(self.axes.state_output_names, kept[:, :n]))
        return t, x, y, vx, vy, xc, yc, status, events, rows
