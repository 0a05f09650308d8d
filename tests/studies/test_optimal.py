"""Optimal commands (anticipate method 'optimal'): residuals, resumed runs, Jacobian,
a short optimisation, robust sampling, settings and bad input."""

import json
import warnings

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.model.design import as_design
from hydroservo.motion.command import load_command
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate import anticipate
from hydroservo.studies.anticipate import optimal as opt
from hydroservo.studies.anticipate.base import Reference
from hydroservo.studies.anticipate.residuals import HINGE_ROW, ROWS, SampleResiduals
from hydroservo.studies.anticipate.rollout import Rollout

FAST = {"knot_s": 0.02, "start": "reference", "iterations": 2}


@pytest.fixture(scope="module")
def setup():
    sim = Simulation(keep_trace=True)
    design = as_design("B")
    ref = Reference(sim, sim.duration + 0.05)
    return sim, design, ref


def _problem(setup, **settings):
    sim, design, ref = setup
    values = opt.OptimalSettings(**{**FAST, **settings})
    without = sim.run(design)
    counters = {"simulations": 0, "jacobians": 0, "column_steps": 0}
    steps = round(values.knot_s / ref.dt)
    member = opt._Machine(sim, design, ref, steps, without.max_abs_error, 1e3, 1.0, 0)
    return opt._Problem(ref, design, values, ref.r.copy(), [member], counters)


def test_residual_squares_are_the_index(setup):
    """The index rows' squares sum to the index the simulation integrates (trapezoid on
    the same samples); the hinge rows vanish at a bound above the largest |e_p|."""
    sim, design, ref = setup
    ev = sim.run(design, ref.table(ref.r), run_until=ref.horizon)
    res = SampleResiduals(sim, ev.max_abs_error, 1e3)
    w = res.weights(ev.trace.t, ev.t_f)
    assert w.sum() == pytest.approx(ev.t_f, rel=1e-12)
    rows = res.of_trace(ev.trace, w, bound=1.01)
    squares = (rows[:, :HINGE_ROW] ** 2).sum(axis=0)
    assert squares.sum() == pytest.approx(ev.index, rel=2e-4)
    assert squares[3] + squares[4] == pytest.approx(ev.terms["f3"], rel=2e-3)
    assert not rows[:, HINGE_ROW].any()
    below = res.of_trace(ev.trace, w, bound=0.5)[:, HINGE_ROW]
    assert below.max() > 0 and (below > 0).sum() < below.size / 2


@pytest.mark.parametrize(
    "compensations",
    [
        {},
        # the compensations' memory (pulse, offset, integral, cursor) is saved at each knot
        {
            "quadrant_gain_s": 1.0,
            "quadrant_tau_s": 0.006,
            "quadrant_hold_s": 0.11,
            "quadrant_max_in_per_s": 0.036,
            "backlash_in": 0.002,
            "backlash_ramp_s": 0.05,
        },
        {"ccc_gain": 0.3, "ccc_integral_per_s": 5.0, "FF1": 0.3},
    ],
)
def test_resumed_run_is_the_same_run(setup, compensations):
    """A run resumed from a knot's saved state gives the samples of the run from the
    start, and the nominal rollout gives those of Simulation.run."""
    sim, design, ref = setup
    design = as_design({**design.as_dict(), **compensations})
    rng = np.random.default_rng(3)
    command = ref.r + 2e-6 * np.cumsum(rng.normal(size=ref.r.shape), axis=1) / 10
    table = ref.table(command)
    ev = sim.run(design, table, run_until=ref.horizon)
    rollout = Rollout(sim, design, ref.t.size, 25)
    nominal = rollout.nominal(table)
    np.testing.assert_array_equal(nominal.x, ev.trace.x)
    np.testing.assert_array_equal(nominal.e, ev.trace.path_error)
    cxy = np.vstack([table.xc, table.yc])
    part = rollout.resumed(cxy, table.t, 60, 400)
    k0 = 60 * 25
    assert part.k0 == k0 and part.t.size == 401
    np.testing.assert_array_equal(part.y, nominal.y[k0 : k0 + 401])
    np.testing.assert_array_equal(part.e, nominal.e[k0 : k0 + 401])


@pytest.mark.parametrize("basis", ["hat", "cubic"])
@pytest.mark.slow
def test_jacobian_is_the_finite_difference_of_the_residuals(setup, basis):
    """Columns of the resumed-run Jacobian (run to the end) equal finite differences of
    the full residual vector, t_f's move included; a window of 0.2 s is close (for the
    cubic basis too, whose columns are resumed two knots before their peak)."""
    problem = _problem(setup, window_s=0.0, basis=basis)
    x = np.zeros(problem.size)
    x[problem.lead - 1] = 0.9
    r, evs, w = problem.evaluate(x)
    panels = problem.jacobian(x, w, [evs[0].t_f])
    full = panels.toarray()
    np.testing.assert_allclose(
        panels.normal(), full.T @ full, rtol=1e-9, atol=1e-9 * abs(full).max() ** 2
    )
    np.testing.assert_allclose(panels.rmatvec(r), full.T @ r, rtol=1e-9, atol=1e-12)
    steps = {problem.lead - 1: 1e-4, problem.lead: opt.LEAD_STEP}  # the bound, the advance
    for j in (0, 1, 7, problem.N + 20, problem.N - 3, problem.lead - 1, problem.lead):
        xp = x.copy()
        xp[j] += steps.get(j, problem.settings.delta_in)
        fd = (problem.evaluate(xp)[0] - r) / (xp[j] - x[j])
        assert np.linalg.norm(full[:, j] - fd) <= 1e-6 * np.linalg.norm(fd) + 1e-12
    windowed = _problem(setup, window_s=0.2, basis=basis).jacobian(x, w, [evs[0].t_f]).toarray()
    assert np.linalg.norm(windowed - full) < 0.05 * np.linalg.norm(full)


def test_cubic_basis_is_a_partition_of_unity_reaching_two_knots():
    basis = opt._cubic_basis(401, 10).toarray()
    interior = basis[20:-20].sum(axis=1)
    np.testing.assert_allclose(interior, 1.0, rtol=1e-12)  # B-splines sum to one
    column = basis[:, 15]  # peaks at step 150
    assert column[:131].max() == 0.0 and column[131] > 0.0 and column[169] > 0.0
    assert column[170:].max() == 0.0 and column[150] == pytest.approx(2 / 3)
    # jerk (third difference per step^3) at most 3/h^3: a hat's kinks give 1/h, 100x more
    assert np.abs(np.diff(column, 3)).max() <= 3 / 10**3 + 1e-15
    hat = opt._hat_basis(401, 10).toarray()[:, 15]
    assert np.abs(np.diff(hat, 3)).max() == pytest.approx(2 / 10)


@pytest.mark.slow
def test_jerk_limited_machine_gets_a_command_within_its_jerk():
    """On a machine with jerk limits the correction is a cubic B-spline and its hinge rows
    hold the command's jerk (over the planner's 1 ms table spacing)."""
    machine = "examples/machine-limits.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = anticipate("B", "optimal", machine=machine, robust=False, iterations=3)
    limit = hs.load_machine(machine).x.max_jerk_in_per_s3
    c = result.command
    grid = np.arange(c.t[0], c.t[-1], opt.LIMIT_SPAN_S)
    for axis in (c.xc, c.yc):
        jerk = np.diff(np.interp(grid, c.t, axis), 3) / opt.LIMIT_SPAN_S**3
        assert np.abs(jerk).max() <= 1.02 * limit  # measured 498 and 268 of 500 in/s^3
    assert result.details["basis"] == "cubic"


def test_limit_rows_measure_excess_speed(setup):
    """The speed hinge rows are zero for the contour's command and grow with a command
    that asks for more than the flow-limited speed."""
    problem = _problem(setup)
    x = np.zeros(problem.size)
    fixed, jac = problem._fixed(x, problem.command(x))
    assert fixed.size == jac.shape[0] and not fixed[1:].any()
    x[5] = 0.2  # a 0.2 in jump in one 20 ms knot: 10 in/s, far above the flow limit
    fixed, jac = problem._fixed(x, problem.command(x))
    assert fixed[1:].max() > 0
    assert jac[:, 5].nnz > 0


@pytest.mark.slow
def test_short_optimisation_and_written_command(setup, tmp_path, cli):
    """Two iterations on coarse knots lower the index and the largest |e_p|; the saved
    command.csv re-evaluates to the reported index."""
    events = []
    result = anticipate("B", "optimal", robust=False, progress=events.append, **FAST)
    d = result.details
    stages = [e.stage for e in events]
    # anticipate scores before and after; the method reports its start and every accepted step
    assert stages.count("anticipate (optimal)") == 3 + d["iterations"]
    assert events[stages.index("time-step check")].best == pytest.approx(result.with_["index"])
    assert d["iterations"] >= 1 and d["jacobians"] >= 1
    assert d["objective_history"][-1] < d["objective_history"][0]
    assert result.with_["index"] < result.without["index"]
    assert result.with_["max_abs_error_mils"] < result.without["max_abs_error_mils"]
    assert d["within_flow_limit"]
    result.save(tmp_path)
    again = cli("evaluate", "--design", "B", "--command", tmp_path / "command.csv", "--json")
    assert again.returncode == 0, again
    assert json.loads(again.stdout)["index"] == pytest.approx(result.with_["index"], rel=1e-9)
    sim, design, _ = setup
    assert sim.run(design, load_command(tmp_path / "command.csv")).index == pytest.approx(
        result.with_["index"], rel=1e-12
    )


def test_robust_machines_side_by_side():
    """With sampled machines the details list the nominal and every sampled machine,
    each with its own no-anticipation reference."""
    result = anticipate(
        "B", "optimal", robust=False, robust_machines=2, uncertainty="perturbations", **FAST
    )
    rows = result.details["sampled_machines"]
    assert [r["machine"] for r in rows] == ["nominal", "sample 1", "sample 2"]
    assert rows[0]["factors"] == {} and set(rows[1]["factors"]) <= {"JL", "TF", "thetaD", "B"}
    assert rows[1]["max_error_without_mils"] != rows[0]["max_error_without_mils"]
    assert len(result.details["bounds"]) == 2


def _robust_problem(setup, machines, **settings):
    """A problem of the nominal machine and ``machines`` (Simulation objects)."""
    sim, design, ref = setup
    values = opt.OptimalSettings(**{**FAST, **settings})
    counters = {"simulations": 0, "jacobians": 0, "column_steps": 0}
    steps = round(values.knot_s / ref.dt)
    members = [
        opt._Machine(
            s,
            design,
            ref,
            steps,
            s.run(design).max_abs_error,
            1e3,
            1.0 if i == 0 else 0.5,
            min(i, 1),
            1.0 if i == 0 else values.robust_index_weight,
        )
        for i, s in enumerate([sim, *machines])
    ]
    problem = opt._Problem(ref, design, values, ref.r.copy(), members, counters)
    x = np.zeros(problem.size)
    x[2 * problem.N : problem.lead] = 0.5  # the bounds under the peaks: hinges active
    r, evs, w = problem.evaluate(x)
    return problem, x, r, problem.jacobian(x, w, [ev.t_f for ev in evs])


@pytest.mark.slow
def test_shared_jacobian_of_a_sampled_machine(setup):
    """A sampled machine's knot columns borrowed from the nominal machine's (its own run
    plus the nominal trial's change) are its own columns when the machines are the same;
    on a machine with 10 % more load inertia they are an approximation (the steps are
    still judged on its true residuals), closer to its own columns than to none."""
    sim = setup[0]
    inertia = sim.with_machine(sim.machine.scaled("JL", 1.1))
    errors = []
    for machine in (sim, inertia):
        shared, own = (
            _robust_problem(setup, [machine], shared_jacobian=flag) for flag in (True, False)
        )
        problem = shared[0]
        rows, knots = slice(problem.block, 2 * problem.block), slice(0, 2 * problem.N)
        a, b = (p[3].toarray()[rows, knots] for p in (shared, own))
        errors.append(np.linalg.norm(a - b) / np.linalg.norm(b))
    assert errors[0] <= 1e-9 and errors[1] < 0.9, errors


@pytest.mark.slow
def test_hinge_only_machine_normal_equations(setup):
    """With robust_index_weight = 0 a sampled machine's index rows are zero (only its
    largest |e_p| counts) and its sparse panels still give J'J and J'r exactly."""
    sim = setup[0]
    backlash = sim.with_machine(sim.machine.scaled("thetaD", 1.2))
    problem, _, r, panels = _robust_problem(setup, [backlash], robust_index_weight=0.0)
    full = panels.toarray()
    sampled = full[problem.block : 2 * problem.block].reshape(problem.n, ROWS, -1)
    assert not sampled[:, :HINGE_ROW].any() and sampled[:, HINGE_ROW].any()
    assert panels._sparse([i for i, g in enumerate(panels.group) if g == 1])
    np.testing.assert_allclose(
        panels.normal(), full.T @ full, rtol=1e-9, atol=1e-9 * abs(full).max() ** 2
    )
    np.testing.assert_allclose(panels.rmatvec(r), full.T @ r, rtol=1e-9, atol=1e-12)


def _factors(machines, sim, key):
    return np.array([getattr(m.x, key) / getattr(sim.machine.x, key) for m in machines])


def test_sampling_reaches_the_edges(setup):
    """'vertices' puts every parameter at an end of its range (backlash x0.8 and x1.2
    both among four machines); 'spread' reaches further out than 'random' with the same
    seed, and stays inside the uncertainty."""
    sim = setup[0]

    def machines(sampling, n=4):
        values = opt.OptimalSettings(
            robust_machines=n, uncertainty="perturbations", sampling=sampling
        )
        return opt._sampled_machines(sim, values)

    corners = machines("vertices")
    backlash = _factors(corners, sim, "thetaD")
    assert set(np.round(backlash, 9)) == {0.8, 1.2}
    for key in ("JL", "TF", "B"):
        assert set(np.round(_factors(corners, sim, key), 9)) <= {0.9, 1.1}
    spread, random = (_factors(machines(s, 6), sim, "thetaD") for s in ("spread", "random"))
    assert np.all(np.abs(spread - 1) <= 0.2) and len(set(spread)) == 6
    assert np.abs(spread - 1).mean() > np.abs(random - 1).mean()


@pytest.mark.parametrize(
    "options, word",
    [
        ({"iterations": 0}, "iterations"),
        ({"knot_s": -1.0}, "knot_s"),
        ({"start": "zero"}, "start"),
        ({"robust_machines": -1}, "robust_machines"),
        ({"window_s": float("nan")}, "window_s"),
        ({"broyden": 1.5}, "broyden"),
        ({"sampling": "corners"}, "sampling"),
        ({"robust_index_weight": -1.0}, "robust_index_weight"),
        ({"shared_jacobian": 1}, "shared_jacobian"),
        ({"joint": True}, "joint"),
        ({"uncertainty": "no-such-spread"}, "no-such-spread"),
    ],
)
def test_bad_settings_are_refused(options, word):
    with pytest.raises(InputError, match=word):
        anticipate("B", "optimal", robust=False, **{**FAST, **options})


@pytest.mark.parametrize(
    "flags, word",
    [
        (["--iterations", "0"], "--iterations"),
        (["--robust-machines", "-1"], "--robust-machines"),
        (["--uncertainty", "no-such-spread"], "no-such-spread"),
        (["--sampling", "corners"], "--sampling"),
        (["--seed", "-3"], "--seed"),
        (["--robust-weight", "nan"], "--robust-weight"),
        (["--method", "learning", "--robust-machines", "2"], "only to method 'optimal'"),
    ],
)
def test_cli_refuses_bad_flags(cli, tmp_path, flags, word):
    """A bad optimal flag (or one given to another method): one line naming it, exit 2,
    nothing written."""
    out = tmp_path / "run"
    method = [] if "--method" in flags else ["--method", "optimal"]
    result = cli("anticipate", "--design", "B", *method, *flags, "--out", out)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and word in lines[0], lines
    assert not out.exists()


@pytest.mark.slow
def test_cli_robust_flags_side_by_side(cli, tmp_path):
    """--robust-machines, --sampling, --uncertainty reach the settings; result.json and
    robustness.md show the nominal machine, the ten perturbed and the sampled one. About
    5-9 s (one iteration, the plots, the robustness report)."""
    out = tmp_path / "robust"
    flags = ["--robust-machines", "1", "--sampling", "vertices", "--iterations", "1"]
    run = cli("anticipate", "--design", "B", "--method", "optimal", *flags, "--out", out)
    assert run.returncode == 0, run.stderr
    assert "optimized together with 1 sampled machines" in run.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["settings"]["robust_machines"] == 1
    assert result["settings"]["sampling"] == "vertices"
    assert result["settings"]["uncertainty"] == "perturbations"
    rows = result["details"]["sampled_machines"]
    assert [r["machine"] for r in rows] == ["nominal", "sample 1"]
    assert rows[1]["factors"]["thetaD"] == pytest.approx(0.8) or rows[1]["factors"][
        "thetaD"
    ] == pytest.approx(1.2)
    report = (out / "robustness.md").read_text()
    assert "| nominal | 1.00 | 0.737 |" in report and "| sample 1 | " in report
    assert report.count("\n| thetaD |") == 4


RAPIDS = (
    "G20 G90\nG0 X0 Y0\nG1 X0.2 Y0 F24\nG1 X0.2 Y0.1\nG0 X0.3 Y0.1\n"
    "G1 X0.3 Y0.3 F24\nG1 X0.1 Y0.3\nM2\n"
)


@pytest.mark.slow
def test_contour_with_rapids(tmp_path):
    """On a program with a rapid between two passes the residual rows leave the rapid
    out as the index does (their squares sum to it), the rollout scores the path error
    as the simulation (pinned, 0 on the rapid), and a short optimisation lowers both the
    index and the largest |e_p|; the written command re-evaluates to the reported index."""
    program = tmp_path / "rapids.ngc"
    program.write_text(RAPIDS)
    sim = Simulation(contour=str(program), keep_trace=True)
    assert not sim.contour.counted.all()
    design = as_design("B")
    ref = Reference(sim, sim.duration + 0.05)
    ev = sim.run(design, ref.table(ref.r), run_until=ref.horizon)
    res = SampleResiduals(sim, ev.max_abs_error, 1e3)
    rows = res.of_trace(ev.trace, res.weights(ev.trace.t, ev.t_f), bound=1.01)
    assert (rows[:, :HINGE_ROW] ** 2).sum() == pytest.approx(ev.index, rel=2e-4)
    on_rapid = sim._on_rapid(sim._command_segments(ev.trace.t))
    assert on_rapid.any() and not ev.trace.path_error[on_rapid].any()
    nominal = Rollout(sim, design, ref.t.size, 25).nominal(ref.table(ref.r))
    np.testing.assert_array_equal(nominal.e, ev.trace.path_error[: nominal.e.size])
    result = anticipate(design, "optimal", contour=str(program), robust=False, **FAST)
    assert result.with_["index"] < result.without["index"]
    assert result.with_["max_abs_error_mils"] < result.without["max_abs_error_mils"]
    again = Simulation(contour=str(program)).run(design, result.command)
    assert again.index == pytest.approx(result.with_["index"], rel=1e-12)


def test_machine_velocity_limit_is_kept(tmp_path):
    """On a machine whose axes may not exceed 0.42 in/s (the contour runs at 0.4; on the
    unlimited machine these two steps reach 0.438 in/s), no step takes the command's
    grid speed above it."""
    machine = tmp_path / "limited.toml"
    machine.write_text('base = "paper"\nname = "limited"\nmax_velocity_in_per_s = 0.42\n')
    result = anticipate("B", "optimal", machine=machine, robust=False, **FAST)
    table = result.command
    n = np.searchsorted(table.t, result.with_["t_f_s"])
    h = np.diff(table.t[:n])
    for values in (table.xc[:n], table.yc[:n]):
        assert np.abs(np.diff(values) / h).max() <= 0.42 * (1 + 1e-9)
    assert result.with_["index"] < result.without["index"]


@pytest.mark.slow
def test_acceptance_design_b():
    """Issue 15's acceptance for the nominal machine: the largest |e_p| cut by 90 % or
    more and the index by 5x or more, agreeing at dt/4 within 1 % (index and largest
    |e_p|). About 10 s."""
    result = anticipate("B", "optimal", robust=False)
    assert result.max_error_cut_percent >= 90.0
    assert result.index_ratio >= 5.0
    assert result.dt_check.passed and result.dt_check.relative_difference < 0.01
    ev = Simulation(dt=result.dt_check.dt / 4).run(result.design, result.command)
    assert ev.max_abs_error * 1e3 == pytest.approx(result.with_["max_abs_error_mils"], rel=0.01)
