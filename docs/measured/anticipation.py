"""Figures of anticipation (README "Anticipation", "Accuracy and speed")."""

from __future__ import annotations

from pathlib import Path

import hydroservo as hs


def _summary(result, prefix: str = "") -> dict[str, float]:
    out = {
        "index_without": result.without["index"],
        "index_with": result.with_["index"],
        "ratio": result.index_ratio,
        "max_without_mils": result.without["max_abs_error_mils"],
        "max_with_mils": result.with_["max_abs_error_mils"],
        "cut_pct": result.max_error_cut_percent,
        "dt4": result.dt_check.relative_difference,
    }
    if result.robustness:
        cuts = [row["max_error_cut_percent"] for row in result.robustness]
        out["perturbed_min_pct"], out["perturbed_max_pct"] = min(cuts), max(cuts)
    return {prefix + k: v for k, v in out.items()}


def learning() -> dict[str, float]:
    """``hydroservo anticipate --design B --out ant`` (learning, with the robustness
    report): the index and largest |e_p| without and with, the iterations, the command's
    fastest axis speed through the ripple filter and the flow limit (in/s)."""
    r = hs.anticipate("B", "learning", robust=True)
    out = _summary(r)
    out["iterations"] = r.details["iterations"]
    out["speed"] = max(r.details["max_command_speed_in_per_s"])
    out["flow_limit"] = min(r.details["flow_limited_speed_in_per_s"])
    return out


def other_methods() -> dict[str, float]:
    """The index of design B with the reversal, joint feedforward and preshape commands."""
    return {
        "reversal": hs.anticipate("B", "reversal", robust=False).with_["index"],
        "feedforward_joint": hs.anticipate("B", "feedforward", robust=False, joint=True).with_[
            "index"
        ],
        "preshape": hs.anticipate("B", "preshape", robust=False).with_["index"],
    }


def optimal() -> dict[str, float]:
    """``anticipate("B", "optimal")`` with the robustness report: nominal, and robust
    over 6 machines (``robust_machines=6``, and with ``robust_weight=0.3``)."""
    out: dict[str, float] = {}
    for prefix, options in (
        ("", {}),
        ("robust6.", {"robust_machines": 6}),
        ("robust6w.", {"robust_machines": 6, "robust_weight": 0.3}),
    ):
        r = hs.anticipate("B", "optimal", robust=True, **options)
        out.update(_summary(r, prefix))
        out[prefix + "iterations"] = len(r.details["index_history"]) - 1
        out[prefix + "speed"] = max(r.details["max_command_speed_in_per_s"])
        out[prefix + "seconds"] = r.details["seconds"]["total"]
    return out


def optimal_on_limits() -> dict[str, float]:
    """``anticipate("B", "optimal")`` on examples/machine-limits.toml (500 in/s^3): the
    default cubic B-spline correction, whose hinge rows hold the jerk, against hats (the
    jerk unbounded): the command's largest jerk per axis over 1 ms (in/s^3), the largest
    |e_p| (mil) and the index without and with, and the seconds."""
    import warnings

    import numpy as np

    from hydroservo.studies.anticipate import optimal as opt

    machine = Path(__file__).resolve().parents[2] / "examples" / "machine-limits.toml"
    out: dict[str, float] = {}
    for basis in ("cubic", "hat"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = hs.anticipate("B", "optimal", machine=machine, robust=False, basis=basis)
        c = r.command
        grid = np.arange(c.t[0], c.t[-1], opt.LIMIT_SPAN_S)
        for name, axis in (("x", c.xc), ("y", c.yc)):
            jerk = np.diff(np.interp(grid, c.t, axis), 3) / opt.LIMIT_SPAN_S**3
            out[f"{basis}.jerk_{name}"] = float(np.abs(jerk).max())
        out[f"{basis}.max_with_mils"] = r.with_["max_abs_error_mils"]
        out[f"{basis}.index_with"] = r.with_["index"]
        out[f"{basis}.seconds"] = r.details["seconds"]["total"]
        out["max_without_mils"] = r.without["max_abs_error_mils"]
        out["index_without"] = r.without["index"]
    out["hat.jerk_min"] = min(out["hat.jerk_x"], out["hat.jerk_y"])
    out["hat.jerk_max"] = max(out["hat.jerk_x"], out["hat.jerk_y"])
    return out
