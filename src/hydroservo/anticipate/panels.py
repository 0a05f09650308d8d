"""A Jacobian made of panels: the columns of the knots' x and y corrections are nonzero
only on the rows of their window (from the knot before the hat on), so each knot keeps
one dense panel (rows of its window x 2 columns), and J'J, J'r are sums over the pairs
of knots whose windows overlap; the few other columns (bounds) and rows (command limits,
smoothing) stay a sparse matrix beside them.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

__all__ = ["PanelJacobian"]


class PanelJacobian:
    """J of shape (rows, 2 N + extra) as panels plus a sparse rest.

    Parameters
    ----------
    rows, size, knots : int
        Rows and columns of J, and knots per axis N (columns j and N + j are knot j's).
    """

    def __init__(self, rows: int, size: int, knots: int):
        self.shape = (rows, size)
        self.N = knots
        self.starts: list[int] = []  # first row of each panel
        self.knot: list[int] = []  # the knot of each panel
        self.blocks: list[np.ndarray] = []  # (rows of the window, 2)
        self.rest: sparse.csr_matrix | None = None

    def add(self, knot: int, first_row: int, block: np.ndarray) -> None:
        """Knot ``knot``'s x and y columns on rows ``first_row`` on (a machine's block)."""
        self.knot.append(knot)
        self.starts.append(first_row)
        self.blocks.append(block)

    def set_rest(self, rest: sparse.spmatrix) -> None:
        """Everything else (the same shape as J; zero where the panels are)."""
        self.rest = rest.tocsr()

    def _columns(self, i: int) -> list[int]:
        return [self.knot[i], self.N + self.knot[i]]

    def normal(self) -> np.ndarray:
        """J'J (dense)."""
        a = (self.rest.T @ self.rest).toarray()
        rest_csc = self.rest.tocsc()
        ends = [s + b.shape[0] for s, b in zip(self.starts, self.blocks)]
        order = np.argsort(self.starts, kind="stable")
        for p, i in enumerate(order):
            si, ei, bi, ci = self.starts[i], ends[i], self.blocks[i], self._columns(i)
            a[np.ix_(ci, ci)] += bi.T @ bi
            for j in order[p + 1 :]:
                sj = self.starts[j]
                if sj >= ei:
                    break
                lo, hi = sj, min(ei, ends[j])
                part = bi[lo - si : hi - si].T @ self.blocks[j][lo - sj : hi - sj]
                cj = self._columns(j)
                a[np.ix_(ci, cj)] += part
                a[np.ix_(cj, ci)] += part.T
            cross = (rest_csc[si:ei].T @ bi).T  # (2, size): the panel against the rest
            a[ci, :] += cross
            a[:, ci] += cross.T
        return a

    def rmatvec(self, r: np.ndarray) -> np.ndarray:
        """J' r."""
        g = self.rest.T @ r
        for i, (s, b) in enumerate(zip(self.starts, self.blocks)):
            g[self._columns(i)] += b.T @ r[s : s + b.shape[0]]
        return g

    def toarray(self) -> np.ndarray:
        """J (dense)."""
        out = self.rest.toarray()
        for i, (s, b) in enumerate(zip(self.starts, self.blocks)):
            out[s : s + b.shape[0], self._columns(i)] += b
        return out
