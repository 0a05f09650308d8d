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
(:class:`hydroservo.motion.gcode.expressions.Parameters`); ``#3000 = n`` raises the
control's alarm n (:func:`assign`). The functions here are of the reader's state
(:class:`hydroservo.motion.gcode.state.ReaderState`: its ``lines``, ``controls``,
``closer``, ``owner``, ``program_starts`` and ``loops``; ``sequence``, the N numbers, read at
the first GOTO): :func:`fanuc_statement` reads a statement once (from
:func:`hydroservo.motion.gcode.flow.analyse`), :func:`run_statement` runs it. Fanuc's system
variables are in :mod:`hydroservo.motion.gcode.system`.
"""

from __future__ import annotations

import bisect
import re

from hydroservo.motion.gcode.expressions import Compiler, ExprError
from hydroservo.motion.gcode.state import ReaderState, Statement
from hydroservo.motion.gcode.words import LineError, _printable, compile_line

__all__ = [
    "fanuc_statement",
    "unclosed_loops",
    "run_statement",
    "assign",
    "sequence_line",
    "MAX_LOOP_NESTING",
    "MAX_SEQUENCE_NUMBER",
]

MAX_LOOP_NESTING = 3  # DO1, DO2, DO3
MAX_SEQUENCE_NUMBER = 99_999_999  # Fanuc 30i: 8 digits (older controls: 5)

_STATEMENT = re.compile(r"(?:N\s*(\d+)\s*)?(IF|WHILE|GOTO|DO|END)(?![A-Z_])", re.I | re.A)
_SEQUENCE = re.compile(r"N\s*(\d+)", re.I | re.A)
_LOOP_NUMBER = re.compile(r"\s*(\d+)\s*$", re.A)


# --- reading (once) --------------------------------------------------------------
def fanuc_statement(reader: ReaderState, i: int, line: str, stack: list[int]) -> bool:
    """Read line ``i`` if it is a macro statement (pairing DO with END on ``stack``, the
    open DOs); whether it was one."""
    match = _STATEMENT.match(line)
    if match is None:
        return False
    kind, pos = match.group(2).upper(), match.end()
    try:
        statement = _read_statement(kind, line, pos, _word(line, match.start(2)))
    except ExprError as exc:
        raise _at(LineError(_word(line, match.start(2)), str(exc)), i) from None
    except LineError as exc:
        raise _at(exc, i) from None
    reader.controls[i] = statement
    reader.fanuc_program = True
    if statement.kind in ("while", "do"):
        _open_loop(reader, i, statement, stack)
    elif statement.kind == "end":
        _close_loop(reader, i, statement, stack)
    return True


def _read_statement(kind: str, line: str, pos: int, word: str) -> Statement:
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


def _open_loop(reader: ReaderState, i: int, statement: Statement, stack: list[int]) -> None:
    for j in stack:
        if reader.controls[j].loop == statement.loop:
            line = reader.lines[j][0]
            raise _at(
                LineError(
                    statement.word,
                    f"DO{statement.loop} inside the loop DO{statement.loop} of line {line}: "
                    "a loop inside another takes another number (1, 2, 3)",
                ),
                i,
            )
    stack.append(i)  # at most three deep: each open loop has its own number, 1..3


def _close_loop(reader: ReaderState, i: int, statement: Statement, stack: list[int]) -> None:
    m = statement.loop
    if not stack or reader.controls[stack[-1]].loop != m:
        opener = next((j for j in stack if reader.controls[j].loop == m), None)
        if opener is None:
            raise _at(LineError(statement.word, f"END{m} without its DO{m}"), i)
        inner = reader.controls[stack[-1]]
        raise _at(
            LineError(
                statement.word,
                f"END{m} closes the DO{m} of line {reader.lines[opener][0]} across the "
                f"DO{inner.loop} of line {reader.lines[stack[-1]][0]} (loop ranges may "
                "not cross)",
            ),
            i,
        )
    opener = stack.pop()
    reader.closer[opener] = i
    reader.owner[i] = opener
    reader.loops.append((opener, i))


def unclosed_loops(reader: ReaderState, stack: list[int]) -> None:
    """At a program's end: refuse a DO without its END."""
    if stack:
        statement = reader.controls[stack[-1]]
        raise _at(
            LineError(
                statement.word,
                f"DO{statement.loop} has no END{statement.loop} in its program",
            ),
            stack[-1],
        )


# --- running ---------------------------------------------------------------------
def run_statement(reader: ReaderState, pc: int, statement: Statement) -> int:
    """Run the macro statement of line ``pc``; the next line to run."""
    kind = statement.kind
    if kind == "do":
        return pc + 1
    if kind == "end":
        return reader.owner[pc]
    if kind == "goto":
        return go_to(reader, pc, statement)
    holds = _holds(reader, statement)
    if kind == "while":
        return pc + 1 if holds else reader.closer[pc] + 1
    if kind == "if-goto":
        return go_to(reader, pc, statement) if holds else pc + 1
    if holds:  # if-then
        if statement.compiled is None:
            statement.compiled = compile_line(statement.then)
        words, settings = statement.compiled(reader.params)
        if words:
            raise LineError(
                statement.word,
                f"THEN takes one assignment (#i = value), not the word '{words[0].text}'",
            )
        assign(reader, settings)
    return pc + 1


def assign(reader: ReaderState, settings: list[tuple[int | str, float]]) -> None:
    """Apply a line's parameter settings. In a Fanuc macro program (one with macro
    statements or G65 calls) ``#3000 = n`` raises the control's alarm n: the program
    stops there, so it is refused."""
    for ref, value in settings:
        if ref == 3000 and reader.fanuc_program:
            raise LineError(
                "#3000",
                f"the program raises macro alarm {value:g} (#3000 = {value:g}): a Fanuc "
                "control stops here",
            )
        reader.params.set(ref, value)


def sequence_numbers(reader: ReaderState) -> dict[int, list[int]]:
    """N number -> the lines that begin with it (read at the first GOTO, and again
    when a subroutine file has added lines since)."""
    if reader.sequence is None or reader.sequence[0] != len(reader.lines):
        index: dict[int, list[int]] = {}
        for i, (_, line) in enumerate(reader.lines):
            if line[:1] in "Nn":
                number = _SEQUENCE.match(line)
                if number:
                    index.setdefault(int(number.group(1)), []).append(i)
        reader.sequence = (len(reader.lines), index)
    return reader.sequence[1]


def _holds(reader: ReaderState, statement: Statement) -> bool:
    try:
        return statement.condition(reader.params) != 0
    except ExprError as exc:
        raise LineError(statement.word, str(exc)) from None


def go_to(reader: ReaderState, pc: int, statement: Statement) -> int:
    """The line of the block ``N<target>`` in the program of line ``pc``: searched
    forward from the next line, then from the program's start. Refuses a number not
    there, or a block inside a loop that line ``pc`` is not in."""
    try:
        value = statement.target(reader.params)
    except ExprError as exc:
        raise LineError(statement.word, str(exc)) from None
    return sequence_line(reader, pc, value, statement.word, "GOTO")


def sequence_line(reader: ReaderState, pc: int, value: float, word: str, what: str) -> int:
    """The line of the block ``N<value>`` for a jump from line ``pc`` (``what``: GOTO,
    M99 P) within its program, as :func:`go_to` finds it."""
    number = round(value)
    if abs(value - number) > 1e-6 or not 1 <= number <= MAX_SEQUENCE_NUMBER:
        raise LineError(
            word,
            f"{what} {value:g}: a sequence number is a whole number 1..{MAX_SEQUENCE_NUMBER}",
        )
    k = bisect.bisect_right(reader.program_starts, pc)
    start = reader.program_starts[k - 1] if k else 0
    end = reader.program_starts[k] if k < len(reader.program_starts) else len(reader.lines)
    found = [j for j in sequence_numbers(reader).get(number, ()) if start <= j < end]
    if not found:
        raise LineError(word, f"{what} {number}: no block N{number} in this program")
    target = next((j for j in found if j > pc), found[0])
    for opener, closer in reader.loops:
        if opener < target <= closer and not opener <= pc <= closer:
            raise LineError(
                word,
                f"{what} {number} enters the loop DO{reader.controls[opener].loop} of line "
                f"{reader.lines[opener][0]} (a jump may leave a loop, not enter one)",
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
