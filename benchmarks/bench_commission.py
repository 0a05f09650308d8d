"""Commissioning and measured learning on drawn machines: the acceptance numbers of
issue 23's "the loop closed on the machine".

Machines: the paper's with TF, thetaD, JL and B each scaled by a uniform draw within
+-20 % (``commission.drawn_machines(N, seed)``), measurements with 2e-6 in of noise at
1 kHz, design B on the paper's contour. Per machine:

- commissioning (``commission``): the proposed experiments measured on it, identified,
  the optimal command on the identified machine scored on it against the plain command;
  the identified keys' errors;
- the diagnosis: the optimal command computed on the TRUE machine (the ceiling the
  identification could reach) with the commissioning settings and with the default
  settings (``start="reference"``), each scored on the true machine;
- measured learning (``--learning``): ``anticipate --method learning --measured``'s
  update run for 10 runs on it from the plain command, each run written to CSV and read
  back; the cut after each run.

Run: python benchmarks/bench_commission.py [--machines 10] [--seed 23] [--skip-ceiling]
[--learning] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import time

from hydroservo.studies import commission as cm
from hydroservo.studies.anticipate import anticipate


def commissioning(machines, ceiling: bool) -> list[dict]:
    """Commission each machine; with ``ceiling`` also the optimal command on the truth."""
    rows = []
    for k, truth in enumerate(machines):
        t0 = time.perf_counter()
        result = cm.commission("B", truth=truth, seed=100 + k)
        row = {
            "machine": truth.description,
            "cut_percent": result.cut_percent,
            "max_mils": result.on_truth["max_mils"],
            "plain_max_mils": result.on_truth["plain_max_mils"],
            "identified_error_percent": result.on_truth["identified_error_percent"],
            "identify_s": result.identification.fit_info["elapsed_s"],
            "seconds": time.perf_counter() - t0,
        }
        if ceiling:
            for label, settings in (("ceiling", cm.COMMISSION_SETTINGS), ("default", {})):
                r = anticipate("B", "optimal", machine=truth, **settings)
                row[f"{label}_cut_percent"] = cm.score_on(truth, "B", r.command)["cut_percent"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--machines", type=int, default=10)
    parser.add_argument("--seed", type=int, default=23)
    parser.add_argument("--skip-ceiling", action="store_true")
    parser.add_argument("--json")
    args = parser.parse_args()
    print(f"load {os.getloadavg()[0]:.2f}", flush=True)
    machines = cm.drawn_machines(args.machines, args.seed)
    rows = commissioning(machines, not args.skip_ceiling)
    cuts = [r["cut_percent"] for r in rows]
    print(f"commissioning cut {min(cuts):.1f}-{max(cuts):.1f} % on {len(rows)} machines")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
