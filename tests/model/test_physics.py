"""Physics checks of the servo model: steady ramps, and the linear limit."""

import math

import numpy as np
import pytest
from scipy import signal

import hydroservo as hs
from hydroservo.model.linear import axis_state_space
from hydroservo.motion.segments import Line

FEED = 0.4


def line(dx, dy, length=0.4):
    n = math.hypot(dx, dy)
    end = (length * dx / n, length * dy / n)
    return hs.Contour((Line((0.0, 0.0), end, FEED),), name="ramp")


def test_ramp_along_one_axis_stays_on_the_path():
    ev = hs.evaluate("A", contour=line(1.0, 0.0))
    assert ev.completed
    assert np.max(np.abs(ev.trace.path_error)) < 1e-12
    lag = ev.trace.xc - ev.trace.x
    assert np.ptp(lag) < 1e-12 and lag[0] > 0


def test_diagonal_ramp_without_friction_stays_on_the_path():
    machine = hs.load_machine().replace(TF=0.0)
    ev = hs.evaluate("A", contour=line(1.0, 0.6), machine=machine)
    assert np.max(np.abs(ev.trace.path_error)) < 1e-12


@pytest.mark.parametrize("design", ["A", "B"])
def test_diagonal_ramp_with_friction_keeps_a_constant_error(design):
    """The leakage flow holding the friction pressure is the same at any speed, so the
    two axes' lags are not in the ratio of their speeds: a constant offset."""
    ev = hs.evaluate(design, contour=line(1.0, 0.6))
    assert np.ptp(ev.trace.path_error) < 1e-12
    assert abs(ev.trace.path_error[0]) > 1e-7


@pytest.mark.parametrize("design", ["A", "B"])
def test_linear_limit_matches_transfer_function(design):
    """Without backlash, friction and limits, each axis is the linear system of
    ``axis_state_space``: its response to the command matches scipy.signal.lsim."""
    machine = hs.load_machine().replace(thetaD=0.0, TF=0.0, SQ=math.inf, SH=math.inf)
    sim = hs.Simulation(machine=machine)
    d = hs.load_design(design)
    ev = sim.run(d)
    y0, _ = sim.initial_state(sim.parameters(d))
    for axis, (command, response) in enumerate(
        ((ev.trace.xc, ev.trace.x), (ev.trace.yc, ev.trace.y))
    ):
        system = signal.StateSpace(*axis_state_space(machine.axes[axis], d))
        _, out, _ = signal.lsim(system, command, ev.trace.t, X0=y0[axis], interp=True)
        assert np.max(np.abs(out - response)) < 1e-6


def test_pressure_multiplier_option():
    """q = KH*qv*sqrt(1 - sign(q) P/SH): the back pressure costs flow; with an unbounded
    supply pressure it is the fixed multiplier (KH = KQ = 1)."""
    paper = hs.load_machine()
    fixed = hs.evaluate("A")
    pressure = hs.evaluate("A", machine=paper.replace(multiplier="pressure"))
    assert pressure.completed and pressure.index != fixed.index
    unbounded = paper.replace(SH=math.inf)
    same = hs.evaluate("A", machine=unbounded.replace(multiplier="pressure"))
    assert same.index == pytest.approx(hs.evaluate("A", machine=unbounded).index, rel=1e-12)


def test_flow_limit_too_low_never_finishes():
    machine = hs.load_machine().replace(SQ=1.0)  # 0.11 in/s at most
    ev = hs.evaluate("A", machine=machine)
    assert not ev.completed and ev.reason == "time limit reached"
    assert ev.index == math.inf and math.isnan(ev.t_f)


@pytest.mark.parametrize(
    "updates",
    [dict(K1=1e5), dict(K3=1e6, T2=0.2), dict(K1=500.0, K3=1e5), dict(T1=1e-6, T2=10.0, K3=1e5)],
)
def test_wild_designs_are_results_not_crashes(updates):
    d = hs.load_design("A").model_copy(update=updates)
    ev = hs.evaluate(d)
    assert isinstance(ev.completed, bool) and ev.reason
    if not ev.completed:
        assert ev.index == math.inf
    assert np.isfinite(ev.terms["f1"]) or not ev.completed


@pytest.mark.parametrize("updates", [dict(K1=1e4, T1=100.0, T2=1e-4), dict(Lm=100.0)])
def test_diverging_design_is_flagged(updates):
    d = hs.load_design("A").model_copy(update=updates)
    ev = hs.evaluate(d)
    assert not ev.completed and ev.reason == "diverged"
    assert ev.index == math.inf
    assert ev.to_dict()["index"] is None
