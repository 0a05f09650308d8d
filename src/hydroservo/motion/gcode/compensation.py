"""Cutter radius compensation for the G-code interpreter: G40, G41/G42 D and G41.1/G42.1 D.

G41/G42 D take a tool number (its ``tool_table`` diameter, else ``tool_radius``), G41.1/
G42.1 D the diameter. The moves from the G41/G42 block through the one after G40 are
kept as written and replaced, when compensation ends, by the tool-centre path that
:mod:`hydroservo.motion.cutter_compensation` works out. In G18 the moves are kept in the XZ
plane's (Z, X) coordinates and the XY command is their projection; in G19 compensation is
refused (LinuxCNC compensates in XY and XZ only). The handlers and
:func:`compensate` are functions of the reader's state
(:class:`hydroservo.motion.gcode.state.ReaderState`: its ``comp``, the compensation on, and
its ``moves``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.errors import InputError
from hydroservo.motion.cutter_compensation import CompensationError, offset_path_with_sources
from hydroservo.motion.gcode.curves import _arc_angles
from hydroservo.motion.gcode.moves import feed_speed
from hydroservo.motion.gcode.state import PLANE_AXES, Compensation, Handler, ReaderState
from hydroservo.motion.gcode.words import Block, LineError, Word
from hydroservo.motion.segments import Arc, Line, Segment

__all__ = ["compensate"]


def _compensation_on(side: str) -> Handler:
    """G41/G42 D (tool number, its diameter from the tool table, else ``tool_radius``) and
    G41.1/G42.1 D (the diameter itself, in program units): compensation from this block's
    move on."""

    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        if reader.compensating:
            raise LineError(word.text, "cutter compensation is already on: give G40 first")
        if reader.comp is not None:  # G40 given, no move since: it ends here
            compensate(reader, exit=False)
            joined = reader.moves[-1][1].end if reader.moves else reader.state.position
            if joined != reader.state.position:  # from the compensated point back on the path
                speed = feed_speed(reader, block, word.text)
                reader.moves.append((block.number, Line(joined, reader.state.position, speed)))
        plane = reader.state.plane
        if plane == 19:
            raise LineError(
                word.text,
                "cutter compensation in the YZ plane (G19): a CNC (LinuxCNC) compensates "
                "in the XY and XZ planes only",
            )
        d = block.value("D")
        if word.code in (41.1, 42.1):
            if d is None or d < 0:
                raise LineError(word.text, f"{word.text} needs a D word: the tool diameter (>= 0)")
            radius = d * reader.state.units / 2
        elif d is not None and (d != int(d) or d < 0):
            raise LineError(block.text("D"), "D must be a tool number (0, 1, 2, ...)")
        elif d == 0:
            radius = 0.0  # D0: no compensation
        elif d is not None and int(d) in reader.tool_table:
            radius = reader.tool_table[int(d)] / 2
        elif reader.tool_radius is not None:
            radius = reader.tool_radius
        else:
            tool = f"tool {int(d)} (word '{block.text('D')}')" if d is not None else "the tool"
            raise LineError(
                word.text,
                f"cutter compensation needs the radius of {tool}: give --tool-radius R (in) "
                f"or --tool-table FILE"
                + (f" with a line 'T{int(d)} D<diameter>'" if d is not None else ""),
            )
        normal = (*reader.state.position, reader.state.z)[PLANE_AXES[plane][2]]
        reader.comp = Compensation(side, radius, len(reader.moves), plane=plane, normal=normal)

    return handler


def _compensation_off(reader: ReaderState, block: Block, word: Word) -> None:
    """G40: the next move (on this line or after) goes from the compensated point to its
    programmed end, then compensation is off."""
    if reader.comp is not None and reader.comp.exit_at is None:
        reader.comp.exit_at = len(reader.moves)


def _projected(reader: ReaderState, comp: Compensation, moves: list[tuple[int, Segment]]):
    """The XY projection of moves in compensation's plane coordinates: lines as they
    are, arcs as chords within ``spline_tolerance``, each at the XY speed its share of
    the move's time gives (a chord with no XY motion holds), dwells kept; and the
    seconds to hold before the first piece."""
    a, b, n, _ = PLANE_AXES[comp.plane]
    out: list[tuple[int, Segment]] = []
    lead = 0.0

    def hold(seconds: float) -> float:
        if out:
            line, seg = out[-1]
            out[-1] = (line, dataclasses.replace(seg, dwell=seg.dwell + seconds))
            return 0.0
        return seconds

    for line, seg in moves:
        if isinstance(seg, Arc):
            angles = _arc_angles(
                seg.start_angle, seg.orient, seg.sweep, seg.radius, reader.spline_tolerance
            )
            theta = seg.start_angle + seg.orient * angles
            plane = np.column_stack(
                [
                    seg.center[0] + seg.radius * np.cos(theta),
                    seg.center[1] + seg.radius * np.sin(theta),
                ]
            )
            plane[0], plane[-1] = seg.start, seg.end
        else:
            plane = np.array([seg.start, seg.end])
        points = np.empty((len(plane), 3))
        points[:, a], points[:, b], points[:, n] = plane[:, 0], plane[:, 1], comp.normal
        steps = np.diff(points, axis=0)
        lengths = np.sqrt((steps**2).sum(axis=1))
        share = seg.motion_time * lengths / lengths.sum()
        for i in range(len(steps)):
            xy = math.hypot(steps[i, 0], steps[i, 1])
            if xy <= 1e-12:
                lead += hold(share[i])
                continue
            start = (float(points[i, 0]), float(points[i, 1]))
            stop = (float(points[i + 1, 0]), float(points[i + 1, 1]))
            piece = (
                dataclasses.replace(seg, start=start, end=stop, dwell=0.0)
                if seg.rapid
                else Line(start, stop, xy / share[i])
            )
            out.append((line, piece))
        lead += hold(seg.dwell)
    return out, lead


def compensate(reader: ReaderState, exit: bool) -> None:
    """Replace the moves read under cutter compensation (from the G41/G42 block on,
    with the move after G40 when ``exit``) by the tool-centre path."""
    comp, reader.comp = reader.comp, None
    end = comp.exit_at + 1 if exit else len(reader.moves)
    section = reader.moves[comp.start : end]
    if comp.radius == 0 or len(section) < (2 if exit else 1):
        # D0, radius 0, or nothing moved under compensation: the path as written
        offset = list(enumerate(seg for _, seg in section))
    else:
        try:
            offset = offset_path_with_sources(
                [seg for _, seg in section], comp.side, comp.radius, entry=True, exit=exit
            )
        except CompensationError as exc:
            line = section[exc.index][0]
            raise InputError(
                f"{reader.source}: line {line}: word '{comp.words[exc.index]}': "
                f"cutter compensation: {exc.reason}"
            ) from None
    moves = [(section[i][0], seg) for i, seg in offset]
    if comp.plane != 17:  # worked out in (Z, X): the XY command is its projection
        moves, lead = _projected(reader, comp, moves)
        if lead and comp.start > 0:
            line, seg = reader.moves[comp.start - 1]
            reader.moves[comp.start - 1] = (
                line,
                dataclasses.replace(seg, dwell=seg.dwell + lead),
            )
    reader.moves[comp.start : end] = moves
