"""Sphinx helpers of hydroservo's documentation.

- :func:`scrape_drawn`: the gallery's image scraper for the figures hydroservo draws
  itself. Every result's ``plot()`` draws on a :class:`matplotlib.figure.Figure` made
  without pyplot (so it never switches a notebook's backend), which sphinx-gallery's
  matplotlib scraper does not see: this one saves each such figure, or ``Drawn``, that an
  example keeps in a variable (``drawn = ev.plot()``).
- the measured-figures list: at each build, ``docs/_generated/figures-registry.md`` is
  written from ``docs/figures.toml`` and the numbers the documents quote (the values
  ``python docs/figures.py --write`` last put there), and included by ``docs/figures.md``.
- :func:`escape_bars`: the docstrings write magnitudes as ``|e_p|`` and ``|T(jw)|``, which
  reST would read as substitutions; outside literals every bar is escaped.
- the layers table: ``docs/_generated/layers.md``, from pyproject.toml's import-linter
  contract and each layer's package docstring, included by ``docs/architecture.md``.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
import tomllib
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
GENERATED = DOCS / "_generated"


def scrape_drawn(block, block_vars, gallery_conf, **kwargs):
    """Save the figures an example's variables hold that pyplot does not manage.

    Parameters
    ----------
    block, block_vars, gallery_conf
        What sphinx-gallery passes every scraper: the code block, its variables (the
        example's globals among them) and the gallery's configuration.
    **kwargs
        Ignored (sphinx-gallery's scraper protocol).

    Returns
    -------
    str
        The reST that shows the saved images ("" when there are none).
    """
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    from hydroservo.io.plots import Drawn

    shown = block_vars.setdefault("hydroservo_drawn", [])
    new = []
    for value in list(block_vars["example_globals"].values()):
        figure = value.figure if isinstance(value, Drawn) else value
        if not isinstance(figure, Figure) or figure.canvas.manager is not None:
            continue  # not a figure, or one of pyplot's (the matplotlib scraper's)
        if any(figure is f for f in shown + new):
            continue
        new.append(figure)
    paths = []
    for figure, path in zip(new, block_vars["image_path_iterator"]):
        figure.savefig(path, dpi=100)
        paths.append(path)
        shown.append(figure)
    return figure_rst(paths, gallery_conf["src_dir"])


_LITERAL = re.compile(r"(``.*?``|`[^`]*`_?)")


def _escape_line(line: str) -> str:
    """One reST line with its bars escaped, except inside inline literals and roles."""
    parts = _LITERAL.split(line)
    # even parts are text, odd parts literals (``x``) or interpreted text (:role:`x`)
    return "".join(p if i % 2 else p.replace("|", r"\|") for i, p in enumerate(parts))


def escape_bars(app, what, name, obj, options, lines) -> None:
    """Escape the bars of a docstring (numpydoc's reST of it) where reST would read a
    substitution reference, in place: not in literal blocks (after ``::``, indented),
    doctests, or inline literals.

    Parameters
    ----------
    app, what, name, obj, options
        What Sphinx passes an ``autodoc-process-docstring`` handler.
    lines : list of str
        The docstring's lines, changed in place.
    """
    literal_indent = None  # the indentation of the paragraph that opened a literal block
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not line.strip() or indent > literal_indent:
                continue
            literal_indent = None
        stripped = line.strip()
        if stripped.startswith((">>>", "...")) or stripped.startswith("| "):
            continue  # a doctest, or a line block
        lines[i] = _escape_line(line)
        if stripped.endswith("::"):
            literal_indent = indent


def _figures_runner():
    """docs/figures.py as a module (it is a script beside these pages)."""
    spec = importlib.util.spec_from_file_location("figures_runner", DOCS / "figures.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _write(name: str, text: str) -> None:
    """Write a generated page part (only when it changed, so Sphinx rereads no more)."""
    GENERATED.mkdir(exist_ok=True)
    target = GENERATED / name
    if not target.exists() or target.read_text(encoding="utf-8") != text:
        target.write_text(text, encoding="utf-8")


def layers() -> list[list[str]]:
    """The layers of pyproject.toml's import-linter contract ``layers``, top first: each a
    list of the sibling packages (or modules) of one floor."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (contract,) = [c for c in config["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    return [[name.strip() for name in floor.split("|")] for floor in contract["layers"]]


def _summary(name: str) -> str:
    """The first paragraph of a layer's package (or module) docstring, on one line."""
    package = ROOT / "src" / "hydroservo" / name
    path = package / "__init__.py" if package.is_dir() else package.with_suffix(".py")
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    return re.sub(r":(\w+):`", r"{\1}`", first)  # reST roles as MyST writes them


def layers_table() -> str:
    """The layers as a Markdown table: floor, package, what it holds, what it imports."""
    floors = layers()
    lines = ["| floor | package | what it holds | imports |", "|---|---|---|---|"]
    for number, floor in enumerate(floors, start=1):
        below = [name for lower in floors[number:] for name in lower]
        imports = ", ".join(f"`{name}`" for name in below) or "nothing of hydroservo"
        for name in floor:
            lines.append(
                f"| {number} | {{mod}}`hydroservo.{name}` | {_summary(name)} | {imports} |"
            )
    return "\n".join(lines) + "\n"


def write_generated(app) -> None:
    """Write the generated tables the pages include (before the pages are read)."""
    _write("figures-registry.md", _figures_runner().markdown_registry())
    _write("layers.md", layers_table())


def setup(app):
    """Register the tables' writer (before the pages are read)."""
    app.connect("builder-inited", write_generated)
    app.connect("autodoc-process-docstring", escape_bars, priority=600)  # after numpydoc
    return {"parallel_read_safe": True, "parallel_write_safe": True}
