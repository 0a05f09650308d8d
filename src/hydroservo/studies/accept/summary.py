"""The summary of an acceptance that a technician reads in ten seconds: the verdict, what
failed and by how much, the largest faults, and which to fix first."""

from __future__ import annotations

from hydroservo.studies.accept.values import shown_value

__all__ = ["summary_lines"]

SHOWN_FAILURES = 4  # failures listed by name (the rest counted)
SHOWN_FAULTS = 3  # contributions listed


def _failures(acceptance) -> list[str]:
    units = acceptance.report_units
    several = len(acceptance.tests) > 1
    out = []
    for test in acceptance.tests:
        where = f" ({test.label(units)})" if several else ""
        for name, e in test.figures.items():
            if e["pass"] is False:
                v, label = shown_value(e["value_in"], "in", units)
                limit = shown_value(e["limit_in"], "in", units)[0]
                out.append(f"{name} {v:.3g} {label} > {limit:.3g} {label}{where}")
        for name, e in test.diagnosis.items():
            if e["pass"] is False:
                v, label = shown_value(abs(e["value"]), e["unit"], units)
                limit = shown_value(e["limit"], e["unit"], units)[0]
                out.append(f"{name.replace('_', ' ')} {v:.3g} {label} > {limit:.3g} {label}{where}")
    return out


def summary_lines(acceptance) -> list[str]:
    """The summary, a few short lines (see the module's docstring)."""
    units = acceptance.report_units
    verdict = acceptance.verdict
    machine = acceptance.conditions.machine if acceptance.conditions is not None else "the machine"
    tol = acceptance.tolerances
    judged_by = (
        "no tolerance file: nothing judged"
        if tol is None
        else f"class {acceptance.machine_class} of {tol.path}"
    )
    count = len(acceptance.tests)
    lines = [f"{verdict['result']}: {machine}, {count} test{'s' * (count != 1)}, {judged_by}"]
    failures = _failures(acceptance)
    if failures:
        more = len(failures) - SHOWN_FAILURES
        lines.append(
            "failed: "
            + "; ".join(failures[:SHOWN_FAILURES])
            + (f"; and {more} more" if more > 0 else "")
        )
    elif verdict["result"] == "PASS":
        lines.append(
            f"every figure and diagnosis with a limit is within it ({len(verdict['passed'])})"
        )
    if verdict["not_judged"]:
        lines.append(f"not estimated, so not judged: {', '.join(verdict['not_judged'])}")
    worst = max(acceptance.tests, key=lambda t: t.result.figures["G_b"])
    ranked = [(n, c) for n, c in worst.contributions.items() if c["percent"] > 0]
    if ranked:
        shown = ", ".join(
            f"{n.replace('_', ' ')} {c['percent']:.0f} %" for n, c in ranked[:SHOWN_FAULTS]
        )
        g_b = shown_value(worst.result.figures["G_b"], "in", units)
        lines.append(f"largest faults (G_b {g_b[0]:.3g} {g_b[1]}): {shown}")
        failing = [n for n, _ in ranked if worst.diagnosis.get(n, {}).get("pass") is False]
        first = failing[0] if failing else ranked[0][0]
        predicted = worst.fix is not None and worst.fix.steps
        see = " (see the predicted fix)" if predicted else ""
        lines.append(f"fix first: {first.replace('_', ' ')}{see}")
    if worst.fix is not None and worst.fix.steps:
        fixed = ", ".join(step.name.replace("_", " ") for step in worst.fix.steps)
        after = shown_value(worst.fix.after.figures["G_b"], "in", units)
        lines.append(
            f"predicted fix: G_b {after[0]:.3g} {after[1]} with the settings for {fixed} "
            f"({worst.fix.machine})"
        )
    elif worst.fix_note is not None and worst.fix is None:
        lines.append(worst.fix_note)
    return lines
