"""Recompute the figures that README.md and the pages of docs/ quote, and compare them.

Every measured number in the documents is registered in ``docs/figures.toml``: a figure
names the function that measures it (in ``benchmarks/`` or ``docs/measured/``), how long
it takes (``run``: ``quick`` runs in the test suite, ``slow`` in CI's second step,
``demand`` only when asked for) and the passages of the documents that quote it. A passage
is the document's own text, with ``{=name}`` where a measured value stands; it must occur
exactly once in its file. A quoted number agrees with its value when it equals the value
rounded to the digits the document shows, or lies within the figure's relative tolerance
``rtol`` (for figures that vary from machine to machine; 0 unless given; a number, or a
table of value-name patterns such as ``{"l-bfgs-b.*" = 0.5}``). Timings (``timing =
true``, or the value-name patterns of ``timings``) are recomputed and shown, never
compared: they depend on the machine and its load.

Run:
    python docs/figures.py                  # the quick figures
    python docs/figures.py --run slow       # quick and slow; --run demand: all of them
    python docs/figures.py designs circle   # these figures, whatever their run
    python docs/figures.py --list           # the registry
    python docs/figures.py --passages       # every passage found once? (nothing run)
    python docs/figures.py --write NAME     # put NAME's recomputed values into the documents
    python docs/figures.py NAME --save v.json      # keep the values measured, and later
    python docs/figures.py --values v.json --write # compare or write them without rerunning
    python docs/figures.py --markdown FILE  # the registry as the docs' page lists it
Exit status 1 when a quoted number disagrees with its recomputed value.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
import math
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REGISTRY = ROOT / "docs" / "figures.toml"
RUNS = ("quick", "slow", "demand")

# A number as the documents write it: sign (ASCII or U+2212), thousands commas, decimals,
# exponent.
NUMBER = r"[-+\u2212]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:e[-+]?\d+)?"
PLACEHOLDER = re.compile(r"\{=([A-Za-z0-9_.-]+)\}")


@dataclass(frozen=True)
class Quote:
    """One number of a document, matched by a passage, and the value it stands for."""

    figure: str
    name: str
    file: str
    line: int
    text: str  # the number as written
    start: int  # its offset in the file
    end: int

    @property
    def number(self) -> float:
        return parse_number(self.text)


@dataclass
class Figure:
    """One registry entry."""

    name: str
    source: str
    run: str
    passages: list[tuple[str, str]]
    rtol: dict[str, float] = field(default_factory=dict)  # value-name pattern -> rtol
    timings: tuple[str, ...] = ()  # value-name patterns that are timings
    arguments: dict = field(default_factory=dict)
    description: str = ""

    @property
    def timing(self) -> bool:
        """Whether every value is a timing."""
        return "*" in self.timings

    def is_timing(self, name: str) -> bool:
        return any(fnmatch.fnmatchcase(name, p) for p in self.timings)

    def tolerance(self, name: str) -> float:
        """The relative tolerance of one value (its first matching pattern; else 0)."""
        for pattern, rtol in self.rtol.items():
            if fnmatch.fnmatchcase(name, pattern):
                return rtol
        return 0.0

    def names(self) -> list[str]:
        """The value names its passages quote, in order, without repeats."""
        seen: list[str] = []
        for _, passage in self.passages:
            for name in PLACEHOLDER.findall(passage):
                if name not in seen:
                    seen.append(name)
        return seen

    @property
    def command(self) -> str | None:
        """The shell command that measures a figure no function returns (a source
        ``"command: ..."``: timings printed by a test or a server), else None."""
        head, _, rest = self.source.partition(":")
        return rest.strip() if head == "command" else None

    def measure(self) -> dict[str, float]:
        """Run the figure's source; its dict of values (names as in the passages). A
        ``command:`` source is not run here: it gives no values."""
        if self.command is not None:
            return {}
        path, _, function = self.source.partition(":")
        spec = importlib.util.spec_from_file_location(
            f"_figure_source_{Path(path).stem}", ROOT / path
        )
        module = importlib.util.module_from_spec(spec)
        sys.path.insert(0, str((ROOT / path).parent))
        try:
            spec.loader.exec_module(module)
        finally:
            sys.path.pop(0)
        return getattr(module, function)(**self.arguments)


def parse_number(text: str) -> float:
    """A document's number as a float (``1,020`` -> 1020.0, ``−3.9`` -> -3.9)."""
    return float(text.replace(",", "").replace("\u2212", "-"))


def half_unit(text: str) -> float:
    """Half a unit of the last digit written: the rounding a quoted number carries."""
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals) * 10.0 ** int(exponent or 0)


def format_like(value: float, text: str) -> str:
    """``value`` written the way ``text`` is (decimals, exponent, commas, sign)."""
    mantissa, e, _ = text.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    minus = "\u2212" if text.startswith("\u2212") else "-"
    plus = "+" if text.startswith("+") else ""
    if e:
        out = f"{value:{plus}.{decimals}e}"
        head, _, power = out.partition("e")
        out = f"{head}e{int(power)}"
    else:
        out = f"{value:{plus}{',' if ',' in text else ''}.{decimals}f}"
    return out.replace("-", minus, 1) if out.startswith("-") else out


def load_registry(path: Path = REGISTRY) -> list[Figure]:
    """The figures of ``docs/figures.toml``, in file order."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    figures = []
    for name, entry in data.items():
        run = entry.get("run", "quick")
        if run not in RUNS:
            raise ValueError(f"{path.name}: figure {name!r}: run must be one of {RUNS}")
        passages = []
        for item in entry.get("passages", []):
            file, text = item
            passages.append((file, text))
        rtol = entry.get("rtol", {})
        timings = entry.get("timings", [])
        figures.append(
            Figure(
                name=name,
                source=entry["source"],
                run=run,
                passages=passages,
                rtol={"*": float(rtol)} if isinstance(rtol, int | float) else dict(rtol),
                timings=("*",) if entry.get("timing", False) else tuple(timings),
                arguments=dict(entry.get("arguments", {})),
                description=entry.get("description", ""),
            )
        )
    return figures


def _passage_regex(passage: str) -> re.Pattern:
    """The passage as a regular expression: its text literally (any run of white space
    matching any other, so that a passage may cross the document's line breaks), a number
    group at each placeholder."""
    parts, names, last = [], [], 0
    for m in PLACEHOLDER.finditer(passage):
        parts.append(_literal(passage[last : m.start()]))
        parts.append(f"({NUMBER})")
        names.append(m.group(1))
        last = m.end()
    parts.append(_literal(passage[last:]))
    return re.compile("".join(parts)), names


def _literal(text: str) -> str:
    return r"\s+".join(re.escape(chunk) for chunk in re.split(r"\s+", text))


def find_quotes(figure: Figure, root: Path = ROOT) -> tuple[list[Quote], list[str]]:
    """Every number the figure's passages match, and the problems (a passage found not
    once but zero or several times)."""
    quotes, problems = [], []
    texts: dict[str, str] = {}
    for file, passage in figure.passages:
        text = texts.setdefault(file, (root / file).read_text(encoding="utf-8"))
        regex, names = _passage_regex(passage)
        found = list(regex.finditer(text))
        if len(found) != 1:
            problems.append(
                f"{figure.name}: passage found {len(found)} times in {file} (want once): "
                f"{passage[:80]!r}"
            )
            continue
        m = found[0]
        for i, name in enumerate(names, start=1):
            line = text.count("\n", 0, m.start(i)) + 1
            quotes.append(Quote(figure.name, name, file, line, m.group(i), m.start(i), m.end(i)))
    return quotes, problems


def agrees(quoted: str, value: float, rtol: float) -> bool:
    """The quoted number is the value rounded to its digits, or within rtol of it."""
    if not math.isfinite(value):
        return False
    q = parse_number(quoted)
    slack = max(half_unit(quoted) * (1 + 1e-9), rtol * abs(value))
    return abs(q - value) <= slack


@dataclass
class Check:
    """A figure's quotes against its recomputed values."""

    figure: Figure
    values: dict[str, float]
    quotes: list[Quote]
    problems: list[str]

    def disagreements(self) -> list[str]:
        out = list(self.problems)
        for q in self.quotes:
            rtol = self.figure.tolerance(q.name)
            if self.figure.is_timing(q.name):
                continue
            if q.name not in self.values:
                out.append(f"{q.file}:{q.line}: {self.figure.name}.{q.name} not measured")
            elif not agrees(q.text, self.values[q.name], rtol):
                out.append(
                    f"{q.file}:{q.line}: {self.figure.name}.{q.name} is {q.text} in the "
                    f"document, {self.values[q.name]:.6g} recomputed"
                    + (f" (rtol {rtol:g})" if rtol else "")
                )
        return out


def check(figure: Figure, root: Path = ROOT, values: dict | None = None) -> Check:
    """Recompute one figure (or take ``values`` measured before) and compare its quotes."""
    quotes, problems = find_quotes(figure, root)
    values = figure.measure() if values is None else values
    missing = [n for n in figure.names() if n not in values and not figure.is_timing(n)]
    problems += [f"{figure.name}: the source gives no value {n!r}" for n in missing]
    return Check(figure, values, quotes, problems)


def write(result: Check, root: Path = ROOT) -> int:
    """Replace each quote that disagrees by its recomputed value, written like the
    quote; the number of numbers replaced."""
    changes: dict[str, list[tuple[int, int, str]]] = {}
    for q in result.quotes:
        value = result.values.get(q.name)
        if value is None or result.figure.is_timing(q.name):
            continue
        if agrees(q.text, value, result.figure.tolerance(q.name)):
            continue
        changes.setdefault(q.file, []).append((q.start, q.end, format_like(value, q.text)))
    for file, edits in changes.items():
        path = root / file
        text = path.read_text(encoding="utf-8")
        for start, end, new in sorted(edits, reverse=True):
            text = text[:start] + new + text[end:]
        path.write_text(text, encoding="utf-8")
    return sum(len(e) for e in changes.values())


def selected(figures: list[Figure], names: list[str], run: str) -> list[Figure]:
    """The named figures, or every figure up to the run level."""
    if names:
        unknown = set(names) - {f.name for f in figures}
        if unknown:
            raise SystemExit(f"error: no figure {sorted(unknown)} in {REGISTRY.name}")
        return [f for f in figures if f.name in names]
    level = RUNS.index(run)
    return [f for f in figures if RUNS.index(f.run) <= level]


RUN_SAYS = {
    "quick": "at every test run",
    "slow": "in CI's slow step",
    "demand": "by hand (on demand)",
}


def _page(file: str) -> str:
    """A document of the registry as a link of the documentation's pages."""
    if not file.startswith("docs/"):
        return file
    docname = file.removeprefix("docs/").removesuffix(".md")
    return f"{{doc}}`/{docname}`"


def markdown_registry(figures: list[Figure] | None = None, root: Path = ROOT) -> str:
    """The registry as Markdown (a MyST definition list): each figure, what measures it,
    when it is recomputed, the pages that quote it and the numbers they quote (the values
    ``--write`` last put there; timings marked)."""
    figures = load_registry() if figures is None else figures
    lines = []
    for figure in figures:
        quotes, _ = find_quotes(figure, root)
        values, pages = [], []
        for q in quotes:
            mark = " (timing)" if figure.is_timing(q.name) else ""
            value = f"`{q.name}` {q.text}{mark}"
            if value not in values:
                values.append(value)
            if _page(q.file) not in pages:
                pages.append(_page(q.file))
        source = figure.command or figure.source
        lines += [
            f"`{figure.name}`",
            f": measured by `{source}`, recomputed {RUN_SAYS[figure.run]}; quoted in "
            f"{', '.join(pages)}.",
            "",
            f"  {' · '.join(values)}",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="figures to recompute (default: by --run)")
    parser.add_argument("--run", choices=RUNS, default="quick")
    parser.add_argument("--list", action="store_true", help="list the registry and stop")
    parser.add_argument("--write", action="store_true", help="update the documents")
    parser.add_argument(
        "--passages", action="store_true", help="only check that every passage is found"
    )
    parser.add_argument("--save", type=Path, help="also write the values measured (JSON)")
    parser.add_argument(
        "--values", type=Path, help="compare (or --write) values saved by --save, not run"
    )
    parser.add_argument(
        "--markdown", type=Path, help="write the registry as Markdown (the docs' list) and stop"
    )
    args = parser.parse_args(argv)
    figures = load_registry()
    if args.markdown:
        args.markdown.write_text(markdown_registry(figures), encoding="utf-8")
        return 0
    if args.passages:
        problems = [p for f in figures for p in find_quotes(f)[1]]
        print("\n".join(problems) or f"every passage of {len(figures)} figures found once")
        return 1 if problems else 0
    if args.list:
        for f in figures:
            kind = "timings" if f.timing else ""
            print(f"{f.name:24s} {f.run:7s} {kind:8s} {f.source}  {len(f.names())} values")
        return 0
    failed = 0
    saved = json.loads(args.values.read_text()) if args.values else {}
    measured: dict[str, dict] = {}
    names = args.names or (list(saved) if args.values else [])
    for figure in selected(figures, names, args.run):
        if args.values and figure.name not in saved:
            continue
        result = check(figure, values=saved.get(figure.name))
        measured[figure.name] = result.values
        if args.save:
            args.save.write_text(json.dumps(measured, indent=1))
        bad = result.disagreements()
        status = "timing" if figure.timing else ("ok" if not bad else "DIFFERS")
        print(f"{figure.name}: {status} ({len(result.quotes)} numbers, {figure.source})")
        if figure.command:
            print(f"    measured by running: {figure.command}")
        for q in result.quotes:
            value = result.values.get(q.name, float("nan"))
            mark = " (timing)" if figure.is_timing(q.name) else ""
            print(f"    {q.name:32s} {q.text:>12s}  {value:.6g}{mark}   {q.file}:{q.line}")
        for line in bad:
            print(f"  {line}")
        if figure.command:
            continue
        if args.write and not figure.timing:
            print(f"  {write(result)} numbers written")
        elif bad and not figure.timing:
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
