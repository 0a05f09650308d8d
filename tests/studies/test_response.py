"""Step, ramp and sine-sweep responses: the nonlinear simulation against the linear model.

On the linear limit (the shipped machine "linear") the simulated axis must be the linear
model (within 2 %, the acceptance of issue 14; measured far closer); on the paper's
machine backlash, friction and the flow limit must make it depart. The linear prediction
is checked against python-control's closed loop of the two-inertia block algebra of
tests/model/test_stability.py (not the state-space model the prediction uses).
"""

import json
import math

import control
import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.stability.loops import loops
from hydroservo.studies.response import fourier_fit, ramp_response, sine_sweep, step_response
from loop_algebra import spring_loops_by_block_algebra

FEW_HZ = (2.0, 8.0, 20.0)  # below, near and above design A's 7.8 Hz bandwidth


def closed_loop(axis, design):
    """x/xc = Lp/(1+Lp) with the shaft spring, as python-control transfer functions: the
    loop of hydroservo.model.stability.loops.loops (checked against the two-inertia block algebra in
    tests/model/test_stability.py), not the state-space model the prediction is simulated on.
    (The block algebra itself carries near-cancelling pole pairs that python-control's
    time simulation cannot reduce; its frequency response is used directly below.)"""
    return control.feedback(loops(axis, design, spring=True)[1], 1)


def block_algebra_closed_loop(axis, design, omega):
    """x/xc at the frequencies (rad/s) from the two-inertia block algebra."""
    T = control.feedback(spring_loops_by_block_algebra(axis, design)[1], 1)
    return np.array([complex(control.evalfr(T, 1j * w)) for w in omega])


@pytest.mark.parametrize("kind", ["step", "ramp"])
def test_time_response_on_the_linear_limit_is_the_linear_model(kind):
    d = hs.load_design("A")
    run = step_response if kind == "step" else ramp_response
    result = run(d, "linear")
    assert result.completed and result.linear_stable
    print(f"{kind}: departure {100 * result.relative_departure:.2e} % of the scale")
    assert result.relative_departure < 0.02  # the acceptance; measured about 1e-6 %
    # the prediction is the closed loop of the block algebra, through python-control
    T = closed_loop(hs.load_machine("linear").x, d)
    expected = control.forced_response(T, result.t, result.command).outputs
    assert np.max(np.abs(expected - result.linear)) < 1e-6 * result.scale_in


def test_ramp_lag_is_the_feed_over_kv():
    """The simulated steady lag behind the paper's feed is v/Kv of the margins."""
    result = ramp_response("A", "linear")
    kv_lag = hs.margins("A", "linear").following_error_in("x")
    assert result.amplitude == pytest.approx(0.4)  # the paper contour's 24 in/min
    for name in ("nonlinear", "linear"):
        assert result.metrics()[name]["final_lag_in"] == pytest.approx(kv_lag, rel=1e-5)


def test_sine_sweep_on_the_linear_limit_measures_the_transfer_function():
    d = hs.load_design("A")
    result = sine_sweep(d, "linear", frequencies_hz=FEW_HZ)
    expected = block_algebra_closed_loop(hs.load_machine("linear").x, d, result.frequencies)
    print("relative errors", result.relative_error)
    assert np.max(np.abs(result.linear / expected - 1)) < 1e-9
    assert np.max(np.abs(result.nonlinear / expected - 1)) < 0.02
    assert result.relative_departure < 0.02 and np.all(result.distortion < 0.01)
    gain_db = 20 * np.log10(np.abs(expected))
    assert result.to_dict()["gain_db"] == pytest.approx(gain_db.tolist(), abs=0.2)


def test_nonlinear_machine_departs_from_the_linear_model():
    """On the paper's machine (backlash, friction, flow limit) the simulated axis is not
    the linear model: this fails if the overlay were the linear prediction itself."""
    d = hs.load_design("A")
    T = closed_loop(hs.load_machine("linear").x, d)
    step = step_response(d, "paper")
    linear = control.forced_response(T, step.t, step.command).outputs
    assert np.max(np.abs(step.nonlinear - linear)) > 0.05 * step.amplitude
    assert step.relative_departure > 0.05
    assert (
        step.metrics()["nonlinear"]["rise_time_s"] > 1.1 * step.metrics()["linear"]["rise_time_s"]
    )
    ramp = ramp_response(d, "paper")
    assert ramp.relative_departure > 0.05
    sweep = sine_sweep(d, "paper", frequencies_hz=(20.0,))
    assert sweep.relative_error[0] > 0.1 and sweep.distortion[0] > 0.01


def test_y_axis_of_a_per_axis_machine_is_its_own():
    paper = hs.load_machine("paper")
    machine = paper.model_copy(update={"y": paper.y.replace(JL=0.06, Trf=4 * paper.x.Trf)})
    linear = machine.linear_limit()
    d = hs.load_design("A")
    result = step_response(d, linear, axis="y")
    assert result.relative_departure < 0.02
    T_y = closed_loop(linear.y, d)
    expected = control.forced_response(T_y, result.t, result.command).outputs
    assert np.max(np.abs(expected - result.nonlinear)) < 0.02 * result.amplitude
    T_x = closed_loop(linear.x, d)
    other = control.forced_response(T_x, result.t, result.command).outputs
    assert np.max(np.abs(other - result.nonlinear)) > 0.05 * result.amplitude


def test_fourier_fit_recovers_a_known_phasor():
    w = 2 * np.pi * 5.0
    t = np.arange(0, 4 / 5.0, 1e-4)
    y = 0.3 * np.sin(w * t + 0.7) + 0.05 * np.sin(3 * w * t) + 0.01
    phasor, rest = fourier_fit(t, y, w)
    assert abs(phasor) == pytest.approx(0.3, rel=1e-6)
    assert np.angle(phasor) == pytest.approx(0.7, rel=1e-6)
    assert rest == pytest.approx(0.05 / np.sqrt(2), rel=1e-3)


def test_unstable_design_is_a_flagged_result():
    d = hs.load_design("A").model_copy(update={"K3": 50000.0})
    result = step_response(d, "paper", duration=0.05)
    assert not result.linear_stable and "linear model is unstable" in result.reason
    json.dumps(result.to_dict(), allow_nan=False)


@pytest.mark.slow
def test_response_cli_json_and_plot(cli, tmp_path):
    run = cli("response", "--design", "A", "--kind", "step", "--machine", "linear", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["kind"] == "step" and data["amplitude_in"] == 0.01
    assert data["relative_departure"] < 0.02 and len(data["t_s"]) == len(data["linear_in"])
    plot = tmp_path / "sweep.png"
    sweep = cli(
        "response",
        "--design",
        "A",
        "--kind",
        "frequency",
        "--frequencies",
        "3,12",
        "--hz",
        "--plot",
        str(plot),
    )
    assert sweep.returncode == 0, sweep.stderr
    assert plot.stat().st_size > 10_000 and "largest departure" in sweep.stdout
    ramp = cli("response", "--design", "A", "--kind", "ramp", "--amplitude", "0.2")
    assert ramp.returncode == 0 and "ramp of 0.2 in/s" in ramp.stdout
    lag = 1e3 * 0.2 / hs.margins("A").closed_loop("x", "position").kv
    assert f"linear steady lag v/Kv: {lag:.5g} mil" in ramp.stdout


@pytest.mark.parametrize(
    "args, starts",
    [
        (["--kind", "wobble"], "error: --kind"),
        (["--axis", "z"], "error: --axis"),
        (["--amplitude", "2"], "error: --amplitude"),
        (["--amplitude", "-1"], "error: --amplitude"),
        (["--kind", "frequency", "--frequencies", "1,x"], "error: --frequencies"),
        (["--kind", "frequency", "--frequencies", "5000"], "error: frequencies must be"),
        (["--frequencies", "1"], "error: --frequencies"),
        (["--kind", "frequency", "--duration", "1"], "error: --duration"),
        (["--machine", "nowhere.toml"], "error:"),
        (["--contour", "nowhere.toml"], "error:"),
    ],
)
def test_response_cli_refuses_bad_input_and_writes_nothing(cli, tmp_path, args, starts):
    plot = tmp_path / "p.png"
    run = cli("response", "--design", "A", "--plot", str(plot), *args)
    assert run.returncode == 2 and run.stderr.startswith(starts), run.stderr
    assert "Traceback" not in run.stderr and not plot.exists() and run.stdout == ""


def test_result_objects_read_well():
    result = step_response("A", "paper")
    text = repr(result)
    assert "step 0.01 in on x" in text and "departure" in text
    sweep = sine_sweep("A", "linear", frequencies_hz=(5.0,))
    assert "1 sines of 0.01 in" in repr(sweep)
    assert sweep.to_dict()["frequencies_hz"] == pytest.approx([5.0])
    assert math.isclose(sweep.frequencies_hz[0], 5.0)


def test_departures_are_converged_in_dt():
    """The reported departures at the default dt and at dt/4 agree (measured: 13.7154 %
    and 13.7153 % for the step; sines within 8.5e-5)."""
    d = hs.load_design("A")
    coarse, fine = step_response(d, "paper"), step_response(d, "paper", dt=5e-5)
    assert coarse.relative_departure == pytest.approx(fine.relative_departure, rel=1e-3)
    sines = [sine_sweep(d, "paper", frequencies_hz=(8.0,), dt=h) for h in (2e-4, 5e-5)]
    assert abs(sines[0].nonlinear[0] / sines[1].nonlinear[0] - 1) < 1e-3


@pytest.mark.slow
def test_a_sine_the_axis_cannot_follow_is_flagged(cli):
    """100 mil at 5 Hz: the flow limit drives the paper's axis into a growing slow
    oscillation; the fit's residual says so (a result, not a frequency response)."""
    sweep = sine_sweep("A", "paper", amplitude=0.1, frequencies_hz=(5.0,))
    assert sweep.completed and sweep.distortion[0] > 0.5
    assert sine_sweep("A", "linear", amplitude=0.1, frequencies_hz=(5.0,)).distortion[0] < 1e-3
    run = cli("response", "--design", "A", "--kind", "frequency", "--amplitude", "0.1")
    assert run.returncode == 0 and "residual above 50 %" in run.stdout
