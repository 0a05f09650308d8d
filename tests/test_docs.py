"""What the README and the documentation's pages promise: their commands, files and names.

- the README is a front page under 200 lines, with the two set-up commands and the one
  command that builds the docs; ``.ci/run`` runs the README's test command, then the slow
  tests, then exactly that docs build;
- every file an example command names is shipped, or is written by an earlier command of
  the same page;
- every repository path, Markdown link, ``hydroservo.…`` name and Python import the pages
  name exists (so a module that moves takes its pages with it);
- every Python block of the pages is valid Python, and the API reference lists exactly
  the public names of ``hydroservo``.

The README's commands are run in tests/test_readme.py.
"""

import ast
import dataclasses
import importlib
import inspect
import re
import shlex
from pathlib import Path

import pytest

import hydroservo as hs

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
GENERATED = ("_build", "_generated", "auto_examples", "api/generated", "api/layers")
# What the docs build writes (a fresh clone has none of it; .gitignore lists it).
BUILT = tuple(f"docs/{folder}" for folder in GENERATED)
PAGES = sorted(
    p
    for p in DOCS.rglob("*.md")
    if not any(part in p.relative_to(DOCS).as_posix() for part in GENERATED)
)
DOCUMENTS = (README, *PAGES)

# Options whose value is a file or folder the command writes.
OUTPUT_OPTIONS = {"--out", "--plot", "--trace", "--bode", "--command-out"}
# Options whose value is a file the command reads (a shipped name is not a path).
FILE_SUFFIXES = (".toml", ".nc", ".ngc", ".csv", ".json", ".png", ".md", ".gcode", ".tap")
REPOSITORY_PATH = re.compile(
    r"(?<![\w/.])((?:examples|tests|src|docs|benchmarks|\.ci)/[\w./-]*[\w/])"
)
DOTTED_NAME = re.compile(r"(?<![\w./])hydroservo(?:\.[A-Za-z_]\w*)+")
MARKDOWN_LINK = re.compile(r"\]\(([^)\s]+)\)")
DOCS_BUILD = "python3 -m sphinx -W --keep-going -b html docs docs/_build/html"


def _ids(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _section(text: str, heading: str) -> str:
    return text.split(f"\n## {heading}", 1)[1].split("\n## ", 1)[0]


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


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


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
    if args[:3] == ["python3", "-m", "sphinx"]:  # sphinx ... SOURCE OUTPUT
        writes.append(args[-1])
        args = args[:-1]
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


# --- the README: a front page -------------------------------------------------------------


def test_the_readme_is_a_front_page_under_200_lines():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) < 200
    # what it is, the set-up, a tour with one picture, where the docs are and how to build
    headings = re.findall(r"^## (.+)$", text, re.M)
    assert headings[:3] == ["Set-up: two commands", "A short tour", "The documentation"]
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(pictures) == 1 and (ROOT / pictures[0]).is_file()
    assert DOCS_BUILD in _section(text, "The documentation")


def _readme_setup_commands() -> list[str]:
    setup = _section(README.read_text(encoding="utf-8"), "Set-up")
    return [line.strip() for line in setup.splitlines() if line.startswith("python3")]


def test_the_readme_gives_the_two_set_up_commands():
    study, tests = _readme_setup_commands()
    assert study == "python3 -m pip install . && hydroservo reproduce --out results"
    assert "pytest" in tests and '-m "not slow"' in tests


def test_ci_runs_the_readme_test_command_then_the_slow_tests_then_the_docs_build():
    command = _readme_setup_commands()[1]
    lines = [
        line.strip()
        for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    ci = [line for line in lines if "pytest" in line]
    assert ci[0] == command  # CI runs exactly what the README tells a user to run
    assert len(ci) == 2
    second = ci[1].split("pytest", 1)[1]
    assert " -m slow" in second and "not slow" not in second
    # the marker exists (--strict-markers refuses an unknown one) and says how it is run
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    marker = re.search(r'"slow: ([^"]*)"', pyproject).group(1)
    assert "not slow" in marker and "-m slow" in marker
    # the third step builds the docs with the README's command, after the tests
    readme_build = [
        line
        for line in _section(README.read_text(encoding="utf-8"), "The documentation").splitlines()
        if DOCS_BUILD in line
    ]
    assert len(readme_build) == 1
    assert lines[-1] == readme_build[0].strip()
    assert lines.index(ci[1]) < len(lines) - 1


def test_the_docs_extra_pins_the_sphinx_packages_with_upper_bounds():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    docs = {re.split(r"[<>=!~ ]", r, maxsplit=1)[0]: r for r in extras["docs"]}
    for package in ("sphinx", "pydata-sphinx-theme", "numpydoc", "myst-parser", "sphinx-gallery"):
        assert package in docs, package
        assert "<" in docs[package], docs[package]  # an upper bound


# --- every page: commands, files, names ----------------------------------------------------


def test_the_pages_show_the_commands():
    # the manual moved from the README into the pages with its commands
    assert sum(len(_commands(p.read_text(encoding="utf-8"))) for p in DOCUMENTS) > 80


@pytest.mark.parametrize("doc", DOCUMENTS, ids=_ids)
def test_every_file_an_example_command_names_is_shipped_or_written_before(doc):
    # The README named worn.toml, my.toml, part.ngc, rev-measured.csv, circle-measured.csv,
    # run-ccw.csv and run-cw.csv, none of them shipped: a user's first try failed. Each
    # page stands alone: what one of its commands reads, the page ships or writes first.
    written: set[Path] = set()
    missing = []
    for args in _commands(doc.read_text(encoding="utf-8")):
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
    # the docs build writes its output folder (not there in a fresh clone)
    build = ["python3", "-m", "sphinx", "-W", "-b", "html", "docs", "docs/no-such-build"]
    assert _check_command(build, written) == []
    assert (ROOT / "docs/no-such-build").resolve() in written


@pytest.mark.parametrize("doc", DOCUMENTS, ids=_ids)
def test_every_repository_path_and_link_the_documents_name_exists(doc):
    text = doc.read_text(encoding="utf-8")
    named = set(REPOSITORY_PATH.findall(text))
    links = {
        (doc.parent / target.split("#")[0]).resolve()
        for target in MARKDOWN_LINK.findall(text)
        if not re.match(r"[a-z]+:", target) and not target.startswith("#")
    }
    if doc in (README, DOCS / "model.md"):
        assert named and (links or doc != README)  # the check sees them
    assert sorted(p for p in named if not (ROOT / p).exists() and not p.startswith(BUILT)) == []
    # a link to a page of the docs may leave the suffix off (MyST: the gallery's pages)
    assert sorted(p for p in links if not p.exists() and not _gallery_page(p)) == []


def _gallery_page(path: Path) -> bool:
    """A link to a page the docs build generates from a gallery script."""
    return path.parent == DOCS / "auto_examples" and (
        path.name == "index" or (DOCS / "examples" / f"{path.name}.py").is_file()
    )


def _resolves(name: str) -> bool:
    """Whether ``hydroservo.a.b.C`` is a module, or an attribute of the longest module
    prefix of it."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        try:
            for attribute in parts[cut:]:
                obj = getattr(obj, attribute)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("doc", DOCUMENTS, ids=_ids)
def test_every_hydroservo_name_and_import_the_documents_name_exists(doc):
    text = doc.read_text(encoding="utf-8")
    names = set(DOTTED_NAME.findall(text))
    for block in _python_blocks(text):
        for node in ast.walk(ast.parse(block)):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hydroservo"):
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names if a.name.startswith("hydroservo"))
    assert sorted(n for n in names if not _resolves(n)) == []


def test_the_name_check_finds_a_name_that_moved():
    assert _resolves("hydroservo.motion.planner") and _resolves("hydroservo.evaluate")
    assert _resolves("hydroservo.motion.contour.Contour")
    assert not _resolves("hydroservo.planner")  # the flat layout's path, gone since issue 21
    assert not _resolves("hydroservo.motion.contour.NoSuchThing")


@pytest.mark.parametrize("doc", DOCUMENTS, ids=_ids)
def test_every_python_block_of_the_documents_is_python(doc):
    for block in _python_blocks(doc.read_text(encoding="utf-8")):
        ast.parse(block)


def test_the_api_reference_lists_exactly_the_public_names():
    text = (DOCS / "api" / "public.rst").read_text(encoding="utf-8")
    listed = re.findall(r"^   (\w+)$", text, re.M)
    assert sorted(listed) == sorted(hs.__all__)
    assert len(listed) == len(set(listed))


def test_every_page_is_in_the_documentation_and_every_guide_of_issue_21_exists():
    guides = DOCS / "guides"
    for page in (
        "evaluate",
        "optimize",
        "part-programs",
        "identify",
        "circular-test",
        "tune",
        "robust",
        "compensations",
    ):
        assert (guides / f"{page}.md").is_file(), page
    toctrees = "".join(
        block
        for p in PAGES
        for block in re.findall(r"```\{toctree\}\n(.*?)```", p.read_text(encoding="utf-8"), re.S)
    )
    entries = {  # "title <page>" or "page"
        re.sub(r".*<(.+)>$", r"\1", line.strip())
        for line in toctrees.splitlines()
        if line.strip() and not line.startswith(":")
    }
    for page in PAGES:
        name = page.relative_to(DOCS).with_suffix("").as_posix()
        if name == "index":
            continue
        short = page.relative_to(page.parent).with_suffix("").as_posix()
        assert name in entries or short in entries, name


def _documented_names(doc: str) -> set[str]:
    """The names a numpydoc docstring's Parameters and Attributes sections document
    (``x, y : float`` documents both)."""
    names: set[str] = set()
    lines = inspect.cleandoc(doc or "").splitlines()
    section = None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            section = line.strip()
            continue
        if re.fullmatch(r"-{3,}", line.strip()):
            continue
        if section in ("Parameters", "Attributes") and line and not line[0].isspace():
            head = line.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _fields(cls) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls)]
    return list(getattr(cls, "model_fields", {}))  # a pydantic model


PUBLIC_CLASSES = [
    name for name in hs.__all__ if inspect.isclass(getattr(hs, name)) and _fields(getattr(hs, name))
]


@pytest.mark.parametrize("name", PUBLIC_CLASSES)
def test_every_field_of_a_public_class_is_documented(name):
    # numpydoc's validation checks a class's Parameters; a result documents its fields as
    # Attributes instead (docs/conf.py: numpydoc_validation_overrides), checked here
    cls = getattr(hs, name)
    assert sorted(set(_fields(cls)) - _documented_names(cls.__doc__)) == []


def test_the_field_check_reads_both_sections_and_shared_lines():
    doc = """What it is.

    Parameters
    ----------
    a, b : float
        Two.

    Attributes
    ----------
    c : int
    **d
        More.
    """
    assert _documented_names(doc) == {"a", "b", "c", "d"}


# --- the shipped example files work with the commands the guides show ----------------------


@pytest.mark.slow
def test_the_ballbar_examples_run_as_the_guide_shows(cli, tmp_path):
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
def test_the_tuner_example_files_load_as_the_guide_shows():
    from hydroservo.app import Tuner

    machine = hs.load_machine(ROOT / "examples" / "my-machine.toml")
    assert machine.y.JL > machine.x.JL and machine.y.TF > machine.x.TF
    part = hs.load_contour(ROOT / "examples" / "part.ngc")
    assert [s.rapid for s in part.segments].count(True) == 1  # two passes, one rapid between
    frame = Tuner("B", machine=machine, contour=part).frame()
    assert frame.evaluation.completed
