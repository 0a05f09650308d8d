"""Issue 20: every result's ``plot`` does what the README promises.

"Plots draw on the axes given, or on a new ``matplotlib.figure.Figure`` (never switching a
notebook's backend), and return a ``Drawn`` (figure, axes, artists)": the same call,
``plot(path=None, *, ax=None, ...)``, on every result class. ``OptimizationResult.plot()``
and ``CalibrationResult.plot()`` returned a bare list of artists and drew on their own
figure only; the others took ``ax`` first or did not take it at all.
"""

import warnings
from pathlib import Path

import pytest
from matplotlib.figure import Figure

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.io.plots import Drawn

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _quietly(make):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return make()


def _planned():
    contour = hs.load_contour(EXAMPLES / "star.nc")
    limits = hs.MotionLimits.from_machine(hs.load_machine(EXAMPLES / "machine-limits.toml"))
    return hs.plan(contour, limits)


def _circle():
    from hydroservo.studies.circle import simulate_circular_test

    return simulate_circular_test("A", "paper")


def _step():
    from hydroservo.studies.response import step_response

    return step_response("A", "paper", amplitude=0.01)


def _sweep():
    from hydroservo.studies.response import sine_sweep

    return sine_sweep("A", "paper", frequencies_hz=[8.0])


def _identified():
    from hydroservo.studies.identify import identify

    return identify([EXAMPLES / "rev-measured.csv"], "A", fit_names=["TF"], global_evaluations=8)


def _compared():
    from hydroservo.studies.comparison import compare

    return compare("B", evals=8, anticipation=False)


RESULTS = {
    "Evaluation": lambda: hs.evaluate("A"),
    "OptimizationResult": lambda: hs.optimize("A", method="nelder-mead", max_evals=8),
    "CalibrationResult": lambda: hs.calibrate("table1-initial", "A", max_evals=8, polish_evals=7),
    "StudyResult": lambda: hs.reproduce("A", max_evals=8),
    "AnticipationResult": lambda: hs.anticipate("B", "learning", robust=False, iterations=1),
    "MonteCarloResult": lambda: hs.montecarlo(
        "B", EXAMPLES / "uncertainty-10pct.toml", samples=3, seed=1, workers=1
    ),
    "SensitivityResult": lambda: hs.sensitivity("B"),
    "MarginsResult": lambda: hs.margins("A"),
    "TimeResponse": _step,
    "FrequencyResponse": _sweep,
    "PlannedCommand": _planned,
    "CircularTestResult": _circle,
}
SLOW_RESULTS = {"IdentificationResult": _identified, "Comparison": _compared}


def _same_layout(drawn: Drawn):
    """A new figure with axes like the drawn ones (same count and projections)."""
    fig = Figure()
    n = len(drawn.axes)
    return fig, [fig.add_subplot(n, 1, i + 1, projection=a.name) for i, a in enumerate(drawn.axes)]


def _check(result):
    drawn = result.plot()
    assert isinstance(drawn, Drawn)
    assert isinstance(drawn.figure, Figure)  # not pyplot's: no backend switched
    assert drawn.axes and all(a.figure is drawn.figure for a in drawn.axes)
    assert drawn.artists  # the data it drew
    # on the axes given
    fig, axes = _same_layout(drawn)
    again = result.plot(ax=axes if len(axes) > 1 else axes[0])
    assert again.figure is fig and list(again.axes) == axes
    assert all(getattr(a, "axes", None) in axes for a in again.artists)
    # axes given where the path goes: said, not a confusing savefig error
    with pytest.raises(TypeError, match="ax="):
        result.plot(axes[0])


def _writes(result, tmp_path):
    """The path is the first argument of every plot, and the file is written."""
    target = tmp_path / "plot.png"
    result.plot(target)
    assert target.stat().st_size > 1000


@pytest.mark.parametrize("kind", list(RESULTS))
def test_plot_returns_drawn_on_the_axes_given_or_a_new_figure(kind):
    result = _quietly(RESULTS[kind])
    assert type(result).__name__ == kind
    _check(result)


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(RESULTS) + list(SLOW_RESULTS))
def test_plot_writes_the_file_named_first(kind, tmp_path):
    result = _quietly({**RESULTS, **SLOW_RESULTS}[kind])
    assert type(result).__name__ == kind
    if kind in SLOW_RESULTS:
        _check(result)
    _writes(result, tmp_path)


@pytest.mark.slow
def test_anticipation_command_plot_is_drawn_the_same_way(tmp_path):
    result = _quietly(RESULTS["AnticipationResult"])
    drawn = result.plot_command()
    assert isinstance(drawn, Drawn) and drawn.artists
    fig, axes = _same_layout(drawn)
    again = result.plot_command(ax=axes if len(axes) > 1 else axes[0])
    assert again.figure is fig and list(again.axes) == axes
    assert list(result.plot_command(ax=axes if len(axes) > 1 else axes[0]).axes) == axes
