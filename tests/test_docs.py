"""Issue 20, "what the README promises": the documents' commands and files.

- every file an example command of the README names is shipped, or is written by an
  earlier command of the README;
- the README's test command leaves the slow tests out, and ``.ci/run`` runs exactly it,
  then the slow tests as a second step.
"""

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = (README, ROOT / "docs" / "model.md")

# Options whose value is a file or folder the command writes.
OUTPUT_OPTIONS = {"--out", "--plot", "--trace", "--bode", "--command-out"}
# Options whose value is a file the command reads (a shipped name is not a path).
FILE_SUFFIXES = (".toml", ".nc", ".ngc", ".csv", ".json", ".png", ".md", ".gcode", ".tap")
REPOSITORY_PATH = re.compile(
    r"(?<![\w/.])((?:examples|tests|src|docs|benchmarks|\.ci)/[\w./-]*[\w/])"
)


def _commands(text: str) -> list[list[str]]:
    """Every ``hydroservo ...`` / ``python ...`` command of the text's code blocks and
    inline code, in order, as argument lists (comments dropped, continuations joined)."""
    found: list[tuple[int, str]] = []
    for block in re.finditer(r"```[a-z]*\n(.*?)```", text, re.S):
        body = block.group(1).replace("\\\n", " ")
        for number, line in enumerate(body.splitlines()):
            line = line.split(" #")[0].strip()
            if re.match(r"(hydroservo|python3?) ", line):
                found.append((block.start() + number, line))
    prose = re.sub(r"```.*?```", lambda m: " " * len(m.group(0)), text, flags=re.S)
    for span in re.finditer(r"`((?:hydroservo|python3?) [^`]+)`", prose):
        found.append((span.start(), span.group(1)))
    commands = []
    for _, line in sorted(found, key=lambda item: item[0]):
        for part in line.split("&&"):
            try:
                commands.append(shlex.split(part))
            except ValueError:
                continue
    return commands


def _looks_like_path(value: str) -> bool:
    if "=" in value or value.startswith("-") or value in ("...", "."):
        return False
    if re.fullmatch(r"[A-Z][A-Z_]*", value):  # a placeholder: FILE, DIR, PASS
        return False
    return "/" in value or value.endswith(FILE_SUFFIXES)


def _check_command(args: list[str], written: set[Path]) -> list[str]:
    """The paths of one command that neither exist nor were written earlier; adds what it
    writes to ``written``."""
    missing = []
    reads, writes = [], []
    i = 1
    while i < len(args):
        arg = args[i]
        value = args[i + 1] if i + 1 < len(args) else None
        if arg in OUTPUT_OPTIONS and value is not None:
            writes.append(value)
            i += 2
            continue
        if arg.startswith("--") and value is not None and not value.startswith("-"):
            if arg == "--command" and "experiment" in args:
                writes.append(value)
            else:
                reads.append(value.split(":")[0] if arg == "--data" else value)
            i += 2
            continue
        if not arg.startswith("-"):
            reads.append(arg)
        i += 1
    for value in reads:
        if not _looks_like_path(value) or value.startswith("../"):
            continue
        path = (ROOT / value).resolve()
        produced = any(path == w or w in path.parents for w in written)
        if not path.exists() and not produced:
            missing.append(value)
    for value in writes:
        path = (ROOT / value).resolve()
        written.add(path)
        if "experiment" in args and path.suffix == ".nc":
            written.add(path.with_suffix(".csv"))  # the command table beside the G-code
    return missing


def test_every_file_an_example_command_names_is_shipped_or_written_before():
    # The README named worn.toml, my.toml, part.ngc, rev-measured.csv, circle-measured.csv,
    # run-ccw.csv and run-cw.csv, none of them shipped: a user's first try failed.
    written: set[Path] = set()
    missing = []
    commands = _commands(README.read_text(encoding="utf-8"))
    assert len(commands) > 40
    for args in commands:
        missing += [f"{' '.join(args)}: {m}" for m in _check_command(args, written)]
    assert missing == []


def test_the_command_check_finds_a_file_that_is_neither_shipped_nor_written():
    written: set[Path] = set()
    assert _check_command(["hydroservo", "circle", "--machine", "worn.toml"], written) == [
        "worn.toml"
    ]
    # written by an earlier command: accepted, also inside an --out folder
    _check_command(["hydroservo", "anticipate", "--design", "B", "--out", "ant"], written)
    assert _check_command(["hydroservo", "evaluate", "--command", "ant/command.csv"], written) == []
    _check_command(["hydroservo", "experiment", "--out", "rev.nc"], written)
    assert _check_command(["hydroservo", "evaluate", "--command", "rev.csv"], written) == []


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_repository_path_the_documents_name_exists(doc):
    text = doc.read_text(encoding="utf-8")
    named = set(REPOSITORY_PATH.findall(text))
    assert len(named) > 3
    assert sorted(p for p in named if not (ROOT / p).exists()) == []


def _readme_test_command() -> str:
    text = README.read_text(encoding="utf-8")
    setup = text.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    (line,) = [
        line for line in setup.splitlines() if "pytest" in line and line.startswith("python3")
    ]
    return line.strip()


def test_the_readme_test_command_leaves_the_slow_tests_out_and_ci_runs_them_second():
    command = _readme_test_command()
    assert '-m "not slow"' in command
    ci = [
        line.strip()
        for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
        if "pytest" in line and not line.lstrip().startswith("#")
    ]
    assert ci[0] == command  # CI runs exactly what the README tells a user to run
    assert len(ci) == 2
    second = ci[1].split("pytest", 1)[1]
    assert " -m slow" in second and "not slow" not in second
    # the marker exists (--strict-markers refuses an unknown one) and says how it is run
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    marker = re.search(r'"slow: ([^"]*)"', pyproject).group(1)
    assert "not slow" in marker and "-m slow" in marker


# --- the shipped example files work with the commands the README shows --------------------


@pytest.mark.slow
def test_the_ballbar_examples_run_as_the_readme_shows(cli, tmp_path):
    import json

    worn = cli("circle", "--design", "B", "--machine", "examples/worn.toml", "--json")
    assert worn.returncode == 0, worn.stderr
    measured = cli(
        "circle",
        "--data",
        str(ROOT / "examples" / "ballbar-ccw.csv"),
        "--data",
        str(ROOT / "examples" / "ballbar-cw.csv"),
        "--radius",
        "1",
        "--feed",
        "40",
        "--compare",
        "A",
        "--json",
    )
    assert measured.returncode == 0, measured.stderr
    figures = json.loads(measured.stdout)
    # the faults examples/worn.toml was given, found in its ballbar files
    assert figures["squareness"]["urad"] == pytest.approx(40.0, rel=0.02)
    assert figures["scale_mismatch"]["ppm"] == pytest.approx(30.0, rel=0.02)


@pytest.mark.slow
def test_the_identify_example_recovers_the_worn_machine(cli, tmp_path):
    import json

    import hydroservo as hs

    out = tmp_path / "identified"
    run = cli(
        "identify",
        "--data",
        str(ROOT / "examples" / "rev-measured.csv"),
        "--design",
        "A",
        "--fit",
        "TF,thetaD,JL,B",
        "--validate",
        str(ROOT / "examples" / "circle-measured.csv"),
        "--out",
        str(out),
        "--json",
    )
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)["parameters"]
    worn = hs.load_machine(ROOT / "examples" / "worn.toml")
    for key in ("TF", "thetaD", "JL", "B"):
        assert found[key]["value"] == pytest.approx(getattr(worn.x, key), rel=0.02), key
    assert cli("evaluate", "--design", "A", "--machine", str(out / "machine.toml")).returncode == 0


@pytest.mark.slow
def test_the_tuner_example_files_load_as_the_readme_shows():
    import hydroservo as hs
    from hydroservo.app import Tuner

    machine = hs.load_machine(ROOT / "examples" / "my-machine.toml")
    assert machine.y.JL > machine.x.JL and machine.y.TF > machine.x.TF
    part = hs.load_contour(ROOT / "examples" / "part.ngc")
    assert [s.rapid for s in part.segments].count(True) == 1  # two passes, one rapid between
    frame = Tuner("B", machine=machine, contour=part).frame()
    assert frame.evaluation.completed
