"""The G-code interpreter's code tables and the handlers of the codes that set modes.

``G_CODES`` and ``M_CODES`` map each supported code to its handler (a function of the
reader's state, :class:`hydroservo.motion.gcode.state.ReaderState`, the block and the
word), ``MOTIONS`` each motion mode to its motion (the reader's state, the block and the
end point; it may return the final point).
:class:`hydroservo.motion.gcode.interpreter.Interpreter` takes them as its class tables: a new code
is a handler and a table entry. The handlers here set the modal state (motion mode, plane, feed
mode, units, distance modes, path mode, coordinate system, tool offset), or act on the
current point and the parameters: G4 (a hold), G10 L2/L20 and G92-G92.3 (offsets), G28/G30
(rapids to the stored point) and G28.1/G30.1, G53, G80, M2/M30. The motion modes' motions
are in :mod:`hydroservo.motion.gcode.moves` and :mod:`hydroservo.motion.gcode.curves`, cutter
compensation in :mod:`hydroservo.motion.gcode.compensation`, M98/M99 in
:mod:`hydroservo.motion.gcode.flow`.
"""

from __future__ import annotations

from hydroservo.motion.gcode.compensation import _compensation_off, _compensation_on
from hydroservo.motion.gcode.curves import _arc, _end_nurbs, _spline
from hydroservo.motion.gcode.flow import _call_m98, _return_m99
from hydroservo.motion.gcode.moves import (
    _cycle,
    _linear,
    _probe,
    _rapid,
    _spindle_synchronized,
    end_point,
    hold,
    rapid_to,
)
from hydroservo.motion.gcode.state import (
    CANNED_CYCLES,
    COORDINATE_SYSTEMS,
    MM,
    MODAL_GROUPS,
    PLANES,
    PROBES,
    SPLINES,
    Handler,
    Motion,
    ReaderState,
)
from hydroservo.motion.gcode.words import Block, LineError, Word

__all__ = ["G_CODES", "M_CODES", "MOTIONS"]


def _set_motion(reader: ReaderState, block: Block, word: Word) -> None:
    spline = reader.spline
    if spline is not None and word.code != spline["code"]:
        line = reader.lines[spline["at"]][0]
        raise LineError(
            word.text, f"the NURBS curve begun at line {line} (G{spline['code']:g}) is not finished"
        )
    if word.code != 5:
        reader.spline_continuation = None
    reader.state.motion = word.code


def _set_plane(reader: ReaderState, block: Block, word: Word) -> None:
    comp = reader.comp
    if comp is not None and comp.exit_at is None and word.code != reader.state.plane:
        raise LineError(word.text, "cannot change the plane with cutter compensation on")
    reader.state.plane = word.code


def _set_feed_mode(reader: ReaderState, block: Block, word: Word) -> None:
    """G93 inverse time, G94 per minute, G95 per revolution (the F word is read anew)."""
    if word.code != reader.state.feed_mode:
        reader.state.feed = None
        reader.state.feed_per_rev = None
    reader.state.feed_mode = word.code


def _set_spindle_mode(reader: ReaderState, block: Block, word: Word) -> None:
    """G96 constant surface speed (S: surface speed, D: rev/min limit), G97 rev/min: no
    effect on the XY command except through G95 and G33 (refused in G96)."""
    reader.state.css = word.code == 96


def _set_diameter_mode(reader: ReaderState, block: Block, word: Word) -> None:
    """G7 (lathe diameter mode: X words are diameters), G8 (radius mode)."""
    reader.state.diameter_mode = word.code == 7


def _machine_coordinates(reader: ReaderState, block: Block, word: Word) -> None:
    """G53: this line's X Y Z are machine coordinates (no work or tool offsets)."""
    motions = [w.code for w in block.g_codes if MODAL_GROUPS.get(w.value) == "motion"]
    motion = motions[0] if motions else reader.state.motion
    if motion not in (0, 1):
        raise LineError(word.text, "G53 needs G0 or G1 in effect")
    if reader.compensating:
        raise LineError(word.text, "G53 with cutter compensation on: give G40 first")
    reader.machine_coordinates = True


def _tool_offset(reader: ReaderState, block: Block, word: Word) -> None:
    """G43.1 (the axis words are the tool offset: X and Y move the contour, Z does not
    matter in XY), G43/G43.2 (a tool-table length: Z only), G49 (offsets off)."""
    state = reader.state
    if word.code == 43.1:
        reader.axes_used = True
        if reader.comp is not None and block.has("XY"):
            raise LineError(word.text, "a tool offset in X/Y with cutter compensation on")
        state.tool_offset = tuple(
            block.value(letter) * state.units if letter in block.values else old
            for letter, old in zip("XY", state.tool_offset)
        )
    elif word.code in (43, 49):
        state.tool_offset = (0.0, 0.0)


def _path_mode(reader: ReaderState, block: Block, word: Word) -> None:
    """G61/G61.1 exact stop at every corner; G64 blending, within P (program units) when
    given, else the machine's tolerance. The planner follows it per move."""
    state = reader.state
    state.exact_stop = word.code != 64
    state.blend_tolerance = None
    if word.code == 64 and "P" in block.values:
        if block.value("P") < 0:
            raise LineError(block.text("P"), "G64 P (the blend tolerance) must not be negative")
        # P0: no tolerance given (LinuxCNC: as fast as possible), the machine's
        state.blend_tolerance = block.value("P") * state.units or None


def _cancel_cycle(reader: ReaderState, block: Block, word: Word) -> None:
    others = [w for w in block.g_codes if w is not word and MODAL_GROUPS.get(w.value) == "motion"]
    if any(w.value in CANNED_CYCLES for w in others):
        raise LineError(word.text, f"G80 cancels the canned cycle {others[0].text} on its line")
    if not others:
        reader.state.motion = None
    reader.state.cycle_words = {}


def _set_units(inches_per_unit: float) -> Handler:
    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        reader.state.units = inches_per_unit

    return handler


def _set_distance_mode(absolute: bool) -> Handler:
    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        reader.state.absolute = absolute

    return handler


def _set_arc_centre_mode(incremental: bool) -> Handler:
    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        reader.state.arc_centres_incremental = incremental

    return handler


def _set_coordinate_system(reader: ReaderState, block: Block, word: Word) -> None:
    reader.state.coordinate_system = COORDINATE_SYSTEMS[word.code]
    reader.params.set(5220, float(reader.state.coordinate_system))


def _no_effect(reader: ReaderState, block: Block, word: Word) -> None:
    """A code that does not change the XY command: the M codes without a handler of their
    own (stops, spindle, tool change, coolant and machine functions)."""


def _set_return_mode(reader: ReaderState, block: Block, word: Word) -> None:
    """G98/G99: the level a canned cycle ends at on Z (the start Z or R; R)."""
    reader.state.retract_to_r = word.code == 99


def _end_program(reader: ReaderState, block: Block, word: Word) -> None:
    reader.state.ended = True


def _dwell(reader: ReaderState, block: Block, word: Word) -> None:
    seconds = block.value("P")
    if seconds is None or seconds < 0:
        raise LineError(word.text, "a dwell needs a P word: the seconds to hold (P >= 0)")
    hold(reader, seconds)


def _axes_given(block: Block) -> list[int]:
    return [i for i, letter in enumerate("XY") if letter in block.values]


def _home(first: int) -> Handler:
    """G28/G30: a rapid (through the point the axis words give, if any) to the stored
    point (#5161/#5162, #5181/#5182; the origin unless set)."""

    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        if reader.compensating:
            raise LineError(word.text, f"{word.text} with cutter compensation on: give G40 first")
        reader.axes_used = True
        axes = _axes_given(block)
        if not (axes or block.has("Z") or block.other_axes):
            axes = [0, 1]  # no axis word: every axis goes to the stored point
        if block.has("XY"):
            rapid_to(reader, block, end_point(reader, block))
        target = list(reader.state.position)
        for i in axes:
            target[i] = reader.params.get(first + i)
        rapid_to(reader, block, (target[0], target[1]))

    return handler


def _store_home(first: int) -> Handler:
    def handler(reader: ReaderState, block: Block, word: Word) -> None:
        reader.axes_used = True
        for i in (0, 1):
            reader.params.set(first + i, reader.state.position[i])

    return handler


def _set_g92(reader: ReaderState, block: Block, word: Word) -> None:
    """G92: the current point reads as the X/Y words given (the other axis unchanged)."""
    reader.axes_used = True
    state = reader.state
    base = 5201 + 20 * state.coordinate_system
    current = (*state.position, state.z)
    for i, letter in enumerate("XYZ"):
        if letter in block.values:
            value = block.value(letter) * state.units
            reader.params.set(5211 + i, current[i] - reader.params.get(base + i) - value)


def _clear_g92(reader: ReaderState, block: Block, word: Word) -> None:
    reader.axes_used = True
    if word.code != 92.3:
        for number in (5211, 5212, 5213):
            reader.params.set(number, 0.0)


def _set_offsets(reader: ReaderState, block: Block, word: Word) -> None:
    """G10 L2 Pn X Y: coordinate system n's offset; G10 L20: so the current point reads
    X Y in it (P0: the current system)."""
    reader.axes_used = True
    state, params = reader.state, reader.params
    kind, number = block.value("L"), block.value("P", 0.0)
    if kind not in (2, 20):
        raise LineError(
            block.text("L") if "L" in block.values else word.text,
            "only G10 L2 and G10 L20 (work offsets) are supported",
        )
    if number != int(number) or not 0 <= number <= 9:
        raise LineError(block.text("P"), "G10 needs P0..P9 (the coordinate system)")
    system = int(number) or state.coordinate_system
    base = 5201 + 20 * system
    current = (*state.position, state.z)
    for i, letter in enumerate("XYZ"):
        if letter in block.values:
            value = block.value(letter) * state.units
            if kind == 20:
                value = current[i] - params.get(5211 + i) - value
            params.set(base + i, value)


G_CODES: dict[float, Handler] = {
    0: _set_motion,
    1: _set_motion,
    2: _set_motion,
    3: _set_motion,
    **dict.fromkeys(CANNED_CYCLES, _set_motion),
    80: _cancel_cycle,
    4: _dwell,
    10: _set_offsets,
    **dict.fromkeys(PLANES, _set_plane),
    **dict.fromkeys((33, 33.1, *PROBES, *SPLINES), _set_motion),
    5.3: _end_nurbs,
    7: _set_diameter_mode,
    8: _set_diameter_mode,
    53: _machine_coordinates,
    **dict.fromkeys((93, 94, 95), _set_feed_mode),
    **dict.fromkeys((96, 97), _set_spindle_mode),
    40: _compensation_off,
    41: _compensation_on("left"),
    42: _compensation_on("right"),
    41.1: _compensation_on("left"),
    42.1: _compensation_on("right"),
    **dict.fromkeys((43, 43.1, 43.2, 49), _tool_offset),
    **dict.fromkeys((61, 61.1, 64), _path_mode),
    98: _set_return_mode,
    99: _set_return_mode,
    20: _set_units(1.0),
    21: _set_units(MM),
    90: _set_distance_mode(True),
    91: _set_distance_mode(False),
    90.1: _set_arc_centre_mode(False),
    91.1: _set_arc_centre_mode(True),
    **dict.fromkeys(COORDINATE_SYSTEMS, _set_coordinate_system),
    28: _home(5161),
    30: _home(5181),
    28.1: _store_home(5161),
    30.1: _store_home(5181),
    92: _set_g92,
    92.1: _clear_g92,
    92.2: _clear_g92,
    92.3: _clear_g92,
}
M_CODES: dict[int, Handler] = {
    **dict.fromkeys(range(200), _no_effect),
    2: _end_program,
    30: _end_program,
    98: _call_m98,
    99: _return_m99,
}
MOTIONS: dict[float, Motion] = {
    0: _rapid,
    1: _linear,
    2: _arc,
    3: _arc,
    33: _spindle_synchronized,
    **dict.fromkeys(PROBES, _probe),
    33.1: _spindle_synchronized,
    **dict.fromkeys(SPLINES, _spline),
    **dict.fromkeys(CANNED_CYCLES, _cycle),
}
