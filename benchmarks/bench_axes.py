"""One evaluation on the paper's contour, a ball-screw axis under the cascade at a 125 us
cycle against the paper's hydraulic axis (design A), as a ratio in one run.

Run: python benchmarks/bench_axes.py [--calls N] [--cycle S]

Both run in this process on one core, warm (the kernels compiled or loaded first), in
turn, call by call, so both see the same machine load; a time is the best single call of
N (the machine is shared: the best call is the one no other process interrupted). The
ball screw is the shipped ``ballscrew`` machine (data/machines/ballscrew.toml) with its
position and velocity loops at ``--cycle`` (default 125 us). Issue 22's target: at most
3x the paper axis's time. Also printed: the kernel alone of each (no scoring).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import hydroservo as hs
from hydroservo.simulation.prepared import MAX_DEVIATION

TARGET_RATIO = 3.0


def _kernel_only(sim, design):
    """A function that runs the compiled kernel alone (the run's own arguments)."""
    design = sim.axes.design(design)
    params = sim.parameters(design)
    y0, modes = sim.initial_state(params, design=design)
    substeps = sim.substeps(design, params)
    out = np.empty((7, sim._n_max))
    memory = np.zeros((3, 6))

    def run():
        return sim.axes.simulate(
            params,
            y0.copy(),
            modes.copy(),
            sim._command_t,
            sim._command_xy,
            sim._grid_command,
            sim._breaks,
            sim.dt,
            substeps,
            sim.time_limit,
            sim._finish,
            MAX_DEVIATION,
            out,
            0,
            -1,
            None,
            memory,
            sim._grid_command,
        )

    return run


def measure(calls: int = 50, cycle: float = 125e-6, report=print) -> dict[str, float]:
    """Best times (s) of one evaluation on each axis and their ratio (``ratio``), and of
    the kernels alone (``kernel_ratio``); printed through ``report``."""
    paper = hs.Simulation()
    ballscrew = hs.Simulation(machine="ballscrew")
    drive = {"cycle_position": cycle, "cycle_velocity": cycle}
    cases = {
        "paper (design A)": (lambda: paper.run("A")),
        f"ballscrew + cascade ({cycle * 1e6:g} us)": (lambda: ballscrew.run(drive)),
        "paper kernel alone": _kernel_only(paper, "A"),
        "ballscrew kernel alone": _kernel_only(ballscrew, drive),
    }
    for run in cases.values():  # compile or load, and warm
        run()
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(calls):
        for name, run in cases.items():
            start = time.perf_counter()
            run()
            best[name] = min(best[name], time.perf_counter() - start)
    names = list(cases)
    out = {
        "paper_s": best[names[0]],
        "ballscrew_s": best[names[1]],
        "ratio": best[names[1]] / best[names[0]],
        "kernel_ratio": best[names[3]] / best[names[2]],
    }
    for name in names:
        report(f"{name:36s} {best[name] * 1e3:8.3f} ms")
    verdict = "meets" if out["ratio"] <= TARGET_RATIO else "misses"
    report(
        f"ratio ballscrew/paper: {out['ratio']:.2f} (kernels alone {out['kernel_ratio']:.2f}); "
        f"{verdict} the target of at most {TARGET_RATIO:g}x"
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=50)
    parser.add_argument("--cycle", type=float, default=125e-6)
    args = parser.parse_args()
    measure(args.calls, args.cycle)


if __name__ == "__main__":
    main()
