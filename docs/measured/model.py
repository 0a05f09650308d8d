"""Figures of the model itself: designs A and B on the paper's machine and contour, the
time-step check, the magnification, the limit-cycle example (README "Example", "Accuracy
and speed"). Each function returns ``{name: value}`` in the units the documents quote
(mils for path errors, % for shares); ``docs/figures.toml`` says where they are quoted.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import hydroservo as hs
from hydroservo.io.plots import auto_magnification
from hydroservo.simulation.timestep import check_time_step

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "tests" / "data" / "reference_results.toml"  # docs/model.md's table
CIRCLE_50MM = ROOT / "tests" / "data" / "contours" / "circle-50mm-ccw-cw.nc"


def designs() -> dict[str, float]:
    """Designs A and B: index, terms, t_f, the six Table-1 peaks (mils), the largest
    |e_p| (mils), and the largest difference of a peak from docs/model.md's reference
    (``peaks_worst_mils``)."""
    reference = tomllib.loads(REFERENCE.read_text())
    out: dict[str, float] = {"peaks_worst_mils": 0.0}
    for name in ("A", "B"):
        ev = hs.evaluate(name)
        out[f"{name}.index"] = ev.index
        out[f"{name}.t_f"] = ev.t_f
        out[f"{name}.max_mils"] = ev.max_abs_error * 1e3
        for term, value in ev.terms.items():
            out[f"{name}.{term}"] = value
        for i, ((t, e), (_, ref)) in enumerate(zip(ev.peaks(), reference[name]["peaks"]), start=1):
            out[f"{name}.peak{i}_t"] = t
            out[f"{name}.peak{i}_mils"] = e * 1e3
            out["peaks_worst_mils"] = max(out["peaks_worst_mils"], abs(e * 1e3 - ref))
    return out


def convergence() -> dict[str, float]:
    """The index at the default dt against dt = 5e-5 s (relative difference), A and B; and
    the worst peak difference from MODEL.md's reference (mils)."""
    out = {}
    for name in ("A", "B"):
        coarse = hs.evaluate(name).index
        fine = hs.evaluate(name, dt=5e-5).index
        out[f"{name}.relative_difference"] = abs(coarse - fine) / abs(fine)
    out["worst"] = max(out["A.relative_difference"], out["B.relative_difference"])
    return out


def time_step_check() -> dict[str, float]:
    """``evaluate --dt 0.05``: the index's relative difference from dt/4, %."""
    sim = hs.Simulation(dt=0.05)
    check = check_time_step(hs.model.design.as_design("A"), sim)
    return {"difference_percent": 100 * check.relative_difference}


def magnification() -> dict[str, float]:
    """The automatic magnification of the magnified path: A on the paper's contour, A on
    the 50 mm circle (ccw then cw at F1000)."""
    return {
        "paper_A": auto_magnification([hs.evaluate("A")]),
        "circle_A": auto_magnification([hs.evaluate("A", contour=CIRCLE_50MM)]),
    }


def limit_cycle() -> dict[str, float]:
    """Design B on the 50 mm circle, ccw then cw at F1000: flagged oscillating; its
    largest |e_p| (mils) and index."""
    ev = hs.evaluate("B", contour=CIRCLE_50MM)
    assert ev.oscillating
    return {"max_mils": ev.max_abs_error * 1e3, "index": ev.index}
