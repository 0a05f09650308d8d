"""Optimal commands (anticipate method 'optimal') on design B: how to make the Jacobians
fast, and the acceptance run against the learning method in the same process.

Jacobian of the residuals in the knot values (2 x N columns of finite differences), four
ways: (a) every column a full ``Simulation.run``, serially and on a process pool of
``--workers`` processes; (c) every column resumed from the nominal run's state saved at
the knot before its hat (a hat changes nothing before it), to the end, and for a window of
``window_s``; the windowed Jacobian's error against the exact one. (b) Broyden: the whole
optimisation with ``broyden = 0`` and ``= 2`` (rank-1 updates between full Jacobians).
Then ``anticipate("B", method="optimal")`` with its defaults (and the robustness report)
beside ``method="learning"``, and robust over 6 sampled machines (``robust_weight`` 1 and
0.3): nominal, the ten perturbed machines, the machines it was optimised on and five
held-out machines (drawn with another seed); then the acceptance command ``hydroservo
anticipate --design B --method optimal --out DIR`` timed as a whole.

Run: python benchmarks/bench_optimal.py [--workers 2] [--skip-acceptance]
The machine's load (``os.getloadavg``) is printed with the times: on a shared machine
they are pessimistic.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from hydroservo.model.design import as_design
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate import anticipate
from hydroservo.studies.anticipate import optimal as opt
from hydroservo.studies.anticipate.base import Reference

_PROBLEM = None  # the problem a pool worker differentiates (inherited by fork)


def _problem(window_s: float) -> tuple:
    sim = Simulation(keep_trace=True)
    design = as_design("B")
    ref = Reference(sim, sim.duration + 0.05)
    settings = opt.OptimalSettings(window_s=window_s)
    without = sim.run(design)
    counters = {"simulations": 0, "jacobians": 0, "column_steps": 0}
    steps = round(settings.knot_s / ref.dt)
    member = opt._Machine(sim, design, ref, steps, without.max_abs_error, 1e3, 1.0, 0)
    problem = opt._Problem(ref, design, settings, ref.r.copy(), [member], counters)
    x = np.zeros(problem.size)
    x[problem.lead - 1] = 0.9
    r, evs, weights = problem.evaluate(x)
    return problem, x, r, evs, weights


def _full_run_columns(columns) -> np.ndarray:
    problem, x, r = _PROBLEM
    out = np.empty((r.size, len(columns)))
    for i, j in enumerate(columns):
        xp = x.copy()
        xp[j] += problem.settings.delta_in
        out[:, i] = (problem.evaluate(xp)[0] - r) / problem.settings.delta_in
    return out


def jacobians(workers: int) -> None:
    global _PROBLEM
    problem, x, r, evs, weights = _problem(0.0)
    columns = list(range(2 * problem.N))
    _PROBLEM = (problem, x, r)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    naive = _full_run_columns(columns)
    t_naive = time.perf_counter() - t0
    chunks = [columns[i::workers] for i in range(workers)]
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        pool.map(_full_run_columns, [[0]] * workers)  # start the workers
        t0 = time.perf_counter()
        parts = pool.map(_full_run_columns, chunks)
        t_pool = time.perf_counter() - t0
    pooled = np.empty_like(naive)
    for chunk, part in zip(chunks, parts):
        pooled[:, chunk] = part
    t0 = time.perf_counter()
    exact = problem.jacobian(x, weights, [evs[0].t_f]).toarray()
    t_resumed = time.perf_counter() - t0
    windowed_problem = _problem(opt.OptimalSettings().window_s)[0]
    t0 = time.perf_counter()
    windowed = windowed_problem.jacobian(x, weights, [evs[0].t_f]).toarray()
    t_window = time.perf_counter() - t0
    n = len(columns)
    error = np.linalg.norm(windowed[:, :n] - exact[:, :n]) / np.linalg.norm(exact[:, :n])
    agree = np.linalg.norm(naive - exact[:, :n]) / np.linalg.norm(exact[:, :n])
    print(f"Jacobian of {n} knot columns, {r.size} residuals (load {load:.1f})")
    print(f"  (a) full runs, serial       {t_naive:6.2f} s  (x1.0)")
    print(f"  (a) full runs, pool of {workers}    {t_pool:6.2f} s  (x{t_naive / t_pool:.1f})")
    print(f"  (c) resumed, to the end     {t_resumed:6.2f} s  (x{t_naive / t_resumed:.1f})")
    print(
        f"  (c) resumed, {windowed_problem.settings.window_s:g} s window   {t_window:6.2f} s  "
        f"(x{t_naive / t_window:.1f}), relative error {error:.1e}"
    )
    print(f"  full runs and resumed agree to {agree:.1e} (relative)")


def broyden() -> None:
    print(f"(b) Broyden updates, nominal optimisation (load {os.getloadavg()[0]:.1f})")
    for k in (0, 2):
        t0 = time.perf_counter()
        r = anticipate("B", "optimal", robust=False, broyden=k)
        d = r.details
        print(
            f"  broyden={k}: {time.perf_counter() - t0:6.1f} s, {d['jacobians']} Jacobians, "
            f"{d['iterations']} iterations: index x{r.index_ratio:.2f}, max |e_p| cut "
            f"{r.max_error_cut_percent:.1f} %"
        )


HELD_OUT_SEED = 2026  # another seed than the optimiser's: machines it never saw
HELD_OUT_MACHINES = 5


def held_out_cuts(command) -> list[tuple[dict, float]]:
    """The largest |e_p| cut (%) of ``command`` on machines drawn afresh from the
    robustness report's spread (perturbations.toml), each with its factors."""
    from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

    sim = Simulation()
    design = as_design("B")
    spread = load_uncertainty("perturbations")
    values = spread.sample(sim.machine, HELD_OUT_MACHINES, HELD_OUT_SEED)
    out = []
    for v, machine in zip(values, sample_machines(sim.machine, values)):
        run = sim.with_machine(machine)
        without, with_ = run.run(design), run.run(design, command)
        factors = {k: v["x"][k] / getattr(sim.machine.x, k) for k in v["x"]}
        out.append((factors, 100 * (1 - with_.max_abs_error / without.max_abs_error)))
    return out


def command_line() -> None:
    """The acceptance command itself, timed from the shell (imports, plots and files)."""
    with tempfile.TemporaryDirectory() as folder:
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        cmd = ["hydroservo", "anticipate", "--design", "B", "--method", "optimal", "--out"]
        subprocess.run([*cmd, folder], check=True, capture_output=True)
        took = time.perf_counter() - t0
        result = json.loads((Path(folder) / "result.json").read_text())
    cuts = [row["max_error_cut_percent"] for row in result["robustness"]]
    print(
        f"hydroservo anticipate --design B --method optimal --out DIR: {took:.1f} s "
        f"(load {load:.1f}); perturbed cuts {min(cuts):.1f}..{max(cuts):.1f} %"
    )


ROBUST = ({}, {"robust_machines": 6}, {"robust_machines": 6, "robust_weight": 0.3})


def acceptance() -> None:
    t0 = time.perf_counter()
    learned = anticipate("B", "learning", robust=True)
    t_learn = time.perf_counter() - t0
    print("anticipate('B', method=...) with the robustness report")
    runs = [("learning", {}, learned, t_learn, os.getloadavg()[0])]
    for options in ROBUST:
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        result = anticipate("B", "optimal", robust=True, **options)
        runs.append(("optimal", options, result, time.perf_counter() - t0, load))
    for name, options, r, t, load in runs:
        cuts = [row["max_error_cut_percent"] for row in r.robustness]
        print(
            f"  {name} {options or ''} {t:6.1f} s (load {load:.1f}, x{t / t_learn:.1f} of "
            f"learning): index {r.without['index']:.5f} -> {r.with_['index']:.5f} "
            f"(x{r.index_ratio:.2f}), max |e_p| {r.without['max_abs_error_mils']:.3f} -> "
            f"{r.with_['max_abs_error_mils']:.3f} mils (cut {r.max_error_cut_percent:.1f} %), "
            f"dt/4 {r.dt_check.relative_difference:.1e}; perturbed cuts "
            f"{min(cuts):.1f}..{max(cuts):.1f} %"
        )
        if name == "learning":
            continue
        print(
            "    perturbed: "
            + ", ".join(
                f"{row['parameter']} x{row['factor']:.2f} {row['max_error_cut_percent']:.1f}"
                for row in r.robustness
            )
        )
        sampled = r.details.get("sampled_machines", [])[1:]
        if sampled:
            print(
                "    optimised on: "
                + ", ".join(f"{row['max_error_cut_percent']:.1f}" for row in sampled)
            )
        held = held_out_cuts(r.command)
        print("    held out: " + ", ".join(f"{cut:.1f}" for _, cut in held))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--skip-acceptance", action="store_true")
    args = parser.parse_args()
    anticipate("B", "optimal", robust=False, iterations=1, knot_s=0.05)  # JIT warm-up
    jacobians(args.workers)
    broyden()
    if not args.skip_acceptance:
        acceptance()
        command_line()


if __name__ == "__main__":
    main()
