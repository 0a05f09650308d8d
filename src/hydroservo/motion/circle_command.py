"""The circular test's command (ISO 230-4): a circle about the origin from (R, 0).

One run per direction (G3 counter-clockwise, G2 clockwise) at constant feed: 90 deg of
lead-in, the 360 deg data arc, 90 deg of overrun. The servos start in the steady state
of the start velocity, as on the paper's contour (``Simulation`` does that for every
contour); the lead-in lets the start transient die out before the data arc.
"""

from __future__ import annotations

import math
import re

import numpy as np

from hydroservo.errors import InputError
from hydroservo.motion.contour import Contour
from hydroservo.motion.segments import Arc

__all__ = [
    "DIRECTIONS",
    "LEAD_IN_DEG",
    "OVERRUN_DEG",
    "MM_PER_IN",
    "circle_contour",
    "circle_spec_contour",
    "on_segments",
    "parse_circle_spec",
]

DIRECTIONS = ("ccw", "cw")
LEAD_IN_DEG = 90.0
OVERRUN_DEG = 90.0
MM_PER_IN = 25.4


def circle_contour(
    radius_in: float, feed_in_per_min: float, direction: str, start_deg: float = 0.0
) -> Contour:
    """The test's contour in one direction: lead-in, data arc, overrun (three arcs).

    Parameters
    ----------
    radius_in : float
        Nominal radius R, in.
    feed_in_per_min : float
        Feed F, in/min.
    direction : {"ccw", "cw"}
        G3 (counter-clockwise) or G2 (clockwise).
    start_deg : float
        Polar angle of the start (the test's: 0, at (R, 0)).

    Returns
    -------
    Contour
        Segment 0 is the lead-in (90 deg), segment 1 the data arc (a full circle from
        (0, R) for ccw, (0, -R) for cw), segment 2 the overrun (90 deg).
    """
    if direction not in DIRECTIONS:
        raise InputError(f"direction must be ccw or cw, got {direction!r}")
    for value, name in ((radius_in, "radius"), (feed_in_per_min, "feed")):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"circular test: {name} must be a number, got {value!r}")
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"circular test: {name} must be a positive number, got {value!r}")
    turn = 1.0 if direction == "ccw" else -1.0
    speed = feed_in_per_min / 60.0

    def at(deg):
        a = math.radians(start_deg + turn * deg)
        return (radius_in * math.cos(a), radius_in * math.sin(a))

    start, data_start, end = at(0.0), at(LEAD_IN_DEG), at(LEAD_IN_DEG + OVERRUN_DEG)

    def arc(a, b):
        return Arc(a, b, speed, center=(0.0, 0.0), direction=direction)

    return Contour(
        [arc(start, data_start), arc(data_start, data_start), arc(data_start, end)],
        name=f"circle-{direction}",
        description=(
            f"circular test {direction}: R = {radius_in:g} in, F = {feed_in_per_min:g} in/min "
            f"({LEAD_IN_DEG:g} deg lead-in, 360 deg data arc, {OVERRUN_DEG:g} deg overrun)"
        ),
    )


_SPEC = re.compile(r"^circle(?::(?P<args>.*))?$", re.IGNORECASE)


def circle_spec_contour(spec) -> Contour | None:
    """The contour a ``circle:R=..,F=..`` spec names (see :func:`parse_circle_spec`), or
    None if ``spec`` is not one: one direction, or ccw then cw (``dir=both``: the cw run
    starts where the ccw run's overrun ends, at (-R, 0))."""
    if not isinstance(spec, str):
        return None
    parsed = parse_circle_spec(spec)
    if parsed is None:
        return None
    radius, feed, directions = parsed
    segments, start = [], 0.0
    for direction in directions:
        segments += circle_contour(radius, feed, direction, start).segments
        start += 180.0
    return Contour(segments, name=spec.strip(), description=f"circular test {spec.strip()}")


def parse_circle_spec(spec: str) -> tuple[float, float, tuple[str, ...]] | None:
    """Read ``circle:R=1,F=40[,dir=ccw|cw|both][,units=mm]`` (R in in, F in in/min unless
    ``units=mm``: mm, mm/min). None if ``spec`` does not start with ``circle``.

    Returns
    -------
    (radius_in, feed_in_per_min, directions) or None

    Raises
    ------
    InputError
        For an unknown key, a missing or bad value.
    """
    found = _SPEC.match(str(spec).strip())
    if found is None:
        return None
    values = {"r": "1", "f": "40", "dir": "ccw", "units": "in"}
    for item in filter(None, (found.group("args") or "").split(",")):
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in values:
            raise InputError(
                f"contour {spec}: '{item}' is not one of R=<radius>, F=<feed>, "
                "dir=ccw|cw|both, units=in|mm"
            )
        values[key] = value.strip()
    numbers = {}
    for key, name in (("r", "R"), ("f", "F")):
        try:
            numbers[key] = float(values[key])
        except ValueError:
            raise InputError(
                f"contour {spec}: {name} must be a number, got {values[key]!r}"
            ) from None
        if not (math.isfinite(numbers[key]) and numbers[key] > 0):
            raise InputError(f"contour {spec}: {name} must be a positive number")
    units = values["units"].lower()
    if units not in ("in", "mm"):
        raise InputError(f"contour {spec}: units must be in or mm, got {values['units']!r}")
    scale = 1.0 / MM_PER_IN if units == "mm" else 1.0
    way = values["dir"].lower()
    if way not in ("ccw", "cw", "both"):
        raise InputError(f"contour {spec}: dir must be ccw, cw or both, got {values['dir']!r}")
    directions = DIRECTIONS if way == "both" else (way,)
    return numbers["r"] * scale, numbers["f"] * scale, directions


def on_segments(trace, contour, segments) -> np.ndarray:
    """The samples of a run taken while its command is on the given segments of the
    contour, found by the distance the command has travelled (so a planned command, which
    is slower than programmed, is placed as well as the contour's own).

    Parameters
    ----------
    trace : Trace
        With ``xc``, ``yc`` (in).
    contour : Contour
    segments : iterable of int

    Returns
    -------
    ndarray of bool
    """
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(trace.xc), np.diff(trace.yc)))])
    on = np.zeros(travelled.size, dtype=bool)
    for i in segments:
        start = float(contour.path_starts[i])
        on |= (travelled >= start) & (travelled <= start + float(contour.segments[i].length))
    return on
