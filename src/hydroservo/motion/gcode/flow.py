"""O-word control flow and subprograms for the G-code interpreter.

LinuxCNC's O-word lines (``o100 sub``/``endsub``/``call``/``return``, ``if``/``elseif``/
``else``/``endif``, ``while``/``endwhile``, ``do``/``while``, ``repeat``/``endrepeat``,
``break``, ``continue``; numbers or ``<names>`` as labels), ``o<name> call`` of a
subroutine the program does not define, from ``name.ngc`` in the program's folder, then
``subroutine_path``; Fanuc program numbers (``O1001``) and M98 P L / M99 subprograms in the
same file. :class:`ControlFlowMixin` holds the
:class:`hydroservo.motion.gcode.interpreter.Interpreter`'s methods for them: the program's O-word
lines are paired once (:meth:`analyse`), then each one moves the line being executed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.motion.gcode.expressions import Compiler, Evaluator, ExprError
from hydroservo.motion.gcode.words import Block, LineError, Word, _printable, program_lines

if TYPE_CHECKING:
    from hydroservo.motion.gcode.interpreter import Interpreter

__all__ = ["ControlFlowMixin", "MAX_CALL_DEPTH"]

MAX_CALL_DEPTH = 100

_OWORD = re.compile(
    r"^(?:N\s*\d+\s*)?O\s*(<[^>]*>|\d+)\s*"
    r"(SUB|ENDSUB|CALL|IF|ELSEIF|ELSE|ENDIF|WHILE|ENDWHILE|DO|REPEAT|ENDREPEAT|BREAK|CONTINUE"
    r"|RETURN)\b(.*)$",
    re.IGNORECASE | re.ASCII,
)
_OWORD_ANY = re.compile(r"^(?:N\s*\d+\s*)?O\s*(<[^>]*>|\d+)\s*([A-Za-z]*)", re.I | re.A)
# A program number as controls write it: O0001, O1001, Fanuc ISO's :1234, a number with
# letters after it (O7997A), a name (O<letters>: Fanuc 30i program names, Mach3 O words).
_PROGRAM_NUMBER = re.compile(
    r"^(?:N\s*\d+\s*)?[O:]\s*(\d+[A-Z0-9_.-]*|[A-Z_][A-Z0-9_.-]*)$", re.I | re.A
)
_OPENERS = ("sub", "if", "while", "do", "repeat")
# keywords that take nothing after them (no value, no words)
_BARE = ("sub", "else", "endif", "do", "endwhile", "endrepeat", "break", "continue")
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
    values: list[Evaluator] | LineError | None = None  # the [ ] values after the keyword


def _compiled_arguments(control: _Control) -> list[Evaluator] | LineError:
    """The evaluators of the ``[value]`` arguments after an O-word's keyword, or the
    error that reading them meets."""
    compiler, values = Compiler(control.rest, 0), []
    try:
        while compiler.peek("["):
            values.append(compiler.value())
        compiler.skip()
    except ExprError as exc:
        return LineError(control.word, str(exc))
    if compiler.pos < len(control.rest):
        return LineError(control.word, f"cannot read '{_printable(control.rest.strip())}'")
    return values


_M99 = re.compile(r"(?<![A-Z0-9_#\[<])M\s*0*99(?![\d.])", re.I)  # an M99 word on a line

# Fanuc Custom Macro B, argument specification I: the letters of a G65 line and the local
# variables #1..#26 they set (G, L, N, O, P are not arguments).
MACRO_ARGUMENTS = {
    **{"A": 1, "B": 2, "C": 3, "I": 4, "J": 5, "K": 6, "D": 7, "E": 8, "F": 9, "H": 11},
    **{"M": 13, "Q": 17, "R": 18, "S": 19, "T": 20, "U": 21, "V": 22, "W": 23},
    **{"X": 24, "Y": 25, "Z": 26},
}


@dataclass
class _Frame:
    """A subroutine call (O-word ``call``, M98 or G65) on the call stack."""

    kind: str  # "sub", "m98", "g65" (a macro call, its locals on the parameter stack) or "main"
    return_to: int
    start: int = 0
    repeats: int = 1
    counters: dict[int, int] = field(default_factory=dict)
    arguments: dict[int, float] | None = None  # a macro call's #1..#26, for each repeat


class ControlFlowMixin:
    """The :class:`hydroservo.motion.gcode.interpreter.Interpreter`'s O-word control flow and
    M98/M99 calls (its ``lines``, ``controls``, ``closer``, ``branches``, ``owner``, ``subs``,
    ``programs`` and ``frames``, set up by ``Interpreter.run``)."""

    def analyse(self, first: int) -> None:
        """Find the O-word lines from line index ``first`` on and pair each opener with its
        closer (by label and nesting); refuses an unclosed or stray one."""
        stack: list[int] = []
        loops: list[int] = []  # the Fanuc DO loops open
        self.program_starts.append(first)
        for i in range(first, len(self.lines)):
            line = self.lines[i][1]
            if self.fanuc_statement(i, line, loops):
                continue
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
                    self.unclosed_loops(loops)
                    label = number.group(1).upper()
                    label = str(int(label)) if label.isdigit() else label
                    self.controls[i] = label
                    self.programs.setdefault(label, i)
                    self.program_starts.append(i)
                continue
            word = "o" + match.group(1)
            control = _Control(_label(match.group(1)), match.group(2).lower(), match.group(3), word)
            self.controls[i] = control
            kw, label = control.keyword, control.label

            def fail(message: str, at: int = i) -> LineError:
                err = LineError(self.controls[at].word, message)
                err.at = at
                return err

            if kw in _BARE and control.rest.strip():
                raise fail(
                    f"'{word} {kw}' takes nothing after it, got "
                    f"'{_printable(control.rest.strip())}'"
                )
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
                earlier = [
                    j for j in self.branches[stack[-1]] if self.controls[j].keyword == "else"
                ]
                if earlier:
                    raise fail(
                        f"'{word} {kw}' after the '{word} else' of line "
                        f"{self.lines[earlier[0]][0]}: an if has one else, and it comes last"
                    )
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
        self.unclosed_loops(loops)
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
        """The ``[value]`` arguments after an O-word's keyword (read once, evaluated at
        each run of the line)."""
        if control.values is None:
            control.values = _compiled_arguments(control)
        if isinstance(control.values, LineError):
            raise control.values
        if len(control.values) > at_most:
            raise LineError(control.word, f"more than {at_most} values after '{control.keyword}'")
        try:
            return [value(self.params) for value in control.values]
        except ExprError as exc:
            raise LineError(control.word, str(exc)) from None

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
            return self.branch(pc, self.condition(control) != 0)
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
        self.lines.extend(program_lines(text, self.block_skip))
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

    def branch(self, opener: int, taken: bool) -> int:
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

    def call_m98(self, pc: int, block: Block | None, arguments=None) -> int:
        """Carry out the line's M98 call, G65 macro call (``arguments``: its #1..#26) or
        M99 return (Fanuc subprograms in the file)."""
        kind, program, repeats = self.jump
        frame = self.frames[-1]
        if kind == "M99":
            word = "M99" if block is None or "P" not in block.values else block.text("P")
            if frame.kind not in ("m98", "g65"):
                if program:  # Fanuc: M99 Pn in the main program goes on at its block Nn
                    return self.sequence_line(pc, program, word, "M99 P")
                raise LineError(
                    "M99",
                    "M99 outside an M98 or G65 subprogram (in the main program it repeats "
                    "the program forever)",
                )
            frame.repeats -= 1
            if frame.kind == "g65":  # the macro's locals end with it (or start afresh)
                self.params.pop()
                if frame.repeats > 0:
                    self.params.push(frame.arguments, fanuc=True)
            if frame.repeats > 0:
                return frame.start + 1
            self.frames.pop()
            if program:  # Fanuc: M99 Pn returns to the caller's block Nn
                return self.sequence_line(frame.return_to - 1, program, word, "M99 P")
            return frame.return_to
        label = str(int(program)) if program == int(program) else str(program)
        word = f"P{program:g}" if block is None else block.text("P")
        if label not in self.programs:
            raise LineError(word, f"no subprogram O{label} in this file")
        if repeats <= 0:
            return pc + 1
        start = self.programs[label]
        if kind == "G65":
            self.push(_Frame("g65", pc + 1, start, repeats, arguments=arguments), word)
            self.params.push(arguments, fanuc=True)
        else:
            self.push(_Frame("m98", pc + 1, start, repeats), word)
        return start + 1

    def past_subprogram(self, pc: int) -> int:
        """The line after the subprogram that begins at line ``pc`` (its O number), which
        the main program's flow reached: as Mach3/Mach4 read a file (pcb2gcode's output
        defines its subprograms between the main program's lines and its M2), a
        subprogram is a definition there, skipped up to its last M99 before the next
        program (or the file's end); an O number with no M99 after it is read on (a
        program's own number after a preamble line)."""
        end = next(
            (i for i in range(pc + 1, len(self.lines)) if isinstance(self.controls.get(i), str)),
            len(self.lines),
        )
        returns = [i for i in range(pc + 1, end) if _M99.search(self.lines[i][1])]
        return returns[-1] + 1 if returns else pc + 1  # no M99: no subprogram, read on

    def call_macro(self, pc: int, words: list) -> int:
        """A G65 line (Fanuc Custom Macro B's simple call): ``G65 P<program> L<repeats>``
        and arguments whose letters set the macro's local variables (``MACRO_ARGUMENTS``:
        A #1, B #2, ..., X #24, Y #25, Z #26); nothing on the line moves the axes."""
        g65 = next(w for w in words if w.letter == "G" and w.code == 65)
        arguments: dict[int, float] = {}
        program, repeats = None, 1.0
        for w in words:
            if w.letter == "P":
                program = w.value
            elif w.letter == "L":
                repeats = w.value
            elif w.letter == "N" or w is g65:
                continue
            elif w.letter in ("G", "O"):
                raise LineError(w.text, "a G65 line takes only its program, repeats and arguments")
            elif w.letter in MACRO_ARGUMENTS:
                number = MACRO_ARGUMENTS[w.letter]
                if number in arguments:
                    raise LineError(
                        w.text,
                        f"argument {w.letter} given twice (only Fanuc's argument "
                        "specification I, each letter once, is read)",
                    )
                arguments[number] = w.value
            else:
                raise LineError(w.text, f"'{w.letter}' is no macro argument")
        if program is None:
            raise LineError(g65.text, "G65 needs a P word: the macro program's number")
        if repeats != int(repeats) or repeats < 0:
            raise LineError(f"L{repeats:g}", "L must be a whole number of repeats")
        self.jump = ("G65", program, int(repeats))
        return self.call_m98(pc, None, arguments)


def _call_m98(interp: Interpreter, block: Block, word: Word) -> None:
    if "P" not in block.values:
        raise LineError(word.text, "M98 needs a P word: the subprogram's number")
    repeats = block.value("L", 1.0)
    if repeats != int(repeats) or repeats < 0:
        raise LineError(block.text("L"), "L must be a whole number of repeats")
    interp.jump = ("M98", block.value("P"), int(repeats))


def _return_m99(interp: Interpreter, block: Block, word: Word) -> None:
    """M99 (P: Fanuc's return to the caller's block with that N number)."""
    interp.jump = ("M99", block.value("P", 0.0), 0)
