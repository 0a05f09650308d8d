"""A LinuxCNC tool table: tool number -> diameter, for cutter compensation's D word.

One tool a line, words as in LinuxCNC's ``tool.tbl``::

    T1 P1 D0.25 Z+1.0 ;quarter-inch end mill
    T2 P2 D0.125

``T`` (the tool number) is required, ``D`` is the diameter (0 if not given); ``P`` (the
pocket), the offsets ``X Y Z A B C U V W``, ``I J Q`` (lathe) are read and not used.
Everything after ``;`` is a comment. Diameters are in inches (hydroservo's unit), or in
the units the reader is told (``units="mm"``: the command's ``--units``; a CNC reads its
tool table in its machine units).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.units import from_report_units

__all__ = ["read_tool_table", "parse_tool_table"]

_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)")
_LETTERS = set("TPDXYZABCUVWIJQ")


def parse_tool_table(text: str, source: str = "tool table", units: str = "in") -> dict[int, float]:
    """Tool number -> diameter (in) from a tool table's text, its diameters in ``units``
    (``"in"`` or ``"mm"``).

    Raises
    ------
    InputError
        ``"{source}: line N: word 'W': reason"`` for a word it cannot read, a line without
        T, a tool given twice or a negative diameter.
    """
    tools: dict[int, float] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        where = f"{source}: line {number}"
        words: dict[str, tuple[str, float]] = {}
        pos = 0
        while pos < len(line):
            if line[pos].isspace():
                pos += 1
                continue
            match = _WORD.match(line, pos)
            if match is None or match.group(1).upper() not in _LETTERS:
                token = line[pos:].split()[0]
                raise InputError(f"{where}: word '{token[:40]}': cannot read it as a tool word")
            letter, value = match.group(1).upper(), float(match.group(2))
            if letter in words or not math.isfinite(value):
                reason = "given twice on one line" if letter in words else "not a finite number"
                raise InputError(f"{where}: word '{match.group(0)}': {reason}")
            words[letter] = (match.group(0), value)
            pos = match.end()
        if "T" not in words:
            raise InputError(f"{where}: a tool line needs a T word (the tool number)")
        t_text, t = words["T"]
        if t != int(t) or t < 0:
            raise InputError(f"{where}: word '{t_text}': the tool number must be 0, 1, 2, ...")
        if int(t) in tools:
            raise InputError(f"{where}: word '{t_text}': tool {int(t)} given twice")
        d_text, d = words.get("D", ("D", 0.0))
        if d < 0:
            raise InputError(f"{where}: word '{d_text}': the diameter must be >= 0")
        tools[int(t)] = d if units == "in" else from_report_units(d, units)
    return tools


def read_tool_table(path: str | Path, units: str = "in") -> dict[int, float]:
    """Tool number -> diameter (in) from a LinuxCNC tool-table file (see the module), its
    diameters in ``units`` (``"in"`` or ``"mm"``)."""
    path = Path(path)
    return parse_tool_table(files.read_text(path, "tool table"), str(path), units)
