"""RS274NGC (LinuxCNC) parameters and expressions for the G-code reader.

Why our own: the Python G-code packages parse words (pygcode) or an RS-274 syntax tree
(PythonicGcodeMachine) and leave the evaluation of parameters and the control flow to the
caller; the LinuxCNC interpreter is C++. What is needed is small: a recursive-descent
parser over one line's text, with RS274NGC precedence, and a parameter store with local
scopes for O-word subroutines, reporting errors the reader can name by line and word.

- numbered parameters ``#1`` .. ``#5601`` (0 until set; ``#1``-``#30`` are local to a
  subroutine call, its arguments; LinuxCNC's system parameters such as ``#5420`` the
  current X and ``#5599`` the debug-output switch are among them); ``#0`` is Fanuc's
  vacant value (:class:`Vacant`: 0 in arithmetic; ``[#1 EQ #0]`` holds when #1 was never
  set, ``#1 = #0`` unsets #1; in a G65 macro call an address whose value is vacant is
  left out of its block, ``G1 X#24`` without an X argument);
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

__all__ = [
    "VACANT",
    "Vacant",
    "Compiler",
    "Evaluator",
    "ExprError",
    "Parameters",
    "Reader",
    "MAX_NUMBERED",
    "LOCAL_NUMBERED",
]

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


class Vacant(float):
    """Fanuc's <vacant> value: 0 in arithmetic and in GT GE LT LE; ``EQ`` and ``NE`` with
    ``#0`` tell it from 0 (``[#1 EQ #0]`` holds when #1 was never set)."""

    __slots__ = ()


VACANT = Vacant(0.0)  # #0
UNSET = Vacant(0.0)  # a numbered parameter never set (0, as LinuxCNC reads it)


def _equal(a: float, b: float) -> bool:
    """EQ: Fanuc's rule where ``#0`` is one side (vacant only equals vacant), else the
    values' (an unset parameter equals 0, as in LinuxCNC)."""
    if a is VACANT or b is VACANT:
        return isinstance(a, Vacant) and isinstance(b, Vacant)
    return a == b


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
        "EQ": lambda a, b: float(_equal(a, b)),
        "NE": lambda a, b: float(not _equal(a, b)),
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
    fanuc: list[bool] = field(default_factory=lambda: [False])  # per scope: a G65 macro's

    def in_macro(self) -> bool:
        """Whether the current scope is a Fanuc macro call's (G65): there an address whose
        value is vacant is left out of its block, as Fanuc does."""
        return self.fanuc[-1]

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
        if ref == 0:
            return VACANT
        if self.system is not None:
            value = self.system(ref)
            if value is not None:
                return value
        if isinstance(ref, str):
            raise ExprError(f"parameter #<{ref}> is not defined")
        return UNSET

    def exists(self, ref: int | str) -> bool:
        return ref in self._where(ref)

    def set(self, ref: int | str, value: float) -> None:
        """Set a parameter; a vacant value (``#1 = #0``) makes it unset again."""
        if isinstance(value, Vacant):
            self._where(ref).pop(ref, None)
        else:
            self._where(ref)[ref] = value

    def push(self, args: list[float] | dict[int, float], fanuc: bool = False) -> None:
        """A new local scope: positional arguments #1, #2, ... or numbered ones (``fanuc``:
        a G65 macro call's)."""
        self.scopes.append(dict(args) if isinstance(args, dict) else dict(enumerate(args, start=1)))
        self.fanuc.append(fanuc)

    def pop(self) -> None:
        if len(self.scopes) > 1:
            self.scopes.pop()
            self.fanuc.pop()


Evaluator = Callable[[Parameters], float]


def _index(value: float) -> int:
    """The parameter number ``value`` names (a whole number 1..MAX_NUMBERED, or 0: Fanuc's
    vacant ``#0``, read-only)."""
    ref = round(value)
    if abs(value - ref) > 1e-6 or not 0 <= ref <= MAX_NUMBERED:
        raise ExprError(f"parameter number {value:g} is not 1..{MAX_NUMBERED} (or #0, vacant)")
    return ref


def _constant(value: float) -> Evaluator:
    return lambda params: value


def _negated(inner: Evaluator) -> Evaluator:
    return lambda params: -inner(params)


def _parameter(ref: Callable[[Parameters], int | str]) -> Evaluator:
    return lambda params: params.get(ref(params))


def _applied(name: str, function: Callable[[float], float], arg: Evaluator) -> Evaluator:
    def evaluate(params: Parameters) -> float:
        x = arg(params)
        try:
            return float(function(x))
        except ValueError:
            raise ExprError(f"{name}[{x:g}] is not defined (outside its domain)") from None

    return evaluate


def _chain(first: Evaluator, rest: list[tuple[str, Callable, Evaluator]]) -> Evaluator:
    """Operators of one precedence level, left to right (a loop, not nested calls: a long
    chain ``1+1+...`` does not deepen the stack)."""

    def evaluate(params: Parameters) -> float:
        left = first(params)
        for op, combine, right_of in rest:
            right = right_of(params)
            try:
                left = combine(left, right)
            except ZeroDivisionError:
                raise ExprError("division by zero") from None
            except ValueError:
                raise ExprError(f"{left:g} {op} {right:g} is not defined") from None
            except OverflowError:
                left = math.inf
        return left

    return evaluate


def _finite(inner: Evaluator) -> Evaluator:
    def evaluate(params: Parameters) -> float:
        try:
            result = inner(params)
        except OverflowError:
            result = math.inf
        except RecursionError:
            raise ExprError("[ ] expression too long or nested too deeply") from None
        if not math.isfinite(result):
            raise ExprError("the [ ] expression is not a finite number")
        return result

    return evaluate


class Compiler:
    """Reads values from one line's text at a position (``pos``) into evaluators: functions
    of the parameters that give the value. A line is read once; a line run again (in a
    loop, a subroutine called many times) only evaluates what was read. Errors of reading
    (a malformed expression) are raised here, errors of values (a parameter not defined,
    division by zero) when the evaluator runs; both are :class:`ExprError`."""

    def __init__(self, text: str, pos: int = 0):
        self.text, self.pos, self.depth = text, pos, 0
        self._start = pos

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
    def real(self) -> Evaluator:
        """A real value: a number, ``[expression]``, ``#parameter``, a function or a signed
        real value."""
        self.skip()
        if self.pos - self._start > MAX_EXPRESSION:
            raise ExprError("[ ] expression too long or nested too deeply")
        ch = self.text[self.pos : self.pos + 1]
        if ch in ("-", "+"):
            self.pos += 1
            inner = self.real()
            return _negated(inner) if ch == "-" else inner
        if ch == "[":
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise ExprError("[ ] expression too long or nested too deeply")
            self.pos += 1
            inner = self.expression()
            self.expect("]")
            self.depth -= 1
            return inner
        if ch == "#":
            return _parameter(self.reference())
        match = _NUMBER.match(self.text, self.pos)
        if match:
            self.pos = match.end()
            return _constant(float(match.group(0)))
        name = self.name()
        if name:
            return self.function(name)
        raise ExprError("malformed [ ] expression")

    def function(self, name: str) -> Evaluator:
        self.pos += len(name)
        if name == "EXISTS":
            self.expect("[")
            ref = self.reference()
            self.expect("]")
            return lambda params: float(params.exists(ref(params)))
        if name == "ATAN":
            y = self._bracketed()
            self.expect("/")
            x = self._bracketed()
            return lambda params: math.degrees(math.atan2(y(params), x(params)))
        if name not in FUNCTIONS:
            raise ExprError(f"unknown function '{name}'")
        return _applied(name, FUNCTIONS[name], self._bracketed())

    def _bracketed(self) -> Evaluator:
        if not self.peek("["):
            raise ExprError("malformed [ ] expression")
        return self.real()

    def expression(self, level: int = 0) -> Evaluator:
        """Binary operators from ``LEVELS[level]`` down (RS274NGC precedence)."""
        if level == len(LEVELS):
            return self.real()
        ops = LEVELS[level]
        first = self.expression(level + 1)
        rest = []
        while True:
            match = _OPERATOR.match(self.text, self.pos)
            op = match.group(1).upper() if match else None
            if op not in ops:
                return _chain(first, rest) if rest else first
            self.pos = match.end()
            rest.append((op, ops[op], self.expression(level + 1)))

    def reference(self) -> Callable[[Parameters], int | str]:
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
            return lambda params: name
        literal = _NUMBER.match(self.text, self.pos)
        number = self.real()
        if literal and literal.end() == self.pos:  # #12: the same parameter every time
            ref = _index(float(literal.group(0)))
            return lambda params: ref
        return lambda params: _index(number(params))

    def value(self, operators: bool = False) -> Evaluator:
        """Read one real value from ``pos``: its evaluator gives a finite number (or raises
        ``ExprError``). ``operators``: go on over binary operators after it (the right
        side of a Fanuc assignment, ``#1=#1+1``: the statement's expression)."""
        self._start = self.pos
        try:
            inner = self.expression() if operators else self.real()
        except RecursionError:
            raise ExprError("[ ] expression too long or nested too deeply") from None
        return _finite(inner)


class Reader:
    """Reads and evaluates values from one line's text at a position (``pos``), with the
    parameters (:class:`Compiler`, evaluated at once)."""

    def __init__(self, text: str, pos: int, params: Parameters):
        self.compiler, self.params = Compiler(text, pos), params

    @property
    def pos(self) -> int:
        return self.compiler.pos

    def value(self) -> float:
        """Read one real value from ``pos``; a finite number."""
        return self.compiler.value()(self.params)
