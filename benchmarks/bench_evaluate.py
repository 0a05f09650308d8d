"""Time ``Simulation.run`` (designs A and B, default accuracy): the compiled scoring pass
against the reference path, and ``evaluate`` against a solve_ivp implementation.

Run: python benchmarks/bench_evaluate.py [--calls N] [--base COMMIT] [--reference-runs N]
     python benchmarks/bench_evaluate.py --against PATH [--calls N] [--rounds R]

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

``--against PATH`` times this tree beside another one, e.g. a git worktree of the commit
before a change (``git worktree add --detach /tmp/old HEAD~1``): the same public calls
(``SIDE_BY_SIDE``: runs fused and reference, with peaks, ``evaluate``, a streamed run) in
two worker processes of this script, one on each tree's ``src``, asked in turn, call by
call, round by round (the order alternating), so both see the same machine load. It
prints both best times, their ratio (this tree / PATH) and whether every result is the
same to the last bit (index, terms, t_f, peaks, max |e_p|, goal metrics, path errors).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import importlib.util
import json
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

# A side-by-side worker (--against) imports no more than the public API, which both trees
# have; the in-process measurement's internals are imported where they are used.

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
    contour = {"from .contour import": "from hydroservo.motion.contour import"}
    segments = {"from .contour import": "from hydroservo.motion.segments import"}  # GEO, LINE
    try:
        old_path_error = _load_base_module(commit, "path_error", folder, segments)
        old_index = _load_base_module(
            commit, "index", folder, {"from . import files": "from hydroservo.io import files"}
        )
        old_peaks = _load_base_module(
            commit,
            "peaks",
            folder,
            {**contour, "from .path_error import": "from ._base_path_error import"},
        )
    except (OSError, ImportError, subprocess.CalledProcessError) as error:
        print(f"  (no base {commit}: {error}; the reference is this tree's fused=False)")
        return False
    prepared_module = importlib.import_module("hydroservo.simulation.prepared")
    evaluation_module = importlib.import_module("hydroservo.simulation.evaluation")
    stream_module = importlib.import_module("hydroservo.simulation.stream")
    prepared_module.path_errors = old_path_error.path_errors
    prepared_module.integrate_index = old_index.integrate_index
    evaluation_module.window_peaks_reference = old_peaks.window_peaks
    stream_module.window_peaks_reference = old_peaks.window_peaks
    return True


def parts(sim, design, calls: int) -> dict[str, float]:
    """The best times (s) of a fused run's kernel and scoring pass, called alone."""
    from hydroservo.model import kernel
    from hydroservo.scoring import one_pass as scoring
    from hydroservo.scoring.index import integrate_index
    from hydroservo.scoring.path_error import path_errors
    from hydroservo.simulation.prepared import MAX_DEVIATION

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
            MAX_DEVIATION,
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
    from reference_solve_ivp import evaluate_reference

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
    from reference_solve_ivp import evaluate_reference

    sim = hs.Simulation()
    design = hs.load_design("A")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref_index, _terms, _t_f = evaluate_reference(design, sim)
    return {"difference": abs(sim.run(design).index - ref_index) / ref_index}


# --- side by side: this tree and another, in two workers asked in turn ----------------------

# A streamed run of the paper's contour: this many steps a chunk (its 4166 in five chunks).
STREAM_CHUNK = 1000


def side_by_side_cases() -> dict:
    """The calls ``--against`` times, by name: each a function of no arguments returning
    the Evaluation (public API only, so that both trees run them)."""
    sim = hs.Simulation()
    streamed = hs.Simulation(chunk_steps=STREAM_CHUNK)
    cases = {}
    for name in ("A", "B"):
        design = hs.load_design(name)

        def with_peaks(fused, design=design):
            ev = sim.run(design, fused=fused)
            ev.peaks()
            ev.max_abs_error  # noqa: B018  (computed on first access: part of the time)
            return ev

        cases[f"{name}: Simulation.run, fused"] = lambda d=design: sim.run(d)
        cases[f"{name}: Simulation.run, fused=False"] = lambda d=design: sim.run(d, fused=False)
        cases[f"{name}: run + peaks + max |e_p|, fused"] = lambda w=with_peaks: w(True)
        cases[f"{name}: run + peaks + max |e_p|, fused=False"] = lambda w=with_peaks: w(False)
    design = hs.load_design("A")
    cases["A: evaluate()"] = lambda: hs.evaluate(design)
    cases[f"A: streamed run (chunks of {STREAM_CHUNK} steps)"] = lambda: streamed.run(design)
    return cases


def fingerprint(ev) -> str:
    """Everything a run gives, to the last bit: index, terms, t_f, how it ended, peaks,
    max |e_p|, goal metrics and a digest of its path errors."""
    path_errors = hashlib.sha256(np.ascontiguousarray(ev.trace.path_error).tobytes())
    return repr(
        (
            ev.index.hex(),
            {k: v.hex() for k, v in ev.terms.items()},
            ev.t_f.hex(),
            ev.completed,
            ev.reason,
            [(t.hex(), e.hex()) for t, e in ev.peaks()],
            ev.max_abs_error.hex(),
            {k: v.hex() for k, v in ev.goal_metrics().items()},
            path_errors.hexdigest(),
        )
    )


def worker() -> None:
    """Serve ``--against``: warm every case, print their fingerprints, then answer each
    line ``NAME<TAB>CALLS`` with the best of CALLS calls, s (JSON lines on stdout)."""
    cases = side_by_side_cases()
    prints = {name: fingerprint(call()) for name, call in cases.items()}  # warm, compiled
    print(json.dumps({"source": hs.__file__, "fingerprints": prints}), flush=True)
    for line in sys.stdin:
        name, calls = line.rstrip("\n").split("\t")
        print(json.dumps({"best": best_call(cases[name], int(calls))}), flush=True)


class Worker:
    """A worker process of this script on the sources in ``src`` (its PYTHONPATH)."""

    def __init__(self, src: str):
        env = {**os.environ, "PYTHONPATH": src}
        self.process = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        hello = self._answer()
        self.source, self.fingerprints = hello["source"], hello["fingerprints"]

    def _answer(self) -> dict:
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the worker on {self.process.args} stopped")
        return json.loads(line)

    def best(self, name: str, calls: int) -> float:
        self.process.stdin.write(f"{name}\t{calls}\n")
        self.process.stdin.flush()
        return self._answer()["best"]

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def side_by_side(against: str, calls: int = 2000, rounds: int = 10, report=print) -> dict:
    """Best times (s) of every case of :func:`side_by_side_cases` on this tree and on the
    tree at ``against``, asked in turn (``rounds`` rounds of ``calls / rounds`` calls a
    case, the order alternating), their ratios (this / against), and whether every
    fingerprint agrees; printed through ``report``."""
    here = os.path.join(REPO, "src")
    there = os.path.join(os.path.abspath(against), "src")
    new, old = Worker(here), Worker(there)
    try:
        report(f"this tree: {new.source}\nagainst:   {old.source}")
        per_round = max(calls // rounds, 1)
        best = {name: {"new": math.inf, "old": math.inf} for name in new.fingerprints}
        for r in range(rounds):
            for name in best:
                pair = (("new", new), ("old", old)) if r % 2 == 0 else (("old", old), ("new", new))
                for side, w in pair:
                    best[name][side] = min(best[name][side], w.best(name, per_round))
    finally:
        new.close()
        old.close()
    report(f"best of {rounds} x {per_round} calls a case, asked in turn, one worker at a time")
    report(f"  {'':<48} {'this':>9} {'against':>9} {'ratio':>7}")
    ratios = []
    for name, b in best.items():
        ratio = b["new"] / b["old"]
        ratios.append(ratio)
        report(f"  {name:<48} {b['new'] * 1e3:6.3f} ms {b['old'] * 1e3:6.3f} ms {ratio:7.3f}")
    mean = math.exp(sum(map(math.log, ratios)) / len(ratios))
    identical = new.fingerprints == old.fingerprints
    report(f"  geometric mean of the ratios (this / against): {mean:.3f}")
    report(f"  identical results, to the last bit: {identical}")
    for name in new.fingerprints:
        if new.fingerprints[name] != old.fingerprints.get(name):
            report(f"    differs: {name}")
    return {"times": best, "ratios": dict(zip(best, ratios)), "mean": mean, "same": identical}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--calls", type=int, default=2000, help="calls per time (best)")
    parser.add_argument("--base", default=BASE_COMMIT, help="commit of the reference path")
    parser.add_argument("--no-base", action="store_true", help="reference: this tree")
    parser.add_argument("--reference-runs", type=int, default=2, help="solve_ivp runs")
    parser.add_argument(
        "--against", metavar="PATH", help="time this tree beside the tree at PATH (its src/)"
    )
    parser.add_argument("--rounds", type=int, default=10, help="--against: rounds in turn")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker()
    elif args.against:
        side_by_side(args.against, args.calls, args.rounds)
    else:
        measure(args.calls, None if args.no_base else args.base, args.reference_runs)


if __name__ == "__main__":
    main()
