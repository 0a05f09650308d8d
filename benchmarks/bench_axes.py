"""One evaluation on the paper's contour, a ball-screw axis under the cascade at a 125 us
cycle against the paper's hydraulic axis (design A), as a ratio in one run.

Run: python benchmarks/bench_axes.py [--repeats N] [--cycle S] [--wall]

Both run in this process on one core, warm (the kernels compiled or loaded first),
interleaved: each repeat times every case once, in turn, so all see the same machine
load. A time is the CPU time of this thread (``time.thread_time``: what another process
takes of a shared core is not counted; ``--wall`` for wall-clock time); printed are the
median over the repeats and the spread (the 10th and 90th percentile), and the ratio's
median over the repeats with its spread, each repeat's ratio from the same round. The
ball screw is the shipped ``ballscrew`` machine (data/machines/ballscrew.toml) with its
position and velocity loops at ``--cycle`` (default 125 us). Issue 22's target: at most
3x the paper axis's time. Also printed: the kernel alone of each (no scoring).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import hydroservo as hs
from hydroservo.simulation.prepared import MAX_DEVIATION

TARGET_RATIO = 3.0
SPREAD = (10, 90)  # percentiles printed as the spread
# the cases' keys in measure's results: paper_ms, paper_low_ms, paper_high_ms, ...
CASE_KEYS = ("paper", "ballscrew", "paper_kernel", "ballscrew_kernel")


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


def _summary(values: np.ndarray) -> tuple[float, float, float]:
    """Median and the spread's percentiles."""
    low, high = np.percentile(values, SPREAD)
    return float(np.median(values)), float(low), float(high)


def measure(
    repeats: int = 60, cycle: float = 125e-6, wall: bool = False, report=print
) -> dict[str, float]:
    """Median times of one evaluation on each axis and of each kernel alone over
    interleaved repeats, with their spreads (ms: ``paper_ms``, ``paper_low_ms``,
    ``paper_high_ms``, the same for ``ballscrew``, ``paper_kernel``, ``ballscrew_kernel``),
    the median of the runs' ratio (``ratio``, its spread ``ratio_low``/``ratio_high``) and
    of the kernels' (``kernel_ratio``); printed through ``report``."""
    clock = time.perf_counter if wall else time.thread_time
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
        run()
    times = np.empty((repeats, len(cases)))
    for r in range(repeats):
        for c, run in enumerate(cases.values()):
            start = clock()
            run()
            times[r, c] = clock() - start
    unit = "wall-clock" if wall else "CPU (this thread)"
    report(f"{repeats} interleaved repeats, {unit} time: median [p{SPREAD[0]}, p{SPREAD[1]}]")
    out = {}
    for key, name, column in zip(CASE_KEYS, cases, times.T):
        median, low, high = _summary(column)
        out.update({f"{key}_ms": median * 1e3, f"{key}_low_ms": low * 1e3})
        out[f"{key}_high_ms"] = high * 1e3
        report(f"  {name:36s} {median * 1e3:7.3f} ms [{low * 1e3:.3f}, {high * 1e3:.3f}]")
    ratio, ratio_low, ratio_high = _summary(times[:, 1] / times[:, 0])
    kernel_ratio, _, _ = _summary(times[:, 3] / times[:, 2])
    out.update(ratio=ratio, ratio_low=ratio_low, ratio_high=ratio_high)
    out["kernel_ratio"] = kernel_ratio
    verdict = "meets" if ratio_high <= TARGET_RATIO else "misses"
    report(
        f"ratio ballscrew/paper: {ratio:.2f} [{ratio_low:.2f}, {ratio_high:.2f}] "
        f"(kernels alone {kernel_ratio:.2f}); {verdict} the target of at most "
        f"{TARGET_RATIO:g}x"
    )
    return out


def figures() -> dict[str, float]:
    """The figures docs/guides/axes.md and drives.md quote (docs/figures.toml): the
    medians and spreads of :func:`measure` (ms) and its ratios, with the machine's load."""
    return {**measure(report=lambda _line: None), "load": os.getloadavg()[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=60)
    parser.add_argument("--cycle", type=float, default=125e-6)
    parser.add_argument("--wall", action="store_true", help="wall-clock time, not CPU time")
    args = parser.parse_args()
    measure(args.repeats, args.cycle, args.wall)


if __name__ == "__main__":
    main()
