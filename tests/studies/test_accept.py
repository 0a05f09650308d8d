"""``accept`` on synthetic measured tests with known faults (tests/accept_files.py): the
radius and feed found from the data, pass/fail following the tolerance file (a test just
inside and just outside each limit decides both ways), the verdict, the JSON's keys and
units, several tests, the trends against earlier reports, and the PDF rendered."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from accept_files import write_test
from hydroservo.io.units import report_units
from hydroservo.studies.accept import accept, load_conditions, load_tolerances
from hydroservo.studies.accept import verdict as judging
from hydroservo.studies.accept.report_html import html_report
from hydroservo.studies.accept.tolerances import DIAGNOSIS_UNITS, FIGURES

FAULTS = {
    "backlash_um": (5.0, 3.0),
    "lag_ms": (0.3, 0.0),
    "scale_ppm": (200.0, 0.0),
    "squareness_urad": 20.0,
    "noise_um": 0.05,
}
CONDITIONS = """
machine = "{machine}"
plane = "XY"
date = {date}
operator = "tester"
"""


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    folder = tmp_path_factory.mktemp("accept")
    paths = write_test(folder, **FAULTS)
    with report_units("mm"):
        return paths, accept(paths, units="mm", fix=False)


def _tolerances(path, figures: dict, diagnosis: dict, feed=1000.0):
    """A tolerance file of one class: the figures' limits (um) at ``feed`` (mm/min) and
    the diagnoses' (in their units)."""
    lines = ['source = "test"', "[classes.c]", "[[classes.c.feeds]]", f"feed_mm_per_min = {feed}"]
    lines += [f"{name}_um = {value!r}" for name, value in figures.items()]
    lines.append("[classes.c.diagnosis]")
    for name, value in diagnosis.items():
        unit = "um" if DIAGNOSIS_UNITS[name] == "in" else DIAGNOSIS_UNITS[name]
        lines.append(f"{name}_{unit} = {value!r}")
    path.write_text("\n".join(lines) + "\n")
    return load_tolerances(path)


def test_radius_and_feed_are_found_from_the_data(measured):
    paths, found = measured
    (test,) = found.tests
    assert test.result.radius_in == pytest.approx(50.0 / 25.4)
    assert test.result.feed_in_per_min == pytest.approx(1000.0 / 25.4)
    assert test.name == "R50mm_F1000mm_per_min"
    with report_units("mm"):
        given = accept(
            paths, units="mm", radius_in=50.1 / 25.4, feed_in_per_min=900 / 25.4, fix=False
        )
    assert given.tests[0].result.radius_in == pytest.approx(50.1 / 25.4)
    assert given.tests[0].result.feed_in_per_min == pytest.approx(900 / 25.4)


def test_the_diagnosis_finds_the_injected_faults(measured):
    _, found = measured
    d = found.tests[0].diagnosis
    assert d["backlash"]["per_axis"]["x"] * 25400 == pytest.approx(5.0, abs=0.2)
    assert d["backlash"]["per_axis"]["y"] * 25400 == pytest.approx(3.0, abs=0.2)
    assert d["servo_mismatch"]["value"] == pytest.approx(0.3, rel=0.05)
    assert d["squareness"]["value"] == pytest.approx(20.0, rel=0.05)
    assert d["scale_mismatch"]["value"] == pytest.approx(200.0, rel=0.05)
    shares = [c["percent"] for c in found.tests[0].contributions.values()]
    assert sum(shares) == pytest.approx(100.0)
    assert shares == sorted(shares, reverse=True)
    assert next(iter(found.tests[0].contributions)) == "scale_mismatch"  # 10 um p-v, the largest


@pytest.mark.parametrize("figure", FIGURES)
def test_each_figure_passes_just_inside_its_limit_and_fails_just_outside(
    measured, tmp_path, figure
):
    _, found = measured
    result = found.tests[0].result
    values = judging.figure_values(result)
    judged = [n for n, f in judging.FIGURE_NAMES.items() if f == figure]
    largest_um = max(values[n] for n in judged) * 25400
    for factor, expected in ((1.001, True), (0.999, False)):
        tol = _tolerances(tmp_path / "t.toml", {figure: largest_um * factor}, {})
        _, row, _ = tol.limits(None, result.feed_in_per_min)
        figures = judging.judged_figures(result, row)
        assert {figures[n]["pass"] for n in judged if values[n] * 25400 >= largest_um} == {expected}
        assert all(figures[n]["pass"] is None for n in figures if n not in judged)
        verdict = judging.verdict([{"name": "t", "figures": figures, "diagnosis": {}}])
        assert verdict["result"] == ("PASS" if expected else "FAIL")


@pytest.mark.parametrize(
    "name",
    [
        "backlash",
        "reversal_spikes",
        "cyclic_error",
        "servo_mismatch",
        "squareness",
        "scale_mismatch",
    ],
)
def test_each_diagnosis_passes_just_inside_its_limit_and_fails_just_outside(
    measured, tmp_path, name
):
    _, found = measured
    test = found.tests[0]
    value = abs(test.diagnosis[name]["value"])
    shown = value * 25400 if DIAGNOSIS_UNITS[name] == "in" else value
    for factor, expected in ((1.001, True), (0.999, False)):
        limit = max(shown * factor, 0.0)
        if limit == 0.0 and not expected:
            continue  # a zero value cannot be outside a limit
        tol = _tolerances(tmp_path / "t.toml", {}, {name: limit})
        _, _, limits = tol.limits(None, test.result.feed_in_per_min)
        judged = judging.judged_diagnosis(test.diagnosis, limits)
        assert judged[name]["pass"] is expected
        assert all(judged[n]["pass"] is None for n in judged if n != name)


def test_a_feed_is_judged_by_its_nearest_row(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text(
        'source = "s"\n[classes.a]\n'
        "[[classes.a.feeds]]\nfeed_mm_per_min = 1000\nG_b_um = 10\n"
        "[[classes.a.feeds]]\nfeed_mm_per_min = 3000\nG_b_um = 20\n"
    )
    tol = load_tolerances(path)
    for feed_mm, limit_um in ((800, 10), (1500, 10), (2000, 20), (5000, 20)):
        _, row, _ = tol.limits(None, feed_mm / 25.4)
        assert row.G_b_in * 25400 == pytest.approx(limit_um)


@pytest.fixture(scope="module")
def written(measured, tmp_path_factory):
    """The measured test with conditions, its reports written (accept.json, report.html,
    report.pdf)."""
    paths, _ = measured
    folder = tmp_path_factory.mktemp("written")
    conditions = folder / "c.toml"
    conditions.write_text(CONDITIONS.format(machine="m1", date="2026-01-05"))
    with report_units("mm"):
        found = accept(paths, units="mm", conditions=load_conditions(conditions))
        paths = found.write(folder / "out")
    return found, paths


@pytest.mark.slow
def test_the_json_has_its_keys_with_units_and_the_reports_are_written(written):
    found, written = written
    folder = written[0].parent
    assert sorted(p.name for p in written) == ["accept.json", "report.html", "report.pdf"]
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in written)
    data = json.loads((folder / "accept.json").read_text())
    for key in ("figures", "diagnosis", "contributions", "verdict", "conditions"):
        assert key in data
    test = data["figures"]["R50mm_F1000mm_per_min"]
    assert test["G_b"]["value_um"] == pytest.approx(found.tests[0].result.figures["G_b"] * 25400)
    assert data["diagnosis"]["R50mm_F1000mm_per_min"]["squareness"]["unit"] == "urad"
    assert "value_ms" in data["diagnosis"]["R50mm_F1000mm_per_min"]["servo_mismatch"]
    shares = data["contributions"]["R50mm_F1000mm_per_min"]
    assert sum(c["percent"] for c in shares.values()) == pytest.approx(100.0)
    assert data["conditions"]["machine"] == "m1"
    assert data["conditions"]["tests"][0]["radius_mm"] == pytest.approx(50.0)
    assert data["verdict"]["result"] == "NOT JUDGED"
    html = (folder / "report.html").read_text()
    assert "http://" not in html and "https://" not in html  # self-contained
    assert html.count("data:image/png;base64,") == 3  # polar, contributions, the fix's
    # the predicted fix: each servo fault's settings and G_b, the mechanical corrections
    fix = data["fixes"]["R50mm_F1000mm_per_min"]
    rows = {(r["fault"], r["setting"]): r for r in fix["rows"]}
    assert {"servo_mismatch", "backlash"} <= {r["fault"] for r in fix["rows"]}
    assert rows["servo_mismatch", "x.Kv"]["unit"] == "1/s"  # x lags: its gain raised
    joints = [rows["backlash", f"[JOINT_{k}] BACKLASH"] for k in (0, 1)]
    assert joints[0]["unit"] == "mm" and rows["backlash", "backlash_m"]["unit"] == "m"
    # each joint its own step (5 and 3 um injected), the tool's key their mean, in m
    assert joints[0]["value"] - joints[1]["value"] == pytest.approx(0.002, abs=0.0002)
    mean_mm = 0.5 * (joints[0]["value"] + joints[1]["value"])
    assert mean_mm == pytest.approx(rows["backlash", "backlash_m"]["value"] * 1e3, rel=1e-6)
    for r in fix["rows"]:
        if r["kind"] == "servo":
            assert r["G_b_after_um"] < r["G_b_before_um"]
    assert rows["squareness", "compensation"]["kind"] == "mechanical"
    assert rows["squareness", "compensation"]["value"] == pytest.approx(-20.0, rel=0.05)
    assert rows["scale_mismatch", "x_compensation"]["value"] == pytest.approx(-200.0, rel=0.05)
    assert fix["G_b_predicted_um"] < fix["G_b_simulated_um"]  # on the identified machine
    section = html[html.index('<section id="fixes">') :]
    assert section.count('<img class="fix"') == 1 and '<table class="fixes">' in section


def test_several_feeds_are_several_tests_each_judged_by_its_row(tmp_path):
    paths = write_test(tmp_path, "slow", **FAULTS) + write_test(
        tmp_path, "fast", feed_mm_per_min=3000.0, **FAULTS
    )
    tol = tmp_path / "t.toml"
    tol.write_text(
        'source = "s"\n[classes.a]\n'
        "[[classes.a.feeds]]\nfeed_mm_per_min = 1000\nH_um = 100\n"
        "[[classes.a.feeds]]\nfeed_mm_per_min = 3000\nH_um = 0.1\n"
    )
    with report_units("mm"):
        found = accept(paths, units="mm", tolerances=load_tolerances(tol), fix=False)
    by_name = {t.name: t for t in found.tests}
    assert set(by_name) == {"R50mm_F1000mm_per_min", "R50mm_F3000mm_per_min"}
    assert by_name["R50mm_F1000mm_per_min"].figures["H"]["pass"] is True
    assert by_name["R50mm_F3000mm_per_min"].figures["H"]["pass"] is False
    assert found.verdict["failed"] == ["R50mm_F3000mm_per_min: H"]
    # the servo mismatch's ellipse grows with the feed, the scale mismatch's does not
    g = {n: t.diagnosis["servo_mismatch"]["value"] for n, t in by_name.items()}
    assert g["R50mm_F3000mm_per_min"] == pytest.approx(g["R50mm_F1000mm_per_min"], rel=0.05)


def _earlier(folder, paths, conditions) -> None:
    """An earlier report's accept.json (what --history reads)."""
    folder.mkdir(parents=True)
    with report_units("mm"):
        found = accept(paths, units="mm", conditions=load_conditions(conditions), fix=False)
        data = found.to_dict()
    (folder / "accept.json").write_text(json.dumps(data))


@pytest.mark.slow  # over a second of the fast suite
def test_history_gives_the_change_in_each_figure(tmp_path):
    conditions = tmp_path / "c.toml"
    history = tmp_path / "history"
    for k, (date, backlash) in enumerate((("2026-01-01", 2.0), ("2026-06-01", 4.0))):
        conditions.write_text(CONDITIONS.format(machine="m1", date=date))
        paths = write_test(tmp_path / f"run{k}", backlash_um=(backlash, backlash), noise_um=0.05)
        _earlier(history / date, paths, conditions)
    conditions.write_text(CONDITIONS.format(machine="other", date="2026-03-01"))
    _earlier(history / "x", paths, conditions)
    conditions.write_text(CONDITIONS.format(machine="m1", date="2026-12-01"))
    paths = write_test(tmp_path / "now", backlash_um=(8.0, 8.0), noise_um=0.05)
    with report_units("mm"):
        found = accept(
            paths, units="mm", conditions=load_conditions(conditions), history=history, fix=False
        )
    (trend,) = found.history
    assert [r["date"] for r in trend["reports"]] == ["2026-01-01", "2026-06-01"]  # not "other"
    now = found.tests[0].figures["G_b"]["value_in"] * 25400
    last = trend["reports"][-1]["G_b_um"]
    assert trend["change_since_last"]["G_b_um"] == pytest.approx(now - last)
    assert trend["change_since_first"]["G_b_um"] == pytest.approx(
        now - trend["reports"][0]["G_b_um"]
    )
    assert trend["change_since_last"]["G_b_um"] > 0  # more backlash, a larger G_b


@pytest.mark.slow  # over a second of the fast suite
def test_the_trends_and_the_fixes_given_are_listed_in_the_report(measured):
    _, found = measured
    trend = {
        "test": found.tests[0].name,
        "reports": [{"date": "2026-01-01", "file": "a/accept.json", "G_b_um": 1.0}],
        "now": {"G_b_um": 3.0},
        "change_since_last": {"G_b_um": 2.0},
        "change_since_first": {"G_b_um": 2.0},
    }
    row = {
        "fault": "backlash",
        "kind": "servo",
        "setting": "[JOINT_0] BACKLASH",
        "value": 0.005,
        "unit": "mm",
        "G_b_before_um": 9.0,
        "G_b_after_um": 4.0,
        "note": "LinuxCNC INI",
    }
    fix = {
        "note": "based on m",
        "machine": "m",
        "G_b_measured_um": 10.0,
        "G_b_simulated_um": 9.0,
        "G_b_predicted_um": 4.0,
        "rows": [row],
    }
    fixes = {found.tests[0].name: fix}
    with report_units("mm"):
        given = replace(found, fixes=fixes, history=[trend], machine_file="examples/worn.toml")
        html, data = html_report(given), given.to_dict()
    assert data["fixes"] == fixes
    assert data["conditions"]["machine_file"] == "examples/worn.toml"
    section = html[html.index('<section id="fixes">') :]
    assert "<td>[JOINT_0] BACKLASH</td>" in section and "<td>LinuxCNC INI</td>" in section
    assert '<td class="num">9</td><td class="num">4</td>' in section  # G_b before, after
    assert "predicted after the servo fixes 4 um" in section
    assert "No fix predicted" in html_report(found)
    history = html[html.index("Trends: earlier reports of this machine") :]
    assert '<td>change since last</td><td class="num">+2</td>' in history


def test_cross_talk_over_a_tenth_of_the_largest_is_flagged_in_the_report(measured):
    _, found = measured
    (test,) = found.tests
    # the injected backlash of one axis has the servo mismatch's sin 2 theta in it
    assert "servo_mismatch" in test.contributions["backlash"]["cross_talk"]
    with report_units("mm"):
        html, data = html_report(found), found.to_dict()
    shares = data["contributions"][test.name]
    flagged = {n for n, c in shares.items() if c["cross_talk_with"]}
    assert {"backlash", "servo_mismatch"} <= flagged
    assert all(
        n in shares[other]["cross_talk_with"]
        for n in flagged
        for other in shares[n]["cross_talk_with"]
    )
    table = html[html.index('<table class="contributions">') :]
    table = table[: table.index("</table>")]
    for name in flagged:
        row = table[table.index(f"<tr><td>{name.replace('_', ' ')}</td>") :]
        row = row[: row.index("</tr>")]
        others = ", ".join(o.replace("_", " ") for o in shares[name]["cross_talk_with"])
        assert row.endswith(f"<td>{others}</td>"), row
    unflagged = [n for n in shares if n not in flagged]
    assert unflagged and all(
        table[table.index(f"<tr><td>{n.replace('_', ' ')}</td>") :]
        .split("</tr>")[0]
        .endswith("<td>-</td>")
        for n in unflagged
    )


def test_a_machine_the_fix_cannot_simulate_is_said_in_one_line(measured, tmp_path):
    from drive_combinations import machine_file

    paths, _ = measured
    pid = machine_file(tmp_path, "ballscrew", "pid")  # its lag is not one key
    with report_units("mm"):
        found = accept(paths, units="mm", machine_file=pid)
        html, data = html_report(found), found.to_dict()
    (test,) = found.tests
    entry = data["fixes"][test.name]
    assert test.fix is None and entry["rows"] == [] and entry["machine"] is None
    assert entry["note"].startswith("no predicted fix: machine ballscrew_pid: controller pid")
    assert f"--machine {pid}" in entry["note"] and "\n" not in entry["note"]
    assert found.summary()[-1] == entry["note"]
    section = html[html.index('<section id="fixes">') :]
    assert 'class="note fix-note"' in section and "no single position-loop gain" in section
    assert '<img class="fix"' not in section


def test_an_inch_report_keys_its_values_in_mils(measured, tmp_path):
    paths, _ = measured
    with report_units("in"):
        found = accept(paths, units="in", fix=False)
        data = found.to_dict()
    entry = data["figures"][found.tests[0].name]["G_b"]
    assert entry["value_mils"] == pytest.approx(found.tests[0].result.figures["G_b"] * 1e3)
    # R and F found from a file in mm are rounded in mm, then shown in inches
    assert found.tests[0].name == "R1.9685in_F39.3701in_per_min"


@pytest.mark.slow
def test_the_pdf_renders(written, tmp_path):
    pdfium = pytest.importorskip("pypdfium2")
    _, paths = written
    (pdf,) = [p for p in paths if p.suffix == ".pdf"]
    document = pdfium.PdfDocument(str(pdf))
    # first page, polar plot, tables, contributions, trends and fix, the fix's polar plots
    assert len(document) == 6
    for k in range(len(document)):
        image = document[k].render(scale=1).to_pil()
        image.save(tmp_path / f"page{k + 1}.png")
        assert (np.asarray(image.convert("L")) < 128).any(), f"page {k + 1} is blank"
