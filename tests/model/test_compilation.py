"""The first-run compile notice: said once, only when numba's cache is cold."""

import subprocess
import sys

import hydroservo as hs
from hydroservo.model import compilation


def test_warm_cache_is_not_cold():
    hs.evaluate("A")  # compiled (or loaded from the cache) by now
    assert not compilation.cache_is_cold()


def test_empty_cache_is_cold_and_announced_once(tmp_path):
    code = (
        "import io; from hydroservo import compilation as c; s = io.StringIO(); "
        "print(c.cache_is_cold(), c.announce_compilation(s), c.announce_compilation(s)); "
        "print(s.getvalue(), end='')"
    )
    env = {"NUMBA_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout.splitlines()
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
