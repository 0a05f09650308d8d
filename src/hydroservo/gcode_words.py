"""The G-code reader's tokenizer: a program's lines and each line's words.

- :func:`program_lines`: the lines to execute, without ``( )`` and ``;`` comments, block
  delete ``/`` and the ``%`` that opens and ends a program;
- :func:`read_line` and :func:`tokenize`: each line's words (letter, text as written,
  value; ``#`` parameters and ``[ ]`` expressions evaluated by :mod:`hydroservo.gcode_expr`)
  and its parameter settings;
- :class:`Block`: one line's words sorted for execution (G codes, M codes, value words);
- :class:`LineError`: a refusal within one line, naming the word (the interpreter adds the
  file and the line number).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field

from .gcode_expr import ExprError, Parameters, Reader

__all__ = [
    "Block",
    "LineError",
    "Word",
    "program_lines",
    "read_line",
    "strip_comments",
    "tokenize",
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
