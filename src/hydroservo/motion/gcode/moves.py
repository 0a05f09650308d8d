"""Straight moves for the G-code reader: where a move ends, how long it takes, and
the rapid, linear, probe, spindle-synchronized and canned-cycle motions.

Functions of the reader's state (:class:`hydroservo.motion.gcode.state.ReaderState`)
for a block's end point (distance mode, units, work offsets G54-G59.3 G92 G43.1, G53, G7
diameters, LinuxCNC polar words ``@`` ``^``), its time in the feed mode (G93 inverse time,
G94, G95 per revolution x S) and the segments it adds. Rapid moves are not contoured: they
join the passes from rest to rest (default 120 in/min with 5 in/s^2, see
``DEFAULT_RAPID_ACCEL``), the command then holds 0.2 s for the servos to settle, and the
path error is not counted on them. A move along Z alone (at the feed, or rapid) holds the
XY command for its time; under cutter compensation in G18 a straight move is kept in the
XZ plane's coordinates (:func:`plane_move`). Canned cycles (G73, G74, G81-G89) are XY
rapids between holes, with the command holding while Z drills. Probing along Z holds the
XY command; in X or Y it is refused (its end is found on the machine).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydroservo.motion.gcode.state import PLANE_AXES, PLANES, ReaderState
from hydroservo.motion.gcode.words import Block, LineError
from hydroservo.motion.segments import MAX_COORDINATE, Line

__all__ = [
    "offset",
    "offset_z",
    "end_z",
    "program_point",
    "end_point",
    "feed_speed",
    "move_time",
    "trace",
    "hold",
    "mark_path_mode",
    "rapid_to",
    "plane_move",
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


def offset(reader: ReaderState) -> tuple[float, float]:
    """The work offset, in: the coordinate system's (G54-G59.3, parameters #5221...
    in inches, 0 unless set) plus the G92 offset (#5211, #5212) and the G43.1 tool
    offset; none on a G53 line."""
    if reader.machine_coordinates:
        return (0.0, 0.0)
    base = 5201 + 20 * reader.state.coordinate_system
    get = reader.params.get
    tx, ty = reader.state.tool_offset
    return (get(base) + get(5211) + tx, get(base + 1) + get(5212) + ty)


def offset_z(reader: ReaderState) -> float:
    """The work offset of Z, in (G54-G59.3 and G92; none on a G53 line)."""
    if reader.machine_coordinates:
        return 0.0
    return reader.params.get(5203 + 20 * reader.state.coordinate_system) + reader.params.get(5213)


def end_z(reader: ReaderState, block: Block) -> float:
    """The Z end point of the block's move, in (machine coordinates)."""
    state = reader.state
    if "Z" not in block.values:
        return state.z
    z = block.value("Z") * state.units
    return z + offset_z(reader) if state.absolute or reader.machine_coordinates else state.z + z


def program_point(reader: ReaderState) -> tuple[float, float]:
    """The current XY point in program units of the current coordinate system."""
    ox, oy = offset(reader)
    x, y = reader.state.position
    return ((x - ox) / reader.state.units, (y - oy) / reader.state.units)


def polar(reader: ReaderState, block: Block) -> tuple[float, float]:
    """LinuxCNC's polar end point (``@`` radius, ``^`` angle in degrees), in program
    units: about the origin in G90, the radius and angle added to the current point's
    in G91."""
    if block.has("XY"):
        raise LineError(block.first("@^"), "cannot give X or Y words with polar coordinates")
    if reader.machine_coordinates:
        raise LineError(block.first("@^"), "cannot use polar coordinates with G53")
    x, y = program_point(reader)
    if reader.state.absolute:
        radius = block.value("@", math.hypot(x, y))
        if "^" in block.values:
            angle = math.radians(block.value("^"))
        elif x == 0 and y == 0:
            raise LineError(block.text("@"), "give the angle (^) of a polar point at the origin")
        else:
            angle = math.atan2(y, x)
    else:
        if x == 0 and y == 0:
            raise LineError(block.first("@^"), "G91 polar motion is indeterminate at the origin")
        radius = math.hypot(x, y) + block.value("@", 0.0)
        angle = math.atan2(y, x) + math.radians(block.value("^", 0.0))
    return (radius * math.cos(angle), radius * math.sin(angle))


def end_point(reader: ReaderState, block: Block) -> tuple[float, float]:
    """The XY end point of the block's move, in (distance mode, units, work offsets,
    G53, G7 diameters and polar coordinates applied)."""
    state, position = reader.state, reader.state.position
    x_scale = 0.5 if state.diameter_mode else 1.0
    if block.has("@^"):
        px, py = polar(reader, block)
        ox, oy = offset(reader)
        end = (px * state.units + ox, py * state.units + oy)
    elif state.absolute or reader.machine_coordinates:
        x, y = block.value("X"), block.value("Y")
        ox, oy = offset(reader)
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


def feed_speed(reader: ReaderState, block: Block, word: str) -> float:
    """The feed along the path, in/s, in G94 (F) or G95 (F per revolution times S)."""
    state = reader.state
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


def move_time(reader: ReaderState, block: Block, length: float) -> float:
    """Seconds a feed move of ``length`` (in, along X, Y and Z) takes in the feed mode:
    G93 inverse time (the line's own F: moves per minute), G94, G95."""
    word = f"G{reader.state.motion}"
    if reader.state.feed_mode == 93:
        if "F" not in block.values:
            raise LineError(word, "inverse-time feed (G93): every feed move needs its own F word")
        return 60.0 / block.value("F")
    return length / feed_speed(reader, block, word)


def trace(reader: ReaderState, block: Block, points: np.ndarray, seconds: float) -> None:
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
            hold(reader, share[i])
            continue
        start = (float(points[i, 0]), float(points[i, 1]))
        end = (float(points[i + 1, 0]), float(points[i + 1, 1]))
        reader.moves.append((block.number, Line(start, end, float(xy[i] / share[i]))))


def hold(reader: ReaderState, seconds: float) -> None:
    """The command holds still ``seconds`` where it is (a dwell on the last move, which
    then ends in an exact stop, as a CNC stops the motion for any dwell, G4 P0 too;
    before the first move the tool is only being positioned)."""
    reader.held_seconds += seconds
    if reader.moves:
        line, seg = reader.moves[-1]
        held = dataclasses.replace(seg, dwell=seg.dwell + seconds, exact_stop=True)
        reader.moves[-1] = (line, held)


def mark_path_mode(reader: ReaderState, first: int) -> None:
    """Give the feed moves from ``first`` on the program's path mode (G61 exact stop,
    G64 P blend tolerance), which the planner follows at their ends."""
    state = reader.state
    for i in range(first, len(reader.moves)):
        line, seg = reader.moves[i]
        if not seg.rapid:
            reader.moves[i] = (
                line,
                dataclasses.replace(
                    seg, blend_tolerance=state.blend_tolerance, exact_stop=state.exact_stop
                ),
            )


def rapid_to(reader: ReaderState, block: Block, end: tuple[float, float]) -> None:
    """A rapid to ``end``, which becomes the current point (G28, G30)."""
    _rapid(reader, block, end)
    reader.state.position = end


def plane_move(
    reader: ReaderState, block: Block, end: tuple[float, float], z: float, rapid: bool
) -> None:
    """A straight move under cutter compensation in the XZ plane, kept as a line in
    its (Z, X) coordinates until the compensation is worked out."""
    comp, state = reader.comp, reader.state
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
            reader.rapid_speed,
            rapid=True,
            dwell=RAPID_SETTLE_TIME,
            accel=reader.rapid_accel,
        )
    else:
        length = math.dist(ps, pe)
        seg = Line(ps, pe, length / move_time(reader, block, length))
    reader.moves.append((block.number, seg))


def _rapid(
    reader: ReaderState, block: Block, end: tuple[float, float], z: float | None = None
) -> None:
    if reader.comp is not None and reader.comp.plane != 17:
        plane_move(reader, block, end, reader.state.z if z is None else z, rapid=True)
        return
    start = reader.state.position
    if end != start:
        reader.moves.append(
            (
                block.number,
                Line(
                    start,
                    end,
                    reader.rapid_speed,
                    rapid=True,
                    dwell=RAPID_SETTLE_TIME,
                    accel=reader.rapid_accel,
                ),
            )
        )
    elif z is not None and z != reader.state.z:  # along Z alone: the XY command holds
        along_z = Line((0.0, 0.0), (abs(z - reader.state.z), 0.0), reader.rapid_speed)
        hold(reader, dataclasses.replace(along_z, accel=reader.rapid_accel).motion_time)


def _linear(reader: ReaderState, block: Block, end: tuple[float, float], z: float) -> None:
    """G1: at the feed along X, Y and Z together (the XY speed is the feed's XY share)."""
    if reader.comp is not None and reader.comp.plane != 17:
        plane_move(reader, block, end, z, rapid=False)
        return
    start = reader.state.position
    xy = math.dist(start, end)
    dz = z - reader.state.z
    seconds = move_time(reader, block, math.hypot(xy, dz)) if xy or dz else 0.0
    if xy:
        reader.moves.append((block.number, Line(start, end, xy / seconds)))
    elif block.has("Z"):  # along Z alone: the XY command holds while Z moves
        reader.z_only.append((block.number, block.text("Z")))
        hold(reader, seconds)


def _probe(reader: ReaderState, block: Block, end: tuple[float, float], z: float) -> None:
    """G38.2-G38.5 (LinuxCNC) and G31 (Fanuc, Mach3) along Z alone (a tool-length or
    surface probe): the XY command holds
    where it is, as for any Z-only move; the probe's result #5061-#5063 reads as the move's
    target (where a CNC finds the work is known only on the machine), #5070 as 1 (found).
    In X or Y the path after the probe is unknown: refused."""
    state = reader.state
    if end != state.position:
        raise LineError(f"G{state.motion:g}", PROBE_REFUSAL)
    x, y = program_point(reader)
    found = (x, y, (z - offset_z(reader)) / state.units)
    for number, value in zip((5061, 5062, 5063), found):
        reader.params.set(number, value)
    reader.params.set(5070, 1.0)
    if state.motion == 31:  # Mach3 keeps G31's trip point in #2000-#2002
        for number, value in zip((2000, 2001, 2002), found):
            reader.params.set(number, value)
    if not reader.probe_noticed:
        reader.probe_noticed = True
        reader.notice(
            f"{reader.source}: line {block.number}: word 'G{state.motion:g}': probe moves "
            f"along Z: the XY command holds (for as long as the probe takes: not in the "
            f"timing); the probe's result (#5061-#5063) is taken as the target"
        )


def _spindle_synchronized(
    reader: ReaderState, block: Block, end: tuple[float, float], z: float
) -> tuple[float, float] | None:
    """G33 (spindle-synchronized move: the pitch K per revolution, so the feed is K times
    the spindle speed) and G33.1 (rigid tapping along Z: down and back at that feed; the XY
    command holds, and the move ends where it started: that point is returned)."""
    state = reader.state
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
        hold(reader, 2.0 * abs(dz) / speed)
        return start
    if xy:
        seconds = math.hypot(xy, dz) / speed
        reader.moves.append((block.number, Line(start, end, xy / seconds)))
    elif dz:
        reader.z_only.append((block.number, block.text("Z")))
        hold(reader, abs(dz) / speed)
    return None


def _cycle(reader: ReaderState, block: Block, end: tuple[float, float]) -> tuple[float, float]:
    """A canned cycle (G73, G74, G81-G89): at each hole a rapid in XY, then the command holds
    while Z drills: the plunge from R to Z at the feed, the P dwell (G82, G86, G88, G89),
    the retract at the rapid speed (pecks and the G98 rise above R are not timed); Z ends
    at R (G99) or at the higher of R and the Z it started from (G98).
    L repeats: in G91 at L holes each one increment further, in G90 at the same hole."""
    state = reader.state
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
    dwell += move_time(reader, block, depth) + depth / reader.rapid_speed
    r_level = words["R"] * state.units + (offset_z(reader) if state.absolute else state.z)
    retract = r_level if state.retract_to_r else max(state.z, r_level)
    point = state.position
    for _ in range(int(repeats)):
        if state.absolute:
            target = end
        else:
            target = (point[0] + step[0], point[1] + step[1])
            if max(abs(target[0]), abs(target[1])) > MAX_COORDINATE:
                raise LineError(block.first("XYL"), f"hole beyond +-{MAX_COORDINATE:g} in")
        _rapid(reader, block, target)
        state.position = point = target
        hold(reader, dwell)
    if repeats:
        state.z = retract
    return point
