"""The fixed servo parameters (the paper's Sec. V), one set per axis, loaded from TOML."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_serializer, model_validator

from hydroservo.errors import InputError
from hydroservo.io import files, units
from hydroservo.model import physical
from hydroservo.model.axes import (
    LENGTH_UNIT_M,
    PAPER,
    DriveAxis,
    drive_axis,
    without_controller,
)

__all__ = [
    "AxisMachine",
    "GeometricErrors",
    "Machine",
    "load_machine",
    "write_machine",
    "MACHINE_KEYS",
    "MOTION_KEYS",
    "valid_range",
    "lost_motion_in",
]

# Strict numbers (a boolean or a string is refused, see ``files.Positive``).
Positive = files.Positive
NonNegative = files.NonNegative
# A limit may be switched off with inf (TOML: inf), never NaN.
Limit = Annotated[float, AfterValidator(files.finite), Field(strict=True, gt=0)]


class AxisMachine(BaseModel):
    """Fixed values of one hydraulic servo axis (units: in, s, psi, in-lb, rad, ma).

    The meaning of each value is in docs/model.md section 1; the shipped
    ``data/machines/paper.toml`` holds the paper's values (Sec. V). Frozen: change values
    with :meth:`replace`.

    Parameters
    ----------
    SQ : float
        Flow limit, in³/s (``inf``: none).
    SH : float
        Supply pressure, the pressure bound, psi (``inf``: none).
    K4 : float
        Valve flow gain, (in³/s)/ma.
    K5 : float
        Tachometer gain, ma/(rad/s).
    KG : float
        Gears and lead screw, in/rad.
    KH : float
        Multiplier coefficient of the pressure-dependent valve (``multiplier = "pressure"``).
    KQ : float
        Multiplier coefficient of the fixed valve (``multiplier = "fixed"``).
    KS : float
        Shaft spring, in-lb/rad.
    B : float
        Bulk modulus of the oil, psi.
    V : float
        Compressed oil volume, in³.
    JM : float
        Motor inertia, in-lb-s².
    JL : float
        Load inertia, in-lb-s².
    dm : float
        Motor displacement, in³/rad.
    alpha : float
        Motor viscous friction, in-lb/(rad/s).
    alphaB : float
        Gearbox viscous friction, in-lb/(rad/s).
    thetaD : float
        One half of the total backlash, rad.
    TF : float
        Coulomb friction of the load, in-lb.
    Trf : float
        Ripple filter time constant, s.
    TV : float
        Valve time constant, s.
    multiplier : {"fixed", "pressure"}
        The valve's flow multiplier: fixed (the paper's choice) or pressure-dependent.
    max_velocity_in_per_s, max_acceleration_in_per_s2, max_jerk_in_per_s3 : float, optional
        Motion limits of the trajectory planner (in/s, in/s², in/s³); a machine without
        them (the paper's) is commanded exactly as programmed.
    max_feed_in_per_s : float, optional
        The axis's largest velocity on a feed move (a CNC's cutting-feed limit), in/s;
        rapids move at ``max_velocity_in_per_s`` (the rapid traverse rate).
    blend_tolerance_in : float, optional
        The planner's path blending tolerance (G64 P), in.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    SQ: Limit
    SH: Limit
    K4: Positive
    K5: NonNegative
    KG: Positive
    KH: Positive
    KQ: Positive
    KS: Positive
    B: Positive
    V: Positive
    JM: Positive
    JL: Positive
    dm: Positive
    alpha: NonNegative
    alphaB: NonNegative
    thetaD: physical.HalfBacklashRad
    TF: NonNegative
    Trf: Positive
    TV: Positive
    multiplier: Literal["fixed", "pressure"] = "fixed"
    # Motion limits of the trajectory planner (hydroservo.motion.planner), optional: a machine
    # without them (the paper's) is commanded exactly as programmed.
    max_velocity_in_per_s: Positive | None = None
    max_feed_in_per_s: Positive | None = None  # the cutting-feed limit (rapids: velocity)
    max_acceleration_in_per_s2: Positive | None = None
    max_jerk_in_per_s3: Positive | None = None
    blend_tolerance_in: Positive | None = None  # the path blending tolerance (G64 P)

    @model_serializer(mode="wrap")
    def _leave_out_unset_limits(self, handler: Any) -> dict[str, Any]:
        """Dumps leave out the motion limits that are not set (so a machine without them
        dumps, and is fingerprinted, exactly as before they existed)."""
        data = handler(self)
        for key in MOTION_KEYS:
            if key in data and data[key] is None:
                del data[key]
        return data

    def replace(self, **changes: Any) -> AxisMachine:
        """Change some values.

        Parameters
        ----------
        **changes
            New values by key (``TF=30.0``), in the units of the fields.

        Returns
        -------
        AxisMachine
            A copy with the values changed, validated.
        """
        return files.validate(AxisMachine, {**self.model_dump(), **changes}, "machine")


# The planner's motion limits: optional, not servo values (no sensitivity, no uncertainty).
MOTION_KEYS = (
    "max_velocity_in_per_s",
    "max_feed_in_per_s",
    "max_acceleration_in_per_s2",
    "max_jerk_in_per_s3",
    "blend_tolerance_in",
)
MACHINE_KEYS = tuple(
    k for k in AxisMachine.model_fields if k != "multiplier" and k not in MOTION_KEYS
)


def valid_range(key: str) -> tuple[float, bool]:
    """The lower limit of a machine value and whether it is allowed itself.

    Parameters
    ----------
    key : str
        One of ``MACHINE_KEYS``.

    Returns
    -------
    (low, inclusive) : (float, bool)
        ``(0.0, False)`` for a value that must be > 0, ``(0.0, True)`` for >= 0.
    """
    for item in AxisMachine.model_fields[key].metadata:
        if getattr(item, "gt", None) is not None:
            return float(item.gt), False
        if getattr(item, "ge", None) is not None:
            return float(item.ge), True
    return -math.inf, True


class GeometricErrors(BaseModel):
    """The machine's geometric errors between the slide positions and the tool position
    (docs/model.md section 9), all zero (off) by default; the ``[geometric_errors]`` table
    of a machine file.

    With slide positions ``(xs, ys)`` (the servos' ``x = KG*thL``) the tool is at::

        x = xs*(1 + scale_x_ppm*1e-6) + cyclic_x_amplitude_in*sin(2 pi xs/cyclic_x_pitch_in)
            + squareness_urad*1e-6 * ys
        y = ys*(1 + scale_y_ppm*1e-6) + cyclic_y_amplitude_in*sin(2 pi ys/cyclic_y_pitch_in)

    A positive squareness error leans the y axis toward +x: the axes' directions of
    motion are 90 deg minus that angle apart.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    # within their physical ranges (hydroservo.model.physical)
    scale_x_ppm: physical.ScalePpm = 0.0
    scale_y_ppm: physical.ScalePpm = 0.0
    squareness_urad: physical.SquarenessUrad = 0.0
    cyclic_x_amplitude_in: physical.CyclicAmplitudeIn = 0.0
    cyclic_x_pitch_in: Positive | None = None
    cyclic_y_amplitude_in: physical.CyclicAmplitudeIn = 0.0
    cyclic_y_pitch_in: Positive | None = None

    @model_validator(mode="after")
    def _pitch_with_amplitude(self) -> GeometricErrors:
        for axis in ("x", "y"):
            amplitude = getattr(self, f"cyclic_{axis}_amplitude_in")
            pitch = getattr(self, f"cyclic_{axis}_pitch_in")
            if amplitude > 0 and pitch is None:
                raise ValueError(f"cyclic_{axis}_amplitude_in needs cyclic_{axis}_pitch_in")
            if amplitude > 0 and 2 * math.pi * amplitude >= 0.1 * pitch:
                raise ValueError(
                    f"cyclic_{axis}_amplitude_in {amplitude:g} in is not small against its "
                    f"pitch {pitch:g} in (2 pi amplitude must be < pitch/10)"
                )
        return self

    @property
    def active(self) -> bool:
        """Whether any error is set (else the tool is at the slide positions)."""
        return self != GeometricErrors()

    def slide_finish(self, finish: np.ndarray) -> np.ndarray:
        """The tool's finish check ``[px, py, ux, uy, t_check]`` as a line the slides
        cross (the kernel moves the slides): through the slide position that puts the
        tool on the end point, across the direction in which the tool's progress grows.
        Exact for scale and squareness errors, a hair (1e-9 in) late so that the tool
        has crossed when the slides have; cyclic errors bend the map, and the line is
        moved on by three times their amplitudes. ``finish`` itself without errors.

        Before, the kernel stopped the run when the slides passed the end point: a tool
        that lags them there (a scale error on a contour that ends at x < 0) never passed
        the end, and the run was reported not completed."""
        if not self.active:
            return finish
        px, py, ux, uy, t_check = (float(v) for v in finish)
        gain_x, gain_y = 1.0 + 1e-6 * self.scale_x_ppm, 1.0 + 1e-6 * self.scale_y_ppm
        lean = 1e-6 * self.squareness_urad
        ax, ay = self.cyclic_x_amplitude_in, self.cyclic_y_amplitude_in
        kx = 2 * math.pi / self.cyclic_x_pitch_in if ax > 0 else 0.0
        ky = 2 * math.pi / self.cyclic_y_pitch_in if ay > 0 else 0.0
        xs, ys = px, py
        for _ in range(60):  # a contraction: the cyclic slopes are below 0.1
            ys = (py - ay * math.sin(ky * ys)) / gain_y
            xs = (px - ax * math.sin(kx * xs) - lean * ys) / gain_x
        # the tool's progress (tool - p).u grows along J^T u (J: d tool / d slides)
        nx = (gain_x + ax * kx * math.cos(kx * xs)) * ux
        ny = lean * ux + (gain_y + ay * ky * math.cos(ky * ys)) * uy
        norm = math.hypot(nx, ny)
        nx, ny = nx / norm, ny / norm
        margin = 1e-9 + 3.0 * (ax + ay)
        return np.array([xs + margin * nx, ys + margin * ny, nx, ny, t_check])

    def apply(self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray):
        """Tool positions and velocities (in, in/s) from slide positions and velocities.

        Returns new arrays ``(x, y, vx, vy)``; the inputs themselves when no error is set.
        """
        if not self.active:
            return x, y, vx, vy
        gain_x = np.full_like(x, 1.0 + 1e-6 * self.scale_x_ppm)
        gain_y = np.full_like(y, 1.0 + 1e-6 * self.scale_y_ppm)
        tool_x, tool_y = x * gain_x, y * gain_y
        for slide, tool, gain, axis in ((x, tool_x, gain_x, "x"), (y, tool_y, gain_y, "y")):
            amplitude = getattr(self, f"cyclic_{axis}_amplitude_in")
            if amplitude > 0:
                k = 2 * math.pi / getattr(self, f"cyclic_{axis}_pitch_in")
                tool += amplitude * np.sin(k * slide)
                gain += amplitude * k * np.cos(k * slide)
        lean = 1e-6 * self.squareness_urad
        return tool_x + lean * y, tool_y, vx * gain_x + lean * vy, vy * gain_y


class Machine(BaseModel):
    """A two-axis machine: an :class:`AxisMachine` for x and one for y (the paper's
    hydraulic servo, the default), or a :class:`~hydroservo.model.axes.DriveAxis` each (an
    SI plant under its controller, ``plant = "ballscrew"``...), and the
    :class:`GeometricErrors` between the slides and the tool (none by default).

    Load one with :func:`load_machine`; frozen (change values with :meth:`replace`).

    Parameters
    ----------
    name : str
        A short name (the file's stem, or ``"paper"``).
    description : str
        One line saying what machine it is.
    x, y : AxisMachine or DriveAxis
        The values of each axis.
    geometric_errors : GeometricErrors
        Scale, squareness and cyclic errors between the slides and the tool (docs/model.md
        section 9); all zero by default.
    """

    model_config = ConfigDict(frozen=True)

    name: str = "machine"
    description: str = ""
    x: AxisMachine | DriveAxis
    y: AxisMachine | DriveAxis
    geometric_errors: GeometricErrors = GeometricErrors()

    @model_serializer(mode="wrap")
    def _leave_out_no_errors(self, handler: Any) -> dict[str, Any]:
        """Dumps leave out geometric errors that are not set (a machine without them
        dumps, and is fingerprinted, exactly as before they existed)."""
        data = handler(self)
        if not self.geometric_errors.active:
            data.pop("geometric_errors", None)
        return data

    @property
    def axes(self) -> tuple[AxisMachine, AxisMachine]:
        """The two axes, x first."""
        return (self.x, self.y)

    @property
    def drive(self) -> bool:
        """Whether the axes are SI drives (:class:`~hydroservo.model.axes.DriveAxis`), not
        the paper's servo."""
        return isinstance(self.x, DriveAxis)

    @property
    def units(self) -> str:
        """The units of its values: ``"paper"`` (in, lb, s of the paper's servo) or ``"SI"``."""
        return "SI" if self.drive else "paper"

    def replace(self, **changes: Any) -> Machine:
        """Change some values, the same on both axes.

        Parameters
        ----------
        **changes
            New values by key (``TF=30.0``), as :meth:`AxisMachine.replace` takes them.

        Returns
        -------
        Machine
            A copy with the values changed on x and y.
        """
        return Machine(
            name=self.name,
            description=self.description,
            x=self.x.replace(**changes),
            y=self.y.replace(**changes),
            geometric_errors=self.geometric_errors,
        )

    def linear_limit(self) -> Machine:
        """This machine without its nonlinearities: no backlash (``thetaD = 0``), no Coulomb
        friction (``TF = 0``), unbounded flow and pressure (``SQ = SH = inf``); what stays
        is the linear system of :func:`hydroservo.model.linear.axis_state_space` (the limit the
        linear theory describes, docs/model.md section 1). Motion limits and geometric
        errors are kept.

        Returns
        -------
        Machine
            The linear machine (the shipped machine ``linear`` is the paper's).
        """
        if self.drive:
            linear = self.model_copy(
                update={"x": self.x.linear_limit(), "y": self.y.linear_limit()}
            )
        else:
            linear = self.replace(thetaD=0.0, TF=0.0, SQ=math.inf, SH=math.inf)
        return linear.model_copy(update={"description": f"{self.name} without nonlinearities"})

    def scaled(self, key: str, factor: float) -> Machine:
        """Multiply one value on each axis (each axis its own value).

        Parameters
        ----------
        key : str
            The value's key (one of ``MACHINE_KEYS``).
        factor : float
            What to multiply it by.

        Returns
        -------
        Machine
            A copy with the value scaled on x and y.
        """
        return Machine(
            name=self.name,
            description=self.description,
            x=self.x.replace(**{key: _value(self.x, key) * factor}),
            y=self.y.replace(**{key: _value(self.y, key) * factor}),
            geometric_errors=self.geometric_errors,
        )

    @classmethod
    def from_mapping(
        cls, data: dict[str, Any], source: str = "machine", base: Machine | None = None
    ) -> Machine:
        """Build from a mapping of common keys with optional ``x``/``y`` override tables.

        Parameters
        ----------
        data : dict
            Values for both axes (docs/model.md section 1; units in
            ``data/machines/paper.toml``), ``[x]``/``[y]`` tables of per-axis values, an
            optional ``[geometric_errors]`` table (:class:`GeometricErrors`, over the
            base's) and optional ``name`` and ``description``.
        source : str
            Named in error messages.
        base : Machine, optional
            The machine the mapping starts from: each axis takes the base's values, then
            the common values of ``data``, then its own table. Without a base every value
            must be given.

        Raises
        ------
        InputError
            One line naming ``source`` and the key at fault.
        """
        data = dict(data)
        errors = data.pop("geometric_errors", {})
        if not isinstance(errors, dict):
            raise InputError(f"{source}: key 'geometric_errors' must be a table")
        if base is not None:
            errors = {**base.geometric_errors.model_dump(exclude_unset=True), **errors}
        errors = files.validate(GeometricErrors, errors, f"{source} [geometric_errors]")
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise InputError(f"{source}: key '{key}': must be a string, got {data[key]!r}")
        name = data.pop("name", Path(source).stem)
        description = data.pop("description", "" if base is None else f"based on {base.name}")
        for axis in ("x", "y"):
            override = data.get(axis, {})
            if not isinstance(override, dict):
                raise InputError(f"{source}: key '{axis}' must be a table of per-axis values")
        units = data.pop("units", None)
        common = {k: v for k, v in data.items() if k not in ("x", "y")}
        axes = {}
        for axis in ("x", "y"):
            start = {} if base is None else axis_table(getattr(base, axis))
            own = {**common, **data.get(axis, {})}
            if own.get("plant", start.get("plant", PAPER)) != start.get("plant", PAPER):
                start = {}  # another plant: none of the base's values apply
            elif own.get("controller", start.get("controller")) != start.get("controller"):
                start = without_controller(start)  # another controller: its values go
            values = {**start, **own}
            axes[axis] = _axis(values, units, f"{source} [{axis} axis]")
        if isinstance(axes["x"], DriveAxis) != isinstance(axes["y"], DriveAxis):
            raise InputError(
                f"{source}: key 'plant': both axes must be the paper's servo or both SI drives"
            )
        return cls(name=name, description=description, geometric_errors=errors, **axes)


def _value(axis, key: str) -> float:
    """A machine value of an axis by key (an SI drive's plant values)."""
    return getattr(axis.plant if isinstance(axis, DriveAxis) else axis, key)


def lost_motion_in(axis) -> float:
    """The axis's backlash at the slide, in: the paper's gear gap ``2 thetaD KG``, an SI
    drive's ``backlash`` (0 for a plant without one)."""
    if isinstance(axis, DriveAxis):
        return getattr(axis.plant, "backlash", 0.0) / LENGTH_UNIT_M
    return 2 * axis.thetaD * axis.KG


def axis_table(axis) -> dict[str, Any]:
    """An axis's values as a machine file's table gives them."""
    return axis.as_table() if isinstance(axis, DriveAxis) else axis.model_dump()


UNITS = ("paper", "SI")


def _axis(values: dict[str, Any], units: Any, where: str):
    """One axis of a machine file: the paper's servo (``plant`` left out or ``"paper"``,
    in the paper's units) or an SI drive (:func:`hydroservo.model.axes.drive_axis`)."""
    plant = values.get("plant", PAPER)
    if units is not None and units not in UNITS:
        raise InputError(f'{where}: key \'units\': must be "SI" or "paper", got {units!r}')
    if plant == PAPER:
        controller = values.pop("controller", PAPER)
        values.pop("plant", None)
        if controller != PAPER:
            raise InputError(
                f"{where}: key 'controller': the paper's plant runs under the paper's "
                f"controller, not {controller!r}: the paper's model is its valve, motor and "
                "loops in one (an SI plant takes the others)"
            )
        if units not in (None, "paper"):
            raise InputError(f"{where}: key 'units': the paper's plant takes units = \"paper\"")
        return files.validate(AxisMachine, values, where)
    if units not in (None, "SI"):
        raise InputError(f"{where}: key 'units': plant {plant!r} takes units = \"SI\"")
    return drive_axis(values, where)


def _base_path(base: Any, path: Path) -> Path:
    """The file a ``base = ...`` key names: a path relative to ``path``'s folder, else a
    shipped machine name."""
    if not isinstance(base, str) or not base:
        raise InputError(f"{path}: key 'base': must be a machine name or a path, got {base!r}")
    relative = path.parent / base
    if relative.is_file():
        return relative
    if base in files.shipped_names("machines"):
        return files.resolve(base, "machines")
    names = ", ".join(files.shipped_names("machines"))
    raise InputError(
        f"{path}: key 'base': no machine file {relative} and not a shipped machine name ({names})"
    )


# The keys whose lengths and speeds a file may spell in any unit (hydroservo.io.units).
SPELLED_KEYS = (*AxisMachine.model_fields, *GeometricErrors.model_fields)


def _load(path: Path, chain: tuple[Path, ...]) -> Machine:
    data = units.accept_spellings(files.read_toml(path), SPELLED_KEYS, str(path))
    base = None
    if "base" in data:
        base_path = _base_path(data.pop("base"), path)
        key = base_path.resolve()
        if key in chain or key == path.resolve():
            cycle = " -> ".join(p.name for p in (*chain, path.resolve(), key))
            raise InputError(
                f"{path}: key 'base': machine files start from each other in a circle ({cycle})"
            )
        base = _load(base_path, (*chain, path.resolve()))
    return Machine.from_mapping(data, source=str(path), base=base)


def load_machine(name_or_path: str | Path = "paper") -> Machine:
    """Load a machine file by shipped name (``"paper"``) or path.

    A file may start from another machine with ``base = "paper"`` (a shipped name, or a
    path relative to the file) and give only the values that differ; its ``[x]``/``[y]``
    tables still override per axis. The units of every key are listed in the shipped
    ``data/machines/paper.toml`` (docs/model.md section 1).

    Parameters
    ----------
    name_or_path : str or Path
        A shipped machine's name (``"paper"``, ``"linear"``) or a TOML file.

    Returns
    -------
    Machine
        The machine, validated.

    Raises
    ------
    InputError
        If the file (or its base) is missing, malformed, has an unknown key or an invalid
        value, or if bases form a circle.
    """
    path = files.resolve(name_or_path, "machines")
    return _load(path, ())


def write_machine(machine: Machine, path: str | Path) -> Path:
    """Write a machine as a TOML file that :func:`load_machine` reads back to it.

    The values both axes share are written once; those that differ go into ``[x]`` and
    ``[y]`` tables. Units as in the shipped ``data/machines/paper.toml``.

    Returns
    -------
    Path
    """
    import tomli_w

    x, y = axis_table(machine.x), axis_table(machine.y)
    common = {k: v for k, v in x.items() if k in y and y[k] == v}
    data: dict[str, Any] = {"name": machine.name, "description": machine.description}
    if machine.drive:
        data["units"] = "SI"
    data.update(common)
    for axis, values in (("x", x), ("y", y)):
        own = {k: v for k, v in values.items() if k not in common}
        if own:
            data[axis] = own
    if machine.geometric_errors.active:
        data["geometric_errors"] = machine.geometric_errors.model_dump(exclude_unset=True)
    from hydroservo.io.files import write_text

    return write_text(path, tomli_w.dumps(data))
