"""The first-run compile notice: said once, only when numba's cache is cold."""

import os
import subprocess
import sys

import pytest

import hydroservo as hs
from hydroservo.model import compilation


def test_warm_cache_is_not_cold():
    hs.evaluate("A")  # compiled (or loaded from the cache) by now
    assert not compilation.cache_is_cold()


def in_fresh_cache(code: str, cache) -> list[str]:
    """The lines ``code`` prints in a process of its own, numba's cache in ``cache``."""
    env = {"NUMBA_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"}
    if "PYTHONPATH" in os.environ:  # a source tree put first
        env["PYTHONPATH"] = os.environ["PYTHONPATH"]
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    return done.stdout.splitlines()


@pytest.mark.slow
def test_one_plain_run_warms_the_cache(tmp_path):
    # kernels only an index with goals calls must not leave it cold (the notice would be
    # said on every run): one evaluation compiles all the others
    code = (
        "import hydroservo as hs; from hydroservo.model import compilation as c; "
        "hs.evaluate('A'); print(c.cache_is_cold())"
    )
    assert in_fresh_cache(code, tmp_path) == ["False"]


def test_empty_cache_is_cold_and_announced_once(tmp_path):
    code = (
        "import io; from hydroservo.model import compilation as c; s = io.StringIO(); "
        "print(c.cache_is_cold(), c.announce_compilation(s), c.announce_compilation(s)); "
        "print(s.getvalue(), end='')"
    )
    out = in_fresh_cache(code, tmp_path)
    assert out[0] == "True True False"
    assert out[1:] == [
        f"compiling the simulation kernel (first run after installing, about "
        f"{compilation.COMPILE_SECONDS} s)..."
    ]


def test_nothing_said_when_warm(monkeypatch, capsys):
    hs.evaluate("A")
    monkeypatch.setattr(compilation, "_announced", False)
    assert compilation.announce_compilation() is False  # captured stderr: no terminal
    import io

    stream = io.StringIO()
    monkeypatch.setattr(compilation, "_announced", False)
    assert compilation.announce_compilation(stream) is False
    assert stream.getvalue() == ""


def test_a_cold_drive_kernel_is_announced_once_per_pair():
    import io
    from types import SimpleNamespace

    def kernel(index):
        return SimpleNamespace(
            _cache=SimpleNamespace(_cache_file=SimpleNamespace(_load_index=lambda: index))
        )

    stream = io.StringIO()
    cold, warm = kernel({}), kernel({"signature": "entry"})
    assert compilation.announce_drive_kernel(cold, "test plant + test controller", stream)
    assert not compilation.announce_drive_kernel(cold, "test plant + test controller", stream)
    assert not compilation.announce_drive_kernel(warm, "warm plant + controller", stream)
    assert stream.getvalue() == (
        "compiling the drive kernel for test plant + test controller (its first run, "
        f"about {compilation.DRIVE_COMPILE_SECONDS} s)...\n"
    )
