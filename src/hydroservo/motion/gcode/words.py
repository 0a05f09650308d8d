"""The G-code reader's tokenizer: a program's lines and each line's words.

- :func:`program_lines`: the lines to execute, without ``( )`` and ``;`` comments, the
  block-skip ``/`` (``/1``..``/9``: skipped when that switch is on) and the ``%`` that
  opens and ends a program;
- :func:`read_line` and :func:`tokenize`: each line's words (letter, text as written,
  value; ``#`` parameters and ``[ ]`` expressions evaluated by
  :mod:`hydroservo.motion.gcode.expressions`) and its parameter settings;
- :class:`Block`: one line's words sorted for execution (G codes, M codes, value words);
- :class:`LineError`: a refusal within one line, naming the word (the interpreter adds the
  file and the line number).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from hydroservo.motion.gcode.expressions import VACANT, Compiler, ExprError, Parameters, Vacant

__all__ = [
    "Block",
    "LineError",
    "Word",
    "compile_line",
    "program_lines",
    "read_line",
    "strip_comments",
    "tokenize",
    "BLOCK_SKIP_LEVELS",
    "VALUE_WORDS",
    "CODE_ONLY_WORDS",
    "IGNORED_WORDS",
    "OTHER_AXES",
]

# Words that carry a value for the block (each at most once on a line); @ and ^ are
# LinuxCNC's polar radius and angle, E an analog output (M66-M68), S the spindle speed.
VALUE_WORDS = "XYZIJKRFPQLHDES@^"
# Value words that mean something only with a code that takes them (``Interpreter.CODE_WORDS``).
CODE_ONLY_WORDS = "PQLHDE"
# Words with no effect on the XY command (line numbers, tool).
IGNORED_WORDS = "NT$"  # $: LinuxCNC's spindle number (M3 $0)
# Axes the XY servo does not have: ignored, with one notice per program.
OTHER_AXES = "ABCUVW"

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


_BLOCK_SKIP = re.compile(r"/\s*(\d*)")
BLOCK_SKIP_LEVELS = range(1, 10)


def program_lines(text: str, block_skip: frozenset[int] = frozenset()) -> Iterator[tuple[int, str]]:
    """The program's lines to execute: (line number from 1, text without comments),
    skipping empty lines and a lone ``%`` (a program that starts with ``%`` ends at the
    next one, as in LinuxCNC). A line that starts with ``/`` (block delete; Fanuc's
    optional block skip ``/1``..``/9``, ``/`` being ``/1``) is skipped when its level is in
    ``block_skip`` (the switches that are on), else it runs without its ``/``: by
    default every switch is off and every line runs, as on LinuxCNC (block delete off
    unless the operator turns it on) and on a Fanuc control with its BDT switches off."""
    opened = None
    for number, raw_line in enumerate(text.splitlines(), start=1):
        line = strip_comments(raw_line).strip()
        if line.startswith("/"):
            skip = _BLOCK_SKIP.match(line)
            level = int(skip.group(1) or 1)
            if level in block_skip:
                continue
            if level in BLOCK_SKIP_LEVELS:  # else kept: the reader refuses the level
                line = line[skip.end() :].strip()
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
    # The value as a code number: ``1`` for ``G01``, ``91.1`` for ``G91.1``.
    code: float | int = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        value = self.value
        object.__setattr__(self, "code", int(value) if value == int(value) else value)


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


LineValues = tuple[list["Word"], list[tuple[int | str, float]]]


def compile_line(text: str) -> Callable[[Parameters], LineValues]:
    """Read one line (comments already stripped) once: a function of the parameters that
    gives its words and its parameter settings, as :func:`read_line` does. A line run
    again (a loop, a subroutine) is only evaluated again; an error of reading is raised
    where the line's words are evaluated up to it (in the order written)."""
    steps: list[Callable[[Parameters, list, list], None]] = []
    pos = 0
    try:
        while True:
            while pos < len(text) and text[pos].isspace():
                pos += 1
            if pos >= len(text):
                break
            if text[pos] == "#":
                pos = _compile_setting(text, pos, steps)
                continue
            match = _WORD.match(text, pos)
            if match is None and text[pos] == "/" and not pos:
                raise LineError(text.split()[0], "block-skip levels are /1 to /9 (/ alone is /1)")
            if match is None:
                nxt = _WORD.search(text, pos + 1)
                hash_at = text.find("#", pos + 1)
                stop = min(
                    nxt.start() if nxt else len(text), hash_at if hash_at >= 0 else len(text)
                )
                token = text[pos:stop].split()[0]
                raise LineError(token, f"cannot read '{_printable(token)}'")
            pos = _compile_word(text, pos, match, steps)
    except LineError as exc:
        steps.append(_raising(exc))

    def evaluate(params: Parameters) -> LineValues:
        words: list[Word] = []
        settings: list[tuple[int | str, float]] = []
        for step in steps:
            step(params, words, settings)
        return words, settings

    return evaluate


def _raising(exc: LineError) -> Callable[[Parameters, list, list], None]:
    def step(params: Parameters, words: list, settings: list) -> None:
        raise LineError(exc.word, str(exc))

    return step


def _compile_setting(text: str, pos: int, steps: list) -> int:
    """``#ref = value`` (the value may be an expression with operators, as Fanuc's
    ``#1=#1+1``); the position after it."""
    shown = text[pos : _extent(text, pos)]
    compiler = Compiler(text, pos)
    try:
        ref = compiler.reference()
        compiler.expect("=")
        value = compiler.value(operators=True)
    except ExprError as exc:
        raise LineError(shown, str(exc)) from None

    def step(params: Parameters, words: list, settings: list) -> None:
        try:
            target = ref(params)
            if target == 0:
                raise ExprError("#0 is the vacant value: it cannot be set")
            settings.append((target, value(params)))
        except ExprError as exc:
            raise LineError(shown, str(exc)) from None

    steps.append(step)
    return compiler.pos


def _compile_word(text: str, pos: int, match: re.Match, steps: list) -> int:
    """One word; the position after it."""
    letter = match.group(1).upper()
    if match.group(2) is not None:
        raw = match.group(0).strip()
        value = float(match.group(2).replace(" ", ""))
        if not math.isfinite(value):
            raise LineError(raw, "not a finite number")
        word = Word(letter, raw, value)
        steps.append(lambda params, words, settings: words.append(word))
        return match.end()
    shown = text[pos : _extent(text, pos)]
    compiler = Compiler(text, match.end())
    try:
        evaluator = compiler.value()
    except ExprError as exc:
        raise LineError(shown, str(exc)) from None
    raw = text[pos : compiler.pos].strip()

    def step(params: Parameters, words: list, settings: list) -> None:
        try:
            value = evaluator(params)
        except ExprError as exc:
            raise LineError(shown, str(exc)) from None
        # Fanuc: an address whose value is vacant is left out (#0; in a G65 macro, a
        # parameter never set: an argument not given)
        if value.__class__ is not Vacant or not (value is VACANT or params.in_macro()):
            words.append(Word(letter, raw, value))

    steps.append(step)
    return compiler.pos


def read_line(text: str, params: Parameters | None = None) -> LineValues:
    """The words of one line (comments already stripped) and its parameter settings
    (``#ref = value``, in the order written; the caller applies them after the line is
    read, as LinuxCNC does). A leftover character is an unknown word.

    Raises
    ------
    LineError
        Naming the word that cannot be read.
    """
    return compile_line(text)(Parameters() if params is None else params)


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
