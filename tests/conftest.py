"""Shared fixtures: the reference results file and helpers."""

import contextlib
import importlib.util
import io
import tomllib
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def reference():
    """docs/model.md's reference results (an independent implementation, dt -> 0)."""
    with open(DATA / "reference_results.toml", "rb") as f:
        return tomllib.load(f)


def load_benchmark(name: str):
    """The module benchmarks/NAME.py (benchmarks/ is no package): what its tests check."""
    path = Path(__file__).parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def benchmark_module():
    """``load_benchmark`` as a fixture: ``benchmark_module("corpus_report")``."""
    return load_benchmark


class CliResult:
    """What one in-process run of the ``hydroservo`` command gave."""

    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr

    def __repr__(self):
        return (
            f"CliResult({self.returncode}, stdout={self.stdout[-300:]!r}, "
            f"stderr={self.stderr[-300:]!r})"
        )


def run_cli(*args) -> CliResult:
    """Run ``hydroservo ARGS`` in this process and return its status and output.

    The same code path as the command (``hydroservo.cli.main``) without the ~2 s of a new
    interpreter; tests that need a real process (signals, killed workers) start one.
    """
    from hydroservo.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return CliResult(code, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    """``run_cli`` as a fixture: ``cli("evaluate", "--design", "A")``."""
    return run_cli


# Modules whose tests call no compiled kernel (parsing, files, lint, docs): on a cold
# numba cache the first simulating test of each pytest-xdist worker compiles the kernels
# (~25 s), and both workers would compile the same ones side by side.
NO_KERNEL_MODULES = (
    "test_gcode_language",
    "test_lint",
    "test_docs",
    "test_inputs",
    "test_outputs",
    "test_api",
    "test_experiment",
    "test_cutter_compensation",
    "test_column_map",
    "test_measurement_files",
)


def pytest_configure(config):
    """On a pytest-xdist worker, compile each numba function under a file lock (see
    :func:`_compile_once`)."""
    if hasattr(config, "workerinput"):
        _compile_once()


def _compile_once():
    """Each numba function is compiled by one worker at a time: a worker that needs a
    function another is compiling waits for it, then loads it from numba's on-disk cache
    (``Dispatcher.compile`` looks there first), instead of compiling it again beside it.

    With a cold cache each worker's first run compiles the same kernels (~25 s); the
    locks (one per function, taken down the call tree, which has no cycles) make that
    once per suite."""
    import fcntl
    import hashlib
    import tempfile

    from numba.core.dispatcher import Dispatcher

    import hydroservo as hs

    key = hashlib.sha1(str(Path(hs.__file__).parent).encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / f"hydroservo-compile-{key}"
    folder.mkdir(exist_ok=True)
    compile_alone = Dispatcher.compile

    def compile_once(self, sig):
        name = f"{self.py_func.__module__}.{self.py_func.__qualname__}"
        with open(folder / f"{name}.lock", "w") as held:
            fcntl.flock(held, fcntl.LOCK_EX)  # released when the file closes
            return compile_alone(self, sig)

    Dispatcher.compile = compile_once


def pytest_collection_modifyitems(config, items):
    """Order the tests so that the second half of the list starts with the modules that
    compile nothing: ``--dist worksteal`` hands each of two workers one contiguous half,
    so the second worker runs those while the first compiles the kernels into the
    on-disk cache, and then loads them from it instead of compiling them again."""
    quiet = [i for i in items if i.module.__name__ in NO_KERNEL_MODULES]
    if not quiet or len(quiet) == len(items):
        return
    rest = [i for i in items if i.module.__name__ not in NO_KERNEL_MODULES]
    half = len(items) // 2
    items[:] = rest[:half] + quiet + rest[half:]
