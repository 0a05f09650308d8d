"""Straight moves for the G-code interpreter: where a move ends, how long it takes, and
the rapid, linear, probe, spindle-synchronized and canned-cycle motions.

:class:`MotionMixin` holds the :class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods
for a block's end point (distance mode, units, work offsets G54-G59.3 G92 G43.1, G53, G7
diameters, LinuxCNC polar words ``@`` ``^``), its time in the feed mode (G93 inverse time,
G94, G95 per revolution x S) and the segments it adds. Rapid moves are not contoured: they
join the passes from rest to rest (default 120 in/min with 5 in/s^2, see
``DEFAULT_RAPID_ACCEL``), the command then holds 0.2 s for the servos to settle, and the
path error is not counted on them. A move along Z alone (at the feed, or rapid) holds the
XY command for its time. Canned cycles (G73, G74, G81-G89) are XY rapids between holes, with the
command holding while Z drills. Probing along Z holds the XY command; in X or Y it is
refused (its end is found on the machine).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from hydroservo.motion.contour import MAX_COORDINATE, Line
from hydroservo.motion.gcode.words import Block, LineError

if TYPE_CHECKING:
    from hydroservo.motion.gcode.interpreter import Interpreter

__all__ = [
    "MotionMixin",
    "DEFAULT_RAPID_IN_PER_MIN",
    "DEFAULT_RAPID_ACCEL",
    "RAPID_SETTLE_TIME",
    "PROBE_REFUSAL",
    "DWELL_CYCLES",
]

# Rapids go from rest to rest with a trapezoidal speed profile. Measured on two passes
# joined by a 0.1 in rapid: as a velocity step, design B (high valve gain) falls into a
# flow-limited limit cycle from 48 in/min up; with the acceleration limited to 5 in/s^2 both
# designs A and B take rapids of 24-240 in/min cleanly (max |e_p| 0.09 / 0.36 mil); at
# 20 in/s^2 and 120 in/min design B falls into the limit cycle again.
DEFAULT_RAPID_IN_PER_MIN = 120.0
DEFAULT_RAPID_ACCEL = 5.0  # in/s^2
RAPID_SETTLE_TIME = 0.2  # s the command holds at the end of a rapid before cutting on
# A probe move in X or Y is refused (along Z the XY command holds: ``_probe``).
PROBE_REFUSAL = (
    "a probing move in X or Y ends where the probe touches the work, which only the machine "
    "finds out as it runs: the path from here on is not known before"
)
DWELL_CYCLES = (82, 86, 88, 89)  # the cycles that dwell P seconds at the hole's bottom


class MotionMixin:
    """The :class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods for a move's end
    point, its time in the feed mode, and the segments and holds it adds to ``moves``."""

    def offset(self) -> tuple[float, float]:
        """The work offset, in: the coordinate system's (G54-G59.3, parameters #5221...
        in inches, 0 unless set) plus the G92 offset (#5211, #5212) and the G43.1 tool
        offset; none on a G53 line."""
        if self.machine_coordinates:
            return (0.0, 0.0)
        base = 5201 + 20 * self.state.coordinate_system
        get = self.params.get
        tx, ty = self.state.tool_offset
        return (get(base) + get(5211) + tx, get(base + 1) + get(5212) + ty)

    def offset_z(self) -> float:
        """The work offset of Z, in (G54-G59.3 and G92; none on a G53 line)."""
        if self.machine_coordinates:
            return 0.0
        return self.params.get(5203 + 20 * self.state.coordinate_system) + self.params.get(5213)

    def end_z(self, block: Block) -> float:
        """The Z end point of the block's move, in (machine coordinates)."""
        state = self.state
        if "Z" not in block.values:
            return state.z
        z = block.value("Z") * state.units
        return z + self.offset_z() if state.absolute or self.machine_coordinates else state.z + z

    def program_point(self) -> tuple[float, float]:
        """The current XY point in program units of the current coordinate system."""
        ox, oy = self.offset()
        x, y = self.state.position
        return ((x - ox) / self.state.units, (y - oy) / self.state.units)

    def polar(self, block: Block) -> tuple[float, float]:
        """LinuxCNC's polar end point (``@`` radius, ``^`` angle in degrees), in program
        units: about the origin in G90, the radius and angle added to the current point's
        in G91."""
        if block.has("XY"):
            raise LineError(block.first("@^"), "cannot give X or Y words with polar coordinates")
        if self.machine_coordinates:
            raise LineError(block.first("@^"), "cannot use polar coordinates with G53")
        x, y = self.program_point()
        if self.state.absolute:
            radius = block.value("@", math.hypot(x, y))
            if "^" in block.values:
                angle = math.radians(block.value("^"))
            elif x == 0 and y == 0:
                raise LineError(
                    block.text("@"), "give the angle (^) of a polar point at the origin"
                )
            else:
                angle = math.atan2(y, x)
        else:
            if x == 0 and y == 0:
                raise LineError(
                    block.first("@^"), "G91 polar motion is indeterminate at the origin"
                )
            radius = math.hypot(x, y) + block.value("@", 0.0)
            angle = math.atan2(y, x) + math.radians(block.value("^", 0.0))
        return (radius * math.cos(angle), radius * math.sin(angle))

    def end_point(self, block: Block) -> tuple[float, float]:
        """The XY end point of the block's move, in (distance mode, units, work offsets,
        G53, G7 diameters and polar coordinates applied)."""
        state, position = self.state, self.state.position
        x_scale = 0.5 if state.diameter_mode else 1.0
        if block.has("@^"):
            px, py = self.polar(block)
            ox, oy = self.offset()
            end = (px * state.units + ox, py * state.units + oy)
        elif state.absolute or self.machine_coordinates:
            x, y = block.value("X"), block.value("Y")
            ox, oy = self.offset()
            end = (
                position[0] if x is None else x * x_scale * state.units + ox,
                position[1] if y is None else y * state.units + oy,
            )
        else:
            end = (
                position[0] + block.value("X", 0.0) * x_scale * state.units,
                position[1] + block.value("Y", 0.0) * state.units,
            )
        far = max(abs(end[0]), abs(end[1]))
        if far > MAX_COORDINATE:
            axis = "X" if abs(end[0]) == far else "Y"
            raise LineError(
                block.first(axis + "@^"),
                f"end point {far:.6g} in from the origin is "
                f"beyond +-{MAX_COORDINATE:g} in (the path error could not "
                f"be resolved)",
            )
        return end

    def feed_speed(self, block: Block, word: str) -> float:
        """The feed along the path, in/s, in G94 (F) or G95 (F per revolution times S)."""
        state = self.state
        if state.feed_mode == 95:
            if state.feed_per_rev is None:
                raise LineError(word, "feed per revolution (G95) without an F word")
            if state.css:
                raise LineError(
                    word,
                    "feed per revolution (G95) with constant surface speed (G96): the spindle "
                    "speed follows the X radius, so the feed is not known in XY",
                )
            if state.spindle <= 0:
                raise LineError(word, "feed per revolution (G95) with the spindle speed S 0")
            return state.feed_per_rev * state.spindle / 60.0
        if state.feed is None:
            raise LineError(word, "feed move without a feed rate: give an F word first")
        return state.feed

    def move_time(self, block: Block, length: float) -> float:
        """Seconds a feed move of ``length`` (in, along X, Y and Z) takes in the feed mode:
        G93 inverse time (the line's own F: moves per minute), G94, G95."""
        word = f"G{self.state.motion}"
        if self.state.feed_mode == 93:
            if "F" not in block.values:
                raise LineError(
                    word, "inverse-time feed (G93): every feed move needs its own F word"
                )
            return 60.0 / block.value("F")
        return length / self.feed_speed(block, word)

    def trace(self, block: Block, points: np.ndarray, seconds: float) -> None:
        """A feed move along the polyline ``points`` ((n, 3): x, y, z in) taking ``seconds``:
        its XY chords at the speed each one's share of the time gives (time shared by 3-D
        length); a chord that does not move in XY holds the command for its time."""
        steps = np.diff(points, axis=0)
        lengths = np.sqrt((steps**2).sum(axis=1))
        total = lengths.sum()
        if total <= 0:
            return
        share = seconds * lengths / total
        xy = np.hypot(steps[:, 0], steps[:, 1])
        for i in range(len(steps)):
            if xy[i] <= 1e-12:
                self.hold(share[i])
                continue
            start = (float(points[i, 0]), float(points[i, 1]))
            end = (float(points[i + 1, 0]), float(points[i + 1, 1]))
            self.moves.append((block.number, Line(start, end, float(xy[i] / share[i]))))

    def hold(self, seconds: float) -> None:
        """The command holds still ``seconds`` where it is (a dwell on the last move;
        before the first move the tool is only being positioned)."""
        self.held_seconds += seconds
        if self.moves and seconds > 0:
            line, seg = self.moves[-1]
            self.moves[-1] = (line, dataclasses.replace(seg, dwell=seg.dwell + seconds))

    def mark_path_mode(self, first: int) -> None:
        """Give the feed moves from ``first`` on the program's path mode (G61 exact stop,
        G64 P blend tolerance), which the planner follows at their ends."""
        state = self.state
        for i in range(first, len(self.moves)):
            line, seg = self.moves[i]
            if not seg.rapid:
                self.moves[i] = (
                    line,
                    dataclasses.replace(
                        seg, blend_tolerance=state.blend_tolerance, exact_stop=state.exact_stop
                    ),
                )

    def rapid_to(self, block: Block, end: tuple[float, float]) -> None:
        _rapid(self, block, end)
        self.state.position = end


def _rapid(
    interp: Interpreter, block: Block, end: tuple[float, float], z: float | None = None
) -> None:
    if interp.comp is not None and interp.comp.plane != 17:
        interp.plane_move(block, end, interp.state.z if z is None else z, rapid=True)
        return
    start = interp.state.position
    if end != start:
        interp.moves.append(
            (
                block.number,
                Line(
                    start,
                    end,
                    interp.rapid_speed,
                    rapid=True,
                    dwell=RAPID_SETTLE_TIME,
                    accel=interp.rapid_accel,
                ),
            )
        )
    elif z is not None and z != interp.state.z:  # along Z alone: the XY command holds
        along_z = Line((0.0, 0.0), (abs(z - interp.state.z), 0.0), interp.rapid_speed)
        interp.hold(dataclasses.replace(along_z, accel=interp.rapid_accel).motion_time)


def _linear(interp: Interpreter, block: Block, end: tuple[float, float], z: float) -> None:
    """G1: at the feed along X, Y and Z together (the XY speed is the feed's XY share)."""
    if interp.comp is not None and interp.comp.plane != 17:
        interp.plane_move(block, end, z, rapid=False)
        return
    start = interp.state.position
    xy = math.dist(start, end)
    dz = z - interp.state.z
    seconds = interp.move_time(block, math.hypot(xy, dz)) if xy or dz else 0.0
    if xy:
        interp.moves.append((block.number, Line(start, end, xy / seconds)))
    elif block.has("Z"):  # along Z alone: the XY command holds while Z moves
        interp.z_only.append((block.number, block.text("Z")))
        interp.hold(seconds)


def _probe(interp: Interpreter, block: Block, end: tuple[float, float], z: float) -> None:
    """G38.2-G38.5 (LinuxCNC) and G31 (Fanuc, Mach3) along Z alone (a tool-length or
    surface probe): the XY command holds
    where it is, as for any Z-only move; the probe's result #5061-#5063 reads as the move's
    target (where a CNC finds the work is known only on the machine), #5070 as 1 (found).
    In X or Y the path after the probe is unknown: refused."""
    state = interp.state
    if end != state.position:
        raise LineError(f"G{state.motion:g}", PROBE_REFUSAL)
    x, y = interp.program_point()
    found = (x, y, (z - interp.offset_z()) / state.units)
    for number, value in zip((5061, 5062, 5063), found):
        interp.params.set(number, value)
    interp.params.set(5070, 1.0)
    if state.motion == 31:  # Mach3 keeps G31's trip point in #2000-#2002
        for number, value in zip((2000, 2001, 2002), found):
            interp.params.set(number, value)
    if not interp.probe_noticed:
        interp.probe_noticed = True
        interp.notice(
            f"{interp.source}: line {block.number}: word 'G{state.motion:g}': probe moves "
            f"along Z: the XY command holds (for as long as the probe takes: not in the "
            f"timing); the probe's result (#5061-#5063) is taken as the target"
        )


def _spindle_synchronized(
    interp: Interpreter, block: Block, end: tuple[float, float], z: float
) -> tuple[float, float] | None:
    """G33 (spindle-synchronized move: the pitch K per revolution, so the feed is K times
    the spindle speed) and G33.1 (rigid tapping along Z: down and back at that feed; the XY
    command holds, and the move ends where it started: that point is returned)."""
    state = interp.state
    word = f"G{state.motion:g}"
    if "K" not in block.values or block.value("K") <= 0:
        raise LineError(word, f"{word} needs a K word: the distance per revolution (> 0)")
    if state.css:
        raise LineError(
            word,
            f"{word} with constant surface speed (G96): the spindle speed follows the X "
            f"radius, so the feed is not known in XY; give G97 S first",
        )
    if state.spindle <= 0:
        raise LineError(word, f"{word} needs the spindle turning: give an S word (rev/min)")
    speed = block.value("K") * state.units * state.spindle / 60.0
    start = state.position
    xy, dz = math.dist(start, end), z - state.z
    if state.motion == 33.1:
        if xy:
            raise LineError(block.first("XY"), "rigid tapping (G33.1) moves along Z only")
        interp.hold(2.0 * abs(dz) / speed)
        return start
    if xy:
        seconds = math.hypot(xy, dz) / speed
        interp.moves.append((block.number, Line(start, end, xy / seconds)))
    elif dz:
        interp.z_only.append((block.number, block.text("Z")))
        interp.hold(abs(dz) / speed)
    return None


def _cycle(interp: Interpreter, block: Block, end: tuple[float, float]) -> tuple[float, float]:
    """A canned cycle (G73, G74, G81-G89): at each hole a rapid in XY, then the command holds
    while Z drills: the plunge from R to Z at the feed, the P dwell (G82, G86, G88, G89),
    the retract at the rapid speed (pecks and the G98 rise above R are not timed); Z ends
    at R (G99) or at the higher of R and the Z it started from (G98).
    L repeats: in G91 at L holes each one increment further, in G90 at the same hole."""
    state = interp.state
    for letter in "PQRZL":
        if letter in block.values:
            state.cycle_words[letter] = block.value(letter)
    words = state.cycle_words
    if "R" not in words or "Z" not in words:
        raise LineError(f"G{state.motion}", "a canned cycle needs its R and Z words")
    word = f"G{state.motion}"
    if state.feed_mode != 93 and state.feed is None and state.feed_per_rev is None:
        raise LineError(word, "a canned cycle without a feed rate: give an F word first")
    depth = (abs(words["R"] - words["Z"]) if state.absolute else abs(words["Z"])) * state.units
    repeats = block.value("L", 1.0)
    if repeats != int(repeats) or repeats < 0:
        raise LineError(block.text("L"), "L must be a whole number of repeats")
    step = (end[0] - state.position[0], end[1] - state.position[1])
    dwell = max(words.get("P", 0.0), 0.0) if state.motion in DWELL_CYCLES else 0.0
    dwell += interp.move_time(block, depth) + depth / interp.rapid_speed
    r_level = words["R"] * state.units + (interp.offset_z() if state.absolute else state.z)
    retract = r_level if state.retract_to_r else max(state.z, r_level)
    point = state.position
    for _ in range(int(repeats)):
        if state.absolute:
            target = end
        else:
            target = (point[0] + step[0], point[1] + step[1])
            if max(abs(target[0]), abs(target[1])) > MAX_COORDINATE:
                raise LineError(block.first("XYL"), f"hole beyond +-{MAX_COORDINATE:g} in")
        _rapid(interp, block, target)
        state.position = point = target
        interp.hold(dwell)
    if repeats:
        state.z = retract
    return point
