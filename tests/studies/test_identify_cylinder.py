"""identify on the press cylinder: its oil's effective bulk modulus, its moving mass and
its seals' Coulomb friction recovered from a chirp up past its hydraulic natural
frequency (64.6 Hz at mid-stroke: the chirp ``experiment --machine press_cylinder``
writes runs from 3.2 to 96.9 Hz), a step and a reversal, all run on a "measured" press
(the shipped one with those three values changed by 21-27 %) with 0.1 um of Gaussian noise
on the piston positions, and fitted from the shipped press within the ranges an engineer
knows (the mass from the drawings within a factor 2, the bulk modulus between Merritt's
0.5 and 2 GPa); a circle is the held-out validation."""

import json

import numpy as np
import pytest

from hydroservo.model.machine import load_machine
from hydroservo.studies.identify.experiments import drive_chirp_band

# the drive kernel runs here: its first compilation takes about a minute of CPU on a
# fresh clone, so this runs in CI's second step
pytestmark = pytest.mark.slow

TRUTH = {"bulk_modulus": 0.95e9, "mass": 250.0, "friction_coulomb": 380.0}
NOISE_IN = 0.1e-6 / 0.0254  # 0.1 um, in
KINDS = {
    "chirp": [],
    "step": [],
    "reversal": ["--amplitude", "0.02", "--feed", "12", "--cycles", "1"],
    "circle": ["--amplitude", "0.05"],
}


def _noisy_copy(trace, out, seed):
    """The tool's trace with Gaussian noise of NOISE_IN on the measured positions."""
    a = np.genfromtxt(trace, delimiter=",", names=True)
    rng = np.random.default_rng(seed)
    columns = [a["t_s"], a["xc_in"], a["yc_in"]]
    columns += [a[name] + rng.normal(0.0, NOISE_IN, a.size) for name in ("x_in", "y_in")]
    header = "t_s,xc_in,yc_in,x_in,y_in"
    np.savetxt(out, np.column_stack(columns), delimiter=",", header=header, comments="")
    return out


def test_recovers_the_cylinders_bulk_modulus_mass_and_friction(cli, tmp_path):
    """Each value within 2 % or inside its 95 % interval (issue 22's acceptance for the
    ball screw, here for the cylinder)."""
    press = load_machine("press_cylinder")
    low, high = drive_chirp_band(press)
    hydraulic_hz = press.x.plant.natural_frequency() / (2 * np.pi)
    assert low < hydraulic_hz / 10 and high > 1.4 * hydraulic_hz  # the chirp passes it
    truth = tmp_path / "worn.toml"
    truth.write_text(
        'base = "press_cylinder"\n' + "".join(f"{k} = {v!r}\n" for k, v in TRUTH.items())
    )
    measured = {}
    for kind, options in KINDS.items():
        program = tmp_path / f"{kind}.nc"
        made = cli(
            "experiment", "--kind", kind, "--machine", "press_cylinder", *options, "--out", program
        )
        assert made.returncode == 0, made.stderr
        trace = tmp_path / f"{kind}-trace.csv"
        run = ["--contour", program, "--command", program.with_suffix(".csv"), "--trace", trace]
        assert cli("evaluate", "--machine", truth, *run).returncode == 0
        measured[kind] = _noisy_copy(trace, tmp_path / f"{kind}-measured.csv", seed=11)
    result = cli(
        "identify", "--machine", "press_cylinder",
        "--data", measured["chirp"], "--data", measured["step"], "--data", measured["reversal"],
        "--fit", ",".join(TRUTH), "--bound", "mass=100:400", "--bound", "bulk_modulus=5e8:2e9",
        "--validate", measured["circle"], "--out", tmp_path / "out", "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    for key, true in TRUTH.items():
        assert abs(true / getattr(press.x.plant, key) - 1) >= 0.2  # the start is off
        p = found["parameters"][key]
        lo, hi = p["ci95"]
        assert abs(p["value"] / true - 1) < 0.02 or lo <= true <= hi, (key, p, true)
    assert found["chi2_per_dof"] < 1.5 and found["stable"]
    v = found["validation"]  # the identified press predicts the held-out circle better
    assert v["path_error_fit_pct_after"] > v["path_error_fit_pct_before"]
    identified = load_machine(tmp_path / "out" / "machine.toml")
    assert identified.x.plant_name == "cylinder"
    assert identified.x.plant.bulk_modulus == pytest.approx(
        found["parameters"]["bulk_modulus"]["value"]
    )
