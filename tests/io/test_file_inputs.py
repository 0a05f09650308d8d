"""Bad file input refused in the library: encodings, strict types, ranges (issue 9).

Every problem is one ``InputError`` naming the file and the key or line; the CLI side
(exit status 2, one line, nothing written) is the corpus in tests/inputs/.
"""

import math
import re

import pytest

import hydroservo as hs
from hydroservo.io import files
from hydroservo.model.design import DESIGN_KEYS
from hydroservo.model.machine import MACHINE_KEYS
from hydroservo.motion.command import load_command
from hydroservo.motion.gcode.interpreter import read_gcode
from hydroservo.scoring.index import IndexWeights
from hydroservo.studies.calibrate import load_peak_table
from hydroservo.studies.uncertainty import load_uncertainty

SHIPPED = {
    "design": ("designs", "A", hs.load_design),
    "machine": ("machines", "paper", hs.load_machine),
    "contour": ("contours", "paper", hs.load_contour),
    "index": ("indices", "paper", hs.load_index),
    "peaks": ("peaks", "table1-initial", load_peak_table),
    "uncertainty": ("uncertainties", "10pct", load_uncertainty),
}
GCODE = "G20 G90\nG1 X0 Y0 F24\nG1 X0.1\nG1 Y0.1\n"
CSV = "t,xc,yc\n0,0,0\n1,0.4,0\n2,0.4,0.4\n"


def shipped_text(kind: str) -> str:
    folder, name, _ = SHIPPED[kind]
    return files.resolve(name, folder).read_text(encoding="utf-8")


LOADERS = {**{k: v[2] for k, v in SHIPPED.items()}, "gcode": read_gcode, "command": load_command}
TEXTS = {
    **{k: (lambda k=k: shipped_text(k)) for k in SHIPPED},
    "gcode": lambda: GCODE,
    "command": lambda: CSV,
}
SUFFIX = {"gcode": ".nc", "command": ".csv"}


def write(tmp_path, kind, data: bytes):
    path = tmp_path / f"case{SUFFIX.get(kind, '.toml')}"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("kind", sorted(LOADERS))
@pytest.mark.parametrize("encoding", ["utf-16", "latin-1", "binary"])
def test_non_utf8_or_binary_file_names_the_file(tmp_path, kind, encoding):
    text = TEXTS[kind]()
    if encoding == "binary":
        data = bytes(range(256)) * 4
    elif encoding == "latin-1":
        data = ("# r\u00e9sum\u00e9 \u00b5m\n" + text).encode("latin-1")
    else:
        data = text.encode("utf-16")
    path = write(tmp_path, kind, data)
    with pytest.raises(hs.InputError, match=r"case\.\w+: not a (UTF-8 )?\S+ file") as exc:
        LOADERS[kind](path)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_byte_order_mark_is_accepted(tmp_path, kind):
    text = TEXTS[kind]()
    plain = LOADERS[kind](write(tmp_path, kind, text.encode("utf-8")))
    with_bom = LOADERS[kind](write(tmp_path, kind, b"\xef\xbb\xbf" + text.encode("utf-8")))
    assert repr(plain) == repr(with_bom)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_directory_given_as_a_file(tmp_path, kind):
    folder = tmp_path / f"folder{SUFFIX.get(kind, '.toml')}"
    folder.mkdir()
    with pytest.raises(hs.InputError, match="is a directory"):
        LOADERS[kind](folder)


DESIGN = "K1 = 5.882\nT1 = 0.2499\nT2 = 0.02863\nK3 = 457.3\nLm = 0.002301\n"


@pytest.mark.parametrize("key", DESIGN_KEYS)
@pytest.mark.parametrize("value", ["true", '"5.0"', "[1.0]", "{ a = 1 }"])
def test_design_values_are_strict_numbers(tmp_path, key, value):
    lines = [
        f"{key} = {value}" if line.startswith(f"{key} ") else line for line in DESIGN.splitlines()
    ]
    path = tmp_path / "d.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(hs.InputError, match=rf"d\.toml: key '{key}'"):
        hs.load_design(path)


def test_integers_are_still_numbers(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(DESIGN.replace("K3 = 457.3", "K3 = 457"))
    assert hs.load_design(path).K3 == 457.0


@pytest.mark.parametrize("key", MACHINE_KEYS)
@pytest.mark.parametrize("value", ["true", '"1.0"'])
def test_every_machine_value_is_a_strict_number(tmp_path, key, value):
    path = tmp_path / "m.toml"
    path.write_text(shipped_text("machine") + f"\n[y]\n{key} = {value}\n")
    with pytest.raises(hs.InputError, match=rf"m\.toml \[y axis\]: key '{key}'"):
        hs.load_machine(path)


INDEX_KEYS = ["phi1", "e0", "phi2", "g2", "de", "phi3", "phi4", "g4", "df", "xa", "xb"]


@pytest.mark.parametrize("key", [*INDEX_KEYS, "f4_length"])
def test_every_index_value_is_a_strict_number(tmp_path, key):
    text = shipped_text("index").split("[goals]")[0]
    text = "\n".join(line for line in text.splitlines() if not line.startswith(f"{key} "))
    path = tmp_path / "i.toml"
    path.write_text(f"{key} = true\n" + text)
    with pytest.raises(hs.InputError, match=rf"i\.toml: key '{key}'"):
        hs.load_index(path)


def test_index_goal_values_are_strict(tmp_path):
    path = tmp_path / "i.toml"
    path.write_text(shipped_text("index").replace("flat = 0.0002", 'flat = "0.0002"'))
    with pytest.raises(hs.InputError, match=r"i\.toml: key 'goals.flat'"):
        hs.load_index(path)


def contour_file(tmp_path, text: str):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


BASE_CONTOUR = (
    'feed_in_per_min = 24\nstart = [0, 0]\n[[segments]]\ntype = "line"\n'
    'end = [0.1, 0]\n[[segments]]\ntype = "line"\nend = [0.1, 0.1]\n'
)


@pytest.mark.parametrize(
    "window, message",
    [
        ('["a", 0.15]', "start must be a finite number"),
        ("[0.1, true]", "end must be a finite number"),
        ("{ a = 1 }", "must be \\[start, end\\]"),
        ("[nan, 0.2]", "start must be a finite number"),
        ("[0.1, inf]", "end must be a finite number"),
        ("[0.1]", "must be \\[start, end\\]"),
        ("[0.1, 0.2, 0.3]", "must be \\[start, end\\]"),
        ("[0.2, 0.1]", "end 0.1 s is not after start"),
        ("[-0.1, 0.1]", "start -0.1 s is before the run starts"),
    ],
)
def test_contour_peak_windows_are_numbers(tmp_path, window, message):
    path = contour_file(tmp_path, BASE_CONTOUR + f'[[peaks]]\nwindow = {window}\nkind = "max"\n')
    with pytest.raises(hs.InputError, match=rf"c\.toml: peaks\[1\] key 'window': {message}"):
        hs.load_contour(path)


@pytest.mark.parametrize(
    "replace, message",
    [
        ("end = [0.1, 0]", "end = [1e300, 0]"),
        ("end = [0.1, 0]", "end = [inf, 0]"),
        ("end = [0.1, 0]", "end = [true, 0]"),
        ("start = [0, 0]", "start = [-2e6, 0]"),
    ],
)
def test_contour_points_finite_and_bounded(tmp_path, replace, message):
    path = contour_file(tmp_path, BASE_CONTOUR.replace(replace, message, 1))
    with pytest.raises(hs.InputError, match=r"c\.toml: (segments\[1\] key 'end'|key 'start')"):
        hs.load_contour(path)


def test_contour_errors_after_parsing_name_the_file(tmp_path):
    path = contour_file(
        tmp_path,
        BASE_CONTOUR.replace('type = "line"', 'type = "rapid"', 1).replace(
            "feed_in", 'name = "elsewhere"\nfeed_in', 1
        ),
    )
    with pytest.raises(hs.InputError, match=r"c\.toml: must begin and end with a feed move"):
        hs.load_contour(path)


def test_key_that_does_not_apply_to_a_line(tmp_path):
    path = contour_file(
        tmp_path, BASE_CONTOUR.replace("end = [0.1, 0]\n", 'end = [0.1, 0]\ndirection = "cw"\n')
    )
    with pytest.raises(hs.InputError, match=r"segments\[1\]: key 'direction' does not apply"):
        hs.load_contour(path)


@pytest.mark.parametrize("feed", ["1e-5", "1e-4"])
def test_absurdly_slow_feed_is_refused_before_allocating(tmp_path, feed):
    path = contour_file(tmp_path, BASE_CONTOUR.replace("= 24", f"= {feed}"))
    contour = hs.load_contour(path)  # a slow contour is not itself an error
    with pytest.raises(
        hs.InputError,
        match=r"c\.toml: the run would need .* s of simulated "
        r"motion .* steps .* max_time = 14400 s",
    ):
        hs.Simulation(contour=contour)


def test_gcode_far_move_is_refused_quickly(tmp_path):
    path = tmp_path / "far.nc"
    path.write_text("G20 G90\nG1 X0 Y0 F24\nG1 X100000\n")
    with pytest.raises(hs.InputError, match=r"far\.nc: the run would need 250001 s"):
        hs.evaluate("A", contour=path)


def test_max_time_is_a_user_limit(tmp_path):
    from hydroservo.io.limits import DEFAULT_MAX_TIME, current_max_time, max_time_limit

    path = contour_file(tmp_path, BASE_CONTOUR.replace("= 24", "= 0.6"))  # 20.7 s run
    with pytest.raises(hs.InputError, match="max_time = 10 s"):
        hs.evaluate("A", contour=path, max_time=10)
    assert hs.evaluate("A", contour=path, max_time=30).completed
    with max_time_limit(10):
        with pytest.raises(hs.InputError, match="max_time = 10 s"):
            hs.Simulation(contour=path)
        sim = hs.Simulation(contour=path, max_time=30)
        assert sim.with_dt(1e-4).max_time == 30
    assert current_max_time() == DEFAULT_MAX_TIME
    with pytest.raises(hs.InputError, match="max_time: must be a positive"):
        hs.evaluate("A", max_time=-1)


def test_max_time_option_on_the_cli(cli, tmp_path):
    path = contour_file(tmp_path, BASE_CONTOUR.replace("= 24", "= 0.6"))
    result = cli("evaluate", "--design", "A", "--contour", path, "--max-time", "10")
    assert result.returncode == 2 and "max_time = 10 s" in result.stderr
    assert (
        cli("evaluate", "--design", "A", "--contour", path, "--max-time", "30", "--json").returncode
        == 0
    )
    from hydroservo.io.limits import DEFAULT_MAX_TIME, current_max_time

    assert current_max_time() == DEFAULT_MAX_TIME  # not left set after the command


@pytest.mark.parametrize(
    "command",
    [
        "evaluate",
        "optimize",
        "anticipate",
        "montecarlo",
        "sensitivity",
        "calibrate",
        "reproduce",
        "plan",
        "response",
        "experiment",
        "circle",
        "identify",
        "compare",
    ],
)
def test_every_simulating_command_has_max_time(cli, command):
    result = cli(command, "--help")
    assert "--max-time" in result.stdout


def test_memory_guard_whatever_max_time_allows():
    with pytest.raises(hs.InputError, match=r"GB of memory .* above half of this machine"):
        hs.Simulation(dt=1e-10, max_time=1e6, keep_trace=True)
    # streamed (no trace kept), its memory is bounded, its steps are not
    with pytest.raises(hs.InputError, match=r"e\+10 steps .* more than 1e\+09 steps"):
        hs.Simulation(dt=1e-10, max_time=1e6)


def test_index_weight_overflow_is_refused(tmp_path):
    path = tmp_path / "i.toml"
    path.write_text(shipped_text("index").replace("phi1 = 0.964506e6", "phi1 = 1e308"))
    with pytest.raises(hs.InputError, match=r"i\.toml: key 'phi1': the index would overflow"):
        hs.load_index(path)
    path.write_text(shipped_text("index").replace("g4 = 5.0", "g4 = 100.0"))
    with pytest.raises(hs.InputError, match=r"key 'phi4': the index would overflow"):
        hs.load_index(path)


def test_a_non_finite_index_is_flagged_not_completed():
    weights = hs.load_index("paper").model_dump()
    weights.update(phi2=1e300, g2=50.0)  # past validation: the guard in run()
    ev = hs.evaluate("A", index=IndexWeights.model_construct(**weights))
    assert not ev.completed and "not finite" in ev.reason and ev.index == math.inf
    assert ev.to_dict()["completed"] is False


@pytest.mark.parametrize(
    "text, message",
    [
        ("t,xc,yc\n-0.1,0,0\n1,1,1\n", "line 2: time -0.1 s is negative"),
        ("t,xc,yc\n0,0,0\n1,1,1\n0.5,1,1\n", "line 4: time 0.5 does not increase"),
        ("t,xc,yc\n0,0,0\n1,inf,1\n", "line 3: values must be finite"),
        ("", "line 1: empty file"),
        ("\ufefft,xc,yc\n0,0,0\n", "line 2: needs at least two rows"),
        (
            "t,x,y\n0,0,0\n1,1,1\n",
            "line 1: expected the header t,xc,yc or t_s,xc_in,yc_in, got 't,x,y'",
        ),
        ("t,xc,yc\n0,0,0\n1,1e300,1\n", "line 3: command beyond"),
    ],
)
def test_command_table_errors_name_the_line(tmp_path, text, message):
    path = tmp_path / "c.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(hs.InputError, match=rf"c\.csv: {message}"):
        load_command(path)


def test_command_table_with_negative_times_is_not_scored(cli, tmp_path):
    path = tmp_path / "c.csv"
    path.write_text("t,xc,yc\n-0.5,-0.14,0.045\n0.5,0,0.1\n1.5,0.09,0.012\n")
    result = cli("evaluate", "--design", "B", "--command", path)
    assert result.returncode == 2 and "line 2: time -0.5 s is negative" in result.stderr


UNCERTAIN_TF = '[TF]\ndistribution = "normal"\nstd_percent = 300\n'


def test_monte_carlo_draws_are_valid_machines(tmp_path):
    path = tmp_path / "u.toml"
    path.write_text(UNCERTAIN_TF + '[JL]\ndistribution = "normal"\nstd_percent = 300\n')
    machine = hs.load_machine("paper")
    values = load_uncertainty(path).sample(machine, 500, 1)
    assert min(v["x"]["TF"] for v in values) >= 0 and min(v["x"]["JL"] for v in values) > 0
    from hydroservo.studies.uncertainty import sample_machines

    assert len(sample_machines(machine, values)) == 500


def test_sampled_machines_keep_everything_not_drawn(tmp_path):
    """A drawn machine differs from its base only in the drawn values: its name, its
    motion limits and its geometric errors stay (they were dropped once)."""
    from hydroservo.studies.uncertainty import sample_machines

    path = tmp_path / "m.toml"
    path.write_text(
        'base = "paper"\nmax_acceleration_in_per_s2 = 20.0\n'
        "[geometric_errors]\nscale_x_ppm = 20.0\nsquareness_urad = -30.0\n"
    )
    machine = hs.load_machine(path)
    drawn = sample_machines(machine, [{"x": {"TF": 25.0}, "y": {"TF": 15.0}}])[0]
    assert (drawn.x.TF, drawn.y.TF) == (25.0, 15.0)
    assert drawn.geometric_errors == machine.geometric_errors
    assert drawn.geometric_errors.scale_x_ppm == 20.0
    assert drawn.x.max_acceleration_in_per_s2 == 20.0 and drawn.name == machine.name


def test_sample_machines_validates_like_a_machine_file():
    from hydroservo.studies.uncertainty import sample_machines

    machine = hs.load_machine("paper")
    draw = {"x": {"TF": -12.0}, "y": {"TF": -12.0}}
    with pytest.raises(hs.InputError, match=r"sampled machine 1 \[x axis\]: key 'TF'"):
        sample_machines(machine, [draw])


@pytest.mark.parametrize(
    "table, message",
    [
        (
            '[JL]\ndistribution = "uniform"\nlower = -2.0\nupper = -1.0\n',
            r"u\.toml \[JL\]: key 'upper': -1.0 leaves no valid value",
        ),
        (
            '[TF]\ndistribution = "normal"\nmean = -50.0\nstd = 0.1\n',
            r"u\.toml \[TF\]: the distribution gives \(almost\) no valid value",
        ),
        (
            '[TF]\ndistribution = "normal"\nstd = 1.0\npercent = 5\n',
            r"u\.toml \[TF\]: key 'percent' does not apply to a normal distribution",
        ),
        ('[TF]\ndistribution = "normal"\nstd = true\n', r"u\.toml \[TF\]: key 'std'"),
        ('[TF]\ndistribution = "normal"\nstd = 1.0\nstd_percent = 5\n', r"not both"),
    ],
)
def test_distribution_that_cannot_give_valid_machines(tmp_path, table, message):
    path = tmp_path / "u.toml"
    path.write_text(table)
    with pytest.raises(hs.InputError, match=message):
        load_uncertainty(path).sample(hs.load_machine("paper"), 20, 0)


@pytest.mark.parametrize(
    "key, value",
    [("KS", 1e300), ("B", 1e300), ("V", 1e-300), ("JL", 1e300), ("dm", 1e300), ("TV", 1e-300)],
)
def test_extreme_machine_stability_is_a_clean_error(key, value):
    from hydroservo.simulation.margins import margins

    machine = hs.load_machine("paper").replace(**{key: value})
    refusals = []
    for spring in (False, True):  # the rigid loops do not see KS; the shaft-spring ones do
        try:
            margins(hs.load_design("A"), machine, spring=spring)
        except hs.InputError as refused:
            refusals.append(str(refused))
    assert refusals, "neither analysis noticed the overflow"
    pattern = r"failed numerically.*" + re.escape(f"{key} = {value:g}")
    assert all(re.search(pattern, text) for text in refusals), refusals


def test_margins_command_with_extreme_machine(cli, tmp_path):
    path = tmp_path / "ks.toml"
    path.write_text(shipped_text("machine").replace("KS = 18300.0", "KS = 1e300"))
    result = cli("margins", "--design", "A", "--machine", path)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert "ks.toml" in result.stderr and "KS = 1e+300" in result.stderr


@pytest.mark.parametrize(
    "peaks, message",
    [
        ("peaks = [[0.13, true]]", "entry 1 must be a pair of finite numbers"),
        ('peaks = [[0.13, "1.4"]]', "entry 1 must be a pair"),
        ("peaks = [[-0.1, 1.4]]", "entry 1: time -0.1 s is negative"),
        ("peaks = [[0.13, nan]]", "entry 1 must be a pair"),
        ("peaks = { a = 1 }", "must be a non-empty list"),
        ('peaks = [[0.1, 1.0]]\nreduction_percent = "abc"', "key 'reduction_percent'"),
        ("peaks = [[0.1, 1.0]]\nreduction_percent = [1, 2]", "2 values for 1 peaks"),
        ("name = 5\npeaks = [[0.1, 1.0]]", "key 'name': must be a string"),
    ],
)
def test_peak_table_validation(tmp_path, peaks, message):
    path = tmp_path / "p.toml"
    path.write_text(peaks + "\n")
    with pytest.raises(hs.InputError, match=rf"p\.toml: .*{message}"):
        load_peak_table(path)
