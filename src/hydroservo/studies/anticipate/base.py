"""What every anticipation method shares: the contract, the reference and command tables."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.run import Simulation

__all__ = [
    "AnticipationMethod",
    "MethodOutput",
    "Reference",
    "flow_limited_speed",
    "ripple_time_constants",
    "axis_designs",
    "settings_from",
]


class AnticipationMethod(Protocol):
    """What every anticipation method is: a name, a settings type and ``compute``.

    A method is one module of :mod:`hydroservo.anticipate` that defines an object with
    these attributes and passes it to :func:`hydroservo.studies.anticipate.registry.register`;
    the package imports every module in it, so adding a method is adding one module.

    Attributes
    ----------
    name : str
        The name ``anticipate(method=...)`` and ``--method`` take.
    settings_type : type
        A frozen dataclass of the method's own settings (defaults for every field); the
        keyword options of :func:`~hydroservo.studies.anticipate.anticipate` are its fields.

    A method may also have ``check(design, settings)``, called before anything runs: it
    raises ``InputError`` (one line) where the method cannot apply to the design (an SI
    drive's controller it has no meaning for).
    """

    name: str
    settings_type: type

    def compute(
        self,
        reference: Reference,
        design: Design,
        settings: Any,
        progress: Callable[[Evaluation], None],
    ) -> MethodOutput:
        """The command (2, n) on the reference grid for ``design``, its details and
        (a method that retunes the servo) the servo it is for; ``progress`` is called
        with every simulated Evaluation."""


@dataclass(frozen=True)
class MethodOutput:
    """What a method's ``compute`` returns.

    Attributes
    ----------
    command : ndarray (2, n)
        The command on the reference grid (:meth:`Reference.table` makes it a table).
    details : dict
        Method-specific numbers (JSON-ready: gains, iterations, ...).
    design : Design or None
        The servo the command is for, when the method retuned it (else the given one).
    """

    command: np.ndarray
    details: dict = field(default_factory=dict)
    design: Design | None = None


def settings_from(method: AnticipationMethod, settings: Any = None, **options: Any) -> Any:
    """The method's settings: ``settings`` (its settings object or a mapping) updated by
    keyword ``options``; an option the method does not take raises ``InputError`` naming
    the method that takes it."""
    from hydroservo.studies.anticipate import registry

    cls = method.settings_type
    known = {f.name for f in fields(cls)}
    values: dict[str, Any] = {}
    if isinstance(settings, cls):
        values = {f.name: getattr(settings, f.name) for f in fields(cls)}
    elif isinstance(settings, Mapping):
        values = dict(settings)
    elif settings is not None:
        raise InputError(
            f"settings: method '{method.name}' takes {cls.__name__} or a mapping, "
            f"got {type(settings).__name__}"
        )
    values.update(options)
    for key in values:
        if key not in known:
            owners = [
                m.name
                for m in registry.methods().values()
                if key in {f.name for f in fields(m.settings_type)}
            ]
            where = (
                f"applies only to method {' or '.join(repr(o) for o in owners)}"
                if owners
                else "unknown setting"
            )
            raise InputError(
                f"{key}: {where}, not '{method.name}'"
                if owners
                else f"{key}: {where} of method '{method.name}' (known: "
                f"{', '.join(sorted(known)) or 'none'})"
            )
    return cls(**values)


def flow_limited_speed(simulation: Simulation) -> tuple[float, float]:
    """Largest slide speed each axis's flow limit allows (SQ KQ KG / dm), in/s; an SI
    drive has no flow limit (inf: its current limit bounds the acceleration, which the
    simulation has)."""
    if simulation.machine.drive:
        return (math.inf, math.inf)
    return tuple(a.SQ * a.KQ * a.KG / a.dm for a in simulation.machine.axes)


# An SI drive's position loop reads the command as it is (no ripple filter): its time
# constant, s, as good as none.
NO_RIPPLE_FILTER_S = 1e-12


def ripple_time_constants(machine) -> tuple[float, float]:
    """Each axis's command ripple filter time constant ``Trf``, s (an SI drive has none:
    ``NO_RIPPLE_FILTER_S``), as ``CommandTable.servo_speed`` takes them."""
    if machine.drive:
        return (NO_RIPPLE_FILTER_S, NO_RIPPLE_FILTER_S)
    return tuple(axis.Trf for axis in machine.axes)


def axis_designs(design) -> tuple:
    """The design of each axis, x first: the paper's one Design for both, or an SI drive
    design's controllers (``DriveDesign.axes``)."""
    return (design, design) if isinstance(design, Design) else tuple(design.axes)


@dataclass
class Reference:
    """The simulation's command (the contour's own, or the planned one on a machine with
    motion limits) sampled on the simulation grid up to the learning horizon."""

    simulation: Simulation
    horizon: float

    def __post_init__(self):
        sim = self.simulation
        self.dt = sim.dt
        self.t = sim.dt * np.arange(math.ceil(self.horizon / sim.dt) + 1)
        ct, cx, cy = sim.command_table()  # the planned command on a machine with limits
        self.r = np.vstack([np.interp(self.t, ct, cx), np.interp(self.t, ct, cy)])
        self._ct, self._cxy = ct, np.vstack([cx, cy])
        self.fft_length = 1 << math.ceil(math.log2(4 * self.t.size))

    def table(self, command: np.ndarray) -> CommandTable:
        """A command table: ``command`` (2, n) on the grid, then the contour's lead-out
        moved by the correction reached at the horizon."""
        tail = self._ct > self.t[-1] + 1e-12
        offset = command[:, -1] - self.r[:, -1]
        t = np.concatenate([self.t, self._ct[tail]])
        xy = np.hstack([command, self._cxy[:, tail] + offset[:, None]])
        return CommandTable(t, xy[0], xy[1])

    def within_speed(self, command: np.ndarray, limits) -> bool:
        """Whether each axis of a grid command, seen through its own ripple filter, stays
        below its speed limit."""
        speeds = self.table(command).servo_speed(ripple_time_constants(self.simulation.machine))
        return all(s <= l for s, l in zip(speeds, limits))

    def path_error_vector(self, ev: Evaluation) -> np.ndarray:
        """Nearest contour point minus slide position per axis (length |e_p|, normal to
        the path): the error with the tool's lateness along the path left out."""
        n = min(ev.trace.t.size, self.t.size)
        e = np.empty_like(self.r)
        e[0, :n] = ev.trace.xd[:n] - ev.trace.x[:n]
        e[1, :n] = ev.trace.yd[:n] - ev.trace.y[:n]
        e[:, n:] = e[:, n - 1 : n]
        return e

    def tracking_error(self, ev: Evaluation) -> np.ndarray:
        """Reference minus slide position per axis on the grid (held past the run's end)."""
        n = min(ev.trace.t.size, self.t.size)
        e = np.empty_like(self.r)
        e[0, :n] = self.r[0, :n] - ev.trace.x[:n]
        e[1, :n] = self.r[1, :n] - ev.trace.y[:n]
        e[:, n:] = e[:, n - 1 : n]
        return e
