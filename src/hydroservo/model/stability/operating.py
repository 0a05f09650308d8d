"""Where a cylinder axis is linearised: the piston's position along its stroke and the
direction of a slow move through it (:class:`OperatingPoint`).

A valve-controlled cylinder is not one linear system: its chamber volumes follow the
piston, so its hydraulic stiffness and natural frequency change along the stroke, and a
single-rod cylinder's flow gains differ extending and retracting
(:meth:`hydroservo.model.plants.cylinder.Cylinder.state_space`). Its margins, Bode curves
and closed-loop figures are those of one operating point, stated with them. The position
is given as a fraction of the stroke (0 fully retracted, 1 fully extended, 0.5 mid-stroke:
the default) or as a length from the retracted end (m), and is checked against the
stroke: inside it, ends included (a chamber's dead volume, positive, keeps its stiffness
finite there).
The other plants have one linearisation: an operating point does not apply to them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from hydroservo.errors import InputError
from hydroservo.io.units import LENGTHS

__all__ = [
    "CONSTRAINT_FRACTIONS",
    "OperatingPoint",
    "constraint_points",
    "DIRECTIONS",
    "parse_operating_point",
    "is_cylinder",
    "operating_arguments",
]

# The direction of the slow move the cylinder is linearised in, and its sign.
DIRECTIONS = {"extend": 1, "retract": -1}
_LENGTH = re.compile(r"^\s*(?P<number>[-+0-9.eE]+)\s*(?P<unit>[a-z]+)\s*$")


# The piston positions (fractions of the stroke) the optimizers' constraint is held at.
CONSTRAINT_FRACTIONS = (0.1, 0.5, 0.9)  # and the softest position (constraint_points)


def is_cylinder(plant) -> bool:
    """Whether a drive axis's plant is linearised about an operating point (a cylinder)."""
    return hasattr(plant, "volumes") and hasattr(plant, "stroke")


def constraint_points(machine) -> tuple[OperatingPoint | None, ...]:
    """Where a design's margins must hold for the optimizers' stability constraint: on a
    machine with a cylinder axis, in each direction, near both ends of the stroke
    (:data:`CONSTRAINT_FRACTIONS`), at mid-stroke and where its oil columns are softest
    (:meth:`~hydroservo.model.plants.cylinder.Cylinder.softest_position`, the lowest
    natural frequency): the loop's gain and resonance change along the stroke and a
    single-rod cylinder's flow gains differ by direction. Elsewhere the one
    linearisation (``(None,)``)."""
    plants = [axis.plant for axis in machine.axes if is_cylinder(getattr(axis, "plant", None))]
    if not plants:
        return (None,)
    softest = [(p.softest_position() + 0.5 * p.stroke) / p.stroke for p in plants]
    fractions = sorted({*CONSTRAINT_FRACTIONS, *(round(f, 6) for f in softest)})
    return tuple(
        OperatingPoint(fraction, None, direction)
        for fraction in fractions
        for direction in DIRECTIONS
    )


def operating_arguments(plant, operating: OperatingPoint | None) -> dict[str, Any] | None:
    """A drive plant's ``state_space`` arguments: a cylinder's at ``operating`` (default
    mid-stroke, extending; checked against its stroke), None for the plants that have one
    linearisation."""
    if not is_cylinder(plant):
        return None
    return (operating or OperatingPoint()).arguments(plant)


@dataclass(frozen=True)
class OperatingPoint:
    """The piston's position and the direction of a cylinder's linearisation.

    Attributes
    ----------
    fraction : float or None
        The position as a fraction of the stroke from the retracted end (0 .. 1).
    length_m : float or None
        Or as a length from the retracted end, m (one of the two is given).
    direction : {"extend", "retract"}
        The direction of the slow move the valve's flow gains are taken in.
    """

    fraction: float | None = 0.5
    length_m: float | None = None
    direction: str = "extend"

    def __post_init__(self):
        if (self.fraction is None) == (self.length_m is None):
            raise InputError("piston position: give a fraction of the stroke or a length")
        if self.direction not in DIRECTIONS:
            raise InputError(
                f"direction: must be one of {', '.join(DIRECTIONS)}, got {self.direction!r}"
            )
        value = self.fraction if self.fraction is not None else self.length_m
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise InputError(f"piston position: must be a finite number, got {value!r}")
        if self.fraction is not None and not 0.0 <= self.fraction <= 1.0:
            raise InputError(
                f"piston position: a fraction of the stroke is 0 (retracted) to 1 (extended), "
                f"got {self.fraction:g}"
            )

    @property
    def sign(self) -> int:
        """+1 extending, -1 retracting."""
        return DIRECTIONS[self.direction]

    def from_retracted_m(self, plant) -> float:
        """The piston's distance from the retracted end on a cylinder.

        Parameters
        ----------
        plant : Cylinder
            Whose stroke the position is of.

        Returns
        -------
        float
            The distance, m (0 to the stroke).

        Raises
        ------
        InputError
            A length outside the stroke.
        """
        distance = self.fraction * plant.stroke if self.length_m is None else self.length_m
        if not 0.0 <= distance <= plant.stroke:
            raise InputError(
                f"piston position: {1e3 * distance:.6g} mm is outside the stroke "
                f"(0 to {1e3 * plant.stroke:.6g} mm from the retracted end)"
            )
        return distance

    def arguments(self, plant) -> dict[str, Any]:
        """The cylinder's ``state_space`` arguments at this operating point.

        Parameters
        ----------
        plant : Cylinder
            Whose stroke the position is of.

        Returns
        -------
        dict
            ``position`` from mid-stroke (m) and ``direction`` (+1 or -1), checked
            against the plant's stroke (:meth:`from_retracted_m`).
        """
        position = self.from_retracted_m(plant) - 0.5 * plant.stroke
        return {"position": position, "direction": self.sign}

    def describe(self, plant) -> dict[str, Any]:
        """What a report states of this operating point on a cylinder.

        Parameters
        ----------
        plant : Cylinder
            Whose stroke, chambers and oil the operating point is on.

        Returns
        -------
        dict
            JSON-ready: ``piston_position_in`` from the retracted end (in, as every
            length of the margins' JSON: ``_mm`` in a mm report), its
            ``piston_position_fraction`` of the stroke, ``stroke_in``, ``direction``,
            and the hydraulic natural frequency there, the valve closed
            (``natural_frequency_rad_s``, ``natural_frequency_hz``).
        """
        distance = self.from_retracted_m(plant)
        omega = plant.natural_frequency(distance - 0.5 * plant.stroke)
        return {
            "piston_position_in": distance / LENGTHS["in"],
            "piston_position_fraction": distance / plant.stroke,
            "stroke_in": plant.stroke / LENGTHS["in"],
            "direction": self.direction,
            "natural_frequency_rad_s": omega,
            "natural_frequency_hz": omega / (2.0 * math.pi),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OperatingPoint:
        """The operating point :meth:`describe` wrote.

        Parameters
        ----------
        data : dict
            What :meth:`describe` returned (in a report in inches or in mm: it is read
            by its fraction of the stroke).

        Returns
        -------
        OperatingPoint
        """
        return cls(float(data["piston_position_fraction"]), None, data["direction"])


def parse_operating_point(position: str | float | None, direction: str | None) -> OperatingPoint:
    """An operating point from what a user typed: ``position`` a fraction of the stroke
    (``0.25``) or a length from the retracted end with its unit (``100mm``, ``4in``,
    ``0.1m``), default mid-stroke; ``direction`` ``extend`` (default) or ``retract``.

    Raises
    ------
    InputError
        One line naming the option (``--piston-position``, ``--direction``).
    """
    chosen = "extend" if direction is None else str(direction).strip().lower()
    if chosen not in DIRECTIONS:
        raise InputError(f"--direction: must be extend or retract, got {direction!r}")
    if position is None:
        return OperatingPoint(0.5, None, chosen)
    text = str(position).strip()
    found = _LENGTH.match(text)
    try:
        if found is None:
            return OperatingPoint(_number(text), None, chosen)
        unit = found["unit"]
        if unit not in LENGTHS:
            raise InputError(f"unknown unit {unit!r} (give mm, in or m, or a fraction)")
        return OperatingPoint(None, _number(found["number"]) * LENGTHS[unit], chosen)
    except InputError as exc:
        raise InputError(f"--piston-position: {exc}".replace("piston position: ", "")) from None


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(
            f"{text!r} is not a fraction of the stroke (0 to 1) or a length (100mm, 4in)"
        ) from None
    if not math.isfinite(value):
        raise InputError(f"must be a finite number, got {text!r}")
    return value
