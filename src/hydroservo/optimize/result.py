"""The result of an optimization: scipy's OptimizeResult plus the design and the history."""

from __future__ import annotations

from scipy.optimize import OptimizeResult

__all__ = ["OptimizationResult"]


class OptimizationResult(OptimizeResult):
    """Result of :func:`hydroservo.optimize`.

    Attributes
    ----------
    x : dict
        The optimum as a design dict (K1, T1, T2, K3, Lm).
    fun : float
        Its objective (the index, for ``optimize``).
    nfev, nit : int
        Evaluations (simulations) and iterations (accepted steps or generations).
    success : bool
        True when the optimum meets the stability requirement and the time-step check.
    message : str
        Why the optimizer stopped, and how the optimum was verified.
    history : list of Trial
        Every evaluation, in order.
    margins : list of dict
        Margins of the optimum per axis (velocity and position loops).
    dt_check : dict
        The optimum's index at dt and dt/4 and their relative difference.
    method : str
    seconds : float
    """
