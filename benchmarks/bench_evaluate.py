"""Time ``Simulation.run`` (designs A and B, default accuracy): the compiled scoring pass
against the reference path, and ``evaluate`` against a solve_ivp implementation.

Run: python benchmarks/bench_evaluate.py [--calls N] [--base COMMIT] [--reference-runs N]

Everything runs in this process on one core, warm (the JIT compiled or loaded first). A
time is the best single call of N (the machine is shared: the best call is the one no
other process interrupted).

- ``fused``: ``Simulation.run(design)``, the samples scored in one compiled pass
  (``hydroservo.scoring.one_pass``);
- ``reference``: ``Simulation.run(design, fused=False)``, the same steps one by one from
  Python, as ``run`` did before that pass; with ``--base COMMIT`` (default: the commit
  before it, when git has it) its path error, index and peak search are that commit's
  own modules, loaded from git into this process: the code path as it was, beside the
  new one;
- the parts of a fused run: the kernel alone, the scoring pass (path error, index) and
  the Python around them;
- ``+ peaks``: a run and then its peaks and max |e_p| (the optimizers' figures).

Both paths' results are compared too (index, terms, peaks: they must be identical).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings

sys.path.insert(0, os.path.dirname(__file__))

import numpy as np

import hydroservo as hs
from hydroservo.model import kernel
from hydroservo.scoring import one_pass as scoring
from hydroservo.scoring.index import integrate_index
from hydroservo.scoring.path_error import path_errors
from reference_solve_ivp import evaluate_reference

# the modules whose reference steps --base replaces with the base commit's
prepared_module = importlib.import_module("hydroservo.simulation.prepared")
evaluation_module = importlib.import_module("hydroservo.simulation.evaluation")
stream_module = importlib.import_module("hydroservo.simulation.stream")

# The last commit before the compiled scoring pass (and the path error read by element).
BASE_COMMIT = "7833d43"
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def best_call(fn, calls: int) -> float:
    """The shortest of ``calls`` calls of ``fn``, s."""
    best = math.inf
    for _ in range(calls):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _load_base_module(commit: str, name: str, folder: str, renames: dict[str, str]):
    """``hydroservo/<name>.py`` of ``commit`` as module ``hydroservo._base_<name>``."""
    source = subprocess.run(
        ["git", "-C", REPO, "show", f"{commit}:src/hydroservo/{name}.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for old, new in renames.items():
        source = source.replace(old, new)
    path = os.path.join(folder, f"_base_{name}.py")
    with open(path, "w") as f:
        f.write(source)
    spec = importlib.util.spec_from_file_location(f"hydroservo._base_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def use_base(commit: str, folder: str) -> bool:
    """Point the reference path (``fused=False``) at ``commit``'s path error, index and
    peak search; False (and a line saying why) if git cannot give them."""
    try:
        old_path_error = _load_base_module(commit, "path_error", folder, {})
        old_index = _load_base_module(commit, "index", folder, {})
        old_peaks = _load_base_module(
            commit, "peaks", folder, {"from .path_error import": "from ._base_path_error import"}
        )
    except (OSError, subprocess.CalledProcessError) as error:
        print(f"  (no base {commit}: {error}; the reference is this tree's fused=False)")
        return False
    prepared_module.path_errors = old_path_error.path_errors
    prepared_module.integrate_index = old_index.integrate_index
    evaluation_module.window_peaks_reference = old_peaks.window_peaks
    stream_module.window_peaks_reference = old_peaks.window_peaks
    return True


def parts(sim, design, calls: int) -> dict[str, float]:
    """The best times (s) of a fused run's kernel and scoring pass, called alone."""
    params = sim.parameters(design)
    y0, modes = sim.initial_state(params)
    substeps = sim.substeps(design, params)
    out = np.empty((kernel.NOUT, sim._n_max))

    def simulate():
        return kernel.simulate(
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
            prepared_module.MAX_DEVIATION,
            out,
            0,
            -1,
        )

    n = simulate()[0]
    t, x, y, vx, vy = (out[kernel.OUTPUT_NAMES.index(k), :n] for k in ("t", "x", "y", "vx", "vy"))
    derived = np.empty((6, n))
    err, xd, yd, vxd, vyd, sd = derived
    seg = np.empty(n, dtype=np.int64)
    terms = np.empty(4)
    constants = (sim._geometry, sim._seg_t0, sim._pass_start, sim._counted, sim._rapids)
    outputs = (err, xd, yd, vxd, vyd, seg, sd, terms)

    def score():
        return scoring.score_run(
            t,
            x,
            y,
            vx,
            vy,
            *constants,
            sim._finish,
            True,
            True,
            sim._sides,
            sim._windows,
            sim._weights,
            *outputs,
        )

    score()
    t_f = score()

    def path_error():
        path_errors(x, y, sim._geometry, err, xd, yd, vxd, vyd, seg, sd)

    def index():
        integrate_index(
            t,
            err,
            xd,
            vx,
            vy,
            vxd,
            vyd,
            n,
            t_f,
            sim._seg_t0,
            sim._sides,
            sim._counted,
            sim._windows,
            sim._weights,
            terms,
        )

    return {
        "kernel": best_call(simulate, calls),
        "score": best_call(score, calls),
        "path error": best_call(path_error, calls),
        "index": best_call(index, calls),
        "samples": n,
    }


def same_results(a, b) -> bool:
    same = a.index == b.index and a.terms == b.terms and a.t_f == b.t_f
    same &= np.array_equal(a.peaks(), b.peaks(), equal_nan=True)
    same &= a.max_abs_error == b.max_abs_error and a.goal_metrics() == b.goal_metrics()
    return bool(same and np.array_equal(a.trace.path_error, b.trace.path_error))


def measure(
    calls: int = 2000, base: str | None = BASE_COMMIT, reference_runs: int = 2, report=print
) -> dict[str, float]:
    """Every time of the benchmark (s), printed through ``report`` as it is measured, and
    returned: ``NAME.fused``, ``NAME.reference`` (and their ratio), ``NAME.kernel``,
    ``NAME.score``, ``NAME.python`` for designs A and B; ``evaluate`` (A), ``solve_ivp``,
    ``solve_ivp_ratio`` and ``solve_ivp_index_difference`` (relative)."""
    out: dict[str, float] = {}
    sim = hs.Simulation()
    report(f"paper contour, dt = {sim.dt:g} s, one core, best of {calls} calls, warm")
    with tempfile.TemporaryDirectory() as folder:
        based = base is not None and use_base(base, folder)
        label = f"reference ({base})" if based else "reference (fused=False)"
        for name in ("A", "B"):
            design = hs.load_design(name)
            for fused in (True, False):  # warm: compile or load every kernel
                sim.run(design, fused=fused).peaks()
            fused = sim.run(design)
            reference = sim.run(design, fused=False)

            def with_peaks(fused_pass, design=design):
                ev = sim.run(design, fused=fused_pass)
                ev.peaks()
                return ev.max_abs_error

            t_fused = best_call(lambda d=design: sim.run(d), calls)
            t_ref = best_call(lambda d=design: sim.run(d, fused=False), calls)
            t_fused_peaks = best_call(lambda: with_peaks(True), calls)
            t_ref_peaks = best_call(lambda: with_peaks(False), calls)
            p = parts(sim, design, calls)
            rest = t_fused - p["kernel"] - p["score"]
            out.update(
                {
                    f"{name}.fused": t_fused,
                    f"{name}.reference": t_ref,
                    f"{name}.ratio": t_ref / t_fused,
                    f"{name}.kernel": p["kernel"],
                    f"{name}.score": p["score"],
                    f"{name}.python": rest,
                }
            )
            report(f"design {name}: I = {fused.index:.6f}, {p['samples']} samples")
            rows = (
                ("Simulation.run, fused", t_fused),
                (f"Simulation.run, {label}", t_ref),
                ("  ratio reference / fused", t_ref / t_fused),
                ("run + peaks + max |e_p|, fused", t_fused_peaks),
                (f"run + peaks + max |e_p|, {label}", t_ref_peaks),
                ("  ratio reference / fused", t_ref_peaks / t_fused_peaks),
            )
            for text, value in rows:
                shown = f"{value:7.2f}  " if "ratio" in text else f"{value * 1e3:7.3f} ms"
                report(f"  {text:<46}: {shown}")
            report(
                f"  parts of a fused run: kernel {p['kernel'] * 1e3:.3f} ms, scoring pass "
                f"{p['score'] * 1e3:.3f} ms (path error {p['path error'] * 1e3:.3f}, index "
                f"{p['index'] * 1e3:.3f}), Python around them {rest * 1e3:.3f} ms"
            )
            report(f"  identical results: {same_results(fused, reference)}")

    design = hs.load_design("A")
    t_api = best_call(lambda: hs.evaluate(design), calls)
    ev = sim.run(design)
    ref_times = []
    for _ in range(reference_runs):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref_index, _ref_terms, ref_tf = evaluate_reference(design, sim)
        ref_times.append(time.perf_counter() - start)
    t_ref = min(ref_times)
    difference = abs(ev.index - ref_index) / ref_index
    report(f"design A: hydroservo evaluate() {t_api * 1e3:.3f} ms")
    report(f"  solve_ivp reference: {t_ref * 1e3:.1f} ms, I = {ref_index:.6f}, t_f = {ref_tf:.5f}")
    report(f"  speed-up (reference / evaluate): {t_ref / t_api:.0f}x")
    report(f"  index difference: {difference:.2e} (relative)")
    out.update(
        {
            "evaluate": t_api,
            "solve_ivp": t_ref,
            "solve_ivp_ratio": t_ref / t_api,
            "solve_ivp_index_difference": difference,
        }
    )
    return out


def figures(calls: int = 2000) -> dict[str, float]:
    """``measure`` with milliseconds for docs/figures.toml (``evaluation_speed``)."""
    out = measure(calls, report=lambda line: None)
    for key in list(out):
        if not key.endswith(("ratio", "difference")):
            out[key + "_ms"] = out.pop(key) * 1e3
    return out


def solve_ivp_agreement() -> dict[str, float]:
    """The index of design A by this package and by the solve_ivp implementation
    (relative difference): a figure, not a timing."""
    sim = hs.Simulation()
    design = hs.load_design("A")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref_index, _terms, _t_f = evaluate_reference(design, sim)
    return {"difference": abs(sim.run(design).index - ref_index) / ref_index}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--calls", type=int, default=2000, help="calls per time (best)")
    parser.add_argument("--base", default=BASE_COMMIT, help="commit of the reference path")
    parser.add_argument("--no-base", action="store_true", help="reference: this tree")
    parser.add_argument("--reference-runs", type=int, default=2, help="solve_ivp runs")
    args = parser.parse_args()
    measure(args.calls, None if args.no_base else args.base, args.reference_runs)


if __name__ == "__main__":
    main()
