"""Uncertain SI drive machines (issue 22): uncertainty files of a plant's values, Monte
Carlo, sensitivities and the robust optimization on the ball screw and the linear motor
under the cascade and LinuxCNC's PID."""

import json
import math

import pytest

from drive_combinations import COMBINATIONS, drive_machine, machine_file
from hydroservo.errors import InputError
from hydroservo.simulation.run import Simulation
from hydroservo.studies.montecarlo import montecarlo
from hydroservo.studies.robust import RobustSimulation
from hydroservo.studies.sensitivity import sensitivity
from hydroservo.studies.uncertainty import load_uncertainty, sample_machines

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

SPREAD = """
[mass]
distribution = "normal"
std_percent = 10
[friction_coulomb]
distribution = "uniform"
percent = 30
"""


@pytest.fixture
def spread(tmp_path):
    path = tmp_path / "spread.toml"
    path.write_text(SPREAD)
    return load_uncertainty(path)


def test_a_plants_values_are_drawn_and_put_in_place(spread):
    machine = drive_machine("ballscrew", "cascade")
    values = spread.sample(machine, 200, seed=3)
    masses = [v["x"]["mass"] for v in values]
    assert sum(masses) / len(masses) == pytest.approx(machine.x.plant.mass, rel=0.03)
    assert min(masses) < 0.95 * machine.x.plant.mass < 1.05 * machine.x.plant.mass < max(masses)
    friction = [v["x"]["friction_coulomb"] for v in values]
    nominal = machine.x.plant.friction_coulomb
    assert 0.7 * nominal <= min(friction) and max(friction) <= 1.3 * nominal
    sampled = sample_machines(machine, values[:3])
    for machine_i, v in zip(sampled, values):
        assert machine_i.x.plant.mass == v["x"]["mass"] == machine_i.y.plant.mass
        assert machine_i.x.plant.k_axial == machine.x.plant.k_axial  # the rest kept
        assert machine_i.x.controller_start == machine.x.controller_start


def test_the_shipped_drive_spreads_fit_their_plants():
    for name, plants in (
        ("drive_10pct", ("ballscrew", "linear_motor")),
        ("ballscrew_10pct", ("ballscrew",)),
    ):
        spread = load_uncertainty(name)
        for plant in plants:
            values = spread.sample(drive_machine(plant, "cascade"), 4, seed=0)
            assert set(values[0]["x"]) == set(spread.parameters)


@pytest.mark.parametrize(
    ("machine_name", "text", "message"),
    [
        ("ballscrew", "[JL]\ndistribution = 'normal'\nstd_percent = 10\n", "key 'JL' is not"),
        ("linear_motor", "[k_axial]\ndistribution = 'uniform'\npercent = 5\n", "plant linear_"),
        ("paper", "[mass]\ndistribution = 'uniform'\npercent = 5\n", "the paper's servo"),
    ],
)
def test_a_key_the_plant_does_not_have_is_refused_in_one_line(
    tmp_path, machine_name, text, message
):
    path = tmp_path / "u.toml"
    path.write_text(text)
    spread = load_uncertainty(path)  # every plant's keys are known to the file
    machine = Simulation(machine_name).machine
    with pytest.raises(InputError, match=message) as caught:
        spread.sample(machine, 2, seed=0)
    assert "\n" not in str(caught.value) and "u.toml" in str(caught.value)


def test_an_unknown_key_names_every_plants_keys(tmp_path):
    path = tmp_path / "u.toml"
    path.write_text("[mas]\ndistribution = 'uniform'\npercent = 5\n")
    with pytest.raises(InputError, match=r"unknown parameter 'mas'.*ballscrew: .*k_axial"):
        load_uncertainty(path)


@pytest.mark.parametrize(("plant", "controller"), COMBINATIONS)
def test_montecarlo_on_each_combination(spread, plant, controller):
    machine = drive_machine(plant, controller)
    result = montecarlo(None, spread, samples=4, seed=1, machine=machine)
    stats = result.statistics
    assert stats["completed"] == 4
    indices = [r["index"] for r in result.results]
    assert len(set(indices)) == 4  # each machine its own
    assert all(set(d["x"]) == {"mass", "friction_coulomb"} for d in result.draws)
    nominal = Simulation(machine).run(None).index
    assert min(indices) < 1.5 * nominal and max(indices) > 0.5 * nominal


def test_sensitivities_of_a_ball_screw_cascade():
    machine = drive_machine("ballscrew", "cascade")
    result = sensitivity(None, machine=machine)
    names = {r["parameter"]: r["kind"] for r in result.rows}
    assert names["Kv"] == names["Tn"] == "design" and names["k_axial"] == "machine"
    assert "cycle_velocity" not in names and "JL" not in names
    # the loop gain is Kp times the torque constant: below the current limit they act
    # alike on everything the run measures
    assert result.of("Kp") == pytest.approx(result.of("torque_constant"), rel=1e-3, abs=1e-6)
    assert abs(result.of("Kv")) == max(abs(r["values"][0]) for r in result.rows)
    assert result.of("backlash") == 0.0 and result.of("current_max") == 0.0  # 0 and 40 A
    assert result.of("ff_velocity") == 0.0  # off: nothing to scale


def test_sensitivities_of_a_linear_motor_pid():
    result = sensitivity(None, machine=drive_machine("linear_motor", "pid"))
    names = {r["parameter"] for r in result.rows}
    assert {"P", "I", "D", "FF1", "force_constant", "mass"} <= names
    assert "servo_period" not in names
    assert math.isfinite(result.of("P")) and result.of("P") != 0.0


@pytest.mark.slow
def test_the_robust_optimization_runs_on_sampled_drives(spread):
    from hydroservo.studies.optimize import optimize

    machine = drive_machine("ballscrew", "cascade")
    with RobustSimulation.sampled(Simulation(machine), spread, samples=3, seed=2) as robust:
        assert [m.x.plant.mass for m in robust.machines] != [machine.x.plant.mass] * 3
        result = optimize(None, method="nelder-mead", simulation=robust, max_evals=8)
    assert result.success and math.isfinite(result.fun)
    assert set(result.parameters) == {"Kv", "Kp", "Tn"}


def test_montecarlo_and_sensitivity_commands(cli, tmp_path):
    pid = machine_file(tmp_path, "linear_motor", "pid")
    done = cli("montecarlo", "--machine", pid, "--uncertainty", "drive_10pct", "--samples", "3")
    assert done.returncode == 0, done.stderr
    assert "Monte Carlo: 3 machines" in done.stdout
    refused = cli("montecarlo", "--machine", "ballscrew", "--uncertainty", "10pct")
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1
    assert "key 'JL' is not a value of plant ballscrew" in refused.stderr
    tornado = tmp_path / "tornado.png"
    ran = cli("sensitivity", "--machine", "ballscrew", "--plot", tornado, "--json")
    assert ran.returncode == 0, ran.stderr
    rows = {r["parameter"] for r in json.loads(ran.stdout)["rows"]}
    assert {"k_axial", "Kv"} <= rows and tornado.stat().st_size > 5000


@pytest.mark.slow
def test_the_robust_optimization_command(cli, tmp_path):
    robust = cli(
        "optimize",
        "--machine",
        "ballscrew",
        "--out",
        tmp_path / "opt",
        "--method",
        "nelder-mead",
        "--max-evals",
        "8",
        "--uncertainty",
        "ballscrew_10pct",
        "--robust-samples",
        "2",
    )
    assert robust.returncode == 0, robust.stderr
    assert "optimum I" in robust.stdout
