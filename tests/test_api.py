"""The public API and the command's start: lazy exports, --version, -h, a fast error path."""

import subprocess
import sys
from importlib import metadata

import hydroservo as hs


def test_every_public_name_resolves():
    for name in hs.__all__:
        value = getattr(hs, name)
        assert value is not None, name
    assert set(hs.__all__) <= set(dir(hs))
    assert len(hs.__all__) == len(set(hs.__all__))


def test_unknown_name_is_an_attribute_error():
    assert not hasattr(hs, "no_such_name")


def test_monkeypatching_a_public_function(monkeypatch):
    original = hs.evaluate
    monkeypatch.setattr(hs, "evaluate", len)
    assert hs.evaluate is len
    monkeypatch.undo()
    assert hs.evaluate is original


def test_import_is_light():
    # importing the package (and the command line) pulls in none of the heavy libraries
    code = (
        "import sys, hydroservo, hydroservo.cli; "
        "print(sorted(m for m in ('control', 'scipy', 'matplotlib', 'numba', 'dask', 'cma') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_bad_input_is_refused_before_the_heavy_libraries_load():
    # a command given bad input answers without importing the compiled kernels (numba) or
    # scipy: the refusal comes from parsing alone
    code = (
        "import sys; from hydroservo.cli import main; "
        "code = main(['evaluate', '--design', 'Q']); "
        "print(code, sorted(m for m in ('scipy', 'numba', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "2 []", out
    assert "not a shipped design name" in out.stderr


def test_version(cli):
    r = cli("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"hydroservo {metadata.version('hydroservo')}"
    assert hs.__version__ == metadata.version("hydroservo")


def test_short_help(cli):
    for args in (["-h"], ["evaluate", "-h"]):
        r = cli(*args)
        assert r.returncode == 0, r
        assert "Usage: hydroservo" in r.stdout and "--design" in cli("evaluate", "-h").stdout


def test_the_readme_api_is_at_top_level():
    # what the README shows as hs.NAME (issue 10): every one a function of the package
    for name in (
        "evaluate",
        "optimize",
        "margins",
        "anticipate",
        "montecarlo",
        "sensitivity",
        "reproduce",
        "calibrate",
        "Simulation",
        "load_design",
        "load_machine",
    ):
        assert name in hs.__all__ and callable(getattr(hs, name)), name
    # names and paths wherever evaluate takes them
    assert hs.margins("A").to_dict() == hs.margins(hs.load_design("A")).to_dict()
