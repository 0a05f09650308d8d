"""The signals a measurement holds, their units inside, and the units they are read in."""

from __future__ import annotations

from hydroservo.errors import InputError

__all__ = ["SIGNALS", "SIGNAL_UNITS", "REQUIRED", "KIND", "UNITS", "MM", "DEFAULT_UNIT", "factor"]

# The signals fitted when present, with their unit inside (in, s, psi, ma).
SIGNALS = ("x", "y", "vx", "vy", "px", "py", "ix", "iy")
SIGNAL_UNITS = {
    "x": "in",
    "y": "in",
    "vx": "in/s",
    "vy": "in/s",
    "px": "psi",
    "py": "psi",
    "ix": "ma",
    "iy": "ma",
}
REQUIRED = ("t", "xc", "yc", "x", "y")
# Each column's kind, and the units each kind is accepted in (factor to the unit inside).
KIND = {"t": "time", "xc": "length", "yc": "length", "x": "length", "y": "length"}
KIND.update({"vx": "speed", "vy": "speed", "px": "pressure", "py": "pressure"})
KIND.update({"ix": "current", "iy": "current"})
MM = 1.0 / 25.4
UNITS = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "length": {"in": 1.0, "mm": MM},
    "speed": {"in/s": 1.0, "in_per_s": 1.0, "mm/s": MM, "mm_per_s": MM},
    "pressure": {"psi": 1.0, "bar": 14.503773773},
    "current": {"ma": 1.0, "a": 1e3},  # a drive's motor current in A
}
# the unit of a kind when nothing says (positions and speeds: in, or mm by --units mm)
DEFAULT_UNIT = {"time": "s", "length": "in", "speed": "in/s", "pressure": "psi", "current": "ma"}
_MM_UNIT = {"length": "mm", "speed": "mm/s"}


def factor(base: str, unit: str | None, units: str | None, where: str) -> tuple[float, str]:
    """A signal's factor from the unit it is read in to its unit inside, and that unit.

    Parameters
    ----------
    base : str
        The signal (``t``, ``xc``, ``x``, ``vx``, ...).
    unit : str or None
        The unit the file or the column map gives it (None: nothing says).
    units : {None, "in", "mm"}
        ``--units``: the unit of positions and speeds without one of their own.
    where : str
        The file and line, or the option, for messages.

    Returns
    -------
    (float, str)
        The factor, and the unit's name (``"mm"``, ``"in/s"``, ``"ms"``).

    Raises
    ------
    InputError
        A unit not known for the signal's kind, or one that contradicts ``--units mm``.
    """
    kind = KIND[base]
    accepted = UNITS[kind]
    if unit is not None:
        unit = unit.strip().strip("[]()").strip().lower()
        if unit not in accepted:
            raise InputError(
                f"{where}: unit {unit!r} not known for a {kind} (accepted: {', '.join(accepted)})"
            )
        if units == "mm" and kind in _MM_UNIT and accepted[unit] != MM:
            raise InputError(f"{where} says {unit!r} but --units mm was given")
        return accepted[unit], unit
    if units == "mm" and kind in _MM_UNIT:
        return MM, _MM_UNIT[kind]
    return 1.0, DEFAULT_UNIT[kind]
