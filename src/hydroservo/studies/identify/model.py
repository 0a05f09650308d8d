"""One measured experiment and its simulation: the measured command followed from the
state the data start in (:mod:`.start`: the steady state of its first interval, or at
rest at the measured lag on the side of the backlash the data show), read at the
measured times."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from hydroservo.errors import InputError, Notice
from hydroservo.model import kernel
from hydroservo.model.design import Design
from hydroservo.model.machine import MOTION_KEYS, Machine
from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour
from hydroservo.motion.segments import Line
from hydroservo.scoring.path_error import path_errors
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.identify.measurement import Measurement
from hydroservo.studies.identify.start import AxisStart, measured_starts, rest_state, start_velocity

__all__ = ["Experiment", "command_path", "first_seconds", "start_velocity", "STATE_SIGNALS"]

# Measured signals the simulation gives only with the servo states.
STATE_SIGNALS = ("px", "py", "ix", "iy")
_STRAIGHT = 1e-9  # a command turning less than this (sine of the angle) goes straight on


def command_path(command: CommandTable) -> Contour | None:
    """The path the command draws: a polyline of its rows (rows that go straight on at
    the same speed merged, rows that stand still left out); None if it never moves."""
    p = np.column_stack([command.xc, command.yc])
    t = command.t
    step = np.diff(p, axis=0)
    length = np.hypot(step[:, 0], step[:, 1])
    moving = np.flatnonzero(length > 1e-9)
    if moving.size == 0:
        return None
    starts, ends = [int(moving[0])], [int(moving[0]) + 1]
    for k in moving[1:]:
        k = int(k)
        a = step[ends[-1] - 1]
        b = step[k]
        la, lb = length[ends[-1] - 1], length[k]
        same_speed = abs(la / (t[ends[-1]] - t[ends[-1] - 1]) - lb / (t[k + 1] - t[k])) <= (
            1e-6 * lb / (t[k + 1] - t[k])
        )
        straight = k == ends[-1] and abs(a[0] * b[1] - a[1] * b[0]) <= _STRAIGHT * la * lb
        if straight and same_speed and a @ b > 0:
            ends[-1] = k + 1
        else:
            starts.append(k)
            ends.append(k + 1)
    segments = []
    for a, b in zip(starts, ends):
        run = float(np.hypot(*(p[b] - p[a])))
        segments.append(Line(tuple(p[a]), tuple(p[b]), run / float(t[b] - t[a])))
    return Contour(segments, name="measured command")


class Experiment:
    """A measurement with the design it was run with, prepared to be simulated.

    Parameters
    ----------
    measurement : Measurement
    design : Design
    label : str, optional
        How reports name it (default: the file name).
    dt : float, optional
        Simulation time step, s.
    """

    def __init__(
        self,
        measurement: Measurement,
        design: Design,
        label: str = "",
        dt: float = DEFAULT_DT,
        starts: tuple[AxisStart, AxisStart] | None = None,
    ):
        self.measurement = measurement
        self.design = design
        self.label = label or measurement.source
        self.command = measurement.command()
        self.path = command_path(self.command)
        self.dt = dt
        self.needs_states = any(s in measurement.signals for s in STATE_SIGNALS)
        self.starts = measured_starts(measurement, self.command) if starts is None else starts
        self._simulation: Simulation | None = None
        self._grid: np.ndarray | None = None
        self.reuse_grid = True

    def __repr__(self) -> str:
        return f"Experiment({self.label}: {self.measurement!r})"

    def at_dt(self, dt: float) -> Experiment:
        """The same experiment (and start) simulated at another time step."""
        return self._at_step(dt)

    def _at_step(self, dt: float):
        """A copy at time step ``dt``: its command, path and starts shared (they do not
        depend on the step: the path's geometry, once computed, serves every step), the
        simulation and the command's grid made anew at the step."""
        other = type(self).__new__(type(self))
        other.__dict__.update(self.__dict__)
        other.dt = dt
        other._simulation = None
        other._grid = None
        return other

    def finer(self) -> Experiment:
        """The same experiment at a quarter of the time step (what the time-step checks
        compare with)."""
        return self.at_dt(self.dt / 4)

    def window(self, seconds: float) -> Experiment:
        """The same experiment (start, time step) on its first ``seconds`` of data."""
        return Experiment(
            first_seconds(self.measurement, seconds), self.design, self.label, self.dt, self.starts
        )

    def with_gaps(self, gaps: dict[str, tuple[float, str]]) -> Experiment:
        """The same experiment with the motor's place in the backlash of axes at rest
        chosen (``{"y": (-1.0, "how")}``); shares the prepared simulation."""
        starts = tuple(s.with_gap(*gaps[s.axis]) if s.axis in gaps else s for s in self.starts)
        other = Experiment.__new__(Experiment)
        other.__dict__.update(self.__dict__)
        other.starts = starts
        return other

    def design_on(self, machine: Machine) -> Design:
        """The design the experiment runs with on ``machine`` (its own: the paper's
        machine keys are no controller values)."""
        return self.design

    @property
    def start_velocity(self) -> tuple[float, float]:
        """The steady-state velocity each axis starts in, in/s (0: at rest)."""
        return (self.starts[0].velocity, self.starts[1].velocity)

    def _initial(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The start state of both axes for the kernel's parameter rows (2, NPAR)."""
        y0 = np.empty((2, kernel.NSTATE))
        modes = np.empty(2, dtype=np.int64)
        origin = (float(self.command.xc[0]), float(self.command.yc[0]))
        for a, start in enumerate(self.starts):
            if start.velocity != 0.0 or start.sliding(params[a]):
                velocity = start.velocity or start.creep
                y0[a], modes[a] = kernel.steady_state(params[a], velocity, origin[a])
            else:
                y0[a], modes[a] = rest_state(params[a], start, origin[a])
        return y0, modes

    def _prepared(self, machine: Machine) -> Simulation:
        """The simulation on this machine (the command prepared once, the machine swapped):
        without motion limits, since the measured command is what the servos followed."""
        machine = machine.model_copy(
            update={
                axis: getattr(machine, axis).model_copy(update=dict.fromkeys(MOTION_KEYS))
                for axis in ("x", "y")
            }
        )
        if self._simulation is None:
            contour = self.path if self.path is not None else _still(self.command)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Notice)
                self._simulation = Simulation(
                    machine, contour, dt=self.dt, time_limit=self.measurement.duration + self.dt
                )
            return self._simulation
        return self._simulation.with_machine(machine)

    def command_grid(self, simulation: Simulation) -> np.ndarray | None:
        """The measured command sampled on the simulation's grid, once for every machine
        (None if ``reuse_grid`` is off: sampled anew at each run, as the reference fit
        did)."""
        if not self.reuse_grid:
            return None
        if self._grid is None:
            self._grid = simulation.command_grid(self.command)
        return self._grid

    def simulate(self, machine: Machine) -> tuple[dict[str, np.ndarray], str]:
        """The experiment's signals simulated on ``machine`` at the measured times.

        Returns
        -------
        signals : dict
            Every measured signal's name (``x``, ``vx``, ``px``, ...) and ``xc, yc``.
        status : str
            "time limit reached" for a run that followed the whole command, "diverged", ...
        """
        sim = self._prepared(machine)
        samples, status = sim.follow(
            self.design,
            self.command,
            self.measurement.duration + self.dt,
            self.needs_states,
            initial=self._initial,
            grid=self.command_grid(sim),
        )
        t = self.measurement.t
        names = (*self.measurement.signals, "xc", "yc")
        return {n: np.interp(t, samples["t"], samples[n]) for n in names}, status

    def path_error(self, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
        """The path error (in, > 0 left of the path) of positions against the commanded
        path; None for a command that never moves."""
        if self.path is None:
            return None
        ok = np.isfinite(x) & np.isfinite(y)
        xs, ys = np.ascontiguousarray(x[ok]), np.ascontiguousarray(y[ok])
        n = xs.size
        err, xd, yd, vxd, vyd, sd = np.empty((6, n))
        seg = np.empty(n, dtype=np.int64)
        path_errors(xs, ys, self.path.geometry, err, xd, yd, vxd, vyd, seg, sd)
        out = np.full(x.shape, np.nan)
        out[ok] = err
        return out


def first_seconds(measurement: Measurement, seconds: float) -> Measurement:
    """The measurement's rows up to ``seconds`` (its resolutions as found on the whole)."""
    keep = measurement.t <= seconds
    return dataclasses.replace(
        measurement,
        t=measurement.t[keep],
        xc=measurement.xc[keep],
        yc=measurement.yc[keep],
        signals={name: v[keep] for name, v in measurement.signals.items()},
        lines=measurement.lines[keep],
        resolution=measurement.resolutions(),
    )


def _still(command: CommandTable) -> Contour:
    """A command that never moves still needs a contour for the simulation's set-up."""
    x, y = float(command.xc[0]), float(command.yc[0])
    if not np.isfinite(x + y):
        raise InputError("measured command: not a number in its first row")
    return Contour([Line((x, y), (x + 1e-3, y), 1.0)], name="measured command (still)")
