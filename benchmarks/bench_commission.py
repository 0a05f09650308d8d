"""Commissioning and measured learning on drawn machines: the acceptance numbers of
issue 23's "the loop closed on the machine".

Machines: the paper's with TF, thetaD, JL and B each scaled by a uniform draw within
+-20 % (``commission.drawn_machines(N, seed)``), measurements with 2e-6 in of noise at
1 kHz, design B on the paper's contour. Per machine:

- commissioning (``commission``): the proposed experiments measured on it, identified,
  the optimal command on the identified machine scored on it against the plain command;
  the identified keys' errors;
- the diagnosis (the first ``--ceiling`` machines): the optimal command computed on the
  TRUE machine (the ceiling a perfect identification reaches) with the commissioning
  settings and with the default settings (``start="reference"``), scored on it;
- measured learning: ``--runs`` runs on it, the first with the commissioning command,
  each logged, written to CSV and read back by ``learn_from_run`` (the identified
  machine's L and Q), whose command the next run reads; the exact largest |e_p| of each
  run on the machine, its cut and its largest growth from one run to the next.

Run: python benchmarks/bench_commission.py [--machines 10] [--seed 23] [--ceiling 1]
[--runs 5] [--json OUT]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import tempfile
import time

from hydroservo.studies import commission as cm
from hydroservo.studies.anticipate import anticipate


def one_machine(k: int, truth, ceiling: bool, runs: int) -> dict:
    """Commission one machine, learn on it from measured runs, and (``ceiling``) compute
    the optimal command on the truth itself."""
    t0 = time.perf_counter()
    result = cm.commission("B", truth=truth, seed=100 + k)
    row = {
        "machine": truth.description,
        "cut_percent": result.cut_percent,
        "max_mils": result.on_truth["max_mils"],
        "plain_max_mils": result.on_truth["plain_max_mils"],
        "identified_error_percent": result.on_truth["identified_error_percent"],
        "identify_s": result.identification.fit_info["elapsed_s"],
        "commission_s": time.perf_counter() - t0,
    }
    if runs:
        with tempfile.TemporaryDirectory() as folder:
            learned = cm.measured_learning(
                truth,
                "B",
                result.identification.machine,
                folder,
                runs=runs,
                start=result.anticipation.command,
                seed=1000 * (k + 1),
            )
        maxima = [r["max_mils"] for r in learned]
        row["learning_cut_percent"] = [r["cut_percent"] for r in learned]
        row["learning_max_growth_mils"] = max(b - a for a, b in itertools.pairwise(maxima))
        row["learning_best_cut_percent"] = max(row["learning_cut_percent"])
    if ceiling:
        for label, settings in (("ceiling", cm.COMMISSION_SETTINGS[0]), ("default", {})):
            r = anticipate("B", "optimal", machine=truth, **settings)
            row[f"{label}_cut_percent"] = cm.score_on(truth, "B", r.command)["cut_percent"]
        r = anticipate("B", "optimal", machine=result.identification.machine)
        row["default_on_identified_cut_percent"] = cm.score_on(truth, "B", r.command)["cut_percent"]
    row["seconds"] = time.perf_counter() - t0
    return row


def figures(machines: int = 10, seed: int = 23, ceiling: int = 1, runs: int = 5) -> dict:
    """The acceptance numbers over the drawn machines (docs/figures.toml)."""
    rows = []
    for k, truth in enumerate(cm.drawn_machines(machines, seed)):
        rows.append(one_machine(k, truth, k < ceiling, runs))
        print(json.dumps(rows[-1]), flush=True)
    cuts = [r["cut_percent"] for r in rows]
    out = {
        "machines": len(rows),
        "cut_min": min(cuts),
        "cut_max": max(cuts),
        "identified_error_max_pct": max(
            abs(v) for r in rows for v in r["identified_error_percent"].values()
        ),
        "identify_s_max": max(r["identify_s"] for r in rows),
    }
    if runs:
        out["learning_cut_min"] = min(r["learning_best_cut_percent"] for r in rows)
        out["learning_growth_max_mils"] = max(r["learning_max_growth_mils"] for r in rows)
    with_ceiling = [r for r in rows if "ceiling_cut_percent" in r]
    for key in ("ceiling", "default", "default_on_identified"):
        values = [r[f"{key}_cut_percent"] for r in with_ceiling]
        if values:
            out[f"{key}_cut_min"], out[f"{key}_cut_max"] = min(values), max(values)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--machines", type=int, default=10)
    parser.add_argument("--seed", type=int, default=23)
    parser.add_argument("--ceiling", type=int, default=1)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    print(f"load {os.getloadavg()[0]:.2f}", flush=True)
    out = figures(args.machines, args.seed, args.ceiling, args.runs)
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
