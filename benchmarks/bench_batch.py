"""Batch-evaluation throughput: one core against all cores (a warm process pool).

Run: python benchmarks/bench_batch.py [--tasks N]

Design B on N machines sampled from examples/uncertainty-10pct.toml; the pool is
started and warmed before timing, since Monte Carlo and robust optimization reuse it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import hydroservo as hs
from hydroservo.batch import BatchRunner, default_workers
from hydroservo.uncertainty import load_uncertainty, sample_machines

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=1000)
    args = parser.parse_args()
    machine = hs.load_machine()
    uncertainty = load_uncertainty(ROOT / "examples" / "uncertainty-10pct.toml")
    machines = sample_machines(machine, uncertainty.sample(machine, args.tasks, seed=1))
    design = hs.load_design("B")
    sim = hs.Simulation()
    sim.run(design).goal_metrics()
    tasks = [(design, m) for m in machines]
    rates = {}
    for workers in sorted({1, default_workers()}):
        with BatchRunner(sim, workers=workers) as run:
            run(tasks[: 4 * workers * 32])                  # warm the workers
            start = time.perf_counter()
            run(tasks)
            rates[workers] = args.tasks / (time.perf_counter() - start)
        print(f"{workers} worker(s): {rates[workers]:8.1f} evaluations/s")
    if len(rates) > 1:
        print(f"speed-up on {max(rates)} cores: {rates[max(rates)] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
