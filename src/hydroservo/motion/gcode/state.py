"""The G-code reader's modal state and the tables of its codes.

:class:`ModalState` is what the controller remembers from block to block (units, distance
mode, arc-centre mode, plane, motion mode, feed, position); the tables say which codes
form each modal group (RS274/NGC: at most one of a group on a line), which run after the
line's modal codes (``NON_MODAL``), the planes and their axes, the coordinate systems and
the codes refused outright. ``Handler`` is the type of a code's handler in the
interpreter's tables (:mod:`hydroservo.motion.gcode.codes`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from hydroservo.motion.gcode.words import Block, Word

if TYPE_CHECKING:
    from hydroservo.motion.gcode.interpreter import Interpreter

__all__ = [
    "ModalState",
    "Handler",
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


Handler = Callable[["Interpreter", Block, Word], None]
