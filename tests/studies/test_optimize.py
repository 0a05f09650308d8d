"""Optimizers: the contract and registry, the paper's hill climbing on an analytic problem,
every method on the servo, constraints, results and their JSON, resume."""

import json
import math
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.stability.margins import StabilityRequirement
from hydroservo.simulation.margins import margins
from hydroservo.studies.calibrate import load_peak_table
from hydroservo.studies.optimize import (
    METHODS,
    HillClimbSettings,
    OptimizationResult,
    ParameterSpace,
    register,
)
from hydroservo.studies.optimize.methods import get, methods
from hydroservo.studies.optimize.methods.hill_climb import _project, hill_climb

DATA = Path(__file__).parents[1] / "data"
GOLDEN = tomllib.loads((DATA / "optimize_golden.toml").read_text())


# --- the paper's hill climbing on an analytic problem ------------------------------------


class Quadratic:
    """min (u0 - 1)^2 + (u1 - 2)^2 + 1 subject to u0 + u1 <= 2 and -5 <= u <= 5.

    The unconstrained minimum (1, 2) breaks the constraint; the constrained one is its
    projection onto u0 + u1 = 2: (0.5, 1.5), value 1.5. Exposes what ``hill_climb`` uses
    of a Problem (space, stability, trial, slack).
    """

    class Budget(Exception):
        pass

    def __init__(self, max_evals=2000):
        self.space = SimpleNamespace(
            dimension=2,
            lower=np.full(2, -5.0),
            upper=np.full(2, 5.0),
            clip=lambda u: np.clip(u, -5.0, 5.0),
        )
        self.stability = SimpleNamespace(enabled=True)
        self.evaluations = 0
        self.max_evals = max_evals

    def slack(self, u):
        return np.array([2.0 - u[0] - u[1]])

    def trial(self, u):
        self.evaluations += 1
        value = (u[0] - 1.0) ** 2 + (u[1] - 2.0) ** 2 + 1.0
        slack = self.slack(u)
        return SimpleNamespace(
            value=float(value), completed=True, slack=list(slack), feasible=bool(slack[0] >= 0)
        )


def test_hill_climbing_finds_the_constrained_optimum_of_a_quadratic():
    problem = Quadratic()
    seen = []
    original = problem.trial
    problem.trial = lambda u: seen.append(np.array(u)) or original(u)
    message = hill_climb(problem, HillClimbSettings())
    assert message.startswith("converged")
    best = min(
        (u for u in seen if u[0] + u[1] <= 2.0 + 1e-12),
        key=lambda u: (u[0] - 1) ** 2 + (u[1] - 2) ** 2,
    )
    assert best == pytest.approx([0.5, 1.5], abs=1e-3)
    assert problem.evaluations < 2000  # it stopped on its own


def test_gradient_projection_onto_an_active_constraint():
    # g = (1, 1); active constraint with inward normal (1, 0): the multiplier is 1 >= 0, so
    # the descent direction is -g with the normal component removed: (0, -1).
    assert _project(np.array([1.0, 1.0]), [np.array([1.0, 0.0])]) == pytest.approx([0.0, -1.0])
    # a constraint the descent leaves (negative multiplier) is released: plain -g
    assert _project(np.array([-1.0, 1.0]), [np.array([1.0, 0.0])]) == pytest.approx([1.0, -1.0])
    # two active constraints spanning the plane: no feasible descent, zero direction
    both = [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    assert _project(np.array([1.0, 1.0]), both) == pytest.approx([0.0, 0.0])


# --- the registry ---------------------------------------------------------------------


@dataclass(frozen=True)
class GridSettings:
    step: float = 0.05


class CoordinateGrid:
    """A toy method: the start and +-step along each coordinate, nothing else."""

    name = "toy-grid"
    stochastic = False
    settings_type = GridSettings

    def run(self, problem, seed, settings):
        n = problem.space.dimension
        problem.trial(np.zeros(n))
        for i in range(n):
            for sign in (1, -1):
                u = np.zeros(n)
                u[i] = sign * settings.step
                problem.trial(u)
        return "grid done"


@pytest.fixture
def toy_method(monkeypatch):
    from hydroservo.studies.optimize import methods as registry

    registry.methods()  # built-ins loaded first
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    return register(CoordinateGrid())


def test_a_registered_method_is_listed_and_runs(toy_method):
    from hydroservo.studies.optimize import METHODS as now  # read from the registry now

    assert now[:5] == ("hill-climb", "nelder-mead", "powell", "l-bfgs-b", "cma-es")
    assert now[-1] == "toy-grid" and get("toy-grid") is toy_method
    result = hs.optimize("A", method="toy-grid", max_evals=11, settings=GridSettings(0.1))
    assert result.nfev == 11 and result.message.startswith("grid done")
    assert result.method == "toy-grid"
    # the best of the 11 points: the start and the ten +-10 % steps
    best = min((t for t in result.history if t.feasible), key=lambda t: t.value)
    assert result.fun == best.value and result.x == pytest.approx(list(best.design.values()))


def test_a_method_module_in_the_package_is_found(tmp_path, monkeypatch):
    """Adding a method is adding one module to hydroservo/studies/optimize/methods/: the registry
    imports every module of the package (here a folder added to its search path)."""
    import sys

    from hydroservo.studies.optimize import methods as registry

    registry.methods()
    (tmp_path / "toy_module.py").write_text(
        "from dataclasses import dataclass\n"
        "from . import register\n\n\n"
        "@dataclass(frozen=True)\nclass Settings:\n    pass\n\n\n"
        "class Start:\n    name = 'toy-start'\n    stochastic = False\n"
        "    settings_type = Settings\n\n"
        "    def run(self, problem, seed, settings):\n"
        "        problem.trial([0.0] * problem.space.dimension)\n"
        "        return 'evaluated the start'\n\n\n"
        "register(Start())\n"
    )
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "__path__", [*registry.__path__, str(tmp_path)])
    monkeypatch.setattr(registry, "_loaded", False)
    monkeypatch.delitem(
        sys.modules, "hydroservo.studies.optimize.methods.toy_module", raising=False
    )
    assert "toy-start" in registry.method_names()
    result = hs.optimize("A", method="toy-start", max_evals=7)
    assert result.nfev == 1 and result.fun == pytest.approx(hs.evaluate("A").index)
    sys.modules.pop("hydroservo.studies.optimize.methods.toy_module", None)


def test_settings_of_another_method_are_refused():
    with pytest.raises(hs.InputError, match="hill-climb takes HillClimbSettings"):
        hs.optimize("A", method="hill-climb", max_evals=10, settings=GridSettings())
    with pytest.raises(hs.InputError, match="unknown method 'simplex'"):
        hs.optimize("A", method="simplex")


def test_builtin_methods_say_whether_the_seed_matters():
    assert {name: m.stochastic for name, m in methods().items() if name in METHODS} == {
        "hill-climb": False,
        "nelder-mead": False,
        "powell": False,
        "l-bfgs-b": False,
        "cma-es": True,
    }
    a = hs.optimize("A", method="nelder-mead", max_evals=12, seed=1)
    b = hs.optimize("A", method="nelder-mead", max_evals=12, seed=2)
    assert a.x.tolist() == b.x.tolist() and (a.seed, b.seed) == (1, 2)


# --- the servo ------------------------------------------------------------------------


@pytest.mark.slow
def test_reproduce_meets_the_paper(tmp_path):
    """The paper's study from design A: stable optimum, every peak cut by at least the
    paper's percentage for it, the index by at least 5x."""
    from hydroservo.studies.reproduce import reproduce

    study = reproduce("A", out=tmp_path, max_evals=2000)
    optimum = hs.load_design(tmp_path / "best.toml")
    assert StabilityRequirement().met(margins(optimum, hs.load_machine()))
    paper = load_peak_table("table1-optimized").reduction_percent
    assert len(study.reduction_percent) == len(paper) == 6
    assert all(r >= p for r, p in zip(study.reduction_percent, paper))
    assert study.meets_paper_reductions and study.index_reduction_factor >= 5
    assert study.optimization.dt_check["passed"]
    report = (tmp_path / "report.md").read_text()
    for i, (r, p) in enumerate(zip(study.reduction_percent, paper), 1):
        assert f"**{r:.1f}** |" in report and f"| {p:.1f} |" in report, i
    for name in ("fig9-path-error.png", "bode-start.png", "bode-optimum.png", "history.jsonl"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert json.loads((tmp_path / "result.json").read_text()) == study.to_dict()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.slow
def test_every_method_reports_a_stable_improvement(method):
    result = hs.optimize("A", method=method, max_evals=150)
    assert result.success and result.fun < hs.evaluate("A").index
    assert StabilityRequirement().met(margins(result.design, hs.load_machine()))
    assert result.nfev == len(result.history) <= 150
    assert isinstance(result.x, np.ndarray) and result.x.shape == (5,)
    assert result.parameters == dict(zip(hs.DESIGN_KEYS, result.x))
    assert result.fun == pytest.approx(hs.evaluate(result.design).index, rel=1e-12)
    assert result.dt_check["passed"]


@pytest.mark.parametrize("name", ["hill-climb-A-20", "cma-es-A-30-seed-4"])
def test_golden_short_runs(name):
    method, _, evals = name.partition("-A-")
    evals, _, seed = evals.partition("-seed-")
    result = hs.optimize("A", method=method, max_evals=int(evals), seed=int(seed or 0))
    golden = GOLDEN[name]
    assert result.x == pytest.approx(golden["x"], rel=1e-6)
    assert result.fun == pytest.approx(golden["fun"], rel=1e-6)
    assert result.nfev == golden["nfev"]


@pytest.mark.slow
def test_designs_that_break_the_margins_are_never_reported():
    """docs/model.md section 6: lower indices lie at designs that break the margins; the
    search visits them, but the reported optimum always meets the requirement."""
    held = hs.optimize("A", method="cma-es", max_evals=300)
    broken = [t for t in held.history if t.completed and not t.feasible]
    assert broken, "the search should have visited designs that break the margins"
    assert held.trial.feasible and min(t.value for t in broken) < held.fun
    assert StabilityRequirement().met(margins(held.design, hs.load_machine()))
    free = hs.optimize("A", method="cma-es", max_evals=300, stability=None)
    assert free.success and not StabilityRequirement().met(margins(free.design, hs.load_machine()))


@pytest.mark.slow
def test_plain_penalty_stalls_on_the_margin_where_projection_moves_on():
    """docs/model.md section 6: the penalty variant stops early on the phase-margin
    boundary; the projection keeps moving along it for its whole budget."""
    penalty = hs.optimize("A", max_evals=600, settings=HillClimbSettings(constraints="penalty"))
    projection = hs.optimize("A", max_evals=600)
    assert penalty.nfev < 600 and "lambda fell below" in penalty.message
    assert min(penalty.trial.slack) < 0.02  # stopped on a margin boundary
    assert projection.nfev == 600 and projection.fun < penalty.fun


def test_parameter_space_dimension_and_names():
    space = ParameterSpace.from_bounds(
        "A", {"K3": (100.0, 5000.0)}, 4.0, extra={"Kff": (0.0, -1.0, 1.0)}
    )
    assert space.dimension == 6 and space.names == (*hs.DESIGN_KEYS, "Kff")
    a = hs.load_design("A").as_dict()
    assert space.bounds_dict()["K3"] == pytest.approx([100.0, 5000.0])
    assert space.bounds_dict()["K1"] == pytest.approx([a["K1"] / 4, a["K1"] * 4])
    u = np.zeros(6)
    u[5] = 0.25
    assert space.parameters(u) == pytest.approx({**a, "Kff": 0.25})


# --- results --------------------------------------------------------------------------


def test_optimization_result_round_trips_through_json(tmp_path):
    result = hs.optimize("A", method="nelder-mead", max_evals=10, seed=3)
    text = json.dumps(result.to_dict(history=True), allow_nan=False)
    back = OptimizationResult.from_dict(json.loads(text))
    assert back.to_dict(history=True) == result.to_dict(history=True)
    assert back.x.tolist() == result.x.tolist() and back.design == result.design
    assert [t.u for t in back.history] == [t.u for t in result.history]
    assert len(repr(result)) < 300 and "\n" not in repr(result)
    written = result.save(tmp_path)
    assert {p.name for p in written} == {"best.toml", "result.json"}
    assert hs.load_design(tmp_path / "best.toml") == result.design
    assert OptimizationResult.load(tmp_path).to_dict() == result.to_dict()
    drawn = result.plot()
    assert drawn.artists and drawn.artists[0].figure is drawn.figure


def test_a_failed_result_round_trips():
    failed = OptimizationResult(
        x=None,
        names=hs.DESIGN_KEYS,
        fun=math.inf,
        nfev=7,
        nit=0,
        success=False,
        message="nothing",
        history=[],
        margins=[],
        dt_check={},
        method="powell",
        seed=0,
        seconds=0.0,
        trial=None,
    )
    back = OptimizationResult.from_dict(json.loads(json.dumps(failed.to_dict())))
    assert back.x is None and back.design is None and back.fun == math.inf
    assert back.to_dict() == failed.to_dict()
    assert "success=False" in repr(back)


# --- resume ---------------------------------------------------------------------------


@pytest.mark.slow
def test_resume_after_interruption_matches_uninterrupted(tmp_path):
    """Python API: a run stopped by an exception resumes to the same result."""
    whole = hs.optimize("A", method="cma-es", max_evals=120, seed=3)

    def stop_after_50(event):
        if event.item.n >= 50:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        hs.optimize(
            "A",
            method="cma-es",
            max_evals=120,
            seed=3,
            out=tmp_path / "run",
            progress=stop_after_50,
        )
    simulated = []
    resumed = hs.optimize(
        "A",
        method="cma-es",
        max_evals=120,
        seed=3,
        out=tmp_path / "run",
        resume=True,
        progress=lambda e: simulated.append(not e.item.cached),
    )
    assert resumed.x.tolist() == whole.x.tolist() and resumed.fun == whole.fun
    assert resumed.nfev == whole.nfev == 120
    assert sum(simulated) == 120 - 51  # finished evaluations were not repeated
    assert OptimizationResult.load(tmp_path / "run").x.tolist() == whole.x.tolist()


def test_a_folder_holding_a_run_needs_resume(tmp_path):
    hs.optimize("A", method="nelder-mead", max_evals=8, out=tmp_path / "run")
    with pytest.raises(hs.InputError, match="already holds a run of 'optimize'; use --resume"):
        hs.optimize("A", method="nelder-mead", max_evals=8, out=tmp_path / "run")
    with pytest.raises(hs.InputError, match="--seed differs"):
        hs.optimize(
            "A", method="nelder-mead", max_evals=8, seed=1, out=tmp_path / "run", resume=True
        )


@pytest.mark.slow
def test_cli_kill_and_resume(tmp_path):
    """CLI (real processes): kill ``optimize`` mid-run, ``--resume`` it, compare with an
    uninterrupted run."""

    def cli(*args):
        return [sys.executable, "-m", "hydroservo.cli", *args]

    args = ["optimize", "--design", "A", "--method", "cma-es", "--seed", "5", "--max-evals", "400"]
    whole = subprocess.run(
        cli(*args, "--out", str(tmp_path / "whole"), "--json"), capture_output=True, text=True
    )
    assert whole.returncode == 0, whole.stderr
    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(
        cli(*args, "--out", str(run_dir)), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    history = run_dir / "history.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if history.exists() and history.read_text().count("\n") >= 150:
            break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    lines = history.read_text().count("\n")
    assert 150 <= lines < 400, "the run should have been stopped part way"
    resumed = subprocess.run(
        cli("optimize", "--out", str(run_dir), "--resume", "--json"), capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    a, b = json.loads(whole.stdout), json.loads(resumed.stdout)
    assert a["x"] == b["x"] and a["fun"] == b["fun"] and a["nfev"] == b["nfev"] == 400
    assert hs.load_design(run_dir / "best.toml").as_dict() == pytest.approx(
        b["parameters"], rel=1e-12
    )


# --- the command line ---------------------------------------------------------------


def test_cli_optimize_json_matches_the_golden_run(cli, tmp_path):
    run = cli("optimize", "--design", "A", "--max-evals", "20", "--out", tmp_path / "o", "--json")
    assert run.returncode == 0, run
    data = json.loads(run.stdout)
    golden = GOLDEN["hill-climb-A-20"]
    assert data["x"] == pytest.approx(golden["x"], rel=1e-6)
    assert data["fun"] == pytest.approx(golden["fun"], rel=1e-6)
    assert data["nfev"] == 20 and data["seed"] == 0 and data["method"] == "hill-climb"
    stored = json.loads((tmp_path / "o" / "run.json").read_text())
    assert stored["command"] == "optimize" and stored["settings"]["method"] == "hill-climb"
    assert len((tmp_path / "o" / "history.jsonl").read_text().splitlines()) == 20


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ["--design", "A", "--bound", "K3=1000:100", "--out", "X"],
            "lower bound must be below the upper",
        ),
        (["--design", "A", "--bound", "K3=1000:5000", "--out", "X"], "outside its bounds"),
        (["--design", "A", "--bound", "K3=abc", "--out", "X"], "KEY=LOW:HIGH"),
        (["--design", "A", "--bound", "Q=1:2", "--out", "X"], "unknown parameter 'Q'"),
        (["--design", "A", "--method", "simplex", "--out", "X"], "unknown method 'simplex'"),
        (["--design", "missing.toml", "--out", "X"], "missing.toml"),
        (["--out", "X", "--resume"], "no run to resume"),
        (["--design", "A"], "--out: give --out DIR"),
    ],
)
def test_bad_optimize_input_exits_2(cli, tmp_path, args, message):
    args = [str(tmp_path / a) if a == "X" else a for a in args]
    result = cli("optimize", *args)
    assert result.returncode == 2, result
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "X").exists()


@pytest.mark.slow
def test_cli_reproduce_json(cli, tmp_path):
    result = cli("reproduce", "--out", tmp_path, "--max-evals", "20", "--json")
    assert result.returncode == 0, result
    data = json.loads(result.stdout)
    table = tomllib.loads(
        (Path(hs.__file__).parent / "data" / "peaks" / "table1-optimized.toml").read_text()
    )
    assert data["paper"]["reduction_percent"] == table["reduction_percent"]
    a = hs.load_design("A").as_dict()
    assert data["start"]["design"] == a and data["start_name"] == "A"
    golden = GOLDEN["hill-climb-A-20"]
    assert list(data["optimum"]["design"].values()) == pytest.approx(golden["x"], rel=1e-6)
    assert data["optimum"]["index"] == pytest.approx(golden["fun"], rel=1e-6)
    # the reductions are those of the peaks printed, |e0| -> |e1|
    for r, p0, p1 in zip(
        data["reduction_percent"], data["start"]["peaks"], data["optimum"]["peaks"]
    ):
        e0, e1 = abs(p0["error_mils"]), abs(p1["error_mils"])
        assert r == pytest.approx(100 * (e0 - e1) / e0)
    report = (tmp_path / "report.md").read_text()
    assert report.count("\n| ") >= 6 + 2 + 2 + 8  # peaks, designs, terms, margins


@pytest.mark.slow
def test_reproduce_resumes_a_stopped_study(tmp_path):
    """A study killed part way and resumed ends where an uninterrupted one does."""
    from hydroservo.studies.reproduce import StudyResult, reproduce

    whole = reproduce("A", out=tmp_path / "whole", max_evals=150)

    def stop(event):
        if event.item.n >= 60:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reproduce(out=tmp_path / "cut", max_evals=150, progress=stop)
    fresh = []
    resumed = reproduce(
        out=tmp_path / "cut",
        max_evals=150,
        resume=True,
        progress=lambda e: fresh.append(not e.item.cached),
    )
    assert resumed.optimum["design"] == whole.optimum["design"]
    assert len(fresh) == 150 and sum(fresh) == 150 - 61
    back = StudyResult.from_dict(json.loads((tmp_path / "cut" / "result.json").read_text()))
    assert back.to_dict() == resumed.to_dict() and back.report() == resumed.report()


def test_resume_without_stability_matches_uninterrupted(tmp_path):
    """Unbounded slack (no stability requirement) survives the history file."""
    whole = hs.optimize("A", method="nelder-mead", max_evals=80, stability=None)

    def stop(event):
        if event.item.n >= 30:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        hs.optimize(
            "A",
            method="nelder-mead",
            max_evals=80,
            stability=None,
            out=tmp_path / "r",
            progress=stop,
        )
    resumed = hs.optimize(
        "A", method="nelder-mead", max_evals=80, stability=None, out=tmp_path / "r", resume=True
    )
    assert resumed.x.tolist() == whole.x.tolist() and resumed.fun == whole.fun


def test_reproduce_on_another_contour_does_not_compare_with_the_paper():
    from hydroservo.studies.reproduce import reproduce

    star = Path(__file__).resolve().parents[2] / "examples" / "star.nc"
    study = reproduce("A", contour=star, max_evals=7)
    assert study.optimum is not None and study.meets_paper_reductions is None
    peaks = len(study.start["peaks"])
    assert peaks != 6 and len(study.reduction_percent) == peaks
    report = study.report()
    assert "do not compare" in report
    assert sum(line.endswith("| – | – | – |") for line in report.splitlines()) == peaks
