"""Every optimizer from design A: index reached, evaluations, seconds, stability check.

Run: python benchmarks/bench_optimizers.py [--max-evals N] [--seed S]

``figures()`` gives the README's table (docs/figures.toml, ``optimizers``). Every method
but ``l-bfgs-b`` gives the same numbers on every machine; scipy's L-BFGS-B works through
the BLAS, whose kernels OpenBLAS chooses per CPU, so its row varies (see the README).
"""

from __future__ import annotations

import argparse

import hydroservo as hs
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.simulation.margins import margins
from hydroservo.studies.optimize import METHODS, HillClimbSettings

PENALTY = "hill-climb (plain penalty)"


def run(max_evals: int = 2000, seed: int = 0) -> list[dict]:
    """One row per method (and the plain-penalty hill climbing): index, evaluations, the
    evaluation that found the optimum, seconds, margins met, dt-check difference."""
    hs.evaluate("A")  # JIT warm-up
    runs = [(m, {}) for m in METHODS]
    runs.append((PENALTY, {"settings": HillClimbSettings(constraints="penalty")}))
    machine = hs.load_machine()
    rows = []
    for label, options in runs:
        method = label.split(" ")[0]
        r = hs.optimize("A", method=method, max_evals=max_evals, seed=seed, **options)
        stable = r.success and StabilityRequirement().met(margins(r.design, machine))
        rows.append(
            {
                "method": label,
                "index": r.fun,
                "evaluations": r.nfev,
                "best_at": r.trial.n if r.success else -1,
                "seconds": r.seconds,
                "stable": stable,
                "dt_check": r.dt_check.get("relative_difference", float("nan")),
            }
        )
    return rows


def figures(max_evals: int = 2000, seed: int = 0) -> dict[str, float]:
    """The table's numbers as ``{method.index, method.evaluations, method.stable}``
    (``penalty`` for the plain-penalty hill climbing)."""
    out: dict[str, float] = {}
    for row in run(max_evals, seed):
        key = "penalty" if row["method"] == PENALTY else row["method"]
        out[f"{key}.index"] = row["index"]
        out[f"{key}.evaluations"] = row["evaluations"]
        out[f"{key}.seconds"] = row["seconds"]
        out[f"{key}.stable"] = float(row["stable"])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-evals", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    start_index = hs.evaluate("A").index
    print(f"design A, I = {start_index:.5f}; budget {args.max_evals} evaluations, seed {args.seed}")
    print(
        f"{'method':28s} {'index':>9s} {'evals':>6s} {'best at':>7s} {'seconds':>8s}  "
        "stable  dt-check"
    )
    for row in run(args.max_evals, args.seed):
        print(
            f"{row['method']:28s} {row['index']:9.5f} {row['evaluations']:6d} "
            f"{row['best_at']:7d} {row['seconds']:8.1f}  "
            f"{'yes' if row['stable'] else 'NO':6s}  {row['dt_check']:.1e}"
        )


if __name__ == "__main__":
    main()
