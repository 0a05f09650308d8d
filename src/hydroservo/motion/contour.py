"""Contours of lines and arcs with feed speeds: geometry, timing, and the command xc(t), yc(t).

A contour is a chain of segments (:class:`~hydroservo.motion.segments.Line`,
:class:`~hydroservo.motion.segments.Arc`, whose geometry is theirs) from a start point. The
command moves along it at each segment's feed speed, starting at t = 0 at the start point;
after the last segment it goes on along the last tangent (the lead-out), so every design
can reach the end.

This module also reads the contour's own file form, the TOML layout of
``data/contours/paper.toml`` (:func:`read_contour_toml`). It knows nothing of other file
formats: those are readers of their own (:mod:`hydroservo.motion.gcode.interpreter`), and
:func:`hydroservo.motion.loaders.load_contour` picks the reader by a file's suffix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import files, units
from hydroservo.motion.segments import (
    ARC_RADIUS_TOLERANCE,
    GEO,
    GEO_COLUMNS,
    MAX_COORDINATE,
    PATH_MATCH_TOLERANCE,
    Arc,
    Line,
    Segment,
)

__all__ = [
    "Contour",
    "PeakWindow",
    "build_contour",
    "paper_contour",
    "read_contour_toml",
]

# Samples of the command table along an accelerating (rapid) profile.
PROFILE_SAMPLES = 200


@dataclass(frozen=True)
class PeakWindow:
    """A time window in which an error peak is reported (the paper's Table 1 has six).

    Parameters
    ----------
    start : float
        Start of the window, s.
    end : float or None
        End of the window, s; None: up to the end of the run (t_f).
    kind : {"max", "min", "abs"}
        Which peak: the largest e_p ("max"), the most negative ("min"), or the largest in
        size with its sign ("abs").
    """

    start: float
    end: float | None
    kind: Literal["max", "min", "abs"]


def _turn(t_in: tuple[float, float], t_out: tuple[float, float]) -> float:
    """Cross product of two unit directions: > 0 for a left turn."""
    return t_in[0] * t_out[1] - t_in[1] * t_out[0]


@dataclass(frozen=True)
class Contour:
    """A chain of line and arc segments traversed at their feed speeds: the path the
    tool should follow, and the command the servo is given (load one with
    :func:`hydroservo.load_contour`).

    Parameters
    ----------
    segments : sequence of Segment
        The :class:`Line` and :class:`Arc` pieces, in order, each starting where the one
        before ends; the first and the last are feed moves.
    name : str
        A short name (the file's stem, or ``"paper"``).
    description : str
        One line saying what contour it is.
    peaks : sequence of PeakWindow
        Windows of the error peaks to report (the paper's Table 1 for its contour); none:
        one peak per corner.
    """

    segments: Sequence[Segment]
    name: str = "contour"
    description: str = ""
    peaks: Sequence[PeakWindow] = field(default_factory=tuple)
    # The file it was read from, for messages; set by ``build_contour``. Not a field: it
    # is not part of the contour's content (fingerprints, equality).
    source: ClassVar[str] = ""
    # What its reader told the user about it (a G-code program's notices: what runs outside
    # the timing, axes ignored); set by ``build_contour``, not part of its content either.
    notices: ClassVar[tuple[str, ...]] = ()
    # The units its file was written in: "mm" for a G21 program or a contour file in mm,
    # else "in"; what the reports default to (hydroservo.io.units). Set by
    # ``build_contour``; the contour itself is in inches whatever its file's units.
    units: ClassVar[str] = "in"

    def __post_init__(self):
        where = f"contour {self.name}"
        if not self.segments:
            raise InputError(f"{where}: no segments")
        if self.segments[0].rapid or self.segments[-1].rapid:
            raise InputError(f"{where}: must begin and end with a feed move")
        for i, seg in enumerate(self.segments):
            if not seg.speed > 0 or not math.isfinite(seg.speed):
                raise InputError(f"{where}: segment {i + 1}: feed must be > 0")
            if not seg.length > 0 or not math.isfinite(seg.length):
                raise InputError(f"{where}: segment {i + 1}: zero length")

    @cached_property
    def peak_windows(self) -> tuple[PeakWindow, ...]:
        """The contour's own peak windows, or else one per corner: from each corner (a join
        that turns by more than 5 deg) to the next corner, or to t_f after the last."""
        if self.peaks:
            return tuple(self.peaks)
        if self.is_paper:
            return paper_contour().peak_windows  # the six Table-1 windows
        corners = []
        for i in range(1, len(self.segments)):
            a, b = self.segments[i - 1], self.segments[i]
            if a.rapid or b.rapid:
                continue
            t_in, t_out = a.tangent(True), b.tangent(False)
            angle = math.atan2(_turn(t_in, t_out), t_in[0] * t_out[0] + t_in[1] * t_out[1])
            if abs(angle) > math.radians(5):
                corners.append(float(self.times[i]))
        return tuple(
            PeakWindow(t, corners[k + 1] if k + 1 < len(corners) else None, "abs")
            for k, t in enumerate(corners)
        )

    @cached_property
    def is_paper(self) -> bool:
        """Whether this is the paper's test contour (Fig. 2), however it was written: the
        shipped contour, ``examples/paper.nc`` or its mm or incremental versions."""
        return self.same_path(paper_contour())

    def same_path(self, other: Contour, tolerance_in: float = PATH_MATCH_TOLERANCE) -> bool:
        """Whether two contours command the same path at the same speeds.

        Parameters
        ----------
        other : Contour
            The contour to compare with.
        tolerance_in : float
            Largest difference of an end point or arc centre, in; feed speeds must agree
            to ``PATH_MATCH_SPEED`` relative, and rapids, dwells and profiles exactly.

        Returns
        -------
        bool
        """
        if len(self.segments) != len(other.segments):
            return False
        return all(a.same_path(b, tolerance_in) for a, b in zip(self.segments, other.segments))

    @cached_property
    def times(self) -> np.ndarray:
        """Commanded start times of the segments, plus the end time (length n + 1)."""
        durations = [seg.motion_time + seg.dwell for seg in self.segments]
        return np.concatenate([[0.0], np.cumsum(durations)])

    @property
    def duration(self) -> float:
        """Time the command takes to reach the end point, s."""
        return float(self.times[-1])

    @property
    def feed_in_per_s(self) -> float:
        """The contour's feed, in/s: its fastest feed move (rapids excluded)."""
        return max(seg.speed for seg in self.segments if not seg.rapid)

    @cached_property
    def overshoot_sides(self) -> np.ndarray:
        """Per segment, the sign s with e_os = s * e_p > 0 for an overshoot.

        Overshoot is the outside of the turn that begins the segment (an arc: its own
        turn): a left turn has its outside on the right, s = -1. A segment that begins with
        no turn takes the side of the next segment that has one, else of the previous one.
        """
        sides = np.zeros(len(self.segments))
        for i, seg in enumerate(self.segments):
            if seg.rapid:
                continue
            if seg.own_side:
                sides[i] = seg.own_side
            elif i > 0 and not self.segments[i - 1].rapid:
                turn = _turn(self.segments[i - 1].tangent(True), seg.tangent(False))
                if abs(turn) > 1e-9:
                    sides[i] = -math.copysign(1.0, turn)
        cut = [i for i, s in enumerate(self.segments) if not s.rapid]
        for a, b in zip(cut[-2::-1], cut[:0:-1]):  # from the back: take the next's side
            if sides[a] == 0:
                sides[a] = sides[b]
        for a, b in zip(cut[1:], cut[:-1]):  # then the previous one's
            if sides[a] == 0:
                sides[a] = sides[b]
        sides[sides == 0] = -1.0
        return sides

    @cached_property
    def geometry(self) -> np.ndarray:
        """The segments as a float table for the compiled path-error code (columns GEO)."""
        table = np.zeros((len(self.segments), GEO_COLUMNS))
        for i, seg in enumerate(self.segments):
            row = table[i]
            row[:] = seg.geometry_row()
            row[GEO["T0"]], row[GEO["T1"]] = self.times[i], self.times[i + 1]
            row[GEO["SIDE"]] = self.overshoot_sides[i]
            row[GEO["S0"]] = self.path_starts[i]
        return table

    @cached_property
    def size(self) -> float:
        """Larger side of the bounding box of the contour's feed moves, in: the scale
        beyond which a path error no longer measures contouring."""
        geo = self.geometry
        feed = self.counted > 0
        x = [geo[feed, GEO["SX"]], geo[feed, GEO["EX"]]]  # every feed move's ends
        y = [geo[feed, GEO["SY"]], geo[feed, GEO["EY"]]]
        for seg in self.segments:  # and the arcs' points between
            if isinstance(seg, Arc) and not seg.rapid:
                px, py = seg.point_at(seg.samples(361))
                x.append(px)
                y.append(py)
        x, y = np.concatenate(x), np.concatenate(y)
        return float(max(np.ptp(x), np.ptp(y)))

    @cached_property
    def path_starts(self) -> np.ndarray:
        """Path length from the start to each segment's start, in."""
        return np.concatenate([[0.0], np.cumsum([s.length for s in self.segments])[:-1]])

    @property
    def counted(self) -> np.ndarray:
        """Per segment, 1 if its path error counts (a feed move), 0 for a rapid."""
        return np.array([0.0 if s.rapid else 1.0 for s in self.segments])

    def reversal_points(self) -> list[float]:
        """Where an axis reverses along the contour: where flat spots form.

        An axis reverses where the travel direction is parallel to the other axis: on an
        arc, at each multiple of 90 deg about its centre
        (:meth:`Segment.reversal_distances`). Rapids are left out. An index whose f4
        windows are ``"reversals"`` (the index of a contour other than the paper's)
        counts the flat-spot term from each of these points on
        (:meth:`hydroservo.IndexWeights.windows`).

        Returns
        -------
        list of float
            Path positions from the contour's start, in, in ascending order.

        Examples
        --------
        >>> import hydroservo as hs
        >>> hs.load_contour("paper").reversal_points()  # x reverses at the arc's top
        [0.15999978034088524]
        """
        points = []
        for i, seg in enumerate(self.segments):
            if not seg.rapid:
                points += [float(self.path_starts[i] + d) for d in seg.reversal_distances()]
        return sorted(points)

    @property
    def start_velocity(self) -> tuple[float, float]:
        """Commanded velocity at t = 0 (in/s)."""
        first = self.segments[0]
        tx, ty = first.tangent(False)
        return (first.speed * tx, first.speed * ty)

    @property
    def finish_line(self) -> np.ndarray:
        """End point and end tangent ``[px, py, ux, uy]``: the tool is done once past it."""
        last = self.segments[-1]
        return np.array([*last.end, *last.tangent(True)], dtype=np.float64)

    @property
    def corner_times(self) -> np.ndarray:
        """Times at which the command's velocity jumps (segment joins, the start of a
        dwell), for step alignment."""
        stops = [t0 + s.motion_time for s, t0 in zip(self.segments, self.times[:-1]) if s.dwell]
        return np.asarray(sorted(list(self.times[1:]) + stops), dtype=np.float64)

    def command_rows(self) -> int:
        """How many rows :meth:`command_table` has, without building it.

        What sizes a run before it is simulated (its memory is checked beforehand): each
        segment's chords (:meth:`Segment.chords`; an arc has many), the samples of a
        rapid's profile, a row per dwell and the two rows of the lead-out.

        Returns
        -------
        int
            The number of rows of the table, any ``t_end``.

        Examples
        --------
        >>> import hydroservo as hs
        >>> hs.load_contour("paper").command_rows()
        5611
        """
        rows = 2
        for seg in self.segments:
            rows += PROFILE_SAMPLES if seg.accel > 0 else seg.chords()
            rows += 1 if seg.dwell else 0
        return rows

    def command_table(self, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The command as a table for linear interpolation.

        Lines are exact; arcs are sampled so that no chord strays more than
        ``ARC_SAGITTA_TOLERANCE`` from the arc. Past the end, the last tangent is followed.

        Parameters
        ----------
        t_end : float
            How long the table runs, s (past the contour's end: the lead-out).

        Returns
        -------
        t, xc, yc : ndarray
            Times (s) and the x and y commands (in).
        """
        ts, xs, ys = [], [], []
        for i, seg in enumerate(self.segments):
            if seg.accel > 0:
                # an accelerating profile: sampled finely in time (linear in between)
                tau = np.linspace(0.0, seg.motion_time, PROFILE_SAMPLES + 1)[:-1]
                px, py = seg.point_at(seg.distance_at(tau))
                ts.append(self.times[i] + tau)
                xs.append(px)
                ys.append(py)
            else:
                n = seg.chords()
                s = np.linspace(0.0, seg.length, n + 1)[:-1]
                px, py = seg.point_at(s)
                ts.append(self.times[i] + s / seg.speed)
                xs.append(px)
                ys.append(py)
            if seg.dwell:
                ts.append(np.array([self.times[i] + seg.motion_time]))
                xs.append(np.array([seg.end[0]]))
                ys.append(np.array([seg.end[1]]))
        last = self.segments[-1]
        tx, ty = last.tangent(True)
        t_last = max(t_end, self.duration) + 1.0
        lead = (t_last - self.duration) * last.speed
        ts.append(np.array([self.duration, t_last]))
        xs.append(np.array([last.end[0], last.end[0] + tx * lead]))
        ys.append(np.array([last.end[1], last.end[1] + ty * lead]))
        return np.concatenate(ts), np.concatenate(xs), np.concatenate(ys)

    @classmethod
    def from_mapping(cls, data: dict[str, Any], source: str = "contour") -> Contour:
        """Build a contour from the TOML layout of ``data/contours/paper.toml``.

        Parameters
        ----------
        data : dict
            The parsed TOML: ``name``, ``description``, the segments (lines, arcs and
            rapids with their feeds) and optional peak windows.
        source : str
            Where it came from, for messages.

        Returns
        -------
        Contour
            The contour, checked.
        """
        return _parse_contour(data, source)


def _is_number(value: Any) -> bool:
    """A TOML integer or float (a boolean is not a number here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _point(value: Any, where: str, scale: float = 1.0) -> tuple[float, float]:
    """A point [x, y] of the file, in inches (``scale``: inches per unit of the file)."""
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(_is_number(v) and math.isfinite(v) for v in value)
    ):
        raise InputError(
            f"{where}: must be a pair of finite numbers [x, y], got {files.shown(value)}"
        )
    if max(abs(v) for v in value) * scale > MAX_COORDINATE:
        unit = "in" if scale == 1.0 else f"({max(value, key=abs) * scale:.6g} in)"
        raise InputError(
            f"{where}: coordinate {max(value, key=abs)!r} {unit} is beyond "
            f"+-{MAX_COORDINATE:g} in (the path error could not be resolved)"
        )
    if scale == 1.0:
        return (float(value[0]), float(value[1]))
    return (float(value[0]) * scale, float(value[1]) * scale)


def _positive(value: Any, where: str) -> float:
    if not _is_number(value) or not math.isfinite(value) or value <= 0:
        raise InputError(f"{where}: must be a positive number, got {files.shown(value)}")
    return float(value)


def _text(data: dict[str, Any], key: str, default: str, where: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str):
        raise InputError(f"{where}: key '{key}': must be a string, got {files.shown(value)}")
    return value


FEED_KEYS = ("feed_in_per_min",)  # the feed's spelling in the model (in/min)

SEGMENT_KEYS = {
    "line": {"type", "end", "feed_in_per_min"},
    "rapid": {"type", "end", "feed_in_per_min"},
    "arc": {"type", "end", "center", "direction", "feed_in_per_min"},
}


def _parse_contour(data: dict[str, Any], source: str) -> Contour:
    known = {"name", "description", "units", "feed_in_per_min", "start", "segments", "peaks"}
    # the feeds in any spelling (feed_mm_per_min, hydroservo.io.units), the coordinates in
    # the file's units
    data = units.accept_spellings(data, FEED_KEYS, source, tables=False)
    for key in data:
        if key not in known:
            raise InputError(f"{source}: unknown key '{key}'")
    name = _text(data, "name", Path(source).stem, source)
    description = _text(data, "description", "", source)
    unit, scale = units.coordinate_unit(data.get("units", "inch"), f"{source}: key 'units'")
    if "feed_in_per_min" not in data:
        raise InputError(f"{source}: missing key 'feed_in_per_min' (or feed_mm_per_min)")
    feed = _positive(data["feed_in_per_min"], f"{source}: key 'feed_in_per_min'") / 60.0
    if "start" not in data:
        raise InputError(f"{source}: missing key 'start'")
    point = _point(data["start"], f"{source}: key 'start'", scale)
    raw_segments = data.get("segments")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise InputError(f"{source}: key 'segments': needs at least one [[segments]] table")
    segments = []
    for i, raw in enumerate(raw_segments):
        where = f"{source}: segments[{i + 1}]"
        if not isinstance(raw, dict):
            raise InputError(f"{where}: must be a table")
        raw = units.accept_spellings(raw, FEED_KEYS, where, tables=False)
        kind = raw.get("type")
        if kind not in SEGMENT_KEYS:
            if "type" not in raw:
                raise InputError(f"{where}: missing key 'type' ('line', 'arc' or 'rapid')")
            raise InputError(
                f"{where} key 'type': must be 'line', 'arc' or 'rapid', got {files.shown(kind)}"
            )
        for key in raw:
            if key not in SEGMENT_KEYS[kind]:
                known_anywhere = any(key in keys for keys in SEGMENT_KEYS.values())
                raise InputError(
                    f"{where}: key '{key}' "
                    + (f"does not apply to a {kind}" if known_anywhere else "is unknown")
                )
        for key in ("end", "center", "direction") if kind == "arc" else ("end",):
            if key not in raw:
                raise InputError(f"{where}: missing key '{key}'")
        end = _point(raw["end"], f"{where} key 'end'", scale)
        speed = (
            _positive(raw["feed_in_per_min"], f"{where} key 'feed_in_per_min'") / 60.0
            if "feed_in_per_min" in raw
            else feed
        )
        if kind in ("line", "rapid"):
            if math.dist(point, end) == 0:
                raise InputError(f"{where}: zero-length line (its end is its start)")
            seg = Line(point, end, speed, rapid=kind == "rapid")
        else:
            center = _point(raw["center"], f"{where} key 'center'", scale)
            direction = raw.get("direction")
            if direction not in ("cw", "ccw"):
                raise InputError(
                    f"{where} key 'direction': must be 'cw' or 'ccw', got {files.shown(direction)}"
                )
            r0, r1 = math.dist(point, center), math.dist(end, center)
            if r0 == 0 or abs(r1 - r0) > ARC_RADIUS_TOLERANCE * r0:
                raise InputError(
                    f"{where}: arc radius does not fit its end points "
                    f"(start radius {r0:.6g}, end radius {r1:.6g})"
                )
            seg = Arc(point, end, speed, center, direction)
        segments.append(seg)
        point = end
    peaks = _parse_peaks(data.get("peaks", []), source)
    return build_contour(
        source,
        tuple(segments),
        name=name,
        description=description,
        peaks=tuple(peaks),
        units="mm" if unit == "mm" else "in",
    )


def build_contour(
    source: str,
    segments: Sequence[Segment],
    notices: Sequence[str] = (),
    units: str = "in",
    **options: Any,
) -> Contour:
    """``Contour(segments, **options)``, its errors naming ``source`` (the file).

    Parameters
    ----------
    source : str
        The file the segments came from, named in any error.
    segments : sequence of Segment
    notices : tuple of str
        What the reader told the user about the file (kept as ``contour.notices``).
    units : {"in", "mm"}
        The units the file was written in (kept as ``contour.units``).
    **options
        ``name``, ``description``, ``peaks`` as for :class:`Contour`.
    """
    try:
        contour = Contour(segments, **options)
    except InputError as exc:
        problem = str(exc).split(": ", 1)[-1]
        raise InputError(f"{source}: {problem}") from None
    object.__setattr__(contour, "source", source)
    object.__setattr__(contour, "notices", tuple(notices))
    object.__setattr__(contour, "units", units)
    return contour


def _parse_peaks(raw_peaks: Any, source: str) -> list[PeakWindow]:
    """The ``[[peaks]]`` tables: a window [start, end] in s (end may be "t_f") and a kind."""
    if not isinstance(raw_peaks, list):
        raise InputError(
            f"{source}: key 'peaks': must be [[peaks]] tables, got {files.shown(raw_peaks)}"
        )
    peaks = []
    for i, raw in enumerate(raw_peaks):
        where = f"{source}: peaks[{i + 1}]"
        if not isinstance(raw, dict):
            raise InputError(f"{where}: must be a table with 'window' and 'kind'")
        for key in raw:
            if key not in ("window", "kind"):
                raise InputError(f"{where}: unknown key '{key}'")
        window = raw.get("window")
        if window is None:
            raise InputError(f"{where}: missing key 'window'")
        if not isinstance(window, list) or len(window) != 2:
            raise InputError(
                f"{where} key 'window': must be [start, end] in s (end may be "
                f'"t_f"), got {files.shown(window)}'
            )
        start, end = window
        if not (_is_number(start) and math.isfinite(start)):
            raise InputError(
                f"{where} key 'window': start must be a finite number of "
                f"seconds, got {files.shown(start)}"
            )
        if end != "t_f" and not (_is_number(end) and math.isfinite(end)):
            raise InputError(
                f"{where} key 'window': end must be a finite number of seconds "
                f'or "t_f", got {files.shown(end)}'
            )
        if start < 0:
            raise InputError(f"{where} key 'window': start {start!r} s is before the run starts")
        if end != "t_f" and not end > start:
            raise InputError(f"{where} key 'window': end {end!r} s is not after start {start!r} s")
        kind = raw.get("kind", "max")
        if kind not in ("max", "min", "abs"):
            raise InputError(
                f"{where} key 'kind': must be 'max', 'min' or 'abs', got {files.shown(kind)}"
            )
        peaks.append(PeakWindow(float(start), None if end == "t_f" else float(end), kind))
    return peaks


def read_contour_toml(path: str | Path) -> Contour:
    """Read a contour file (the TOML layout of ``data/contours/paper.toml``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Contour
        Its errors (``InputError``) name the file, the segment and the key.
    """
    path = Path(path)
    return Contour.from_mapping(files.read_toml(path), source=str(path))


@lru_cache(maxsize=1)
def paper_contour() -> Contour:
    """The paper's test contour as shipped (``data/contours/paper.toml``), loaded once."""
    return read_contour_toml(files.resolve("paper", "contours"))
