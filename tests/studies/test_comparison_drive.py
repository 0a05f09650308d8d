"""The comparison table on the SI drive axes (issue 22): its rows are the drive's own (the
commands, the cascade's feedforward, the loop's gains, its compensations), scored on the
plant's perturbed machines."""

import json
import math

import pytest

from drive_combinations import drive_machine, machine_file
from hydroservo.model import contracts
from hydroservo.model.controllers.compensation import DriveCompensation
from hydroservo.studies.anticipate.robustness import perturbations_of
from hydroservo.studies.comparison import (
    DRIVE_COMPENSATION_ROWS,
    DRIVE_FEEDFORWARD_LABEL,
    DRIVE_LOOP_LABEL,
    compare,
)

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow


@pytest.mark.slow
def test_the_rows_of_a_ball_screw_cascade():
    machine = drive_machine("ballscrew", "cascade")
    result = compare(None, machine, evals=12, anticipation=False)
    labels = [r.label for r in result.rows]
    compensations = [label for label, _ in DRIVE_COMPENSATION_ROWS]
    assert labels == ["none", DRIVE_FEEDFORWARD_LABEL, DRIVE_LOOP_LABEL, *compensations]
    none, feedforward, loop, pulse, coupled, every = result.rows
    assert set(feedforward.keys) == {"ff_velocity"} and feedforward.keys["ff_velocity"] > 0.5
    assert set(loop.keys) == {"Kv", "Kp", "Tn"}
    assert feedforward.max_error_in < 0.5 * none.max_error_in
    assert loop.max_error_in <= none.max_error_in
    for row in (pulse, coupled, every):  # the compensations tuned, the loop's values held
        assert row.keys and set(row.keys) <= set(contracts.keys(DriveCompensation))
    assert "ccc_gain" in coupled.keys
    assert coupled.max_error_in < none.max_error_in  # the y axis reverses at the corner
    assert result.perturbations == perturbations_of(machine)
    for row in result.rows:  # the worst perturbed machine is no better than the nominal
        assert row.worst_max_error_in >= 0.99 * row.max_error_in


@pytest.mark.slow
def test_a_pid_has_no_feedforward_row_and_a_command_on_the_command_line(cli, tmp_path):
    machine = machine_file(tmp_path, "linear_motor", "pid")
    done = cli("compare", "--machine", machine, "--evals", "8", "--no-anticipation", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    rows = {r["label"]: r for r in data["rows"]}
    assert rows[DRIVE_FEEDFORWARD_LABEL]["note"].startswith("the cascade's")
    assert set(rows[DRIVE_LOOP_LABEL]["keys"]) == {"P", "I", "D"}
    assert math.isfinite(rows["none"]["index"])
    assert [p["key"] for p in data["perturbations"]][:2] == ["mass", "mass"]
