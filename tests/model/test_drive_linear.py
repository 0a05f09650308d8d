"""The sampled drive axes in their linear limit: the compiled nonlinear kernel against the
discrete linearisation (step, ramp, stepped sine), and the two-mass resonances against
their formulas (issue 22's acceptance)."""

import dataclasses
import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model import axes
from hydroservo.model.machine import Machine
from hydroservo.model.stability.discrete import frequency_response
from hydroservo.model.stability.drive_linear import drive_loops, drive_margins, linear_response
from hydroservo.simulation.axis_runs import DriveRuns

# every test here runs the drive kernel: its first compilation takes about a minute of
# CPU on a fresh clone, so these run in CI's second step (the fast suite's budget)
pytestmark = pytest.mark.slow

INCH = 0.0254
CYCLE = 125e-6

VARIANTS = {
    "plain": {},
    "motor feedback, slower position loop": {
        "position_feedback": "motor",
        "cycle_position": 4 * CYCLE,
    },
    "feedforward, filter, notch": {
        "ff_velocity": 0.6,
        "ff_accel": 0.4,
        "setpoint_filter_s": 5e-4,
        "notch_hz": [113.0],
        "notch_width_hz": [40.0],
        "notch_depth_db": [15.0],
    },
    "P-only velocity loop": {"Tn": math.inf},
}


def linear_machine(name="ballscrew"):
    return hs.load_machine(name).linear_limit()


def simulate(machine, design, command_m, status=3, cycle=CYCLE):
    """The table position (m) of the x axis at each controller cycle, the compiled
    kernel following ``command_m`` (one value per cycle) from rest at 0; it must end
    with ``status`` (3: at its time limit, 2: diverged)."""
    runs = DriveRuns(machine)
    n = command_m.size
    t = np.arange(n) * cycle
    xy = np.vstack([command_m / INCH, np.zeros(n)])
    half = 0.5 * cycle * np.arange(2 * n + 1)
    grid = np.vstack([np.interp(half, t, xy[0]), np.interp(half, t, xy[1])])
    rows = runs.rows(design)
    y0, modes = runs.initial_state(rows, (0.0, 0.0), (0.0, 0.0), design)
    out = np.empty((7, n))
    finish = np.array([0.0, 0.0, 1.0, 0.0, math.inf])
    args = (rows, y0, modes, t, xy, grid, np.empty(0), cycle, runs.substeps(design, cycle))
    count, ended, _ = runs.simulate(
        *args, (n - 1) * cycle, finish, 1.0, out, 0, -1, None, np.zeros((3, 6)), grid
    )
    assert ended == status and (count == n or status != 3)
    return out[1, :count] * INCH


@pytest.mark.parametrize("machine_name", ["ballscrew", "linear_motor"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_step_and_ramp_follow_the_linearisation(machine_name, variant):
    machine = linear_machine(machine_name)
    values = dict(VARIANTS[variant])
    if machine_name == "linear_motor":  # no resonance to notch (a notch at 113 Hz, inside
        for key in ("notch_hz", "notch_width_hz", "notch_depth_db"):  # its velocity loop's
            values.pop(key, None)  # bandwidth, leaves it 9 deg of phase margin)
    design = axes.drive_design(machine, values)
    n = 2400  # 0.3 s
    step = np.full(n, 1e-4)
    step[0] = 0.0
    ramp = 0.01 * CYCLE * np.arange(n)  # 10 mm/s
    for command, scale in ((step, 1e-4), (ramp, None)):
        expected = linear_response(machine.x.plant, design.x, command)
        got = simulate(machine, design, command)
        scale = scale or np.max(np.abs(command - expected))  # the ramp's lag
        assert np.max(np.abs(got - expected)) / scale < 0.005
    assert abs(expected[-1] - ramp[-1]) > 0.5 * scale  # the ramp's response lags
    if math.isfinite(design.x.Tn):  # a PI velocity loop: the lag is v (1 - ff)/Kv
        lag = 0.01 * (1 - design.x.ff_velocity) / design.x.Kv
        assert ramp[-1] - got[-1] == pytest.approx(lag, rel=0.01)


def test_the_two_mass_resonances_match_their_formulas():
    plant = hs.load_machine("ballscrew").x.plant
    undamped = dataclasses.replace(plant.linear_limit(), c_axial=0.0, friction_viscous=0.0)
    a = undamped.state_space()[0]
    # the mechanics alone: motor torque -> motor speed (states x, v, theta, omega)
    mech = a[:4, :4]
    torque = a[:4, 4:5] / undamped.torque_constant
    poles = np.linalg.eigvals(mech)
    resonance = max(abs(p.imag) for p in poles)
    from scipy import signal

    num, _ = signal.ss2tf(mech, torque, np.array([[0.0, 0.0, 0.0, 1.0]]), np.zeros((1, 1)))
    zeros = np.roots(np.trim_zeros(num[0], "f"))
    antiresonance = max(abs(z.imag) for z in zeros)
    k, m, r, J = undamped.k_axial, undamped.mass, undamped.radius, undamped.J_motor
    assert antiresonance == pytest.approx(math.sqrt(k / m), rel=0.01)
    assert resonance == pytest.approx(math.sqrt(k * (1 / (J / r**2) + 1 / m)), rel=0.01)
    assert (antiresonance, resonance) == pytest.approx(undamped.resonance(), rel=1e-9)


def test_the_stepped_sine_matches_the_closed_loop_up_to_the_resonance():
    machine = linear_machine()
    design = axes.drive_design(machine)
    closed = drive_loops(machine.x.plant, design.x).closed
    resonance_hz = machine.x.plant.resonance()[1] / (2 * math.pi)
    amplitude = 1e-5
    for f in (2.0, 10.0, 30.0, 60.0, 90.0, resonance_hz):
        periods = 6
        settle = max(0.25, 3 / f)
        n = int((settle + periods / f) / CYCLE)
        t = np.arange(n) * CYCLE
        got = simulate(machine, design, amplitude * np.sin(2 * math.pi * f * t))
        last = t >= t[-1] - periods / f
        basis = np.column_stack(
            [np.sin(2 * math.pi * f * t[last]), np.cos(2 * math.pi * f * t[last])]
        )
        (s, c), *_ = np.linalg.lstsq(basis, got[last], rcond=None)
        measured = complex(s, c) / amplitude  # the response to sin: s sin + c cos
        expected = frequency_response(closed, [2 * math.pi * f])[0]
        assert abs(measured) == pytest.approx(abs(expected), rel=0.02), f
        phase = math.degrees(np.angle(measured / expected))
        assert abs(phase) < 2.0, f


def test_the_margins_of_the_shipped_ballscrew():
    machine = hs.load_machine("ballscrew")
    design = axes.drive_design(machine)
    margins = drive_margins(machine.x.plant, design.x)
    assert margins.velocity.closed_loop_stable and margins.position.closed_loop_stable
    # the velocity loop crosses over below the axial resonance (113 Hz), the position
    # loop at about Kv
    assert 20.0 < margins.velocity.gain_crossover_hz < 100.0
    assert margins.position.gain_crossover == pytest.approx(design.x.Kv, rel=0.15)
    assert margins.velocity.phase_margin_deg > 45 and margins.position.phase_margin_deg > 45


def test_too_much_velocity_gain_is_unstable_in_both():
    machine = linear_machine()
    design = axes.drive_design(machine, {"Kp": 40.0})
    margins = drive_margins(machine.x.plant, design.x)
    assert not margins.velocity.closed_loop_stable
    got = simulate(machine, design, np.full(8000, 1e-6), status=2)
    assert np.max(np.abs(got)) > 0.02  # the run grows (1 in off the command) and diverges


PID = {
    "linear_motor": {"P": 23000.0, "I": 3e5, "D": 250.0, "FF1": 150.0, "FF2": 1.5},
    "ballscrew": {"P": 4000.0, "I": 2e4, "D": 160.0, "position_feedback": "motor"},
}


def pid_machine(name, period):
    values = {"controller": "pid", "servo_period": period, **PID[name]}
    return Machine.from_mapping(values, source="pid.toml", base=linear_machine(name))


@pytest.mark.parametrize("name", ["linear_motor", "ballscrew"])
def test_linuxcnc_pid_follows_its_linearisation(name):
    period = 2.5e-4
    machine = pid_machine(name, period)
    design = axes.drive_design(machine)
    margins = drive_margins(machine.x.plant, design.x)
    assert margins.position.closed_loop_stable and margins.position.phase_margin_deg > 20
    n = 2000
    step = np.full(n, 1e-4)
    step[0] = 0.0
    ramp = 0.01 * period * np.arange(n)
    for command in (step, ramp):
        expected = linear_response(machine.x.plant, design.x, command)
        got = simulate(machine, design, command, cycle=period)
        scale = max(1e-4 if command is step else np.max(np.abs(command - expected)), 1e-9)
        assert np.max(np.abs(got - expected)) / scale < 0.005


def test_a_pid_the_linearisation_calls_unstable_oscillates():
    machine = pid_machine("ballscrew", 1e-3)
    design = axes.drive_design(machine, {"D": 300.0, "P": 14000.0, "position_feedback": "table"})
    assert not drive_margins(machine.x.plant, design.x).position.closed_loop_stable
    simulate(machine, design, np.full(4000, 1e-6), status=2, cycle=1e-3)
