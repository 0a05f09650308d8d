"""RS274NGC (LinuxCNC) parameters and expressions for the G-code reader.

Why our own: the Python G-code packages parse words (pygcode) or an RS-274 syntax tree
(PythonicGcodeMachine) and leave the evaluation of parameters and the control flow to the
caller; the LinuxCNC interpreter is C++. What is needed is small: a recursive-descent
parser over one line's text, with RS274NGC precedence, and a parameter store with local
scopes for O-word subroutines, reporting errors the reader can name by line and word.

- numbered parameters ``#1`` .. ``#5601`` (0 until set; ``#1``-``#30`` are local to a
  subroutine call, its arguments; LinuxCNC's system parameters such as ``#5420`` the
  current X and ``#5599`` the debug-output switch are among them);
- named parameters: ``#<x>`` local to the current subroutine (or the main program),
  ``#<_x>`` global; reading one never set is an error, unless it is one of the
  controller's read-only parameters (``#<_x>``, ``#<_imperial>``, ``#<_hal[pin]>`` ...),
  which the store asks its ``system`` function for;
- ``[ ]`` expressions: binary operators from high to low precedence ``**``; ``* / MOD``;
  ``+ -``; ``EQ NE GT GE LT LE``; ``AND OR XOR`` (left to right within a level); a unary
  minus or plus belongs to the value after it (``[-2**2]`` is 4, as in LinuxCNC); the
  functions ``SIN COS TAN`` (degrees), ``ASIN ACOS ATAN`` (degrees; ``ATAN[y]/[x]``),
  ``SQRT ABS ROUND FIX FUP EXP LN`` and ``EXISTS[#<name>]``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["ExprError", "Parameters", "Reader", "MAX_NUMBERED", "LOCAL_NUMBERED"]

MAX_NUMBERED = 5601  # LinuxCNC: RS274NGC_MAX_PARAMETERS 5602
LOCAL_NUMBERED = 30  # #1..#30: a subroutine's arguments, local to its call
MAX_EXPRESSION = 10_000  # characters in one value
MAX_DEPTH = 64  # nested brackets

_NUMBER = re.compile(r"\d+\.?\d*|\.\d+", re.ASCII)
_NAME = re.compile(r"[A-Za-z]+")
FUNCTIONS = {
    "SIN": lambda x: math.sin(math.radians(x)),
    "COS": lambda x: math.cos(math.radians(x)),
    "TAN": lambda x: math.tan(math.radians(x)),
    "ASIN": lambda x: math.degrees(math.asin(x)),
    "ACOS": lambda x: math.degrees(math.acos(x)),
    "SQRT": math.sqrt,
    "ABS": abs,
    "ROUND": lambda x: float(math.floor(abs(x) + 0.5)) * (1.0 if x >= 0 else -1.0),
    "FIX": lambda x: float(math.floor(x)),
    "FUP": lambda x: float(math.ceil(x)),
    "EXP": math.exp,
    "LN": math.log,
}


def _mod(a: float, b: float) -> float:
    result = math.fmod(a, b)  # LinuxCNC: the result takes the sign of the divisor's size
    return result + abs(b) if result < 0 else result


# Levels from the lowest precedence to the highest.
LEVELS = (
    {
        "AND": lambda a, b: float(a != 0 and b != 0),
        "OR": lambda a, b: float(a != 0 or b != 0),
        "XOR": lambda a, b: float((a != 0) != (b != 0)),
    },
    {
        "EQ": lambda a, b: float(a == b),
        "NE": lambda a, b: float(a != b),
        "GT": lambda a, b: float(a > b),
        "GE": lambda a, b: float(a >= b),
        "LT": lambda a, b: float(a < b),
        "LE": lambda a, b: float(a <= b),
    },
    {"+": lambda a, b: a + b, "-": lambda a, b: a - b},
    {"*": lambda a, b: a * b, "/": lambda a, b: a / b, "MOD": _mod},
    {"**": math.pow},
)


_OPERATOR = re.compile(r"\s*(\*\*|\*|/|\+|-|MOD|EQ|NE|GT|GE|LT|LE|AND|OR|XOR)", re.I | re.A)
_SPACE = re.compile(r"\s*")


class ExprError(Exception):
    """Why a value cannot be read or computed (the reader names the word)."""


@dataclass
class Parameters:
    """The parameter store: numbered, global named, and a stack of local scopes (each a
    subroutine call: its named locals and its #1..#30). ``system(ref)`` gives the value of
    a controller's read-only parameter that was never set (None: it is not one; it may
    raise ``ExprError`` naming why the value is not known)."""

    numbered: dict[int, float] = field(default_factory=dict)
    named: dict[str, float] = field(default_factory=dict)
    scopes: list[dict] = field(default_factory=lambda: [{}])
    system: Callable[[int | str], float | None] | None = None

    def _where(self, ref: int | str) -> dict:
        if isinstance(ref, str):
            return self.named if ref.startswith("_") else self.scopes[-1]
        if len(self.scopes) > 1 and ref <= LOCAL_NUMBERED:
            return self.scopes[-1]
        return self.numbered

    def get(self, ref: int | str) -> float:
        where = self._where(ref)
        if ref in where:
            return where[ref]
        if self.system is not None:
            value = self.system(ref)
            if value is not None:
                return value
        if isinstance(ref, str):
            raise ExprError(f"parameter #<{ref}> is not defined")
        return 0.0

    def exists(self, ref: int | str) -> bool:
        return ref in self._where(ref)

    def set(self, ref: int | str, value: float) -> None:
        self._where(ref)[ref] = value

    def push(self, args: list[float] | dict[int, float]) -> None:
        """A new local scope: positional arguments #1, #2, ... or numbered ones."""
        self.scopes.append(dict(args) if isinstance(args, dict) else dict(enumerate(args, start=1)))

    def pop(self) -> None:
        if len(self.scopes) > 1:
            self.scopes.pop()


class Reader:
    """Reads values from one line's text at a position (``pos``), with the parameters."""

    def __init__(self, text: str, pos: int, params: Parameters):
        self.text, self.pos, self.params, self.depth = text, pos, params, 0

    # --- characters ------------------------------------------------------------------
    def skip(self) -> None:
        self.pos = _SPACE.match(self.text, self.pos).end()

    def peek(self, s: str) -> bool:
        self.skip()
        return self.text[self.pos : self.pos + len(s)].upper() == s

    def expect(self, s: str) -> None:
        if not self.peek(s):
            raise ExprError("malformed [ ] expression")
        self.pos += len(s)

    def name(self) -> str:
        self.skip()
        match = _NAME.match(self.text, self.pos)
        return match.group(0).upper() if match else ""

    # --- values ----------------------------------------------------------------------
    def real(self) -> float:
        """A real value: a number, ``[expression]``, ``#parameter``, a function or a signed
        real value."""
        self.skip()
        if self.pos - self._start > MAX_EXPRESSION:
            raise ExprError("[ ] expression too long or nested too deeply")
        ch = self.text[self.pos : self.pos + 1]
        if ch in ("-", "+"):
            self.pos += 1
            value = self.real()
            return -value if ch == "-" else value
        if ch == "[":
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise ExprError("[ ] expression too long or nested too deeply")
            self.pos += 1
            value = self.expression()
            self.expect("]")
            self.depth -= 1
            return value
        if ch == "#":
            return self.params.get(self.reference())
        match = _NUMBER.match(self.text, self.pos)
        if match:
            self.pos = match.end()
            return float(match.group(0))
        name = self.name()
        if name:
            return self.function(name)
        raise ExprError("malformed [ ] expression")

    def function(self, name: str) -> float:
        self.pos += len(name)
        if name == "EXISTS":
            self.expect("[")
            ref = self.reference()
            self.expect("]")
            return float(self.params.exists(ref))
        if name == "ATAN":
            y = self._bracketed()
            self.expect("/")
            x = self._bracketed()
            return math.degrees(math.atan2(y, x))
        if name not in FUNCTIONS:
            raise ExprError(f"unknown function '{name}'")
        arg = self._bracketed()
        try:
            return float(FUNCTIONS[name](arg))
        except ValueError:
            raise ExprError(f"{name}[{arg:g}] is not defined (outside its domain)") from None

    def _bracketed(self) -> float:
        if not self.peek("["):
            raise ExprError("malformed [ ] expression")
        return self.real()

    def expression(self, level: int = 0) -> float:
        if level == len(LEVELS):
            return self.real()
        ops = LEVELS[level]
        left = self.expression(level + 1)
        while True:
            match = _OPERATOR.match(self.text, self.pos)
            op = match.group(1).upper() if match else None
            if op not in ops:
                return left
            self.pos = match.end()
            right = self.expression(level + 1)
            try:
                left = ops[op](left, right)
            except ZeroDivisionError:
                raise ExprError("division by zero") from None
            except ValueError:
                raise ExprError(f"{left:g} {op} {right:g} is not defined") from None
            except OverflowError:
                left = math.inf

    def reference(self) -> int | str:
        """After ``#``: the parameter it names (an int, or a lower-case name)."""
        self.skip()
        self.expect("#")
        self.skip()
        if self.peek("<"):
            end = self.text.find(">", self.pos)
            if end < 0:
                raise ExprError("parameter name without a closing '>'")
            name = "".join(self.text[self.pos + 1 : end].split()).lower()
            self.pos = end + 1
            if not name:
                raise ExprError("empty parameter name #<>")
            return name
        value = self.real()
        index = round(value)
        if abs(value - index) > 1e-6 or not 1 <= index <= MAX_NUMBERED:
            raise ExprError(f"parameter number {value:g} is not 1..{MAX_NUMBERED}")
        return index

    def value(self) -> float:
        """Read one real value from ``pos``; a finite number."""
        self._start = self.pos
        try:
            result = self.real()
        except RecursionError:
            raise ExprError("[ ] expression too long or nested too deeply") from None
        except OverflowError:
            result = math.inf
        if not math.isfinite(result):
            raise ExprError("the [ ] expression is not a finite number")
        return result

    _start = 0
