"""Issue 20: a deterministic method gives the same numbers on every machine.

OpenBLAS chooses its kernels for the CPU it runs on; they round dot products differently,
and the hill climbing used to build its step from numpy's BLAS calls, so another CPU gave
another optimum (I = 0.0778 after 1,020 evaluations on the machine the README was written
on, 0.078132 after 948 on another). ``OPENBLAS_CORETYPE`` makes one machine use another
CPU's kernels, so the test runs the search under two of them and compares every trial.
"""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydroservo.studies.optimize import exact

SRC = Path(__file__).resolve().parents[2] / "src"

SEARCH = """
import json, sys
import hydroservo as hs
from hydroservo.studies.optimize import problem

seen = []
trial = problem.Problem.trial
def logged(self, u):
    t = trial(self, u)
    seen.append([float(x).hex() for x in u] + [float(t.value).hex()])
    return t
problem.Problem.trial = logged
r = hs.optimize("A", method="hill-climb", max_evals=int(sys.argv[1]))
print(json.dumps({"trials": seen, "fun": r.fun, "nfev": r.nfev}))
"""


def _uses_openblas() -> bool:
    config = np.show_config(mode="dicts")
    names = [str(config["Build Dependencies"][k].get("name", "")) for k in ("blas", "lapack")]
    return any("openblas" in n.lower() for n in names)


def _search(coretype: str, evaluations: int) -> dict:
    env = {**os.environ, "OPENBLAS_CORETYPE": coretype, "PYTHONPATH": str(SRC)}
    done = subprocess.run(
        [sys.executable, "-c", SEARCH, str(evaluations)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64") or not _uses_openblas(),
    reason="OPENBLAS_CORETYPE selects x86-64 OpenBLAS kernels; numpy here uses another BLAS",
)
def test_hill_climbing_takes_the_same_path_with_another_cpus_blas_kernels():
    # Sandybridge (AVX, no FMA) and Haswell (AVX2 with FMA) kernels: the old code's paths
    # parted after about 130 evaluations; 300 cover that with room.
    a = _search("Haswell", 300)
    b = _search("Sandybridge", 300)
    assert len(a["trials"]) > 200
    assert a == b


def test_exact_least_squares_matches_lapack_on_full_rank_problems():
    rng = np.random.default_rng(3)
    for m, n in [(5, 1), (5, 3), (5, 5), (2, 5), (4, 7), (1, 5)]:
        A = rng.normal(size=(m, n))
        b = rng.normal(size=m)
        expected = np.linalg.lstsq(A, b, rcond=None)[0]
        assert exact.least_squares(A, b) == pytest.approx(expected, rel=1e-10, abs=1e-12)


def test_exact_least_squares_drops_a_dependent_column_or_row():
    rng = np.random.default_rng(4)
    a = rng.normal(size=5)
    b = rng.normal(size=5)
    # two equal columns: the second is dependent; the fit through the first is exact
    tall = np.column_stack([a, a, b])
    target = 2.0 * a - b
    x = exact.least_squares(tall, target)
    assert x[1] == 0.0
    assert tall @ x == pytest.approx(target, rel=1e-12)
    # two equal rows (a repeated constraint): the smallest-norm solution of the rest
    wide = np.vstack([a, a, b])
    x = exact.least_squares(wide, [1.0, 1.0, -1.0])
    expected = np.linalg.lstsq(wide[[0, 2]], [1.0, -1.0], rcond=None)[0]
    assert x == pytest.approx(expected, rel=1e-10)


def test_exact_dot_is_correctly_rounded():
    # cancellation that a left-to-right sum gets wrong: the true value is 2
    a = [1e16, 1.0, -1e16, 1.0]
    assert exact.dot(a, [1.0, 1.0, 1.0, 1.0]) == 2.0
    assert exact.norm([3.0, 4.0]) == 5.0
    assert exact.matvec(np.eye(3), [1.0, 2.0, 3.0]) == pytest.approx([1.0, 2.0, 3.0])
