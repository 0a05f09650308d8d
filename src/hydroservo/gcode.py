"""A G-code reader for 2-axis contours (a subset of RS274/NGC that real part programs use).

Why not a library: the parsers on PyPI either only split words (leaving the modal state,
arc centres and unit handling to us) or carry a whole machine-controller model; what we
need is small and must report errors by line and word, so it is written here and tested.

How it reads a program, in three parts:

- the **tokenizer** (:func:`program_lines`, :func:`tokenize`): lines without comments, and
  each line's words (letter, text as written, value; bracket arithmetic evaluated);
- the **modal state** (:class:`ModalState`): what the controller remembers from block to
  block (units, distance mode, arc-centre mode, plane, motion mode, feed, position);
- the **interpreter** (:class:`Interpreter`): executes one block at a time in RS274/NGC's
  order (codes, then the feed, then the motion), with one handler per code in its tables
  (``G_CODES``, ``M_CODES``, ``MOTIONS``) and builds the contour's :class:`Line` and
  :class:`Arc` segments as it goes. A new code is a handler and a table entry.

Supported (the README's G-code section has the full list): G0-G3 (arcs by I/J, absolute
with G90.1, or R; full circles; helices: the XY speed is the feed's XY share), G17 and
G18/G19 (an arc in XZ or YZ runs as its XY projection: X or Y moves along a line, as
chords within ``spline_tolerance``, each at the XY speed the projection has there), G5
G5.1 G5.2/G5.3 G6.2 splines (:mod:`hydroservo.splines`: chords within 1e-5 in of the
curve), G4 P dwell, G7/G8, G20/G21, G33 (feed = pitch K x S) and G33.1, G43/G43.1/G43.2/G49
(G43.1 X Y shift the contour), G53, G54-G59.3, G10 L2/L20, G92, G28/G30, G61/G61.1/G64 P
(recorded per segment for the planner), G90/G91, G93 (inverse time), G94, G95 (per
revolution x S), G96/G97, LinuxCNC polar words ``@`` ``^``, cutter radius compensation
G40, G41/G42 D (a tool number: its ``tool_table`` diameter, else ``tool_radius``) and
G41.1/G42.1 D (the diameter): :mod:`hydroservo.cutter_compensation` gives the tool-centre
path that replaces the moves from the G41/G42 block through the one after G40 (XY plane
only), G73/G74/G81-G89 canned cycles (XY rapids between holes), G80, G98/G99, M0-M199
(M66-M68 with E), M98/M99 subprograms, S T N $ words, program numbers, ``%``, comments,
``#`` parameters and ``[ ]`` expressions (:mod:`hydroservo.gcode_expr`; LinuxCNC's
read-only parameters ``#<_x>``, ``#5420``..., HAL pins ``#<_hal[pin]>`` from the ``hal``
option), O-word subroutines and control flow, and ``o<name> call`` of a subroutine in
``name.ngc`` (the program's folder, then ``subroutine_path``). A B C U V W words are
ignored with one notice. A Z-only feed move is skipped (the XY command does not wait for
it). Rapid moves are not contoured: they join the passes from rest to rest (default 120
in/min with 5 in/s^2, see ``DEFAULT_RAPID_ACCEL``), the command then holds 0.2 s for the
servos to settle, and the path error is not counted on them; rapids before the first and
after the last feed move only position the tool. Refused with the line, the word and the
reason: probing G38.x (its end is found on the machine), lathe cycles G70-G72/G76, cutter
compensation outside G17, unknown codes.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from . import files
from .contour import (
    ARC_RADIUS_TOLERANCE,
    MAX_COORDINATE,
    Arc,
    Contour,
    Line,
    Segment,
    build_contour,
)
from .cutter_compensation import CompensationError, offset_path_with_sources
from .errors import InputError, Notice
from .gcode_expr import ExprError, Parameters, Reader
from .splines import SPLINE_TOLERANCE, bezier, chord_points, clamped_uniform_knots, nurbs

__all__ = [
    "read_gcode",
    "parse_gcode",
    "DEFAULT_RAPID_IN_PER_MIN",
    "GCODE_SUFFIXES",
    "Block",
    "Interpreter",
    "ModalState",
    "Word",
    "program_lines",
    "tokenize",
]

# Rapids go from rest to rest with a trapezoidal speed profile. Measured on two passes
# joined by a 0.1 in rapid: as a velocity step, design B (high valve gain) falls into a
# flow-limited limit cycle from 48 in/min up; with the acceleration limited to 5 in/s^2 both
# designs A and B take rapids of 24-240 in/min cleanly (max |e_p| 0.09 / 0.36 mil); at
# 20 in/s^2 and 120 in/min design B falls into the limit cycle again.
DEFAULT_RAPID_IN_PER_MIN = 120.0
DEFAULT_RAPID_ACCEL = 5.0  # in/s^2
RAPID_SETTLE_TIME = 0.2  # s the command holds at the end of a rapid before cutting on
GCODE_SUFFIXES = (".nc", ".ngc", ".gcode", ".tap", ".cnc", ".g")
MM = 1.0 / 25.4

# Whole features refused before anything else on their line is looked at.
PROBE_REFUSAL = (
    "a probing move in X or Y ends where the probe touches the work, which only the machine "
    "finds out as it runs: the path from here on is not known before"
)
PROBES = (31, 38.2, 38.3, 38.4, 38.5)  # G31: the probe (skip) of Fanuc and Mach3
LATHE_CYCLE_REFUSAL = (
    "is a lathe cycle: the controller works out its passes in the XZ plane; hydroservo "
    "does not run lathe cycles"
)
REFUSED_G = {
    **{
        code: f"G{code:g} {LATHE_CYCLE_REFUSAL}"
        for code in (70, 71, 71.1, 71.2, 72, 72.1, 72.2, 76)
    },
}
# Words that carry a value for the block (each at most once on a line); @ and ^ are
# LinuxCNC's polar radius and angle, E an analog output (M66-M68), S the spindle speed.
VALUE_WORDS = "XYZIJKRFPQLHDES@^"
# Value words that mean something only with a code that takes them (``Interpreter.CODE_WORDS``).
CODE_ONLY_WORDS = "PQLHDE"
# Words with no effect on the XY command (line numbers, tool).
IGNORED_WORDS = "NT$"  # $: LinuxCNC's spindle number (M3 $0)
# Axes the XY servo does not have: ignored, with one notice per program.
OTHER_AXES = "ABCUVW"
CANNED_CYCLES = (73, 74, 81, 82, 83, 84, 85, 86, 87, 88, 89)
DWELL_CYCLES = (82, 86, 88, 89)  # the cycles that dwell P seconds at the hole's bottom
# Codes that use the axis words themselves (no motion in the modal mode on their line)
# and run after the line's modal codes (RS274/NGC's order: G91 G28 X0 is incremental).
NON_MODAL = (4, 10, 28, 28.1, 30, 30.1, 92, 92.1, 92.2, 92.3)
SPLINES = (5, 5.1, 5.2, 6.2)  # motion modes that trace a spline (splines.py)
PLANES = {17: "XY", 18: "XZ", 19: "YZ"}
# Per plane: the axes (indices into x, y, z) of the arc's first and second coordinate,
# the axis along its normal, and the centre-offset words of the first two.
PLANE_AXES = {17: (0, 1, 2, "IJ"), 18: (2, 0, 1, "KI"), 19: (1, 2, 0, "JK")}
COORDINATE_SYSTEMS = {54: 1, 55: 2, 56: 3, 57: 4, 58: 5, 59: 6, 59.1: 7, 59.2: 8, 59.3: 9}
MODAL_GROUPS = {
    **dict.fromkeys((0, 1, 2, 3, 33, 33.1, *PROBES, *SPLINES, *CANNED_CYCLES), "motion"),
    # G80 on a line with G0/G1/G2/G3: as Fanuc (its canned-cycle group 09) and every CAM
    # post's safe-start line (G00 G17 G40 G49 G80 G90); LinuxCNC's group 1 would refuse it.
    80: "cycle-cancel",
    **dict.fromkeys(PLANES, "plane"),
    **dict.fromkeys((93, 94, 95), "feed-mode"),
    **dict.fromkeys((96, 97), "spindle-speed-mode"),
    **dict.fromkeys((7, 8), "lathe-diameter-mode"),
    **dict.fromkeys((20, 21), "units"),
    **dict.fromkeys((90, 91), "distance-mode"),
    **dict.fromkeys((90.1, 91.1), "arc-distance-mode"),
    **dict.fromkeys((61, 61.1, 64), "path-mode"),
    **dict.fromkeys((43, 43.1, 43.2, 49), "tool-length"),
    **dict.fromkeys((40, 41, 42, 41.1, 42.1), "cutter-compensation"),
    **dict.fromkeys((98, 99), "return-mode"),
    **dict.fromkeys(COORDINATE_SYSTEMS, "coordinate-system"),
    **dict.fromkeys(NON_MODAL, "non-modal"),
}
# Arc centre tolerance (LinuxCNC's CENTER_ARC_RADIUS_TOLERANCE_INCH/_MM: what rounding
# the end points and centre to 0.001 in or 0.01 mm can make: 0.00283 in in inch programs,
# 0.0283 mm in mm programs), and the relative tolerance.
ARC_CENTRE_TOLERANCE_IN = 2 * 0.001 * math.sqrt(2)
ARC_CENTRE_TOLERANCE_MM = 2 * 0.01 * math.sqrt(2)
ARC_RELATIVE_TOLERANCE = 0.001
MAX_EXECUTED_LINES = 1_000_000
MAX_CALL_DEPTH = 100

# A word: its letter and a plain number (group 2), or the start of a value that
# gcode_expr.Reader reads: [expression], #parameter, a function, a sign before one of them.
_WORD = re.compile(
    r"([A-Za-z@^$])\s*(?:([+-]?\s*(?:\d+\.?\d*|\.\d+))|(?=[+-]?\s*[\[#])"
    r"|(?=[+-]?\s*(?:ATAN|ASIN|ACOS|SIN|COS|TAN|SQRT|ABS|ROUND|FIX|FUP|EXP|LN|EXISTS)\s*\[))",
    re.IGNORECASE | re.ASCII,
)


class LineError(Exception):
    """A refusal within one line: the word it is about and the reason (the interpreter adds
    the file and the line number)."""

    def __init__(self, word: str, message: str):
        super().__init__(message)
        self.word = _printable(word)


def _printable(text: str, limit: int = 40) -> str:
    """The text with control and other invisible characters escaped (\\x00, \\u200b), cut
    to ``limit`` characters (a word can be a whole line)."""
    text = text if len(text) <= limit else text[: limit - 3] + "..."
    return "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)


# --- the tokenizer ---------------------------------------------------------------------


def strip_comments(line: str) -> str:
    """The line without ``( )`` comments and anything after ``;``."""
    line = line.split(";", 1)[0]
    out, depth = [], 0
    for ch in line:
        if ch == "(":
            depth += 1
        elif ch == ")" and depth:
            depth -= 1
        elif not depth:
            out.append(ch)
    return "".join(out)


def program_lines(text: str) -> Iterator[tuple[int, str]]:
    """The program's lines to execute: (line number from 1, text without comments),
    skipping empty lines and a lone ``%`` (a program that starts with ``%`` ends at the
    next one, as in LinuxCNC); a leading ``/`` (block delete) is dropped: the line runs,
    as with the block-delete switch off."""
    opened = None
    for number, raw_line in enumerate(text.splitlines(), start=1):
        line = strip_comments(raw_line).strip()
        if line.startswith("/"):  # block delete: the switch is off, the line runs
            line = line[1:].strip()
        if line == "%":
            if opened:
                return
            opened = opened is None
            continue
        if line:
            opened = bool(opened)
            yield number, line


@dataclass(frozen=True)
class Word:
    """One word of a block: its letter (upper case), its text as written and its value."""

    letter: str
    text: str
    value: float

    @property
    def code(self) -> float | int:
        """The value as a code number: ``1`` for ``G01``, ``91.1`` for ``G91.1``."""
        return int(self.value) if self.value == int(self.value) else self.value


def _extent(text: str, pos: int) -> int:
    """Where the word starting at ``pos`` ends, for a message: at a space outside
    brackets (``[ ]`` and ``< >``), or the line's end."""
    depth, i = 0, pos
    while i < len(text):
        ch = text[i]
        if ch in "[<":
            depth += 1
        elif ch in "]>" and depth:
            depth -= 1
        elif ch.isspace() and not depth and i > pos + 1:
            break
        i += 1
    return i


def read_line(
    text: str, params: Parameters | None = None
) -> tuple[list[Word], list[tuple[int | str, float]]]:
    """The words of one line (comments already stripped) and its parameter settings
    (``#ref = value``, in the order written; the caller applies them after the line is
    read, as LinuxCNC does). A leftover character is an unknown word.

    Raises
    ------
    LineError
        Naming the word that cannot be read.
    """
    params = Parameters() if params is None else params
    words: list[Word] = []
    settings: list[tuple[int | str, float]] = []
    pos = 0
    while True:
        while pos < len(text) and text[pos].isspace():
            pos += 1
        if pos >= len(text):
            return words, settings
        if text[pos] == "#":
            reader = Reader(text, pos, params)
            try:
                ref = reader.reference()
                reader.expect("=")
                settings.append((ref, reader.value()))
            except ExprError as exc:
                raise LineError(text[pos : _extent(text, pos)], str(exc)) from None
            pos = reader.pos
            continue
        match = _WORD.match(text, pos)
        if match is None:
            nxt = _WORD.search(text, pos + 1)
            hash_at = text.find("#", pos + 1)
            stop = min(nxt.start() if nxt else len(text), hash_at if hash_at >= 0 else len(text))
            token = text[pos:stop].split()[0]
            raise LineError(token, f"cannot read '{_printable(token)}'")
        letter = match.group(1).upper()
        if match.group(2) is not None:
            raw = match.group(0).strip()
            value = float(match.group(2).replace(" ", ""))
            pos = match.end()
        else:
            reader = Reader(text, match.end(), params)
            try:
                value = reader.value()
            except ExprError as exc:
                raise LineError(text[pos : _extent(text, pos)], str(exc)) from None
            raw = text[pos : reader.pos].strip()
            pos = reader.pos
        if not math.isfinite(value):
            raise LineError(raw, "not a finite number")
        words.append(Word(letter, raw, value))


def tokenize(text: str, params: Parameters | None = None) -> list[Word]:
    """The words of one line (comments already stripped), refusing parameter settings
    (see :func:`read_line` for a line that may set parameters)."""
    words, settings = read_line(text, params)
    if settings:
        raise LineError("#", "parameter settings need the interpreter (read_line)")
    return words


@dataclass
class Block:
    """One line's words, sorted for execution: the G codes and M codes in the order
    written, and the value words (X, Y, F, ...) by letter."""

    number: int
    g_codes: list[Word] = field(default_factory=list)
    m_codes: list[Word] = field(default_factory=list)
    values: dict[str, Word] = field(default_factory=dict)
    other_axes: list[Word] = field(default_factory=list)

    @classmethod
    def from_words(cls, number: int, words: list[Word]) -> Block:
        """Sort the words of line ``number``; refuses an unknown letter or a value word
        given twice."""
        block = cls(number)
        for word in words:
            if word.letter == "G":
                block.g_codes.append(word)
            elif word.letter == "M":
                block.m_codes.append(word)
            elif word.letter in IGNORED_WORDS:
                continue
            elif word.letter in OTHER_AXES:
                block.other_axes.append(word)
            elif word.letter in VALUE_WORDS:
                if word.letter in block.values:
                    raise LineError(word.text, f"'{word.letter}' given twice on one line")
                block.values[word.letter] = word
            else:
                raise LineError(word.text, f"unknown word '{word.text}'")
        return block

    def has(self, letters: str) -> bool:
        """Whether any of these value words is on the line."""
        return any(letter in self.values for letter in letters)

    def value(self, letter: str, default: float | None = None) -> float | None:
        """The value of a word on the line, or ``default``."""
        word = self.values.get(letter)
        return default if word is None else word.value

    def text(self, letter: str) -> str:
        """The word as written (for a message), or the bare letter if it is not there."""
        word = self.values.get(letter)
        return letter if word is None else word.text

    def first(self, letters: str) -> str:
        """The first of these words on the line, as written."""
        return self.text(next(letter for letter in letters if letter in self.values))


# --- the modal state and the interpreter ------------------------------------------------


@dataclass
class ModalState:
    """What the controller remembers from one block to the next.

    Attributes
    ----------
    units : float
        Inches per program unit: 1 after G20, 1/25.4 after G21.
    absolute : bool
        Distance mode: True after G90, False after G91.
    arc_centres_incremental : bool
        Arc-centre mode: I/J are offsets from the arc's start (G91.1, the default) or
        absolute points (G90.1).
    plane : int
        The arc plane: 17 (XY), 18 (XZ: an arc's XY projection moves X only), 19 (YZ).
    motion : int or None
        The modal motion code (0, 1, 2, 3, 33, a spline, a canned cycle), None before the
        first and after G80.
    feed : float or None
        Feed speed, in/s (None before the first F; G94).
    feed_mode : int
        93 (inverse time: F on each move, moves per minute), 94 (per minute) or 95 (per
        revolution: ``feed_per_rev`` in/rev times the spindle speed).
    feed_per_rev : float or None
        The F word in G95, in/rev.
    spindle : float
        The last S word (rev/min after G97; surface speed after G96).
    css : bool
        Constant surface speed (G96) is on.
    diameter_mode : bool
        G7 (lathe): X words are diameters.
    position : tuple of float
        The current XY point, in (machine coordinates: work offsets applied).
    z : float
        The current Z, in (machine coordinates), for the speed of moves that also move Z.
    tool_offset : tuple of float
        The X, Y tool offset of G43.1, in.
    blend_tolerance : float or None
        G64 P: the largest deviation the planner may blend corners by, in (None: the
        machine's); ``exact_stop`` G61/G61.1: stop at every corner.
    ended : bool
        M2 or M30 was read: the rest of the program is not.
    coordinate_system : int
        1 for G54 ... 9 for G59.3.
    cycle_words : dict
        The canned cycles' sticky words (P, Q, R, Z, L), as read.
    """

    units: float = 1.0
    absolute: bool = True
    arc_centres_incremental: bool = True
    plane: int = 17
    motion: int | None = None
    feed: float | None = None
    feed_mode: int = 94
    feed_per_rev: float | None = None
    spindle: float = 0.0
    css: bool = False
    diameter_mode: bool = False
    position: tuple[float, float] = (0.0, 0.0)
    z: float = 0.0
    tool_offset: tuple[float, float] = (0.0, 0.0)
    blend_tolerance: float | None = None
    exact_stop: bool = False
    ended: bool = False
    coordinate_system: int = 1
    cycle_words: dict[str, float] = field(default_factory=dict)


Handler = Callable[["Interpreter", Block, Word], None]

_OWORD = re.compile(
    r"^(?:N\s*\d+\s*)?O\s*(<[^>]*>|\d+)\s*"
    r"(SUB|ENDSUB|CALL|IF|ELSEIF|ELSE|ENDIF|WHILE|ENDWHILE|DO|REPEAT|ENDREPEAT|BREAK|CONTINUE"
    r"|RETURN)\b(.*)$",
    re.IGNORECASE | re.ASCII,
)
_OWORD_ANY = re.compile(r"^(?:N\s*\d+\s*)?O\s*(<[^>]*>|\d+)\s*([A-Za-z]*)", re.I | re.A)
_PROGRAM_NUMBER = re.compile(r"^(?:N\s*\d+\s*)?[O:]\s*(\d+|[A-Z_][A-Z0-9_]*)$", re.I | re.A)
_OPENERS = ("sub", "if", "while", "do", "repeat")
_CLOSERS = {"endsub": "sub", "endif": "if", "endwhile": "while", "endrepeat": "repeat"}


def _label(text: str) -> str:
    """An O-word's label: ``<name>`` lower case without spaces, or the number."""
    if text.startswith("<"):
        return "<" + "".join(text[1:-1].split()).lower() + ">"
    return str(int(text))


@dataclass
class _Control:
    """One O-word line: its label, keyword and the text after the keyword."""

    label: str
    keyword: str
    rest: str
    word: str


@dataclass
class _Frame:
    """A subroutine call (O-word ``call`` or M98) on the call stack."""

    kind: str  # "sub", "m98" or "main"
    return_to: int
    start: int = 0
    repeats: int = 1
    counters: dict[int, int] = field(default_factory=dict)


class Interpreter:
    """Executes a program block by block into a contour.

    Each supported code has a handler in ``G_CODES`` or ``M_CODES`` (a function of the
    interpreter, the block and the word), and each motion mode one in ``MOTIONS``
    (the interpreter, the block and the end point; it may return the final point). ``CODE_WORDS``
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
    max_lines : int
        Most lines executed (loops and calls counted): past it the program is refused.
    tool_radius : float or None
        Tool radius, in, for cutter compensation G41/G42 (when the tool table has no
        entry for the D word, or there is no D word).
    tool_table : dict of int to float, or None
        Tool number -> diameter, in (:func:`hydroservo.tool_table.read_tool_table`), for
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
    """

    G_CODES: ClassVar[dict[float, Handler]] = {}
    M_CODES: ClassVar[dict[int, Handler]] = {}
    MOTIONS: ClassVar[dict[int, Callable[[Interpreter, Block, tuple[float, float]], object]]] = {}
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
        max_lines: int = MAX_EXECUTED_LINES,
        tool_radius: float | None = None,
        tool_table: dict[int, float] | None = None,
        hal: dict[str, float] | None = None,
        subroutine_path: list[Path] | None = None,
        spline_tolerance: float = SPLINE_TOLERANCE,
    ):
        self.source = source
        self.hal = {name.lower(): float(v) for name, v in (hal or {}).items()}
        self.subroutine_path = list(subroutine_path or [])
        self.spline_tolerance = spline_tolerance
        self.machine_coordinates = False  # G53 on the line being executed
        self.spline: dict | None = None  # the G5.2 / G6.2 points read so far
        self.spline_continuation: tuple[float, float] | None = None  # G5: -P, -Q before
        self.pc = 0
        self.tool_radius = tool_radius
        self.tool_table = dict(tool_table or {})
        self.comp: _Compensation | None = None  # cutter compensation on (G41/G42)
        self.rapid_speed = rapid_in_per_min / 60.0
        self.rapid_accel = rapid_accel
        self.max_lines = max_lines
        self.state = ModalState()
        self.params = Parameters(system=self.system_parameter)
        self.moves: list[tuple[int, Segment]] = []  # (line, segment), rapids included
        self.z_only: list[tuple[int, str]] = []  # feed moves along Z alone
        self.jump: tuple[str, float, int] | None = None  # an M98 call or M99 return
        self.axes_used = False  # a non-modal code (G28, G92, ...) took the axis words
        self.noticed = False
        self.probe_noticed = False

    # --- running -------------------------------------------------------------------
    def run(self, text: str) -> Contour:
        """Execute the program ``text`` (up to M2/M30) and return the contour."""
        self.lines = list(program_lines(text))
        self.files: list[tuple[int, str]] = [(0, self.source)]  # (first line index, file)
        self.controls: dict[int, _Control | str] = {}
        self.literal: dict[int, tuple] = {}  # the words of lines without parameters
        self.closer: dict[int, int] = {}
        self.branches: dict[int, list[int]] = {}
        self.owner: dict[int, int] = {}
        self.subs: dict[str, int] = {}
        self.programs: dict[str, int] = {}
        try:
            self.analyse(0)
        except LineError as exc:
            raise InputError(
                f"{self.source}: line {self.lines[exc.at][0]}: word '{exc.word}': {exc}"
            ) from None
        main_end = len(self.lines)
        self.frames = [_Frame("main", main_end)]
        pc, executed = 0, 0
        while pc < len(self.lines) and pc != main_end and not self.state.ended:
            number, line = self.lines[pc]
            executed += 1
            if executed > self.max_lines:
                raise InputError(
                    f"{self.file_of(pc)}: line {number}: the program ran more than "
                    f"{self.max_lines:,} lines (an endless loop?); it is not read further"
                )
            try:
                pc = self.step(pc, line, number)
            except LineError as exc:
                raise InputError(
                    f"{self.file_of(pc)}: line {number}: word '{exc.word}': {exc}"
                ) from None
        if self.spline is not None:
            number = self.lines[self.spline["at"]][0]
            raise InputError(
                f"{self.file_of(self.spline['at'])}: line {number}: word 'G{self.spline['code']}': "
                f"the NURBS curve is not finished (no "
                f"{'G5.3' if self.spline['code'] == 5.2 else 'closing knots'}) at the program's end"
            )
        return self.contour()

    @property
    def compensating(self) -> bool:
        """Cutter compensation is on (G41/G42 read, no G40 since)."""
        return self.comp is not None and self.comp.exit_at is None

    def file_of(self, pc: int) -> str:
        """The file line ``pc`` was read from (the program, or a subroutine's file)."""
        return next(name for start, name in reversed(self.files) if start <= pc)

    def step(self, pc: int, line: str, number: int) -> int:
        """Execute line ``pc``; the next line to execute."""
        self.pc = pc
        control = self.controls.get(pc)
        if control is None:
            if "#" in line:  # its values depend on the parameters: read it each time
                words, settings = read_line(line, self.params)
            else:
                if pc not in self.literal:
                    self.literal[pc] = read_line(line, self.params)
                words, settings = self.literal[pc]
            block = Block.from_words(number, self.refuse_features(words))
            for ref, value in settings:
                self.params.set(ref, value)
            self.jump = None
            self.execute(block)
            return pc + 1 if self.jump is None else self.call_m98(pc, block)
        if isinstance(control, str):  # a Fanuc program number, O1001
            return pc + 1
        return self.control(pc, control)

    # --- O-word control flow ----------------------------------------------------------
    def analyse(self, first: int) -> None:
        """Find the O-word lines from line index ``first`` on and pair each opener with its
        closer (by label and nesting); refuses an unclosed or stray one."""
        stack: list[int] = []
        for i in range(first, len(self.lines)):
            line = self.lines[i][1]
            match = _OWORD.match(line)
            if match is None:
                other = _OWORD_ANY.match(line)
                if other and other.group(2) and not _PROGRAM_NUMBER.match(line):
                    err = LineError(
                        "o" + other.group(1),
                        f"unknown O-word keyword '{other.group(2)}' (sub, endsub, call, if, "
                        f"elseif, else, endif, while, endwhile, do, repeat, endrepeat, break, "
                        f"continue, return)",
                    )
                    err.at = i
                    raise err
                number = _PROGRAM_NUMBER.match(line)
                if number:
                    label = number.group(1).upper()
                    label = str(int(label)) if label.isdigit() else label
                    self.controls[i] = label
                    self.programs.setdefault(label, i)
                continue
            word = "o" + match.group(1)
            control = _Control(_label(match.group(1)), match.group(2).lower(), match.group(3), word)
            self.controls[i] = control
            kw, label = control.keyword, control.label

            def fail(message: str, at: int = i) -> LineError:
                err = LineError(self.controls[at].word, message)
                err.at = at
                return err

            top = self.controls[stack[-1]] if stack else None
            if kw == "while" and top and (top.label, top.keyword) == (label, "do"):
                self.closer[stack.pop()] = i
                control.keyword = "do-while"
            elif kw in _OPENERS:
                if kw == "sub":
                    if label in self.subs:
                        raise fail(f"subroutine {word} defined twice")
                    self.subs[label] = i
                stack.append(i)
                self.branches[i] = []
            elif kw in ("elseif", "else"):
                if not top or (top.label, top.keyword) != (label, "if"):
                    raise fail(f"'{word} {kw}' without its '{word} if'")
                self.branches[stack[-1]].append(i)
                self.owner[i] = stack[-1]
            elif kw in _CLOSERS:
                if not top or (top.label, top.keyword) != (label, _CLOSERS[kw]):
                    raise fail(f"'{word} {kw}' without its '{word} {_CLOSERS[kw]}'")
                opener = stack.pop()
                self.closer[opener] = i
                self.owner[i] = opener
                self.branches[opener].append(i)
            elif kw in ("break", "continue", "return"):
                # LinuxCNC: a 'return' leaves the innermost subroutine, whatever its
                # label (o1010 return inside o1010 if in o1000 sub; a copied label)
                if kw == "return":
                    inside = [j for j in stack if self.controls[j].keyword == "sub"]
                else:
                    inside = [
                        j
                        for j in stack
                        if self.controls[j].label == label
                        and self.controls[j].keyword in ("while", "do", "repeat")
                    ]
                if not inside:
                    where = "subroutine" if kw == "return" else "loop"
                    raise fail(f"'{word} {kw}' outside a {where} {word}")
                self.owner[i] = inside[-1]
        if stack:
            control = self.controls[stack[-1]]
            ends = {v: k for k, v in _CLOSERS.items()}
            end = "while" if control.keyword == "do" else ends[control.keyword]
            raise fail(
                f"'{control.word} {control.keyword}' has no '{control.word} {end}'", stack[-1]
            )

    def condition(self, control: _Control) -> float:
        """The value of the ``[expression]`` after an O-word's keyword."""
        values = self.arguments(control, at_most=1)
        if not values:
            raise LineError(control.word, f"'{control.keyword}' needs a [ ] expression")
        return values[0]

    def arguments(self, control: _Control, at_most: int = 30) -> list[float]:
        """The ``[value]`` arguments after an O-word's keyword."""
        reader, values = Reader(control.rest, 0, self.params), []
        try:
            while reader.peek("["):
                values.append(reader.value())
            reader.skip()
        except ExprError as exc:
            raise LineError(control.word, str(exc)) from None
        if reader.pos < len(control.rest):
            raise LineError(control.word, f"cannot read '{_printable(control.rest.strip())}'")
        if len(values) > at_most:
            raise LineError(control.word, f"more than {at_most} values after '{control.keyword}'")
        return values

    def control(self, pc: int, control: _Control) -> int:
        """Execute the O-word line ``pc``; the next line to execute."""
        kw, frame = control.keyword, self.frames[-1]
        if kw == "sub":  # a definition: skipped where it stands
            return self.closer[pc] + 1
        if kw in ("endsub", "return"):
            values = self.arguments(control, at_most=1)
            if values:
                self.params.set("_value", values[0])
            self.params.set("_value_returned", 1.0 if values else 0.0)
            if frame.kind != "sub":
                raise LineError(control.word, f"'{kw}' outside a call")
            self.params.pop()
            self.frames.pop()
            return frame.return_to
        if kw == "call":
            if control.label not in self.subs:
                self.load_subroutine(control)
            args = self.arguments(control)
            self.push(_Frame("sub", pc + 1), control.word)
            self.params.push(args)
            return self.subs[control.label] + 1
        if kw == "if":
            return self.branch(pc, self.condition(control) != 0, 0)
        if kw in ("elseif", "else"):  # the branch before was taken
            return self.closer[self.owner[pc]] + 1
        if kw in ("endif", "do"):
            return pc + 1
        if kw == "while":
            return pc + 1 if self.condition(control) != 0 else self.closer[pc] + 1
        if kw == "endwhile":
            return self.owner[pc]
        if kw == "do-while":
            opener = next(j for j, k in self.closer.items() if k == pc)
            return opener + 1 if self.condition(control) != 0 else pc + 1
        if kw == "repeat":
            count = round(self.condition(control))
            frame.counters[pc] = count
            return pc + 1 if count > 0 else self.closer[pc] + 1
        if kw == "endrepeat":
            opener = self.owner[pc]
            frame.counters[opener] = frame.counters.get(opener, 1) - 1
            return opener + 1 if frame.counters[opener] > 0 else pc + 1
        loop = self.owner[pc]  # break / continue
        if kw == "break":
            return self.closer[loop] + 1
        return loop if self.controls[loop].keyword == "while" else self.closer[loop]

    def load_subroutine(self, control: _Control) -> None:
        """LinuxCNC's call of a subroutine the program does not define: the file
        ``name.ngc`` in the program's folder or the ``subroutine_path``, holding
        ``o<name> sub ... endsub``; its lines join the program's."""
        name = control.label[1:-1] if control.label.startswith("<") else None
        folders = [Path(self.source).parent, *self.subroutine_path]
        found = None
        if name:
            for folder in folders:
                if folder.is_dir():
                    found = next(
                        (p for p in folder.iterdir() if p.name.lower() == f"{name}.ngc"), None
                    )
                if found:
                    break
        if found is None:
            where = ", ".join(str(f) for f in folders)
            raise LineError(
                control.word,
                f"no subroutine '{control.word} sub' in this file"
                + (
                    f" and no file {name}.ngc in {where} (give --subroutine-path DIR before the "
                    f"command, or the reader option subroutine_path)"
                    if name
                    else ""
                ),
            )
        first = len(self.lines)
        try:
            text = files.read_text(found, "G-code")
        except InputError as exc:
            raise LineError(control.word, str(exc)) from None
        self.lines.extend(program_lines(text))
        self.files.append((first, str(found)))
        try:
            self.analyse(first)
        except LineError as exc:
            at = getattr(exc, "at", first)
            raise InputError(
                f"{found}: line {self.lines[at][0]}: word '{exc.word}': {exc}"
            ) from None
        if control.label not in self.subs or self.subs[control.label] < first:
            raise LineError(control.word, f"{found} does not define '{control.word} sub'")

    def branch(self, opener: int, taken: bool, start: int) -> int:
        """An if's next line: its body when ``taken``, else the first elseif whose
        condition holds, the else, or past the endif."""
        if taken:
            return opener + 1
        for at in self.branches[opener]:
            control = self.controls[at]
            if control.keyword == "elseif" and self.condition(control) != 0:
                return at + 1
            if control.keyword in ("else", "endif"):
                return at + 1
        return self.closer[opener] + 1

    def push(self, frame: _Frame, word: str) -> None:
        if len(self.frames) > MAX_CALL_DEPTH:
            raise LineError(word, f"calls nested deeper than {MAX_CALL_DEPTH}")
        self.frames.append(frame)

    def call_m98(self, pc: int, block: Block) -> int:
        """Carry out the line's M98 call or M99 return (Fanuc subprograms in the file)."""
        kind, program, repeats = self.jump
        frame = self.frames[-1]
        if kind == "M99":
            if frame.kind != "m98":
                raise LineError(
                    "M99",
                    "M99 outside an M98 subprogram (in the main program it repeats "
                    "the program forever)",
                )
            frame.repeats -= 1
            if frame.repeats > 0:
                return frame.start + 1
            self.frames.pop()
            return frame.return_to
        label = str(int(program)) if program == int(program) else str(program)
        word = block.text("P")
        if label not in self.programs:
            raise LineError(word, f"no subprogram O{label} in this file")
        if repeats <= 0:
            return pc + 1
        start = self.programs[label]
        self.push(_Frame("m98", pc + 1, start, repeats), word)
        return start + 1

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
        self.check_modal_groups(block)
        if block.other_axes and not self.noticed:
            self.noticed = True
            word = block.other_axes[0].text
            warnings.warn(
                f"{self.source}: line {block.number}: word '{_printable(word)}': the axes "
                f"A B C U V W are ignored (hydroservo commands X and Y only)",
                Notice,
                stacklevel=2,
            )
        self.axes_used = False
        self.machine_coordinates = False
        first_new = len(self.moves)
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
                handler(self, block, word)
        for word in block.m_codes:
            handler = self.M_CODES.get(word.code) if isinstance(word.code, int) else None
            if handler is None:
                raise LineError(word.text, f"unknown or unsupported word '{word.text}'")
            handler(self, block, word)
        self.other_words(block)
        for handler, word in later:
            handler(self, block, word)
        if not self.axes_used:
            self.move(block)
        if self.state.exact_stop or self.state.blend_tolerance is not None:
            self.mark_path_mode(first_new)
        if self.comp is not None:
            self.comp.note(block, len(self.moves) - first_new)
            if self.comp.exit_at is not None and len(self.moves) > self.comp.exit_at:
                if isinstance(self.moves[self.comp.exit_at][1], Arc):
                    raise LineError(
                        self.comp.words[self.comp.exit_at - self.comp.start],
                        "the move after G40 (cutter compensation off) must be a straight "
                        "line (G0/G1)",
                    )
                self.compensate(exit=True)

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
        state = self.state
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
        state = self.state
        has_xy = block.has("XY@^")
        centre_words = PLANE_AXES[state.plane][3]
        full_circle = state.motion in (2, 3) and block.has(centre_words)
        if state.motion in CANNED_CYCLES:
            if self.compensating and (has_xy or block.has("ZR")):
                raise LineError(
                    f"G{state.motion}", "canned cycles with cutter compensation on: give G40 first"
                )
            if has_xy or block.has("ZR"):
                state.position = self.MOTIONS[state.motion](self, block, self.end_point(block))
            return
        if state.motion in SPLINES and block.has("XYZ@^IJPQKRL"):
            if self.comp is not None:
                raise LineError(
                    f"G{state.motion}", "splines with cutter compensation on: give G40 first"
                )
            state.position = self.MOTIONS[state.motion](self, block, self.end_point(block))
            return
        if not (has_xy or block.has("Z") or full_circle):
            if block.has("IJKR"):
                raise LineError(block.first("IJKR"), "arc words without an end point")
            return
        if state.motion is None:
            raise LineError(block.first("XYZ@^"), "a move before any G0/G1/G2/G3")
        end = self.end_point(block)
        z = self.end_z(block)
        final = self.MOTIONS[state.motion](self, block, end, z)
        state.position = end if final is None else final
        state.z = z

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

    def hold(self, seconds: float) -> None:
        """The command holds still ``seconds`` where it is (a dwell on the last move;
        before the first move the tool is only being positioned)."""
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

    def system_parameter(self, ref: int | str) -> float | None:
        """LinuxCNC's read-only parameters: ``#<_x>``... the current point, the modes
        (``#<_imperial>``, ``#<_absolute>``, ...), ``#5420``-``#5422`` the current point,
        ``#<_hal[pin]>`` from the ``hal`` option; None for any other."""
        state = self.state
        if isinstance(ref, int):
            if 5420 <= ref <= 5421:
                return self.program_point()[ref - 5420]
            if ref == 5422:
                return (state.z - self.offset_z()) / state.units
            return None
        if ref.startswith("_hal["):
            pin = ref[5:].rstrip("]")
            if pin in self.hal:
                return self.hal[pin]
            raise ExprError(
                f"the program reads HAL pin '{pin}', which the controller reads at run time: "
                f"give its value (hydroservo --hal {pin}=VALUE COMMAND ..., or the reader "
                f"option hal={{'{pin}': VALUE}})"
            )
        if ref.startswith("_ini["):
            raise ExprError(
                f"the program reads the INI setting {ref[4:]}, which comes from the "
                f"machine's configuration at run time (hydroservo has none)"
            )
        x, y = self.program_point()
        values = {
            "_x": x,
            "_y": y,
            "_z": (state.z - self.offset_z()) / state.units,
            "_imperial": float(state.units == 1.0),
            "_metric": float(state.units != 1.0),
            "_absolute": float(state.absolute),
            "_incremental": float(not state.absolute),
            "_feed": (state.feed or 0.0) * 60.0 / state.units,
            "_rpm": state.spindle,
            "_motion_mode": float((state.motion or 80) * 10),
            "_plane": float(state.plane * 10),
            "_coord_system": float(530 + 10 * state.coordinate_system),
            "_ccomp": 400.0
            if self.comp is None
            else (410.0 if self.comp.side == "left" else 420.0),
            "_units_per_minute": float(state.feed_mode == 94),
            "_units_per_rev": float(state.feed_mode == 95),
            "_inverse_time": float(state.feed_mode == 93),
            "_spindle_rpm_mode": float(not state.css),
            "_spindle_css_mode": float(state.css),
            "_lathe_diameter_mode": float(state.diameter_mode),
            "_lathe_radius_mode": float(not state.diameter_mode),
            "_call_level": float(len(getattr(self, "frames", [None])) - 1),
            "_remap_level": 0.0,
            "_task": 1.0,  # the program runs (not a preview)
            "_vmajor": 2.0,
            "_vminor": 9.0,
            "_value": 0.0,
            "_value_returned": 0.0,
        }
        return values.get(ref)

    # --- cutter compensation ----------------------------------------------------------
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

    # --- the contour ---------------------------------------------------------------
    def contour(self) -> Contour:
        """The contour of the moves read: from the first to the last feed move (rapids
        before and after only position the tool)."""
        if self.comp is not None:  # compensation still on at the program's end
            self.compensate(exit=False)
        moves = self.moves
        cut = [i for i, (_, seg) in enumerate(moves) if not seg.rapid]
        if not cut:
            rapid_lines = sorted({line for line, _ in moves})
            where = (
                f" (lines {rapid_lines[0]}-{rapid_lines[-1]} are rapid moves G0)"
                if rapid_lines
                else ""
            )
            if self.z_only:
                line, word = self.z_only[0]
                raise InputError(
                    f"{self.source}: line {line}: word '{word}': the only feed "
                    f"moves are along Z; nothing in the XY plane to contour{where}"
                )
            raise InputError(
                f"{self.source}: no feed moves (G1/G2/G3) in the XY plane to contour{where}"
            )
        segments = tuple(seg for _, seg in moves[cut[0] : cut[-1] + 1])
        return build_contour(
            self.source, segments, name=Path(self.source).stem, description=f"G-code {self.source}"
        )


# --- the handlers ---------------------------------------------------------------------


def _set_motion(interp: Interpreter, block: Block, word: Word) -> None:
    spline = interp.spline
    if spline is not None and word.code != spline["code"]:
        line = interp.lines[spline["at"]][0]
        raise LineError(
            word.text, f"the NURBS curve begun at line {line} (G{spline['code']:g}) is not finished"
        )
    if word.code != 5:
        interp.spline_continuation = None
    interp.state.motion = word.code


def _set_plane(interp: Interpreter, block: Block, word: Word) -> None:
    comp = interp.comp
    if comp is not None and comp.exit_at is None and word.code != interp.state.plane:
        raise LineError(word.text, "cannot change the plane with cutter compensation on")
    interp.state.plane = word.code


def _set_feed_mode(interp: Interpreter, block: Block, word: Word) -> None:
    """G93 inverse time, G94 per minute, G95 per revolution (the F word is read anew)."""
    if word.code != interp.state.feed_mode:
        interp.state.feed = None
        interp.state.feed_per_rev = None
    interp.state.feed_mode = word.code


def _set_spindle_mode(interp: Interpreter, block: Block, word: Word) -> None:
    """G96 constant surface speed (S: surface speed, D: rev/min limit), G97 rev/min: no
    effect on the XY command except through G95 and G33 (refused in G96)."""
    interp.state.css = word.code == 96


def _set_diameter_mode(interp: Interpreter, block: Block, word: Word) -> None:
    """G7 (lathe diameter mode: X words are diameters), G8 (radius mode)."""
    interp.state.diameter_mode = word.code == 7


def _machine_coordinates(interp: Interpreter, block: Block, word: Word) -> None:
    """G53: this line's X Y Z are machine coordinates (no work or tool offsets)."""
    motions = [w.code for w in block.g_codes if MODAL_GROUPS.get(w.value) == "motion"]
    motion = motions[0] if motions else interp.state.motion
    if motion not in (0, 1):
        raise LineError(word.text, "G53 needs G0 or G1 in effect")
    if interp.compensating:
        raise LineError(word.text, "G53 with cutter compensation on: give G40 first")
    interp.machine_coordinates = True


def _tool_offset(interp: Interpreter, block: Block, word: Word) -> None:
    """G43.1 (the axis words are the tool offset: X and Y move the contour, Z does not
    matter in XY), G43/G43.2 (a tool-table length: Z only), G49 (offsets off)."""
    state = interp.state
    if word.code == 43.1:
        interp.axes_used = True
        if interp.comp is not None and block.has("XY"):
            raise LineError(word.text, "a tool offset in X/Y with cutter compensation on")
        state.tool_offset = tuple(
            block.value(letter) * state.units if letter in block.values else old
            for letter, old in zip("XY", state.tool_offset)
        )
    elif word.code in (43, 49):
        state.tool_offset = (0.0, 0.0)


def _path_mode(interp: Interpreter, block: Block, word: Word) -> None:
    """G61/G61.1 exact stop at every corner; G64 blending, within P (program units) when
    given, else the machine's tolerance. The planner follows it per move."""
    state = interp.state
    state.exact_stop = word.code != 64
    state.blend_tolerance = None
    if word.code == 64 and "P" in block.values:
        if block.value("P") < 0:
            raise LineError(block.text("P"), "G64 P (the blend tolerance) must not be negative")
        # P0: no tolerance given (LinuxCNC: as fast as possible), the machine's
        state.blend_tolerance = block.value("P") * state.units or None


def _cancel_cycle(interp: Interpreter, block: Block, word: Word) -> None:
    others = [w for w in block.g_codes if w is not word and MODAL_GROUPS.get(w.value) == "motion"]
    if any(w.value in CANNED_CYCLES for w in others):
        raise LineError(word.text, f"G80 cancels the canned cycle {others[0].text} on its line")
    if not others:
        interp.state.motion = None
    interp.state.cycle_words = {}


def _set_units(inches_per_unit: float) -> Handler:
    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        interp.state.units = inches_per_unit

    return handler


def _set_distance_mode(absolute: bool) -> Handler:
    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        interp.state.absolute = absolute

    return handler


def _set_arc_centre_mode(incremental: bool) -> Handler:
    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        interp.state.arc_centres_incremental = incremental

    return handler


def _set_coordinate_system(interp: Interpreter, block: Block, word: Word) -> None:
    interp.state.coordinate_system = COORDINATE_SYSTEMS[word.code]
    interp.params.set(5220, float(interp.state.coordinate_system))


def _no_effect(interp: Interpreter, block: Block, word: Word) -> None:
    """A code that does not change the XY command (G17 is the only plane, G61,
    G61.1 and G64 ask for the exact path, which is what is commanded, G94 is the only feed
    mode, G43/G49 tool length and G98/G99 retract act on Z; M codes are stops, spindle,
    tool change, coolant and machine functions)."""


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


def _end_program(interp: Interpreter, block: Block, word: Word) -> None:
    interp.state.ended = True


def _dwell(interp: Interpreter, block: Block, word: Word) -> None:
    seconds = block.value("P")
    if seconds is None or seconds < 0:
        raise LineError(word.text, "a dwell needs a P word: the seconds to hold (P >= 0)")
    interp.hold(seconds)


def _axes_given(block: Block) -> list[int]:
    return [i for i, letter in enumerate("XY") if letter in block.values]


def _home(first: int) -> Handler:
    """G28/G30: a rapid (through the point the axis words give, if any) to the stored
    point (#5161/#5162, #5181/#5182; the origin unless set)."""

    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        if interp.compensating:
            raise LineError(word.text, f"{word.text} with cutter compensation on: give G40 first")
        interp.axes_used = True
        axes = _axes_given(block)
        if not (axes or block.has("Z") or block.other_axes):
            axes = [0, 1]  # no axis word: every axis goes to the stored point
        if block.has("XY"):
            interp.rapid_to(block, interp.end_point(block))
        target = list(interp.state.position)
        for i in axes:
            target[i] = interp.params.get(first + i)
        interp.rapid_to(block, (target[0], target[1]))

    return handler


def _store_home(first: int) -> Handler:
    def handler(interp: Interpreter, block: Block, word: Word) -> None:
        interp.axes_used = True
        for i in (0, 1):
            interp.params.set(first + i, interp.state.position[i])

    return handler


def _set_g92(interp: Interpreter, block: Block, word: Word) -> None:
    """G92: the current point reads as the X/Y words given (the other axis unchanged)."""
    interp.axes_used = True
    state = interp.state
    base = 5201 + 20 * state.coordinate_system
    current = (*state.position, state.z)
    for i, letter in enumerate("XYZ"):
        if letter in block.values:
            value = block.value(letter) * state.units
            interp.params.set(5211 + i, current[i] - interp.params.get(base + i) - value)


def _clear_g92(interp: Interpreter, block: Block, word: Word) -> None:
    interp.axes_used = True
    if word.code != 92.3:
        for number in (5211, 5212, 5213):
            interp.params.set(number, 0.0)


def _set_offsets(interp: Interpreter, block: Block, word: Word) -> None:
    """G10 L2 Pn X Y: coordinate system n's offset; G10 L20: so the current point reads
    X Y in it (P0: the current system)."""
    interp.axes_used = True
    state, params = interp.state, interp.params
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


def _call_m98(interp: Interpreter, block: Block, word: Word) -> None:
    if "P" not in block.values:
        raise LineError(word.text, "M98 needs a P word: the subprogram's number")
    repeats = block.value("L", 1.0)
    if repeats != int(repeats) or repeats < 0:
        raise LineError(block.text("L"), "L must be a whole number of repeats")
    interp.jump = ("M98", block.value("P"), int(repeats))


def _return_m99(interp: Interpreter, block: Block, word: Word) -> None:
    interp.jump = ("M99", 0.0, 0)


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
    elif block.has("Z"):
        interp.z_only.append((block.number, block.text("Z")))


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
        warnings.warn(
            f"{interp.source}: line {block.number}: word 'G{state.motion:g}': probe moves "
            f"along Z: the XY command holds; the probe's result (#5061-#5063) is taken as "
            f"the target",
            Notice,
            stacklevel=2,
        )


def _spindle_synchronized(
    interp: Interpreter, block: Block, end: tuple[float, float], z: float
) -> None:
    """G33 (spindle-synchronized move: the pitch K per revolution, so the feed is K times
    the spindle speed) and G33.1 (rigid tapping along Z: down and back at that feed; the XY
    command holds)."""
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
    return None


def _arc(interp: Interpreter, block: Block, end: tuple[float, float], z: float) -> None:
    """G2/G3 in the plane of G17, G18 or G19, with a helical part along the plane's normal.
    In G17 an XY arc (its XY speed the feed's XY share); in G18/G19 the arc's XY projection
    (X or Y moves along a line; with a helix both), as chords within the spline tolerance,
    each at the XY speed the projection has there."""
    state = interp.state
    clockwise = state.motion == 2
    a, b, n, offsets = PLANE_AXES[state.plane]
    plane_words = "XYZ"[a] + "XYZ"[b]
    start3 = (*state.position, state.z)
    end3 = (*end, z)
    if not block.has(plane_words + "@^") and not block.has(offsets):
        raise LineError(
            f"G{state.motion}", f"an arc needs its end point or centre words ({offsets})"
        )
    for letter in "IJK":
        if letter in block.values and letter not in offsets:
            raise LineError(
                block.text(letter),
                f"{letter} is no centre offset in the {PLANES[state.plane]} plane "
                f"(G{state.plane}: {offsets[0]} and {offsets[1]})",
            )
    plane_comp = interp.comp is not None and interp.comp.plane != 17
    if plane_comp and interp.comp.plane != state.plane:
        raise LineError(f"G{state.motion}", "an arc in another plane than cutter compensation's")
    offset3 = (*interp.offset(), interp.offset_z())
    absolute = None if state.arc_centres_incremental else (offset3[a], offset3[b])
    ps, pe = (start3[a], start3[b]), (end3[a], end3[b])
    center = _arc_center(ps, pe, block, state.units, clockwise, absolute, offsets)
    if max(abs(center[0]), abs(center[1])) > MAX_COORDINATE:
        raise LineError(block.first("R" + offsets), f"arc centre beyond +-{MAX_COORDINATE:g} in")
    radius = math.dist(ps, center)
    a0 = math.atan2(ps[1] - center[1], ps[0] - center[0])
    a1 = math.atan2(pe[1] - center[1], pe[0] - center[0])
    orient = -1.0 if clockwise else 1.0
    sweep = ((a1 - a0) * orient) % (2 * math.pi)
    sweep = sweep if sweep > 1e-12 else 2 * math.pi
    turns = block.value("P", 1.0)  # LinuxCNC: P turns, P - 1 full circles before the arc
    if turns != int(turns) or turns < 1:
        raise LineError(block.text("P"), "P must be a whole number of turns (1, 2, ...)")
    extra = int(turns) - 1
    sweep += 2 * math.pi * extra
    rise = end3[n] - start3[n]
    seconds = interp.move_time(block, math.hypot(radius * sweep, rise))
    if state.plane == 17 or plane_comp:
        # an XY arc; under cutter compensation in G18 an arc in (Z, X), offset and
        # projected when compensation ends (Interpreter.compensate)
        if plane_comp and rise:
            raise LineError(
                f"G{state.motion}", "a helix with cutter compensation in the XZ plane on"
            )
        speed = radius * sweep / seconds
        direction = "cw" if clockwise else "ccw"
        start, stop = (state.position, end) if not plane_comp else (ps, pe)
        for _ in range(extra):
            interp.moves.append((block.number, Arc(start, start, speed, center, direction)))
        interp.moves.append((block.number, Arc(start, stop, speed, center, direction)))
        return
    angles = _arc_angles(a0, orient, sweep, radius, interp.spline_tolerance)
    theta = a0 + orient * angles
    points = np.empty((angles.size, 3))
    points[:, a] = center[0] + radius * np.cos(theta)
    points[:, b] = center[1] + radius * np.sin(theta)
    points[:, n] = start3[n] + rise * angles / sweep
    points[-1] = end3
    interp.trace(block, points, seconds)


def _arc_angles(a0: float, orient: float, sweep: float, radius: float, tol: float) -> np.ndarray:
    """Angles (0 .. sweep, from the start at a0 in the direction orient) of the chords of
    an arc within ``tol`` of it, broken where the projection on either axis reverses
    (every quarter circle)."""
    step = 2 * math.acos(max(1 - tol / radius, -1.0)) if radius > tol else math.pi / 2
    quarters = [k * math.pi / 2 for k in range(1, 4 * math.ceil(sweep / (2 * math.pi)) + 1)]
    phase = (a0 * orient) % (math.pi / 2)
    edges = [0.0] + [q - phase for q in quarters if 1e-9 < q - phase < sweep - 1e-9] + [sweep]
    return np.concatenate(
        [
            np.linspace(lo, hi, max(1, math.ceil((hi - lo) / step)) + 1)[:-1]
            for lo, hi in itertools.pairwise(edges)
        ]
        + [[sweep]]
    )


def _spline(interp: Interpreter, block: Block, end: tuple[float, float]) -> tuple[float, float]:
    """G5 (cubic), G5.1 (quadratic), G5.2 (NURBS control points, up to G5.3) and G6.2
    (NURBS with knots): the curve in the plane, as chords within ``spline_tolerance``
    (its XY projection in G18/G19), at the feed; see :mod:`hydroservo.splines`."""
    state = interp.state
    code = state.motion
    a, b, n, _ = PLANE_AXES[state.plane]
    z = interp.end_z(block)
    start3 = np.array([*state.position, state.z])
    end3 = np.array([*end, z])
    units = state.units
    word = f"G{code:g}"
    if code in (5, 5.1):
        if not block.has("XYZ"[a] + "XYZ"[b]):
            raise LineError(word, f"{word} needs its end point")
        if block.has("IJ") and not (block.has("I") and block.has("J")):
            raise LineError(word, f"{word} needs both I and J, or neither")
        if code == 5.1 and not block.has("IJ"):
            raise LineError(word, "G5.1 needs I and J (the control point from the start)")
        first = (
            (block.value("I") * units, block.value("J") * units)
            if block.has("IJ")
            else interp.spline_continuation
        )
        if first is None:
            raise LineError(word, "G5 without I and J needs a G5 before it (I J continue its P Q)")
        ps, pe = start3[[a, b]], end3[[a, b]]
        control = [ps, ps + first]
        if code == 5:
            if not (block.has("P") and block.has("Q")):
                raise LineError(word, "G5 needs both P and Q (the end's control point)")
            last = np.array([block.value("P"), block.value("Q")]) * units
            control += [pe + last, pe]
            interp.spline_continuation = (-last[0], -last[1])
        else:
            control.append(pe)
        curve, lo, hi, breaks = bezier(control), 0.0, 1.0, ()
    elif code == 5.2:
        return _nurbs_point(interp, block, end3, a, b)
    else:
        return _nurbs_knot(interp, block, end3, a, b)
    _trace_curve(interp, block, curve, lo, hi, breaks, start3, end3, a, b, n)
    return (float(end3[0]), float(end3[1]))


def _trace_curve(interp, block, curve, lo, hi, breaks, start3, end3, a, b, n) -> None:
    """The curve (plane coordinates a, b) as chords, the normal axis from start to end."""
    pts = chord_points(curve, lo, hi, interp.spline_tolerance, breaks)
    points = np.empty((len(pts), 3))
    points[:, a], points[:, b] = pts[:, 0], pts[:, 1]
    points[:, n] = np.linspace(start3[n], end3[n], len(pts))
    points[0], points[-1] = start3, end3
    interp.trace(block, points, interp.move_time(block, _length(points)))
    interp.state.z = float(end3[2])


def _length(points: np.ndarray) -> float:
    return float(np.sqrt((np.diff(points, axis=0) ** 2).sum(axis=1)).sum())


def _nurbs_point(interp, block, end3, a, b) -> tuple[float, float]:
    """A G5.2 line: a control point (X Y in the plane, weight P) or, on the first line
    without them, the start's weight P; L the order (default 3)."""
    state, word = interp.state, "G5.2"
    plane_words = "XYZ"[a] + "XYZ"[b]
    if block.has(plane_words) and not (block.has(plane_words[0]) and block.has(plane_words[1])):
        raise LineError(word, f"give both {plane_words[0]} and {plane_words[1]} of a control point")
    spline = interp.spline
    if spline is None or spline["code"] != 5.2:
        start = np.array([*state.position, state.z])
        weight = block.value("P", 1.0) if not block.has(plane_words) else 1.0
        spline = interp.spline = dict(
            code=5.2, at=interp.pc, points=[start], weights=[weight], order=3
        )
    elif not block.has(plane_words) and block.has("P"):
        raise LineError(block.text("P"), "P without X and Y only for the first control point")
    if "L" in block.values:
        order = block.value("L")
        if order != int(order) or order < 2:
            raise LineError(block.text("L"), "the NURBS order L must be a whole number >= 2")
        if order > 3:  # LinuxCNC: L above 3 sets the order, else it stays 3
            spline["order"] = int(order)
    if block.has(plane_words):
        weight = block.value("P", -1.0)
        if weight <= 0:
            raise LineError(block.first("PXYZ"), "every NURBS control point needs a weight P > 0")
        spline["points"].append(end3)
        spline["weights"].append(weight)
    return state.position  # LinuxCNC: the point moves on G5.3


def _end_nurbs(interp: Interpreter, block: Block, word: Word) -> None:
    """G5.3: trace the NURBS of the G5.2 control points."""
    spline = interp.spline
    if spline is None or spline["code"] != 5.2:
        raise LineError(word.text, "G5.3 without G5.2 first")
    points, order = np.array(spline["points"]), spline["order"]
    if len(points) < order:
        raise LineError(
            word.text, f"a NURBS needs at least as many control points as its order L = {order}"
        )
    a, b, n, _ = PLANE_AXES[interp.state.plane]
    knots = clamped_uniform_knots(len(points), order)
    curve, lo, hi = nurbs(points[:, [a, b]], spline["weights"], knots, order)
    interp.spline = None
    _trace_curve(interp, block, curve, lo, hi, knots, points[0], points[-1], a, b, n)
    interp.state.position = (float(points[-1][0]), float(points[-1][1]))
    interp.state.motion = None
    interp.axes_used = True


def _nurbs_knot(interp, block, end3, a, b) -> tuple[float, float]:
    """A G6.2 line: control point X Y (in the plane) with weight R and knot K (P the order
    and Q the interpolation option on the first line), or a knot alone; the curve ends
    when the last ``order`` knots are equal."""
    state, word = interp.state, "G6.2"
    plane_words = "XYZ"[a] + "XYZ"[b]
    if block.has(plane_words) and not (block.has(plane_words[0]) and block.has(plane_words[1])):
        raise LineError(word, f"give both {plane_words[0]} and {plane_words[1]} of a control point")
    spline = interp.spline
    if spline is None or spline["code"] != 6.2:
        if "P" not in block.values:
            raise LineError(word, "give the NURBS order P on the first G6.2 line")
        spline = interp.spline = dict(code=6.2, at=interp.pc, entries=[], order=None)
    if "P" in block.values:
        order = block.value("P")
        if order != int(order) or order < 2:
            raise LineError(block.text("P"), "the NURBS order P must be a whole number >= 2")
        spline["order"] = int(order)
    if not (block.has(plane_words) or block.has("K")):
        return state.position
    entries = spline["entries"]
    if entries and block.value("R", 0.0) <= 0 and block.has(plane_words):
        raise LineError(word, "every NURBS control point needs a weight R > 0")
    if "K" not in block.values:
        raise LineError(word, "every NURBS line needs its knot K")
    entries.append(
        (end3 if block.has(plane_words) else None, block.value("R", 1.0), block.value("K"))
    )
    order = spline["order"]
    knots = [k for *_, k in entries]
    if len(entries) <= order or len(set(knots[-order:])) != 1:
        return state.position
    control = entries[: len(entries) - order]
    if any(p is None for p, *_ in control) or len(control) < order:
        raise LineError(
            word,
            f"a NURBS needs at least its order P = {order} control points before its last knots",
        )
    if any(np.diff(knots) < 0):
        raise LineError(block.text("K"), "the NURBS knots K must not decrease")
    points = np.array([p for p, *_ in control])
    curve, lo, hi = nurbs(points[:, [a, b]], [w for _, w, _ in control], knots, order)
    start3 = np.array([*state.position, state.z])
    interp.spline = None
    _trace_curve(
        interp, block, curve, lo, hi, knots, start3, points[-1], a, b, PLANE_AXES[state.plane][2]
    )
    state.motion = None
    return (float(points[-1][0]), float(points[-1][1]))


def _cycle(interp: Interpreter, block: Block, end: tuple[float, float]) -> tuple[float, float]:
    """A canned cycle (G73, G81-G89): at each hole a rapid in XY, then the command holds
    while Z drills: the plunge from R to Z at the feed, the P dwell (G82, G86, G88, G89),
    the retract at the rapid speed (pecks and the G98 rise above R are not timed).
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
    return point


def _arc_center(
    start: tuple[float, float],
    end: tuple[float, float],
    block: Block,
    scale: float,
    clockwise: bool,
    absolute_offset: tuple[float, float] | None = None,
    letters: str = "IJ",
) -> tuple[float, float]:
    """The centre of an arc in its plane's coordinates, given by its R radius or its
    centre offsets ``letters`` (I/J in G17, K/I in G18, J/K in G19) from the start (or, with
    ``absolute_offset``, G90.1, as a point in the work coordinates)."""
    if "R" in block.values:
        r = block.value("R") * scale
        chord = math.dist(start, end)
        if chord == 0:
            raise LineError(
                block.text("R"), "an R arc needs distinct end points (use I/J for a full circle)"
            )
        if chord > 2 * abs(r) * (1 + ARC_RADIUS_TOLERANCE):
            raise LineError(
                block.text("R"),
                f"arc radius does not fit its end points "
                f"(radius {abs(r):.6g} in, chord {chord:.6g} in)",
            )
        half = chord / 2
        # a half circle written with R: its chord is the diameter up to rounding (the
        # centre within 1e-6 r of the chord's middle is on it, so tangents meet exactly)
        h2 = r * r - half * half
        h = math.sqrt(h2) if h2 > 1e-12 * r * r else 0.0
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        ux, uy = (end[0] - start[0]) / chord, (end[1] - start[1]) / chord
        # Centre to the right of the chord for a short clockwise arc, left for ccw.
        side = -1.0 if clockwise else 1.0
        if r < 0:
            side = -side
        return (mx - side * h * uy, my + side * h * ux)
    if not block.has(letters):
        raise LineError(
            "G2" if clockwise else "G3",
            f"an arc needs {letters[0]}/{letters[1]} centre offsets or an R radius",
        )
    base = start if absolute_offset is None else absolute_offset
    cx = base[0] + block.value(letters[0], 0.0) * scale
    cy = base[1] + block.value(letters[1], 0.0) * scale
    r0, r1 = math.dist(start, (cx, cy)), math.dist(end, (cx, cy))
    # LinuxCNC's rule (interp_arc.cc): refuse when the radii differ by more than 100
    # times the tolerance, or by more than the tolerance and 0.1 % of the radius.
    tolerance = ARC_CENTRE_TOLERANCE_IN if scale == 1.0 else ARC_CENTRE_TOLERANCE_MM * MM
    error = abs(r1 - r0)
    if (
        min(r0, r1) < 1e-9
        or error > 100 * tolerance
        or (error > tolerance and error > ARC_RELATIVE_TOLERANCE * max(r0, r1))
    ):
        raise LineError(
            block.first(letters),
            f"arc radius does not fit its end points (start radius {r0:.6g} in, "
            f"end radius {r1:.6g} in; a CNC accepts a difference up to "
            f"{tolerance:.3g} in or 0.1 %)",
        )
    chord = math.dist(start, end)
    if error > 1e-12 and chord > 0:
        # Within the tolerance LinuxCNC runs a spiral; the contour's arcs are circular, so
        # the arc is the one through both end points whose centre is nearest the given one
        # (off the spiral by at most half the radius difference).
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        nx, ny = -(end[1] - start[1]) / chord, (end[0] - start[0]) / chord
        along = (cx - mx) * nx + (cy - my) * ny
        if error > 1e-6:
            warnings.warn(
                "arcs whose end radius differs from the start radius (within a CNC's "
                "tolerance) run as the arc through both end points with the centre "
                "nearest the programmed one",
                Notice,
                stacklevel=2,
            )
        return (mx + along * nx, my + along * ny)
    return (cx, cy)


Interpreter.G_CODES.update(
    {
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
        98: _no_effect,
        99: _no_effect,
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
)
Interpreter.M_CODES.update(
    {
        **dict.fromkeys(range(200), _no_effect),
        2: _end_program,
        30: _end_program,
        98: _call_m98,
        99: _return_m99,
    }
)
Interpreter.MOTIONS.update(
    {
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
)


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
    return Interpreter(
        source,
        rapid_in_per_min,
        rapid_accel,
        tool_radius=tool_radius,
        tool_table=tool_table,
        hal=hal,
        subroutine_path=[Path(p) for p in subroutine_path or []],
        spline_tolerance=spline_tolerance,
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
        (:func:`hydroservo.tool_table.read_tool_table`).
    hal, subroutine_path, spline_tolerance
        As for :func:`parse_gcode`.

    Returns
    -------
    Contour
    """
    path = Path(path)
    text = files.read_text(path, "G-code")
    if isinstance(tool_table, str | Path):
        from .tool_table import read_tool_table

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
    )
