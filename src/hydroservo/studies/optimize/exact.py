"""Small dense linear algebra whose rounding is the same on every machine.

numpy's ``@``, ``np.dot``, ``np.linalg.norm`` and ``np.linalg.lstsq`` call the BLAS and
LAPACK numpy was built with. OpenBLAS picks its kernels for the CPU it runs on (SSE3, AVX,
AVX2 with FMA, AVX-512): they sum in other orders and fuse other multiply-adds, so the last
bits of a dot product differ from one machine to the next. The hill climbing's step is
built from such products at every iteration, and a last-bit difference in one step grows,
over hundreds of evaluations, into another path and another optimum
(``OPENBLAS_CORETYPE=Sandybridge`` against ``Haswell`` on one machine: I = 0.07818 after
883 evaluations against 0.07813 after 948). The functions here use only ``math.fsum``
(correctly rounded) and element-wise IEEE operations, which give the same bits everywhere;
they are meant for the few vectors of length 5-20 of a search step, not for large arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["dot", "norm", "matvec", "least_squares"]


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    """Sum of a[i] * b[i], each product rounded, the sum correctly rounded (``math.fsum``)."""
    return math.fsum(float(x) * float(y) for x, y in zip(a, b, strict=True))


def norm(a: Sequence[float]) -> float:
    """Euclidean norm of ``a`` (``sqrt(dot(a, a))``)."""
    return math.sqrt(dot(a, a))


def matvec(A: np.ndarray, x: Sequence[float]) -> np.ndarray:
    """A @ x, row by row with :func:`dot`."""
    A = np.asarray(A, dtype=float)
    return np.array([dot(row, x) for row in A])


def _orthonormal_basis(columns: np.ndarray, rtol: float):
    """Modified Gram-Schmidt, twice, on the columns: (Q columns, R rows, indices kept).

    A column whose remainder is below ``rtol`` times its own norm depends on the earlier
    ones and is left out (its index is not in the kept list)."""
    q: list[np.ndarray] = []
    r: dict[tuple[int, int], float] = {}
    kept: list[int] = []
    for j in range(columns.shape[1]):
        v = columns[:, j].astype(float)
        size = norm(v)
        coefficients = [0.0] * len(q)
        for _ in range(2):  # the second pass restores the orthogonality the first lost
            for i, qi in enumerate(q):
                c = dot(qi, v)
                coefficients[i] += c
                v = v - c * qi
        remainder = norm(v)
        if size == 0.0 or remainder <= rtol * size:
            continue
        for i, c in enumerate(coefficients):
            r[(i, len(q))] = c
        r[(len(q), len(q))] = remainder
        q.append(v / remainder)
        kept.append(j)
    return q, r, kept


def least_squares(A: np.ndarray, b: Sequence[float], rtol: float = 1e-10) -> np.ndarray:
    """Solve A x = b in the least-squares sense, with the same bits on every machine.

    Parameters
    ----------
    A : (m, n) array_like
        The matrix (small: a few rows and columns).
    b : (m,) array_like
        The right-hand side.
    rtol : float
        A column (m >= n) or row (m < n) whose part independent of the earlier ones is
        below ``rtol`` times its norm is treated as dependent and dropped.

    Returns
    -------
    x : (n,) ndarray
        For m >= n, the minimiser of ||A x - b|| (a dropped column gets x = 0). For m < n,
        the solution of smallest norm (a dropped row's equation is not imposed). Where A
        has full rank this is what ``np.linalg.lstsq(A, b)`` returns, up to rounding.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    m, n = A.shape
    x = np.zeros(n)
    if m >= n:
        # A = Q R over the kept columns; R x_kept = Q^T b by back substitution.
        q, r, kept = _orthonormal_basis(A, rtol)
        rhs = [dot(qi, b) for qi in q]
        y = [0.0] * len(q)
        for i in reversed(range(len(q))):
            s = math.fsum([rhs[i]] + [-r[(i, k)] * y[k] for k in range(i + 1, len(q))])
            y[i] = s / r[(i, i)]
        for i, j in enumerate(kept):
            x[j] = y[i]
        return x
    # m < n: A^T = Q R over the kept rows; x = Q y with R^T y = b (forward substitution).
    q, r, kept = _orthonormal_basis(A.T, rtol)
    y = [0.0] * len(q)
    for i in range(len(q)):
        s = math.fsum([b[kept[i]]] + [-r[(k, i)] * y[k] for k in range(i)])
        y[i] = s / r[(i, i)]
    for yi, qi in zip(y, q):
        x = x + yi * qi
    return x
