"""accept.json: an :class:`~hydroservo.studies.accept.result.Acceptance` as JSON-ready
data in its report's units, every value's key naming its unit (``value_um``,
``limit_ppm``, ``peak_to_valley_mils``); and the rows the HTML and PDF reports show, made
from that same data so the three never disagree."""

from __future__ import annotations

import math
from typing import Any

from hydroservo.studies.accept.values import SCHEMA, conditions_dict, shown_value, value_key

__all__ = [
    "FIX_HEADER",
    "diagnosis_rows",
    "figure_rows",
    "fix_rows",
    "fix_summary",
    "mark",
    "number",
    "report_data",
]


def _figures(test, units) -> dict:
    out = {}
    for name, entry in test.figures.items():
        out[name] = {
            value_key("value", "in", units): shown_value(entry["value_in"], "in", units)[0],
            value_key("limit", "in", units): shown_value(entry["limit_in"], "in", units)[0],
            "pass": entry["pass"],
        }
    return out


def _diagnosis(test, units) -> dict:
    out = {}
    for name, entry in test.diagnosis.items():
        unit = entry["unit"]
        value, label = shown_value(entry["value"], unit, units)
        item: dict[str, Any] = {f"value_{label}": value, "unit": label}
        ci = entry["ci95"]
        item[f"ci95_{label}"] = None if ci is None else [shown_value(v, unit, units)[0] for v in ci]
        for axis, v in (entry["per_axis"] or {}).items():
            item[f"{axis}_{label}"] = shown_value(v, unit, units)[0]
        item[f"limit_{label}"] = shown_value(entry["limit"], unit, units)[0]
        item["pass"] = entry["pass"]
        for key in ("method", "cannot_separate", "separating_test"):
            item[key] = entry[key]
        out[name] = item
    return out


def _contributions(test, units) -> dict:
    return {
        name: {
            "percent": c["percent"],
            value_key("peak_to_valley", "in", units): c["peak_to_valley_in"] * units.small,
            value_key("delta_G_b", "in", units): c["delta_G_in"] * units.small,
            "cross_talk_with": list(c.get("cross_talk", [])),
        }
        for name, c in test.contributions.items()
    }


def report_data(acceptance) -> dict[str, Any]:
    """The JSON of accept.json (see :meth:`Acceptance.to_dict`)."""
    units = acceptance.report_units
    tests = acceptance.tests
    tolerances = acceptance.tolerances
    return {
        "schema": SCHEMA,
        "units": f"report in {units.name}: lengths of the circle in {units.length_label}, "
        f"deviations in {units.small_label}; ms, urad, ppm as named",
        "verdict": acceptance.verdict,
        "summary": acceptance.summary(),
        "conditions": conditions_dict(acceptance),
        "tolerances": None
        if tolerances is None
        else {
            "file": tolerances.path,
            "source": tolerances.source,
            "machine_class": acceptance.machine_class,
            "feed_rows": {
                t.name: None
                if t.feed_row_in_per_min is None
                else t.feed_row_in_per_min * units.length
                for t in tests
            },
        },
        "figures": {t.name: _figures(t, units) for t in tests},
        "diagnosis": {t.name: _diagnosis(t, units) for t in tests},
        "diagnosis_source": {t.name: t.fault_source for t in tests},
        "contributions": {t.name: _contributions(t, units) for t in tests},
        "history": acceptance.history,
        "fixes": acceptance.fixes,
    }


def number(value, spec: str = ".3g") -> str:
    """A value for a table: ``-`` when missing or not finite."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:{spec}}"


def mark(passed) -> str:
    """``PASS``, ``FAIL`` or ``-`` (not judged)."""
    return "-" if passed is None else "PASS" if passed else "FAIL"


def figure_rows(data: dict, name: str) -> list[list[str]]:
    """The figure table of one test: figure, value, limit, mark."""
    rows = []
    for figure, entry in data["figures"][name].items():
        value_key_, limit_key = (k for k in entry if k != "pass")
        unit = value_key_.rsplit("_", 1)[1]
        rows.append(
            [
                figure,
                f"{number(entry[value_key_])} {unit}",
                number(entry[limit_key], ".4g"),
                mark(entry["pass"]),
            ]
        )
    return rows


def diagnosis_rows(data: dict, name: str) -> list[list[str]]:
    """The diagnosis table of one test: name, value, unit, 95 % interval, per axis,
    limit, mark, what it cannot separate (and the test that would)."""
    rows = []
    for diag, entry in data["diagnosis"][name].items():
        unit = entry["unit"]
        ci = entry[f"ci95_{unit}"]
        axes = ", ".join(
            f"{a} {number(entry[f'{a}_{unit}'])}" for a in ("x", "y") if f"{a}_{unit}" in entry
        )
        caveat = entry["cannot_separate"] or ""
        if entry["separating_test"]:
            caveat += f" (separate it: {entry['separating_test']})"
        rows.append(
            [
                diag.replace("_", " "),
                number(entry[f"value_{unit}"]),
                unit,
                "-" if ci is None else f"{number(ci[0])} .. {number(ci[1])}",
                axes or "-",
                number(entry[f"limit_{unit}"], ".4g"),
                mark(entry["pass"]),
                caveat or "-",
            ]
        )
    return rows


FIX_HEADER = ["fault", "kind", "setting", "value", "unit", "G_b before", "G_b after", "note"]


def fix_rows(entry: dict, small: str) -> list[list[str]]:
    """The predicted fix's table of one test (:func:`.fix_report.fix_data`'s rows)."""
    return [
        [
            r["fault"].replace("_", " "),
            r["kind"],
            r["setting"],
            number(r["value"], ".4g"),
            r["unit"],
            number(r[f"G_b_before_{small}"]),
            number(r[f"G_b_after_{small}"]),
            r["note"],
        ]
        for r in entry["rows"]
    ]


def fix_summary(entry: dict, small: str) -> str:
    """One line: the machine and G_b measured, simulated on it, predicted after the fix."""
    if entry["machine"] is None:
        return entry["note"]
    g = [number(entry[f"G_b_{k}_{small}"]) for k in ("measured", "simulated", "predicted")]
    fitted = entry.get("identified")
    rms = "" if not fitted else f" (its fit's residual {number(fitted['rms_um'])} um rms)"
    return (
        f"{entry['note']}; G_b measured {g[0]} {small}, simulated on that machine{rms} "
        f"{g[1]} {small}, predicted after the servo fixes {g[2]} {small}"
    )
