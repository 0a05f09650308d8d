"""The five adjustable servo parameters (K1, T1, T2, K3, Lm), the controller's optional
compensations (docs/model.md section 12, all off by default) and their validation."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from hydroservo.errors import InputError
from hydroservo.io import files, units
from hydroservo.model import physical
from hydroservo.model.axes import DriveDesign

__all__ = [
    "Design",
    "load_design",
    "write_design",
    "DESIGN_KEYS",
    "COMPENSATION_KEYS",
    "COMPENSATION_OPTIONS",
    "as_design",
]

# Strict: a number, never a boolean or a string (see ``files.Positive``).
Positive = files.Positive

#: The five design parameters the optimizers adjust, in their order: ``K1`` (ma/in),
#: ``T1``, ``T2`` (s), ``K3`` (ma/V), ``Lm`` ((in³/s)/psi).
DESIGN_KEYS = ("K1", "T1", "T2", "K3", "Lm")

# The compensations' keys (docs/model.md section 12), 0 = off; and the keys each option of
# ``optimize --options`` adds to the searched space.
COMPENSATION_KEYS = (
    "FF1",
    "FF2",
    "backlash_in",
    "backlash_ramp_s",
    "quadrant_gain_s",
    "quadrant_tau_s",
    "quadrant_hold_s",
    "quadrant_max_in_per_s",
    "ccc_gain",
    "ccc_integral_per_s",
)
COMPENSATION_OPTIONS = {
    "ff": ("FF1", "FF2"),
    "backlash": ("backlash_in",),
    "quadrant": ("quadrant_gain_s", "quadrant_tau_s", "quadrant_hold_s", "quadrant_max_in_per_s"),
    "ccc": ("ccc_gain", "ccc_integral_per_s"),
}


class Design(BaseModel):
    """One servo design: the five parameters the optimizer adjusts, and the controller's
    compensations (all off by default). Load one with :func:`load_design`; frozen.

    Attributes
    ----------
    K1 : float
        Position-error amplifier gain, ma/in.
    T1, T2 : float
        Lag and lead break time constants of the lag-lead network, s.
    K3 : float
        Valve amplifier gain, ma/V.
    Lm : float
        Motor leakage coefficient, (in^3/s)/psi.
    FF1, FF2 : float
        Velocity and acceleration feedforward, added to the velocity command ve (where
        the tachometer signal enters), as fractions of each axis's ideal values Kv, Ka
        (docs/model.md section 12); 0 = off.
    backlash_in, backlash_ramp_s : float
        Backlash compensation: the offset (in, at the slide) the motor is moved by on each
        reversal of the command, spread over ``backlash_ramp_s`` (s; 0: within one time
        step); ``backlash_in`` 0 = off.
    quadrant_gain_s, quadrant_tau_s, quadrant_hold_s, quadrant_max_in_per_s : float
        Quadrant (friction) compensation: a velocity pulse at each reversal of an axis's
        command, of height ``quadrant_gain_s`` times the command's acceleration (in/s per
        in/s^2 = s), at most ``quadrant_max_in_per_s`` (in/s; 0 = no limit), held for
        ``quadrant_hold_s`` (s; 0 = Siemens' pulse, decaying at once) and then decaying
        with the time constant ``quadrant_tau_s`` (s); gain 0 = off.
    ccc_gain, ccc_integral_per_s : float
        Cross-coupled contour control: the contour error, fed back to both axes along the
        path's normal through a PI controller with these proportional (dimensionless)
        and integral (1/s) gains; both 0 = independent axes.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    K1: Positive
    T1: Positive
    T2: Positive
    K3: Positive
    Lm: Positive
    FF1: physical.FeedforwardFraction = 0.0  # within their physical ranges
    FF2: physical.FeedforwardFraction = 0.0
    backlash_in: physical.BacklashCompensationIn = 0.0
    backlash_ramp_s: files.NonNegative = 0.0
    quadrant_gain_s: files.NonNegative = 0.0
    quadrant_tau_s: files.NonNegative = 0.0
    quadrant_hold_s: files.NonNegative = 0.0
    quadrant_max_in_per_s: files.NonNegative = 0.0
    ccc_gain: files.NonNegative = 0.0
    ccc_integral_per_s: files.NonNegative = 0.0

    @model_validator(mode="after")
    def _pulse_has_a_width(self):
        if self.quadrant_gain_s > 0.0 and self.quadrant_tau_s <= 0.0:
            raise ValueError("quadrant_gain_s > 0 needs a quadrant_tau_s > 0 (the pulse's width)")
        return self

    @property
    def compensations(self) -> dict[str, float]:
        """The compensation keys that are on (non-zero), with their values."""
        return {k: float(getattr(self, k)) for k in COMPENSATION_KEYS if getattr(self, k) != 0.0}

    def as_dict(self) -> dict[str, float]:
        """The design as a plain dict.

        Returns
        -------
        dict
            The five values, and any compensation that is on, by key.
        """
        return {
            **{key: float(getattr(self, key)) for key in DESIGN_KEYS},
            **self.compensations,
        }

    def as_array(self) -> np.ndarray:
        """The design as an array.

        Returns
        -------
        ndarray, shape (5,)
            The five values in the order of ``DESIGN_KEYS``.
        """
        return np.array([getattr(self, key) for key in DESIGN_KEYS], dtype=np.float64)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "design") -> Design:
        """Build a design from a mapping (a design file's TOML).

        Parameters
        ----------
        data : mapping
            Exactly the five keys (``name`` and ``description`` allowed), and optionally
            compensation keys (``COMPENSATION_KEYS``).
        source : str
            Where it came from, for messages.

        Returns
        -------
        Design
            The design, validated.

        Raises
        ------
        InputError
            For a missing or unknown key, or a value out of its range.
        """
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise InputError(f"{source}: key '{key}': must be a string, got {data[key]!r}")
        values = {k: v for k, v in data.items() if k not in ("name", "description")}
        # backlash_mm, quadrant_max_mm_per_s...: in the model's inches (hydroservo.io.units)
        values = units.accept_spellings(values, cls.model_fields, source, tables=False)
        return files.validate(cls, values, source)


def load_design(name_or_path: str | Path) -> Design:
    """Load a design file by shipped name or path.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped design (``"A"``: the paper-like classical start, ``"B"``: the
        margin-constrained optimum) or a TOML file with the five keys.

    Returns
    -------
    Design
        The design, validated.

    Raises
    ------
    InputError
        If the file is missing or malformed, or a key is missing, unknown or invalid.
    """
    path = files.resolve(name_or_path, "designs")
    return Design.from_mapping(files.read_toml(path), source=str(path))


def as_design(design: Design | Mapping[str, Any] | str | Path) -> Design:
    """Accept a Design, a mapping of the five values, or a design name/path (a design of
    SI drive axes' controllers, ``model.axes.DriveDesign``, passes as it is)."""
    if isinstance(design, (Design, DriveDesign)):
        return design
    if isinstance(design, Mapping):
        return Design.from_mapping(design)
    return load_design(design)


def write_design(
    design: Design | DriveDesign | Mapping[str, Any],
    path: str | Path,
    name: str = "design",
    description: str = "",
) -> None:
    """Write a design file that every command can load (``--design PATH``): a Design, an
    SI drive design (its values, ``DriveDesign.as_table``) or a mapping of values."""
    import tomli_w

    from hydroservo.io.files import write_text

    values = design if isinstance(design, Mapping) else None
    if values is None:
        values = design.as_table() if isinstance(design, DriveDesign) else design.as_dict()
    data = {"name": name, "description": description, **values}
    write_text(path, tomli_w.dumps(data))
