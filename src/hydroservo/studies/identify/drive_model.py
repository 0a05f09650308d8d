"""One measured experiment on an SI drive machine (a plant under its sampled controller,
:mod:`hydroservo.model.axes`) and its simulation: the measured command followed by the
drive kernel, read at the measured times.

The experiment runs with its design (the controllers' values); a controller value that
is fitted (``identify --fit Kp``) is the drive's unknown, the same in every experiment:
the design takes it from the machine's controller start, where the fit sets it
(:func:`~hydroservo.studies.identify.drive_parameters.drive_machine_with`).

Each axis starts at rest, settled on its command, or in the steady state of following
its command's first interval's velocity. An axis whose command moves at first may have
been at rest (a test motion from ``hydroservo experiment`` starts from rest) or moving
since long (a trace taken in the middle of a motion, or a run of the tool's own, which
starts in the steady state): the start whose simulation on the starting machine fits
that axis's signals better is taken (:meth:`DriveExperiment.choose_starts`), since the
two differ at first by the whole following error, or by the friction the loop holds,
far more than the values still to fit change. Until chosen an axis starts moving unless
its command creeps slower than ``REST_FRACTION`` of its top speed.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Iterable

import numpy as np

from hydroservo.errors import InputError, Notice
from hydroservo.model import contracts
from hydroservo.model.axes import MOTION_KEYS, DriveDesign
from hydroservo.model.machine import Machine
from hydroservo.simulation.axis_runs import ACCURATE_RATE_STEP
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.identify.measurement import Measurement
from hydroservo.studies.identify.model import Experiment, _still, command_path, first_seconds
from hydroservo.studies.identify.start import REST_FRACTION, start_velocity

__all__ = ["DriveExperiment", "DriveStart", "DRIVE_SIGNALS", "AMPERE"]

# The signals a drive's simulation gives: table positions and velocities, motor currents.
DRIVE_SIGNALS = ("x", "y", "vx", "vy", "ix", "iy")
_STATE_SIGNALS = ("ix", "iy")
_MOVING = (
    "moving (the steady state of its command's first velocity: it fits the signals better "
    "than a start at rest)"
)
_AT_REST = (
    "at rest on its command (its command sets off at once; a start at rest fits its "
    "signals better than one moving)"
)
AMPERE = 1e3  # a measurement's currents are in ma inside: a drive's A times this
STABLE_RATE_STEP = 2.0  # |lambda| h of RK4 within its stability (2.785 on the real axis)


@dataclasses.dataclass(frozen=True)
class DriveStart:
    """How one drive axis starts: following its command's first velocity (in/s) in the
    steady state, or at rest (0) settled on its command."""

    axis: str
    velocity: float
    how: str

    @property
    def at_rest(self) -> bool:
        """Whether it starts at rest."""
        return self.velocity == 0.0

    def to_dict(self) -> dict:
        """JSON-ready: ``velocity_in_per_s``, ``how``."""
        return {"velocity_in_per_s": self.velocity, "how": self.how}


class DriveExperiment(Experiment):
    """A measurement on a drive machine with the design it ran with, prepared to be
    simulated (the interface of :class:`~hydroservo.studies.identify.model.Experiment`).

    Parameters
    ----------
    measurement : Measurement
    design : DriveDesign
        The controllers' values it ran with.
    label : str, optional
        How reports name it (default: the file name).
    dt : float, optional
        The simulation's output step, s (the controllers run at their own cycles).
    fitted : iterable of str, optional
        Controller keys being fitted: taken from the machine's controller start instead
        of the design.

    Raises
    ------
    InputError
        A measured signal a drive does not have (a pressure).
    """

    def __init__(
        self,
        measurement: Measurement,
        design: DriveDesign,
        label: str = "",
        dt: float = DEFAULT_DT,
        fitted: Iterable[str] = (),
    ):
        other = [name for name in measurement.signals if name not in DRIVE_SIGNALS]
        if other:
            raise InputError(
                f"{measurement.source}: signal {other[0]}: a drive axis has none (its "
                f"signals: {', '.join(DRIVE_SIGNALS)}; the currents as ix_a, iy_a in A)"
            )
        self.measurement = measurement
        self.design = design
        self.label = label or measurement.source
        self.command = measurement.command()
        self.path = command_path(self.command)
        self.dt = dt
        self.fitted = tuple(fitted)
        self.needs_states = any(s in measurement.signals for s in _STATE_SIGNALS)
        self.starts = tuple(
            DriveStart(
                axis,
                v,
                "moving (steady state)"
                if v != 0.0
                else f"at rest on its command (it moves at first at less than "
                f"{100 * REST_FRACTION:g} % of its top speed)",
            )
            for axis, v in zip("xy", start_velocity(self.command))
        )
        self._creep = tuple(float(v) for v in self.command.start_velocity())
        self._simulation: Simulation | None = None
        self._grid: np.ndarray | None = None
        self.reuse_grid = True
        self.rate_step = fit_rate_step(dt)

    def _with_starts(self, starts: tuple[DriveStart, DriveStart]) -> DriveExperiment:
        """The same experiment from other starts (shares the prepared simulation)."""
        other = DriveExperiment.__new__(DriveExperiment)
        other.__dict__.update(self.__dict__)
        other.starts = starts
        return other

    def choose_starts(self, machine: Machine) -> DriveExperiment:
        """The experiment with each axis whose command moves at first started at rest or
        moving, whichever fits that axis's measured signals better on ``machine`` (their
        squared residuals over each signal's noise level; module description)."""
        moves = [s.axis for s, v in zip(self.starts, self._creep) if v != 0.0]
        if not moves:
            return self
        other = []
        for s, v in zip(self.starts, self._creep):
            if s.axis not in moves:
                other.append(s)
            elif s.at_rest:
                other.append(DriveStart(s.axis, v, _MOVING))
            else:
                other.append(DriveStart(s.axis, 0.0, _AT_REST))
        alternative = self._with_starts((other[0], other[1]))
        noise = self.measurement.noise()
        costs = []
        for candidate in (self, alternative):
            simulated, _status = candidate.simulate(machine)
            costs.append(
                {axis: _axis_cost(self.measurement, simulated, noise, axis) for axis in moves}
            )
        chosen = tuple(
            b if s.axis in moves and costs[1][s.axis] < costs[0][s.axis] else s
            for s, b in zip(self.starts, alternative.starts)
        )
        return self._with_starts((chosen[0], chosen[1]))

    def at_dt(self, dt: float) -> DriveExperiment:
        """The same experiment (and starts) simulated at another output step (and its
        Runge-Kutta steps' bound, :func:`fit_rate_step`)."""
        other = self._at_step(dt)
        other.rate_step = fit_rate_step(dt)
        return other

    def finer(self) -> DriveExperiment:
        """The same experiment with every step a quarter: the output step and the
        Runge-Kutta steps' bound (what the time-step checks compare with)."""
        other = self.at_dt(self.dt / 4)
        other.rate_step = self.rate_step / 4
        return other

    def window(self, seconds: float) -> DriveExperiment:
        """The same experiment (starts, step) on its first ``seconds`` of data."""
        cut = first_seconds(self.measurement, seconds)
        other = DriveExperiment(cut, self.design, self.label, self.dt, self.fitted)
        other.starts = self.starts
        return other

    def fitting(self, keys: Iterable[str]) -> DriveExperiment:
        """The same experiment with the controller keys ``keys`` taken from the machine
        (shares the prepared simulation)."""
        other = DriveExperiment.__new__(DriveExperiment)
        other.__dict__.update(self.__dict__)
        other.fitted = tuple(keys)
        return other

    def design_on(self, machine: Machine) -> DriveDesign:
        """The design the experiment runs with on ``machine``: its own, the fitted
        controller values the machine's."""
        if not self.fitted:
            return self.design
        controllers = []
        for axis, controller in zip(machine.axes, self.design.axes):
            start = dict(axis.controller_start)
            changes = {k: start[k] for k in self.fitted if k in start}
            controllers.append(
                contracts.replace_checked(
                    controller, changes, "identify", f"controller {self.design.controller}"
                )
            )
        return DriveDesign(self.design.controller, *controllers)

    def _prepared(self, machine: Machine) -> Simulation:
        """The simulation on this machine (the command prepared once, the machine
        swapped), without motion limits: the measured command is what the drives
        followed."""
        machine = machine.model_copy(
            update={
                name: dataclasses.replace(axis, **dict.fromkeys(MOTION_KEYS))
                for name, axis in zip("xy", machine.axes)
            }
        )
        if self._simulation is None:
            contour = self.path if self.path is not None else _still(self.command)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Notice)
                self._simulation = Simulation(
                    machine, contour, dt=self.dt, time_limit=self.measurement.duration + self.dt
                )
            self._simulation.rate_step = self.rate_step
            return self._simulation
        return self._simulation.with_machine(machine)

    def simulate(self, machine: Machine) -> tuple[dict[str, np.ndarray], str]:
        """The experiment's signals simulated on ``machine`` at the measured times.

        Returns
        -------
        signals : dict
            Every measured signal's name and ``xc, yc`` (in, in/s; currents in ma, as
            the measurement holds them).
        status : str
            "time limit reached" for a run that followed the whole command, "diverged", ...
        """
        sim = self._prepared(machine)
        samples, status = sim.follow(
            self.design_on(machine),
            self.command,
            self.measurement.duration + self.dt,
            self.needs_states,
            start_velocity=self.start_velocity,
            grid=self.command_grid(sim),
        )
        for name in _STATE_SIGNALS:
            if name in samples:
                samples[name] = samples[name] * AMPERE
        t = self.measurement.t
        names = (*self.measurement.signals, "xc", "yc")
        return {n: np.interp(t, samples["t"], samples[n]) for n in names}, status

    def with_gaps(self, gaps) -> DriveExperiment:
        """No backlash place to choose (the drive's start is its steady state)."""
        return self


def fit_rate_step(dt: float) -> float:
    """The bound of ``|lambda| h`` of a fit's Runge-Kutta steps at output step ``dt``:
    ``ACCURATE_RATE_STEP`` at the default step (a run's own), in proportion to a coarser
    step up to ``STABLE_RATE_STEP`` (RK4's stability, with a margin): a coarse record's
    fit resolves the plant's fastest mode no finer than it samples, and checks that
    against a quarter of it (:meth:`DriveExperiment.finer`)."""
    return min(STABLE_RATE_STEP, ACCURATE_RATE_STEP * max(dt / DEFAULT_DT, 1.0))


def _axis_cost(measurement: Measurement, simulated: dict, noise: dict, axis: str) -> float:
    """The squared residuals of one axis's measured signals over their noise levels
    (inf for a simulation that is not finite there)."""
    total = 0.0
    for name, measured in measurement.signals.items():
        if name[-1] != axis or not noise.get(name):
            continue
        ok = np.isfinite(measured)
        r = (simulated[name][ok] - measured[ok]) / noise[name]
        total += float(r @ r) if np.all(np.isfinite(r)) else np.inf
    return total
