"""The values of an acceptance report: the JSON's schema name, a model value (inches, or
ms, urad, ppm) shown in the report's units with its key, and the conditions' table."""

from __future__ import annotations

from typing import Any

from hydroservo.io.units import ReportUnits, report_dict

__all__ = ["SCHEMA", "conditions_dict", "shown_value", "stated_conditions", "value_key"]

SCHEMA = "hydroservo accept 1"


def shown_value(value: float | None, unit: str, units: ReportUnits) -> tuple[float | None, str]:
    """A model value in the report: an inch length in um (mm reports) or mils, others as
    they are; the value and its unit's label."""
    if value is None:
        return None, units.small_label if unit == "in" else unit
    if unit == "in":  # to 12 digits: a limit given in um comes back as it was given
        return float(f"{value * units.small:.12g}"), units.small_label
    return value, unit


def value_key(stem: str, unit: str, units: ReportUnits) -> str:
    """``value_um``, ``G_b_mils``, ``limit_ppm``: a key with the report's unit."""
    return f"{stem}_{shown_value(0.0, unit, units)[1]}"


def conditions_dict(acceptance) -> dict[str, Any]:
    """The conditions in the report's units (``radius_mm``...), with the tests run."""
    units = acceptance.report_units
    out: dict[str, Any] = {}
    if acceptance.conditions is not None:
        out = acceptance.conditions.to_dict()
        if not units.is_inch:
            out = report_dict(out, lengths=("centre_x_in", "centre_y_in", "radius_in"))
    out["machine_file"] = acceptance.machine_file
    out["tests"] = [
        {
            "name": t.name,
            f"radius_{units.length_label}": t.result.radius_in * units.length,
            f"feed_{units.length_label}_per_min": t.result.feed_in_per_min * units.length,
            "directions": list(t.result.directions),
            "files": [run.label for run in t.result.runs],
        }
        for t in acceptance.tests
    ]
    return out


def stated_conditions(acceptance) -> list[list[str]]:
    """The conditions table of the HTML and PDF reports: the conditions file's rows, the
    radius and feed it leaves out taken from the tests as run, and the tests' directions."""
    units = acceptance.report_units
    tests = acceptance.tests
    conditions = acceptance.conditions
    rows = [list(row) for row in conditions.stated(units)] if conditions is not None else []
    if not rows:
        rows = [["conditions", "not given (--conditions)"], ["radius", ""], ["feed", ""]]
    run = {
        "radius": sorted({units.length_text(t.result.radius_in, ".6g") for t in tests}),
        "feed": sorted(
            {
                f"{t.result.feed_in_per_min * units.length:.6g} {units.length_label}/min"
                for t in tests
            }
        ),
    }
    for row in rows:
        if row[0] in run and row[1] in ("", "not stated"):
            row[1] = ", ".join(run[row[0]]) + " (as run: from the options or the data)"
    directions = sorted({"+".join(t.result.directions) for t in tests})
    rows.append(["directions", ", ".join(directions)])
    if acceptance.machine_file is not None:
        rows.append(["machine file", acceptance.machine_file])
    return rows
