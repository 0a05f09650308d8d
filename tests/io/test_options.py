"""Option checks: the same refusals from the Python API as from the command line."""

from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.studies.montecarlo import montecarlo
from hydroservo.studies.optimize.space import parse_bounds
from hydroservo.studies.robust import parse_statistic, robust_statistic
from hydroservo.studies.uncertainty import load_uncertainty

SPREAD = Path(__file__).resolve().parents[2] / "examples" / "uncertainty-10pct.toml"


@pytest.mark.parametrize(
    "address", [None, "local", "tcp://127.0.0.1:8786", "tcp://node-3:1", "tcp://[::1]:8786"]
)
def test_scheduler_addresses_accepted(address):
    assert options.scheduler(address) == address


@pytest.mark.parametrize(
    "address",
    [
        "foo",
        "",
        "tcp://",
        "tcp://host",
        "tcp://:8786",
        "tcp://h:0",
        "tcp://h:65536",
        "tcp://h:x",
        "tls://h:1",
        "tcp://h:1/path",
        "tcp://u:p@h:1",
        "LOCAL",
        8786,
    ],
)
def test_scheduler_addresses_refused(address):
    with pytest.raises(InputError, match="scheduler"):
        options.scheduler(address)


@pytest.mark.parametrize(
    "check, value",
    [
        (lambda v: options.count(v, "n"), 0),
        (lambda v: options.count(v, "n"), True),
        (lambda v: options.count(v, "n"), 2.5),
        (lambda v: options.seed(v), -1),
        (lambda v: options.seed(v), 2**32),
        (lambda v: options.workers(v), 0),
        (lambda v: options.positive(v, "dt"), float("nan")),
        (lambda v: options.positive(v, "dt"), 0),
        (lambda v: options.non_negative(v, "gm"), -0.1),
        (lambda v: options.non_negative(v, "gm"), True),
    ],
)
def test_bad_values_refused(check, value):
    with pytest.raises(InputError):
        check(value)


def test_output_paths(tmp_path):
    file = tmp_path / "f.txt"
    file.write_text("x")
    assert options.output_file(tmp_path / "new.png", "--plot", options.IMAGE_SUFFIXES)
    assert options.output_folder(tmp_path / "a" / "b" / "c", "--out")
    for path in (tmp_path, file / "x.png", tmp_path / "no" / "x.png"):
        with pytest.raises(InputError, match="--plot"):
            options.output_file(path, "--plot")
    for path in (file, file / "sub"):
        with pytest.raises(InputError, match="--out"):
            options.output_folder(path, "--out")
    assert options.output_folder(tmp_path, "--out") == tmp_path  # writable: a probe, removed
    assert list(tmp_path.iterdir()) == [file]  # checks create nothing


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_a_folder_that_takes_no_entry_is_refused_even_for_root():
    # os.access says yes to root on /proc; a folder made there and removed says no
    with pytest.raises(InputError, match="--out /proc/hydroservo-out: cannot be created"):
        options.output_folder("/proc/hydroservo-out", "--out")


@pytest.mark.parametrize(
    "text, parsed",
    [
        ("p90", ("p", 90.0)),
        ("p0", ("p", 0.0)),
        ("p99.5", ("p", 99.5)),
        ("mean", ("mean+std", 0.0)),
        ("mean+std", ("mean+std", 1.0)),
        ("mean+2std", ("mean+std", 2.0)),
    ],
)
def test_statistics(text, parsed):
    assert parse_statistic(text) == parsed


@pytest.mark.parametrize(
    "text",
    ["p", "p101", "pnan", "p-1", "p1_0", "mean+", "mean+-1std", "mean+xstd", "median", "", "P90"],
)
def test_bad_statistics(text):
    with pytest.raises(InputError, match="statistic"):
        parse_statistic(text)
    with pytest.raises(InputError):
        robust_statistic(np.ones(3), text)


@pytest.mark.parametrize(
    "items",
    [
        ["K3=1:1"],
        ["K3=2:1"],
        ["K3=0:1"],
        ["K3=nan:5"],
        ["Q=1:2"],
        ["K3=1:5", "K3=1:6"],
        ["K3"],
        ["K3=1"],
    ],
)
def test_bad_bounds(items):
    with pytest.raises(InputError, match="--bound"):
        parse_bounds(items)


def test_python_api_refuses_bad_options(tmp_path):
    with pytest.raises(InputError, match="seed"):
        hs.optimize("A", seed=-1, max_evals=10)
    with pytest.raises(InputError, match="max_evals"):
        hs.optimize("A", max_evals=0)
    with pytest.raises(InputError, match="bound_factor"):
        hs.optimize("A", bound_factor=1.0, max_evals=10)
    with pytest.raises(InputError, match="gain_margin_db"):
        StabilityRequirement(float("nan"), 45.0)
    with pytest.raises(InputError, match="phase_margin_deg"):
        StabilityRequirement(6.0, -45.0)
    spread = load_uncertainty(SPREAD)
    with pytest.raises(InputError, match="seed"):
        spread.sample(hs.load_machine("paper"), 4, -1)
    design, sim = hs.load_design("B"), hs.Simulation()
    for kwargs, name in (
        ({"samples": 0}, "samples"),
        ({"seed": -1}, "seed"),
        ({"workers": 0}, "workers"),
        ({"scheduler": "foo"}, "scheduler"),
        ({"scheduler": "tcp://127.0.0.1:9"}, "scheduler"),
    ):
        args = {"samples": 4, "seed": 0, **kwargs}
        with pytest.raises(InputError, match=name):
            montecarlo(
                design, spread, args.pop("samples"), args.pop("seed"), sim, tmp_path / "mc", **args
            )
    assert not (tmp_path / "mc").exists()
    from hydroservo.studies.anticipate import anticipate

    with pytest.raises(InputError, match="iterations"):
        anticipate("B", iterations=0)
    with pytest.raises(InputError, match="joint"):
        anticipate("B", method="reversal", joint=True)
