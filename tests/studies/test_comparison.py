"""The comparison of command shaping and controller structure (``hydroservo compare``)."""

from __future__ import annotations

import json
import math
import warnings

import pytest

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.simulation.margins import margins
from hydroservo.studies.comparison import compare, same_margins


@pytest.fixture(scope="module")
def quick():
    """The compensations only, a small budget: every row tuned and scored."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return compare("B", evals=40, anticipation=False)


@pytest.mark.slow
def test_every_row_is_scored_on_the_nominal_and_the_perturbed_machines(quick):
    labels = [r.label for r in quick.rows]
    assert labels == [
        "none",
        "FF1/FF2",
        "backlash + quadrant compensation",
        "cross-coupled control",
        "all four compensations",
    ]
    plain = hs.Simulation().run("B")
    assert quick.rows[0].index == plain.index and quick.rows[0].max_error_in == plain.max_abs_error
    for row in quick.rows:
        assert math.isfinite(row.index) and row.worst_max_error_in >= 0.0
    assert quick.best.max_error_in == min(r.max_error_in for r in quick.rows)
    # what each row tuned acts
    assert set(quick.rows[1].keys) <= {"FF1", "FF2"}
    assert set(quick.rows[3].keys) <= {"ccc_gain", "ccc_integral_per_s"}


def test_cross_coupling_keeps_the_designs_own_margins(quick):
    keep = same_margins(hs.load_design("B"), hs.load_machine())
    assert keep.gain_margin_db == 6.0 and 44.0 < keep.phase_margin_deg < 45.0
    for row in quick.rows[3:]:
        design = hs.Design(**{**hs.load_design("B").as_dict(), **row.keys})
        loops = [loop for axis in margins(design) for loop in (axis.velocity, axis.position)]
        assert min(loop.gain_margin_db for loop in loops) >= keep.gain_margin_db - 1e-6
        assert min(loop.phase_margin_deg for loop in loops) >= keep.phase_margin_deg - 1e-6


def test_result_json_markdown_and_plot(quick, tmp_path):
    data = json.loads(json.dumps(quick.to_dict()))
    assert data["best"] == quick.best.label and len(data["rows"]) == 5
    assert {"max_abs_error_in", "worst_perturbed_max_abs_error_in"} <= set(data["rows"][0])
    table = quick.markdown()
    assert table.count("\n") == 2 + len(quick.rows) and "max \\|e_p\\| (mil)" in table
    drawn = quick.plot(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 10_000 and len(drawn.axes) == 2


@pytest.mark.parametrize(
    "args, words",
    [
        (("--evals", "0"), "--evals"),
        (("--seed", "-1"), "--seed"),
        (("--machine", "nowhere.toml"), "nowhere.toml"),
        (("--design", "Z"), "Z"),
    ],
)
def test_cli_bad_input_is_one_line_and_writes_nothing(cli, tmp_path, args, words):
    run = cli("compare", *args, "--out", tmp_path / "c")
    assert run.returncode == 2 and words in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "c").exists()


@pytest.mark.slow
def test_cli_writes_the_table(cli, tmp_path):
    run = cli("compare", "--no-anticipation", "--evals", "20", "--out", tmp_path / "c")
    assert run.returncode == 0, run.stderr
    assert "best:" in run.stdout
    for name in ("comparison.md", "comparison.json", "comparison.png"):
        assert (tmp_path / "c" / name).is_file()


def test_a_designs_own_compensations_are_left_out_with_a_notice():
    given = hs.Design(**{**hs.load_design("B").as_dict(), "ccc_gain": 0.3})
    with pytest.warns(Notice, match="ccc_gain"):
        result = compare(given, evals=8, anticipation=False)
    assert result.rows[0].index == hs.Simulation().run("B").index  # 'none' is B itself
