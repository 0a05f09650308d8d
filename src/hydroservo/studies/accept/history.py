"""Trends of one machine between acceptance reports (``accept --history DIR``): the
earlier accept.json files of the same machine in a folder, oldest first, each test's
figures in them, and the change in each figure since the last report and since the first.

Reports in either unit are read (their keys name the unit: ``value_um``, ``value_mils``);
the trends are given in the new report's units. A file that is not an accept.json, or of
another machine, is skipped; an accept.json that cannot be read is refused in one line.
"""

from __future__ import annotations

import json
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.units import LENGTHS
from hydroservo.studies.accept.values import SCHEMA, shown_value

__all__ = ["earlier_reports", "trends"]

_PER_INCH = {unit: LENGTHS["in"] / metres for unit, metres in LENGTHS.items()}


def _inches(entry: dict) -> float | None:
    """An earlier figure's value in inches, from its ``value_<unit>`` key."""
    for key, value in entry.items():
        unit = key.removeprefix("value_")
        if key.startswith("value_") and unit in _PER_INCH:
            return None if value is None else float(value) / _PER_INCH[unit]
    return None


def earlier_reports(folder: str | Path, machine: str) -> list[tuple[str, Path, dict]]:
    """The accept.json files of ``machine`` under ``folder``: (date, path, data), oldest
    first (by the conditions' date, then the file's path)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"--history {folder}: no such folder")
    found = []
    for path in sorted(folder.rglob("accept.json")):
        try:
            data = json.loads(files.read_text(path, "JSON"))
        except json.JSONDecodeError as exc:
            raise InputError(f"--history {path}: not JSON: {exc.msg} (line {exc.lineno})") from None
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            continue
        conditions = data.get("conditions") or {}
        if conditions.get("machine") != machine:
            continue
        if not isinstance(data.get("figures"), dict):
            raise InputError(f"--history {path}: key 'figures': not a table of tests")
        found.append((str(conditions.get("date", "")), path, data))
    return sorted(found, key=lambda item: (item[0], str(item[1])))


def trends(acceptance, folder: str | Path) -> list[dict]:
    """Per test of ``acceptance`` found in earlier reports: each report's date, file and
    figures, and the change now since the last and since the first (report units).

    Returns
    -------
    list of dict
        ``{"test", "reports": [{"date", "file", "<figure>_<unit>"...}], "change_since_last",
        "change_since_first"}``, a test without earlier reports left out.
    """
    units = acceptance.report_units
    earlier = earlier_reports(folder, acceptance.conditions.machine)
    label = shown_value(0.0, "in", units)[1]
    out = []
    for test in acceptance.tests:
        rows = []
        for date, path, data in earlier:
            figures = data["figures"].get(test.name)
            if not isinstance(figures, dict):
                continue
            values = {
                name: _inches(entry) for name, entry in figures.items() if isinstance(entry, dict)
            }
            rows.append({"date": date, "file": str(path), "values_in": values})
        if not rows:
            continue
        now = {name: e["value_in"] for name, e in test.figures.items()}

        def change(row, now=now):
            return {
                f"{name}_{label}": (value - row["values_in"][name]) * units.small
                for name, value in now.items()
                if row["values_in"].get(name) is not None
            }

        out.append(
            {
                "test": test.name,
                "reports": [
                    {
                        "date": r["date"],
                        "file": r["file"],
                        **{
                            f"{n}_{label}": None if v is None else v * units.small
                            for n, v in r["values_in"].items()
                        },
                    }
                    for r in rows
                ],
                "now": {f"{n}_{label}": v * units.small for n, v in now.items()},
                "change_since_last": change(rows[-1]),
                "change_since_first": change(rows[0]),
            }
        )
    return out
