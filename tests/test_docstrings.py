"""The examples of the public API's docstrings run and print what they show (doctest).

The reference (docs/api) shows these docstrings; an example whose output the code no
longer gives fails here. Examples marked ``# doctest: +SKIP`` (a figure or a folder
written) are shown, not run.
"""

import doctest
import importlib
import inspect

import pytest

import hydroservo as hs

OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def public_doctests() -> list[doctest.DocTest]:
    """The examples of every public class and function of ``hydroservo`` and of the
    members its classes define (not those they inherit)."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    found = []
    for name in sorted(hs._EXPORTS):
        obj = getattr(hs, name)
        if not (inspect.isclass(obj) or inspect.isfunction(obj)):
            continue  # a constant or a type alias: its docstring is its type's
        module = importlib.import_module(obj.__module__)
        found += [t for t in finder.find(obj, f"hydroservo.{name}", module=module) if t.examples]
    return found


def failures(tests: list[doctest.DocTest]) -> list[str]:
    """The report of each test whose examples do not print what they show."""
    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    found = []
    for test in tests:
        report: list[str] = []
        if runner.run(test, out=report.append).failed:
            found.append("".join(report))
    return found


@pytest.mark.slow  # about 4 s: the examples simulate and analyse designs
def test_the_examples_of_the_public_docstrings_print_what_they_show(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # anything an example writes goes here
    tests = public_doctests()
    names = {test.name for test in tests}
    assert {"hydroservo.evaluate", "hydroservo.Simulation.with_dt"} <= names
    assert {"hydroservo.MarginsResult.loop", "hydroservo.Segment.distance_at"} <= names
    found = failures(tests)
    assert not found, "\n".join(found)


def test_the_example_check_finds_an_example_that_prints_something_else():
    def halved(x):
        """Half of x.

        >>> halved(3.0)
        1.4
        """
        return x / 2

    (test,) = doctest.DocTestFinder().find(halved, "halved", globs={"halved": halved})
    (report,) = failures([test])
    assert "Expected:\n    1.4\nGot:\n    1.5" in report
