"""Pass or fail: each figure (G of each direction, G_b, H, F of each direction) and each
diagnosis against its limit, the verdict, and the summary a technician reads in ten
seconds.

A value passes when its magnitude is at most its limit (a signed diagnosis, such as a
squareness of -30 urad, is judged by its size); a value without a limit, or not
estimated, is reported and not judged.
"""

from __future__ import annotations

import math

from hydroservo.studies.accept.tolerances import FIGURES

__all__ = [
    "FIGURE_NAMES",
    "figure_values",
    "judge",
    "judged_diagnosis",
    "judged_figures",
    "verdict",
]

# Comparisons allow this relative round-off (a limit read in um and a value in inches).
ROUND_OFF = 1e-9

# The figures of a test, each with the tolerance it is judged against.
FIGURE_NAMES = {
    "G_ccw": "G",
    "G_cw": "G",
    "G_b": "G_b",
    "H": "H",
    "F_ccw": "F",
    "F_cw": "F",
}
assert set(FIGURE_NAMES.values()) <= set(FIGURES)


def judge(value: float, limit: float | None) -> bool | None:
    """True if ``|value| <= limit``; None without a limit or a (finite) value."""
    if limit is None or value is None or not math.isfinite(value):
        return None
    return abs(value) <= limit * (1.0 + ROUND_OFF)


def figure_values(result) -> dict[str, float]:
    """The judged figures of a circular test, in: G and F (the largest |F_max|, |F_min|)
    of each direction it ran, G_b, and H with both directions."""
    f = result.figures
    out = {}
    for name in FIGURE_NAMES:
        if name.startswith("F_"):
            d = name[2:]
            if f"F_max_{d}" in f:
                out[name] = max(abs(f[f"F_max_{d}"]), abs(f[f"F_min_{d}"]))
        elif name in f and (name != "H" or math.isfinite(f["H"])):
            out[name] = float(f[name])
    return out


def judged_figures(result, row) -> dict[str, dict]:
    """name -> ``{"value_in", "limit_in", "pass"}`` against a
    :class:`~hydroservo.studies.accept.tolerances.FeedLimits` row (None: no tolerances)."""
    out = {}
    for name, value in figure_values(result).items():
        limit = None if row is None else row.limit(FIGURE_NAMES[name])
        out[name] = {"value_in": value, "limit_in": limit, "pass": judge(value, limit)}
    return out


def judged_diagnosis(diagnosis: dict, limits) -> dict[str, dict]:
    """Each diagnosis with ``limit`` (its unit) and ``pass``, against the diagnoses'
    limits of the tolerance file (None: no tolerances)."""
    out = {}
    for name, entry in diagnosis.items():
        limit = None if limits is None else getattr(limits, f"{name}_{entry['unit']}", None)
        out[name] = {**entry, "limit": limit, "pass": judge(entry["value"], limit)}
    return out


def verdict(tests) -> dict:
    """The verdict of the tests (each with ``name``, ``figures``, ``diagnosis`` judged).

    Returns
    -------
    dict
        ``result``: ``"PASS"`` (everything judged passed), ``"FAIL"`` (something failed)
        or ``"NOT JUDGED"`` (no limit applied); ``failed`` and ``passed`` (lists of
        ``"test: name"``), ``not_judged`` (judged items without a value).
    """
    failed, passed, missing = [], [], []
    for test in tests:
        for kind in ("figures", "diagnosis"):
            for name, entry in test[kind].items():
                where = f"{test['name']}: {name}"
                limit = entry.get("limit_in", entry.get("limit"))
                if entry["pass"] is False:
                    failed.append(where)
                elif entry["pass"]:
                    passed.append(where)
                elif limit is not None:
                    missing.append(where)
    result = "FAIL" if failed else "PASS" if passed else "NOT JUDGED"
    return {"result": result, "failed": failed, "passed": passed, "not_judged": missing}
