"""Fanuc Custom Macro B control flow for the G-code interpreter.

The statements of Fanuc's macro B (also read by Haas, Mitsubishi and Okuma-OSP's Fanuc
mode), each one a block of its own after an optional sequence number ``N``; spaces are
optional (``IF[#139EQ1]GOTO20``):

- ``GOTO n`` (``n`` a number, ``#i`` or ``[expression]``): go on at the block numbered
  ``Nn`` of the same program (the main program, or the ``O`` subprogram the statement is
  in), searched from the next block to the program's end, then from its start (the first
  found: a number given twice is found forward first). No such block: refused, as the
  control stops with an alarm;
- ``IF [condition] GOTO n``: the same when the condition holds, else the next block;
- ``IF [condition] THEN #i = expression``: the assignment when the condition holds;
- ``WHILE [condition] DO m`` ... ``END m`` (``m`` 1, 2 or 3): the blocks between, as long
  as the condition holds; ``DO m`` ... ``END m`` without ``WHILE``: for ever (a GOTO
  leaves it). Loops nest three deep (DO1, DO2, DO3; a loop inside another takes another
  number); ranges may not cross, and a GOTO may leave a loop but not enter one (the
  control's alarms: refused with the line).

Conditions and expressions are the ``[ ]`` expressions of :mod:`hydroservo.motion.gcode.expressions`
(``EQ NE GT GE LT LE``, ``AND OR XOR``, the functions); ``#0`` is Fanuc's vacant value
(:class:`hydroservo.motion.gcode.expressions.Parameters`). :class:`FanucFlowMixin` holds the
:class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods:
:meth:`FanucFlowMixin.fanuc_statement` reads a statement once (from ``ControlFlowMixin.analyse``),
:meth:`~FanucFlowMixin.statement` runs it.
"""

from __future__ import annotations

import bisect
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from hydroservo.motion.gcode.expressions import Compiler, Evaluator, ExprError
from hydroservo.motion.gcode.state import CANNED_CYCLES
from hydroservo.motion.gcode.words import LineError, _printable, compile_line

if TYPE_CHECKING:
    from hydroservo.motion.gcode.interpreter import Interpreter

__all__ = ["FanucFlowMixin", "Statement", "MAX_LOOP_NESTING", "MAX_SEQUENCE_NUMBER"]

MAX_LOOP_NESTING = 3  # DO1, DO2, DO3
MAX_SEQUENCE_NUMBER = 99_999_999  # Fanuc 30i: 8 digits (older controls: 5)

_STATEMENT = re.compile(r"(?:N\s*(\d+)\s*)?(IF|WHILE|GOTO|DO|END)(?![A-Z_])", re.I | re.A)
_SEQUENCE = re.compile(r"N\s*(\d+)", re.I | re.A)
_LOOP_NUMBER = re.compile(r"\s*(\d+)\s*$", re.A)


@dataclass
class Statement:
    """One Fanuc macro statement: its kind (``goto``, ``if-goto``, ``if-then``, ``while``,
    ``do``, ``end``), the word named in messages, and what it evaluates."""

    kind: str
    word: str
    condition: Evaluator | None = None
    target: Evaluator | None = None
    then: str = ""  # the statement after THEN
    loop: int = 0  # the m of DO m / END m
    compiled: object = field(default=None, repr=False)  # the THEN statement, read once


class FanucFlowMixin:
    """The :class:`hydroservo.motion.gcode.interpreter.Interpreter`'s Fanuc macro B statements (its
    ``lines``, ``controls``, ``closer``, ``owner``, ``program_starts`` and ``loops``, set
    up by ``Interpreter.run`` and ``ControlFlowMixin.analyse``; ``sequence``, the N
    numbers, read at the first GOTO)."""

    # --- reading (once) --------------------------------------------------------------
    def fanuc_statement(self: Interpreter, i: int, line: str, stack: list[int]) -> bool:
        """Read line ``i`` if it is a macro statement (pairing DO with END on ``stack``, the
        open DOs); whether it was one."""
        match = _STATEMENT.match(line)
        if match is None:
            return False
        kind, pos = match.group(2).upper(), match.end()
        try:
            statement = self._read_statement(kind, line, pos, _word(line, match.start(2)))
        except ExprError as exc:
            raise _at(LineError(_word(line, match.start(2)), str(exc)), i) from None
        except LineError as exc:
            raise _at(exc, i) from None
        self.controls[i] = statement
        self.fanuc_program = True
        if statement.kind in ("while", "do"):
            self._open_loop(i, statement, stack)
        elif statement.kind == "end":
            self._close_loop(i, statement, stack)
        return True

    def _read_statement(self, kind: str, line: str, pos: int, word: str) -> Statement:
        if kind in ("DO", "END"):
            return Statement(kind.lower(), word, loop=_loop_number(line[pos:], word))
        compiler = Compiler(line, pos)
        if kind == "GOTO":
            target = compiler.value()
            _at_end(compiler, word)
            return Statement("goto", word, target=target)
        compiler.skip()
        if not compiler.peek("["):
            raise LineError(word, f"{kind} needs a [condition]")
        condition = compiler.value()
        compiler.skip()
        rest = line[compiler.pos :]
        head = rest[:4].upper()
        if kind == "WHILE":
            if head[:2] != "DO":
                raise LineError(word, "WHILE [condition] needs DO 1, 2 or 3 after it")
            return Statement("while", word, condition, loop=_loop_number(rest[2:], word))
        if head == "GOTO":
            compiler.pos += 4
            target = compiler.value()
            _at_end(compiler, word)
            return Statement("if-goto", word, condition, target=target)
        if head == "THEN":
            then = rest[4:].strip()
            if not then.startswith("#"):
                raise LineError(word, "IF [condition] THEN takes an assignment: #i = value")
            return Statement("if-then", word, condition, then=then)
        raise LineError(word, "IF [condition] needs GOTO n or THEN #i = value after it")

    def _open_loop(self: Interpreter, i: int, statement: Statement, stack: list[int]) -> None:
        for j in stack:
            if self.controls[j].loop == statement.loop:
                line = self.lines[j][0]
                raise _at(
                    LineError(
                        statement.word,
                        f"DO{statement.loop} inside the loop DO{statement.loop} of line {line}: "
                        "a loop inside another takes another number (1, 2, 3)",
                    ),
                    i,
                )
        stack.append(i)  # at most three deep: each open loop has its own number, 1..3

    def _close_loop(self: Interpreter, i: int, statement: Statement, stack: list[int]) -> None:
        m = statement.loop
        if not stack or self.controls[stack[-1]].loop != m:
            opener = next((j for j in stack if self.controls[j].loop == m), None)
            if opener is None:
                raise _at(LineError(statement.word, f"END{m} without its DO{m}"), i)
            inner = self.controls[stack[-1]]
            raise _at(
                LineError(
                    statement.word,
                    f"END{m} closes the DO{m} of line {self.lines[opener][0]} across the "
                    f"DO{inner.loop} of line {self.lines[stack[-1]][0]} (loop ranges may "
                    "not cross)",
                ),
                i,
            )
        opener = stack.pop()
        self.closer[opener] = i
        self.owner[i] = opener
        self.loops.append((opener, i))

    def unclosed_loops(self: Interpreter, stack: list[int]) -> None:
        """At a program's end: refuse a DO without its END."""
        if stack:
            statement = self.controls[stack[-1]]
            raise _at(
                LineError(
                    statement.word,
                    f"DO{statement.loop} has no END{statement.loop} in its program",
                ),
                stack[-1],
            )

    # --- system variables ------------------------------------------------------------
    def fanuc_system_variable(self: Interpreter, ref: int) -> float | None:
        """Fanuc's read-only system variables that a macro reads to save and restore the
        modes or to start from the current point: #4001-#4015 the modal G codes (group
        01 motion, 02 plane, 03 G90/G91, 05 feed mode, 06 units, 07 cutter compensation,
        09 canned cycle, 10 return level, 13 spindle mode, 14 work offset, 15 path
        mode), #4109 F, #4119 S, #5001-#5003 and #5041-#5043 the current point in work
        coordinates (program units; the command has no lag). None for any other."""
        state = self.state
        if ref in (5001, 5002, 5041, 5042):
            return self.program_point()[(ref - 1) % 10]
        if ref in (5003, 5043):
            return (state.z - self.offset_z()) / state.units
        if ref == 4001:
            if state.motion not in (0, 1, 2, 3):
                raise ExprError(
                    "#4001 (the group 01 motion code) is not known here (a canned cycle, "
                    "a spline or no motion mode is in effect)"
                )
            return float(state.motion)
        if ref == 4014 and state.coordinate_system > 6:
            raise ExprError("#4014: G59.1-G59.3 have no Fanuc group 14 code")
        comp = 40 if self.comp is None else (41 if self.comp.side == "left" else 42)
        values = {
            4002: state.plane,
            4003: 90 if state.absolute else 91,
            4005: state.feed_mode,
            4006: 20 if state.units == 1.0 else 21,
            4007: comp,
            4009: state.motion if state.motion in CANNED_CYCLES else 80,
            4010: 99 if state.retract_to_r else 98,
            4013: 96 if state.css else 97,
            4014: 53 + state.coordinate_system,
            4015: 61 if state.exact_stop else 64,
            4109: (state.feed or 0.0) * 60.0 / state.units,
            4119: state.spindle,
        }
        value = values.get(ref)
        return None if value is None else float(value)

    # --- running ---------------------------------------------------------------------
    def statement(self: Interpreter, pc: int, statement: Statement) -> int:
        """Run the macro statement of line ``pc``; the next line to run."""
        kind = statement.kind
        if kind == "do":
            return pc + 1
        if kind == "end":
            return self.owner[pc]
        if kind == "goto":
            return self.go_to(pc, statement)
        holds = self._holds(statement)
        if kind == "while":
            return pc + 1 if holds else self.closer[pc] + 1
        if kind == "if-goto":
            return self.go_to(pc, statement) if holds else pc + 1
        if holds:  # if-then
            if statement.compiled is None:
                statement.compiled = compile_line(statement.then)
            words, settings = statement.compiled(self.params)
            if words:
                raise LineError(
                    statement.word,
                    f"THEN takes one assignment (#i = value), not the word '{words[0].text}'",
                )
            self.assign(settings)
        return pc + 1

    def sequence_numbers(self: Interpreter) -> dict[int, list[int]]:
        """N number -> the lines that begin with it (read at the first GOTO, and again
        when a subroutine file has added lines since)."""
        if self.sequence is None or self.sequence[0] != len(self.lines):
            index: dict[int, list[int]] = {}
            for i, (_, line) in enumerate(self.lines):
                if line[:1] in "Nn":
                    number = _SEQUENCE.match(line)
                    if number:
                        index.setdefault(int(number.group(1)), []).append(i)
            self.sequence = (len(self.lines), index)
        return self.sequence[1]

    def _holds(self: Interpreter, statement: Statement) -> bool:
        try:
            return statement.condition(self.params) != 0
        except ExprError as exc:
            raise LineError(statement.word, str(exc)) from None

    def go_to(self: Interpreter, pc: int, statement: Statement) -> int:
        """The line of the block ``N<target>`` in the program of line ``pc``: searched
        forward from the next line, then from the program's start. Refuses a number not
        there, or a block inside a loop that line ``pc`` is not in."""
        try:
            value = statement.target(self.params)
        except ExprError as exc:
            raise LineError(statement.word, str(exc)) from None
        return self.sequence_line(pc, value, statement.word, "GOTO")

    def sequence_line(self: Interpreter, pc: int, value: float, word: str, what: str) -> int:
        """The line of the block ``N<value>`` for a jump from line ``pc`` (``what``: GOTO,
        M99 P) within its program, as :meth:`go_to` finds it."""
        number = round(value)
        if abs(value - number) > 1e-6 or not 1 <= number <= MAX_SEQUENCE_NUMBER:
            raise LineError(
                word,
                f"{what} {value:g}: a sequence number is a whole number 1..{MAX_SEQUENCE_NUMBER}",
            )
        k = bisect.bisect_right(self.program_starts, pc)
        start = self.program_starts[k - 1] if k else 0
        end = self.program_starts[k] if k < len(self.program_starts) else len(self.lines)
        found = [j for j in self.sequence_numbers().get(number, ()) if start <= j < end]
        if not found:
            raise LineError(word, f"{what} {number}: no block N{number} in this program")
        target = next((j for j in found if j > pc), found[0])
        for opener, closer in self.loops:
            if opener < target <= closer and not opener <= pc <= closer:
                raise LineError(
                    word,
                    f"{what} {number} enters the loop DO{self.controls[opener].loop} of line "
                    f"{self.lines[opener][0]} (a jump may leave a loop, not enter one)",
                )
        return target


def _word(line: str, start: int) -> str:
    """The statement as written from ``start``, for a message."""
    return _printable(line[start:].strip())


def _at(err: LineError, i: int) -> LineError:
    err.at = i
    return err


def _at_end(compiler: Compiler, word: str) -> None:
    compiler.skip()
    if compiler.pos < len(compiler.text):
        rest = compiler.text[compiler.pos :].strip()
        raise LineError(word, f"cannot read '{_printable(rest)}' after the statement")


def _loop_number(text: str, word: str) -> int:
    match = _LOOP_NUMBER.match(text)
    if match is None or not 1 <= int(match.group(1)) <= MAX_LOOP_NESTING:
        raise LineError(word, "a loop's number (DO m, END m) is 1, 2 or 3")
    return int(match.group(1))
