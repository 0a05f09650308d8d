"""Runs sized by the input are refused before anything is allocated (hydroservo.io.limits):
one line naming the limit and what to change, never a MemoryError."""

from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.io.limits import max_time_limit
from hydroservo.model.design import as_design
from hydroservo.motion.gcode.interpreter import parse_gcode
from hydroservo.motion.planner import MotionLimits, plan

EXAMPLES = Path(__file__).parents[2] / "examples"
FAR = "G20 G90 G17\nG0 X0 Y0\nG1 X300000 F24\nM30\n"  # 7.5e5 s of motion


def test_a_run_sized_as_streamed_but_kept_whole_is_checked_as_whole():
    """At dt = 5e-9 s the paper's contour is 8e8 steps: streamed in chunks it fits, kept
    whole (run_until, follow: what identify and response do) it needs hundreds of GB."""
    sim = hs.Simulation(dt=5e-9)
    assert sim.streamed
    with pytest.raises(InputError, match=r"GB of memory .* use a larger time step \(--dt\)"):
        sim.run("A", run_until=0.5)
    with pytest.raises(InputError, match="GB of memory"):
        sim.follow(as_design("A"), None, 0.5)


def test_a_plan_too_long_is_refused_before_its_time_grid():
    contour = parse_gcode(FAR, "far.ngc")
    limits = MotionLimits(velocity=2.0, acceleration=20.0, jerk=500.0)
    with pytest.raises(
        InputError, match=r"would take 75\d{4} s of motion, above the limit max_time = 14400 s"
    ):
        plan(contour, limits)
    with max_time_limit(1e6), pytest.raises(InputError, match=r"GB of memory, above half"):
        plan(contour, limits)  # allowed that long, its 7.5e8 samples do not fit
    slow = MotionLimits(velocity=2.0, acceleration=1e-12, jerk=500.0)
    with pytest.raises(InputError, match="acceleration 1e-12/1e-12 in/s"):
        plan(parse_gcode("G20 G90\nG1 X1 F24\nM30\n", "move.ngc"), slow)


def test_a_sine_sweep_too_long_is_refused_before_its_command():
    from hydroservo.studies.response import sine_sweep

    with pytest.raises(InputError, match=r"sine sweep from 1e-07 Hz.*--frequencies"):
        sine_sweep("A", frequencies_hz=[10.0, 1e-7])
    with pytest.raises(InputError, match="at most 100"):
        sine_sweep("A", frequencies_hz=np.linspace(1.0, 2.0, 101))


def test_robust_machines_are_bounded_before_any_is_drawn():
    from hydroservo.studies.anticipate.optimal import OptimalSettings

    with pytest.raises(InputError, match="robust_machines: must be a whole number from 0 to 64"):
        OptimalSettings(robust_machines=100_000)


def test_identify_with_a_tiny_time_step_is_refused(cli, tmp_path):
    """identify --dt 1e-8 on a 1.3 s measurement (1.3e8 steps, kept whole): a MemoryError
    before, one line now."""
    motion = tmp_path / "rev.nc"
    experiment = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
    assert cli("experiment", *experiment, "--out", motion).returncode == 0
    trace = tmp_path / "trace.csv"
    run = ["--contour", motion, "--command", motion.with_suffix(".csv"), "--trace", trace]
    assert cli("evaluate", "--design", "A", *run, "--json").returncode == 0
    a = np.genfromtxt(trace, delimiter=",", names=True)
    measured = tmp_path / "measured.csv"
    columns = [a[k] for k in ("t_s", "xc_in", "yc_in", "x_in", "y_in")]
    np.savetxt(measured, np.column_stack(columns), delimiter=",", comments="",
               header="t_s,xc_in,yc_in,x_in,y_in", fmt="%.12g")  # fmt: skip
    result = cli("identify", "--data", measured, "--design", "A", "--fit", "TF", "--dt", "1e-8")
    assert result.returncode == 2, result
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "steps of dt = 1e-08 s" in lines[0] and "(--dt)" in lines[0]
