"""experiment: each kind writes G-code that reads back as its command table."""

import numpy as np
import pytest

from hydroservo.motion.command import load_command
from hydroservo.motion.loaders import load_contour
from hydroservo.studies.identify.experiments import KINDS


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_writes_gcode_and_its_command(kind, cli, tmp_path):
    out = tmp_path / f"{kind}.nc"
    extra = {"chirp": ["--duration", "0.3"], "step": ["--cycles", "1"]}.get(kind, [])
    extra += ["--cycles", "1"] if kind == "reversal" else []
    result = cli("experiment", "--kind", kind, "--out", str(out), *extra)
    assert result.returncode == 0, result.stderr
    contour = load_contour(out)
    table = load_command(out.with_suffix(".csv"))
    assert table.t[-1] == pytest.approx(contour.duration, rel=1e-9)
    ct, cx, _cy = contour.command_table(contour.duration)
    np.testing.assert_allclose(
        table.at(ct[ct <= contour.duration])[0], cx[ct <= contour.duration], atol=1e-9
    )


def test_a_bad_kind_is_refused_and_nothing_written(cli, tmp_path):
    result = cli("experiment", "--kind", "wiggle", "--out", str(tmp_path / "a.nc"))
    assert result.returncode == 2 and "--kind" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kind, option",
    [
        ("chirp", ["--feed", "-10"]),
        ("chirp", ["--feed", "24"]),
        ("chirp", ["--cycles", "3"]),
        ("circle", ["--duration", "1"]),
        ("ramp", ["--frequencies", "2:80"]),
    ],
)
def test_an_option_the_kind_does_not_use_is_refused(kind, option, cli, tmp_path):
    """Was silently accepted (a chirp has no feed: its speed follows its frequencies)."""
    result = cli("experiment", "--kind", kind, "--out", str(tmp_path / "a.nc"), *option)
    assert result.returncode == 2, result
    assert result.stderr.startswith(f"error: {option[0]}: --kind {kind} does not use it")
    assert list(tmp_path.iterdir()) == []
