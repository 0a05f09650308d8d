"""The resolution of a measured signal: the grid its values lie on.

A logged signal is often quantised: an encoder counts steps, a logger writes a fixed
number of decimals, or a number of significant figures (the University of Michigan CNC
mill traces keep 3: 1 mm steps above 100 mm, 0.1 mm below). Two kinds of grid are found,
each robustly (a sample in a hundred may lie off it):

- a fixed step ``q``: the greatest common step of the differences between samples;
- significant figures ``N``: every value rounded to N significant figures in the file's
  own unit, so the step grows with the value's magnitude.

A sample's resolution is the coarser of the two where both hold. Rounding to a grid of
step ``q`` adds an error spread uniformly over ``[-q/2, q/2]``, of standard deviation
``q / sqrt(12)``: the least noise such a signal can be said to have, whatever the
differences of its samples suggest (a signal that sits on one grid value has third
differences of zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Resolution", "detect_resolution", "grid_step", "significant_figures", "SQRT12"]

SQRT12 = math.sqrt(12.0)
ON_GRID_FRACTION = 0.99  # of the samples (or differences) that must lie on a grid
GRID_TOLERANCE = 0.01  # of a step: how far off a multiple of it a value may lie
MIN_CHANGES = 8  # differences needed to tell a grid
MAX_DIVISOR = 12  # the step is looked for as the smallest differences over 1 .. this
CANDIDATE_BASES = 5  # how many of the smallest distinct differences are tried
MAX_SIGNIFICANT_FIGURES = 15
# distinct values that must lie on the coarser grid of the significant figures (one value
# repeated, a peak sitting on 0.0100, says nothing of the grid around it)
MIN_COARSE_VALUES = 3


def _on_grid(values: np.ndarray, step: float | np.ndarray) -> np.ndarray:
    """Whether each value lies on a multiple of ``step`` (within ``GRID_TOLERANCE``)."""
    ratio = values / step
    return np.abs(ratio - np.round(ratio)) <= GRID_TOLERANCE


def grid_step(values: np.ndarray) -> float:
    """The greatest common step of the differences between successive samples.

    The step divides every difference; it is looked for as one of the smallest distinct
    differences divided by a small whole number, the largest such step on which at least
    ``ON_GRID_FRACTION`` of the differences lie, refined by least squares over them. A
    grid shows as differences of several whole steps, or as a signal staying on a value:
    differences all of one step are a ramp sampled evenly, not a grid.

    Parameters
    ----------
    values : ndarray
        The samples (NaN left out), in any unit.

    Returns
    -------
    float
        The step, in the unit of ``values``; 0.0 if no grid is found (a signal that is
        not quantised, or changes fewer than ``MIN_CHANGES`` times).
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return 0.0
    magnitude = float(np.max(np.abs(v)))
    changes = np.abs(np.diff(v))
    moving = changes > 1e-12 * magnitude
    still = not moving.all()  # the signal stays on a value from one sample to the next
    changes = changes[moving]
    if changes.size < MIN_CHANGES:
        return 0.0
    distinct = np.unique(np.round(changes / changes.min(), 6)) * changes.min()
    best = 0.0
    for base in distinct[:CANDIDATE_BASES]:
        for divisor in range(1, MAX_DIVISOR + 1):
            step = float(base) / divisor
            if step <= best:
                break
            on = _on_grid(changes, step) & (changes >= 0.5 * step)  # a change is a step or more
            if on.mean() >= ON_GRID_FRACTION:
                counts = np.round(changes[on] / step)
                if not (still or np.unique(counts).size > 1):
                    break  # every change one step: a ramp, not a grid
                best = float(changes[on].sum() / counts.sum())
                break
    return best


def _significant_step(raw: np.ndarray, figures: int) -> np.ndarray:
    """The step of each value rounded to ``figures`` significant figures (0 for 0)."""
    out = np.zeros(raw.shape)
    nonzero = raw != 0
    exponent = np.floor(np.log10(np.abs(raw[nonzero])) + 1e-9)
    out[nonzero] = 10.0 ** (exponent - figures + 1)
    return out


def significant_figures(raw: np.ndarray) -> int | None:
    """The fewest significant figures the values are rounded to, in their own unit.

    Parameters
    ----------
    raw : ndarray
        The values as written in the file (before any unit conversion; NaN left out).

    Returns
    -------
    int or None
        N from 1 to ``MAX_SIGNIFICANT_FIGURES`` if at least ``ON_GRID_FRACTION`` of the
        non-zero values have at most N significant figures; None otherwise.
    """
    v = np.asarray(raw, dtype=float)
    v = v[np.isfinite(v) & (v != 0)]
    if v.size < MIN_CHANGES:
        return None
    for figures in range(1, MAX_SIGNIFICANT_FIGURES + 1):
        if _on_grid(v, _significant_step(v, figures)).mean() >= ON_GRID_FRACTION:
            return figures
    return None


@dataclass(frozen=True)
class Resolution:
    """The grid of one signal's values.

    Attributes
    ----------
    step : float
        The fixed grid step (the greatest common step of the differences), in the
        signal's unit (in, in/s, psi, ma); 0.0 if none was found.
    significant_figures : int or None
        The values are rounded to this many significant figures in the file's unit,
        making the step coarser than ``step`` for the larger values; None if that does
        not hold (or changes nothing).
    factor : float
        From the file's unit to the signal's (``significant_figures`` count there).
    """

    step: float = 0.0
    significant_figures: int | None = None
    factor: float = 1.0

    @property
    def quantised(self) -> bool:
        """Whether a grid was found."""
        return self.step > 0 or self.significant_figures is not None

    def steps(self, values: np.ndarray) -> np.ndarray:
        """Each sample's resolution (the signal's unit): the coarser of the fixed step
        and its significant-figure step. NaN samples give 0."""
        v = np.asarray(values, dtype=float)
        out = np.full(v.shape, float(self.step))
        if self.significant_figures is not None:
            finite = np.isfinite(v)
            raw = np.where(finite, v / self.factor, 0.0)
            figures = _significant_step(raw, self.significant_figures) * abs(self.factor)
            out = np.maximum(out, figures)
        return np.where(np.isfinite(v), out, 0.0)

    def noise_floor(self, values: np.ndarray) -> np.ndarray:
        """Each sample's quantisation noise, ``steps / sqrt(12)`` (the signal's unit)."""
        return self.steps(values) / SQRT12

    def describe(self, values: np.ndarray, unit: str) -> str:
        """In words: ``"a grid of 0.0039 in"`` or ``"3 significant figures (0.0039 to
        0.039 in)"``; ``"not quantised"`` without a grid."""
        if not self.quantised:
            return "not quantised"
        steps = self.steps(values)
        steps = steps[steps > 0]
        low, high = (float(steps.min()), float(steps.max())) if steps.size else (0.0, 0.0)
        if self.significant_figures is None or high <= low * 1.001:
            return f"a grid of {low:.3g} {unit}"
        return f"{self.significant_figures} significant figures ({low:.3g} to {high:.3g} {unit})"

    def to_dict(self, values: np.ndarray) -> dict:
        """JSON-ready: ``step`` (finest and ``coarsest_step``, the signal's unit) and
        ``significant_figures``."""
        steps = self.steps(values)
        steps = steps[steps > 0]
        return {
            "step": float(steps.min()) if steps.size else 0.0,
            "coarsest_step": float(steps.max()) if steps.size else 0.0,
            "significant_figures": self.significant_figures,
        }


def detect_resolution(raw: np.ndarray, factor: float = 1.0) -> Resolution:
    """The grid a signal's values lie on.

    Parameters
    ----------
    raw : ndarray
        The values as written in the file, in its unit (NaN left out).
    factor : float
        From the file's unit to the signal's.

    Returns
    -------
    Resolution
        The significant figures are kept only if they make the step coarser than the
        fixed one for at least ``MIN_CHANGES`` samples of ``MIN_COARSE_VALUES`` distinct
        values, which lie on that coarser grid on their own (data on a fixed grid also
        have few significant figures, and a value or two can fall on a coarser grid by
        chance).
    """
    v = np.asarray(raw, dtype=float)
    v = v[np.isfinite(v)]
    step = grid_step(v)
    figures = significant_figures(v)
    if figures is not None:
        coarse = v[_significant_step(v, figures) > step * 1.5]
        if (
            coarse.size < MIN_CHANGES
            or np.unique(coarse).size < MIN_COARSE_VALUES
            or _on_grid(coarse, _significant_step(coarse, figures)).mean() < ON_GRID_FRACTION
            or (step > 0 and coarse.size < 0.01 * v.size)
        ):
            figures = None
    return Resolution(step * abs(factor), figures, factor)
