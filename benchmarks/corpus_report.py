"""How many real G-code programs of a folder contour in XY, and how many of those run.

    python benchmarks/corpus_report.py DIR [--hal PIN=VALUE ...] [--tool-radius R]
        [--subroutine-path DIR ...] [--list]

Every ``.ngc .nc .gcode .tap .cnc .g`` file under DIR is classified, then read with
``hydroservo.load_contour`` (the options passed on). Printed: the number of programs, how
many contour in XY by the rule below, how many of those run, and the refusal reasons with
their counts (the programs that do not contour in XY are counted apart).

The rule, "contours in XY" (a static reading of the text, independent of what the reader
supports): a program contours in XY when the code a controller executes from its first
line commands feed motion (G1, G2, G3, G5, G5.1, G5.2, G6.2, G33: not rapids G0, not
probing G38.x and G31, not canned cycles) along X and along Y: at least one such move with an X
word and one with a Y word (or polar ``@``/``^`` words), an arc in the G17 plane counting
for both. The executed code is the main program (outside ``o... sub``/``endsub``
definitions) and the subroutines it calls, in the file or in ``name.ngc`` beside it (or
on --subroutine-path), transitively. So a library of subroutines nobody calls, a lathe
program (X and Z only), a probing macro and a Z-only tapping cycle do not contour in XY;
a plasma program whose feed comes from a HAL pin does.
"""

from __future__ import annotations

import argparse
import collections
import re
import sys
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.motion.gcode.interpreter import GCODE_SUFFIXES, program_lines

FEED_MOTIONS = {"1", "2", "3", "5", "5.1", "5.2", "6.2", "33"}
OTHER_MOTIONS = {"0", "31", "33.1", "38.2", "38.3", "38.4", "38.5", "73", "74", "76", "80"}
OTHER_MOTIONS |= {str(c) for c in range(81, 90)}
_G = re.compile(r"G\s*0*(\d+(?:\.\d+)?)", re.I)
_AXIS = re.compile(r"(?<![A-Z_<\[])([XY@^])\s*[-+.\d\[#]", re.I)
_SUB = re.compile(r"^(?:N\d+\s*)?O\s*(<[^>]*>|\d+)\s*(SUB|ENDSUB|CALL)\b", re.I)


def _label(text: str) -> str:
    return text.lower().replace(" ", "")


def _scan(path: Path) -> tuple[list[str], dict[str, list[str]], list[str]]:
    """The file's main-program lines, its subroutine bodies by label, and the labels
    the main program calls."""
    main: list[str] = []
    subs: dict[str, list[str]] = {}
    current = None
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return [], {}, []
    for _, line in program_lines(text):
        match = _SUB.match(line)
        if match:
            label, kw = _label(match.group(1)), match.group(2).lower()
            if kw == "sub":
                current = label
                subs[current] = []
                continue
            if kw == "endsub" and label == current:
                current = None
                continue
        (subs[current] if current else main).append(line)
    return main, subs, [_label(m.group(1)) for line in main for m in [_SUB.match(line)] if m]


def _moves_x_and_y(lines: list[str], state: dict) -> None:
    for line in lines:
        text = re.sub(r"#<[^>]*>", "#", line)  # parameter names hold X/Y letters too
        codes = [g.rstrip("0").rstrip(".") if "." in g else g for g in _G.findall(text)]
        for code in codes:
            if code in FEED_MOTIONS or code in OTHER_MOTIONS:
                state["motion"] = code
            if code in ("17", "18", "19"):
                state["plane"] = code
        if state["motion"] not in FEED_MOTIONS:
            continue
        axes = {m.group(1).upper() for m in _AXIS.finditer(text)}
        if "@" in axes or "^" in axes:
            axes |= {"X", "Y"}
        arc = state["motion"] in ("2", "3", "5", "5.1", "5.2", "6.2")
        if arc and state["plane"] == "17" and (axes or re.search(r"[IJ]\s*[-+.\d\[#]", text, re.I)):
            axes |= {"X", "Y"}
        state["axes"] |= axes & {"X", "Y"}


def contours_in_xy(path: Path, subroutine_path: list[Path]) -> bool:
    """The rule of the module docstring."""
    main, subs, calls = _scan(path)
    state = {"motion": None, "plane": "17", "axes": set()}
    _moves_x_and_y(main, state)
    seen, queue = set(), list(calls)
    while queue:
        label = queue.pop()
        if label in seen:
            continue
        seen.add(label)
        body = subs.get(label)
        if body is None and label.startswith("<"):
            name = label[1:-1] + ".ngc"
            for folder in [path.parent, *subroutine_path]:
                found = [p for p in folder.glob("*") if p.name.lower() == name]
                if found:
                    _, other, _ = _scan(found[0])
                    subs.update({k: v for k, v in other.items() if k not in subs})
                    body = subs.get(label)
                    break
        if body:
            _moves_x_and_y(body, state)
            queue += [_label(m.group(1)) for line in body for m in [_SUB.match(line)] if m]
    return state["axes"] == {"X", "Y"}


def reason_of(message: str) -> str:
    """The refusal's reason without the file, line and the word's value (for counting)."""
    reason = re.sub(r"^.*?: line \d+: ", "", message)
    if reason == message:
        reason = message.split(": ", 1)[-1]
    word = re.match(r"word '([GM]\s*[\d.]+|[A-Za-z@^]+)[^']*': ", reason, re.I)
    head = ""
    if word:
        head, reason = word.group(1).upper() + ": ", reason[word.end() :]
    return head + re.sub(r"(?<![A-Za-z\d.])\d+(\.\d+)?", "N", reason)[:150]


def count(folder: Path, hal=None, tool_radius=None, subroutine_path=()) -> dict:
    """Read every program of ``folder``: ``files``, the programs that contour in XY
    (``xy``), those of them that run (``ran``), the refusals of those by reason
    (``refused``), the others' outcomes (``others``) and each refusal (``listing``)."""
    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in GCODE_SUFFIXES)
    xy, ran, refused, others = [], [], collections.Counter(), collections.Counter()
    listing = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for path in files:
            in_xy = contours_in_xy(path, list(subroutine_path))
            xy += [path] * in_xy
            try:
                hs.load_contour(
                    path,
                    tool_radius=tool_radius,
                    hal=hal or None,
                    subroutine_path=list(subroutine_path) or None,
                )
                outcome = None
            except hs.InputError as exc:
                outcome = str(exc)
            except Exception as exc:  # a crash is a bug: counted and shown, never hidden
                outcome = f"CRASH {type(exc).__name__}: {exc}"
            if outcome is None:
                ran += [path] * in_xy
                if not in_xy:
                    others["runs (contours in X or Y alone, or Z)"] += 1
                continue
            (refused if in_xy else others)[reason_of(outcome)] += 1
            listing.append(("XY " if in_xy else "-- ") + outcome)
    return {
        "files": files,
        "xy": xy,
        "ran": ran,
        "refused": refused,
        "others": others,
        "listing": listing,
    }


def figures(folder: str = "tests/data/corpus") -> dict[str, float]:
    """The README's corpus row of ``folder`` (relative to the repository): programs,
    those that contour in XY, those of them that run, and that share (%)."""
    found = count(Path(__file__).resolve().parents[1] / folder)
    xy, ran = len(found["xy"]), len(found["ran"])
    return {
        "programs": len(found["files"]),
        "xy": xy,
        "ran": ran,
        "share_pct": 100.0 * ran / xy if xy else 0.0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("--hal", action="append", default=[], metavar="PIN=VALUE")
    parser.add_argument("--tool-radius", type=float, default=None, metavar="IN")
    parser.add_argument("--subroutine-path", action="append", default=[], type=Path)
    parser.add_argument("--list", action="store_true", help="print each refusal")
    args = parser.parse_args(argv)
    hal = {}
    for item in args.hal:
        pin, _, value = item.partition("=")
        hal[pin] = float(value)
    found = count(args.folder, hal, args.tool_radius, args.subroutine_path)
    files, xy, ran = found["files"], found["xy"], found["ran"]
    share = 100.0 * len(ran) / len(xy) if xy else 0.0
    print(f"programs: {len(files)}")
    print(f"contour in XY: {len(xy)}")
    print(f"of those run: {len(ran)} ({share:.1f} %)")
    print(f"of those refused: {len(xy) - len(ran)}")
    for reason, n in found["refused"].most_common():
        print(f"  {n:4d}  {reason}")
    print(f"not contouring in XY: {len(files) - len(xy)}")
    for reason, n in found["others"].most_common():
        print(f"  {n:4d}  {reason}")
    if args.list:
        print("\n".join(found["listing"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
