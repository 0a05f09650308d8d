"""Timed command tables as an input: interpolation, short tables, malformed CSV."""

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.motion.command import CommandTable, command_from_contour, load_command


def test_contour_as_a_table_gives_the_same_result():
    sim = hs.Simulation()
    exact = command_from_contour(sim.contour, sim.time_limit)
    for name in ("A", "B"):
        assert sim.run(name, exact).index == pytest.approx(sim.run(name).index, rel=1e-6)


def test_linear_interpolation_between_rows():
    table = CommandTable(
        np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0, 0.0]), np.array([1.0, 1.0, 5.0])
    )
    x, y = table.at(np.array([-1.0, 0.5, 2.0, 4.0]))
    assert x.tolist() == [0.0, 1.0, 1.0, 0.0] and y.tolist() == [1.0, 1.0, 3.0, 5.0]


def test_coarse_table_is_interpolated_in_the_kernel():
    """A table of the paper's command at 1 ms rows is the contour up to the arc's chords."""
    sim = hs.Simulation()
    coarse = command_from_contour(sim.contour, sim.time_limit, dt=1e-3)
    assert sim.run("A", coarse).index == pytest.approx(sim.run("A").index, rel=2e-3)


def test_table_shorter_than_the_run_holds_its_last_row():
    sim = hs.Simulation()
    full = command_from_contour(sim.contour, sim.time_limit, dt=1e-3)
    keep = full.t <= 0.7
    short = CommandTable(full.t[keep], full.xc[keep], full.yc[keep])
    ev = sim.run("A", short)
    assert not ev.completed and ev.reason == "time limit reached"
    assert ev.trace.xc[-1] == pytest.approx(short.xc[-1]) and ev.trace.yc[-1] == pytest.approx(
        short.yc[-1]
    )


def test_csv_round_trip(tmp_path):
    sim = hs.Simulation()
    table = command_from_contour(sim.contour, sim.time_limit, dt=1e-3)
    table.write_csv(tmp_path / "c.csv")
    again = load_command(tmp_path / "c.csv")
    assert np.allclose(again.t, table.t) and np.allclose(again.xc, table.xc, atol=1e-12)


@pytest.mark.parametrize(
    "text, message",
    [
        ("time,x,y\n0,0,0\n1,1,1\n", "line 1: expected the header t,xc,yc"),
        ("t,xc,yc\n0,0,0\n1,abc,1\n", "line 3: not a number"),
        ("t,xc,yc\n0,0,0\n0,1,1\n", "line 3: time 0.0 does not increase"),
        ("t,xc,yc\n0,0,0\n1,1\n", "line 3: expected 3 values"),
        ("t,xc,yc\n0,0,0\n1,nan,1\n", "line 3: values must be finite"),
        ("t,xc,yc\n0,0,0\n", "at least two rows"),
    ],
)
def test_malformed_csv(tmp_path, text, message, cli):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(hs.InputError, match=message):
        load_command(path)
    result = cli("evaluate", "--design", "B", "--command", path)
    assert result.returncode == 2 and message.split(":")[0] in result.stderr
    assert result.stderr.startswith("error: ") and len(result.stderr.splitlines()) == 1
