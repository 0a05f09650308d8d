"""The README's comparison table: ``hydroservo compare --design B`` (README
"Compensations in the controller"; about a minute)."""

from __future__ import annotations

import re

from hydroservo.studies.comparison import compare

ROW_NAMES = {
    "none": "none",
    "optimal commands": "optimal",
    "robust optimal commands": "robust",
    "learning commands": "learning",
    "FF1/FF2": "ff",
    "backlash + quadrant compensation": "backlash_quadrant",
    "cross-coupled control": "ccc",
    "all four compensations": "all",
}


def _row_name(label: str) -> str:
    for start, name in ROW_NAMES.items():
        if re.sub(r" \(.*", "", label) == start:
            return name
    raise KeyError(f"comparison row {label!r} has no name in docs/measured/comparison.py")


def table() -> dict[str, float]:
    """``ROW.index``, ``ROW.max_mils``, ``ROW.worst_index``, ``ROW.worst_max_mils`` and the
    tuned keys ``ROW.KEY`` of every row."""
    out: dict[str, float] = {}
    for row in compare("B").rows:
        name = _row_name(row.label)
        out[f"{name}.index"] = row.index
        out[f"{name}.max_mils"] = row.max_error_in * 1e3
        out[f"{name}.worst_index"] = row.worst_index
        out[f"{name}.worst_max_mils"] = row.worst_max_error_in * 1e3
        out[f"{name}.seconds"] = row.seconds
        for key, value in row.keys.items():
            out[f"{name}.{key}"] = value
    return out
