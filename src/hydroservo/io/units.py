"""Units at the edges: one unit system inside each model, the user's units outside.

Inside, a model works in one unit system (:data:`SYSTEMS`): the paper's machine in
inch-lb-s (``"paper"``), the SI plants in metre-kg-s (``"SI"``). Outside, the user reads
and writes in the units of the shop: a data file's keys carry their unit in their name,
and a command's ``--units mm|in`` names the units of its inputs and of its reports.
Every conversion between the two happens here:

* **Key spellings** (:func:`accept_spellings`): a length, speed, acceleration or jerk key
  may be spelled in any length unit of :data:`LENGTHS` (``backlash_in``, ``backlash_mm``,
  ``backlash_m``, ``backlash_um``) and, for a speed, per second or per minute
  (``max_velocity_in_per_s``, ``max_velocity_mm_per_min``); accelerations end ``_per_s2``,
  jerks ``_per_s3``. Each is converted to the spelling the model knows, on reading. Two
  spellings of one key, a unit not in the tables (``backlash_cm``) or a spelling of the
  wrong kind (``max_velocity_mm``, a length for a speed) are refused in one line.
* **Reports** (:func:`report_dict`, :class:`ReportUnits`): in mm, the JSON keys that end
  in an inch unit are renamed and their values converted: ``_in`` -> ``_mm``,
  ``_in_per_s`` -> ``_mm_per_s`` (and per minute, per s^2, per s^3), ``_mils``/``_mil``
  -> ``_mm`` too: every length of a mm report is in mm, its number the inch one's times
  25.4. Printed figures and plots' axis labels take their scale and label from
  :func:`report_units`, the units in force (the command line sets them for each command
  from ``--units``): lengths in mm, path errors in um (mils in inches). In inches
  nothing is renamed: the inch keys stay the default.

Plain factors, not ``pint``: the conversions are a handful of exact, fixed factors (a
length unit to the metre, a minute to 60 s), applied where a file is read or a report
is written, never inside the numerical kernels. ``pint`` would add a dependency and a
unit registry for what two small tables do, and it does not rename keys, which is the
larger part of the work here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from hydroservo.errors import InputError

__all__ = [
    "LENGTHS",
    "MM_PER_IN",
    "REPORTS",
    "REPORT_UNITS",
    "SYSTEMS",
    "TIMES",
    "ReportUnits",
    "Spelling",
    "accept_spellings",
    "check_report_units",
    "check_system",
    "one_spelling",
    "coordinate_unit",
    "current_report_units",
    "from_report_units",
    "parse_spelling",
    "report_dict",
    "report_units",
    "system_report_units",
]

MM_PER_IN = 25.4  # exact, by definition of the inch (1959)

# Length units, in metres; time units, in seconds.
LENGTHS = {"in": 0.0254, "mm": 1e-3, "m": 1.0, "um": 1e-6, "mil": 2.54e-5, "mils": 2.54e-5}
SHOWN_LENGTHS = ("in", "mm", "m", "um")  # the spellings a message offers
TIMES = {"s": 1.0, "min": 60.0}

# Each model's unit system and the length unit it works in.
SYSTEMS = {"paper": "in", "SI": "m"}

# The units a user reports in (--units), and the length unit of each.
REPORT_UNITS = ("mm", "in")

# What a key's unit suffix measures: the power of time it is divided by.
KINDS = {0: "length", 1: "speed", 2: "acceleration", 3: "jerk"}

_SUFFIX = re.compile(
    r"^(?P<stem>.+?)_(?P<length>[a-z]+)(?:_per_(?P<time>[a-z]+?)(?P<power>[23])?)?$"
)


@dataclass(frozen=True)
class Spelling:
    """A key parsed into its stem and unit: ``max_velocity_mm_per_min`` is stem
    ``max_velocity``, length ``mm``, time ``min``, power 1.

    Attributes
    ----------
    stem : str
        The key without its unit.
    length : str
        The length unit (a key of :data:`LENGTHS` when the spelling is known).
    time : str or None
        The time unit divided by (None for a length).
    power : int
        0 length, 1 speed, 2 acceleration, 3 jerk.
    """

    stem: str
    length: str
    time: str | None
    power: int

    @property
    def known(self) -> bool:
        """Whether its units are in the tables (an acceleration or jerk per second only)."""
        if self.length not in LENGTHS:
            return False
        if self.power == 0:
            return self.time is None
        return self.time in TIMES and (self.power == 1 or self.time == "s")

    @property
    def kind(self) -> str:
        """``"length"``, ``"speed"``, ``"acceleration"`` or ``"jerk"``."""
        return KINDS.get(self.power, "quantity")

    def key(self, length: str, time: str | None = None) -> str:
        """The same quantity spelled in another length (and time) unit."""
        if self.power == 0:
            return f"{self.stem}_{length}"
        return f"{self.stem}_{length}_per_{time or 's'}{'' if self.power == 1 else self.power}"

    def metres(self) -> float:
        """One of this spelling's units in metres (per second to its power)."""
        return LENGTHS[self.length] / TIMES[self.time or "s"] ** self.power

    def factor_to(self, other: Spelling) -> float:
        """What a value in this spelling is multiplied by to read in ``other``'s."""
        return self.metres() / other.metres()

    def spellings(self) -> str:
        """The accepted spellings, for a message: ``backlash_in, backlash_mm, ...``."""
        names = [self.key(u, "s") for u in SHOWN_LENGTHS]
        if self.power == 1:
            names.append(self.key("mm", "min"))
        return ", ".join(names)


def parse_spelling(key: str) -> Spelling | None:
    """The stem and unit of a key that ends like a unit (``_in``, ``_mm_per_s``), known
    or not; None for a key that does not (``K1``, ``backlash_ramp_s`` is stem
    ``backlash_ramp`` in ``s``, an unknown length: the caller decides what it is)."""
    match = _SUFFIX.match(key)
    if match is None:
        return None
    time, power = match["time"], match["power"]
    return Spelling(match["stem"], match["length"], time, 0 if time is None else int(power or 1))


def _model_spellings(known: Iterable[str]) -> dict[str, Spelling]:
    """stem -> the spelling of each dimensioned key the model knows."""
    stems = {}
    for key in known:
        spelling = parse_spelling(key)
        if spelling is not None and spelling.known:
            stems[spelling.stem] = spelling
    return stems


def accept_spellings(
    data: Mapping[str, Any], known: Iterable[str], source: str, tables: bool = True
) -> dict[str, Any]:
    """The mapping with every length, speed, acceleration and jerk key in the spelling
    the model knows, its value converted.

    Parameters
    ----------
    data : mapping
        Keys and values as read from a file.
    known : iterable of str
        The keys the model knows (``backlash_in``, ``max_velocity_in_per_s``): each
        dimensioned one may be given in any spelling of its kind; the others are left
        as they are (a key the model does not know is the model's to refuse).
    source : str
        Named in the message (the file, and the table).
    tables : bool
        Also convert the keys of the sub-tables (``[x]``, ``[geometric_errors]``), each
        on its own: a table may override a common key in another spelling.

    Returns
    -------
    dict
        A new mapping (``data`` is not changed).

    Raises
    ------
    InputError
        One line naming ``source`` and the key: two spellings of one key in one table, a
        unit not in :data:`LENGTHS` / :data:`TIMES`, or a spelling of the wrong kind
        (``max_velocity_mm``).
    """
    known = tuple(known)
    stems = _model_spellings(known)
    out: dict[str, Any] = {}
    given: dict[str, str] = {}  # the model's key -> the spelling given
    for key, value in data.items():
        if tables and isinstance(value, Mapping):
            out[key] = accept_spellings(value, known, f"{source} [{key}]", tables)
            continue
        target, factor = _target(key, known, stems, source)
        if target in given:
            raise InputError(
                f"{source}: keys '{given[target]}' and '{key}' are one value in two "
                f"spellings; give one"
            )
        given[target] = key
        out[target] = _scaled(value, factor)
    return out


def _target(key: str, known: tuple[str, ...], stems: dict[str, Spelling], source: str):
    """The model's key for ``key`` and the factor its value is multiplied by."""
    if key in known:
        return key, 1.0
    spelling = parse_spelling(key)
    model = None if spelling is None else stems.get(spelling.stem)
    if model is None:
        return key, 1.0  # not a spelling of a dimensioned key: the model judges it
    if spelling.length not in LENGTHS or (spelling.time and spelling.time not in TIMES):
        unit = spelling.length if spelling.length not in LENGTHS else spelling.time
        raise InputError(
            f"{source}: key '{key}': unknown unit '{unit}' (give one of {model.spellings()})"
        )
    if spelling.power != model.power:
        raise InputError(
            f"{source}: key '{key}': {model.stem} is a {model.kind}, not a "
            f"{spelling.kind} (give one of {model.spellings()})"
        )
    if not spelling.known:  # an acceleration or jerk per minute
        raise InputError(
            f"{source}: key '{key}': unknown unit '{spelling.time}{spelling.power}' "
            f"(give one of {model.spellings()})"
        )
    return model.key(model.length, model.time), spelling.factor_to(model)


def one_spelling(
    data: Mapping[str, Any], stem: str, unit: str, source: str
) -> tuple[str | None, float]:
    """Which spelling of one length key a file gives: ``stem`` itself (in ``unit``) or
    ``stem_<length unit>`` (``peaks_um``), and the factor to ``unit``.

    Returns
    -------
    (key, factor) : (str or None, float)
        The key given (None if none is) and what its lengths are multiplied by.

    Raises
    ------
    InputError
        One line naming ``source``: two spellings, or an unknown unit.
    """
    model = Spelling(stem, unit, None, 0)
    given = []
    for key in data:
        spelling = parse_spelling(key) if key != stem else model
        if spelling is None or spelling.stem != stem:
            continue
        if not spelling.known:
            raise InputError(
                f"{source}: key '{key}': unknown unit '{spelling.length}' (give {stem} in "
                f"{unit}, or one of {model.spellings()})"
            )
        given.append((key, spelling.factor_to(model)))
    if len(given) > 1:
        raise InputError(
            f"{source}: keys '{given[0][0]}' and '{given[1][0]}' are one value in two "
            "spellings; give one"
        )
    return given[0] if given else (None, 1.0)


def _scaled(value: Any, factor: float) -> Any:
    """``value * factor`` for a number (a boolean or a string is left for the model to
    refuse); the value itself when the factor is 1 (bit for bit)."""
    if factor == 1.0 or isinstance(value, bool) or not isinstance(value, int | float):
        return value
    return value * factor


# A contour file's ``units`` (the unit of its coordinates) -> the length unit.
COORDINATE_UNITS = {"inch": "in", "in": "in", "mm": "mm", "m": "m"}


def coordinate_unit(value: Any, where: str) -> tuple[str, float]:
    """A contour file's ``units`` (``"inch"``, ``"in"``, ``"mm"`` or ``"m"``): the length
    unit and the inches in one of it (exactly 1 for inches).

    Raises
    ------
    InputError
        One line naming ``where`` for anything else.
    """
    if not isinstance(value, str) or value not in COORDINATE_UNITS:
        known = ", ".join(f"'{u}'" for u in COORDINATE_UNITS)
        raise InputError(f"{where}: must be one of {known}, got {value!r}")
    unit = COORDINATE_UNITS[value]
    return unit, 1.0 if unit == "in" else LENGTHS[unit] / LENGTHS["in"]


def check_system(value: Any, source: str) -> str:
    """A machine file's ``units``: ``"paper"`` (inch-lb-s) or ``"SI"``.

    Raises
    ------
    InputError
        One line naming ``source`` for anything else.
    """
    if value not in SYSTEMS:
        known = ", ".join(f'"{s}"' for s in SYSTEMS)
        raise InputError(f"{source}: key 'units': must be one of {known}, got {value!r}")
    return value


def check_report_units(value: Any, name: str = "--units") -> str:
    """``"mm"`` or ``"in"``; anything else refused in one line naming ``name``."""
    if value not in REPORT_UNITS:
        raise InputError(f"{name}: must be mm or in, got {value!r}")
    return value


def system_report_units(system: str | None) -> str:
    """The units a model's reports default to: mm for an SI model, in for the paper's."""
    return "mm" if system == "SI" else "in"


def from_report_units(value: float, units: str, power: int = 0, per_minute: bool = False):
    """A length (``power`` 0), speed (1), acceleration (2) or jerk (3) given in the
    report units ``units`` (mm or in; a speed per minute with ``per_minute``), in inches
    (per second to the power): the paper model's unit. Exact for inches."""
    factor = 1.0 if units == "in" else 1.0 / MM_PER_IN
    return value * factor / (60.0 if per_minute else 1.0) ** power


# --- reports ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ReportUnits:
    """How a report shows lengths: the scale from inches and the label of each size.

    Attributes
    ----------
    name : str
        ``"in"`` or ``"mm"``.
    length : float
        Report units per inch (1 or 25.4).
    length_label : str
        ``"in"`` or ``"mm"``.
    small : float
        Small-length units per inch: mils (1000) or um (25400), for path errors.
    small_label : str
        ``"mils"`` or ``"um"``.
    """

    name: str
    length: float
    length_label: str
    small: float
    small_label: str

    @property
    def is_inch(self) -> bool:
        """Whether the report is in inches (its keys as they always were)."""
        return self.name == "in"

    @property
    def small_unit(self) -> str:
        """The small length's unit after a number: ``"mil"`` or ``"um"``."""
        return self.small_label.removesuffix("s")

    def small_text(self, inches: float, spec: str = ".3g") -> str:
        """A small length (inches) as text in mils or um: ``"12.7 mil"``, ``"323 um"``."""
        return f"{inches * self.small:{spec}} {self.small_unit}"

    def length_text(self, inches: float, spec: str = "g") -> str:
        """A length (inches) as text in in or mm: ``"1 in"``, ``"25.4 mm"``."""
        return f"{inches * self.length:{spec}} {self.length_label}"

    def speed_text(self, inches_per_s: float, spec: str = ".3g") -> str:
        """A speed (in/s) as text in in/s or mm/s: ``"0.0148 in/s"``, ``"0.376 mm/s"``."""
        return f"{inches_per_s * self.length:{spec}} {self.speed_label()}"

    def speed_label(self, per: str = "s", power: int = 1) -> str:
        """``"in/s"``, ``"mm/min"``, ``"mm/s^2"``."""
        return f"{self.length_label}/{per}" + ("" if power == 1 else f"^{power}")

    def key(self, inch_key: str) -> str:
        """The report's name of an inch key (``max_abs_error_mils`` -> ``_mm`` in mm)."""
        return inch_key if self.is_inch else _report_key(inch_key)[0]

    def keyed(self, inch_key: str) -> tuple[str, float]:
        """The report's name of an inch key and the factor its values are multiplied by
        (``("max_abs_error_mm", 0.0254)`` for ``max_abs_error_mils`` in mm; the key
        itself and 1 in inches or for a key without a length unit)."""
        return (inch_key, 1.0) if self.is_inch else _report_key(inch_key)


INCH = ReportUnits("in", 1.0, "in", 1e3, "mils")
MM = ReportUnits("mm", MM_PER_IN, "mm", MM_PER_IN * 1e3, "um")
REPORTS = {"in": INCH, "mm": MM}
_BY_NAME = REPORTS
_in_force: list[ReportUnits] = [INCH]


def current_report_units() -> ReportUnits:
    """The report units in force (inches unless a :func:`report_units` block says)."""
    return _in_force[-1]


@contextmanager
def report_units(units: str | ReportUnits | None) -> Iterator[ReportUnits]:
    """Report in ``units`` (``"mm"`` or ``"in"``; None: keep those in force) inside the
    ``with`` block: printed figures, JSON keys and plot labels follow them."""
    chosen = (
        current_report_units()
        if units is None
        else units
        if isinstance(units, ReportUnits)
        else _BY_NAME[check_report_units(units)]
    )
    _in_force.append(chosen)
    try:
        yield chosen
    finally:
        _in_force.pop()


# inch suffix -> (mm suffix, factor); the longest first
_REPORT_SUFFIXES = (
    ("_in_per_min", "_mm_per_min", MM_PER_IN),
    ("_in_per_s2", "_mm_per_s2", MM_PER_IN),
    ("_in_per_s3", "_mm_per_s3", MM_PER_IN),
    ("_in_per_s", "_mm_per_s", MM_PER_IN),
    ("_mils", "_mm", MM_PER_IN / 1e3),
    ("_mil", "_mm", MM_PER_IN / 1e3),
    ("_in", "_mm", MM_PER_IN),
)
_REPORT_WORDS = {"in": ("mm", MM_PER_IN), "mils": ("mm", MM_PER_IN / 1e3)}


def _report_key(key: str) -> tuple[str, float]:
    """The mm report's name of an inch key and the factor of its values (1: not a length)."""
    if key in _REPORT_WORDS:
        return _REPORT_WORDS[key]
    for inch, mm, factor in _REPORT_SUFFIXES:
        if key.endswith(inch):
            return key[: -len(inch)] + mm, factor
    return key, 1.0


def _times(value: Any, factor: float) -> Any:
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int | float):
        return value * factor if math.isfinite(value) else value
    if isinstance(value, list | tuple):
        return [_times(v, factor) for v in value]
    if isinstance(value, Mapping):  # a table of lengths by name ({"x": ..., "y": ...})
        return {k: _times(v, factor) for k, v in value.items()}
    return value


def report_dict(
    data: Any, units: str | ReportUnits | None = None, lengths: Iterable[str] = ()
) -> Any:
    """A JSON-ready report in ``units`` (default: those in force): in mm, every key that
    ends in an inch unit renamed (``_in`` and ``_mils`` -> ``_mm``, speeds,
    accelerations, jerks) and its numbers (in lists and tables too) in mm; in inches the
    report itself.

    Parameters
    ----------
    data : dict, list or value
        The inch report (nested dicts and lists).
    units : {"mm", "in"} or ReportUnits, optional
    lengths : iterable of str
        Keys whose values are inch lengths though their names carry no unit (the circular
        test's ``G_b``): converted, not renamed.

    Returns
    -------
    A new report (``data`` is not changed).
    """
    shown = (
        current_report_units()
        if units is None
        else units
        if isinstance(units, ReportUnits)
        else _BY_NAME[check_report_units(units)]
    )
    if shown.is_inch:
        return data
    return _converted(data, frozenset(lengths))


def _converted(data: Any, lengths: frozenset[str]) -> Any:
    if isinstance(data, list | tuple):
        return [_converted(v, lengths) for v in data]
    if not isinstance(data, Mapping):
        return data
    out = {}
    for key, value in data.items():
        name, factor = _report_key(key) if isinstance(key, str) else (key, 1.0)
        if key in lengths:
            factor = MM_PER_IN
        if name in out:  # following_error_in and following_error_mil: one length in mm
            continue
        out[name] = _times(value, factor) if factor != 1.0 else _converted(value, lengths)
    return out
