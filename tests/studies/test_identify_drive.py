"""identify on an SI drive: a ball screw's mass, k_axial, friction_coulomb and J_motor
recovered from a chirp up past its axial resonance and a reversal, both written by
``hydroservo experiment --machine ballscrew``, run on a "measured" ball screw
(examples/ballscrew-worn.toml: the shipped one with those four values changed by
20-27 %, ``evaluate --trace``) with 0.1 um of Gaussian noise on the table positions, and
fitted from the shipped ball screw; a circle is the held-out validation."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hydroservo.model.machine import load_machine
from hydroservo.studies.identify import identify
from hydroservo.studies.identify.experiments import (
    CHIRP_CURRENT_FRACTION,
    DRIVE_CHORD_S,
    make_motion,
)
from hydroservo.studies.identify.measurement import Measurement

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

TRUTH = Path(__file__).parents[2] / "examples" / "ballscrew-worn.toml"
FITTED = ("mass", "k_axial", "friction_coulomb", "J_motor")
UNITS = {"mass": "kg", "k_axial": "N/m", "friction_coulomb": "N", "J_motor": "kg m^2"}
NOISE_IN = 0.1e-6 / 0.0254  # 0.1 um, in


def _noisy_copy(trace: Path, out: Path, seed: int) -> Path:
    """The tool's trace with Gaussian noise of NOISE_IN on the measured positions."""
    a = np.genfromtxt(trace, delimiter=",", names=True)
    rng = np.random.default_rng(seed)
    columns = [a["t_s"], a["xc_in"], a["yc_in"]]
    columns += [a[name] + rng.normal(0.0, NOISE_IN, a.size) for name in ("x_in", "y_in")]
    np.savetxt(
        out,
        np.column_stack(columns),
        delimiter=",",
        header="t_s,xc_in,yc_in,x_in,y_in",
        comments="",
        fmt="%.12g",
    )
    return out


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """The chirp, the reversal and the circle ``experiment --machine ballscrew`` writes,
    run on the truth machine with ``evaluate --trace`` and made noisy."""
    from hydroservo.cli import main

    work = tmp_path_factory.mktemp("identify-drive")
    kinds = {
        "chirp": [],
        "reversal": ["--amplitude", "0.02", "--feed", "12", "--cycles", "1"],
        "circle": ["--amplitude", "0.05"],
    }
    paths = {}
    for kind, options in kinds.items():
        program = work / f"{kind}.nc"
        argv = ["experiment", "--kind", kind, "--machine", "ballscrew", *options]
        assert main([*argv, "--out", str(program)]) == 0
        trace = work / f"{kind}-trace.csv"
        run = ["--contour", str(program), "--command", str(program.with_suffix(".csv"))]
        argv = ["evaluate", "--machine", str(TRUTH), *run, "--trace", str(trace), "--json"]
        assert main(argv) == 0
        paths[kind] = _noisy_copy(trace, work / f"{kind}-measured.csv", seed=11)
    return paths


@pytest.mark.slow
def test_recovers_the_ball_screw_from_a_chirp_and_a_reversal_with_noise(measured, cli, tmp_path):
    """Issue 22's acceptance: each value within 2 % or inside its 95 % interval."""
    out = tmp_path / "out"
    result = cli(
        "identify",
        "--machine",
        "ballscrew",
        "--data",
        str(measured["chirp"]),
        "--data",
        str(measured["reversal"]),
        "--fit",
        ",".join(FITTED),
        "--validate",
        str(measured["circle"]),
        "--out",
        str(out),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    truth, shipped = load_machine(TRUTH), load_machine("ballscrew")
    for key in FITTED:
        true = getattr(truth.x.plant, key)
        assert abs(true / getattr(shipped.x.plant, key) - 1) >= 0.199  # the start is off
        p = found["parameters"][key]
        lo, hi = p["ci95"]
        print(f"{key}: {p['value']:.6g} [{lo:.6g}, {hi:.6g}], true {true:g}")
        assert abs(p["value"] / true - 1) < 0.02 or lo <= true <= hi, (key, p, true)
        assert p["unit"] == UNITS[key]
    assert found["chi2_per_dof"] < 1.5  # the identified machine explains the data
    assert found["stable"]
    v = found["validation"]  # and predicts the held-out circle better than the start
    print({k: v[k] for k in v if "fit_pct" in k})
    for what in ("following_error", "path_error"):
        assert v[f"{what}_fit_pct_after"] > v[f"{what}_fit_pct_before"]
    assert v["path_error_fit_pct_after"] > 99
    # the identified machine is an SI machine file every command reads
    identified = load_machine(out / "machine.toml")
    assert identified.drive and identified.x.plant_name == "ballscrew"
    assert identified.x.plant.mass == pytest.approx(found["parameters"]["mass"]["value"])
    assert "| mass (kg) |" in (out / "report.md").read_text()
    assert cli("evaluate", "--machine", str(out / "machine.toml")).returncode == 0


def _small_measurement(path: Path, signals: str = "x,y") -> Path:
    """A short measurement file (the checks refuse before any simulation)."""
    t = np.arange(20) * 1e-3
    xc = 1e-3 * np.sin(2 * math.pi * 5 * t)
    columns = [t, xc, 0 * t] + [xc for _ in signals.split(",")]
    header = "t_s,xc_in,yc_in," + ",".join(
        {"x": "x_in", "y": "y_in", "px": "px_psi"}[s] for s in signals.split(",")
    )
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="")
    return path


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--fit", "mass,TF"],
            "--fit: 'TF' is not a value of plant ballscrew (its keys: friction_coulomb,",
        ),
        (["--fit", "cycle_velocity"], "--fit cycle_velocity: a sampling period"),
        (
            ["--fit", "lead", "--bound", "lead=0.01:0.5"],
            "--bound lead=0.01:0.5: outside its physical range (> 0 and <= 0.2 m/rev)",
        ),
        (["--fit", "mass", "--design", "A"], "key 'K1': not a key of controller cascade"),
    ],
)
def test_a_value_the_drive_does_not_have_is_refused_in_one_line(args, message, cli, tmp_path):
    data = _small_measurement(tmp_path / "m.csv")
    out = tmp_path / "out"
    result = cli("identify", "--machine", "ballscrew", "--data", str(data), *args, "--out", out)
    assert result.returncode == 2, result
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_a_pressure_measured_on_a_drive_is_refused(cli, tmp_path):
    data = _small_measurement(tmp_path / "m.csv", "x,y,px")
    result = cli("identify", "--machine", "ballscrew", "--data", str(data), "--fit", "mass")
    assert result.returncode == 2
    assert "signal px: a drive axis has none" in result.stderr


def test_the_ball_screw_chirp_rises_past_its_resonance_within_the_current_limit():
    machine = load_machine("ballscrew")
    plant = machine.x.plant
    resonance_hz = max(plant.resonance()) / (2 * math.pi)  # 112.7 Hz
    motion = make_motion("chirp", duration=1.0, machine="ballscrew")
    command = motion.command
    step = np.diff(command.t)
    assert np.allclose(step, DRIVE_CHORD_S, rtol=1e-3)
    # the last turn of the circle: its period is 1/(1.5 resonance)
    phase = np.unwrap(np.arctan2(command.xc, command.yc + command.xc.max()))
    frequency = np.gradient(phase, command.t) / (2 * math.pi)
    assert frequency[-50:].mean() == pytest.approx(1.5 * resonance_hz, rel=0.01)
    assert frequency[5:50].mean() < resonance_hz / 15
    # its commanded acceleration asks at most half the current limit of the rigid axis
    velocity = np.diff(command.xc) / step * 0.0254
    accel = np.abs(np.diff(velocity) / step[1:])
    current = accel.max() * plant.current_per_acceleration
    assert current <= CHIRP_CURRENT_FRACTION * plant.current_max * 1.01
    assert current >= 0.8 * CHIRP_CURRENT_FRACTION * plant.current_max  # not needlessly small
    # the paper's chirp is the paper's as before
    assert make_motion("chirp").gcode == make_motion("chirp", machine="paper").gcode


def _chirp_measurement(truth, seed: int, duration: float = 0.6) -> Measurement:
    """A short chirp up past the resonance, run on ``truth`` (with its own controller
    values), noisy positions."""
    from hydroservo.model.axes import as_drive_design
    from hydroservo.simulation.run import Simulation

    motion = make_motion("chirp", duration=duration, machine=truth)
    command = motion.command
    sim = Simulation(truth, motion.contour, dt=2e-4, time_limit=command.t[-1] + 0.01)
    samples, status = sim.follow(
        as_drive_design(truth), command, command.t[-1], start_velocity=(0.0, 0.0)
    )
    assert status == "time limit reached"
    rng = np.random.default_rng(seed)
    t = samples["t"]
    signals = {a: samples[a] + rng.normal(0.0, NOISE_IN, t.size) for a in ("x", "y")}
    return Measurement("chirp", t, samples["xc"], samples["yc"], signals, np.arange(t.size) + 2)


@pytest.mark.slow
def test_a_controller_gain_is_fitted_with_the_plant(tmp_path):
    """The velocity loop's Kp the drive really ran with (1.8, the design says 1.5) fitted
    with the table mass; the identified machine file keeps it as its controller start."""
    shipped = load_machine("ballscrew")
    truth = shipped.replace(mass=560.0)
    truth = truth.model_copy(
        update={name: _with_controller(axis, Kp=1.8) for name, axis in zip("xy", truth.axes)}
    )
    result = identify(
        [_chirp_measurement(truth, seed=3)],
        machine=shipped,
        fit_names=("mass", "Kp"),
        global_evaluations=0,
    )
    for key, true in (("mass", 560.0), ("Kp", 1.8)):
        p = result[key]
        assert abs(p.value / true - 1) < 0.02 or p.ci95[0] <= true <= p.ci95[1], p
    assert result["Kp"].start == pytest.approx(1.5)
    assert result["Kp"].unit == "A s/rad"  # of a rotary motor
    result.save(tmp_path)
    identified = load_machine(tmp_path / "machine.toml")
    assert dict(identified.x.controller_start)["Kp"] == pytest.approx(result["Kp"].value)


def _with_controller(axis, **values):
    import dataclasses

    start = {**dict(axis.controller_start), **values}
    return dataclasses.replace(axis, controller_start=tuple(sorted(start.items())))
