"""Correlated uncertainty files (issue 23): the [correlation] table, one axis's own tables,
the Gaussian copula's draws, the writer, and the file identify writes."""

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.io.runfolder import digest
from hydroservo.studies.correlation import Correlation
from hydroservo.studies.identify.result import IdentificationResult, ParameterEstimate
from hydroservo.studies.identify.uncertainty_file import (
    identified_uncertainty,
    write_identified_uncertainty,
)
from hydroservo.studies.uncertainty import (
    Distribution,
    Uncertainty,
    load_uncertainty,
    sample_machines,
    write_uncertainty,
)

N = 4000
# a sampled correlation's standard error is about (1 - rho^2) / sqrt(n); 4 of them
TOLERANCE = 4 / math.sqrt(N)

PAIR = """
[JL]
distribution = "normal"
std_percent = 10
[B]
distribution = "normal"
std_percent = 10
"""


def _file(tmp_path, text, name="u.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _column(samples, key, axis="x"):
    return np.array([s[axis][key] for s in samples])


@pytest.fixture(scope="module")
def paper():
    return hs.load_machine("paper")


def test_a_file_without_correlations_draws_and_hashes_as_before(paper):
    """Bit for bit what the shipped 10pct file drew, and its run-folder fingerprint, before
    correlations existed (the numbers of the code before this change)."""
    spread = load_uncertainty("10pct")
    first = spread.sample(paper, 50, 0)[0]["x"]
    assert first == {
        "JL": 0.01853008630460091,
        "TF": 20.714760821317913,
        "thetaD": 0.11868031620358599,
        "B": 194224.66988009244,
        "V": 1.2604227482289538,
    }
    assert digest(spread) == "04d3cdf791845ddfb6f9628f6287560fde1dbaba91c057771ea1b91ec371f19e"


def test_the_example_file_draws_its_correlation_and_each_axiss_backlash(paper):
    from pathlib import Path

    example = Path(__file__).parents[2] / "examples" / "uncertainty-correlated.toml"
    drawn = load_uncertainty(example).sample(paper, N, 1)
    r = np.corrcoef(_column(drawn, "JL"), _column(drawn, "TF"))[0, 1]
    assert r == pytest.approx(0.7, abs=TOLERANCE)
    assert np.all(_column(drawn, "thetaD", "x") != _column(drawn, "thetaD", "y"))
    assert np.all(_column(drawn, "JL", "x") == _column(drawn, "JL", "y"))


def test_one_axis_tables_for_both_axes_draw_as_independent_axes(tmp_path, paper):
    """[TF.x] and [TF.y] are drawn as [TF] with independent_axes = true (x, then y)."""
    table = 'distribution = "normal"\nstd_percent = 10\n'
    apart = _file(tmp_path, f"[TF.x]\n{table}[TF.y]\n{table}", "apart.toml")
    independent = _file(tmp_path, f"independent_axes = true\n[TF]\n{table}", "ind.toml")
    a = load_uncertainty(apart).sample(paper, 20, 3)
    assert a == load_uncertainty(independent).sample(paper, 20, 3)
    only_x = _file(tmp_path, f"[TF.x]\n{table}", "x.toml")
    drawn = load_uncertainty(only_x).sample(paper, 5, 3)
    assert all(s["y"] == {} for s in drawn)  # y keeps its value
    machines = sample_machines(paper, drawn)
    assert {m.y.TF for m in machines} == {paper.y.TF}
    assert len({m.x.TF for m in machines}) == 5


@pytest.mark.parametrize("rho", [0.9, -0.6])
def test_the_sampled_correlation_is_the_files_for_each_marginal(tmp_path, paper, rho):
    """Normal: the values' correlation; lognormal: their logarithms'; uniform: 6/pi
    asin(rho/2) (the Gaussian copula's); each within sampling error."""
    text = f"""
[JL]
distribution = "normal"
std_percent = 10
[B]
distribution = "normal"
std_percent = 10
[TF]
distribution = "lognormal"
std_percent = 20
[thetaD]
distribution = "lognormal"
sigma = 0.1
[KS]
distribution = "uniform"
percent = 20
[KQ]
distribution = "uniform"
percent = 20
[correlation]
pairs = [["JL", "B", {rho}], ["TF", "thetaD", {rho}], ["KS", "KQ", {rho}]]
"""
    drawn = load_uncertainty(_file(tmp_path, text)).sample(paper, N, 11)
    normal = np.corrcoef(_column(drawn, "JL"), _column(drawn, "B"))[0, 1]
    logs = np.corrcoef(np.log(_column(drawn, "TF")), np.log(_column(drawn, "thetaD")))[0, 1]
    uniform = np.corrcoef(_column(drawn, "KS"), _column(drawn, "KQ"))[0, 1]
    assert normal == pytest.approx(rho, abs=TOLERANCE)
    assert logs == pytest.approx(rho, abs=TOLERANCE)
    assert uniform == pytest.approx(6 / math.pi * math.asin(rho / 2), abs=TOLERANCE)
    # the marginals are the file's: a normal's spread, a uniform's range
    assert _column(drawn, "JL").std() == pytest.approx(0.1 * paper.x.JL, rel=0.05)
    ks = _column(drawn, "KS")
    assert 0.8 * paper.x.KS <= ks.min() < 0.81 * paper.x.KS < 1.19 * paper.x.KS < ks.max()


def test_a_strongly_correlated_pair_widens_a_sum_and_narrows_a_difference(tmp_path, paper):
    """var(a X + b Y) = a^2 sx^2 + b^2 sy^2 + 2 a b rho sx sy: with rho = 0.9 the sum of the
    relative deviations spreads sqrt(3.8/2) times as wide as without, their difference
    sqrt(0.2/2) as wide."""
    plain = load_uncertainty(_file(tmp_path, PAIR, "plain.toml"))
    both = _file(tmp_path, PAIR + '[correlation]\npairs = [["JL", "B", 0.9]]\n', "c.toml")
    correlated = load_uncertainty(both)

    def spreads(spread):
        drawn = spread.sample(paper, N, 5)
        x = _column(drawn, "JL") / paper.x.JL - 1
        y = _column(drawn, "B") / paper.x.B - 1
        return (x + y).std(), (x - y).std()

    (sum0, diff0), (sum9, diff9) = spreads(plain), spreads(correlated)
    assert sum0 == pytest.approx(0.1 * math.sqrt(2), rel=0.05)
    assert diff0 == pytest.approx(0.1 * math.sqrt(2), rel=0.05)
    assert sum9 == pytest.approx(0.1 * math.sqrt(3.8), rel=0.05)
    assert diff9 == pytest.approx(0.1 * math.sqrt(0.2), rel=0.05)


def test_correlated_draws_are_seeded_and_keep_bounds_and_valid_range(tmp_path, paper):
    """A cut marginal (lower bound, TF >= 0) stays cut; the same seed draws the same."""
    text = """
[TF]
distribution = "normal"
std_percent = 80
lower = 0.0
[JL]
distribution = "normal"
mean = 0.002
std = 0.004
upper = 0.01
[correlation]
names = ["TF", "JL"]
matrix = [[1.0, 0.7], [0.7, 1.0]]
"""
    spread = load_uncertainty(_file(tmp_path, text))
    a = spread.sample(paper, N, 2)
    assert a == spread.sample(paper, N, 2)
    assert a != spread.sample(paper, N, 3)
    tf, jl = _column(a, "TF"), _column(a, "JL")
    assert tf.min() >= 0 and jl.min() > 0 and jl.max() <= 0.01  # JL > 0: a machine's rule
    sample_machines(paper, [a[int(np.argmin(jl))], a[int(np.argmin(tf))]])  # valid machines
    # the cut marginal is what the file without the correlation draws
    alone = load_uncertainty(_file(tmp_path, text.split("[correlation]")[0], "alone.toml"))
    tf_alone = _column(alone.sample(paper, N, 2), "TF")
    assert tf.mean() == pytest.approx(tf_alone.mean(), rel=0.05)
    assert tf.std() == pytest.approx(tf_alone.std(), rel=0.05)


def test_a_singular_correlation_of_one_draws_the_same_scores(tmp_path, paper):
    text = PAIR + '[correlation]\npairs = [["JL", "B", 1.0]]\n'
    drawn = load_uncertainty(_file(tmp_path, text)).sample(paper, 200, 1)
    x = _column(drawn, "JL") / paper.x.JL - 1
    y = _column(drawn, "B") / paper.x.B - 1
    assert np.allclose(x, y, atol=1e-12)


def test_independent_axes_correlate_within_each_axis_only(tmp_path, paper):
    text = "independent_axes = true\n" + PAIR + '[correlation]\npairs = [["JL", "B", 0.8]]\n'
    drawn = load_uncertainty(_file(tmp_path, text)).sample(paper, N, 4)
    for axis in ("x", "y"):
        r = np.corrcoef(_column(drawn, "JL", axis), _column(drawn, "B", axis))[0, 1]
        assert r == pytest.approx(0.8, abs=TOLERANCE)
    across = np.corrcoef(_column(drawn, "JL", "x"), _column(drawn, "B", "y"))[0, 1]
    assert across == pytest.approx(0.0, abs=TOLERANCE)


def test_a_drive_plants_keys_are_drawn_correlated():
    machine = hs.load_machine("ballscrew")
    spread = Uncertainty(
        {
            "mass": Distribution(distribution="normal", std_percent=10),
            "k_axial.x": Distribution(distribution="lognormal", std_percent=10),
        },
        correlation=Correlation(("mass", "k_axial.x"), ((1.0, -0.7), (-0.7, 1.0))),
    )
    drawn = spread.sample(machine, N, 8)
    r = np.corrcoef(_column(drawn, "mass"), np.log(_column(drawn, "k_axial")))[0, 1]
    assert r == pytest.approx(-0.7, abs=TOLERANCE)
    assert "k_axial" not in drawn[0]["y"]
    machines = sample_machines(machine, drawn[:3])
    assert machines[0].x.plant.k_axial == drawn[0]["x"]["k_axial"]
    assert machines[0].y.plant.k_axial == machine.y.plant.k_axial


def test_the_writer_and_reader_round_trip(tmp_path):
    text = """
description = "hand-written"
[JL]
distribution = "normal"
std = 0.002
lower = 1e-6
[TF.x]
distribution = "uniform"
lower = 10
upper = 30
[TF.y]
distribution = "lognormal"
median = 21.0
sigma = 0.15
[B]
distribution = "lognormal"
std_percent = 12.5
[correlation]
pairs = [["JL", "TF.x", -0.25], ["B", "TF.y", 0.5]]
"""
    read = load_uncertainty(_file(tmp_path, text))
    again = load_uncertainty(write_uncertainty(read, tmp_path / "out.toml", "a\nb", "d"))
    assert again.parameters == read.parameters
    assert list(again.parameters) == ["JL", "TF.x", "TF.y", "B"]
    assert again.correlation == read.correlation
    assert again.correlation.of(["TF.x", "JL", "TF.y"])[0, 1] == -0.25
    assert (tmp_path / "out.toml").read_text().startswith("# a\n# b\n")
    # no correlation, independent axes: written and read back as such
    plain = Uncertainty({"JL": read.parameters["JL"]}, True)
    back = load_uncertainty(write_uncertainty(plain, tmp_path / "plain.toml"))
    assert back.independent_axes and back.correlation is None
    assert back.parameters == plain.parameters


CORRELATED = PAIR + '[TF.x]\ndistribution = "normal"\nstd_percent = 10\n'


@pytest.mark.parametrize(
    "table, message",
    [
        ("correlation = 3", "u.toml: 'correlation' must be a table"),
        ("[correlation]\nrho = 1", "u.toml [correlation]: unknown key 'rho'"),
        (
            '[correlation]\npairs = [["JL", "B", 0.5]]\nnames = ["JL", "B"]',
            "u.toml [correlation]: give pairs, or names and matrix, not both",
        ),
        ('[correlation]\nnames = ["JL", "B"]', "u.toml [correlation]: missing key 'matrix'"),
        ("[correlation]\nmatrix = [[1.0]]", "u.toml [correlation]: missing key 'names'"),
        ("[correlation]\npairs = []", "u.toml [correlation]: key 'pairs': a list of"),
        ('[correlation]\npairs = [["JL", "B"]]', "key 'pairs', item 1: expected [name, name"),
        (
            '[correlation]\npairs = [["JL", "K1", 0.5]]',
            "u.toml [correlation]: key 'pairs', item 1: 'K1' is not a parameter of this file",
        ),
        ('[correlation]\npairs = [["TF", "JL", 0.5]]', "'TF' is not a parameter"),
        ('[correlation]\npairs = [[1, "JL", 0.5]]', "a parameter name must be a string"),
        ('[correlation]\npairs = [["JL", "JL", 0.5]]', "'JL' with itself"),
        (
            '[correlation]\npairs = [["JL", "B", 0.5], ["B", "JL", 0.5]]',
            "key 'pairs', item 2: the pair B, JL is given twice",
        ),
        ('[correlation]\npairs = [["JL", "B", 1.5]]', "correlation 1.5 is outside [-1, 1]"),
        ('[correlation]\npairs = [["JL", "B", nan]]', "correlation nan is outside [-1, 1]"),
        ('[correlation]\npairs = [["JL", "B", true]]', "a correlation must be a number"),
        ('[correlation]\npairs = [["JL", "B", "0.5"]]', "a correlation must be a number"),
        (
            '[correlation]\npairs = [["JL", "B", 0.9], ["JL", "TF.x", 0.9], ["B", "TF.x", -0.9]]',
            "u.toml [correlation]: key 'pairs': the correlations are not positive semi-definite",
        ),
        ('[correlation]\nnames = "JL"\nmatrix = [[1.0]]', "key 'names': a list of the file's"),
        (
            '[correlation]\nnames = ["JL", "JL"]\nmatrix = [[1.0, 0.0], [0.0, 1.0]]',
            "key 'names': 'JL' is named twice",
        ),
        (
            '[correlation]\nnames = ["JL", "V"]\nmatrix = [[1.0, 0.0], [0.0, 1.0]]',
            "key 'names': 'V' is not a parameter of this file (its parameters: JL, B, TF.x)",
        ),
        (
            '[correlation]\nnames = ["JL", "B"]\nmatrix = [[1.0, 0.0]]',
            "u.toml [correlation]: key 'matrix': must be 2 rows of 2 numbers",
        ),
        (
            '[correlation]\nnames = ["JL", "B"]\nmatrix = [[1.0, 0.5], [0.4, 1.0]]',
            "u.toml [correlation]: key 'matrix': not symmetric: B, JL is 0.4 but JL, B is 0.5",
        ),
        (
            '[correlation]\nnames = ["JL", "B"]\nmatrix = [[1.0, 0.5], [0.5, 0.9]]',
            "u.toml [correlation]: key 'matrix': its diagonal must be 1",
        ),
        (
            '[correlation]\nnames = ["JL", "B"]\nmatrix = [[1.0, -2.0], [-2.0, 1.0]]',
            "key 'matrix': correlation -2.0 is outside [-1, 1]",
        ),
        (
            '[correlation]\nnames = ["JL", "B", "TF.x"]\n'
            "matrix = [[1.0, 0.9, 0.9], [0.9, 1.0, -0.9], [0.9, -0.9, 1.0]]",
            "u.toml [correlation]: key 'matrix': the correlations are not positive",
        ),
        ('[TF.z]\ndistribution = "normal"\nstd = 1', "u.toml [TF.z]: unknown axis 'z' (x or y)"),
        (
            '[V]\ndistribution = "normal"\nstd = 1\n[V.x]\ndistribution = "normal"\nstd = 1',
            "u.toml: 'V': give [V] (both axes) or [V.x] / [V.y] (one axis each), not both",
        ),
        ('[TF.y]\ndistribution = "normal"', "u.toml [TF.y]: a normal distribution needs std"),
    ],
)
def test_each_bad_correlation_or_axis_table_is_refused_in_one_line(tmp_path, table, message):
    text = CORRELATED + table if table.startswith("[") else table + "\n" + CORRELATED
    path = _file(tmp_path, text + "\n")
    with pytest.raises(InputError) as caught:
        load_uncertainty(path)
    text = str(caught.value)
    assert "\n" not in text and text.startswith(str(path)), text
    assert message in text, text


def test_independent_axes_with_one_axis_tables_is_refused(tmp_path, paper):
    path = _file(tmp_path, "independent_axes = true\n" + CORRELATED)
    with pytest.raises(InputError, match=r"u\.toml: key 'independent_axes': give one axis's"):
        load_uncertainty(path)
    with pytest.raises(InputError, match="key 'independent_axes'"):
        Uncertainty({"TF.x": Distribution(distribution="uniform", percent=5)}, True)


def test_a_correlation_built_in_code_is_checked_as_a_files():
    normal = Distribution(distribution="normal", std_percent=10)
    with pytest.raises(InputError, match="'B' is not a parameter of this file"):
        Uncertainty({"JL": normal}, correlation=Correlation(("JL", "B"), ((1, 0), (0, 1))))
    with pytest.raises(InputError, match="not symmetric"):
        Uncertainty(
            {"JL": normal, "B": normal},
            correlation=Correlation(("JL", "B"), ((1.0, 0.2), (0.3, 1.0))),
        )


def test_a_one_axis_key_the_plant_does_not_have_is_refused(tmp_path):
    path = _file(tmp_path, '[TF.x]\ndistribution = "normal"\nstd_percent = 10\n')
    with pytest.raises(InputError, match=r"u\.toml: key 'TF' is not a value of plant ballscrew"):
        load_uncertainty(path).sample(hs.load_machine("ballscrew"), 4, 0)


def test_a_cut_that_leaves_almost_nothing_is_refused_with_a_correlation(tmp_path, paper):
    text = PAIR.replace("std_percent = 10\n", "std_percent = 10\nlower = 1.0\n", 1)
    path = _file(tmp_path, text + '[correlation]\npairs = [["JL", "B", 0.5]]\n')
    with pytest.raises(InputError, match=r"u.toml \[JL\]: the distribution gives \(almost\)"):
        load_uncertainty(path).sample(paper, 4, 0)


# -- identify's uncertainty.toml -------------------------------------------------------


def _result(machine, estimates, correlation):
    return IdentificationResult(
        parameters=tuple(estimates),
        correlation=np.array(correlation, dtype=float),
        machine=machine,
        start_machine=machine,
        experiments=(),
        chi2=1.0,
        s2=1.0,
        autocorrelation_factor=1.0,
        warnings=(),
        validation=None,
        fit_info={},
    )


def _estimate(name, value, sigma, method="jacobian"):
    half = 1.959963984540054 * sigma
    ci = (value * math.exp(-half), value * math.exp(half))
    return ParameterEstimate(name, value, value, ci, method, value / 10, value * 10)


def test_identify_writes_lognormals_with_the_fits_correlation(tmp_path, paper):
    estimates = [
        _estimate("TF.x", 22.0, 0.05),
        _estimate("JL", 0.02, 0.02),
        _estimate("B", 2.1e5, 0.1),
        ParameterEstimate("V", 1.4, 1.4, (0.14, 14.0), "none: not determined", 0.14, 14.0),
    ]
    correlation = [
        [1.0, 0.6, -0.2, math.nan],
        [0.6, 1.0, 0.3, math.nan],
        [-0.2, 0.3, 1.0, math.nan],
        [math.nan, math.nan, math.nan, 1.0],
    ]
    result = _result(paper, estimates, correlation)
    spread, comment = identified_uncertainty(result)
    jl = spread.parameters["JL"]
    assert (jl.distribution, jl.median, jl.sigma) == ("lognormal", 0.02, pytest.approx(0.02))
    assert spread.parameters["V"] == Distribution(distribution="uniform", lower=0.14, upper=14.0)
    assert spread.correlation.names == ("TF.x", "JL", "B")
    assert "Not determined by these data, uniform over the fit's bounds: V." in comment
    path = write_identified_uncertainty(result, tmp_path)
    assert path.name == "uncertainty.toml" and "[TF.x]" in path.read_text()
    read = load_uncertainty(path)
    assert read.parameters == spread.parameters and read.correlation == spread.correlation
    drawn = read.sample(paper, N, 6)
    logs = np.log([_column(drawn, "TF"), _column(drawn, "JL"), _column(drawn, "B")])
    assert np.corrcoef(logs)[0, 1] == pytest.approx(0.6, abs=TOLERANCE)
    assert np.std(logs[2]) == pytest.approx(0.1, rel=0.05)
    assert np.exp(np.median(logs[1])) == pytest.approx(0.02, rel=0.01)
    # the draws' 95 % interval is the fit's
    lo, hi = np.quantile(_column(drawn, "B"), [0.025, 0.975])
    assert lo == pytest.approx(estimates[2].ci95[0], rel=0.03)
    assert hi == pytest.approx(estimates[2].ci95[1], rel=0.03)


def test_a_correlation_off_by_rounding_is_written_semidefinite(paper):
    """A fit's correlation of exactly +-1 pairs can miss semi-definiteness by rounding:
    identify still writes a file that reads back."""
    estimates = [_estimate(k, v, 0.01) for k, v in (("JL", 0.02), ("B", 2e5), ("V", 1.4))]
    almost = [[1.0, 1.0, -1.0], [1.0, 1.0, -0.9999], [-1.0, -0.9999, 1.0]]
    spread, _ = identified_uncertainty(_result(paper, estimates, almost))
    matrix = np.array(spread.correlation.matrix)
    assert np.linalg.eigvalsh(matrix).min() >= -1e-9
    assert np.allclose(matrix, almost, atol=1e-3) and np.all(np.diag(matrix) == 1.0)


def test_a_drives_controller_values_are_left_out(tmp_path):
    machine = hs.load_machine("ballscrew")
    estimates = [_estimate("mass", 40.0, 0.01), _estimate("Kp", 50.0, 0.05)]
    spread, comment = identified_uncertainty(_result(machine, estimates, np.eye(2)))
    assert list(spread.parameters) == ["mass"] and spread.correlation is None
    assert "left out: Kp" in comment


# -- the robust commands read it -------------------------------------------------------

IDENTIFIED = """
[TF.x]
distribution = "lognormal"
median = 24.5
sigma = 0.02
[TF.y]
distribution = "lognormal"
median = 24.6
sigma = 0.02
[JL]
distribution = "lognormal"
median = 0.025
sigma = 0.04
[correlation]
names = ["TF.x", "TF.y", "JL"]
matrix = [[1.0, 0.0, -0.6], [0.0, 1.0, -0.6], [-0.6, -0.6, 1.0]]
"""


def test_the_robust_optimization_samples_its_machines_from_the_file(tmp_path, paper):
    from hydroservo.simulation.run import Simulation
    from hydroservo.studies.robust import RobustSimulation

    path = _file(tmp_path, IDENTIFIED)
    robust = RobustSimulation.sampled(Simulation(machine=paper), path, 40, seed=9, workers=1)
    expected = sample_machines(paper, load_uncertainty(path).sample(paper, 40, 9))
    assert robust.machines == expected
    tf_x = np.log([m.x.TF for m in robust.machines])
    assert np.corrcoef(tf_x, np.log([m.x.JL for m in robust.machines]))[0, 1] < -0.3


@pytest.mark.parametrize("sampling", ["random", "spread", "vertices"])
def test_anticipates_sampled_machines_take_one_axis_tables_and_correlation(
    tmp_path, paper, sampling
):
    from hydroservo.simulation.run import Simulation
    from hydroservo.studies.anticipate.optimal import OptimalSettings, _sampled_machines

    settings = OptimalSettings(
        robust_machines=6, uncertainty=str(_file(tmp_path, IDENTIFIED)), sampling=sampling
    )
    machines = _sampled_machines(Simulation(machine=paper), settings)
    assert len(machines) == 6
    assert all(m.x.JL == m.y.JL for m in machines)  # one draw of JL for both axes
    assert len({m.x.TF for m in machines}) > 1 and len({m.y.TF for m in machines}) > 1
    assert all(m.x.TF != paper.x.TF and m.y.TF != paper.y.TF for m in machines)
