"""The house's layers (pyproject.toml, ``[tool.importlinter]``): arrows point one way.

The contracts are import-linter's: the layers import downward only, and no two modules of
one package import each other, even through others (imports under ``TYPE_CHECKING``
counted). A new import that runs back up fails here."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def lint_imports(source: Path, config: Path) -> subprocess.CompletedProcess:
    """import-linter over the package found in ``source`` (a src folder), in a process of
    its own so the package it reads is the one in ``source``."""
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        f"sys.exit(lint_imports(config_filename={str(config)!r}, no_cache=True, no_logo=True))"
    )
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(source)},
        cwd=source,
    )


def test_the_layers_and_their_contracts_hold():
    done = lint_imports(ROOT / "src", ROOT / "pyproject.toml")
    assert done.returncode == 0, done.stdout[-3000:]
    assert "2 kept, 0 broken" in done.stdout


@pytest.mark.parametrize(
    ("module", "line"),
    [
        ("model/machine.py", "from hydroservo.cli import app  # an arrow up\n"),
        ("motion/contour.py", "from hydroservo.model import kernel  # a sibling\n"),
        (
            "io/files.py",
            "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n"
            "    from hydroservo.scoring import index\n",
        ),
    ],
)
def test_an_arrow_that_runs_back_up_breaks_them(tmp_path, module, line):
    source = tmp_path / "src"
    shutil.copytree(
        ROOT / "src" / "hydroservo",
        source / "hydroservo",
        ignore=shutil.ignore_patterns("__pycache__", "data"),
    )
    target = source / "hydroservo" / module
    target.write_text(target.read_text() + "\n" + line)
    done = lint_imports(source, ROOT / "pyproject.toml")
    assert done.returncode == 1, done.stdout[-2000:]
    assert "BROKEN" in done.stdout
