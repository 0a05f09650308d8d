"""The README's commands work as written on a fresh clone.

Every ``hydroservo`` command of the README's tour runs (in-process, from a folder that
holds the clone's ``examples/``, as a clone's root does), and so does its Python block
and the script that draws its picture. Not run here: the set-up commands (pip, the
paper's study, the test suite: CI runs those), the docs build (CI's third step) and
``hydroservo tune``, which serves until stopped (tests/app/test_tuner_browser.py starts
it).
"""

import re
import runpy
import shlex
import sys
from pathlib import Path

import pytest

from conftest import run_cli

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
NOT_RUN = ("tune", "reproduce")


def _tour() -> str:
    text = README.read_text(encoding="utf-8")
    return text.split("\n## A short tour", 1)[1].split("\n## ", 1)[0]


def _tour_commands() -> list[list[str]]:
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", _tour(), re.S):
        for line in block.splitlines():
            line = line.split(" #")[0].strip()
            if line.startswith("hydroservo "):
                commands.append(shlex.split(line))
    return commands


@pytest.fixture
def clone_folder(tmp_path, monkeypatch):
    """A working folder that looks like the clone's root: its examples/, nothing else."""
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_tour_has_commands_and_every_one_is_a_command_of_hydroservo():
    from hydroservo.cli import command

    commands = _tour_commands()
    assert len(commands) >= 5
    names = set(command().commands)  # the typer group's subcommands
    assert {args[1] for args in commands} <= names


@pytest.mark.slow
def test_every_command_of_the_tour_runs(clone_folder):
    ran = 0
    for args in _tour_commands():
        if args[1] in NOT_RUN:
            continue
        result = run_cli(*args[1:])
        assert result.returncode == 0, (args, result)
        ran += 1
    assert ran >= 5
    assert (clone_folder / "design-A.png").is_file()
    assert (clone_folder / "first-run" / "best.toml").is_file()


@pytest.mark.slow
def test_the_tour_python_block_runs(clone_folder):
    (block,) = re.findall(r"```python\n(.*?)```", _tour(), re.S)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["ev"].completed
    assert (clone_folder / "design-A.png").is_file()


@pytest.mark.slow
def test_the_readme_picture_is_drawn_by_the_script_it_names(clone_folder, monkeypatch):
    text = README.read_text(encoding="utf-8")
    (script, picture) = re.search(
        r"`python (docs/examples/\S+\.py) (docs/images/\S+\.png)`", text
    ).groups()
    assert (ROOT / picture).is_file()
    out = clone_folder / "picture.png"
    monkeypatch.setattr(sys, "argv", [script, str(out)])
    runpy.run_path(str(ROOT / script), run_name="__main__")
    assert out.stat().st_size > 10_000
