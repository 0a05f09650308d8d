"""The result of an identification: estimates, intervals, correlation, residuals,
validation, with ``to_dict``, ``plot``, ``report`` and ``save``."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io.files import json_ready
from hydroservo.model.machine import Machine, write_machine
from hydroservo.studies.identify.measurement import SIGNAL_UNITS

__all__ = ["ParameterEstimate", "IdentificationResult"]


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted parameter.

    Attributes
    ----------
    name : str
        ``KEY`` or ``KEY.x`` / ``KEY.y``.
    value, start : float
        The estimate and the starting value (the key's unit, docs/model.md section 1).
    ci95 : (float, float)
        The 95 % confidence interval.
    interval : str
        How it was found: "jacobian", "profile likelihood", or "none: ...".
    low, high : float
        The bounds of the fit.
    unit : str
        An SI drive key's unit (``"kg"``; "" for the paper's keys).
    jacobian_ci95 : (float, float)
        The Jacobian's 95 % interval (the covariance at the optimum), beside ``ci95``
        when that came from the profile likelihood (nan: not determined).
    bootstrap_ci95 : (float, float) or None
        The block bootstrap's 95 % interval (:mod:`.bootstrap`; None: not run, or the
        value not determined).
    """

    name: str
    value: float
    start: float
    ci95: tuple[float, float]
    interval: str
    low: float
    high: float
    unit: str = ""
    jacobian_ci95: tuple[float, float] = (float("nan"), float("nan"))
    bootstrap_ci95: tuple[float, float] | None = None

    @property
    def at_bound(self) -> bool:
        """The estimate sits on a bound (within 0.1 %)."""
        return self.value <= self.low * 1.001 or self.value >= self.high / 1.001


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """What ``identify`` found (frozen).

    Attributes
    ----------
    parameters : tuple of ParameterEstimate
    correlation : ndarray, shape (p, p)
        Correlation of the estimates (of their logarithms; NaN where undetermined).
    machine, start_machine : Machine
        The identified machine and the one the fit started from.
    experiments : tuple of dict
        Per experiment: ``label``, ``source``, ``design``, ``noise`` (per signal),
        ``residual_rms`` (per signal, the signal's unit), ``samples``; what the record
        says directly (:mod:`.information`): ``noise_floor``, ``rounding_floor`` (the
        resolution's own ``q / sqrt(12)``) and ``residual_over_noise_floor`` per
        signal, ``following_lag`` per axis (the
        data's, :mod:`.lag`, beside the identified machine's) and
        ``information_limit`` (the Nyquist frequency, the smallest lag and time
        constant the record shows, the machine's modes above it).
    chi2, s2, autocorrelation_factor : float
        The fit's chi-square, its value per degree of freedom and the AR(1) widening of
        the intervals.
    warnings : tuple of str
        Parameters the data do not separate or determine, and which experiment would.
    validation : dict or None
        ``--validate``: NRMSE fits (%) of following and path error, before and after.
    residual_checks : dict
        ``whiteness`` (per experiment and signal: Ljung-Box ``q``, ``p_value``,
        ``white``) and ``cross_validation`` (the held-out part's chi-square against the
        fitted part's): :mod:`hydroservo.studies.identify.checks`.
    stability : dict
        The identified machine's loop margins with the experiments' designs, ``stable``.
    fit_info : dict
        Costs of the stages, cost evaluations, elapsed seconds, the simulations'
        ``budget`` and whether the fit stopped at it (``stopped_at_budget``), the record's
        lags beside the starting machine's (``start_lags``, a default fit's:
        :mod:`.start_lag`; None otherwise).
    curves : tuple of dict
        For plots: per experiment ``t`` and per signal ``measured``, ``start``,
        ``identified`` arrays (not in ``to_dict``).
    information : dict
        Whether each value is determined (``parameters``: per value ``determined``,
        ``reason``, ``sensitivity``, the ``experiment`` that would determine it), the
        identified machine's ``modes``, the Jacobian's scaled ``singular_values`` and
        ``weak_directions`` (:mod:`.information`).
    bootstrap : dict or None
        The bootstrap's ``samples``, ``method``, ``iterations``, ``simulations``,
        ``block_lengths`` (None: not run).
    notices : tuple of str
        What the fit chose itself (a default fit that the record's lag showed could not
        follow it, with the position-loop gain fitted too: :mod:`.start_lag`).
    """

    parameters: tuple[ParameterEstimate, ...]
    correlation: np.ndarray
    machine: Machine
    start_machine: Machine
    experiments: tuple[dict[str, Any], ...]
    chi2: float
    s2: float
    autocorrelation_factor: float
    warnings: tuple[str, ...]
    validation: dict[str, Any] | None
    fit_info: dict[str, Any]
    curves: tuple[dict[str, Any], ...] = ()
    residual_checks: dict[str, Any] = field(default_factory=dict)
    stability: dict[str, Any] = field(default_factory=dict)
    information: dict[str, Any] = field(default_factory=dict)
    bootstrap: dict[str, Any] | None = None
    notices: tuple[str, ...] = ()

    @property
    def stable(self) -> bool:
        """Whether the identified machine's loops are stable with every experiment's
        design (an unstable one is flagged: ``identify.json`` ``stable`` false)."""
        return bool(self.stability.get("stable", True))

    def __repr__(self) -> str:
        shown = ", ".join(
            f"{p.name}={p.value:.5g} [{p.ci95[0]:.4g}, {p.ci95[1]:.4g}]" for p in self.parameters
        )
        return f"IdentificationResult({shown}; {len(self.warnings)} warning(s))"

    def __getitem__(self, name: str) -> ParameterEstimate:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``parameters: {name: {value, ci95: [lo, hi], start, interval,
        bounds, jacobian_ci95, bootstrap_ci95}}``, correlation, per experiment noise,
        noise floor and residual RMS per signal, the following lag and the information
        limit, ``information``, ``bootstrap``, validation, warnings, notices."""
        names = [p.name for p in self.parameters]
        return json_ready(
            {
                "parameters": {
                    p.name: {
                        "value": p.value,
                        "ci95": list(p.ci95),
                        "start": p.start,
                        "interval": p.interval,
                        "bounds": [p.low, p.high],
                        "jacobian_ci95": list(p.jacobian_ci95),
                        "bootstrap_ci95": None
                        if p.bootstrap_ci95 is None
                        else list(p.bootstrap_ci95),
                        **({"unit": p.unit} if p.unit else {}),
                    }
                    for p in self.parameters
                },
                "correlation": {
                    "names": names,
                    "matrix": [[float(v) for v in row] for row in self.correlation],
                },
                "experiments": list(self.experiments),
                "chi2": self.chi2,
                "chi2_per_dof": self.s2,
                "autocorrelation_factor": self.autocorrelation_factor,
                "warnings": list(self.warnings),
                "notices": list(self.notices),
                "stable": self.stable,
                "stability": self.stability,
                "residual_checks": self.residual_checks,
                "information": self.information,
                "bootstrap": self.bootstrap,
                "validation": self.validation,
                "fit": self.fit_info,
                "units": dict(SIGNAL_UNITS),
            }
        )

    def save(self, folder: str | Path) -> Path:
        """Write ``machine.toml``, ``uncertainty.toml`` (the fitted values' distribution:
        :mod:`.uncertainty_file`), ``identify.json`` and ``report.md`` (with its plots)
        into ``folder`` (created if needed); returns the folder."""
        from hydroservo.io.files import outputs, write_text
        from hydroservo.studies.identify.report import write_report
        from hydroservo.studies.identify.uncertainty_file import write_identified_uncertainty

        folder = Path(folder)
        with outputs():  # all of them, or none
            write_machine(self.machine, folder / "machine.toml")
            write_identified_uncertainty(self, folder)
            write_text(folder / "identify.json", json.dumps(self.to_dict(), indent=2) + "\n")
            write_report(self, folder)
        return folder

    def plot(
        self,
        path: str | Path | None = None,
        kind: str = "overlay",
        experiment: int = 0,
        *,
        ax=None,
    ):
        """Plot one experiment: ``kind`` "overlay" (measured and simulated, before and
        after), "residuals" (per signal) or "autocorrelation" (of the residuals); ``ax``:
        one Axes per signal (default: a new Figure). Returns a
        :class:`hydroservo.io.plots.Drawn`. See :mod:`hydroservo.studies.identify.report`.
        """
        from hydroservo.studies.identify.report import plot_curves

        return plot_curves(self, path, kind, experiment, ax=ax)
