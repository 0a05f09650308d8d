"""What a G-code program runs outside its contour's timing, named in a notice.

The contour (:meth:`hydroservo.motion.gcode.interpreter.Interpreter.contour`) runs from the first
XY feed move to the last; between them every block a CNC executes is timed: feed moves and rapids
are segments, and what holds the XY command (a dwell, a canned cycle's drilling, a move
along Z alone, a spindle-synchronised tap) adds its seconds to the segment before it. What
lies outside that stretch is not in the timing:

- before the first XY feed move the tool is positioned (rapids and Z moves: not named);
  anything else there (a canned cycle, a dwell) is named in a notice;
- everything after the last XY feed move is named in a notice, with its lines and seconds
  (a dwell or a move along Z right after it, with no rapid between, holds the contour's
  last segment and is timed);
- M0 and M60 stop the program until the operator goes on: the wait is not timed, and is
  named.

:class:`TimingLog` keeps, block by block, what the interpreter ran since the last XY feed
move (a list cleared at each one, so a long program does not grow it) and the notable
blocks before the first one.
"""

from __future__ import annotations

from dataclasses import dataclass

from hydroservo.motion.gcode.state import CANNED_CYCLES
from hydroservo.motion.gcode.words import Block

__all__ = ["TimingLog", "OPERATOR_STOPS", "describe"]

OPERATOR_STOPS = (0, 60)  # M0 program stop, M60 pallet change stop (M1: only with its switch)


@dataclass(frozen=True)
class _Entry:
    """One block run outside the XY feed moves: its line, what it did (``kind``: a label
    for the notice), its seconds (rapids and holds) and whether it moved in XY."""

    line: int
    kind: str
    seconds: float
    moved: bool


def _lines(numbers: list[int]) -> str:
    """``[5, 6, 7, 9]`` -> ``"lines 5-7, 9"``."""
    unique = sorted(set(numbers))
    runs, start = [], unique[0]
    for prev, cur in zip(unique, [*unique[1:], None]):
        if cur != prev + 1:
            runs.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = cur
    return ("line " if len(unique) == 1 else "lines ") + ", ".join(runs)


def _listed(entries: list[_Entry]) -> str:
    """The entries by kind, in the order first met: ``G81 drilling (lines 5-7), ...``."""
    kinds: dict[str, list[int]] = {}
    for entry in entries:
        kinds.setdefault(entry.kind, []).append(entry.line)
    return ", ".join(f"{kind} ({_lines(lines)})" for kind, lines in kinds.items())


def describe(block: Block, motion: int | float | None, moved: bool, z_moved: bool) -> str:
    """What a block that is no XY feed move did, for the notice."""
    if motion in CANNED_CYCLES:
        return f"canned cycle G{motion:g}"
    if any(w.code == 4 for w in block.g_codes):
        return "dwell G4"
    if moved:
        return "rapids"
    if z_moved:
        return "moves along Z"
    return f"holds (G{motion:g})" if motion is not None else "holds"


class TimingLog:
    """The blocks of one run outside its XY feed moves (see the module docstring)."""

    def __init__(self):
        self.fed = False  # an XY feed move has been read
        self.last_feed_line = 0
        self.first_feed_line = 0
        self.leading: list[_Entry] = []  # before the first XY feed move: the notable ones
        self.since: list[_Entry] = []  # since the last XY feed move
        self.stops: list[int] = []  # lines of M0 / M60

    def fed_block(self, line: int) -> None:
        """A block that added an XY feed move."""
        if not self.fed:
            self.fed, self.first_feed_line = True, line
            self.leading = [e for e in self.since if e.kind not in ("rapids", "moves along Z")]
        self.since.clear()
        self.last_feed_line = line

    def other_block(self, line: int, kind: str, seconds: float, moved: bool) -> None:
        """A block that moved or held but added no XY feed move."""
        self.since.append(_Entry(line, kind, seconds, moved))

    def notices(self, source: str) -> list[str]:
        """The notices of the run, once it has ended (at least one XY feed move read)."""
        found = []
        if self.leading:
            seconds = sum(e.seconds for e in self.leading)
            found.append(
                f"{source}: before the first XY feed move (line {self.first_feed_line}) the "
                f"program runs {_listed(self.leading)}: {seconds:.4g} s not in the contour or "
                "its timing (the rapids and Z moves there, which position the tool, are "
                "left out too)"
            )
        # right after the last feed move, holds (with no rapid before them) extend its
        # segment's dwell: they are timed; from the first move on nothing is
        untimed, attached = [], True
        for entry in self.since:
            attached = attached and not entry.moved
            if not attached:
                untimed.append(entry)
        if untimed:
            seconds = sum(e.seconds for e in untimed)
            found.append(
                f"{source}: after the last XY feed move (line {self.last_feed_line}) the "
                f"program runs {_listed(untimed)}: {seconds:.4g} s not in the contour or its "
                "timing"
            )
        if self.stops:
            found.append(
                f"{source}: {_lines(self.stops)}: M0/M60 stop the program until the operator "
                "goes on; the wait is not in the timing"
            )
        return found
