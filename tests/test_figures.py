"""Issue 20: every figure the documents quote comes from a script, and agrees with it.

docs/figures.toml registers each figure of README.md and the pages of docs/: the function (in
benchmarks/ or docs/measured/) that measures it and the passages that quote it. Here:
every passage is found (so a number cannot be edited, or a passage reworded, without the
registry noticing), every source exists, and the quick figures, recomputed, agree with the
documents (the slow ones in CI's slow step; the longest on demand, python docs/figures.py
--run demand). Timings are never compared.
"""

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _runner():
    spec = importlib.util.spec_from_file_location("figures_runner", ROOT / "docs" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


figures = _runner()
REGISTRY = figures.load_registry()
BY_RUN = {run: [f for f in REGISTRY if f.run == run] for run in figures.RUNS}


def test_every_passage_is_found_once_in_its_document():
    found = [figures.find_quotes(f) for f in REGISTRY]
    assert [p for _, problems in found for p in problems] == []
    assert sum(len(quotes) for quotes, _ in found) > 300  # the documents' figures, not a few


def test_every_source_is_a_function_of_benchmarks_or_docs():
    for f in REGISTRY:
        if f.command is not None:
            assert f.timing, f"{f.name}: a command source can only give timings"
            continue
        path, _, function = f.source.partition(":")
        assert path.startswith(("benchmarks/", "docs/")), f.name
        text = (ROOT / path).read_text(encoding="utf-8")
        assert re.search(rf"^def {re.escape(function)}\(", text, re.M), f.name


@pytest.mark.parametrize("figure", BY_RUN["quick"], ids=lambda f: f.name)
def test_quick_figure_agrees_with_the_documents(figure):
    result = figures.check(figure)
    assert result.quotes
    assert result.disagreements() == []


@pytest.mark.slow
@pytest.mark.parametrize("figure", BY_RUN["slow"], ids=lambda f: f.name)
def test_slow_figure_agrees_with_the_documents(figure):
    result = figures.check(figure)
    assert result.quotes
    assert result.disagreements() == []


# --- the comparison itself ----------------------------------------------------------------


@pytest.mark.parametrize(
    "quoted, value, rtol, agree",
    [
        ("0.0778", 0.07795672, 0.0, False),  # the README's old study against today's
        ("0.0780", 0.07795672, 0.0, True),  # rounded to the digits shown
        ("1,020", 1018, 0.0, False),
        ("1,018", 1018, 0.0, True),
        ("4.3e26", 4.2998e26, 0.0, True),
        ("−2.39804e-5", -2.3980380e-5, 0.0, True),  # U+2212 minus, as the README writes it
        ("0.09846", 0.09979, 0.0, False),
        ("0.09846", 0.09979, 0.02, True),  # a figure that varies with the BLAS: its rtol
        ("17.6", float("nan"), 1.0, False),
    ],
)
def test_a_quoted_number_agrees_when_it_is_the_value_rounded_or_within_rtol(
    quoted, value, rtol, agree
):
    assert figures.agrees(quoted, value, rtol) is agree


def test_a_changed_number_is_found_and_written_back_as_the_document_writes_it(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("It reaches I = 0.0778\n(17.6x lower) after 1,020 evaluations.\n")
    figure = figures.Figure(
        name="study",
        source="docs/measured/study.py:reproduce",
        run="slow",
        passages=[
            ("doc.md", "reaches I = {=index} ({=ratio}x lower) after {=evaluations} evaluations")
        ],
    )
    quotes, problems = figures.find_quotes(figure, tmp_path)
    assert problems == [] and [q.text for q in quotes] == ["0.0778", "17.6", "1,020"]
    result = figures.Check(
        figure, {"index": 0.07795, "ratio": 17.58, "evaluations": 1018}, quotes, []
    )
    assert len(result.disagreements()) == 2
    assert figures.write(result, tmp_path) == 2
    assert doc.read_text() == "It reaches I = 0.0780\n(17.6x lower) after 1,018 evaluations.\n"
    # a passage that no longer matches is reported, not skipped
    doc.write_text("It reaches I = 0.0780 after 1,018 runs.\n")
    assert figures.find_quotes(figure, tmp_path)[1]


def test_the_docs_list_of_figures_names_every_figure_with_the_numbers_quoted():
    text = figures.markdown_registry()
    names = re.findall(r"^`([^`]+)`$", text, re.M)
    assert names == [f.name for f in REGISTRY]
    designs = text.split("`designs`\n", 1)[1].split("\n\n`", 1)[0]  # up to the next figure
    quotes, _ = figures.find_quotes(next(f for f in REGISTRY if f.name == "designs"))
    assert all(q.text in designs for q in quotes)
    assert "{doc}`/accuracy`" in designs  # the pages that quote it, as links
