"""Figures of the circular test (README "The circular test (ISO 230-4)")."""

from __future__ import annotations

from pathlib import Path

from hydroservo.studies.circle import measured_circular_test, simulate_circular_test

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
UM = 25.4e3  # um per in


def designs() -> dict[str, float]:
    """``hydroservo circle --design A`` and ``--design B`` on the paper's machine:
    G_b (um and mils), H, the reversal spikes' heights (um) and widths (deg), the lost
    motion per axis (um)."""
    out: dict[str, float] = {}
    for name in ("A", "B"):
        f = simulate_circular_test(name, "paper").figures
        spikes = f["reversal_spikes"]
        out[f"{name}.G_b_um"] = f["G_b"] * UM
        out[f"{name}.G_b_mils"] = f["G_b"] * 1e3
        out[f"{name}.H_um"] = f["H"] * UM
        out[f"{name}.spike_min_um"] = min(s["height_in"] for s in spikes) * UM
        out[f"{name}.spike_max_um"] = max(s["height_in"] for s in spikes) * UM
        out[f"{name}.spike_width_deg"] = max(s["width_deg"] for s in spikes)
        out[f"{name}.backlash_um"] = max(f["backlash"]["x_in"], f["backlash"]["y_in"]) * UM
    return out


def worn_ballbar() -> dict[str, float]:
    """``circle --data examples/ballbar-ccw.csv --data examples/ballbar-cw.csv --radius 1
    --feed 40``: the squareness (urad) and scale mismatch (ppm) found in the example
    ballbar files of examples/worn.toml (40 urad and 30 ppm given)."""
    files = [EXAMPLES / "ballbar-ccw.csv", EXAMPLES / "ballbar-cw.csv"]
    f = measured_circular_test(files, radius_in=1.0, feed_in_per_min=40.0).figures
    return {"squareness_urad": f["squareness"]["urad"], "scale_ppm": f["scale_mismatch"]["ppm"]}


def _linear_with(errors=None, x=None):
    import hydroservo as hs
    from hydroservo.model.machine import Machine

    data = {"geometric_errors": errors or {}}
    if x:
        data["x"] = x
    return Machine.from_mapping(data, source="figures", base=hs.load_machine("linear"))


def _state_space(axis):
    from hydroservo.model.design import as_design
    from hydroservo.model.linear import axis_state_space

    return axis_state_space(axis, as_design("A"))


def linear_checks() -> dict[str, float]:
    """The circular test against closed-form answers (design A, R 1 in, F 40 in/min): the
    mean radius change on the linear machine against R(|G(jw)| - 1) (in); the servo
    mismatch with x's K5 x1.2 and x0.8 against the difference of the ramp-following lags
    (ms); 20 ppm, -30 urad and cyclic errors of 100 and 50 uin injected together, as read;
    G_b, H and F at dt and dt/4 (largest relative difference, %); and x's K5 x1.2 on the
    paper's machine read as scale mismatch (ppm)."""
    import numpy as np

    import hydroservo as hs

    radius, feed = 1.0, 40.0
    omega = feed / 60.0 / radius
    out: dict[str, float] = {}
    a, b, c, _ = _state_space(hs.load_machine("linear").x)
    g = complex((c @ np.linalg.solve(1j * omega * np.eye(8) - a, b))[0, 0])
    out["radius.theory_in"] = radius * (abs(g) - 1.0)
    clean = simulate_circular_test("A", _linear_with(), radius, feed)
    out["radius.measured_in"] = clean.figures["mean_radius_change"]["in"]
    out["radius.difference_pct"] = 100 * (out["radius.measured_in"] / out["radius.theory_in"] - 1)
    for name, factor in (("k5_12", 1.2), ("k5_08", 0.8)):
        machine = _linear_with(x={"K5": factor * 0.00318})
        lags = []
        for axis in (machine.x, machine.y):
            a, b, c, _ = _state_space(axis)
            lags.append(float((c @ np.linalg.solve(a, np.linalg.solve(a, b)))[0, 0]))
        out[f"{name}.theory_ms"] = 1e3 * (lags[0] - lags[1])
        result = simulate_circular_test("A", machine, radius, feed)
        out[f"{name}.measured_ms"] = result.figures["servo_mismatch_ms"]
    errors = {
        "scale_x_ppm": 20.0,
        "squareness_urad": -30.0,
        "cyclic_x_amplitude_in": 1e-4,
        "cyclic_x_pitch_in": 0.2,
        "cyclic_y_amplitude_in": 5e-5,
        "cyclic_y_pitch_in": 0.25,
    }
    f = simulate_circular_test("A", _linear_with(errors), radius, feed).figures
    out["faults.scale_ppm"] = f["scale_mismatch"]["ppm"]
    out["faults.squareness_urad"] = f["squareness"]["urad"]
    out["faults.cyclic_x_uin"] = f["cyclic_error"]["x_amplitude_in"] * 1e6
    out["faults.cyclic_y_uin"] = f["cyclic_error"]["y_amplitude_in"] * 1e6
    coarse = simulate_circular_test("A", "paper", radius, feed).figures
    fine = simulate_circular_test("A", "paper", radius, feed, dt=5e-5).figures
    out["dt4_pct"] = max(
        100 * abs(coarse[k] / fine[k] - 1) for k in ("G_b", "H", "F_max_ccw", "F_max_cw")
    )
    both = hs.evaluate("A", contour="circle:R=1,F=40,dir=both", index="circle-gb").index
    out["both_pct"] = 100 * abs(both / coarse["G_b"] - 1)
    friction = hs.load_machine("paper")
    friction = friction.__class__(
        name=friction.name,
        description=friction.description,
        x=friction.x.replace(K5=1.2 * friction.x.K5),
        y=friction.y,
        geometric_errors=friction.geometric_errors,
    )
    out["paper_k5_12.scale_ppm"] = simulate_circular_test("A", friction, radius, feed).figures[
        "scale_mismatch"
    ]["ppm"]
    return out


def optimized() -> dict[str, float]:
    """Anticipation (learning, 3 iterations) and optimization (Nelder-Mead, 30
    evaluations) of design A for G_b on the circular test: G_b before and after (um,
    mil) and the optimum's K1."""
    import hydroservo as hs

    contour = "circle:R=1,F=40"
    ant = hs.anticipate(
        "A", "learning", contour=contour, index="circle-gb", iterations=3, robust=False
    )
    opt = hs.optimize(
        "A",
        method="nelder-mead",
        contour=contour + ",dir=both",
        index="circle-gb",
        max_evals=30,
    )
    start = hs.evaluate("A", contour=contour + ",dir=both", index="circle-gb").index
    return {
        "anticipate.before_um": ant.without["index"] * UM,
        "anticipate.after_um": ant.with_["index"] * UM,
        "anticipate.before_mils": ant.without["index"] * 1e3,
        "anticipate.after_mils": ant.with_["index"] * 1e3,
        "optimize.before_mils": start * 1e3,
        "optimize.after_mils": opt.fun * 1e3,
        "optimize.K1": opt.design.K1,
    }


def _synthetic():
    """The synthetic-test generator of the acceptance tests
    (tests/studies/circle_faults_synthetic.py), loaded by path."""
    import importlib.util

    path = ROOT / "tests" / "studies" / "circle_faults_synthetic.py"
    spec = importlib.util.spec_from_file_location("circle_faults_synthetic", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def faults() -> dict[str, float]:
    """The fault analysis (``hydroservo.studies.circle.faults``) of issue 24's synthetic
    test, every fault at once (R 50 mm, F1000 mm/min, 0.1 deg samples, 0.05 um noise,
    ccw and cw; backlash 5 um, spikes 4 um, lateral play 3 um, cyclic error 2 um at 5 mm,
    servo mismatch 0.3 ms, squareness 20 urad, scale mismatch 200 ppm, straightness 3 um):
    the diagnosis (um, ms, urad, ppm; per axis x's, with its 95 % interval's half
    width; and the largest error of
    either axis, % of the injected value), the contributions (%), their delta G (um),
    the flagged cross-talk shares (%), and the one-direction test of lateral play alone:
    the share of it the scale mismatch takes (%)."""
    from hydroservo.studies.circle.faults import fault_analysis

    synthetic = _synthetic()
    feed = 1000.0 / 25.4
    found = fault_analysis(synthetic.synthetic_runs(synthetic.ISSUE_FAULTS), feed)
    truth = {
        "backlash": 5.0,
        "reversal_spikes": 4.0,
        "lateral_play": 3.0,
        "cyclic_error": 2.0,
        "servo_mismatch": 0.3,
        "squareness": 20.0,
        "scale_mismatch": 200.0,
        "straightness": 3.0,
    }
    out: dict[str, float] = {}
    worst = 0.0
    for name, entry in found.diagnosis.items():
        scale = UM if entry["unit"] == "in" else 1.0
        values = [v["value"] for v in (entry["per_axis"] or {"": entry}).values()]
        shown = (entry["per_axis"] or {"x": entry})["x"]
        out[f"{name}.value"] = shown["value"] * scale
        low, high = shown["ci95"]
        out[f"{name}.ci95"] = 0.5 * (high - low) * scale
        worst = max(worst, *(100 * abs(v * scale / truth[name] - 1) for v in values))
    out["worst_pct"] = worst
    for name, entry in found.contributions.items():
        out[f"{name}.percent"] = entry["percent"]
        out[f"{name}.delta_G_um"] = entry["delta_G_in"] * UM
    for pair in found.flagged:
        out[f"cross.{pair['fault']}.{pair['takes_from']}"] = 100 * pair["share"]
    out["G_b_um"] = found.G_b_in * UM
    one = fault_analysis(
        synthetic.synthetic_runs({"lateral_um": (3.0, 3.0)}, directions=("ccw",)), feed
    )
    share = {(p["fault"], p["takes_from"]): p["share"] for p in one.cross_talk}
    out["one_direction.scale_takes_lateral_pct"] = 100 * share["scale_mismatch", "lateral_play"]
    return out
