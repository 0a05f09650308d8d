"""The identified parameters' distribution as an uncertainty file (``identify --out``
writes it as ``uncertainty.toml``, beside ``machine.toml``).

The fit works on the logarithms of the values, and its covariance is of them
(:mod:`.fit`), so each determined parameter is a lognormal: its median the estimate, its
``sigma`` (of the log) the half-width of its 95 % interval in the log over 1.96 (for a
Jacobian interval exactly the fit's standard deviation; for a profile-likelihood interval,
which may be lopsided, its mean half-width). Their correlation is the fit's (of the
logarithms, what a lognormal's copula correlation is: :mod:`hydroservo.studies.correlation`).
A parameter the data do not determine is uniform over the fit's bounds, uncorrelated: all
the data say is that it lies there. A controller value a drive's fit may free (``Kp``)
is not a machine value and is left out (the file says so).

``montecarlo``, ``optimize --uncertainty`` and ``anticipate --robust-machines`` read the
file: the machines drawn are those the measurement allows.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.special import ndtri

from hydroservo.studies.correlation import Correlation
from hydroservo.studies.machine_values import value_keys
from hydroservo.studies.uncertainty import (
    Distribution,
    Uncertainty,
    split_name,
    write_uncertainty,
)

__all__ = ["identified_uncertainty", "write_identified_uncertainty", "UNCERTAINTY_FILE"]

UNCERTAINTY_FILE = "uncertainty.toml"
Z_95 = float(ndtri(0.975))  # a 95 % interval is +-Z_95 standard deviations
ROUNDING = 1e-12  # a correlation this small is the covariance's rounding: written as 0


def identified_uncertainty(result) -> tuple[Uncertainty, str]:
    """The fitted parameters' distribution and correlation, and the comment the file
    carries (where it comes from, what was left out).

    Parameters
    ----------
    result : IdentificationResult

    Returns
    -------
    (Uncertainty, str)
    """
    parameters: dict[str, Distribution] = {}
    correlated: list[int] = []
    undetermined, left_out = [], []
    machine_keys = value_keys(result.start_machine)
    for i, p in enumerate(result.parameters):
        key, _axis = split_name(p.name)
        if key not in machine_keys:
            left_out.append(p.name)
            continue
        lo, hi = p.ci95
        if p.interval.startswith("none") or not (0 < lo <= hi < math.inf):
            parameters[p.name] = Distribution(distribution="uniform", lower=p.low, upper=p.high)
            undetermined.append(p.name)
            continue
        sigma = math.log(hi / lo) / (2 * Z_95)
        parameters[p.name] = Distribution(distribution="lognormal", median=p.value, sigma=sigma)
        correlated.append(i)
    names = tuple(result.parameters[i].name for i in correlated)
    matrix = np.asarray(result.correlation, dtype=float)[np.ix_(correlated, correlated)]
    correlation = None
    if len(names) > 1:
        matrix = np.clip(np.nan_to_num((matrix + matrix.T) / 2, nan=0.0), -1.0, 1.0)
        matrix[np.abs(matrix) < ROUNDING] = 0.0  # two axes' keys: apart but for rounding
        matrix = _semidefinite(matrix)
        correlation = Correlation(names, tuple(tuple(float(v) for v in row) for row in matrix))
    comment = [
        f"The distribution of the values identified for machine {result.start_machine.name}",
        "(written by hydroservo identify): each a lognormal about its estimate, sigma (of",
        "the log) from its 95 % interval; the correlation is the fit's (of the logarithms).",
    ]
    if undetermined:
        comment.append(
            f"Not determined by these data, uniform over the fit's bounds: "
            f"{', '.join(undetermined)}."
        )
    if left_out:
        comment.append(
            f"Controller values fitted, not machine values, left out: {', '.join(left_out)}."
        )
    uncertainty = Uncertainty(parameters, name="identified", correlation=correlation)
    return uncertainty, "\n".join(comment)


def _semidefinite(matrix: np.ndarray) -> np.ndarray:
    """A correlation matrix with unit diagonal and no negative eigenvalue: the fit's is
    one by construction (``V diag(1/s^2) V^T``) but for rounding, which is taken out."""
    values, vectors = np.linalg.eigh(matrix)
    if values.min() < 0:
        matrix = (vectors * np.clip(values, 0.0, None)) @ vectors.T
        scale = np.sqrt(np.clip(np.diag(matrix), 1e-300, None))
        matrix = matrix / np.outer(scale, scale)
        matrix = (matrix + matrix.T) / 2
    np.fill_diagonal(matrix, 1.0)
    return np.clip(matrix, -1.0, 1.0)


def write_identified_uncertainty(result, folder: Path) -> Path:
    """Write ``folder / UNCERTAINTY_FILE`` for an identification result (its
    :func:`identified_uncertainty`); returns the path."""
    uncertainty, comment = identified_uncertainty(result)
    names = ", ".join(uncertainty.parameters)
    description = f"{names} as identified on {result.start_machine.name}"
    return write_uncertainty(uncertainty, Path(folder) / UNCERTAINTY_FILE, comment, description)
