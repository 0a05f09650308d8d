"""Planned motion on the SI drive axes (issue 22): ``plan`` within a drive machine's
motion limits, and the runs of a machine with limits following the planned command."""

import numpy as np
import pytest

import hydroservo as hs
from drive_combinations import PID, PID_PERIOD_S
from hydroservo.motion.command import load_command
from hydroservo.motion.planner import MotionLimits

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

LIMITS = """
max_velocity_in_per_s = 20.0
max_acceleration_in_per_s2 = 8.0
max_jerk_in_per_s3 = 400.0
blend_tolerance_in = 0.001
"""


def limited(tmp_path, plant, controller):
    lines = [f'base = "{plant}"', LIMITS]
    if controller == "pid":
        lines += ['controller = "pid"', f"servo_period = {PID_PERIOD_S}"]
        lines += [f"{k} = {v!r}".replace("'", '"') for k, v in PID[plant].items()]
    path = tmp_path / f"{plant}_{controller}_limited.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("controller", ["cascade", "pid"])
@pytest.mark.parametrize("plant", ["ballscrew", "linear_motor"])
def test_plan_keeps_a_drive_machines_limits(cli, tmp_path, plant, controller):
    machine = limited(tmp_path, plant, controller)
    table = tmp_path / "planned.csv"
    done = cli("plan", "paper", "--machine", machine, "--out", table, "--json")
    assert done.returncode == 0, done.stderr
    command = load_command(table)
    dt = np.diff(command.t)
    for values in (command.xc, command.yc):
        acceleration = np.diff(np.diff(values) / dt) / dt[1:]
        assert np.max(np.abs(acceleration)) <= 8.0 * 1.02
    assert MotionLimits.from_machine(hs.load_machine(machine)).acceleration == (8.0, 8.0)


def test_a_drive_with_limits_runs_the_planned_command(tmp_path):
    machine = hs.load_machine(limited(tmp_path, "ballscrew", "cascade"))
    planned = hs.Simulation(machine).run(None)
    plain = hs.Simulation("ballscrew").run(None)
    assert planned.completed and plain.completed
    assert planned.t_f > plain.t_f  # the acceleration limit stretches the run
    assert planned.index != plain.index


def test_plan_without_limits_says_which_to_give(cli, tmp_path):
    refused = cli("plan", "paper", "--machine", "ballscrew", "--out", tmp_path / "p.csv")
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    assert "--accel and --jerk" in refused.stderr
    given = cli(
        "plan", "paper", "--machine", "ballscrew", "--accel", "50", "--jerk", "5000",
        "--out", tmp_path / "p.csv",
    )  # fmt: skip
    assert given.returncode == 0, given.stderr
