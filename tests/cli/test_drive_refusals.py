"""What cannot apply to an SI drive combination is refused in one line (exit status 2),
never a traceback (issue 22): the paper's designs, keys and compensations, its studies of
its own servo, an uncertainty of the paper's keys, a time step between the controller's
cycles."""

import pytest

from drive_combinations import machine_file

REFUSED = [
    (["evaluate", "--design", "A"], "key 'K1': not a key of controller"),
    (["evaluate", "--set", "K1=2"], "key 'K1'"),
    (["margins", "--design", "B"], "not a key of controller"),
    (["circle", "--design", "A"], "not a key of controller"),
    (["response", "--design", "A"], "not a key of controller"),
    (["response", "--dt", "3e-4"], "whole number of its velocity cycles"),
    (["sensitivity", "--design", "A"], "not a key of controller"),
    (["compare", "--design", "A"], "not a key of controller"),
    (["tune", "--design", "B", "--no-browser"], "not a key of controller"),
    (["montecarlo", "--uncertainty", "10pct", "--samples", "2"], "key 'JL' is not a value"),
    (["optimize", "--out", "{tmp}/o", "--options", "ff"], "the paper's compensations"),
    (["optimize", "--out", "{tmp}/o", "--parameters", "K1"], "--parameters: 'K1'"),
    (["optimize", "--out", "{tmp}/o", "--parameters", "ff_velocity"], "starts at 0"),
    (["anticipate", "--method", "feedforward", "--joint", "--out", "{tmp}/a"], "joint:"),
    (["calibrate", "--out", "{tmp}/c"], "calibrate fits the paper servo's"),
    (["reproduce", "--out", "{tmp}/r"], "reproduce is the paper's study"),
    (["plan", "paper", "--out", "{tmp}/p.csv"], "give --accel and --jerk"),
]


@pytest.mark.parametrize(("args", "message"), REFUSED, ids=[" ".join(a)[:40] for a, _ in REFUSED])
def test_a_ball_screw_refuses_what_does_not_apply(cli, tmp_path, args, message):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    result = cli(*args[:1], "--machine", "ballscrew", *args[1:])
    assert result.returncode == 2, result.stdout
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert message in result.stderr and "Traceback" not in result.stderr


def test_a_pid_refuses_the_cascades_keys_and_feedforward_method(cli, tmp_path):
    machine = machine_file(tmp_path, "linear_motor", "pid")
    for args, message in (
        (["evaluate", "--set", "Kv=50"], "not a key of controller pid"),
        (["anticipate", "--method", "feedforward", "--out", str(tmp_path / "a")], "FF1"),
        (["optimize", "--out", str(tmp_path / "o"), "--parameters", "P,FF3"], "starts at 0"),
    ):
        result = cli(*args[:1], "--machine", machine, *args[1:])
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        assert message in result.stderr
