"""The compensations on SI drive axes (issue 22): backlash compensation takes out the
circle's backlash step, the quadrant pulse the reversal spike of a friction-heavy axis,
cross-coupling the contour error of axes that lag differently, under the cascade, the
PID and the cylinder's P + feedforward alike (docs/guides/drives.md)."""

import numpy as np
import pytest

import hydroservo as hs
from drive_combinations import drive_machine
from hydroservo.model import axes
from hydroservo.model.machine import Machine
from hydroservo.studies.circle import simulate_circular_test

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

GAP_M = 10e-6
# a pulse that cuts the spike of the friction-heavy screw below (found on its ballbar test)
PULSE = {
    "quadrant_gain_s": 0.5,
    "quadrant_tau_s": 0.02,
    "quadrant_hold_s": 0.01,
    "quadrant_max_m_per_s": 1e-3,
}


def _circle(machine, values):
    return simulate_circular_test(axes.drive_design(machine, values), machine, 1.0, 40.0, "ccw")


def test_backlash_compensation_of_the_gaps_size_takes_out_most_of_the_step():
    worn = {"backlash": GAP_M, "position_feedback": "motor"}  # the encoder through the screw
    machine = Machine.from_mapping(worn, source="worn.toml", base=hs.load_machine("ballscrew"))
    before = _circle(machine, {}).figures["backlash"]
    after = _circle(machine, {"backlash_um": GAP_M * 1e6}).figures["backlash"]  # um spelling
    for axis in ("x_in", "y_in"):
        assert before[axis] * 0.0254 == pytest.approx(GAP_M, rel=0.25)  # the gap, as seen
        assert abs(after[axis]) < 0.25 * before[axis]


def test_the_quadrant_pulse_cuts_the_reversal_spike_of_a_friction_heavy_axis():
    heavy = {"friction_coulomb": 600.0}  # N: four times the shipped guides'
    machine = Machine.from_mapping(heavy, source="heavy.toml", base=hs.load_machine("ballscrew"))

    def spike(values):
        spikes = _circle(machine, values).figures["reversal_spikes"]
        return max(abs(s["height_in"]) for s in spikes)

    assert spike(PULSE) < 0.4 * spike({})


LAGGING_Y = {"cascade": ("Kv", 0.6), "pid": ("P", 0.5), "p_ff": ("Kv", 0.6)}


@pytest.mark.parametrize("controller", ["cascade", "pid", "p_ff"])
def test_each_controller_takes_the_compensations(controller):
    """On axes that lag differently (y's position gain lower) cross-coupling cuts the
    contour error; the quadrant pulse and the backlash offset reach the controller."""
    base = hs.load_machine("press_cylinder") if controller == "p_ff" else None
    base = base or drive_machine("ballscrew", controller)
    key, factor = LAGGING_Y[controller]
    slower = {"y": {key: factor * dict(base.y.controller_start)[key]}}
    machine = Machine.from_mapping(slower, source="lagging.toml", base=base)
    sim = hs.Simulation(machine, "paper")
    none = sim.run(axes.drive_design(machine))
    coupled = sim.run(axes.drive_design(machine, {"ccc_gain": 1.0}))
    assert none.completed and coupled.completed
    assert coupled.index < 0.6 * none.index
    assert coupled.max_abs_error < none.max_abs_error
    pulsed = sim.run(axes.drive_design(machine, {**PULSE, "backlash_m": GAP_M}))
    assert pulsed.completed
    assert not np.array_equal(pulsed.trace.y, none.trace.y)


def test_a_run_in_chunks_carries_the_compensations_memory_across_them():
    worn = {"backlash": GAP_M, "position_feedback": "motor", "y": {"Kv": 25.0}}
    machine = Machine.from_mapping(worn, source="worn.toml", base=hs.load_machine("ballscrew"))
    all_on = {**PULSE, "backlash_m": GAP_M, "ccc_gain": 0.5, "ccc_integral_per_s": 10.0}
    design = axes.drive_design(machine, all_on)
    whole = hs.Simulation(machine, "paper", keep_trace=True, chunk_steps=10**7).run(design)
    chunked = hs.Simulation(machine, "paper", keep_trace=True, chunk_steps=500).run(design)
    assert chunked.index == whole.index
    np.testing.assert_array_equal(chunked.trace.x, whole.trace.x)


def test_optimize_tunes_them_on_the_command_line_and_resumes(cli, tmp_path):
    out = tmp_path / "run"
    args = ("optimize", "--machine", "ballscrew", "--out", out)
    first = cli(*args, "--compensations", "quadrant,ccc", "--max-evals", "12")
    assert first.returncode == 0, first.stderr
    best = axes.as_drive_design(hs.load_machine("ballscrew"), out / "best.toml")
    assert best.compensation.quadrant_tau_s > 0  # the tuned keys in its design file
    again = cli(*args, "--resume", "--max-evals", "16", "--json")  # the stored compensations
    assert again.returncode == 0, again.stderr
    assert '"ccc_gain"' in again.stdout
