"""Every numeric option of every command has an upper bound, stated in its --help and in
the one-line error that refuses a value beyond it (before anything runs or is written)."""

import re
from pathlib import Path

import pytest
import typer

from hydroservo.cli import app

EXAMPLES = Path(__file__).parents[2] / "examples"
SPREAD = str(EXAMPLES / "uncertainty-10pct.toml")
LIMITS = str(EXAMPLES / "machine-limits.toml")

# the smallest command line that reaches each command's option checks ({tmp}: a folder)
BASE = {
    "accept": ["--data", str(EXAMPLES / "ballbar-ccw.csv"), "--out", "{tmp}/out"],
    "anticipate": ["--design", "B", "--out", "{tmp}/out"],
    "calibrate": ["--out", "{tmp}/out"],
    "circle": ["--design", "A"],
    "commission": ["--design", "B", "--out", "{tmp}/out"],
    "compare": ["--out", "{tmp}/out"],
    "evaluate": ["--design", "A"],
    "experiment": ["--kind", "step", "--out", "{tmp}/t.nc"],
    "identify": ["--data", str(EXAMPLES / "paper.nc"), "--design", "A", "--fit", "TF"],
    "margins": ["--design", "A"],
    "montecarlo": ["--design", "B", "--uncertainty", SPREAD, "--samples", "4", "--out", "{tmp}/o"],
    "optimize": ["--design", "A", "--out", "{tmp}/out"],
    "plan": [str(EXAMPLES / "paper.nc"), "--machine", LIMITS, "--out", "{tmp}/t.csv"],
    "reproduce": ["--out", "{tmp}/out"],
    "response": ["--design", "A"],
    "sensitivity": ["--design", "A"],
    "tune": ["--design", "A", "--no-browser"],
}
# what else an option needs to apply (a value it does not apply to is refused as such)
CONTEXT = {
    ("anticipate", "--robust-machines"): ["--method", "optimal"],
    ("anticipate", "--robust-weight"): ["--method", "optimal", "--robust-machines", "1"],
    ("anticipate", "--seed"): ["--method", "optimal", "--robust-machines", "1"],
    ("commission", "--noise"): ["--machine", "paper"],
    ("commission", "--seed"): ["--machine", "paper"],
    ("experiment", "--duration"): ["--kind", "chirp"],
    ("optimize", "--robust-samples"): ["--uncertainty", SPREAD],
}


def numeric_options():
    commands = typer.main.get_command(app).commands
    for name, command in sorted(commands.items()):
        for param in command.params:
            kind = param.type_descriptor.annotation
            if kind in (int, float):
                yield pytest.param(
                    name, param.opts[0], kind, param.help, id=f"{name} {param.opts[0]}"
                )


OPTIONS = list(numeric_options())


def test_the_commands_have_numeric_options():
    assert len(OPTIONS) > 60 and {o.values[0] for o in OPTIONS} == set(BASE)


@pytest.mark.parametrize("command, option, kind, help_text", OPTIONS)
def test_the_bound_is_in_the_help(command, option, kind, help_text):
    assert re.search(r"(up to|at most|\d to|\d\.\.)\s*[-+]?\d", help_text), help_text


@pytest.mark.parametrize("command, option, kind, help_text", OPTIONS)
def test_a_value_beyond_the_bound_is_refused_naming_the_option(
    cli, tmp_path, monkeypatch, command, option, kind, help_text
):
    monkeypatch.chdir(tmp_path)
    huge = "1000000000000" if kind is int else "1e12"
    base = [w.format(tmp=tmp_path) for w in BASE[command]]
    result = cli(command, *base, *CONTEXT.get((command, option), []), option, huge)
    lines = result.stderr.splitlines()
    assert result.returncode == 2, result
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}"), lines
    assert "applies only" not in lines[0]  # refused for its size, not for where it is given
    assert list(tmp_path.iterdir()) == []
