"""The G-code reader's state: what one run knows and changes, and the tables of its codes.

:class:`ReaderState` is everything a run of the reader holds: its options, the modal state
(:class:`ModalState`: what the controller remembers from block to block, units, distance
mode, arc-centre mode, plane, motion mode, feed, position), the parameters, the moves read
so far, cutter compensation while it is on (:class:`Compensation`), the program's lines
with their O-word lines (:class:`Control`) and Fanuc macro statements (:class:`Statement`)
paired once, and the call stack (:class:`Frame`). The handlers of the codes
(:mod:`hydroservo.motion.gcode.codes` and the families it gathers) receive it and change
it; :class:`hydroservo.motion.gcode.interpreter.Interpreter` makes one per run and passes
it. ``Handler`` and ``Motion`` are the types of the handlers in the interpreter's tables.

The tables say which codes form each modal group (RS274/NGC: at most one of a group on a
line), which run after the line's modal codes (``NON_MODAL``), the planes and their axes,
the coordinate systems and the codes refused outright.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hydroservo.errors import Notice
from hydroservo.motion.gcode.expressions import Evaluator, Parameters
from hydroservo.motion.gcode.words import Block, LineError, Word
from hydroservo.motion.segments import Segment

__all__ = [
    "ReaderState",
    "ModalState",
    "Compensation",
    "Control",
    "Statement",
    "Frame",
    "Handler",
    "Motion",
    "MM",
    "PROBES",
    "REFUSED_G",
    "CANNED_CYCLES",
    "NON_MODAL",
    "SPLINES",
    "PLANES",
    "PLANE_AXES",
    "COORDINATE_SYSTEMS",
    "MODAL_GROUPS",
]

MM = 1.0 / 25.4  # in per mm: the units of G21

# Whole features refused before anything else on their line is looked at.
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
PROBES = (31, 38.2, 38.3, 38.4, 38.5)  # G31: the probe (skip) of Fanuc and Mach3
CANNED_CYCLES = (73, 74, 81, 82, 83, 84, 85, 86, 87, 88, 89)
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
    retract_to_r : bool
        G99: a canned cycle ends at its R level; G98 (the default): at the higher of R and
        the Z it started from.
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
    retract_to_r: bool = False


@dataclass
class Compensation:
    """Cutter compensation while it is on: its side and radius, where its moves start in
    ``ReaderState.moves``, the word to name for each of them, and where G40 was read."""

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


@dataclass
class Control:
    """One O-word line: its label, keyword and the text after the keyword
    (:mod:`hydroservo.motion.gcode.flow`)."""

    label: str
    keyword: str
    rest: str
    word: str
    values: list[Evaluator] | LineError | None = None  # the [ ] values after the keyword


@dataclass
class Statement:
    """One Fanuc macro statement (:mod:`hydroservo.motion.gcode.fanuc`): its kind
    (``goto``, ``if-goto``, ``if-then``, ``while``, ``do``, ``end``), the word named in
    messages, and what it evaluates."""

    kind: str
    word: str
    condition: Evaluator | None = None
    target: Evaluator | None = None
    then: str = ""  # the statement after THEN
    loop: int = 0  # the m of DO m / END m
    compiled: object = field(default=None, repr=False)  # the THEN statement, read once


@dataclass
class Frame:
    """A subroutine call (O-word ``call``, M98 or G65) on the call stack."""

    kind: str  # "sub", "m98", "g65" (a macro call, its locals on the parameter stack) or "main"
    return_to: int
    start: int = 0
    repeats: int = 1
    counters: dict[int, int] = field(default_factory=dict)
    arguments: dict[int, float] | None = None  # a macro call's #1..#26, for each repeat


@dataclass(eq=False, kw_only=True)
class ReaderState:
    """Everything one run of the G-code reader knows and changes: the handlers of the codes
    receive it (with the block and the word) and change it.

    Attributes
    ----------
    source : str
        The file (or name) named in every message.
    rapid_speed : float
        Speed of a rapid move (G0), in/s.
    rapid_accel : float
        Acceleration of a rapid's rest-to-rest profile, in/s^2 (0: a velocity step).
    spline_tolerance : float
        Largest distance, in, of the chords that replace a spline or the XY projection of
        an arc in G18/G19 from the curve.
    max_repeated_lines : int
        Most lines run again before the program is refused as an endless loop
        (:mod:`hydroservo.motion.gcode.loops`).
    tool_radius : float or None
        Tool radius, in, for cutter compensation without a tool-table entry.
    tool_table : dict of int to float
        Tool number -> diameter, in, for the D word of G41/G42.
    hal : dict of str to float
        Values of the HAL pins the program reads (``#<_hal[pin]>``), by lower-case name.
    subroutine_path : list of Path
        Folders searched after the program's own for ``name.ngc`` (``o<name> call``).
    block_skip : frozenset of int
        The block-skip switches that are on (1..9).
    state : ModalState
        The modes and the current point.
    params : Parameters
        The ``#`` parameters (the interpreter gives them the read-only system parameters
        of :mod:`hydroservo.motion.gcode.system`).
    moves : list of (int, Segment)
        The segments read so far, rapids included, each with its line number.
    z_only : list of (int, str)
        Feed moves along Z alone: their line and Z word.
    held_seconds : float
        Every hold so far (dwells, drilling, Z moves), s.
    comp : Compensation or None
        Cutter compensation while it is on (G41/G42), or until the move after G40.
    spline : dict or None
        The G5.2 / G6.2 points read so far.
    spline_continuation : tuple of float, or None
        G5: the -P, -Q of the G5 before, which I and J continue.
    machine_coordinates : bool
        G53 on the line being executed.
    axes_used : bool
        A non-modal code (G28, G92, ...) took the line's axis words: no motion.
    lines : list of (int, str)
        The program's lines (number, text), the subroutine files' lines after them.
    files : list of (int, str)
        (first line index, file) of the program and each subroutine file read.
    controls : dict
        Line index -> its O-word line (:class:`Control`), Fanuc macro statement
        (:class:`Statement`) or Fanuc program number (str).
    closer, branches, owner : dict
        The O-word and DO lines paired: opener -> its closer, an if -> its elseif, else
        and endif lines, a line -> the opener it belongs to.
    subs, programs : dict of str to int
        Subroutine label -> its ``sub`` line; Fanuc program number -> its line.
    sequence : tuple or None
        (lines read, N number -> the lines that begin with it), at the first GOTO.
    program_starts : list of int
        The first lines of files and O programs.
    loops : list of (int, int)
        Fanuc DO ... END: (DO line, END line).
    fanuc_program : bool
        The program has Fanuc macro statements or G65 calls.
    frames : list of Frame
        The call stack, the main program first.
    pc : int
        The line index being executed.
    jump : tuple or None
        An M98 call or M99 return on the line being executed: (kind, P, L).
    started : bool
        A line of the main program ran (its O number is behind).
    notices : list of str
        Said to the user, kept for the contour.
    noticed, probe_noticed : bool
        The notices said once (ignored axes, probing) have been.
    """

    source: str
    rapid_speed: float
    rapid_accel: float
    spline_tolerance: float
    max_repeated_lines: int
    tool_radius: float | None = None
    tool_table: dict[int, float] = field(default_factory=dict)
    hal: dict[str, float] = field(default_factory=dict)
    subroutine_path: list[Path] = field(default_factory=list)
    block_skip: frozenset[int] = frozenset()
    # the modes, the parameters and the moves
    state: ModalState = field(default_factory=ModalState)
    params: Parameters = field(default_factory=Parameters)
    moves: list[tuple[int, Segment]] = field(default_factory=list)
    z_only: list[tuple[int, str]] = field(default_factory=list)
    held_seconds: float = 0.0
    comp: Compensation | None = None
    spline: dict | None = None
    spline_continuation: tuple[float, float] | None = None
    machine_coordinates: bool = False
    axes_used: bool = False
    # the program's lines and their structure (``read_program``), the call stack
    lines: list[tuple[int, str]] = field(default_factory=list)
    files: list[tuple[int, str]] = field(default_factory=list)
    controls: dict[int, Control | Statement | str] = field(default_factory=dict)
    closer: dict[int, int] = field(default_factory=dict)
    branches: dict[int, list[int]] = field(default_factory=dict)
    owner: dict[int, int] = field(default_factory=dict)
    subs: dict[str, int] = field(default_factory=dict)
    programs: dict[str, int] = field(default_factory=dict)
    sequence: tuple[int, dict[int, list[int]]] | None = None
    program_starts: list[int] = field(default_factory=list)
    loops: list[tuple[int, int]] = field(default_factory=list)
    fanuc_program: bool = False
    frames: list[Frame] = field(default_factory=list)
    # the line being executed, and what was said
    pc: int = 0
    jump: tuple[str, float, int] | None = None
    started: bool = False
    notices: list[str] = field(default_factory=list)
    noticed: bool = False
    probe_noticed: bool = False

    def read_program(self, lines: list[tuple[int, str]]) -> None:
        """Begin a run of the program ``lines``: its structure not yet read."""
        self.lines = lines
        self.files = [(0, self.source)]
        self.controls = {}
        self.closer = {}
        self.branches = {}
        self.owner = {}
        self.subs = {}
        self.programs = {}
        self.sequence = None
        self.program_starts = []
        self.loops = []
        self.fanuc_program = False

    @property
    def compensating(self) -> bool:
        """Cutter compensation is on (G41/G42 read, no G40 since)."""
        return self.comp is not None and self.comp.exit_at is None

    def file_of(self, pc: int) -> str:
        """The file line ``pc`` was read from (the program, or a subroutine's file)."""
        return next(name for start, name in reversed(self.files) if start <= pc)

    def notice(self, message: str) -> None:
        """Tell the user ``message`` (a :class:`~hydroservo.errors.Notice`), and keep it for
        the contour's ``notices`` (JSON outputs carry them)."""
        self.notices.append(message)
        warnings.warn(message, Notice, stacklevel=3)


Handler = Callable[[ReaderState, Block, Word], None]
"""A code's handler: it changes the reader's state for the code ``Word`` on ``Block``."""
Motion = Callable[..., "tuple[float, float] | None"]
"""A motion mode's motion: of the reader's state, the block, the XY end point and (but for
canned cycles and splines) the end Z; it may return the final XY point (None: the end)."""
