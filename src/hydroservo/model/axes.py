"""The axis as a choice: the registry of plants and controllers, an SI drive axis of a
machine file (:class:`DriveAxis`), a design of its controller (:class:`DriveDesign`) and
their packing for the compiled drive kernel (:mod:`hydroservo.model.kernels.drive`).

A machine file's axis names its ``plant`` and its ``controller`` (default ``"paper"``,
the paper's hydraulic servo, :class:`hydroservo.model.machine.AxisMachine`). Any other
plant is a frozen dataclass of SI values (:data:`PLANTS`); its controller's values may
stand in the same table as the start of a design, which a design file or ``--set``
completes or overrides (:func:`drive_design`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files, units
from hydroservo.model import contracts
from hydroservo.model import drive_layout as layout
from hydroservo.model.controllers import cascade, p_ff, pid
from hydroservo.model.controllers.cascade import Cascade
from hydroservo.model.controllers.compensation import DriveCompensation
from hydroservo.model.controllers.p_ff import PFF
from hydroservo.model.controllers.pid import Pid
from hydroservo.model.plants import ballscrew, cylinder, linear_motor
from hydroservo.model.plants.ballscrew import BallScrew
from hydroservo.model.plants.cylinder import Cylinder
from hydroservo.model.plants.linear_motor import LinearMotor

__all__ = [
    "PLANTS",
    "CONTROLLERS",
    "PAPER",
    "PLANT_CONTROLLERS",
    "PLANT_DECLARES",
    "CONTROLLER_DECLARES",
    "LENGTH_UNIT_M",
    "DriveAxis",
    "DriveDesign",
    "drive_axis",
    "without_controller",
    "drive_design",
    "as_drive_design",
    "split_compensation",
    "parameter_rows",
    "initial_state",
]

PAPER = "paper"
# The plants and controllers by name: (contract, kind in the compiled kernel).
PLANTS: dict[str, tuple[type, int]] = {
    "ballscrew": (BallScrew, ballscrew.KIND),
    "linear_motor": (LinearMotor, linear_motor.KIND),
    "cylinder": (Cylinder, cylinder.KIND),
}
CONTROLLERS: dict[str, tuple[type, int]] = {
    "cascade": (Cascade, cascade.KIND),
    "pid": (Pid, pid.KIND),
    "p_ff": (PFF, p_ff.KIND),
}
# What every plant class declares (class constants; tests/model/test_axes.py checks each
# registered plant): its controllers, the first its default, and why no other
# (``CONTROLLERS``, ``CONTROLLERS_WHY``), the values that differ between machines
# (``PERTURBED``: (key, relative spread)) and those identify fits by default
# (``IDENTIFIED``). Every controller class: its sampling periods (``PERIODS``), the gains
# tuned by default (``LOOP_GAINS``), its velocity feedforward fraction
# (``FEEDFORWARD``, or None) and the gain that sets its steady following lag
# (``POSITION_GAIN``, 1/s, the lag about its inverse; None: no one gain does). A study
# reads these, never a table keyed by a plant's name.
PLANT_DECLARES = ("CONTROLLERS", "CONTROLLERS_WHY", "PERTURBED", "IDENTIFIED")
CONTROLLER_DECLARES = ("PERIODS", "LOOP_GAINS", "FEEDFORWARD", "POSITION_GAIN")
# The controllers each plant runs under (the first: its default).
PLANT_CONTROLLERS = {name: cls.CONTROLLERS for name, (cls, _) in PLANTS.items()}
# The contour's and command's length unit (in), in m: the drive kernel works in SI.
LENGTH_UNIT_M = 0.0254
# Motion limits of the planner an SI axis may give too (in the planner's units).
MOTION_KEYS = (
    "max_velocity_in_per_s",
    "max_feed_in_per_s",
    "max_acceleration_in_per_s2",
    "max_jerk_in_per_s3",
    "blend_tolerance_in",
)


@dataclasses.dataclass(frozen=True)
class DriveAxis:
    """One SI drive axis: its plant, its controller's name and start values.

    Attributes
    ----------
    plant_name, controller_name : str
        Keys of :data:`PLANTS` and :data:`CONTROLLERS`.
    plant : BallScrew or LinearMotor
        The plant's values.
    controller_start : tuple of (key, value)
        The controller's values the machine file gives (checked one by one; a design
        completes them).
    """

    plant_name: str
    controller_name: str
    plant: Any
    controller_start: tuple = ()
    max_velocity_in_per_s: float | None = None
    max_feed_in_per_s: float | None = None
    max_acceleration_in_per_s2: float | None = None
    max_jerk_in_per_s3: float | None = None
    blend_tolerance_in: float | None = None

    def as_table(self) -> dict[str, Any]:
        """The axis as a machine file's table gives it (what :func:`drive_axis` reads)."""
        table = {"plant": self.plant_name, "controller": self.controller_name}
        table.update(contracts.values(self.plant))
        table.update({k: list(v) if isinstance(v, tuple) else v for k, v in self.controller_start})
        table.update({k: getattr(self, k) for k in MOTION_KEYS if getattr(self, k) is not None})
        return table

    def replace(self, **changes: Any) -> DriveAxis:
        """A copy with some plant values changed (checked)."""
        plant = contracts.replace_checked(
            self.plant, changes, "machine", f"plant {self.plant_name}"
        )
        return dataclasses.replace(self, plant=plant)

    def linear_limit(self) -> DriveAxis:
        """This axis without its plant's nonlinearities (``plant.linear_limit``)."""
        return dataclasses.replace(self, plant=self.plant.linear_limit())

    def controller(self, values: Mapping[str, Any] | None = None, where: str = "design"):
        """The controller from the machine's start values and ``values`` over them.

        Raises
        ------
        InputError
            A key missing from both, unknown, or out of its range.
        """
        contract = CONTROLLERS[self.controller_name][0]
        table = {**dict(self.controller_start), **dict(values or {})}
        return contracts.from_table(contract, table, where, f"controller {self.controller_name}")


def without_controller(table: Mapping[str, Any]) -> dict[str, Any]:
    """An SI axis's table without its controller and the controller's values (what a
    machine file keeps of a base whose axis runs under another controller)."""
    name = table.get("controller")
    if name not in CONTROLLERS:
        return dict(table)
    keys = set(contracts.keys(CONTROLLERS[name][0])) | {"controller"}
    return {k: v for k, v in table.items() if k not in keys}


def drive_axis(table: Mapping[str, Any], where: str) -> DriveAxis:
    """A :class:`DriveAxis` from a machine file's values for one axis.

    Parameters
    ----------
    table : mapping
        ``plant``, ``controller`` (optional: the plant's default), the plant's values,
        optionally the controller's (a start of the design) and motion limits.
    where : str
        Named in messages.

    Raises
    ------
    InputError
        One line naming ``where`` and the key at fault.
    """
    values = dict(table)
    plant_name = values.pop("plant")
    if plant_name not in PLANTS:
        known = ", ".join((PAPER, *PLANTS))
        raise InputError(f"{where}: key 'plant': unknown plant {plant_name!r} (known: {known})")
    controller_name = values.pop("controller", PLANT_CONTROLLERS[plant_name][0])
    if controller_name not in PLANT_CONTROLLERS[plant_name]:
        known = ", ".join(PLANT_CONTROLLERS[plant_name])
        raise InputError(
            f"{where}: key 'controller': plant {plant_name} runs under {known}, "
            f"not {controller_name!r}: {PLANTS[plant_name][0].CONTROLLERS_WHY}"
        )
    plant_cls, controller_cls = PLANTS[plant_name][0], CONTROLLERS[controller_name][0]
    plant_keys, controller_keys = contracts.keys(plant_cls), contracts.keys(controller_cls)
    for key in values:
        if key not in plant_keys and key not in controller_keys and key not in MOTION_KEYS:
            raise InputError(
                f"{where}: key '{key}': not a key of plant {plant_name} "
                f"({', '.join(plant_keys)}) nor of controller {controller_name} "
                f"({', '.join(controller_keys)})"
            )
    plant = contracts.from_table(
        plant_cls,
        {k: v for k, v in values.items() if k in plant_keys},
        where,
        f"plant {plant_name}",
    )
    start = contracts.partial_table(
        controller_cls,
        {k: v for k, v in values.items() if k in controller_keys},
        where,
        f"controller {controller_name}",
    )
    limits = {
        key: contracts.number(values[key], key, where, low_open=True)
        for key in MOTION_KEYS
        if key in values
    }
    return DriveAxis(plant_name, controller_name, plant, tuple(sorted(start.items())), **limits)


@dataclasses.dataclass(frozen=True)
class DriveDesign:
    """A design of an SI drive machine's controllers: one controller per axis.

    Attributes
    ----------
    controller : str
        Its name (a key of :data:`CONTROLLERS`).
    x, y : Cascade, Pid or PFF
        Each axis's controller values.
    compensation : DriveCompensation
        The compensations of both axes (all off by default).
    """

    controller: str
    x: Any
    y: Any
    compensation: DriveCompensation = dataclasses.field(default_factory=DriveCompensation)

    @property
    def axes(self) -> tuple:
        """The two controllers, x first."""
        return (self.x, self.y)

    @property
    def compensations(self) -> dict[str, float]:
        """The compensation keys that are on (``DriveCompensation``), with their values
        (feedforward is each controller's own)."""
        return self.compensation.on()

    def as_dict(self) -> dict[str, float]:
        """The numbers of the design (as a Design's: what reports print): those both axes
        share by key, those that differ as ``x.KEY``, ``y.KEY``. Lists (notches) and
        choices (``position_feedback``) are in :meth:`as_table`."""
        table = self.as_table()
        return {k: v for k, v in table.items() if isinstance(v, float)}

    def as_table(self) -> dict[str, Any]:
        """Every value, as a design file gives them: those both axes share by key, those
        that differ as ``x.KEY``, ``y.KEY``."""
        x, y = contracts.values(self.x), contracts.values(self.y)
        data: dict[str, Any] = {}
        for key, value in x.items():
            if y[key] == value:
                data[key] = value
            else:
                data[f"x.{key}"], data[f"y.{key}"] = value, y[key]
        return {**data, **self.compensations}

    def replace(self, **changes: Any) -> DriveDesign:
        """A copy with the same values changed on both axes, controller values and
        compensations alike (checked; ``backlash_mm``... in any spelling)."""
        what = f"controller {self.controller}"
        values, compensation = split_compensation(changes, "design")
        if compensation:
            compensation = contracts.replace_checked(
                self.compensation, compensation, "design", "compensations"
            )
        return DriveDesign(
            self.controller,
            contracts.replace_checked(self.x, values, "design", what) if values else self.x,
            contracts.replace_checked(self.y, values, "design", what) if values else self.y,
            compensation or self.compensation,
        )


def split_compensation(
    values: Mapping[str, Any], where: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """A design's values split into the controller's and the compensations' (these in
    the spelling ``DriveCompensation`` knows: ``backlash_mm`` read as ``backlash_m``)."""
    keys = contracts.keys(DriveCompensation)
    given = units.accept_spellings(values, keys, where, tables=False)
    controller = {k: v for k, v in given.items() if k not in keys}
    return controller, {k: v for k, v in given.items() if k in keys}


def drive_design(machine, values: Mapping[str, Any] | None = None, where: str = "design"):
    """The design of an SI drive machine: each axis's controller from the machine's start
    values with ``values`` (a design file's, ``--set``'s) over them.

    Parameters
    ----------
    machine : Machine
        Its axes are :class:`DriveAxis`.
    values : mapping or DriveDesign, optional
        Controller values for both axes (``name``/``description`` ignored); a
        DriveDesign is returned as it is.
    where : str
        Named in messages.

    Raises
    ------
    InputError
        A controller value missing (from the machine and the design), unknown or out of
        its range, or axes under different controllers.
    """
    if isinstance(values, DriveDesign):
        return values
    names = {axis.controller_name for axis in machine.axes}
    if len(names) != 1:
        raise InputError(f"machine {machine.name}: both axes must run under one controller")
    given = {k: v for k, v in dict(values or {}).items() if k not in ("name", "description")}
    given, compensation = split_compensation(given, where)
    x, y = (
        axis.controller(given, f"{where} ({name} axis)") for name, axis in zip("xy", machine.axes)
    )
    checked = contracts.from_table(DriveCompensation, compensation, where, "compensations")
    return DriveDesign(names.pop(), x, y, checked)


def as_drive_design(machine, design=None) -> DriveDesign:
    """The controllers' design of an SI drive machine (:func:`drive_design`) from what a
    caller gives: a DriveDesign, a mapping of controller values, a design file (name or
    path: its values) or None (the machine's start values alone).

    Raises
    ------
    InputError
        As :func:`drive_design`; or a design of another kind (the paper's Design).
    """
    if isinstance(design, (str, Path)):
        path = files.resolve(design, "designs")
        return drive_design(machine, files.read_toml(path), str(path))
    if design is None or isinstance(design, (Mapping, DriveDesign)):
        return drive_design(machine, design)
    raise InputError(
        f"machine {machine.name} runs under its {machine.x.controller_name} controller: "
        f"give its values (a mapping or a design file), not a {type(design).__name__}"
    )


def parameter_rows(machine, design: DriveDesign) -> np.ndarray:
    """The drive kernel's parameter rows (2, ``layout.NPAR``) of a machine and design."""
    rows = np.zeros((2, layout.NPAR))
    n_plant = layout.NPLANT
    for a, (axis, controller) in enumerate(zip(machine.axes, design.axes)):
        rows[a, :n_plant] = axis.plant.pack()
        rows[a, n_plant : n_plant + layout.NCONTROLLER] = controller.pack(axis.plant)
        rows[a, layout.K_UNIT] = LENGTH_UNIT_M
        rows[a, layout.K_CYCLE] = controller.cycle_velocity
        rows[a, layout.K_RATIO] = controller.ratio
        rows[a, layout.K_PLANT] = PLANTS[axis.plant_name][1]
        rows[a, layout.K_CONTROLLER] = CONTROLLERS[axis.controller_name][1]
        start = layout.K_COMPENSATION
        rows[a, start : start + layout.NCOMPENSATION] = design.compensation.pack()
        at_motor = getattr(controller, "position_feedback", "table") == "motor"
        rows[a, layout.K_AT_MOTOR] = 1.0 if at_motor else 0.0
    return rows


def initial_state(machine, design: DriveDesign, velocity, start) -> tuple[np.ndarray, np.ndarray]:
    """Both axes following the command's first move since long (``velocity`` in/s per
    axis) with the command at ``start`` (in): states (2, ``layout.NSTATE``) and modes."""
    y0 = np.zeros((2, layout.NSTATE))
    modes = np.zeros(2, dtype=np.int64)
    for a, (axis, controller) in enumerate(zip(machine.axes, design.axes)):
        memory, state, mode = controller.steady_memory(
            axis.plant, float(velocity[a]) * LENGTH_UNIT_M, float(start[a]) * LENGTH_UNIT_M
        )
        y0[a, : layout.NPS], y0[a, layout.NPS :] = state, memory
        modes[a] = mode
    return y0, modes
