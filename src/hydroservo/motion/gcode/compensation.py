"""Cutter radius compensation for the G-code interpreter: G40, G41/G42 D and G41.1/G42.1 D.

G41/G42 D take a tool number (its ``tool_table`` diameter, else ``tool_radius``), G41.1/
G42.1 D the diameter. The moves from the G41/G42 block through the one after G40 are
kept as written and replaced, when compensation ends, by the tool-centre path that
:mod:`hydroservo.motion.cutter_compensation` works out. In G18 the moves are kept in the XZ
plane's (Z, X) coordinates and the XY command is their projection; in G19 compensation is
refused (LinuxCNC compensates in XY and XZ only). :class:`CompensationMixin` holds the
:class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods for it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hydroservo.errors import InputError
from hydroservo.motion.contour import Arc, Line, Segment
from hydroservo.motion.cutter_compensation import CompensationError, offset_path_with_sources
from hydroservo.motion.gcode.curves import _arc_angles
from hydroservo.motion.gcode.moves import RAPID_SETTLE_TIME
from hydroservo.motion.gcode.state import MODAL_GROUPS, PLANE_AXES, PLANES, Handler
from hydroservo.motion.gcode.words import Block, LineError, Word

if TYPE_CHECKING:
    from hydroservo.motion.gcode.interpreter import Interpreter

__all__ = ["CompensationMixin"]


@dataclass
class _Compensation:
    """Cutter compensation while it is on: its side and radius, where its moves start in
    ``Interpreter.moves``, the word to name for each of them, and where G40 was read."""

    side: str
    radius: float
    start: int
    words: list[str] = field(default_factory=list)
    exit_at: int | None = None  # index in moves of the move after G40, once G40 is read
    plane: int = 17  # 18: the moves are kept in the XZ plane's (Z, X) until offset
    normal: float = 0.0  # the coordinate along the plane's normal (Y in G18), in

    def note(self, block: Block, count: int) -> None:
        """Name the block's ``count`` new moves by its motion word (or first axis word)."""
        motion = [w.text for w in block.g_codes if MODAL_GROUPS.get(w.value) == "motion"]
        word = motion[0] if motion else block.first("XYZIJR") if block.has("XYZIJR") else "G"
        self.words.extend([word] * count)


def _compensation_on(side: str) -> Handler:
    """G41/G42 D (tool number, its diameter from the tool table, else ``tool_radius``) and
    G41.1/G42.1 D (the diameter itself, in program units): compensation from this block's
    move on."""

    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        if interp.compensating:
            raise LineError(word.text, "cutter compensation is already on: give G40 first")
        if interp.comp is not None:  # G40 given, no move since: it ends here
            interp.compensate(exit=False)
            joined = interp.moves[-1][1].end if interp.moves else interp.state.position
            if joined != interp.state.position:  # from the compensated point back on the path
                speed = interp.feed_speed(block, word.text)
                interp.moves.append((block.number, Line(joined, interp.state.position, speed)))
        plane = interp.state.plane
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
            radius = d * interp.state.units / 2
        elif d is not None and (d != int(d) or d < 0):
            raise LineError(block.text("D"), "D must be a tool number (0, 1, 2, ...)")
        elif d == 0:
            radius = 0.0  # D0: no compensation
        elif d is not None and int(d) in interp.tool_table:
            radius = interp.tool_table[int(d)] / 2
        elif interp.tool_radius is not None:
            radius = interp.tool_radius
        else:
            tool = f"tool {int(d)} (word '{block.text('D')}')" if d is not None else "the tool"
            raise LineError(
                word.text,
                f"cutter compensation needs the radius of {tool}: give --tool-radius R (in) "
                f"or --tool-table FILE"
                + (f" with a line 'T{int(d)} D<diameter>'" if d is not None else ""),
            )
        normal = (*interp.state.position, interp.state.z)[PLANE_AXES[plane][2]]
        interp.comp = _Compensation(side, radius, len(interp.moves), plane=plane, normal=normal)

    return handler


def _compensation_off(interp: Interpreter, block: Block, word: Word) -> None:
    """G40: the next move (on this line or after) goes from the compensated point to its
    programmed end, then compensation is off."""
    if interp.comp is not None and interp.comp.exit_at is None:
        interp.comp.exit_at = len(interp.moves)


class CompensationMixin:
    """The :class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods for cutter
    compensation (its ``comp``, the compensation on, and its ``moves``)."""

    @property
    def compensating(self) -> bool:
        """Cutter compensation is on (G41/G42 read, no G40 since)."""
        return self.comp is not None and self.comp.exit_at is None

    def plane_move(self, block: Block, end: tuple[float, float], z: float, rapid: bool) -> None:
        """A straight move under cutter compensation in the XZ plane, kept as a line in
        its (Z, X) coordinates until the compensation is worked out."""
        comp, state = self.comp, self.state
        a, b, n, _ = PLANE_AXES[comp.plane]
        start3, end3 = (*state.position, state.z), (*end, z)
        if end3[n] != start3[n]:
            raise LineError(
                block.first("XYZ") if block.has("XYZ") else "G",
                f"a move along {'XYZ'[n]} with cutter compensation in the "
                f"{PLANES[comp.plane]} plane on",
            )
        ps, pe = (start3[a], start3[b]), (end3[a], end3[b])
        if ps == pe:
            return
        if rapid:
            seg = Line(
                ps,
                pe,
                self.rapid_speed,
                rapid=True,
                dwell=RAPID_SETTLE_TIME,
                accel=self.rapid_accel,
            )
        else:
            length = math.dist(ps, pe)
            seg = Line(ps, pe, length / self.move_time(block, length))
        self.moves.append((block.number, seg))

    def projected(self, comp: _Compensation, moves: list[tuple[int, Segment]]):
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
                    seg.start_angle, seg.orient, seg.sweep, seg.radius, self.spline_tolerance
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

    def compensate(self, exit: bool) -> None:
        """Replace the moves read under cutter compensation (from the G41/G42 block on,
        with the move after G40 when ``exit``) by the tool-centre path."""
        comp, self.comp = self.comp, None
        end = comp.exit_at + 1 if exit else len(self.moves)
        section = self.moves[comp.start : end]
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
                    f"{self.source}: line {line}: word '{comp.words[exc.index]}': "
                    f"cutter compensation: {exc.reason}"
                ) from None
        moves = [(section[i][0], seg) for i, seg in offset]
        if comp.plane != 17:  # worked out in (Z, X): the XY command is its projection
            moves, lead = self.projected(comp, moves)
            if lead and comp.start > 0:
                line, seg = self.moves[comp.start - 1]
                self.moves[comp.start - 1] = (
                    line,
                    dataclasses.replace(seg, dwell=seg.dwell + lead),
                )
        self.moves[comp.start : end] = moves
