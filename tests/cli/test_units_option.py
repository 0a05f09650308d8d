"""``--units mm|in`` on the commands: the units of a command's inputs and of its reports
alike. In mm every JSON length key is renamed ``_mm`` (``_mils`` too) and its number is
the inch report's times 25.4 (a mil's times 0.0254); the inch keys stay the default; a
G21 program reports in mm by default; a bad value is refused in one line, exit 2."""

import json
from pathlib import Path

import pytest

import hydroservo as hs

EXAMPLES = Path(__file__).parents[2] / "examples"
LIMITS = str(EXAMPLES / "machine-limits.toml")
MM = 25.4


def _json(cli, *args) -> dict:
    result = cli(*args, "--json")
    assert result.returncode == 0, result
    return json.loads(result.stdout)


def _pairs(inch, mm, path="") -> list[tuple[str, float, float]]:
    """(key path, inch number, mm number) of every number of two reports, walked side by
    side: the mm report's key for an inch one is renamed, in the same place."""
    if isinstance(inch, dict):
        assert len(inch) == len(mm), path
        out = []
        for (ki, vi), (km, vm) in zip(inch.items(), mm.items()):
            out += _pairs(vi, vm, f"{path}.{ki}|{km}")
        return out
    if isinstance(inch, list):
        assert len(inch) == len(mm), path
        return [p for k, (a, b) in enumerate(zip(inch, mm)) for p in _pairs(a, b, f"{path}[{k}]")]
    if isinstance(inch, (int, float)) and not isinstance(inch, bool):
        return [(path, float(inch), float(mm))]
    return []


INCH_SUFFIXES = ("_in", "_in_per_s", "_in_per_s2", "_in_per_s3", "_in_per_min")
MM_SUFFIXES = ("_mm", "_mm_per_s", "_mm_per_s2", "_mm_per_s3", "_mm_per_min")


def _factor(inch_key: str) -> float:
    if inch_key.endswith(("_mils", "_mil")) or inch_key == "mils":
        return MM / 1e3
    return MM if inch_key.endswith(INCH_SUFFIXES) or inch_key == "in" else 1.0


def _check_mm_report(inch: dict, mm: dict, rel: float = 1e-9) -> int:
    """Every number under an inch key (itself, or in its table or list) is 25.4 times (a
    mil one 0.0254 times) in mm under the key renamed _mm; every other number and key is
    the same. Returns how many numbers were lengths."""
    lengths = 0
    for path, a, b in _pairs(inch, mm):
        names = [part.split("[")[0].split("|") for part in path.split(".")[1:]]
        factor = 1.0
        for inch_key, mm_key in names:
            if _factor(inch_key) != 1.0:
                factor = _factor(inch_key)
                assert mm_key.endswith(MM_SUFFIXES) or mm_key == "mm", path
            else:
                assert inch_key == mm_key, path
        lengths += factor != 1.0
        assert b == pytest.approx(a * factor, rel=rel, abs=1e-12), path
    return lengths


def test_evaluate_in_mm_renames_the_keys_and_multiplies(cli):
    inch = _json(cli, "evaluate", "--design", "A")
    assert "max_abs_error_mils" in inch and "error_mils" in inch["peaks"][0]  # the default
    mm = _json(cli, "evaluate", "--design", "A", "--units", "mm")
    assert "max_abs_error_mm" in mm and "error_mm" in mm["peaks"][0]
    assert _check_mm_report(inch, mm) == 7
    assert _json(cli, "evaluate", "--design", "A", "--units", "in") == inch


def test_evaluate_prints_um_in_mm(cli):
    result = cli("evaluate", "--design", "A", "--units", "mm")
    assert result.returncode == 0 and "max |e_p| (um)" in result.stdout
    assert "mils" not in result.stdout


def test_a_g21_program_reports_in_mm_by_default(cli):
    mm = _json(cli, "evaluate", "--design", "A", "--contour", EXAMPLES / "paper-mm.nc")
    inch = _json(cli, "evaluate", "--design", "A", "--contour", EXAMPLES / "paper.nc")
    assert "max_abs_error_mm" in mm and "max_abs_error_mils" in inch
    assert mm["max_abs_error_mm"] == pytest.approx(inch["max_abs_error_mils"] * 0.0254, rel=1e-6)
    told = _json(
        cli, "evaluate", "--design", "A", "--contour", EXAMPLES / "paper-mm.nc", "--units", "in"
    )
    assert "max_abs_error_mils" in told
    assert hs.load_contour(EXAMPLES / "paper-mm.nc").units == "mm"
    assert hs.load_contour(EXAMPLES / "paper.nc").units == "in"


def test_plan_in_mm_inputs_reports_and_the_command_table(cli, tmp_path):
    inch_args = ("plan", EXAMPLES / "paper.nc", "--machine", LIMITS)
    inch = _json(cli, *inch_args, "--out", tmp_path / "in.csv", "--velocity", "1.5")
    mm = _json(
        cli, *inch_args, "--out", tmp_path / "mm.csv", "--velocity", str(1.5 * MM), "--units", "mm"
    )
    inch.pop("table"), mm.pop("table")
    assert mm["limits"]["max_velocity_mm_per_s"] == pytest.approx([1.5 * MM] * 2)
    assert _check_mm_report(inch, mm) >= 10
    header, first = (tmp_path / "mm.csv").read_text().splitlines()[:2]
    assert header == "t_s,xc_mm,yc_mm"
    assert float(first.split(",")[1]) == pytest.approx(-0.140255 * MM)
    # the mm table reads back to the inch one
    a, b = hs.load_command(tmp_path / "in.csv"), hs.load_command(tmp_path / "mm.csv")
    assert max(abs(a.xc - b.xc).max(), abs(a.yc - b.yc).max()) < 1e-10
    text = cli(*inch_args, "--out", tmp_path / "t.csv", "--units", "mm").stdout
    assert "mm/s^2" in text and "in/s" not in text


def test_plan_bounds_its_options_in_the_units_given(cli, tmp_path):
    result = cli(
        "plan", EXAMPLES / "paper.nc", "--machine", LIMITS, "--out", tmp_path / "t.csv",
        "--units", "mm", "--tolerance", "30",
    )  # fmt: skip
    assert result.returncode == 2
    assert (
        result.stderr == "error: --tolerance: must be a positive number up to 25.4 mm, got 30.0\n"
    )


def test_circle_in_mm(cli):
    args = ("circle", "--design", "A", "--directions", "ccw")
    inch = _json(cli, *args)
    mm = _json(cli, *args, "--units", "mm", "--radius", str(MM), "--feed", str(40 * MM))
    assert mm["units"].startswith("lengths in mm")
    for figure in ("G_b", "F_min_ccw", "F_max_ccw", "G_ccw"):  # lengths without a unit in the name
        assert mm[figure] == pytest.approx(inch[figure] * MM, rel=1e-6)
    assert mm["radius_mm"] == pytest.approx(MM) and mm["feed_mm_per_min"] == pytest.approx(1016)
    assert mm["backlash"]["x_mm"] == pytest.approx(inch["backlash"]["x_in"] * MM, rel=1e-6)
    assert mm["reversal_spikes"][0]["step_mm"] == pytest.approx(
        inch["reversal_spikes"][0]["step_in"] * MM, rel=1e-6, abs=1e-9
    )


def test_margins_in_mm(cli):
    inch = _json(cli, "margins", "--design", "A")
    mm = _json(cli, "margins", "--design", "A", "--units", "mm")
    assert mm["feed_mm_per_s"] == pytest.approx(inch["feed_in_per_s"] * MM)
    inch_text, mm_text = json.dumps(inch), json.dumps(mm)
    assert inch_text.count('"following_error_in"') == mm_text.count('"following_error_mm"') > 0
    assert '_in"' not in mm_text and '_mil"' not in mm_text
    text = cli("margins", "--design", "A", "--units", "mm").stdout
    assert "609.6 mm/min (um)" in text


def test_response_amplitude_in_mm(cli):
    inch = _json(cli, "response", "--design", "A", "--amplitude", "0.01")
    mm = _json(cli, "response", "--design", "A", "--amplitude", "0.254", "--units", "mm")
    assert mm["amplitude_mm"] == pytest.approx(0.254)
    assert mm["departure_mm"] == pytest.approx(inch["departure_in"] * MM, rel=1e-6)
    assert mm["nonlinear_mm"][-1] == pytest.approx(inch["nonlinear_in"][-1] * MM, rel=1e-6)


def test_a_tool_radius_and_table_in_mm_offset_as_in_inches(cli, tmp_path):
    program = tmp_path / "p.nc"
    program.write_text("G20 F30\nG0 X0 Y0\nG41 D1 G1 X1 Y0\nG1 Y1\nG40 G1 X0\nM2\n")
    table_in, table_mm = tmp_path / "in.tbl", tmp_path / "mm.tbl"
    table_in.write_text("T1 D0.2\n")
    table_mm.write_text(f"T1 D{0.2 * MM!r}\n")
    args = ("evaluate", "--design", "A", "--contour", program)
    by_radius = _json(cli, *args, "--tool-radius", "0.1")
    mm = _json(cli, *args, "--tool-radius", str(0.1 * MM), "--units", "mm")
    assert mm["max_abs_error_mm"] == pytest.approx(by_radius["max_abs_error_mils"] * 0.0254)
    by_table = _json(cli, *args, "--tool-table", table_in)
    mm = _json(cli, *args, "--tool-table", table_mm, "--units", "mm")
    assert mm["max_abs_error_mm"] == pytest.approx(by_table["max_abs_error_mils"] * 0.0254)
    result = cli(*args, "--tool-radius", "300", "--units", "mm")
    assert result.stderr.startswith("error: --tool-radius: must be at most 254 mm")


def test_a_contour_file_in_mm_is_the_paper_contour(tmp_path):
    paper = hs.load_contour("paper")
    text = (Path(hs.__file__).parent / "data" / "contours" / "paper.toml").read_text()
    numbers = {
        "-0.140255": -3.562477,
        "0.045834": 1.1641836,
        "-0.100310": -2.547874,
        "0.043741": 1.1110214,
        "-0.072025": -1.829435,
        "0.072025": 1.829435,
        "0.012025": 0.305435,
        "0.092025": 2.337435,
    }
    mm = text.replace('units = "inch"', 'units = "mm"')
    mm = mm.replace("feed_in_per_min = 24.0", "feed_mm_per_min = 609.6")
    for old, new in numbers.items():
        mm = mm.replace(old, repr(new))
    (tmp_path / "mm.toml").write_text(mm)
    contour = hs.load_contour(tmp_path / "mm.toml")
    assert contour.units == "mm" and contour.same_path(paper) and contour.is_paper
    assert contour.segments[0].speed == pytest.approx(paper.segments[0].speed, rel=1e-12)


def test_a_peak_table_in_um_is_read_in_mils(tmp_path):
    from hydroservo.studies.calibrate import load_peak_table

    mils = load_peak_table("table1-initial")
    (tmp_path / "um.toml").write_text(
        "peaks_um = [" + ", ".join(f"[{t!r}, {e * MM!r}]" for t, e in mils.peaks) + "]\n"
    )
    um = load_peak_table(tmp_path / "um.toml")
    for (t0, e0), (t1, e1) in zip(mils.peaks, um.peaks):
        assert t1 == t0 and e1 == pytest.approx(e0, rel=1e-12)
    (tmp_path / "both.toml").write_text("peaks = [[0.1, 1.0]]\npeaks_um = [[0.1, 25.4]]\n")
    with pytest.raises(hs.InputError, match="keys 'peaks' and 'peaks_um' are one value"):
        load_peak_table(tmp_path / "both.toml")


def test_set_takes_a_design_key_in_mm(cli):
    inch = _json(cli, "evaluate", "--design", "A", "--set", "backlash_in=0.002")
    mm = _json(cli, "evaluate", "--design", "A", "--set", f"backlash_mm={0.002 * MM!r}")
    assert mm["design"]["backlash_in"] == pytest.approx(0.002, rel=1e-12)
    assert mm["index"] == pytest.approx(inch["index"], rel=1e-9)


@pytest.mark.parametrize(
    "command",
    [
        ("evaluate", "--design", "A"),
        ("margins", "--design", "A"),
        ("circle", "--design", "A"),
        ("identify", "--data", "x.csv", "--design", "A"),
        ("sensitivity", "--design", "A"),
        ("experiment", "--kind", "step", "--out", "t.nc"),
    ],
    ids=lambda c: c[0],
)
@pytest.mark.parametrize("value", ["cm", "", "inch"])
def test_a_bad_units_value_is_refused_in_one_line(cli, tmp_path, monkeypatch, command, value):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "x.csv").write_text("t,xc,yc,x,y\n0,0,0,0,0\n")
    result = cli(*command, "--units", value)
    assert result.returncode == 2
    assert result.stderr == f"error: --units: must be mm or in, got {value!r}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]


def test_every_command_takes_units():
    import typer

    from hydroservo.cli import app

    commands = typer.main.get_command(app).commands
    without = {name for name, c in commands.items() if "--units" not in _options(c)}
    assert without == set()  # the tuner's page too (tests/app/test_tuner.py)
    for name, c in commands.items():
        for param in c.params:
            if "--units" in param.opts:  # documented: its values and what it changes
                assert "mm or in" in param.help and "report" in param.help, name


def _options(command) -> set[str]:
    return {opt for param in command.params for opt in param.opts}


def test_montecarlo_in_mm(cli, tmp_path):
    args = ("montecarlo", "--design", "B", "--uncertainty", EXAMPLES / "uncertainty-10pct.toml")
    args += ("--samples", "3", "--workers", "1")
    inch = _json(cli, *args)
    mm = _json(cli, *args, "--units", "mm")
    assert "peaks_mm" in mm and "max_abs_error_mm" in mm
    assert _check_mm_report(inch, mm) >= 8 * 7  # max |e_p| and the six peaks' statistics
    text = cli(*args, "--units", "mm").stdout
    assert "max |e_p| um" in text and "mils" not in text


def test_experiment_in_mm(cli, tmp_path):
    inch = _json(cli, "experiment", "--kind", "step", "--out", tmp_path / "in.nc")
    mm = _json(
        cli, "experiment", "--kind", "step", "--out", tmp_path / "mm.nc", "--units", "mm",
        "--amplitude", str(0.01 * MM), "--feed", str(60 * MM),
    )  # fmt: skip
    assert mm["duration_s"] == pytest.approx(inch["duration_s"])
    assert (tmp_path / "mm.nc").read_text() == (tmp_path / "in.nc").read_text()  # G20 both
    a, b = hs.load_command(tmp_path / "in.csv"), hs.load_command(tmp_path / "mm.csv")
    assert (tmp_path / "mm.csv").read_text().startswith("t_s,xc_mm,yc_mm\n")
    assert max(abs(a.xc - b.xc).max(), abs(a.yc - b.yc).max()) < 1e-9


def test_a_program_read_for_its_units_tells_its_notices_once_and_not_before_an_error(cli, tmp_path):
    program = tmp_path / "p.nc"
    program.write_text("G21 F600\nG0 X0 Y0\nG4 P1\nG1 X25.4\nG1 Y25.4\nM2\n")
    result = cli("evaluate", "--design", "A", "--contour", program, "--dt", "0")
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result
    result = cli("evaluate", "--design", "A", "--contour", program, "--json")
    notices = [line for line in result.stderr.splitlines() if line.startswith("notice:")]
    assert result.returncode == 0 and len(notices) == 1, result
    assert "max_abs_error_mm" in json.loads(result.stdout)


def test_an_si_machine_reports_in_mm_by_default():
    from types import SimpleNamespace

    from hydroservo.cli.common import _machine_units

    assert _machine_units(SimpleNamespace(units="SI")) == "mm"
    assert _machine_units(SimpleNamespace(units="paper")) == "in"
    assert _machine_units("paper") == "in" and _machine_units(None) == "in"
    assert _machine_units("no-such-machine.toml") == "in"  # the command refuses it itself
