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

SPARSE_SHARE = 0.05  # a group's panels with fewer nonzeros than this share: sparse products


class PanelJacobian:
    """J of shape (rows, 2 N + extra) as panels plus a sparse rest.

    Parameters
    ----------
    rows, size, knots : int
        Rows and columns of J, and knots per axis N (columns j and N + j are knot j's).
    stride : int
        Rows between the windows of two neighbouring knots.
    """

    def __init__(self, rows: int, size: int, knots: int, stride: int):
        self.shape = (rows, size)
        self.N, self.stride = knots, stride
        self.group: list[int] = []  # the machine of each panel
        self.starts: list[int] = []  # first row of each panel
        self.knot: list[int] = []  # the knot of each panel
        self.blocks: list[np.ndarray] = []  # (rows of the window, 2)
        self.rest: sparse.csr_matrix | None = None

    def add(self, knot: int, first_row: int, block: np.ndarray, group: int = 0) -> None:
        """Knot ``knot``'s x and y columns on rows ``first_row`` on, in machine ``group``
        (the panels of one group lie ``stride`` rows apart per knot, give or take)."""
        self.group.append(group)
        self.knot.append(knot)
        self.starts.append(first_row)
        self.blocks.append(block)

    def set_rest(self, rest: sparse.spmatrix) -> None:
        """Everything else (the same shape as J; zero where the panels are)."""
        self.rest = rest.tocsr()

    def _columns(self, i: int) -> list[int]:
        return [self.knot[i], self.N + self.knot[i]]

    def normal(self) -> np.ndarray:
        """J'J (dense).

        The panels are laid into frames of equal length that start ``stride`` rows apart
        per knot (a panel that starts later or ends earlier is padded with zeros), so the
        products of every pair of knots ``d`` apart are one batched product per ``d``; a
        group whose panels are nearly all zeros (a machine that only its hinge rows
        count for) is multiplied as a sparse matrix instead.
        """
        a = (self.rest.T @ self.rest).toarray()
        rest_csc = self.rest.tocsc()
        extra = list(range(2 * self.N, self.shape[1]))
        groups: dict[int, list[int]] = {}
        for i, g in enumerate(self.group):
            groups.setdefault(g, []).append(i)
        for members in groups.values():
            if self._sparse(members):  # few nonzeros (hinge rows only): multiply sparse
                part = self._group_matrix(members)
                a[: 2 * self.N, : 2 * self.N] += (part.T @ part).toarray()
                if extra:
                    cross = (part.T @ rest_csc[:, extra]).toarray()
                    a[: 2 * self.N, extra] += cross
                    a[extra, : 2 * self.N] += cross.T
                continue
            knots = np.array([self.knot[i] for i in members])
            base = min(self.starts[i] - self.stride * self.knot[i] for i in members)
            frame = max(
                self.starts[i] + b.shape[0] - (base + self.stride * self.knot[i])
                for i, b in zip(members, (self.blocks[i] for i in members))
            )
            frames = np.zeros((len(members), 2, frame))  # the rows last: contiguous
            for row, i in enumerate(members):
                at = self.starts[i] - (base + self.stride * self.knot[i])
                frames[row, :, at : at + self.blocks[i].shape[0]] = self.blocks[i].T
            order = np.argsort(knots)
            knots, frames = knots[order], frames[order]
            if not np.all(np.diff(knots) == 1):
                raise ValueError("panels: one panel per knot, knots consecutive")
            xs = knots
            for d in range(0, len(knots)):
                shift = d * self.stride
                if shift >= frame:
                    break
                left = frames[: len(knots) - d, :, shift:]
                right = frames[d:, :, : frame - shift]
                e = np.matmul(left, right.transpose(0, 2, 1))
                i, j = xs[: len(knots) - d], xs[d:]
                for p, ci in enumerate((i, self.N + i)):
                    for q, cj in enumerate((j, self.N + j)):
                        a[ci, cj] += e[:, p, q]
                        if d:
                            a[cj, ci] += e[:, p, q]
            if extra:  # the panels against the other columns (the bounds' hinge rows)
                dense = rest_csc[:, extra].toarray()
                rows = base + self.stride * knots[:, None] + np.arange(frame)[None, :]
                inside = rows < dense.shape[0]
                picked = np.where(inside[..., None], dense[np.minimum(rows, dense.shape[0] - 1)], 0)
                cross = np.matmul(frames, picked)  # (knots, 2, extra)
                for p, ci in enumerate((knots, self.N + knots)):
                    a[np.ix_(ci, extra)] += cross[:, p, :]
                    a[np.ix_(extra, ci)] += cross[:, p, :].T
        return a

    def _sparse(self, members: list[int]) -> bool:
        nonzero = sum(np.count_nonzero(self.blocks[i]) for i in members)
        return nonzero < SPARSE_SHARE * sum(self.blocks[i].size for i in members)

    def _group_matrix(self, members: list[int]) -> sparse.csr_matrix:
        """The panels of one group as a sparse matrix (rows of J, the 2 N knot columns)."""
        rows, cols, vals = [], [], []
        for i in members:
            r, c = np.nonzero(self.blocks[i])
            rows.append(self.starts[i] + r)
            cols.append(np.where(c == 0, self.knot[i], self.N + self.knot[i]))
            vals.append(self.blocks[i][r, c])
        return sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(self.shape[0], 2 * self.N),
        )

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
