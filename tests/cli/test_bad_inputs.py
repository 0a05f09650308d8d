"""The bad-input corpus (tests/inputs/): every case exits 2 with one line, writes nothing."""

import shlex
import tomllib
from pathlib import Path

import pytest

INPUTS = Path(__file__).parents[1] / "inputs"
EXAMPLES = Path(__file__).parents[2] / "examples"


def _expectations() -> dict[str, str]:
    """Every ``expected*.toml`` of the folder, merged (one file per area of the corpus, so
    cases added side by side do not collide); a case named twice is an error."""
    merged: dict[str, str] = {}
    for path in sorted(INPUTS.glob("expected*.toml")):
        table = tomllib.loads(path.read_text(encoding="utf-8"))
        twice = set(table) & set(merged)
        assert not twice, f"{path.name} names cases again: {sorted(twice)}"
        merged.update(table)
    return merged


EXPECTED = _expectations()
TEMPLATES = {
    "design": "evaluate --design {case}",
    "machine": "evaluate --design A --machine {case}",
    "contour": "evaluate --design A --contour {case}",
    "gcode": "evaluate --design A --contour {case}",
    "index": "evaluate --design A --index {case}",
    "command": "evaluate --design B --command {case}",
    "uncertainty": "montecarlo --design B --uncertainty {case} --samples 4 --out {out}",
    "peaks": "calibrate --target {case} --out {out}",
    "circle": "circle --data {case} --radius 1 --feed 40",
    "measurement": "identify --data {case} --design A --fit TF --out {out}",
}
CASES = sorted(
    str(p.relative_to(INPUTS)) for p in INPUTS.rglob("*") if p.is_file() and p.parent != INPUTS
)


def command_line(case: str, work: Path) -> list[str]:
    path = INPUTS / case
    kind = Path(case).parts[0]
    template = path.read_text(encoding="utf-8") if kind == "args" else TEMPLATES[kind]
    words = shlex.split(template, comments=True)
    fill = {
        "case": str(path),
        "out": str(work / "out"),
        "examples": str(EXAMPLES),
        "inputs": str(INPUTS),
        "tmp": str(work),
    }
    return [w.format(**fill) for w in words]


def test_every_case_has_an_expectation():
    assert set(CASES) == set(EXPECTED), "cases and expected.toml differ"
    assert len(CASES) >= 300


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_refused_cleanly(case, cli, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    result = cli(*command_line(case, work))
    lines = result.stderr.splitlines()
    assert result.returncode == 2, result
    assert len(lines) == 1 and lines[0].startswith("error: "), result
    assert "Traceback" not in result.stderr + result.stdout
    assert EXPECTED[case] in lines[0], (EXPECTED[case], lines[0])
    assert list(work.iterdir()) == [], f"left behind: {list(work.iterdir())}"
