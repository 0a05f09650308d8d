"""The predicted fix in an acceptance report: :func:`~hydroservo.studies.accept.fix.predict_fix`
run on each test (the machine given with ``--machine``, else the shipped ``ballscrew``
drive machine, identified from the measured circle), and its rows for accept.json and the
HTML and PDF reports, in the report's units.

Each servo fault's settings are listed in the tool's keys (``y.Kv``, ``backlash_m``,
``quadrant_*``), with LinuxCNC's ``BACKLASH`` of each joint (the whole backlash, in the
INI file's machine units: the report's) and the paper's controller's keys beside them,
and the G_b before and after that fix; the mechanical faults get their geometric
corrections, labelled mechanical. Where the fix cannot be predicted (a machine it cannot
simulate, a circle that does not complete) the report says why in one line.
"""

from __future__ import annotations

from typing import Any

from hydroservo.errors import InputError

__all__ = ["DEFAULT_MACHINE", "fix_data", "predicted_fix"]

# The machine a report's fix is based on without --machine: a drive machine the fix can
# simulate, identified from the measured circle (its backlash, friction and axes' gains).
DEFAULT_MACHINE = "ballscrew"


def predicted_fix(test, machine_file: str | None, units: str, progress=None):
    """The predicted fix of one accepted test and a one-line note.

    Parameters
    ----------
    test : AcceptedTest
        Its measured result and the fault analysis's diagnosis (for the mechanical
        corrections).
    machine_file : str or None
        ``--machine`` (identified or designed); None: :data:`DEFAULT_MACHINE`.
    units : {"mm", "in"}
    progress : callable, optional
        As :func:`~hydroservo.studies.accept.fix.predict_fix`'s.

    Returns
    -------
    fix : PredictedFix or None
        None when it cannot be predicted.
    note : str
        The machine it is based on, or why there is none.
    """
    from hydroservo.studies.accept.fix import fix_unavailable, predict_fix

    machine = machine_file or DEFAULT_MACHINE
    whose = (
        f"--machine {machine_file}"
        if machine_file
        else f"no --machine: the shipped {DEFAULT_MACHINE} drive machine"
    )
    reason = fix_unavailable(machine, units)
    if reason is not None:
        return None, f"no predicted fix: {reason} ({whose})"
    try:
        found = predict_fix(
            test.result, machine, diagnosis=test.diagnosis, units=units, progress=progress
        )
    except InputError as error:
        return None, f"no predicted fix: {error} ({whose})"
    return found, f"based on {found.machine} ({whose})"


def _servo_rows(fix, units) -> list[dict]:
    """One row per setting of each servo fault's fix, lengths in the report's units."""
    rows = []
    for step in fix.steps:
        extra = step.extra
        g = {
            "G_b_before": step.before.figures["G_b"] * units.small,
            "G_b_after": step.after.figures["G_b"] * units.small,
        }
        listed = [(key, value, unit, "the tool's key") for key, value, unit in _keys(fix, step)]
        if step.name == "backlash":
            for joint, value in extra["linuxcnc"].items():
                name = joint.removesuffix("_in").replace("_BACKLASH", "] BACKLASH")
                listed.append(
                    (
                        f"[{name}",
                        value * units.length,
                        units.length_label,
                        "LinuxCNC INI, the whole backlash in machine units",
                    )
                )
        for key, value in extra.get("paper_design", {}).items():
            if key in step.settings:  # the same key and value as the tool's
                continue
            unit = "in/s" if key.endswith("_in_per_s") else "in" if key.endswith("_in") else "s"
            listed.append((key, value, unit, "the paper's controller"))
        for key, value, unit, note in listed:
            rows.append(
                {
                    "fault": step.name,
                    "kind": "servo",
                    "setting": key,
                    "value": value,
                    "unit": unit,
                    **g,
                    "note": note,
                }
            )
    return rows


def _keys(fix, step) -> list[tuple[str, float, str]]:
    from hydroservo.studies.accept.fix import settings_units

    known = settings_units(fix.design, step.settings)
    return [(k, float(v), known.get(k, "")) for k, v in step.settings.items()]


def _mechanical_rows(fix, units) -> list[dict]:
    rows = []
    for name, entry in fix.mechanical.items():
        for key, value in entry.items():
            if "compensation" not in key:
                continue
            unit = key.rsplit("_", 1)[1]
            if unit == "in":
                value, unit = value * units.small, units.small_label
            rows.append(
                {
                    "fault": name,
                    "kind": "mechanical",
                    "setting": key.removesuffix(f"_{key.rsplit('_', 1)[1]}"),
                    "value": float(value),
                    "unit": unit,
                    "G_b_before": None,
                    "G_b_after": None,
                    "note": "geometric correction (not simulated)"
                    if entry.get("needed", True)
                    else "none needed: below the floor (not simulated)",
                }
            )
    return rows


def fix_data(test, units) -> dict[str, Any]:
    """accept.json's ``fixes`` entry of one test: the machine (or why none), G_b measured,
    simulated on the identified machine and predicted after the fixes, and the rows
    (``fault``, ``kind`` servo or mechanical, ``setting``, ``value``, ``unit``,
    ``G_b_before_<u>``, ``G_b_after_<u>``, ``note``), in the report's units."""
    small = units.small_label
    fix = test.fix
    out: dict[str, Any] = {"note": test.fix_note, "machine": None, "rows": []}
    if fix is None:
        return out
    rows = _servo_rows(fix, units) + _mechanical_rows(fix, units)
    for row in rows:
        for key in ("G_b_before", "G_b_after"):
            row[f"{key}_{small}"] = row.pop(key)
    identified = None if fix.identified is None else fix.identified.to_dict()
    out.update(
        machine=fix.machine,
        identified=identified,
        **{
            f"G_b_measured_{small}": fix.measured.figures["G_b"] * units.small,
            f"G_b_simulated_{small}": fix.before.figures["G_b"] * units.small,
            f"G_b_predicted_{small}": fix.after.figures["G_b"] * units.small,
        },
        rows=rows,
    )
    return out
