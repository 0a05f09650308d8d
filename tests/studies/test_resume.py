"""Honest resume: a stored run's fingerprint, refusals naming the setting that differs,
history lines cut off mid-write, and nothing written when a command refuses."""

import json
import shutil
import time
from pathlib import Path

import pytest

from conftest import run_cli
from hydroservo.errors import InputError
from hydroservo.io.runfolder import JsonLines, RunFolder, digest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SPREAD = EXAMPLES / "uncertainty-10pct.toml"
SHIPPED = ROOT / "src" / "hydroservo" / "data"


def snapshot(folder: Path) -> dict:
    """Every file in a folder and its bytes."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(result, option: str) -> str:
    """The one error line of a refusal that names ``option``."""
    lines = result.stderr.splitlines()
    assert result.returncode == 2, result
    assert len(lines) == 1 and lines[0].startswith("error: "), result
    assert option in lines[0], (option, lines[0])
    assert "Traceback" not in result.stdout + result.stderr
    return lines[0]


# ---------------------------------------------------------------- optimize --resume


@pytest.fixture
def files(tmp_path):
    """Copies of the machine, contour, index and uncertainty files that a test may edit."""
    folder = tmp_path / "inputs"
    folder.mkdir()
    paths = {
        "machine": folder / "machine.toml",
        "contour": folder / "contour.toml",
        "index": folder / "index.toml",
        "uncertainty": folder / "spread.toml",
    }
    shutil.copy(SHIPPED / "machines" / "paper.toml", paths["machine"])
    shutil.copy(SHIPPED / "contours" / "paper.toml", paths["contour"])
    shutil.copy(SHIPPED / "indices" / "paper.toml", paths["index"])
    shutil.copy(SPREAD, paths["uncertainty"])
    return paths


def _optimize(cli, out, files, *extra):
    return cli(
        "optimize",
        "--design",
        "A",
        "--max-evals",
        "20",
        "--out",
        out,
        "--machine",
        files["machine"],
        "--contour",
        files["contour"],
        "--json",
        *extra,
    )


@pytest.mark.parametrize(
    "given, option",
    [
        (["--method", "powell"], "--method"),
        (["--seed", "3"], "--seed"),
        (["--design", "B"], "--design"),
        (["--set", "K1=5"], "--design"),
        (["--contour", "{other_contour}"], "--contour"),
        (["--machine", "{other_machine}"], "--machine"),
        (["--index", "reversals"], "--index"),
        (["--dt", "1e-4"], "--dt"),
        (["--bound", "K3=100:5000"], "--bound"),
        (["--bound-factor", "5"], "--bound-factor"),
        (["--gm-min", "5"], "--gm-min"),
        (["--pm-min", "40"], "--pm-min"),
        (["--no-stability"], "--no-stability"),
    ],
)
def test_optimize_resume_refuses_another_setting(cli, tmp_path, files, given, option):
    out = tmp_path / "run"
    assert _optimize(cli, out, files).returncode == 0
    before = snapshot(out)
    other = tmp_path / "other-machine.toml"
    other.write_text(files["machine"].read_text().replace("JL = 0.0183", "JL = 0.02"))
    contour = tmp_path / "other-contour.toml"
    contour.write_text(
        files["contour"].read_text().replace("feed_in_per_min = 24.0", "feed_in_per_min = 20.0")
    )
    given = [g.format(other_machine=other, other_contour=contour) for g in given]
    line = refused(cli("optimize", "--out", out, "--resume", *given), option)
    assert "differs" in line
    assert snapshot(out) == before  # nothing rewritten or appended


@pytest.mark.parametrize(
    "kind, old, new",
    [
        ("machine", "JL = 0.0183", "JL = 0.02"),
        ("contour", "feed_in_per_min = 24.0", "feed_in_per_min = 20.0"),
        ("index", "phi2 = 0.08", "phi2 = 0.09"),
    ],
)
def test_optimize_resume_notices_a_changed_file(cli, tmp_path, files, kind, old, new):
    """The same path, other contents: the fingerprint hashes what the file holds."""
    out = tmp_path / "run"
    index = ["--index", files["index"]] if kind == "index" else []
    assert _optimize(cli, out, files, *index).returncode == 0
    text = files[kind].read_text()
    assert old in text, (kind, old)
    files[kind].write_text(text.replace(old, new))
    before = snapshot(out)
    line = refused(cli("optimize", "--out", out, "--resume"), f"--{kind}")
    assert "changed" in line
    assert snapshot(out) == before


def test_optimize_resume_takes_the_stored_settings(cli, tmp_path, files):
    """Options not given come from run.json; the same ones given again are accepted."""
    whole = _optimize(cli, tmp_path / "whole", files, "--method", "powell", "--seed", "2")
    assert whole.returncode == 0, whole
    cut = tmp_path / "cut"
    assert _optimize(cli, cut, files, "--method", "powell", "--seed", "2").returncode == 0
    lines = (cut / "history.jsonl").read_text().splitlines(keepends=True)
    (cut / "history.jsonl").write_text("".join(lines[:9]) + lines[9][:25])  # killed mid-write
    resumed = cli("optimize", "--out", cut, "--resume", "--method", "powell", "--json")
    assert resumed.returncode == 0, resumed
    a, b = json.loads(whole.stdout), json.loads(resumed.stdout)
    assert (b["method"], b["x"], b["fun"], b["nfev"]) == (a["method"], a["x"], a["fun"], a["nfev"])
    records = [json.loads(line) for line in (cut / "history.jsonl").read_text().splitlines()]
    assert len(records) == a["nfev"]  # the cut line dropped, nothing glued


def test_optimize_resume_may_change_the_budget(cli, tmp_path, files):
    """A larger budget on resume ends as an uninterrupted run with that budget."""
    whole = _optimize(cli, tmp_path / "whole", files, "--max-evals", "30")
    assert _optimize(cli, tmp_path / "run", files).returncode == 0
    resumed = cli("optimize", "--out", tmp_path / "run", "--resume", "--max-evals", "30", "--json")
    assert resumed.returncode == 0, resumed
    assert json.loads(resumed.stdout)["x"] == json.loads(whole.stdout)["x"]
    stored = json.loads((tmp_path / "run" / "run.json").read_text())
    assert stored["settings"]["max_evals"] == 30


def test_optimize_robust_resume_refuses_other_uncertainty(cli, tmp_path, files):
    args = [
        "--uncertainty",
        files["uncertainty"],
        "--robust-samples",
        "2",
        "--workers",
        "1",
        "--method",
        "nelder-mead",
    ]
    out = tmp_path / "robust"
    first = cli(
        "optimize",
        "--design",
        "B",
        "--max-evals",
        "8",
        "--out",
        out,
        "--pm-min",
        "44",
        "--json",
        *args,
    )
    assert first.returncode == 0, first
    before = snapshot(out)
    refused(cli("optimize", "--out", out, "--resume", "--statistic", "p50"), "--statistic")
    refused(cli("optimize", "--out", out, "--resume", "--robust-samples", "3"), "--robust-samples")
    text = files["uncertainty"].read_text()
    files["uncertainty"].write_text(text.replace("std_percent = 10", "std_percent = 12", 1))
    assert "changed" in refused(cli("optimize", "--out", out, "--resume"), "--uncertainty")
    assert snapshot(out) == before


def test_optimize_into_a_folder_of_another_run(cli, tmp_path, files):
    out = tmp_path / "run"
    assert _optimize(cli, out, files).returncode == 0
    before = snapshot(out)
    # without --resume a folder holding a run is refused, whatever the settings
    assert "use --resume" in refused(_optimize(cli, out, files, "--method", "powell"), "--out")
    assert "use --resume" in refused(_optimize(cli, out, files), "--out")
    assert snapshot(out) == before
    refused(
        cli("montecarlo", "--design", "B", "--uncertainty", SPREAD, "--samples", "8", "--out", out),
        "--out",
    )
    refused(cli("calibrate", "--out", out, "--resume"), "--out")


def test_resume_of_nothing_is_refused(cli, tmp_path):
    (tmp_path / "empty").mkdir()
    refused(cli("optimize", "--out", tmp_path / "empty", "--resume"), "--out")
    refused(cli("optimize", "--out", tmp_path / "missing", "--resume"), "--out")
    refused(cli("reproduce", "--resume", "--out", tmp_path / "missing"), "--out")
    refused(cli("calibrate", "--resume", "--out", tmp_path / "empty"), "--out")
    refused(cli("calibrate", "--resume"), "--resume")
    (tmp_path / "empty" / "run.json").write_text("{not json")
    assert "malformed" in refused(cli("optimize", "--out", tmp_path / "empty", "--resume"), "--out")
    assert not (tmp_path / "missing").exists()


# ---------------------------------------------------------------- calibrate, reproduce


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """A finished ``calibrate --max-evals 20`` run folder (copied by each test that uses it)."""
    out = tmp_path_factory.mktemp("calibrated") / "fit"
    assert run_cli("calibrate", "--max-evals", "20", "--out", out, "--json").returncode == 0
    return out


@pytest.mark.parametrize(
    "given, option",
    [
        (["--target", "table1-optimized"], "--target"),
        (["--method", "nelder-mead"], "--method"),
        (["--seed", "1"], "--seed"),
        (["--design", "B"], "--design"),
        (["--max-evals", "21"], "--max-evals"),  # the polish starts from the global search's end
        (["--no-stability"], "--no-stability"),
    ],
)
@pytest.mark.slow
def test_calibrate_resume_refuses_another_setting(cli, tmp_path, given, option, calibrated):
    out = tmp_path / "fit"
    shutil.copytree(calibrated, out)  # the same finished run, made once for all cases
    before = snapshot(out)
    refused(cli("calibrate", "--max-evals", "20", "--out", out, "--resume", *given), option)
    assert snapshot(out) == before


@pytest.mark.slow
def test_calibrate_resume_notices_a_changed_target_file(cli, tmp_path):
    target = tmp_path / "peaks.toml"
    shutil.copy(SHIPPED / "peaks" / "table1-initial.toml", target)
    out = tmp_path / "fit"
    assert (
        cli("calibrate", "--target", target, "--max-evals", "20", "--out", out, "--json").returncode
        == 0
    )
    text = target.read_text()
    assert "[0.130, 1.432]" in text
    target.write_text(text.replace("[0.130, 1.432]", "[0.130, 1.532]"))
    before = snapshot(out)
    line = refused(
        cli("calibrate", "--target", target, "--max-evals", "20", "--out", out, "--resume"),
        "--target",
    )
    assert "changed" in line
    assert snapshot(out) == before


@pytest.mark.slow
def test_reproduce_resume_refuses_another_method(cli, tmp_path):
    out = tmp_path / "study"
    assert cli("reproduce", "--max-evals", "20", "--out", out, "--json").returncode == 0
    before = snapshot(out)
    refused(
        cli("reproduce", "--max-evals", "20", "--out", out, "--resume", "--method", "nelder-mead"),
        "--method",
    )
    refused(
        cli("reproduce", "--max-evals", "20", "--out", out, "--resume", "--seed", "1"), "--seed"
    )
    refused(
        cli("reproduce", "--max-evals", "20", "--out", out, "--resume", "--design", "B"), "--design"
    )
    refused(cli("reproduce", "--max-evals", "20", "--out", out, "--resume", "--dt", "1e-4"), "--dt")
    assert "use --resume" in refused(cli("reproduce", "--max-evals", "20", "--out", out), "--out")
    assert snapshot(out) == before


# ---------------------------------------------------------------- montecarlo


@pytest.mark.parametrize(
    "given, option",
    [
        (["--contour", str(EXAMPLES / "star.nc")], "--contour"),
        (["--index", "reversals"], "--index"),
        (["--samples", "9"], "--samples"),
        (["--seed", "2"], "--seed"),
        (["--design", "A"], "--design"),
        (["--dt", "1e-4"], "--dt"),
    ],
)
def test_montecarlo_in_the_folder_of_another_run(cli, tmp_path, given, option):
    out = tmp_path / "mc"
    base = {
        "--design": "B",
        "--uncertainty": str(SPREAD),
        "--samples": "8",
        "--seed": "0",
        "--out": str(out),
        "--workers": "1",
    }
    first = cli("montecarlo", *[w for kv in base.items() for w in kv], "--json")
    assert first.returncode == 0, first
    before = snapshot(out)
    again = {**base, **dict(zip(given[::2], given[1::2]))}
    result = cli("montecarlo", *[w for kv in again.items() for w in kv])
    refused(result, option)  # one line: no progress bar was drawn
    assert snapshot(out) == before


def test_montecarlo_notices_changed_uncertainty_contents(cli, tmp_path, files):
    out = tmp_path / "mc"
    args = [
        "montecarlo",
        "--design",
        "B",
        "--uncertainty",
        files["uncertainty"],
        "--samples",
        "8",
        "--out",
        out,
        "--workers",
        "1",
    ]
    assert cli(*args, "--json").returncode == 0
    files["uncertainty"].write_text(files["uncertainty"].read_text().replace("10", "20"))
    before = snapshot(out)
    assert "changed" in refused(cli(*args), "--uncertainty")
    assert snapshot(out) == before


@pytest.mark.slow
def test_montecarlo_resume_drops_a_cut_line(cli, tmp_path):
    args = [
        "montecarlo",
        "--design",
        "B",
        "--uncertainty",
        SPREAD,
        "--samples",
        "8",
        "--workers",
        "1",
        "--json",
    ]
    whole = cli(*args, "--out", tmp_path / "a")
    path = tmp_path / "a" / "samples.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:5]) + lines[5][: len(lines[5]) // 2])
    again = cli(*args, "--out", tmp_path / "a", "--resume")
    assert again.returncode == 0, again
    assert json.loads(again.stdout) == json.loads(whole.stdout)
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert sorted(r["i"] for r in rows) == list(range(8))


# ---------------------------------------------------------------- the JSON-lines helper


def test_json_lines_drops_a_cut_line_and_starts_the_next_on_its_own(tmp_path):
    path = tmp_path / "h.jsonl"
    with JsonLines(path).open() as log:
        for i in range(3):
            log.append({"i": i})
    path.write_text(path.read_text() + '{"i": 3, "val')  # killed mid-write
    with JsonLines(path).open(resume=True) as log:
        assert log.records == [{"i": 0}, {"i": 1}, {"i": 2}]
        log.append({"i": 3})
    assert [json.loads(line) for line in path.read_text().splitlines()] == [
        {"i": i} for i in range(4)
    ]
    path.write_text('{"i": 0}\n{"i": 1}{"i": 2}\n{"i": 3}\n')  # a glued line
    assert JsonLines(path).read() == [{"i": 0}, {"i": 3}]
    with JsonLines(path).open(resume=False):
        pass
    assert path.read_text() == ""


def test_fingerprint_is_of_contents_not_names(tmp_path):
    from hydroservo.model.machine import load_machine

    copy = tmp_path / "copy.toml"
    shutil.copy(SHIPPED / "machines" / "paper.toml", copy)
    assert digest(load_machine(copy)) == digest(load_machine("paper"))
    folder = RunFolder(tmp_path / "r", "optimize", {"seed": 0})
    folder.create()
    folder.finish()  # created holds the folder until the run finishes
    assert folder.check(resume=True)["settings"] == {"seed": 0}
    with pytest.raises(InputError, match="--seed differs"):
        RunFolder(tmp_path / "r", "optimize", {"seed": 1}).check(resume=True)
    with pytest.raises(InputError, match="not of 'montecarlo'"):
        RunFolder(tmp_path / "r", "montecarlo", {"seed": 0}).check(resume=True)


# ---------------------------------------------------------------- nothing half-written


@pytest.mark.parametrize(
    "args, option",
    [
        (
            ["optimize", "--design", "A", "--contour", "{tmp}/missing.nc", "--out", "{out}"],
            "missing.nc",
        ),
        (["optimize", "--design", "A", "--machine", "nowhere", "--out", "{out}"], "nowhere"),
        (["optimize", "--design", "A", "--index", "nowhere", "--out", "{out}"], "nowhere"),
        (
            ["optimize", "--design", "A", "--uncertainty", "{tmp}/none.toml", "--out", "{out}"],
            "none.toml",
        ),
        (["optimize", "--design", "A", "--bound", "K3=1000:5000", "--out", "{out}"], "--bound"),
        (["calibrate", "--target", "{bad_target}", "--out", "{out}"], "peaks"),
        (["calibrate", "--design", "nowhere", "--out", "{out}"], "nowhere"),
        (["reproduce", "--design", "nowhere", "--out", "{out}"], "--design"),
        (["anticipate", "--design", "B", "--contour", "nowhere", "--out", "{out}"], "nowhere"),
        (
            [
                "montecarlo",
                "--design",
                "B",
                "--uncertainty",
                str(SPREAD),
                "--contour",
                "nowhere",
                "--out",
                "{out}",
            ],
            "nowhere",
        ),
    ],
)
def test_a_refusal_writes_nothing(cli, tmp_path, args, option):
    bad_target = tmp_path / "five.toml"
    bad_target.write_text("peaks = [[0.1, 1.0], [0.2, 1.0], [0.3, 1.0], [0.4, 1.0], [0.5, 1.0]]\n")
    fill = {"tmp": tmp_path, "out": tmp_path / "out", "bad_target": bad_target}
    refused(cli(*[a.format(**fill) for a in args]), option)
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_refused_at_once(cli, tmp_path):
    began = time.perf_counter()
    refused(
        cli(
            "montecarlo",
            "--design",
            "B",
            "--uncertainty",
            SPREAD,
            "--samples",
            "8",
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--out",
            tmp_path / "mc",
        ),
        "--scheduler",
    )
    refused(
        cli(
            "optimize",
            "--design",
            "B",
            "--uncertainty",
            SPREAD,
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--out",
            tmp_path / "opt",
        ),
        "--scheduler",
    )
    # refused by hydroservo's own connect timeout (3 s each), not dask's default (30 s
    # each): a bound that load does not trip, which the default would
    assert time.perf_counter() - began < 30
    assert not (tmp_path / "mc").exists() and not (tmp_path / "opt").exists()


@pytest.mark.parametrize(
    "args, option",
    [
        (["evaluate", "--design", "A", "--trace", "{file}/t.csv"], "--trace"),
        (["evaluate", "--design", "A", "--trace", "{tmp}"], "--trace"),
        (["evaluate", "--design", "A", "--plot", "{tmp}/no/p.png"], "--plot"),
        (["evaluate", "--design", "A", "--plot", "{tmp}/p.txt"], "--plot"),
        (
            ["evaluate", "--design", "A", "--trace", "{tmp}/a.png", "--plot", "{tmp}/a.png"],
            "--plot",
        ),
        (["margins", "--design", "A", "--bode", "{file}"], "--bode"),
        (["margins", "--design", "A", "--bode", "{tmp}"], "--bode"),
        (["sensitivity", "--design", "A", "--plot", "{file}/s.png"], "--plot"),
        (["optimize", "--design", "A", "--out", "{file}"], "--out"),
        (["optimize", "--design", "A", "--out", "{file}/sub/run"], "--out"),
        (["calibrate", "--out", "{file}"], "--out"),
        (["reproduce", "--out", "{file}/r"], "--out"),
        (["anticipate", "--design", "B", "--out", "{file}"], "--out"),
        (
            ["montecarlo", "--design", "B", "--uncertainty", str(SPREAD), "--out", "{file}/mc"],
            "--out",
        ),
    ],
)
def test_unwritable_paths_name_the_option_and_the_path(cli, tmp_path, args, option):
    file = tmp_path / "a-file"
    file.write_text("x")
    fill = {"tmp": tmp_path, "file": file}
    words = [a.format(**fill) for a in args]
    line = refused(cli(*words), option)
    path = words[words.index(option) + 1]
    assert path in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]
