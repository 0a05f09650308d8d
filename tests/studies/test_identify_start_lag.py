"""A default fit that cannot follow the record's lag (studies/identify/start_lag.py):
the record's own lag against the starting machine's, the position-loop gain fitted too,
and the fit's budget (studies/identify/fit.py) that stops one whose values run away."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import lfilter

from hydroservo.model.machine import load_machine
from hydroservo.studies.identify.fit import (
    AT_BOUND_BUDGET,
    BUDGET_PER_PARAMETER,
    BudgetSpent,
    Fit,
)
from hydroservo.studies.identify.lag import Z_95
from hydroservo.studies.identify.measurement import Measurement
from hydroservo.studies.identify.start_lag import (
    LAG_FACTOR,
    lags_disagree,
    position_gain,
    start_lag_notice,
)

PERIOD = 0.002  # s: the rows of the record made here


@pytest.mark.parametrize(
    ("data", "sd", "model", "disagree"),
    [
        (0.0100, 0.0053, 0.0247, True),  # the mill's Y against the ball screw's 40 1/s
        (0.0146, 0.0072, 0.0247, False),  # its X: inside the data's interval
        (0.0100, 0.0001, 0.0140, False),  # far outside, but within the factor 1.5
        (0.0100, 0.0001, 0.0160, True),
        (0.0250, 0.0010, 0.0100, True),  # the machine too fast, as clearly
        (0.0100, 0.0060, 0.0200, False),  # twice, but within 1.96 sd
        (-0.002, 0.0010, 0.0250, False),  # no positive lag in the data: nothing clear
        (0.0100, math.nan, 0.0250, False),
    ],
)
def test_the_lags_disagree_outside_the_datas_interval_and_beyond_the_factor(
    data, sd, model, disagree
):
    assert LAG_FACTOR == 1.5 and (abs(model - data) > Z_95 * sd) in (True, disagree)
    assert lags_disagree(data, sd, model) is disagree


def test_the_position_loop_gain_is_the_controllers_declaration():
    assert position_gain(load_machine("ballscrew")) == "Kv"  # a cascade
    assert position_gain(load_machine("press_cylinder")) == "Kv"  # the cylinder's P + ff
    assert position_gain(load_machine("paper")) is None  # the paper's loop is its design's


def _problem(machine_lag: float, data_lag: float, machine="ballscrew"):
    """A fit's face (what ``start_lag_notice`` reads) over one record of moves at 5 mm/s
    either way (in inches), its x following through a first-order lag whose steady lag
    is ``data_lag`` (``x[i] = a x[i-1] + (1 - a) xc[i-1]``, ``PERIOD / (1 - a)``), the
    starting machine's simulation of it through ``machine_lag``; 1 um of noise."""
    t = np.arange(0.0, 20.0, PERIOD)
    v = 5.0 / 25.4 * np.sign(np.sin(2 * math.pi * t / 4.0))
    xc = np.cumsum(v) * PERIOD

    def follow(lag):
        a = 1.0 - PERIOD / lag
        return lfilter([0.0, 1.0 - a], [1.0, -a], xc, zi=[a * xc[0]])[0]

    rng = np.random.default_rng(1)
    x = follow(data_lag) + rng.normal(0.0, 4e-5, t.size)
    m = Measurement("rec.csv", t, xc, 0 * t, {"x": x}, np.arange(t.size) + 2)
    ok = np.ones(t.size, dtype=bool)
    simulated = follow(machine_lag)
    problem = SimpleNamespace(
        experiments=[SimpleNamespace(label="rec.csv", measurement=m)],
        masks=[{"x": ok}],
        sigmas=[{"x": np.full(t.size, 4e-5)}],
        machine=load_machine(machine),
        start=np.zeros(1),
        simulated=lambda theta: [({"x": simulated}, "ok")],
    )
    return problem


def test_a_machine_lagging_far_behind_the_record_gets_its_gain_fitted():
    """The record lags 8 ms, the starting machine 25 ms (a cascade at 40 1/s): Kv is
    fitted too, and the one-line notice gives both lags; a machine within the data's
    interval changes nothing; on the paper's machine only the notice."""
    notice, add, lags = start_lag_notice(_problem(0.025, 0.008))
    assert [(a["axis"], a["disagree"]) for a in lags] == [("x", True)]
    assert lags[0]["data_lag_s"] == pytest.approx(0.008, rel=0.05)
    assert lags[0]["machine_lag_s"] == pytest.approx(0.025, rel=0.05)
    assert add and notice.endswith(": Kv fitted too; give --fit to choose"), notice
    assert notice.startswith("rec.csv x: the data lag 8"), notice
    assert "the machine 25 ms" in notice and "\n" not in notice
    assert start_lag_notice(_problem(0.0082, 0.008))[:2] == (None, False)
    notice, add, _ = start_lag_notice(_problem(0.025, 0.008, "paper"))
    assert not add and "no position-loop gain" in notice and "give --fit" in notice


def _spender(evaluations: int, values=(1.0, 2.0)):
    """A fit's face (what ``Fit._spend`` reads): two values in [0.5, 5] (log), the
    budget of two, ``evaluations`` spent."""
    names = [SimpleNamespace(name=n) for n in ("mass", "Kv")]
    fake = SimpleNamespace(
        budget=2 * BUDGET_PER_PARAMETER,
        stopped="",
        evaluations=evaluations,
        parameters=names,
        low=np.log([0.5, 0.5]),
        high=np.log([5.0, 5.0]),
        strategy=SimpleNamespace(budget_per_parameter=BUDGET_PER_PARAMETER),
    )
    return fake, np.log(values)


def test_the_local_stage_stops_at_its_budget_and_sooner_at_a_bound():
    budget = 2 * BUDGET_PER_PARAMETER
    fake, theta = _spender(budget - 5)
    Fit._spend(fake, 5, theta, 0)  # within it
    with pytest.raises(BudgetSpent):
        Fit._spend(fake, 6, theta, 0)
    assert (
        fake.stopped == f"the fit stopped at {budget - 5} simulations, its budget "
        f"({BUDGET_PER_PARAMETER} per fitted value)"
    )
    Fit._spend(fake, 10**6, theta, 0)  # stopped: its finishing runs go on
    at_bound = int(AT_BOUND_BUDGET * budget)  # the local stage's own, from 30 spent
    fake, theta = _spender(30 + at_bound, values=(5.0, 2.0))  # mass pressing on its bound
    Fit._spend(fake, 1, theta, 31)
    with pytest.raises(BudgetSpent):
        Fit._spend(fake, 1, theta, 30)
    assert "stage with mass run to their bounds" in fake.stopped, fake.stopped
    fake, theta = _spender(30 + at_bound)  # the same spent, inside the bounds: goes on
    Fit._spend(fake, 1, theta, 30)
    assert not fake.stopped


@pytest.mark.slow
def test_the_mills_default_fit_fits_kv_too_and_stays_within_its_budget(cli, tmp_path):
    """The guide's record with the ball screw's default fit (its plant; the controller's
    Kv at the machine file's 40 1/s lags 25 ms, the mill 7-15 ms): the lag check fits Kv
    too and says so, and the fit stays within its budget (``BUDGET_PER_PARAMETER`` simulations per
    fitted value, 750 here: under 60 s of this record's simulations, 0.05-0.1 s each), Kv
    fitted up from the 40 1/s whose lag the record does not show."""
    out = tmp_path / "mill"
    r = cli(
        "identify", "--data", "michigan_mill_01", "--columns", "michigan_mill",
        "--window", "3:35", "--machine", "ballscrew", "--units", "mm", "--out", out,
    )  # fmt: skip
    assert r.returncode == 0, r
    assert "notice: michigan_mill_01.csv y: the data lag" in r.stdout, r.stdout
    assert "Kv fitted too; give --fit to choose" in r.stdout
    data = json.loads((out / "identify.json").read_text())
    names = list(data["parameters"])
    assert names == ["mass", "k_axial", "friction_coulomb", "J_motor", "Kv"], names
    fit = data["fit"]
    assert fit["budget"] == BUDGET_PER_PARAMETER * 5
    assert fit["cost_evaluations"] <= fit["budget"] + 60, fit  # its finishing runs besides
    assert data["parameters"]["Kv"]["value"] > 2 * 40.0  # toward the record's lag
    assert data["notices"] and "Kv fitted too" in (out / "report.md").read_text()
    lags = {a["axis"]: a for a in fit["start_lags"]}
    assert lags["y"]["disagree"] and lags["y"]["machine_lag_s"] > 0.02, lags
    if fit["stopped_at_budget"]:
        assert any(w.startswith("the fit stopped at") for w in data["warnings"]), data
