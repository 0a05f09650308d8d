"""The result of an optimization: scipy's OptimizeResult plus the design and the history."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult

from hydroservo.io.files import json_ready
from hydroservo.model.design import COMPENSATION_KEYS, DESIGN_KEYS, Design

__all__ = ["OptimizationResult", "RESULT_FILE", "BEST_FILE"]

RESULT_FILE = "result.json"
BEST_FILE = "best.toml"
_SCALARS = ("fun", "nfev", "nit", "success", "message", "method", "seed", "seconds")


def _number(value) -> float:
    return math.inf if value is None else float(value)


class OptimizationResult(OptimizeResult):
    """Result of :func:`hydroservo.optimize` (a ``scipy.optimize.OptimizeResult``).

    Attributes
    ----------
    x : numpy.ndarray or None
        The optimum's parameter values in the space's order (``names``: K1, T1, T2, K3,
        Lm and any extra parameters), in their own units; None when nothing qualified.
    names : tuple of str
        The parameter names, in the order of ``x``.
    fun : float
        The optimum's objective (the index, for ``optimize``; inf when nothing qualified).
    nfev, nit : int
        Evaluations (simulations) and improvements of the best feasible value.
    success : bool
        True when the optimum meets the stability requirement and the time-step check.
    message : str
        Why the optimizer stopped, and how the optimum was verified.
    history : list of Trial
        Every evaluation, in order (not in :meth:`to_dict` unless asked for).
    margins : list of dict
        Margins of the optimum per axis (velocity and position loops).
    dt_check : dict
        The optimum's objective at dt and dt/4 and their relative difference.
    method : str
        The registered method that ran (``hill-climb``, ``nelder-mead``, ...).
    seed : int or None
        The seed given; it changes the run only for stochastic methods (CMA-ES).
    seconds : float
        Wall-clock time of the run.
    trial : Trial or None
        The optimum's evaluation.
    """

    @property
    def parameters(self) -> dict[str, float] | None:
        """The optimum as ``{name: value}`` (design keys and extra parameters), or None."""
        if self.get("x") is None:
            return None
        return {k: float(v) for k, v in zip(self.names, self.x)}

    @property
    def design(self) -> Design | dict[str, float] | None:
        """The optimum's design with its compensations (other extra parameters left out),
        or None; of an SI drive's controller, the tuned values (a mapping its machine's
        ``as_drive_design`` completes: ``--set`` them, or give the file ``best.toml``)."""
        p = self.parameters
        if p is None:
            return None
        if "K1" not in p:
            return dict(p)
        return Design(**{k: p[k] for k in (*DESIGN_KEYS, *COMPENSATION_KEYS) if k in p})

    def __repr__(self) -> str:
        if self.get("x") is None:
            return (
                f"OptimizationResult(method={self.method!r}, success=False, "
                f"nfev={self.nfev}, message={self.message!r})"
            )
        shown = ", ".join(f"{k}={v:.4g}" for k, v in self.parameters.items())
        return (
            f"OptimizationResult(method={self.method!r}, success={bool(self.success)}, "
            f"fun={self.fun:.6g}, nfev={self.nfev}, x=[{shown}])"
        )

    __str__ = __repr__

    def to_dict(self, history: bool = False) -> dict[str, Any]:
        """The result as JSON-ready data (``result.json``; non-finite numbers as None).

        Parameters
        ----------
        history : bool
            Add every trial of the run.

        Returns
        -------
        dict
            The scalars of the result, ``x`` and its ``names``, the ``parameters``, the
            margins, the dt check and the optimum's trial; :meth:`from_dict` loads it back.
        """
        data = {k: self.get(k) for k in _SCALARS}
        data["success"] = bool(data["success"])
        data["x"] = None if self.get("x") is None else [float(v) for v in self.x]
        data["names"] = list(self.names)
        data["parameters"] = self.parameters
        data["margins"] = list(self.get("margins") or [])
        data["dt_check"] = dict(self.get("dt_check") or {})
        trial = self.get("trial")
        data["optimum_trial"] = None if trial is None else json.loads(trial.to_json())
        if history:
            data["history"] = [json.loads(t.to_json()) for t in self.history]
        return json_ready(data)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OptimizationResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or ``result.json`` read back).

        Returns
        -------
        OptimizationResult
            The same result.
        """
        from hydroservo.studies.optimize.problem import Trial

        x = data.get("x")
        dt_check = {
            k: (_number(v) if k in ("value", "value_dt_over_4", "relative_difference") else v)
            for k, v in (data.get("dt_check") or {}).items()
        }
        trial = data.get("optimum_trial")
        return cls(
            x=None if x is None else np.asarray(x, dtype=float),
            names=tuple(data.get("names") or DESIGN_KEYS),
            fun=_number(data.get("fun")),
            nfev=int(data["nfev"]),
            nit=int(data["nit"]),
            success=bool(data["success"]),
            message=data.get("message", ""),
            method=data.get("method"),
            seed=data.get("seed"),
            seconds=float(data.get("seconds") or 0.0),
            margins=list(data.get("margins") or []),
            dt_check=dt_check,
            trial=None if trial is None else Trial.from_dict(trial),
            history=[Trial.from_dict(t) for t in data.get("history") or []],
        )

    @classmethod
    def load(cls, folder: str | Path) -> OptimizationResult:
        """Read a result :meth:`save` wrote.

        Parameters
        ----------
        folder : str or Path
            The folder holding ``result.json`` (a run folder, ``--out``).

        Returns
        -------
        OptimizationResult
            The result.
        """
        return cls.from_dict(json.loads((Path(folder) / RESULT_FILE).read_text()))

    def save(self, folder: str | Path, **extra: Any) -> list[Path]:
        """Write ``result.json`` and, on success, ``best.toml`` (the optimum design).

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created).
        **extra
            Keys added to ``result.json``.

        Returns
        -------
        list of Path
            The files written.
        """
        from hydroservo.io.files import outputs, write_text
        from hydroservo.model.design import write_design

        folder = Path(folder)
        written = []
        with outputs():
            if self.design is not None:
                write_design(
                    self.design,
                    folder / BEST_FILE,
                    "optimum",
                    f"{self.method}: objective {self.fun:.6g}",
                )
                written.append(folder / BEST_FILE)
            data = {**self.to_dict(), **json_ready(extra)}
            write_text(folder / RESULT_FILE, json.dumps(data, indent=2, allow_nan=False))
        return [*written, folder / RESULT_FILE]

    def plot(self, path: str | Path | None = None, *, ax=None):
        """The objective of every completed evaluation and the best feasible one so far.

        Parameters
        ----------
        path : path, optional
            Save the figure there (PNG, SVG, PDF by suffix).
        ax : matplotlib Axes, optional
            Draw here; otherwise on a new Figure (without pyplot).

        Returns
        -------
        hydroservo.io.plots.Drawn
            The figure, its axes and the artists drawn.
        """
        from hydroservo.io.plots import figure_and_axes, finish

        own = ax is None
        fig, (ax,) = figure_and_axes(ax, (1, 1), (7, 4))
        n = [t.n for t in self.history if math.isfinite(t.value)]
        v = [t.value for t in self.history if math.isfinite(t.value)]
        best, running = math.inf, []
        for t in self.history:
            if t.feasible and t.value < best:
                best = t.value
            running.append(best if math.isfinite(best) else np.nan)
        artists = [
            ax.scatter(n, v, s=6, alpha=0.4, label="evaluation"),
            *ax.plot(range(len(running)), running, color="C1", label="best feasible"),
        ]
        ax.set_yscale("log")
        ax.set_xlabel("evaluation")
        ax.set_ylabel("objective")
        ax.set_title(f"{self.method}: {self.nfev} evaluations")
        ax.legend()
        return finish(fig, [ax], artists, path, own=own)
