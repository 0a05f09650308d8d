"""Batch-evaluation throughput: one core against all cores (a warm process pool).

Run: python benchmarks/bench_batch.py [--tasks N]

Design B on N machines sampled from examples/uncertainty-10pct.toml; the pool is
started and warmed before timing, since Monte Carlo and robust optimization reuse it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

import hydroservo as hs
from hydroservo.model import kernel
from hydroservo.simulation.batch import BatchRunner, default_workers
from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

ROOT = Path(__file__).resolve().parents[1]


@njit(parallel=True)
def _kernels_prange(params, y0, modes, ct, cxy, grid, breaks, dt, t_max, finish, out):
    """The compiled kernel alone for many parameter sets, in numba prange threads."""
    n = params.shape[0]
    for i in prange(n):
        kernel.simulate(
            params[i], y0[i], modes[i], ct, cxy, grid, breaks, dt, 1, t_max, finish, 1.0, out[i]
        )


def _kernel_only(sim, design, machines, threads: int) -> float:
    """Kernel-only throughput (no path error, index or peaks) with numba prange threads."""
    params = np.stack([sim.with_machine(m).parameters(design) for m in machines])
    states = [sim.initial_state(p) for p in params]
    y0 = np.stack([s[0] for s in states])
    modes = np.stack([s[1] for s in states])
    out = np.empty((len(machines), kernel.NOUT, sim._n_max))
    args = (
        params,
        y0,
        modes,
        sim._command_t,
        sim._command_xy,
        sim._grid_command,
        sim._breaks,
        sim.dt,
        sim.time_limit,
        sim._finish,
        out,
    )
    numba.set_num_threads(threads)
    best = float("inf")
    for _ in range(3):  # the first call compiles and starts threads
        start = time.perf_counter()
        _kernels_prange(*args)
        best = min(best, time.perf_counter() - start)
    return len(machines) / best


def measure(tasks: int = 1000, report=print) -> dict[str, float]:
    """Evaluations/s of a warm pool on one worker and on all (``pool_1``, ``pool_N``,
    ``pool_speedup``) and simulations/s of the kernel alone in numba prange threads
    (``prange_1``, ``prange_N``, ``prange_speedup``); printed through ``report``."""
    machine = hs.load_machine()
    uncertainty = load_uncertainty(ROOT / "examples" / "uncertainty-10pct.toml")
    machines = sample_machines(machine, uncertainty.sample(machine, tasks, seed=1))
    design = hs.load_design("B")
    sim = hs.Simulation()
    sim.run(design).goal_metrics()
    work = [(design, m) for m in machines]
    out: dict[str, float] = {}
    rates = {}
    for workers in sorted({1, default_workers()}):
        with BatchRunner(sim, workers=workers) as run:
            run(work[: 4 * workers * 32])  # warm the workers
            start = time.perf_counter()
            run(work)
            rates[workers] = tasks / (time.perf_counter() - start)
        report(f"{workers} worker(s): {rates[workers]:8.1f} evaluations/s")
    out["pool_1"], out["pool_N"] = rates[1], rates[max(rates)]
    out["pool_speedup"] = rates[max(rates)] / rates[1]
    if len(rates) > 1:
        report(f"speed-up on {max(rates)} cores: {out['pool_speedup']:.2f}x")
    # The alternative: numba prange threads. Only the compiled kernel can run there (the
    # path error, index and peak search are called from Python), so it is measured alone.
    threads = {t: _kernel_only(sim, design, machines, t) for t in sorted({1, default_workers()})}
    for t, rate in threads.items():
        report(f"kernel only, numba prange, {t} thread(s): {rate:8.1f} simulations/s")
    out["prange_1"], out["prange_N"] = threads[1], threads[max(threads)]
    out["prange_speedup"] = threads[max(threads)] / threads[1]
    if len(threads) > 1:
        report(
            f"prange speed-up of the kernel alone: {out['prange_speedup']:.2f}x "
            "(the process pool runs the whole evaluation in parallel)"
        )
    return out


def figures(tasks: int = 1000) -> dict[str, float]:
    """``measure`` for docs/figures.toml (``scale_out``, timings)."""
    return measure(tasks, report=lambda line: None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tasks", type=int, default=1000)
    args = parser.parse_args()
    measure(args.tasks)


if __name__ == "__main__":
    main()
