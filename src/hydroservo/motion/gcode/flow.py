"""O-word control flow and subprograms for the G-code interpreter.

LinuxCNC's O-word lines (``o100 sub``/``endsub``/``call``/``return``, ``if``/``elseif``/
``else``/``endif``, ``while``/``endwhile``, ``do``/``while``, ``repeat``/``endrepeat``,
``break``, ``continue``; numbers or ``<names>`` as labels), ``o<name> call`` of a
subroutine the program does not define, from ``name.ngc`` in the program's folder, then
``subroutine_path``; Fanuc program numbers (``O1001``) and M98 P L / M99 subprograms in the
same file. The functions here are of the reader's state
(:class:`hydroservo.motion.gcode.state.ReaderState`: its ``lines``, ``controls``, ``closer``,
``branches``, ``owner``, ``subs``, ``programs`` and ``frames``): the program's O-word lines
are paired once (:func:`analyse`, which reads the Fanuc macro statements too:
:mod:`hydroservo.motion.gcode.fanuc`), then each one moves the line being executed
(:func:`run_control`, :func:`call_m98`, :func:`call_macro`).
"""

from __future__ import annotations

import re
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.motion.gcode.expressions import Compiler, Evaluator, ExprError
from hydroservo.motion.gcode.fanuc import fanuc_statement, sequence_line, unclosed_loops
from hydroservo.motion.gcode.state import Control, Frame, ReaderState
from hydroservo.motion.gcode.words import Block, LineError, Word, _printable, program_lines

__all__ = [
    "analyse",
    "run_control",
    "call_m98",
    "call_macro",
    "past_subprogram",
    "MAX_CALL_DEPTH",
    "MACRO_ARGUMENTS",
]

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


def _compiled_arguments(control: Control) -> list[Evaluator] | LineError:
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


def analyse(reader: ReaderState, first: int) -> None:
    """Find the O-word lines from line index ``first`` on and pair each opener with its
    closer (by label and nesting); refuses an unclosed or stray one."""
    stack: list[int] = []
    loops: list[int] = []  # the Fanuc DO loops open
    reader.program_starts.append(first)
    for i in range(first, len(reader.lines)):
        line = reader.lines[i][1]
        if fanuc_statement(reader, i, line, loops):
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
                unclosed_loops(reader, loops)
                label = number.group(1).upper()
                label = str(int(label)) if label.isdigit() else label
                reader.controls[i] = label
                reader.programs.setdefault(label, i)
                reader.program_starts.append(i)
            continue
        word = "o" + match.group(1)
        control = Control(_label(match.group(1)), match.group(2).lower(), match.group(3), word)
        reader.controls[i] = control
        kw, label = control.keyword, control.label

        def fail(message: str, at: int = i) -> LineError:
            err = LineError(reader.controls[at].word, message)
            err.at = at
            return err

        if kw in _BARE and control.rest.strip():
            raise fail(
                f"'{word} {kw}' takes nothing after it, got '{_printable(control.rest.strip())}'"
            )
        top = reader.controls[stack[-1]] if stack else None
        if kw == "while" and top and (top.label, top.keyword) == (label, "do"):
            reader.closer[stack.pop()] = i
            control.keyword = "do-while"
        elif kw in _OPENERS:
            if kw == "sub":
                if label in reader.subs:
                    raise fail(f"subroutine {word} defined twice")
                reader.subs[label] = i
            stack.append(i)
            reader.branches[i] = []
        elif kw in ("elseif", "else"):
            if not top or (top.label, top.keyword) != (label, "if"):
                raise fail(f"'{word} {kw}' without its '{word} if'")
            earlier = [
                j for j in reader.branches[stack[-1]] if reader.controls[j].keyword == "else"
            ]
            if earlier:
                raise fail(
                    f"'{word} {kw}' after the '{word} else' of line "
                    f"{reader.lines[earlier[0]][0]}: an if has one else, and it comes last"
                )
            reader.branches[stack[-1]].append(i)
            reader.owner[i] = stack[-1]
        elif kw in _CLOSERS:
            if not top or (top.label, top.keyword) != (label, _CLOSERS[kw]):
                raise fail(f"'{word} {kw}' without its '{word} {_CLOSERS[kw]}'")
            opener = stack.pop()
            reader.closer[opener] = i
            reader.owner[i] = opener
            reader.branches[opener].append(i)
        elif kw in ("break", "continue", "return"):
            # LinuxCNC: a 'return' leaves the innermost subroutine, whatever its
            # label (o1010 return inside o1010 if in o1000 sub; a copied label)
            if kw == "return":
                inside = [j for j in stack if reader.controls[j].keyword == "sub"]
            else:
                inside = [
                    j
                    for j in stack
                    if reader.controls[j].label == label
                    and reader.controls[j].keyword in ("while", "do", "repeat")
                ]
            if not inside:
                where = "subroutine" if kw == "return" else "loop"
                raise fail(f"'{word} {kw}' outside a {where} {word}")
            reader.owner[i] = inside[-1]
    unclosed_loops(reader, loops)
    if stack:
        control = reader.controls[stack[-1]]
        ends = {v: k for k, v in _CLOSERS.items()}
        end = "while" if control.keyword == "do" else ends[control.keyword]
        raise fail(f"'{control.word} {control.keyword}' has no '{control.word} {end}'", stack[-1])


def _condition(reader: ReaderState, control: Control) -> float:
    """The value of the ``[expression]`` after an O-word's keyword."""
    values = _arguments(reader, control, at_most=1)
    if not values:
        raise LineError(control.word, f"'{control.keyword}' needs a [ ] expression")
    return values[0]


def _arguments(reader: ReaderState, control: Control, at_most: int = 30) -> list[float]:
    """The ``[value]`` arguments after an O-word's keyword (read once, evaluated at
    each run of the line)."""
    if control.values is None:
        control.values = _compiled_arguments(control)
    if isinstance(control.values, LineError):
        raise control.values
    if len(control.values) > at_most:
        raise LineError(control.word, f"more than {at_most} values after '{control.keyword}'")
    try:
        return [value(reader.params) for value in control.values]
    except ExprError as exc:
        raise LineError(control.word, str(exc)) from None


def run_control(reader: ReaderState, pc: int, control: Control) -> int:
    """Execute the O-word line ``pc``; the next line to execute."""
    kw, frame = control.keyword, reader.frames[-1]
    if kw == "sub":  # a definition: skipped where it stands
        return reader.closer[pc] + 1
    if kw in ("endsub", "return"):
        values = _arguments(reader, control, at_most=1)
        if values:
            reader.params.set("_value", values[0])
        reader.params.set("_value_returned", 1.0 if values else 0.0)
        if frame.kind != "sub":
            raise LineError(control.word, f"'{kw}' outside a call")
        reader.params.pop()
        reader.frames.pop()
        return frame.return_to
    if kw == "call":
        if control.label not in reader.subs:
            _load_subroutine(reader, control)
        args = _arguments(reader, control)
        _push(reader, Frame("sub", pc + 1), control.word)
        reader.params.push(args)
        return reader.subs[control.label] + 1
    if kw == "if":
        return _branch(reader, pc, _condition(reader, control) != 0)
    if kw in ("elseif", "else"):  # the branch before was taken
        return reader.closer[reader.owner[pc]] + 1
    if kw in ("endif", "do"):
        return pc + 1
    if kw == "while":
        return pc + 1 if _condition(reader, control) != 0 else reader.closer[pc] + 1
    if kw == "endwhile":
        return reader.owner[pc]
    if kw == "do-while":
        opener = next(j for j, k in reader.closer.items() if k == pc)
        return opener + 1 if _condition(reader, control) != 0 else pc + 1
    if kw == "repeat":
        count = round(_condition(reader, control))
        frame.counters[pc] = count
        return pc + 1 if count > 0 else reader.closer[pc] + 1
    if kw == "endrepeat":
        opener = reader.owner[pc]
        frame.counters[opener] = frame.counters.get(opener, 1) - 1
        return opener + 1 if frame.counters[opener] > 0 else pc + 1
    loop = reader.owner[pc]  # break / continue
    if kw == "break":
        return reader.closer[loop] + 1
    return loop if reader.controls[loop].keyword == "while" else reader.closer[loop]


def _load_subroutine(reader: ReaderState, control: Control) -> None:
    """LinuxCNC's call of a subroutine the program does not define: the file
    ``name.ngc`` in the program's folder or the ``subroutine_path``, holding
    ``o<name> sub ... endsub``; its lines join the program's."""
    name = control.label[1:-1] if control.label.startswith("<") else None
    folders = [Path(reader.source).parent, *reader.subroutine_path]
    found = None
    if name:
        for folder in folders:
            if folder.is_dir():
                found = next((p for p in folder.iterdir() if p.name.lower() == f"{name}.ngc"), None)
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
    first = len(reader.lines)
    try:
        text = files.read_text(found, "G-code")
    except InputError as exc:
        raise LineError(control.word, str(exc)) from None
    reader.lines.extend(program_lines(text, reader.block_skip))
    reader.files.append((first, str(found)))
    try:
        analyse(reader, first)
    except LineError as exc:
        at = getattr(exc, "at", first)
        raise InputError(f"{found}: line {reader.lines[at][0]}: word '{exc.word}': {exc}") from None
    if control.label not in reader.subs or reader.subs[control.label] < first:
        raise LineError(control.word, f"{found} does not define '{control.word} sub'")


def _branch(reader: ReaderState, opener: int, taken: bool) -> int:
    """An if's next line: its body when ``taken``, else the first elseif whose
    condition holds, the else, or past the endif."""
    if taken:
        return opener + 1
    for at in reader.branches[opener]:
        control = reader.controls[at]
        if control.keyword == "elseif" and _condition(reader, control) != 0:
            return at + 1
        if control.keyword in ("else", "endif"):
            return at + 1
    return reader.closer[opener] + 1


def _push(reader: ReaderState, frame: Frame, word: str) -> None:
    if len(reader.frames) > MAX_CALL_DEPTH:
        raise LineError(word, f"calls nested deeper than {MAX_CALL_DEPTH}")
    reader.frames.append(frame)


def call_m98(reader: ReaderState, pc: int, block: Block | None, arguments=None) -> int:
    """Carry out the line's M98 call, G65 macro call (``arguments``: its #1..#26) or
    M99 return (Fanuc subprograms in the file)."""
    kind, program, repeats = reader.jump
    frame = reader.frames[-1]
    if kind == "M99":
        word = "M99" if block is None or "P" not in block.values else block.text("P")
        if frame.kind not in ("m98", "g65"):
            if program:  # Fanuc: M99 Pn in the main program goes on at its block Nn
                return sequence_line(reader, pc, program, word, "M99 P")
            raise LineError(
                "M99",
                "M99 outside an M98 or G65 subprogram (in the main program it repeats "
                "the program forever)",
            )
        frame.repeats -= 1
        if frame.kind == "g65":  # the macro's locals end with it (or start afresh)
            reader.params.pop()
            if frame.repeats > 0:
                reader.params.push(frame.arguments, fanuc=True)
        if frame.repeats > 0:
            return frame.start + 1
        reader.frames.pop()
        if program:  # Fanuc: M99 Pn returns to the caller's block Nn
            return sequence_line(reader, frame.return_to - 1, program, word, "M99 P")
        return frame.return_to
    label = str(int(program)) if program == int(program) else str(program)
    word = f"P{program:g}" if block is None else block.text("P")
    if label not in reader.programs:
        raise LineError(word, f"no subprogram O{label} in this file")
    if repeats <= 0:
        return pc + 1
    start = reader.programs[label]
    if kind == "G65":
        _push(reader, Frame("g65", pc + 1, start, repeats, arguments=arguments), word)
        reader.params.push(arguments, fanuc=True)
    else:
        _push(reader, Frame("m98", pc + 1, start, repeats), word)
    return start + 1


def past_subprogram(reader: ReaderState, pc: int) -> int:
    """The line after the subprogram that begins at line ``pc`` (its O number), which
    the main program's flow reached: as Mach3/Mach4 read a file (pcb2gcode's output
    defines its subprograms between the main program's lines and its M2), a
    subprogram is a definition there, skipped up to its last M99 before the next
    program (or the file's end); an O number with no M99 after it is read on (a
    program's own number after a preamble line)."""
    end = next(
        (i for i in range(pc + 1, len(reader.lines)) if isinstance(reader.controls.get(i), str)),
        len(reader.lines),
    )
    returns = [i for i in range(pc + 1, end) if _M99.search(reader.lines[i][1])]
    return returns[-1] + 1 if returns else pc + 1  # no M99: no subprogram, read on


def call_macro(reader: ReaderState, pc: int, words: list) -> int:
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
    reader.jump = ("G65", program, int(repeats))
    return call_m98(reader, pc, None, arguments)


def _call_m98(reader: ReaderState, block: Block, word: Word) -> None:
    if "P" not in block.values:
        raise LineError(word.text, "M98 needs a P word: the subprogram's number")
    repeats = block.value("L", 1.0)
    if repeats != int(repeats) or repeats < 0:
        raise LineError(block.text("L"), "L must be a whole number of repeats")
    reader.jump = ("M98", block.value("P"), int(repeats))


def _return_m99(reader: ReaderState, block: Block, word: Word) -> None:
    """M99 (P: Fanuc's return to the caller's block with that N number)."""
    reader.jump = ("M99", block.value("P", 0.0), 0)
