"""The one place where ``accept`` reads a circular test's faults: the diagnosis (name ->
value, unit, confidence, per-axis values, method, what it cannot separate and the test
that would) and the ranked contributions (name -> share of the faults' effects, its
peak-to-valley effect and the change in G_b without it, the faults it cross-talks with),
from the fault analysis of :mod:`hydroservo.studies.circle.faults` (``fault_analysis``).

Values stay in the model's units: lengths in inches, the others as named
(:data:`~hydroservo.studies.accept.tolerances.DIAGNOSIS_UNITS`).
"""

from __future__ import annotations

import math

from hydroservo.studies.accept.tolerances import DIAGNOSIS_UNITS
from hydroservo.studies.circle.faults import fault_analysis

__all__ = ["SOURCE", "faults_of"]

SOURCE = "the fault analysis (studies/circle/faults.py)"


def faults_of(result, pitch_in=(None, None)) -> tuple[dict, dict, str]:
    """The diagnosis and contributions of one circular test.

    Parameters
    ----------
    result : CircularTestResult
        A measured test (its runs and figures).
    pitch_in : (float or None, float or None)
        The lead-screw pitches, in, when known (else scanned).

    Returns
    -------
    diagnosis : dict
        name -> ``{"value", "unit", "ci95", "per_axis", "method", "cannot_separate",
        "separating_test"}`` for each of ``DIAGNOSIS_UNITS`` (value NaN: not estimated;
        ``per_axis``: axis -> value).
    contributions : dict
        name -> ``{"percent", "peak_to_valley_in", "delta_G_in"}`` (delta G: G_b less
        G_b of the data without that fault, in), and ``cross_talk`` (the faults it
        cross-talks with, over the fault analysis's threshold) where there are any;
        largest first.
    source : str
        Which analysis gave them (:data:`SOURCE`).
    """
    analysis = fault_analysis(result.runs, result.feed_in_per_min, pitch_in)
    diagnosis = {}
    for name, unit in DIAGNOSIS_UNITS.items():
        found = dict(analysis.diagnosis.get(name, {}))
        diagnosis[name] = _entry(
            found.get("value", math.nan),
            found.get("unit", unit),
            found.get("ci95"),
            _axis_values(found.get("per_axis")),
            found.get("method", "not estimated by the fault analysis"),
            found.get("cannot_separate", ""),
            found.get("separating_test"),
        )
    contributions = {
        name: {
            "percent": float(c["percent"]),
            "peak_to_valley_in": float(c["peak_to_valley_in"]),
            "delta_G_in": float(c.get("delta_G_in", math.nan)),
        }
        for name, c in analysis.contributions.items()
    }
    for pair in analysis.flagged:  # both ways: each lists the other
        for name, other in (
            (pair["fault"], pair["takes_from"]),
            (pair["takes_from"], pair["fault"]),
        ):
            if name in contributions:
                listed = contributions[name].setdefault("cross_talk", [])
                if other not in listed:
                    listed.append(other)
    return diagnosis, _ranked(contributions), SOURCE


def _axis_values(per_axis) -> dict | None:
    """Per axis, its value (the fault analysis gives ``{"value", "ci95"}`` per axis)."""
    if not per_axis:
        return None
    return {a: v["value"] if isinstance(v, dict) else v for a, v in per_axis.items()}


def _entry(value, unit, ci95, per_axis, method, cannot, separating) -> dict:
    return {
        "value": float(value),
        "unit": unit,
        "ci95": None if ci95 is None else [float(v) for v in ci95],
        "per_axis": None if per_axis is None else {k: float(v) for k, v in per_axis.items()},
        "method": method,
        "cannot_separate": cannot,
        "separating_test": separating,
    }


def _ranked(contributions: dict) -> dict:
    return dict(sorted(contributions.items(), key=lambda kv: -kv[1]["percent"]))
