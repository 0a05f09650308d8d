"""The one place where ``accept`` reads a circular test's faults: the diagnosis (name ->
value, unit, confidence, per-axis values, method, what it cannot separate and the test
that would) and the ranked contributions (name -> share of the faults' effects, its
peak-to-valley effect and the change in G_b without it).

The fault analysis of :mod:`hydroservo.studies.circle.faults` (``fault_analysis``) is used
where it is installed; until then, an interim one from the circular test's own diagnostics
(:mod:`hydroservo.studies.circle.diagnostics`: backlash, squareness, scale, cyclic error,
servo mismatch; the reversal spikes of :mod:`~hydroservo.studies.circle.reversals`):
lateral play and straightness are then not estimated, and no confidence is given.

Values stay in the model's units: lengths in inches, the others as named
(:data:`~hydroservo.studies.accept.tolerances.DIAGNOSIS_UNITS`).
"""

from __future__ import annotations

import importlib.util
import math

import numpy as np

from hydroservo.studies.accept.tolerances import DIAGNOSIS_UNITS
from hydroservo.studies.circle import figures as circle_figures
from hydroservo.studies.circle.runs import CircleRun

__all__ = ["FAULTS_MODULE", "faults_of"]

FAULTS_MODULE = "hydroservo.studies.circle.faults"
INTERIM = "interim (the circle diagnostics; studies/circle/faults.py not installed)"

# What each interim estimate cannot tell apart, and the test that would.
_LIMITS = {
    "squareness": (
        "with one direction, servo mismatch (the same sin 2 theta ellipse)",
        "run both directions (ccw and cw)",
    ),
    "servo_mismatch": (
        "a dynamic gain difference of the axes leaks into the scale mismatch",
        "a second feed (the mismatch grows with F, a scale error does not)",
    ),
    "scale_mismatch": (
        "servo dynamics (a gain difference of the axes at w = F/R) read as scale",
        "a second feed: a true scale mismatch does not change with it",
    ),
    "backlash": ("lateral play of the other axis at the same reversal", None),
    "reversal_spikes": ("a spike narrower than the samples' spacing (a lower bound)", None),
    "cyclic_error": ("a cyclic error whose pitch is under the shortest looked for", None),
}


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
        Which analysis gave them.
    """
    if importlib.util.find_spec(FAULTS_MODULE) is not None:
        return _from_fault_analysis(result, pitch_in)
    return _interim_diagnosis(result), _interim_contributions(result), INTERIM


def _axis_values(per_axis) -> dict | None:
    """Per axis, its value (the fault analysis gives ``{"value", "ci95"}`` per axis)."""
    if not per_axis:
        return None
    return {a: v["value"] if isinstance(v, dict) else v for a, v in per_axis.items()}


def _from_fault_analysis(result, pitch_in) -> tuple[dict, dict, str]:
    """The fault analysis's own diagnosis and contributions (studies/circle/faults.py)."""
    from importlib import import_module

    analysis = import_module(FAULTS_MODULE).fault_analysis(
        result.runs, result.feed_in_per_min, pitch_in
    )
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
    for pair in getattr(analysis, "cross_talk", None) or []:
        if pair.get("flagged"):
            for name, other in (
                (pair["fault"], pair["takes_from"]),
                (pair["takes_from"], pair["fault"]),
            ):
                if name in contributions:
                    listed = contributions[name].setdefault("cross_talk", [])
                    if other not in listed:
                        listed.append(other)
    return diagnosis, _ranked(contributions), "the fault analysis (studies/circle/faults.py)"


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


def _larger(x: float, y: float) -> float:
    """The axis value of the larger magnitude (its sign kept)."""
    return x if abs(x) >= abs(y) else y


def _interim_diagnosis(result) -> dict:
    """The diagnosis from the circular test's figures (see the module's docstring)."""
    f = result.figures
    both = len(result.runs) == 2
    spikes = {"x": math.nan, "y": math.nan}
    for s in f.get("reversal_spikes", []):
        if math.isfinite(s["height_in"]) and math.isfinite(s["width_deg"]) and s["width_deg"] > 0:
            spikes[s["axis"]] = np.nanmax([spikes[s["axis"]], abs(s["height_in"])])
    spikes = {a: (0.0 if math.isnan(v) else float(v)) for a, v in spikes.items()}
    b, c = f["backlash"], f["cyclic_error"]
    cyclic = {a: c[f"{a}_amplitude_in"] for a in ("x", "y")}
    values = {
        "backlash": (_larger(b["x_in"], b["y_in"]), {"x": b["x_in"], "y": b["y_in"]}, b["method"]),
        "reversal_spikes": (max(spikes.values()), spikes, f["reversal_method"]),
        "cyclic_error": (float(np.nanmax([*cyclic.values(), 0.0])), cyclic, c["method"]),
        "servo_mismatch": (f["servo_mismatch_ms"], None, f["servo_mismatch_method"]),
        "squareness": (f["squareness"]["urad"], None, f["squareness"]["method"]),
        "scale_mismatch": (f["scale_mismatch"]["ppm"], None, f["scale_mismatch"]["method"]),
    }
    out = {}
    for name, unit in DIAGNOSIS_UNITS.items():
        if name not in values:
            out[name] = _entry(math.nan, unit, None, None, f"not estimated: {INTERIM}", "", None)
            continue
        value, per_axis, method = values[name]
        cannot, separating = _LIMITS.get(name, ("", None))
        if name == "squareness" and both:
            cannot, separating = "", None
        out[name] = _entry(value, unit, None, per_axis, method, cannot, separating)
    return out


def _signatures(result) -> dict[str, list[np.ndarray]]:
    """Each fitted fault's radial deviation at each run's samples (in): the diagnostics'
    first-order signatures times their estimates."""
    from hydroservo.studies.circle.diagnostics import _columns

    f = result.figures
    omega = result.feed_in_per_min / 60.0 / result.radius_in
    mismatch = f["servo_mismatch_ms"]
    coef = {
        "scale_mismatch": {"scale": f["scale_mismatch"]["ppm"] * 1e-6},
        "squareness": {"squareness": f["squareness"]["urad"] * 1e-6},
        "servo_mismatch": {"mismatch": mismatch * 1e-3 * omega if math.isfinite(mismatch) else 0},
        "backlash": {"backlash_x": f["backlash"]["x_in"], "backlash_y": f["backlash"]["y_in"]},
    }
    out: dict[str, list[np.ndarray]] = {name: [] for name in coef}
    for run in result.runs:
        columns, _ = _columns(run, np.mod(run.theta, 2 * math.pi))
        for name, parts in coef.items():
            out[name].append(sum(columns[k] * v for k, v in parts.items()))
    return out


def _without(run: CircleRun, signature: np.ndarray) -> CircleRun:
    return CircleRun.from_dr(run.direction, run.radius_in, run.theta, run.dr_in - signature)


def _interim_contributions(result) -> dict:
    """Each fault's peak-to-valley effect, its share of their sum, and delta G: G_b less
    G_b of the data with that fault alone removed, in."""
    g_b = result.figures["G_b"]
    found = {}
    for name, parts in _signatures(result).items():
        ptp = float(np.ptp(np.concatenate(parts)))
        removed = [_without(run, part) for run, part in zip(result.runs, parts)]
        found[name] = (ptp, g_b - circle_figures.circular_deviation(removed)[0])
    diagnosis = _interim_diagnosis(result)
    for name in ("reversal_spikes", "cyclic_error"):  # no signature kept: no change in G
        value = diagnosis[name]["value"]
        ptp = (1.0 if name == "reversal_spikes" else 2.0) * abs(value)
        found[name] = (ptp if math.isfinite(ptp) else 0.0, math.nan)
    total = sum(ptp for ptp, _ in found.values())
    contributions = {
        name: {
            "percent": 100.0 * ptp / total if total > 0 else 0.0,
            "peak_to_valley_in": ptp,
            "delta_G_in": delta,
        }
        for name, (ptp, delta) in found.items()
    }
    return _ranked(contributions)


def _ranked(contributions: dict) -> dict:
    return dict(sorted(contributions.items(), key=lambda kv: -kv[1]["percent"]))
