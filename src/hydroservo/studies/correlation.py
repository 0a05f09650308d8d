"""The correlation of an uncertainty file's parameters: read, checked, and the correlated
normal scores its draws are made from.

An uncertainty file (:mod:`hydroservo.studies.uncertainty`) may have one
``[correlation]`` table, in either of two forms (a pair or a name not given is
uncorrelated)::

    [correlation]                     # by pairs: what a hand-written file needs
    pairs = [["JL", "B", 0.8], ["TF", "thetaD", -0.3]]

    [correlation]                     # a matrix with its names (what identify writes)
    names = ["TF", "thetaD", "JL"]
    matrix = [[1.0, -0.3, 0.1], [-0.3, 1.0, 0.0], [0.1, 0.0, 1.0]]

The names are the file's parameters (``TF``, or one axis's ``TF.x``). The matrix must be
symmetric with a unit diagonal, its entries within [-1, 1], and positive semi-definite
(else no joint distribution has these correlations); each refusal is one line naming the
file and the key.

The correlation is that of a Gaussian copula: the draws are made from correlated standard
normal scores ``z = L w`` (``w`` independent standard normals, ``L`` the Cholesky factor
of the matrix, or its symmetric square root when the matrix is singular), each mapped
through its parameter's own marginal. For a normal parameter without bounds that is the
multivariate normal with exactly this correlation; for lognormals it is the correlation of
the logarithms; for a uniform or a bounded parameter it is the correlation of the normal
scores (a uniform pair's own correlation is ``6/pi asin(rho/2)``, within 0.02 of rho).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError

__all__ = ["Correlation", "read_correlation", "normal_scores"]

# a computed matrix (identify's) may miss symmetry, its unit diagonal or semi-definiteness
# by rounding: within these it is taken as it is meant
SYMMETRY_TOLERANCE = 1e-9
EIGENVALUE_TOLERANCE = 1e-9
FORMS = ("pairs", "names", "matrix")


@dataclass(frozen=True)
class Correlation:
    """The correlation matrix of some of an uncertainty's parameters.

    Parameters
    ----------
    names : tuple of str
        The parameters it is of (those not named are uncorrelated with every other).
    matrix : tuple of tuple of float
        Symmetric, unit diagonal, positive semi-definite (checked by
        :func:`read_correlation`).
    """

    names: tuple[str, ...]
    matrix: tuple[tuple[float, ...], ...]

    def of(self, names: Sequence[str]) -> np.ndarray:
        """The correlation matrix of ``names`` (in that order; 0 for a pair not given,
        1 on the diagonal)."""
        where = {name: i for i, name in enumerate(self.names)}
        given = np.asarray(self.matrix, dtype=float)
        out = np.eye(len(names))
        for i, a in enumerate(names):
            for j, b in enumerate(names):
                if i != j and a in where and b in where:
                    out[i, j] = given[where[a], where[b]]
        return out

    def to_dict(self) -> dict:
        """The ``[correlation]`` table in its matrix form (``names`` and ``matrix``)."""
        return {"names": list(self.names), "matrix": [list(row) for row in self.matrix]}

    def to_toml(self) -> str:
        """The ``[correlation]`` table's text, in its matrix form, a row a line (each
        number as Python's ``repr``: read back exactly)."""
        rows = "".join(f"    [{', '.join(repr(v) for v in row)}],\n" for row in self.matrix)
        names = ", ".join(f'"{name}"' for name in self.names)
        return f"[correlation]\nnames = [{names}]\nmatrix = [\n{rows}]\n"


def read_correlation(table, parameters: Sequence[str], where: str) -> Correlation:
    """Read and check a ``[correlation]`` table.

    Parameters
    ----------
    table : object
        The table as TOML gave it.
    parameters : sequence of str
        The file's parameter names (what a pair or a name may name).
    where : str
        The file, named in every refusal.

    Returns
    -------
    Correlation

    Raises
    ------
    InputError
        One line naming the file and the key: a malformed table, an unknown or repeated
        name, a correlation outside [-1, 1], a matrix not square, not symmetric, without
        a unit diagonal, or not positive semi-definite.
    """
    at = f"{where} [correlation]"
    if not isinstance(table, dict):
        raise InputError(
            f"{where}: 'correlation' must be a table: pairs = [[name, name, value], ...] "
            f"or names = [...] and matrix = [[...], ...]"
        )
    unknown = sorted(set(table) - set(FORMS))
    if unknown:
        raise InputError(f"{at}: unknown key '{unknown[0]}' (its keys: {', '.join(FORMS)})")
    if "pairs" in table and ("names" in table or "matrix" in table):
        raise InputError(f"{at}: give pairs, or names and matrix, not both")
    if "pairs" in table:
        names, matrix = _from_pairs(table["pairs"], parameters, at)
    else:
        for key in ("names", "matrix"):
            if key not in table:
                raise InputError(f"{at}: missing key '{key}' (names and matrix go together)")
        names = _names(table["names"], parameters, at)
        matrix = _matrix(table["matrix"], names, at)
    _check_semidefinite(matrix, at, "pairs" if "pairs" in table else "matrix")
    return Correlation(tuple(names), tuple(tuple(float(v) for v in row) for row in matrix))


def _known(name, parameters: Sequence[str], at: str) -> str:
    """A parameter of the file (``at`` names the file, table and key)."""
    if not isinstance(name, str):
        raise InputError(f"{at}: a parameter name must be a string, got {name!r}")
    if name not in parameters:
        raise InputError(
            f"{at}: '{name}' is not a parameter of this file (its parameters: "
            f"{', '.join(parameters)})"
        )
    return name


def _number(value, at: str) -> float:
    """A finite number within [-1, 1] (a boolean or a string refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{at}: a correlation must be a number, got {value!r}")
    if not (math.isfinite(value) and -1.0 <= value <= 1.0):
        raise InputError(f"{at}: correlation {value!r} is outside [-1, 1]")
    return float(value)


def _from_pairs(pairs, parameters: Sequence[str], at: str) -> tuple[list[str], np.ndarray]:
    """The names and matrix of ``pairs = [[a, b, rho], ...]``."""
    if not isinstance(pairs, list) or not pairs:
        raise InputError(f"{at}: key 'pairs': a list of [name, name, correlation]")
    given: dict[frozenset, float] = {}
    names: list[str] = []
    for i, pair in enumerate(pairs, 1):
        item = f"{at}: key 'pairs', item {i}"
        if not (isinstance(pair, list) and len(pair) == 3):
            raise InputError(f"{item}: expected [name, name, correlation], got {pair!r}")
        a, b = (_known(n, parameters, item) for n in pair[:2])
        if a == b:
            raise InputError(f"{item}: '{a}' with itself (its correlation is 1)")
        if frozenset((a, b)) in given:
            raise InputError(f"{item}: the pair {a}, {b} is given twice")
        given[frozenset((a, b))] = _number(pair[2], item)
        names += [n for n in (a, b) if n not in names]
    matrix = np.eye(len(names))
    for pair, rho in given.items():
        i, j = (names.index(n) for n in pair)
        matrix[i, j] = matrix[j, i] = rho
    return names, matrix


def _names(names, parameters: Sequence[str], at: str) -> list[str]:
    if not isinstance(names, list) or not names:
        raise InputError(f"{at}: key 'names': a list of the file's parameter names")
    out = [_known(n, parameters, f"{at}: key 'names'") for n in names]
    twice = [n for i, n in enumerate(out) if n in out[:i]]
    if twice:
        raise InputError(f"{at}: key 'names': '{twice[0]}' is named twice")
    return out


def _matrix(rows, names: Sequence[str], at: str) -> np.ndarray:
    """A square matrix of numbers within [-1, 1], symmetric, with a unit diagonal."""
    n = len(names)
    if not (isinstance(rows, list) and len(rows) == n) or not all(
        isinstance(row, list) and len(row) == n for row in rows
    ):
        raise InputError(f"{at}: key 'matrix': must be {n} rows of {n} numbers (one per name)")
    matrix = np.array([[_number(v, f"{at}: key 'matrix'") for v in row] for row in rows])
    for i in range(n):
        if abs(matrix[i, i] - 1.0) > SYMMETRY_TOLERANCE:
            raise InputError(
                f"{at}: key 'matrix': its diagonal must be 1 (a parameter with itself), "
                f"{names[i]}'s is {float(matrix[i, i])!r}"
            )
        for j in range(i):
            if abs(matrix[i, j] - matrix[j, i]) > SYMMETRY_TOLERANCE:
                raise InputError(
                    f"{at}: key 'matrix': not symmetric: {names[i]}, {names[j]} is "
                    f"{float(matrix[i, j])!r} but {names[j]}, {names[i]} is "
                    f"{float(matrix[j, i])!r}"
                )
    return matrix


def _check_semidefinite(matrix: np.ndarray, at: str, key: str) -> None:
    smallest = float(np.linalg.eigvalsh((matrix + matrix.T) / 2).min())
    if smallest < -EIGENVALUE_TOLERANCE:
        raise InputError(
            f"{at}: key '{key}': the correlations are not positive semi-definite (smallest "
            f"eigenvalue {smallest:.3g}): no joint distribution has them"
        )


def normal_scores(matrix: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` draws of standard normal scores with correlation ``matrix``, shape (n, k).

    ``z = w L^T`` with ``w`` independent standard normals (drawn as one (n, k) array from
    ``rng``) and ``L`` the Cholesky factor of the matrix, or (for a singular matrix, e.g.
    a correlation of exactly 1) its symmetric square root ``V sqrt(max(lambda, 0))``.
    """
    matrix = (matrix + matrix.T) / 2
    try:
        factor = np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(matrix)
        factor = vectors * np.sqrt(np.clip(values, 0.0, None))
    return rng.standard_normal((n, matrix.shape[0])) @ factor.T
