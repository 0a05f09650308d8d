"""Figures of robust design (README "Accuracy and speed", "Robust design and scale-out")."""

from __future__ import annotations

from pathlib import Path

import hydroservo as hs

ROOT = Path(__file__).resolve().parents[2]
UNCERTAINTY = ROOT / "examples" / "uncertainty-10pct.toml"
FRESH_SEED = 2  # the robust optimum is judged on machines it was not optimised on


def b_margin() -> dict[str, float]:
    """Design B's velocity-loop phase margin on the paper's machine, deg."""
    from hydroservo.simulation.margins import margins

    b = margins("B", hs.load_machine())
    return {"pm_deg": min(b.loop(axis, "velocity").phase_margin_deg for axis in ("x", "y"))}


def montecarlo() -> dict[str, float]:
    """``hydroservo montecarlo --design B --uncertainty examples/uncertainty-10pct.toml
    --samples 1000 --seed 1``: the index's statistics, the share of the variance of log I
    per parameter (%) and the share of samples meeting each Fig. 3 goal (%)."""
    s = hs.montecarlo("B", UNCERTAINTY, samples=1000, seed=1).statistics
    out = {f"index.{k}": v for k, v in s["index"].items()}
    for row in s["variance_ranking"]:
        out[f"variance.{row['parameter']}"] = 100 * row["variance_share"]
    for goal, share in s["goals"].items():
        out[f"goal.{goal}"] = 100 * share
    return out


def robust_optimization() -> dict[str, float]:
    """``hydroservo optimize --design B --uncertainty examples/uncertainty-10pct.toml
    --statistic p90 --robust-samples 32 --pm-min 44 --method nelder-mead --max-evals 300``;
    design B and the optimum judged on 300 fresh machines (p90 of the index), and B's
    smallest phase margin (deg)."""
    import tempfile

    from hydroservo.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "robust"
        argv = ["optimize", "--design", "B", "--uncertainty", str(UNCERTAINTY)]
        argv += ["--statistic", "p90", "--robust-samples", "32", "--pm-min", "44"]
        argv += ["--method", "nelder-mead", "--max-evals", "300", "--out", str(out)]
        if main(argv) != 0:
            raise RuntimeError("the robust optimization failed")
        optimum = hs.load_design(out / "best.toml")
    fresh = {
        name: hs.montecarlo(design, UNCERTAINTY, samples=300, seed=FRESH_SEED).statistics
        for name, design in (("B", "B"), ("optimum", optimum))
    }
    return {"B.p90": fresh["B"]["index"]["p90"], "optimum.p90": fresh["optimum"]["index"]["p90"]}
