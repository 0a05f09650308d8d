"""Loading a contour from a shipped name or a file: the reader is chosen by the suffix.

One table maps a file's suffix to the function that reads it into a :class:`Contour`:
the contour's own TOML layout (:func:`hydroservo.motion.contour.read_contour_toml`) and G-code
programs (:func:`hydroservo.motion.gcode.interpreter.read_gcode`). Readers never import each other;
each only builds the contour model (:mod:`hydroservo.motion.contour`). A new file format (a
measured path as CSV, say) is one reader function and one :func:`register_contour_reader` call.

A name without a suffix, or with one no reader claims, is a contour TOML file or a
shipped contour name (``"paper"``), as before suffixes had readers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.motion.contour import Contour, read_contour_toml
from hydroservo.motion.gcode.interpreter import GCODE_SUFFIXES, read_gcode

__all__ = [
    "CONTOUR_READERS",
    "ContourReader",
    "contour_reader",
    "load_contour",
    "register_contour_reader",
]

ContourReader = Callable[[Path], Contour]
"""A reader: takes the file's path, returns the contour, raises ``InputError`` naming the
file (and line, key or word) for anything it cannot read."""

# Lower-case suffix (with its dot) -> reader.
CONTOUR_READERS: dict[str, ContourReader] = {}


def register_contour_reader(suffixes: Iterable[str], reader: ContourReader) -> None:
    """Make ``load_contour`` read files with these suffixes through ``reader``.

    Parameters
    ----------
    suffixes : iterable of str
        File suffixes with their dot (``".nc"``); matched without regard to case.
    reader : callable
        ``reader(path) -> Contour``.

    Raises
    ------
    ValueError
        If a suffix has no leading dot or already has another reader.
    """
    for suffix in suffixes:
        key = suffix.lower()
        if not key.startswith(".") or len(key) < 2:
            raise ValueError(f"a suffix starts with a dot, like '.nc': got {suffix!r}")
        if CONTOUR_READERS.get(key, reader) is not reader:
            raise ValueError(
                f"suffix {key!r} already has a reader "
                f"({CONTOUR_READERS[key].__module__}.{CONTOUR_READERS[key].__name__})"
            )
        CONTOUR_READERS[key] = reader


def _read_toml_or_shipped(name_or_path: str | Path, **reader_options) -> Contour:
    if reader_options:
        names = ", ".join("--" + k.replace("_", "-") for k in reader_options)
        raise InputError(f"{names}: applies to G-code programs only, not to {name_or_path}")
    return read_contour_toml(files.resolve(name_or_path, "contours"))


register_contour_reader([".toml"], _read_toml_or_shipped)
register_contour_reader(GCODE_SUFFIXES, read_gcode)


def contour_reader(name_or_path: str | Path) -> ContourReader:
    """The reader ``load_contour`` uses for this name or path (by its suffix).

    Parameters
    ----------
    name_or_path : str or Path

    Returns
    -------
    callable
        A registered reader, or the TOML reader (which also resolves shipped names) when
        no reader claims the suffix.
    """
    return CONTOUR_READERS.get(Path(name_or_path).suffix.lower(), _read_toml_or_shipped)


def load_contour(name_or_path: str | Path = "paper", **reader_options) -> Contour:
    """Load a contour by shipped name (``"paper"``) or path.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped contour name, a TOML contour file, or a G-code program (``.nc``,
        ``.ngc``, ``.gcode``, ``.tap``, ``.cnc``, ``.g``; see
        :mod:`hydroservo.motion.gcode.interpreter`). The suffix picks the reader
        (``CONTOUR_READERS``). ``circle:R=1,F=40`` (R in, F in/min; ``dir=ccw|cw|both``,
        ``units=mm``) is the circular test's contour
        (:func:`hydroservo.motion.circle_command.circle_spec_contour`).
    **reader_options
        Passed to the reader; those that are None are left out. The G-code reader takes
        ``tool_radius`` (in) and ``tool_table`` (a file or tool -> diameter) for cutter
        compensation; the TOML reader takes none.

    Returns
    -------
    Contour

    Raises
    ------
    InputError
        One line naming the file and what is wrong (line and word in a program).
    """
    options = {k: v for k, v in reader_options.items() if v is not None}
    from hydroservo.motion.circle_command import (
        circle_spec_contour,  # "circle:R=1,F=40": the circular test
    )

    circle = None if options else circle_spec_contour(name_or_path)
    if circle is not None:
        return circle
    return contour_reader(name_or_path)(name_or_path, **options)
