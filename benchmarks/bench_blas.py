"""How much the BLAS's CPU kernels move the results: the same runs under several
``OPENBLAS_CORETYPE`` values, each in a fresh process.

Run: python benchmarks/bench_blas.py [--coretypes Haswell Sandybridge Prescott] [--quick]

OpenBLAS (numpy's and scipy's BLAS in their wheels) chooses its kernels for the CPU it
runs on: SSE3 (Prescott), AVX (Sandybridge), AVX2 with FMA (Haswell, also used on AMD
Zen), AVX-512 (SkylakeX, where the CPU has it). They sum dot products in other orders and
fuse other multiply-adds, so the last bits differ, and an optimizer's path can part after
a few hundred evaluations. ``OPENBLAS_CORETYPE`` makes one machine use another CPU's
kernels (an x86-64 OpenBLAS built with DYNAMIC_ARCH, as numpy's wheels are).

Measured: the hill climbing (whose step no longer goes through the BLAS:
hydroservo.studies.optimize.exact), scipy's L-BFGS-B, and the optimal commands' Levenberg-Marquardt
(nominal and robust over 6 machines; skipped with ``--quick``). ``figures()`` gives
``METHOD.WHAT.CORETYPE`` and, over the core types, ``METHOD.WHAT.min`` / ``.max``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CORETYPES = ("Haswell", "Sandybridge", "Prescott")

RUNS = r"""
import json, sys
import hydroservo as hs
out = {}
for method in ("hill-climb", "l-bfgs-b"):
    r = hs.optimize("A", method=method, max_evals=2000)
    out[method] = {"index": r.fun, "evaluations": r.nfev}
if sys.argv[1] == "all":
    for name, options in (("optimal", {}), ("optimal-robust6", {"robust_machines": 6})):
        r = hs.anticipate("B", "optimal", robust=False, **options)
        out[name] = {
            "index": r.with_["index"],
            "max_mils": r.with_["max_abs_error_mils"],
            "iterations": len(r.details["index_history"]) - 1,
        }
print(json.dumps(out))
"""


def run(coretype: str, quick: bool) -> dict:
    env = {**os.environ, "OPENBLAS_CORETYPE": coretype}
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    done = subprocess.run(
        [sys.executable, "-c", RUNS, "quick" if quick else "all"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def figures(coretypes=CORETYPES, quick: bool = False) -> dict[str, float]:
    """Every run's numbers per core type, and their smallest and largest."""
    results = {c: run(c, quick) for c in coretypes}
    out: dict[str, float] = {}
    for coretype, methods in results.items():
        for method, values in methods.items():
            for what, value in values.items():
                out[f"{method}.{what}.{coretype}"] = value
    for key in {k.rsplit(".", 1)[0] for k in out}:
        values = [out[f"{key}.{c}"] for c in coretypes]
        out[f"{key}.min"], out[f"{key}.max"] = min(values), max(values)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--coretypes", nargs="*", default=CORETYPES)
    parser.add_argument("--quick", action="store_true", help="skip the optimal commands")
    args = parser.parse_args()
    for key, value in sorted(figures(args.coretypes, args.quick).items()):
        print(f"{key:45s} {value:.6g}")


if __name__ == "__main__":
    main()
