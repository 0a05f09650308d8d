"""The performance index (the paper's PINDX, eq. 3-9) and its weights.

I = integral_0^t_f (f1 + f2 + f3 + f4) dt with
f1 = phi1 e_p^2, f2 = phi2 |(s e_p - e0)/de|^(2 g2), f3 = phi3 |v - v_d|^2,
f4 = phi4 |e_p/df|^(2 g4) while xa <= xd <= xb. The overshoot side s is that of the
segment the command is on at time t (Table 2 for the paper's contour).

The f4 window is the paper's x-window (xa <= xd <= xb) by default; for any contour it can
instead be a stretch of path of length ``f4_length`` after every axis reversal on an arc
(``f4_window = "reversals"``), where flat spots form (none on a contour without an axis
reversal on an arc). ``resolve_index`` picks the weights that fit a contour when none are
named: ``paper`` on the paper's contour, ``reversals`` on any other. Rapid moves are not
counted.

The integral is the trapezoid rule on the simulation samples, with the pieces cut exactly
at t_f and, for f4, where the nearest point crosses the window edges.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, model_serializer, model_validator

from hydroservo.io import files

__all__ = [
    "AUTO",
    "TERM_NAMES",
    "IndexWeights",
    "index_notice",
    "integrate_index",
    "load_index",
    "resolve_index",
    "score_index",
]

TERM_NAMES = ("f1", "f2", "f3", "f4")
# Strict numbers: a boolean or a string is refused (see ``files.Positive``).
Number = files.Real
NonNegative = files.NonNegative
Positive = files.Positive

# The largest integrand a weight may give, as a power of ten, for a path error of
# ``OVERFLOW_ERROR`` in (the divergence limit between tool and command) and a velocity
# error of ``OVERFLOW_SPEED`` in/s: the integral over hours of simulated time and the sum
# of four terms must stay below the largest float (1.8e308), or the index overflows.
OVERFLOW_LOG10 = 290.0
OVERFLOW_ERROR = 1.0  # in
OVERFLOW_SPEED = 100.0  # in/s


def _log10_term(weight: float, base: float, exponent: float) -> float:
    """log10 of weight * base**exponent, without overflowing (-inf for a zero weight)."""
    if weight == 0:
        return -math.inf
    return math.log10(weight) + exponent * math.log10(base)


class Goals(BaseModel):
    """The paper's Fig. 3 performance goals (in, in/s): not limits, the index's yardsticks."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    overshoot: Positive
    undershoot: Positive
    velocity_error: Positive
    flat: Positive

    def met(self, metrics: dict) -> bool:
        """Whether an evaluation's ``goal_metrics`` meet every goal."""
        return all(
            metrics[k] <= getattr(self, k)
            for k in ("overshoot", "undershoot", "velocity_error", "flat")
        )


class IndexWeights(BaseModel):
    """Weights and shape parameters of the performance index (the paper's Sec. V names;
    docs/model.md section 4). Load them with :func:`load_index`.

    The index is I = integral of (f1 + f2 + f3 + f4) dt over the run: each term below
    is per second of it, so I is a number.

    Parameters
    ----------
    name : str
        A short name (``"paper"``, ``"reversals"``, ``"circle-gb"``).
    description : str
        One line saying what the weights are for.
    phi1 : float
        Weight of the squared path error, f1 = phi1 e_p², 1/(in² s).
    e0 : float
        Offset of the overshoot term, in: f2 = phi2 ((s e_p - e0)/de)^(2 g2).
    phi2 : float
        Weight of the overshoot term f2, 1/s.
    g2 : float
        Exponent of the overshoot term (its steepness).
    de : float
        Scale of the overshoot term, in.
    phi3 : float
        Weight of the squared velocity error, f3 = phi3 |v - v_d|², s/in².
    phi4 : float
        Weight of the flat-spot term, f4 = phi4 (e_p/df)^(2 g4), 1/s.
    g4 : float
        Exponent of the flat-spot term.
    df : float
        Scale of the flat-spot term, in.
    xa, xb : float
        The paper's f4 window, xa <= xd <= xb, in (``f4_window = "x"``).
    f4_window : {"x", "reversals"}
        Where f4 counts: the paper's x-window, or ``f4_length`` of path after every axis
        reversal on an arc (any contour).
    f4_length : float
        Length of path after a reversal where f4 counts, in.
    goals : Goals, optional
        The paper's Fig. 3 goals (in, in/s) that e0, de and df follow from.
    score : {"integral", "G_b"}
        What the index is: the integral of the terms (the paper's), or the circular test's
        circular deviation G_b over the contour's full circles (the terms are still
        integrated and reported).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "index"
    description: str = ""
    phi1: NonNegative
    e0: Number
    phi2: NonNegative
    g2: Positive
    de: Positive
    phi3: NonNegative
    phi4: NonNegative
    g4: Positive
    df: Positive
    xa: Number = 0.0
    xb: Number = 0.0
    f4_window: Literal["x", "reversals"] = "x"
    f4_length: NonNegative = 0.056
    goals: Goals | None = None
    # What the index is: the integral of the terms (the paper's), or "G_b", the circular
    # test's circular deviation over the contour's full circles
    # (hydroservo.scoring.circular_deviation; the terms are still integrated and reported).
    score: Literal["integral", "G_b"] = "integral"

    @model_serializer(mode="wrap")
    def _leave_out_integral(self, handler):
        """Dumps leave out the default score (weights dump, and are fingerprinted, as
        before it existed)."""
        data = handler(self)
        if data.get("score") == "integral":
            del data["score"]
        return data

    @model_validator(mode="after")
    def _usable(self):
        if self.xb < self.xa:
            raise ValueError(f"key 'xb': must not be below xa ({self.xb} < {self.xa})")
        worst = {
            "phi1": ("phi1 * e_p^2", _log10_term(self.phi1, OVERFLOW_ERROR, 2.0)),
            "phi2": (
                "phi2 * ((|e_p| + |e0|)/de)^(2 g2)",
                _log10_term(self.phi2, (OVERFLOW_ERROR + abs(self.e0)) / self.de, 2.0 * self.g2),
            ),
            "phi3": ("phi3 * |v - v_d|^2", _log10_term(self.phi3, OVERFLOW_SPEED, 2.0)),
            "phi4": (
                "phi4 * (e_p/df)^(2 g4)",
                _log10_term(self.phi4, OVERFLOW_ERROR / self.df, 2.0 * self.g4),
            ),
        }
        for key, (term, log10) in worst.items():
            if log10 > OVERFLOW_LOG10:
                raise ValueError(
                    f"key '{key}': the index would overflow: {term} reaches 1e{log10:.0f} for "
                    f"a {OVERFLOW_ERROR:g} in path error ({OVERFLOW_SPEED:g} in/s velocity "
                    f"error), above 1e{OVERFLOW_LOG10:.0f}; lower the weight or exponent"
                )
        return self

    def windows(self, contour) -> np.ndarray:
        """The windows where the flat-spot term f4 counts.

        Parameters
        ----------
        contour : Contour
            The contour scored (its reversal points, for ``f4_window = "reversals"``).

        Returns
        -------
        ndarray, shape (m, 2)
            Rows [low, high] of the window coordinate (xd, or path position), in; m = 0
            (no f4 at all) for ``f4_window = "reversals"`` on a contour without an axis
            reversal on an arc.
        """
        if self.f4_window == "x":
            return np.array([[self.xa, self.xb]], dtype=np.float64)
        points = contour.reversal_points()
        windows = np.empty((len(points), 2), dtype=np.float64)
        for row, p in zip(windows, points):
            row[:] = (p, p + self.f4_length)
        return windows

    def as_array(self) -> np.ndarray:
        """The weights as the compiled integrator takes them.

        Returns
        -------
        ndarray
            The values in the order the compiled integrator expects.
        """
        return np.array(
            [
                self.phi1,
                self.e0,
                self.phi2,
                self.g2,
                self.de,
                self.phi3,
                self.phi4,
                self.g4,
                self.df,
                self.xa,
                self.xb,
            ],
            dtype=np.float64,
        )


def load_index(name_or_path: str | Path = "paper") -> IndexWeights:
    """Load index weights by shipped name or path.

    Parameters
    ----------
    name_or_path : str or Path
        A shipped index (``"paper"``, ``"reversals"``, ``"circle-gb"``) or a TOML file.

    Returns
    -------
    IndexWeights
        The weights, validated.

    Raises
    ------
    InputError
        If the file is missing or malformed, or a key is unknown or invalid.
    """
    path = files.resolve(name_or_path, "indices")
    data = files.read_toml(path)
    data.setdefault("name", path.stem)
    return files.validate(IndexWeights, data, str(path))


AUTO = "auto"


def resolve_index(index: IndexWeights | str | Path | None, contour) -> IndexWeights:
    """The index weights to score ``contour`` with.

    Parameters
    ----------
    index : IndexWeights, str, Path or None
        Loaded weights, a shipped name or a path; None or ``"auto"``: the weights that fit
        the contour, the paper's (its x-window for f4) on the paper's contour
        (``Contour.is_paper``) and ``reversals`` (f4 after every axis reversal on an arc)
        on any other.
    contour : Contour

    Returns
    -------
    IndexWeights
        Explicit weights with the paper's x-window on another contour are used as asked,
        with a :class:`hydroservo.errors.Notice` saying what they do there.
    """
    if index is None or (isinstance(index, str) and index == AUTO):
        return load_index("paper" if contour.is_paper else "reversals")
    weights = index if isinstance(index, IndexWeights) else load_index(index)
    if weights.score == "G_b":
        from hydroservo.scoring.circular_deviation import check_contour

        check_contour(contour, weights.name)
    notice = index_notice(weights, contour)
    if notice:
        import warnings

        from hydroservo.errors import Notice

        warnings.warn(notice, Notice, stacklevel=3)
    return weights


def score_index(weights: IndexWeights, terms: np.ndarray, trace, contour) -> float:
    """The index of a completed run: the sum of the integrated terms, or for
    ``score = "G_b"`` the circular deviation (in) of its trace while the command is on
    the contour's full circles (inf without samples)."""
    if weights.score == "G_b":
        from hydroservo.scoring.circular_deviation import circular_deviation_index

        return circular_deviation_index(trace, contour)
    return float(terms.sum())


def index_notice(weights: IndexWeights, contour) -> str | None:
    """One line on what an x-window index does on a contour that is not the paper's
    (None when the weights fit the contour)."""
    if weights.f4_window != "x" or contour.is_paper or weights.phi4 == 0:
        return None
    return (
        f"index '{weights.name}' scores the flat-spot term f4 only where the nearest "
        f"path point has {weights.xa:g} <= x <= {weights.xb:g} in (the paper's window "
        f"on its own arc), here on contour '{contour.name}'; the default (--index auto) "
        f"for this contour is 'reversals' (f4 after every axis reversal on an arc)"
    )


@njit(cache=True, inline="always")
def _power(x, exponent):
    """|x| ** exponent, by multiplication when the exponent is a small whole number."""
    x = abs(x)
    n = int(exponent)
    if n == exponent and 0 <= n <= 16:
        result = 1.0
        for _ in range(n):
            result *= x
        return result
    return x**exponent


# Up to this many f4 windows are tried one by one (bisecting costs more for so few).
FEW_WINDOWS = 8


@njit(cache=True)
def _inside(xa, xb, lo, hi):
    """Part [s0, s1] of the unit interval where lo + s (hi - lo) lies in [xa, xb]."""
    if hi == lo:
        return (0.0, 1.0) if xa <= lo <= xb else (1.0, 0.0)
    s_a = (xa - lo) / (hi - lo)
    s_b = (xb - lo) / (hi - lo)
    s0 = max(0.0, min(s_a, s_b))
    s1 = min(1.0, max(s_a, s_b))
    return s0, s1


def integrate_index(
    t, e, q, vx, vy, vxd, vyd, n, t_f, seg_t0, sides, counted, windows, w, terms, accumulate=False
):
    """Integrate the four index terms over the first ``n`` samples up to ``t_f``.

    Parameters
    ----------
    t, e, q, vx, vy, vxd, vyd : ndarray
        Sample times, path error, f4 window coordinate (nearest-point x or path position),
        tool and desired velocities.
    n : int
        Number of valid samples.
    t_f : float
        Upper limit of the integral.
    seg_t0, sides, counted : ndarray
        Commanded start time, overshoot side and counted flag (0: rapid) of every segment.
    windows : ndarray, shape (m, 2)
        f4 windows [low, high] of the window coordinate.
    w : ndarray
        ``IndexWeights.as_array()``.
    terms : ndarray, shape (4,)
        Output: the integrals of f1..f4.
    accumulate : bool
        Add to ``terms`` instead of starting from 0: a long run is integrated chunk by
        chunk (each chunk's samples starting with the last one of the chunk before).
    """
    if not accumulate:
        terms[:4] = 0.0
    integrate_index_compiled(
        t, e, q, vx, vy, vxd, vyd, n, t_f, seg_t0, sides, counted, windows, w, terms
    )


@njit(cache=True)
def integrate_index_compiled(
    t, e, q, vx, vy, vxd, vyd, n, t_f, seg_t0, sides, counted, windows, w, terms
):
    """:func:`integrate_index`, compiled, always adding to ``terms`` (no flag: numba would
    compile it once for a literal flag from compiled callers and again for a flag from
    Python)."""
    nseg = seg_t0.shape[0]
    seg = 0
    phi1, e0, phi2, g2, de, phi3, phi4, g4, df = (
        w[0],
        w[1],
        w[2],
        w[3],
        w[4],
        w[5],
        w[6],
        w[7],
        w[8],
    )
    inv_de, inv_df = 1.0 / de, 1.0 / df
    # Windows sorted by both edges (the reversal windows, one x-window) are searched by
    # bisection, so a program with many windows costs log(m), not m, per sample.
    nwin = windows.shape[0]
    lows = np.ascontiguousarray(windows[:, 0])
    highs = np.ascontiguousarray(windows[:, 1])
    sorted_windows = True
    for m in range(nwin - 1):
        if lows[m + 1] < lows[m] or highs[m + 1] < highs[m]:
            sorted_windows = False
    # Per sample: f1 and f3 (f4 only inside a window, f2's side depends on the interval).
    f1a = phi1 * e[0] ** 2
    f3a = phi3 * ((vx[0] - vxd[0]) ** 2 + (vy[0] - vyd[0]) ** 2)
    for k in range(n - 1):
        ta, tb = t[k], t[k + 1]
        if ta >= t_f:
            break
        h = tb - ta
        frac = min(1.0, (t_f - ta) / h)
        tm = ta + 0.5 * frac * h
        while seg < nseg - 1 and tm >= seg_t0[seg + 1]:
            seg += 1
        side = sides[seg]
        if counted[seg] == 0.0:
            f1a = phi1 * e[k + 1] ** 2
            f3a = phi3 * ((vx[k + 1] - vxd[k + 1]) ** 2 + (vy[k + 1] - vyd[k + 1]) ** 2)
            continue
        f1b = phi1 * e[k + 1] ** 2
        f3b = phi3 * ((vx[k + 1] - vxd[k + 1]) ** 2 + (vy[k + 1] - vyd[k + 1]) ** 2)
        eb = e[k] + frac * (e[k + 1] - e[k])
        f2a = phi2 * _power((side * e[k] - e0) * inv_de, 2.0 * g2)
        f2b = phi2 * _power((side * eb - e0) * inv_de, 2.0 * g2)
        piece = frac * h
        terms[0] += 0.5 * piece * (f1a + (f1a + frac * (f1b - f1a)))
        terms[1] += 0.5 * piece * (f2a + f2b)
        terms[2] += 0.5 * piece * (f3a + (f3a + frac * (f3b - f3a)))
        # f4 only where the nearest point's x lies in the window (only the windows the
        # piece can reach are visited: the others add nothing; a few are all tried).
        qb = q[k] + frac * (q[k + 1] - q[k])
        q_lo, q_hi = min(q[k], qb), max(q[k], qb)
        m_lo, m_hi = 0, nwin
        if sorted_windows and nwin > FEW_WINDOWS:
            m_lo = np.searchsorted(highs, q_lo, side="left")
            m_hi = np.searchsorted(lows, q_hi, side="right")
        for m in range(m_lo, m_hi):
            if q_hi < windows[m, 0] or q_lo > windows[m, 1]:
                continue  # out of reach: what _inside would find, without its divisions
            s0, s1 = _inside(windows[m, 0], windows[m, 1], q[k], qb)
            if s1 > s0:
                if s0 == 0.0 and s1 == 1.0 and frac == 1.0:
                    f4a = phi4 * _power(e[k] * inv_df, 2.0 * g4)
                    f4b = phi4 * _power(e[k + 1] * inv_df, 2.0 * g4)
                    terms[3] += 0.5 * h * (f4a + f4b)
                else:
                    g0 = phi4 * _power((e[k] + s0 * (eb - e[k])) * inv_df, 2.0 * g4)
                    g1 = phi4 * _power((e[k] + s1 * (eb - e[k])) * inv_df, 2.0 * g4)
                    terms[3] += 0.5 * (s1 - s0) * piece * (g0 + g1)
        f1a, f3a = f1b, f3b
