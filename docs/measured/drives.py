"""Figures of the drives guide (docs/guides/drives.md): the shipped ball screw's cascade
before and after ``optimize`` on the paper's contour under the margins, its circular test
before and after."""

from __future__ import annotations

import math

import hydroservo as hs
from hydroservo.studies.circle import simulate_circular_test
from hydroservo.studies.optimize import optimize

HZ = 1 / (2 * math.pi)
UM = 25.4e3  # um per in
MACHINE = "ballscrew"
KEYS = ("Kv", "Kp", "Tn")
EVALUATIONS = 40
CIRCLE = (1.0, 80.0)  # in, in/min: a 50.8 mm circle at 2032 mm/min, both directions


def _figures(design, prefix: str) -> dict[str, float]:
    """A design's index on the paper's contour, its loops' margins and crossovers, and its
    circular test (um)."""
    ev = hs.evaluate(design, machine=MACHINE)
    margins = hs.margins(design, machine=MACHINE)
    out = {f"{prefix}.index": ev.index, f"{prefix}.max_error_um": ev.max_abs_error * UM}
    for loop in ("velocity", "position"):
        m = margins.loop("x", loop)
        out[f"{prefix}.{loop}.pm_deg"] = m.phase_margin_deg
        out[f"{prefix}.{loop}.gm_db"] = m.gain_margin_db
        out[f"{prefix}.{loop}.crossover_hz"] = m.gain_crossover * HZ
    out[f"{prefix}.meets_margins"] = float(margins.meets_requirement)
    f = simulate_circular_test(margins.design, MACHINE, *CIRCLE).figures
    out[f"{prefix}.G_b_um"] = f["G_b"] * UM
    out[f"{prefix}.mean_radius_change_um"] = f["mean_radius_change"]["in"] * UM
    out[f"{prefix}.spike_um"] = max(s["height_in"] for s in f["reversal_spikes"]) * UM
    return out


def tuned_cascade() -> dict[str, float]:
    """``optimize --machine ballscrew --method nelder-mead --max-evals 40 --parameters
    Kv,Kp,Tn``: the start (the machine file's values) and the optimum, their values (Tn in
    ms), index, margins and circular test."""
    start = hs.margins(None, machine=MACHINE).design
    result = optimize(None, "nelder-mead", machine=MACHINE, max_evals=EVALUATIONS, parameters=KEYS)
    tuned = start.replace(**result.design)
    out = {"evaluations": float(result.nfev), "success": float(result.success)}
    for prefix, design in (("start", start), ("tuned", tuned)):
        out[f"{prefix}.Kv"] = design.x.Kv
        out[f"{prefix}.Kp"] = design.x.Kp
        out[f"{prefix}.Tn_ms"] = design.x.Tn * 1e3
        out.update(_figures(design, prefix))
    out["index_ratio"] = out["start.index"] / out["tuned.index"]
    out["radius_ratio"] = out["start.mean_radius_change_um"] / out["tuned.mean_radius_change_um"]
    out["G_b_ratio"] = out["tuned.G_b_um"] / out["start.G_b_um"]
    return out


if __name__ == "__main__":
    for name, value in tuned_cascade().items():
        print(f"{name} = {value:.6g}")
