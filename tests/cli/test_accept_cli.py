"""``hydroservo accept`` end to end, in process: bad inputs (each file, each key) give one
line naming the file and the key, exit 2 and write nothing; a good run writes its three
files and exits 0 on PASS, 1 on FAIL as the tolerance file decides."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from accept_files import write_test

EXAMPLES = Path(__file__).parents[2] / "examples"
CONDITIONS = (EXAMPLES / "accept-conditions.toml").read_text()
TOLERANCES = (EXAMPLES / "accept-tolerances.toml").read_text()


def _edited(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# (which file, the line changed, what it becomes, what the message must name)
BAD_CONDITIONS = [
    ('machine = "', 'machinery = "', "missing key 'machine'"),
    ('plane = "XY"', 'plane = "XW"', "key 'plane'"),
    ("radius_mm = 25.4", "radius_mm = -1.0", "key 'radius_mm': a number > 0 (got -1.0)"),
    ("centre_x_mm = 0.0", 'centre_x_mm = "middle"', "key 'centre_x_mm'"),
    ("radius_mm = 25.4", "radius_mm = 25.4\nradius_in = 1.0", "radius_mm"),
    ("radius_mm = 25.4", "radius_cm = 2.54", "radius_cm"),
    ("feed_mm_per_min = 1016.0", "feed_mm_per_min = 0", "key 'feed_mm_per_min'"),
    ("radius_mm = 25.4", "radius_mm = 2540.1", "key 'radius_in'"),
    ("capture_arc_deg = 360", "capture_arc_deg = 180", "key 'capture_arc_deg'"),
    ("overrun_deg = 90", 'overrun_deg = "lots"', "key 'overrun_deg'"),
    ("date = 2026-12-22", 'date = "yesterday"', "key 'date'"),
    ('operator = "A. Fitter"', 'operator = ""', "key 'operator'"),
    ("temperature_C = 20.4", "temperature_C = 200", "key 'temperature_C'"),
    ('axes = ["X", "Y"]', 'axes = ["X"]', "key 'axes'"),
    ('instrument = "', 'instrumnet = "', "unknown key 'instrumnet'"),
    ('machine_class = "general"', 'machine_class = "luxury"', "key 'machine_class'"),
    ("date = 2026-12-22", "date = 2026-12-22 [", "malformed TOML"),
]
BAD_TOLERANCES = [
    ("source = ", "sauce = ", "missing key 'source'"),
    ("G_um = 30.0", "G_um = -1.0", "[classes.general.feeds] row 1: key 'G_um': a number >= 0"),
    ("G_b_um = 40.0", 'G_b_um = "tight"', "row 1: key 'G_b_um'"),
    ("H_um = 15.0", "H_cm = 1.5", "H_cm"),
    ("F_um = 20.0", "F_um = 20.0\nJ_um = 1.0", "unknown key 'classes.general.feeds.0.J_um'"),
    ("backlash_um = 13.0", "backlash_um = nan", "[classes.general.diagnosis]: key 'backlash_um'"),
    ("servo_mismatch_ms = 1.0", "servo_mismatch_s = 1.0", "servo_mismatch_s"),
    ("scale_mismatch_ppm = 150.0", "scale_mismatch_ppm = -5", "scale_mismatch_ppm"),
    (
        "feed_mm_per_min = 3000",
        "feed_mm_per_min = 1000",
        "key 'classes.precision': Value error, feeds: two rows for one feed",
    ),
    ("feed_mm_per_min = 3000", "feed_mm_per_min = -3000", "row 2: key 'feed_mm_per_min'"),
    (
        "[[classes.general.feeds]]\nfeed_mm_per_min = 1000\nG_um = 30.0\nG_b_um = 40.0\n"
        "H_um = 15.0\nF_um = 20.0\n",
        "",
        "missing key 'classes.general.feeds'",
    ),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A ccw and a cw encoder file (R 25.4 mm, F 1016 mm/min: the examples' conditions)."""
    return write_test(
        tmp_path_factory.mktemp("runs"), radius_mm=25.4, feed_mm_per_min=1016.0, noise_um=0.05
    )


def _refused(cli, args, out: Path, *named: str) -> str:
    done = cli("accept", *args, "--out", out)
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    for text in named:
        assert text in lines[0], lines[0]
    assert not out.exists()  # nothing written
    return lines[0]


@pytest.mark.parametrize(
    ("kind", "old", "new", "named"),
    [("conditions", *case) for case in BAD_CONDITIONS]
    + [("tolerances", *case) for case in BAD_TOLERANCES],
)
def test_a_bad_file_is_refused_in_one_line(cli, tmp_path, runs, kind, old, new, named):
    texts = {"conditions": CONDITIONS, "tolerances": TOLERANCES}
    files = {other: EXAMPLES / f"accept-{other}.toml" for other in texts}
    files[kind] = tmp_path / f"{kind}.toml"
    files[kind].write_text(_edited(texts[kind], old, new))
    args = [a for p in runs for a in ("--data", p)]
    args += [a for other, path in files.items() for a in (f"--{other}", path)]
    _refused(cli, args, tmp_path / "out", str(files[kind]), named)


def test_bad_options_and_files_are_refused_in_one_line(cli, tmp_path, runs):
    data = [a for p in runs for a in ("--data", p)]
    out = tmp_path / "out"
    _refused(cli, ["--data", tmp_path / "none.csv"], out, "none.csv", "no such file")
    _refused(cli, [*data, "--radius", "-5"], out, "--radius")
    _refused(cli, [*data, "--feed", "1e9"], out, "--feed")
    _refused(cli, [*data, "--units", "furlong"], out, "--units")
    _refused(cli, [*data, "--conditions", tmp_path / "c.toml"], out, "--conditions", "no such")
    _refused(cli, [*data, "--tolerances", tmp_path / "t.toml"], out, "--tolerances", "no such")
    _refused(cli, [*data, "--history", tmp_path], out, "--history", "--conditions")
    _refused(cli, [*data, "--machine", tmp_path / "m.toml"], out, "m.toml")
    several = tmp_path / "several.toml"
    several.write_text(_edited(CONDITIONS, 'machine_class = "general"', ""))
    _refused(
        cli,
        [*data, "--conditions", several, "--tolerances", EXAMPLES / "accept-tolerances.toml"],
        out,
        "machine_class",
    )
    ballbar = tmp_path / "ballbar.csv"
    ballbar.write_text("angle_deg,dr_um\n" + "".join(f"{a},0.1\n" for a in range(0, 361, 10)))
    _refused(cli, ["--data", ballbar], out, str(ballbar), "--radius")
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,x_mm,y_mm\n0,1,oops\n")
    _refused(cli, ["--data", bad], out, str(bad), "line 2")


@pytest.mark.slow
def test_the_verdict_follows_the_tolerance_file_and_sets_the_exit_status(cli, tmp_path, runs):
    data = [a for p in runs for a in ("--data", p)]
    conditions = ["--conditions", EXAMPLES / "accept-conditions.toml"]
    tolerances = tmp_path / "t.toml"
    g_b = None
    for limit, status, verdict in ((1000.0, 0, "PASS"), (0.001, 1, "FAIL")):
        tolerances.write_text(
            f'source = "s"\n[classes.general]\n[[classes.general.feeds]]\nG_b_um = {limit}\n'
        )
        out = tmp_path / verdict
        args = (*data, *conditions, "--tolerances", tolerances, "--no-fix", "--out", out)
        done = cli("accept", *args)
        assert done.returncode == status, done
        assert done.stdout.startswith(verdict), done.stdout
        files = sorted(p.name for p in out.iterdir())
        assert files == ["accept.json", "report.html", "report.pdf"]  # no marker, no partial
        data_ = json.loads((out / "accept.json").read_text())
        (name,) = data_["figures"]
        assert name == "R25.4mm_F1016mm_per_min"  # R and F from the conditions
        assert data_["verdict"]["result"] == verdict
        assert data_["figures"][name]["G_b"]["pass"] is (verdict == "PASS")
        g_b = g_b or data_["figures"][name]["G_b"]["value_um"]
        assert data_["figures"][name]["G_b"]["value_um"] == pytest.approx(g_b)


@pytest.mark.slow
def test_the_guide_shows_what_its_command_prints(cli, tmp_path, monkeypatch):
    import re
    import shlex

    guide = (Path(__file__).parents[2] / "docs" / "guides" / "accept.md").read_text()
    command, printed = re.search(r"```bash\n(.*?)```\n\n.*?```text\n(.*?)```", guide, re.S).groups()
    args = shlex.split(command.replace("\\\n", " "))
    assert args[:2] == ["hydroservo", "accept"]
    out = tmp_path / "acceptance"
    args[args.index("--out") + 1] = str(out)
    monkeypatch.chdir(Path(__file__).parents[2])  # the guide's paths are the clone's
    done = cli(*args[1:])
    assert done.returncode == 1, done  # the worn machine fails
    summary = [line for line in done.stdout.splitlines() if not line.startswith("written:")]
    assert summary == printed.strip().splitlines()


def test_a_folder_another_run_holds_is_refused_and_left_alone(cli, tmp_path, runs):
    from hydroservo.io.runfolder import claimed

    out = tmp_path / "out"
    with claimed(out, "accept"):
        done = cli("accept", *(a for p in runs for a in ("--data", p)), "--out", out)
        assert done.returncode == 2, done
        assert len(done.stderr.strip().splitlines()) == 1 and "--out" in done.stderr, done
        assert sorted(p.name for p in out.iterdir()) == ["INCOMPLETE"]  # the holder's marker
