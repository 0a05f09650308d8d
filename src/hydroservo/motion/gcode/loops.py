"""Endless loops in a G-code program: refused at once, or within a bound, naming the loop.

The interpreter (:class:`hydroservo.motion.gcode.interpreter.Interpreter`) runs every line of a
program once for free: a program of any length is read. Lines run *again* (by loops, calls, GOTO
back, M99 repeats) are bounded by ``MAX_REPEATED_LINES``. Each jump back to an earlier line is
where a loop comes round; there the :class:`LoopGuard` compares the reader's state
(parameters, modes, position, call stack) with the one it had the last time it took the
same jump. The same state means every later pass is the same (the interpreter is
deterministic): the loop never ends, and it is refused on its second pass. A loop whose
state changes each pass (a counter that never reaches its limit) is refused at the bound.

Measured with ``parse_gcode`` (CPU time on this 2-core machine, shared): a ``while [1]``
loop that adds 1 to a parameter is refused after 250,000 lines in 0.5 s (the same loop
took 13 s for the former bound of 1,000,000 lines before the expressions were read once
per line, ``gcode_expr.Compiler``); one that also moves (``G1 X[#1 MOD 1]``) in 2.5 s;
``while [1]`` with ``G1 X1``/``G1 X0`` (the same state each pass) at once.
"""

from __future__ import annotations

import dataclasses

from hydroservo.errors import InputError
from hydroservo.motion.gcode.state import ReaderState
from hydroservo.motion.gcode.words import _printable

__all__ = ["LoopGuard", "MAX_REPEATED_BOUND", "MAX_REPEATED_LINES"]

# Lines run again (beyond the program's own lines, each once) before a program is refused
# as an endless loop: 0.5-2.5 s of reading (see the module docstring); a macro loop of
# 10,000 passes over 25 lines stays below it.
MAX_REPEATED_LINES = 250_000
MAX_REPEATED_BOUND = 100_000_000  # the largest bound the reader option takes (minutes)


def _state(reader: ReaderState) -> tuple | None:
    """Everything the rest of the run depends on (None while cutter compensation or a
    NURBS curve collects moves: their buffers change the run and are not compared)."""
    if reader.comp is not None or reader.spline is not None:
        return None
    params, state = reader.params, reader.state
    frames = tuple(
        (f.kind, f.return_to, f.start, f.repeats, tuple(f.counters.items()), f.arguments)
        for f in reader.frames
    )
    return (
        len(reader.lines),
        dict(params.numbered),
        dict(params.named),
        [dict(scope) for scope in params.scopes],
        dataclasses.replace(state, cycle_words=dict(state.cycle_words)),
        frames,
        reader.spline_continuation,
    )


class LoopGuard:
    """Watches the jumps back of one run (see the module docstring).

    Parameters
    ----------
    reader : ReaderState
        The run watched (its ``lines``, ``files``, parameters, modes and call stack).
    bound : int
        Most lines run again before the program is refused.
    """

    def __init__(self, reader: ReaderState, bound: int):
        self.reader, self.bound = reader, bound
        self.passes: dict[tuple[int, int], int] = {}
        # per jump: the pass its state was last kept at, and that state
        self.kept: dict[tuple[int, int], tuple[int, tuple | None]] = {}
        self.last: tuple[int, int] | None = None  # the latest jump back (from, to)

    def jumped_back(self, source: int, target: int) -> None:
        """The run jumped from line index ``source`` back to ``target``. Its state is
        kept at the 1st, 2nd, 4th, 8th... pass of this jump and compared at the pass after
        (a few copies however long the loop: once a loop repeats itself, every later
        pass equals the one before)."""
        self.last = key = (source, target)
        count = self.passes[key] = self.passes.get(key, 0) + 1
        kept = self.kept.get(key)
        if (
            kept is not None
            and kept[0] == count - 1
            and kept[1] is not None
            and _state(self.reader) == kept[1]
        ):
            raise InputError(
                f"{self.where()}: it comes back to its first line as it left it (the same "
                "parameters, modes and position), so it never ends; the program is not "
                "read further"
            )
        if count & (count - 1) == 0:
            self.kept[key] = (count, _state(self.reader))

    def over(self, pc: int) -> None:
        """Refuse the run: it ran more than ``bound`` lines again (at line index ``pc``)."""
        if self.last is None:  # cannot happen: lines run again follow a jump back
            self.last = (pc, pc)
        raise InputError(
            f"{self.where()}: the program still runs after {self.bound:,} lines run again "
            "by loops and calls (an endless loop?); it is not read further (the reader "
            "option max_repeated_lines raises the bound)"
        )

    def where(self) -> str:
        """The loop of the latest jump back: its file, its first line and its text."""
        reader = self.reader
        source, target = self.last
        number, text = reader.lines[target]
        end = reader.lines[source][0]
        return (
            f"{reader.file_of(target)}: line {number}: the loop from line {number} "
            f"('{_printable(text)}') to line {end}"
        )
