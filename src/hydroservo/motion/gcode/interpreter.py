"""A G-code reader for 2-axis contours (a subset of RS274/NGC that real part programs use).

Why not a library: the parsers on PyPI either only split words (leaving the modal state,
arc centres and unit handling to us) or carry a whole machine-controller model; what we
need is small and must report errors by line and word, so it is written here and tested.

This module holds the entry points (:func:`read_gcode`, :func:`parse_gcode`) and the
:class:`Interpreter`'s run loop. How it reads a program, in three parts:

- the **tokenizer** (:mod:`hydroservo.motion.gcode.words`: :func:`program_lines`,
  :func:`tokenize`): lines without comments, and each line's words (letter, text as
  written, value; bracket arithmetic evaluated by :mod:`hydroservo.motion.gcode.expressions`);
- the **state** (:class:`~hydroservo.motion.gcode.state.ReaderState`, with the code
  tables, in :mod:`hydroservo.motion.gcode.state`): everything a run knows and changes, its
  options, the modal state (:class:`ModalState`: what the controller remembers from block
  to block, units, distance mode, arc-centre mode, plane, motion mode, feed, position), the
  parameters, the moves read and the program's lines;
- the **interpreter** (:class:`Interpreter`): executes one block at a time in RS274/NGC's
  order (codes, then the feed, then the motion), with one handler per code in its tables
  (``G_CODES``, ``M_CODES``, ``MOTIONS``: :mod:`hydroservo.motion.gcode.codes`), each a
  function that receives the state and changes it, and builds the contour's :class:`Line`
  and :class:`Arc` segments as it goes. A new code is a handler and a table entry. The
  handlers' families: O-word control flow and M98/M99 (:mod:`hydroservo.motion.gcode.flow`),
  Fanuc macro statements (:mod:`hydroservo.motion.gcode.fanuc`), end points, feed modes and
  straight moves (:mod:`hydroservo.motion.gcode.moves`), arcs and splines
  (:mod:`hydroservo.motion.gcode.curves`), cutter radius compensation
  (:mod:`hydroservo.motion.gcode.compensation`), the read-only parameters
  (:mod:`hydroservo.motion.gcode.system`). The package's docstring draws which imports which.

Supported (the README's G-code section has the full list): G0-G3 (arcs by I/J, absolute
with G90.1, or R; full circles; helices: the XY speed is the feed's XY share), G17 and
G18/G19 (an arc in XZ or YZ runs as its XY projection: X or Y moves along a line, as
chords within ``spline_tolerance``, each at the XY speed the projection has there), G5
G5.1 G5.2/G5.3 G6.2 splines (:mod:`hydroservo.motion.splines`: chords within 1e-5 in of the
curve), G4 P dwell, G7/G8, G20/G21, G33 (feed = pitch K x S) and G33.1, G43/G43.1/G43.2/G49
(G43.1 X Y shift the contour), G53, G54-G59.3, G10 L2/L20, G92, G28/G30, G61/G61.1/G64 P
(recorded per segment for the planner), G90/G91, G93 (inverse time), G94, G95 (per
revolution x S), G96/G97, LinuxCNC polar words ``@`` ``^``, cutter radius compensation
G40, G41/G42 D (a tool number: its ``tool_table`` diameter, else ``tool_radius``) and
G41.1/G42.1 D (the diameter): :mod:`hydroservo.motion.cutter_compensation` gives the tool-centre
path that replaces the moves from the G41/G42 block through the one after G40 (XY plane
only), G73/G74/G81-G89 canned cycles (XY rapids between holes), G80, G98/G99, M0-M199
(M66-M68 with E), M98/M99 subprograms, S T N $ words, program numbers, ``%``, comments,
``#`` parameters and ``[ ]`` expressions (:mod:`hydroservo.motion.gcode.expressions`; LinuxCNC's
read-only parameters ``#<_x>``, ``#5420``..., HAL pins ``#<_hal[pin]>`` from the ``hal``
option), O-word subroutines and control flow, and ``o<name> call`` of a subroutine in
``name.ngc`` (the program's folder, then ``subroutine_path``), Fanuc Custom Macro B's
control flow (``IF``/``GOTO``/``WHILE``...``DO``/``END``, ``#0``, ``#3000`` alarms:
:mod:`hydroservo.motion.gcode.fanuc`), block skip ``/`` ``/1``..``/9`` (``block_skip``: the
switches that are on; default off), endless loops refused fast
(:mod:`hydroservo.motion.gcode.loops`). A B C U V W words are ignored with one notice. A move along
Z alone holds the XY command for its time. Rapid moves are not contoured: they join the passes from
rest to rest (default 120 in/min with 5 in/s^2, see ``DEFAULT_RAPID_ACCEL``), the command then holds
0.2 s for the servos to settle, and the path error is not counted on them. The contour
runs from the first XY feed move to the last; what runs outside it (besides the rapids
and Z moves that position the tool before it) is named in a notice
(:mod:`hydroservo.motion.gcode.timing`). Refused with the line, the word and the
reason: probing G38.x (its end is found on the machine), lathe cycles G70-G72/G76, cutter
compensation outside G17, unknown codes.
"""

from __future__ import annotations

import functools
import gc
import math
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ClassVar

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.motion.contour import Contour, build_contour
from hydroservo.motion.gcode import codes as gcode_codes
from hydroservo.motion.gcode.compensation import compensate
from hydroservo.motion.gcode.expressions import Parameters
from hydroservo.motion.gcode.fanuc import assign, run_statement
from hydroservo.motion.gcode.flow import analyse, call_m98, call_macro, past_subprogram, run_control
from hydroservo.motion.gcode.loops import MAX_REPEATED_BOUND, MAX_REPEATED_LINES, LoopGuard
from hydroservo.motion.gcode.moves import (
    DEFAULT_RAPID_ACCEL,
    DEFAULT_RAPID_IN_PER_MIN,
    end_point,
    end_z,
    mark_path_mode,
)
from hydroservo.motion.gcode.moves import RAPID_SETTLE_TIME as RAPID_SETTLE_TIME
from hydroservo.motion.gcode.state import (
    CANNED_CYCLES,
    MODAL_GROUPS,
    NON_MODAL,
    PLANE_AXES,
    REFUSED_G,
    SPLINES,
    Frame,
    Handler,
    ModalState,
    Motion,
    ReaderState,
    Statement,
)
from hydroservo.motion.gcode.system import system_parameter
from hydroservo.motion.gcode.timing import OPERATOR_STOPS, TimingLog, describe
from hydroservo.motion.gcode.words import (
    BLOCK_SKIP_LEVELS,
    CODE_ONLY_WORDS,
    Block,
    LineError,
    Word,
    _printable,
    compile_line,
    program_lines,
    tokenize,
)
from hydroservo.motion.segments import Arc, Segment
from hydroservo.motion.splines import SPLINE_TOLERANCE

__all__ = [
    "read_gcode",
    "parse_gcode",
    "reader_defaults",
    "parse_block_skip",
    "DEFAULT_RAPID_IN_PER_MIN",
    "GCODE_SUFFIXES",
    "Block",
    "Interpreter",
    "ModalState",
    "Word",
    "program_lines",
    "tokenize",
]


GCODE_SUFFIXES = (".nc", ".ngc", ".gcode", ".tap", ".cnc", ".g")


class Interpreter:
    """Executes a program block by block into a contour.

    Each supported code has a handler in ``G_CODES`` or ``M_CODES`` (a function of the
    reader's state, the block and the word), and each motion mode one in ``MOTIONS`` (the
    reader's state, the block and the end point; it may return the final point). The state
    (:class:`hydroservo.motion.gcode.state.ReaderState`: the modes, the parameters, the
    moves, the program's lines) is made once per interpreter, in ``reader``; the handlers
    receive it and change it. ``CODE_WORDS``
    says which of the ``CODE_ONLY_WORDS`` (P Q L H D) a G code takes (G64 P Q); elsewhere
    such a word is refused. A block runs in RS274/NGC's order: whole-feature refusals,
    modal-group check, G codes (the non-modal G4 G10 G28 G30 G92 after the modal ones),
    M codes, other words (F), then the motion. O-word lines (``o100 if``, ``o<name>
    call``...) and M98/M99 move the line being executed. Errors name ``source``, the line
    and the word.

    Parameters
    ----------
    source : str
        The file (or name) named in every message.
    rapid_in_per_min : float
        Speed of a rapid move (G0), in/min.
    rapid_accel : float
        Acceleration of a rapid's rest-to-rest profile, in/s^2 (0: a velocity step).
    max_repeated_lines : int
        Most lines run again (by loops, calls, GOTO back, M99 repeats; each line of the
        program runs once for free): past it the program is refused as an endless loop
        (:mod:`hydroservo.motion.gcode.loops`; a loop that comes back as it left is refused at
        once).
    tool_radius : float or None
        Tool radius, in, for cutter compensation G41/G42 (when the tool table has no
        entry for the D word, or there is no D word).
    tool_table : dict of int to float, or None
        Tool number -> diameter, in (:func:`hydroservo.motion.tool_table.read_tool_table`), for
        the D word of G41/G42.
    hal : dict of str to float, or None
        Values of the HAL pins the program reads (``#<_hal[pin]>``): a controller reads
        them at run time; without a value the program is refused, naming the pin.
    subroutine_path : list of Path, or None
        Folders searched (after the program's own) for ``name.ngc`` when the program calls
        ``o<name>`` that it does not define (LinuxCNC's SUBROUTINE_PATH).
    spline_tolerance : float
        Largest distance, in, of the chords that replace a spline (G5, G5.1, G5.2, G6.2)
        or the XY projection of an arc in G18/G19 from the curve.
    block_skip : frozenset of int
        The block-skip switches that are on (1..9): lines that begin ``/n`` (``/`` is
        ``/1``) with ``n`` among them are skipped; the others run (default: all off).
    """

    G_CODES: ClassVar[dict[float, Handler]] = gcode_codes.G_CODES
    M_CODES: ClassVar[dict[int, Handler]] = gcode_codes.M_CODES
    MOTIONS: ClassVar[dict[float, Motion]] = gcode_codes.MOTIONS
    CODE_WORDS: ClassVar[dict[float, str]] = {
        4: "P",
        10: "LP",
        43: "H",
        43.2: "H",
        64: "PQ",
        96: "D",
        2: "P",
        3: "P",
        5: "PQ",
        5.2: "PL",
        6.2: "PQ",
        **dict.fromkeys((41, 42, 41.1, 42.1), "D"),
        **dict.fromkeys(CANNED_CYCLES, "PQL"),
    }
    # The value words of M codes that do not move the axes (LinuxCNC: M19 spindle orient,
    # M50-M53 overrides and adaptive feed, M61 tool, M62-M66 I/O, M100-M199 user codes).
    M_CODE_WORDS: ClassVar[dict[int, str]] = {
        98: "PL",
        99: "P",  # Fanuc: M99 Pn returns to the block Nn
        19: "PQ",
        **dict.fromkeys((50, 51, 52, 53, 62, 63, 64, 65), "P"),
        61: "Q",
        66: "PELQ",
        **dict.fromkeys((67, 68), "EQ"),
        **dict.fromkeys(range(100, 200), "PQ"),
    }

    def __init__(
        self,
        source: str = "program",
        rapid_in_per_min: float = DEFAULT_RAPID_IN_PER_MIN,
        rapid_accel: float = DEFAULT_RAPID_ACCEL,
        max_repeated_lines: int = MAX_REPEATED_LINES,
        tool_radius: float | None = None,
        tool_table: dict[int, float] | None = None,
        hal: dict[str, float] | None = None,
        subroutine_path: list[Path] | None = None,
        spline_tolerance: float = SPLINE_TOLERANCE,
        block_skip: frozenset[int] = frozenset(),
    ):
        self.reader = ReaderState(
            source=source,
            rapid_speed=rapid_in_per_min / 60.0,
            rapid_accel=rapid_accel,
            spline_tolerance=spline_tolerance,
            max_repeated_lines=max_repeated_lines,
            tool_radius=tool_radius,
            tool_table=dict(tool_table or {}),
            hal={name.lower(): float(v) for name, v in (hal or {}).items()},
            subroutine_path=list(subroutine_path or []),
            block_skip=frozenset(block_skip),
        )
        self.reader.params = Parameters(system=functools.partial(system_parameter, self.reader))
        self.timing = TimingLog()
        # per line: its words (a line without parameters) or its compiled form
        self.literal: dict[int, tuple | Callable] = {}

    @property
    def state(self) -> ModalState:
        """The modes and the current point (the reader's state's)."""
        return self.reader.state

    @property
    def params(self) -> Parameters:
        """The ``#`` parameters (the reader's state's)."""
        return self.reader.params

    @property
    def moves(self) -> list[tuple[int, Segment]]:
        """The segments read so far, each with its line number (the reader's state's)."""
        return self.reader.moves

    # --- running -------------------------------------------------------------------
    def run(self, text: str) -> Contour:
        """Execute the program ``text`` (up to M2/M30) and return the contour."""
        # The run makes many small objects and no reference cycles: the cyclic collector,
        # paused, no longer rescans the growing moves (a program of 80,000 G1 lines: 3.7 s
        # of CPU instead of 5.2 s).
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._run(text)
        finally:
            if collecting:
                gc.enable()

    def _run(self, text: str) -> Contour:
        reader = self.reader
        reader.read_program(list(program_lines(text, reader.block_skip)))
        self.literal = {}
        try:
            analyse(reader, 0)
        except LineError as exc:
            raise InputError(
                f"{reader.source}: line {reader.lines[exc.at][0]}: word '{exc.word}': {exc}"
            ) from None
        main_end = len(reader.lines)
        reader.frames = [Frame("main", main_end)]
        guard = LoopGuard(reader, reader.max_repeated_lines)
        pc, executed, lines = 0, 0, reader.lines
        while pc < len(lines) and pc != main_end and not reader.state.ended:
            number, line = lines[pc]
            executed += 1
            if executed > len(lines) + reader.max_repeated_lines:
                guard.over(pc)
            try:
                after = self.step(pc, line, number)
            except LineError as exc:
                raise InputError(
                    f"{reader.file_of(pc)}: line {number}: word '{exc.word}': {exc}"
                ) from None
            if after <= pc:
                guard.jumped_back(pc, after)
            pc = after
        frame = reader.frames[-1]
        if frame.kind in ("m98", "g65") and not reader.state.ended:
            number = reader.lines[frame.return_to - 1][0]
            raise InputError(
                f"{reader.file_of(frame.return_to - 1)}: line {number}: the subprogram this "
                f"{'G65' if frame.kind == 'g65' else 'M98'} calls has no M99: the program "
                "ran off its end inside it"
            )
        spline = reader.spline
        if spline is not None:
            number = reader.lines[spline["at"]][0]
            raise InputError(
                f"{reader.file_of(spline['at'])}: line {number}: word 'G{spline['code']}': "
                f"the NURBS curve is not finished (no "
                f"{'G5.3' if spline['code'] == 5.2 else 'closing knots'}) at the program's end"
            )
        return self.contour()

    def step(self, pc: int, line: str, number: int) -> int:
        """Execute line ``pc``; the next line to execute."""
        reader = self.reader
        reader.pc = pc
        control = reader.controls.get(pc)
        if control is None:
            known = self.literal.get(pc)
            if known is None:
                compiled = compile_line(line)
                if "#" in line:  # its values depend on the parameters: evaluate each time
                    known = self.literal[pc] = compiled
                else:
                    known = self.literal[pc] = compiled(reader.params)
            words, settings = known(reader.params) if callable(known) else known
            if not words:  # parameter settings alone
                assign(reader, settings)
                reader.started = True
                return pc + 1
            if any(w.letter == "G" and w.code == 65 for w in words):
                assign(reader, settings)
                reader.started = reader.fanuc_program = True
                return call_macro(reader, pc, words)
            block = Block.from_words(number, self.refuse_features(words))
            assign(reader, settings)
            reader.jump = None
            reader.started = True
            self.execute(block)
            return pc + 1 if reader.jump is None else call_m98(reader, pc, block)
        if isinstance(control, Statement):  # Fanuc macro B: IF, GOTO, WHILE ... DO, END
            return run_statement(reader, pc, control)
        if isinstance(control, str):  # a Fanuc program number, O1001
            if len(reader.frames) == 1 and reader.started:  # not the main program's own number
                return past_subprogram(reader, pc)
            return pc + 1
        return run_control(reader, pc, control)

    # --- blocks ----------------------------------------------------------------------
    @staticmethod
    def refuse_features(words: list[Word]) -> list[Word]:
        """Refuse a whole unsupported feature (another plane, cutter compensation, ...)
        before anything else on its line."""
        for word in words:
            if word.letter == "G" and word.code in REFUSED_G:
                raise LineError(word.text, REFUSED_G[word.code])
        return words

    def execute(self, block: Block) -> None:
        """Execute one block."""
        reader = self.reader
        self.check_modal_groups(block)
        if block.other_axes and not reader.noticed:
            reader.noticed = True
            word = block.other_axes[0].text
            reader.notice(
                f"{reader.source}: line {block.number}: word '{_printable(word)}': the axes "
                f"A B C U V W are ignored (hydroservo commands X and Y only)"
            )
        reader.axes_used = False
        reader.machine_coordinates = False
        first_new = len(reader.moves)
        held_before, z_before = reader.held_seconds, reader.state.z
        later = []
        for word in block.g_codes:
            handler = self.G_CODES.get(word.code)
            if handler is None:
                raise LineError(
                    word.text,
                    REFUSED_G.get(word.code, f"unknown or unsupported word '{word.text}'"),
                )
            if word.code in NON_MODAL:
                later.append((handler, word))
            else:
                handler(reader, block, word)
        for word in block.m_codes:
            handler = self.M_CODES.get(word.code) if isinstance(word.code, int) else None
            if handler is None:
                raise LineError(word.text, f"unknown or unsupported word '{word.text}'")
            handler(reader, block, word)
        self.other_words(block)
        for handler, word in later:
            handler(reader, block, word)
        if not reader.axes_used:
            self.move(block)
        self.log_timing(block, first_new, held_before, z_before)
        if reader.state.exact_stop or reader.state.blend_tolerance is not None:
            mark_path_mode(reader, first_new)
        comp = reader.comp
        if comp is not None:
            comp.note(block, len(reader.moves) - first_new)
            if comp.exit_at is not None and len(reader.moves) > comp.exit_at:
                if isinstance(reader.moves[comp.exit_at][1], Arc):
                    raise LineError(
                        comp.words[comp.exit_at - comp.start],
                        "the move after G40 (cutter compensation off) must be a straight "
                        "line (G0/G1)",
                    )
                compensate(reader, exit=True)

    def log_timing(self, block: Block, first_new: int, held_before: float, z_before: float):
        """Note in the timing log what the block ran (``gcode_timing``): an XY feed move,
        or the rapids, holds and Z moves outside the contour's feed moves."""
        reader = self.reader
        new = reader.moves[first_new:]
        if any(not seg.rapid for _, seg in new):
            self.timing.fed_block(block.number)
        else:
            held = reader.held_seconds - held_before
            z_moved = reader.state.z != z_before
            if new or held > 0 or z_moved:
                seconds = sum(seg.motion_time + seg.dwell for _, seg in new) if new else held
                kind = describe(block, reader.state.motion, bool(new), z_moved)
                self.timing.other_block(block.number, kind, seconds, bool(new))
        if any(w.code in OPERATOR_STOPS for w in block.m_codes):
            self.timing.stops.append(block.number)

    @staticmethod
    def check_modal_groups(block: Block) -> None:
        """RS274/NGC: at most one code of each modal group on a line."""
        seen: dict[str, Word] = {}
        for word in block.g_codes:
            group = MODAL_GROUPS.get(word.value)
            if group is None:
                continue
            first = seen.setdefault(group, word)
            if first.value != word.value:
                raise LineError(
                    word.text, f"two {group} codes on one line ({first.text} and {word.text})"
                )

    def other_words(self, block: Block) -> None:
        """The words that are no code: K (a centre offset only in G18/G19, else only with
        G33, G33.1 and G6.2), P Q L H D E (only with a code that takes them,
        ``CODE_WORDS``), F (the feed), S (the spindle speed)."""
        state = self.reader.state
        motions = [w.code for w in block.g_codes if MODAL_GROUPS.get(w.value) == "motion"]
        motion = motions[0] if motions else state.motion
        if "K" in block.values and state.plane == 17 and motion not in (33, 33.1, 6.2):
            raise LineError(block.text("K"), "K offsets belong to other planes (G18, G19)")
        taken = "".join(self.CODE_WORDS.get(w.code, "") for w in block.g_codes)
        taken += "".join(self.M_CODE_WORDS.get(w.code, "") for w in block.m_codes)
        if motion in CANNED_CYCLES or motion in SPLINES:
            taken += self.CODE_WORDS.get(motion, "")
        for letter in CODE_ONLY_WORDS:
            if letter in block.values and letter not in taken:
                raise LineError(block.text(letter), f"unknown word '{block.text(letter)}' here")
        if "S" in block.values:
            if block.value("S") < 0:
                raise LineError(block.text("S"), "spindle speed must not be negative")
            state.spindle = block.value("S")
        if "F" in block.values:
            if block.value("F") <= 0:
                raise LineError(block.text("F"), "feed must be positive")
            if state.feed_mode == 95:
                state.feed_per_rev = block.value("F") * state.units
            elif state.feed_mode == 94:
                state.feed = block.value("F") * state.units / 60.0

    def move(self, block: Block) -> None:
        """The block's motion, if it has axis words, in the modal motion mode."""
        reader = self.reader
        state = reader.state
        has_xy = block.has("XY@^")
        centre_words = PLANE_AXES[state.plane][3]
        full_circle = state.motion in (2, 3) and block.has(centre_words)
        if state.motion in CANNED_CYCLES:
            if reader.compensating and (has_xy or block.has("ZR")):
                raise LineError(
                    f"G{state.motion}", "canned cycles with cutter compensation on: give G40 first"
                )
            if has_xy or block.has("ZR"):
                state.position = self.MOTIONS[state.motion](reader, block, end_point(reader, block))
            return
        if state.motion in SPLINES and block.has("XYZ@^IJPQKRL"):
            if reader.comp is not None:
                raise LineError(
                    f"G{state.motion}", "splines with cutter compensation on: give G40 first"
                )
            state.position = self.MOTIONS[state.motion](reader, block, end_point(reader, block))
            return
        if not (has_xy or block.has("Z") or full_circle):
            if block.has("IJKR"):
                raise LineError(block.first("IJKR"), "arc words without an end point")
            return
        if state.motion is None:
            raise LineError(block.first("XYZ@^"), "a move before any G0/G1/G2/G3")
        end = end_point(reader, block)
        z = end_z(reader, block)
        final = self.MOTIONS[state.motion](reader, block, end, z)
        state.position = end if final is None else final
        state.z = z

    # --- the contour ---------------------------------------------------------------
    def contour(self) -> Contour:
        """The contour of the moves read: from the first to the last feed move (rapids
        before and after only position the tool)."""
        reader = self.reader
        if reader.comp is not None:  # compensation still on at the program's end
            compensate(reader, exit=False)
        moves = reader.moves
        cut = [i for i, (_, seg) in enumerate(moves) if not seg.rapid]
        if not cut:
            rapid_lines = sorted({line for line, _ in moves})
            where = (
                f" (lines {rapid_lines[0]}-{rapid_lines[-1]} are rapid moves G0)"
                if rapid_lines
                else ""
            )
            if reader.z_only:
                line, word = reader.z_only[0]
                raise InputError(
                    f"{reader.source}: line {line}: word '{word}': the only feed "
                    f"moves are along Z; nothing in the XY plane to contour{where}"
                )
            raise InputError(
                f"{reader.source}: no feed moves (G1/G2/G3) in the XY plane to contour{where}"
            )
        segments = tuple(seg for _, seg in moves[cut[0] : cut[-1] + 1])
        for message in self.timing.notices(reader.source):
            reader.notice(message)
        return build_contour(
            reader.source,
            segments,
            name=Path(reader.source).stem,
            description=f"G-code {reader.source}",
            notices=tuple(reader.notices),
            units="in" if reader.state.units == 1.0 else "mm",  # G20 or G21 at the end
        )


def parse_block_skip(value: str | Iterable[int], where: str = "block_skip") -> frozenset[int]:
    """The block-skip switches that are on, from ``"1,2"`` or ``(1, 2)``: whole numbers
    1..9 (``/`` is ``/1``); refuses anything else, naming ``where``."""
    items = value.split(",") if isinstance(value, str) else list(value)
    switches = set()
    for item in items:
        text = item.strip() if isinstance(item, str) else item
        if isinstance(text, str) and text.isdigit():
            text = int(text)
        if isinstance(text, bool) or not isinstance(text, int) or text not in BLOCK_SKIP_LEVELS:
            raise InputError(
                f"{where}: the block-skip switches are numbered 1..9 (/ is /1), as 1,2; "
                f"got {files.shown(item)}"
            )
        switches.add(text)
    return frozenset(switches)


_READER_DEFAULTS: list[dict] = [{}]


@contextmanager
def reader_defaults(**options: Any) -> Iterator[None]:
    """Options for every program :func:`read_gcode` reads inside the ``with`` block that
    does not give them itself: ``hal``, ``subroutine_path``, ``block_skip`` (the command
    line's ``--hal``, ``--subroutine-path`` and ``--block-skip``, given before the command,
    reach every command that reads a program so)."""
    unknown = set(options) - {"hal", "subroutine_path", "block_skip"}
    if unknown:
        raise TypeError(f"reader_defaults: unknown options {sorted(unknown)}")
    _READER_DEFAULTS.append({k: v for k, v in options.items() if v is not None})
    try:
        yield
    finally:
        _READER_DEFAULTS.pop()


def parse_gcode(
    text: str,
    source: str = "program",
    rapid_in_per_min: float = DEFAULT_RAPID_IN_PER_MIN,
    rapid_accel: float = DEFAULT_RAPID_ACCEL,
    *,
    tool_radius: float | None = None,
    tool_table: dict[int, float] | None = None,
    hal: dict[str, float] | None = None,
    subroutine_path: list[str | Path] | None = None,
    spline_tolerance: float = SPLINE_TOLERANCE,
    max_repeated_lines: int = MAX_REPEATED_LINES,
    block_skip: Iterable[int] = (),
) -> Contour:
    """Read a G-code program into a Contour.

    Parameters
    ----------
    text : str
        The program.
    source : str
        Named in every error, with the line and the word.
    rapid_in_per_min : float
        Speed of rapid moves (G0), in/min.
    rapid_accel : float
        Acceleration of a rapid's rest-to-rest profile, in/s^2 (0: a velocity step).
    tool_radius : float or None
        Tool radius, in, for cutter compensation (G41/G42 without a tool-table entry).
    tool_table : dict of int to float, or None
        Tool number -> diameter, in, for the D word of G41/G42.
    hal : dict of str to float, or None
        Values of the HAL pins the program reads (``#<_hal[pin]>``).
    subroutine_path : list of str or Path, or None
        Folders searched after the program's own for ``name.ngc`` (``o<name> call``).
    spline_tolerance : float
        Largest distance of the chords that replace splines and G18/G19 arc projections
        from the curve, in.
    max_repeated_lines : int
        Most lines run again by loops and calls before the program is refused as an
        endless loop (each line of the program runs once for free).
    block_skip : iterable of int
        The block-skip switches that are on, 1..9: a line that begins ``/n`` (``/`` is
        ``/1``) with ``n`` among them is skipped. Default: none, every line runs (as on
        LinuxCNC and Fanuc with the switches off).

    Returns
    -------
    Contour

    Raises
    ------
    InputError
        ``"{source}: line N: word 'W': reason"`` for the first thing it cannot read.
    """
    if not (math.isfinite(spline_tolerance) and spline_tolerance > 0):
        raise InputError(f"spline tolerance must be a positive number, got {spline_tolerance}")
    if isinstance(max_repeated_lines, bool) or not (
        isinstance(max_repeated_lines, int) and 0 <= max_repeated_lines <= MAX_REPEATED_BOUND
    ):
        raise InputError(
            f"max_repeated_lines must be a whole number 0..{MAX_REPEATED_BOUND:,}, "
            f"got {max_repeated_lines!r}"
        )
    switches = parse_block_skip(block_skip)
    return Interpreter(
        source,
        rapid_in_per_min,
        rapid_accel,
        tool_radius=tool_radius,
        tool_table=tool_table,
        hal=hal,
        subroutine_path=[Path(p) for p in subroutine_path or []],
        spline_tolerance=spline_tolerance,
        max_repeated_lines=max_repeated_lines,
        block_skip=switches,
    ).run(text)


def read_gcode(
    path: str | Path,
    rapid_in_per_min: float = DEFAULT_RAPID_IN_PER_MIN,
    rapid_accel: float = DEFAULT_RAPID_ACCEL,
    *,
    tool_radius: float | None = None,
    tool_table: dict[int, float] | str | Path | None = None,
    hal: dict[str, float] | None = None,
    subroutine_path: list[str | Path] | None = None,
    spline_tolerance: float = SPLINE_TOLERANCE,
    max_repeated_lines: int = MAX_REPEATED_LINES,
    block_skip: Iterable[int] | None = None,
) -> Contour:
    """Read a G-code file into a Contour (see the module docstring for what is supported).

    Parameters
    ----------
    path : str or Path
    rapid_in_per_min, rapid_accel : float
        As for :func:`parse_gcode`.
    tool_radius : float or None
        As for :func:`parse_gcode`.
    tool_table : dict, str, Path or None
        As for :func:`parse_gcode`, or a LinuxCNC tool-table file to read
        (:func:`hydroservo.motion.tool_table.read_tool_table`).
    hal, subroutine_path, spline_tolerance, max_repeated_lines, block_skip
        As for :func:`parse_gcode`; ``hal``, ``subroutine_path`` and ``block_skip`` not
        given (None) are those of :func:`reader_defaults` in force.

    Returns
    -------
    Contour
    """
    defaults = _READER_DEFAULTS[-1]
    hal = defaults.get("hal") if hal is None else hal
    subroutine_path = (
        defaults.get("subroutine_path") if subroutine_path is None else subroutine_path
    )
    block_skip = defaults.get("block_skip", ()) if block_skip is None else block_skip
    path = Path(path)
    text = files.read_text(path, "G-code")
    if isinstance(tool_table, str | Path):
        from hydroservo.motion.tool_table import read_tool_table

        tool_table = read_tool_table(tool_table)
    return parse_gcode(
        text,
        str(path),
        rapid_in_per_min,
        rapid_accel,
        tool_radius=tool_radius,
        tool_table=tool_table,
        hal=hal,
        subroutine_path=subroutine_path,
        spline_tolerance=spline_tolerance,
        max_repeated_lines=max_repeated_lines,
        block_skip=block_skip,
    )
