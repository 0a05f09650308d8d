"""Programs in the form of real part programs (tests/data/corpus, issue 11): each reads
into the contour worked out by hand from its text, or is refused at the line and word and
for the reason a CNC would give; those that run also evaluate."""

from __future__ import annotations

import math
import tomllib
import warnings
from pathlib import Path

import pytest

import hydroservo as hs
from hydroservo.errors import Notice

CORPUS = Path(__file__).parents[1] / "data" / "corpus"
EXPECTED = tomllib.loads((CORPUS / "expected.toml").read_text())["programs"]
PROGRAMS = sorted(p.name for p in CORPUS.iterdir() if p.suffix not in (".md", ".toml"))


def test_every_program_has_its_expectation_and_form():
    assert sorted(EXPECTED) == PROGRAMS
    for name, expected in EXPECTED.items():
        assert expected["form"].strip(), name
        assert "written for hydroservo's tests" in (CORPUS / name).read_text(), name


def _load(name: str):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        contour = hs.load_contour(CORPUS / name)
    notices = [str(w.message) for w in caught if issubclass(w.category, Notice)]
    return contour, notices


@pytest.mark.parametrize("name", [n for n in PROGRAMS if EXPECTED[n]["outcome"] == "runs"])
def test_program_runs_into_its_contour(name):
    expected = EXPECTED[name]
    contour, notices = _load(name)
    feeds = [s for s in contour.segments if not s.rapid]
    rapids = [s for s in contour.segments if s.rapid]
    assert (len(feeds), len(rapids)) == (expected["feed_moves"], expected["rapids"])
    end = contour.segments[-1].end
    assert end == pytest.approx(tuple(v / 25.4 for v in expected["end_mm"]), abs=1e-9)
    if "notice" in expected:
        assert any(expected["notice"] in n for n in notices), notices


@pytest.mark.parametrize("name", [n for n in PROGRAMS if EXPECTED[n]["outcome"] == "refused"])
def test_program_is_refused_with_line_word_and_reason(name):
    expected = EXPECTED[name]
    with pytest.raises(hs.InputError) as info:
        hs.load_contour(CORPUS / name)
    message = str(info.value)
    if "line" in expected:  # a program with nothing to contour is refused as a whole
        assert f"line {expected['line']}: word '{expected['word']}'" in message
    assert expected["reason"] in message


def test_the_corpus_reports_rule_classifies_each_program_as_expected(benchmark_module):
    """benchmarks/corpus_report.py's rule ("contours in XY", the acceptance's count) on
    programs whose answer is known from their text."""
    report = benchmark_module("corpus_report")
    for name in PROGRAMS:
        assert report.contours_in_xy(CORPUS / name, []) == EXPECTED[name]["contours_in_xy"], name


def test_the_corpus_report_counts_this_folder(capsys, benchmark_module):
    with warnings.catch_warnings():  # the report silences the reader's notices
        assert benchmark_module("corpus_report").main([str(CORPUS)]) == 0
    out = capsys.readouterr().out
    runs = [n for n in PROGRAMS if EXPECTED[n]["contours_in_xy"]]
    assert f"contour in XY: {len(runs)}" in out
    assert f"of those run: {len(runs)} (100.0 %)" in out  # every one expected to run does


@pytest.mark.parametrize(
    "name", ["isolation-pcb.ngc", "fusion-fanuc.nc", "vcarve-xyz.ngc", "arc-rounding.nc"]
)
def test_programs_that_run_evaluate(name):
    contour, _ = _load(name)
    ev = hs.evaluate("A", contour=contour)
    assert ev.completed and math.isfinite(ev.index) and not ev.oscillating
    assert ev.max_abs_error < 0.01  # in: the servo follows the program within 10 mil
