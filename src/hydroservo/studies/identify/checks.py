"""Whether an identification explains its data, and whether its machine can be right.

Three checks, each reported in the result (``identify.json``: ``residual_checks``,
``stability``) and turned into a warning when it fails:

- **Whiteness** (:func:`whiteness`): a model that explains the data leaves residuals
  that are the noise, white. Structure left in them (a smooth misfit the values fitted
  cannot take up) shows as autocorrelation: the Ljung-Box statistic of each signal's
  residuals over ``LJUNG_BOX_LAGS`` lags is tested against the chi-square of as many
  degrees of freedom. The chi-square per degree of freedom can stay near 1 while the
  model is wrong (a misfit the size of the noise): its intervals then exclude the truth.
  A signal quantised coarser than its noise is tested against its rounding instead.
- **Cross-validation** (:func:`cross_validation`): the values are fitted again to the
  first ``1 - HELD_OUT_FRACTION`` of each experiment (a Gauss-Newton step from the
  optimum on the Jacobian already found: one more simulation) and predict the rest. A
  model that explains the data predicts its held-out part about as well as it fits the
  rest (an F test on the two chi-squares per sample, at ``CROSS_VALIDATION_LEVEL``).
- **Stability** (:func:`stability_check`): the identified machine's velocity and
  position loops with each experiment's design (:func:`hydroservo.margins`,
  rigid and shaft-spring; a drive's own discrete linearisation), since a machine that
  ran the experiments following its command had stable loops: an identified machine
  whose loop is unstable is not it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from hydroservo.io.quantisation import SQRT12
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine
from hydroservo.studies.identify.fit import Fit

__all__ = [
    "ljung_box",
    "whiteness",
    "segments",
    "signal_sensitivities",
    "cross_validation",
    "stability_check",
    "LJUNG_BOX_LAGS",
    "WHITENESS_P_VALUE",
    "HELD_OUT_FRACTION",
]

LJUNG_BOX_LAGS = 20
WHITENESS_P_VALUE = 1e-3  # a p-value below this: not white
BOUND_SIGMAS = 4.0  # a quantised signal's residual may pass half its step by this much noise
BOUND_FRACTION = 0.01  # ... in at most this fraction of its samples
HELD_OUT_FRACTION = 1.0 / 3.0  # the last third of each experiment
CROSS_VALIDATION_LEVEL = 0.999  # the F test's quantile
UNDETERMINED_FACTOR = 10.0  # a value whose sd from the fitted part is this much wider


def ljung_box(r: np.ndarray, lags: int = LJUNG_BOX_LAGS) -> tuple[float, float, int]:
    """The Ljung-Box statistic of a sequence: ``Q = n (n + 2) sum rho_k^2 / (n - k)``
    over lags 1 .. ``lags`` (at most n / 4), and its p-value against chi-square(lags).

    Returns
    -------
    q : float
    p_value : float
    lags : int
        The lags used (0 for a sequence too short to test; q 0, p 1).
    """
    r = np.asarray(r, dtype=float)
    r = r[np.isfinite(r)]
    n = r.size
    lags = min(int(lags), n // 4)
    c = r - r.mean()
    denominator = float(c @ c)
    if lags < 1 or denominator <= 0:
        return 0.0, 1.0, 0
    rho = np.array([float(c[k:] @ c[:-k]) / denominator for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return q, float(stats.chi2.sf(q, lags)), lags


def segments(problem: Fit):
    """(experiment index, signal, slice of the residual vector) in the order
    :meth:`Fit.residuals` lays them out."""
    start = 0
    for n, (e, masks) in enumerate(zip(problem.experiments, problem.masks)):
        for name in e.measurement.signals:
            size = int(masks[name].sum())
            yield n, name, slice(start, start + size)
            start += size


def signal_sensitivities(problem: Fit, jacobian: np.ndarray) -> list[dict[str, np.ndarray]]:
    """Per experiment and signal, d simulated / d log(parameter) at every sample, shape
    (samples, parameters): the fit's Jacobian (of the residuals over the noise) times
    the noise; NaN at the samples left out of the fit."""
    out: list[dict[str, np.ndarray]] = [{} for _ in problem.experiments]
    for n, name, part in segments(problem):
        ok = problem.masks[n][name]
        rows = np.full((ok.size, jacobian.shape[1]), np.nan)
        rows[ok] = jacobian[part] * problem.sigmas[n][name][:, None]
        out[n][name] = rows
    return out


def whiteness(problem: Fit, residuals: np.ndarray) -> list[dict]:
    """Whether each experiment's signal's residuals at the optimum are its noise.

    A signal whose quantisation is coarser than its noise (a slide standing on one
    encoder count, a value kept to 3 significant figures) has a rounding error that is
    not white: it stays while the slide stands. Its residuals are tested against the
    rounding instead: a right model leaves them within half a step (and
    ``BOUND_SIGMAS`` noise levels) of the measured value, so more than
    ``BOUND_FRACTION`` of them beyond is structure. Every other signal's residuals are
    tested for whiteness (:func:`ljung_box`).

    Returns
    -------
    list of dict
        ``experiment`` (label), ``signal``, ``test`` ("ljung-box" or "quantisation
        bound"), ``white`` (passed); Ljung-Box: ``q``, ``lags``, ``p_value``,
        ``lag_one`` (the lag-one autocorrelation); the bound: ``beyond`` (the fraction of
        samples beyond it), ``step`` (the coarsest resolution, the signal's unit).
    """
    from hydroservo.studies.identify.measurement import noise_level

    out = []
    for n, name, part in segments(problem):
        r = residuals[part]
        if r.size == 0:
            continue
        e = problem.experiments[n]
        values = e.measurement.signals[name]
        ok = problem.masks[n][name]
        given = problem.given_noise.get(name)
        sensor = float(given) if given is not None else noise_level(values)
        steps = e.measurement.resolutions()[name].steps(values)[ok]
        entry = {"experiment": e.label, "signal": name}
        if float(np.median(steps)) / SQRT12 > sensor:
            raw = np.abs(r * problem.sigmas[n][name])
            beyond = float(np.mean(raw > steps / 2 + BOUND_SIGMAS * sensor))
            entry.update(
                test="quantisation bound",
                beyond=beyond,
                step=float(steps.max()),
                white=bool(beyond <= BOUND_FRACTION),
            )
        else:
            q, p, lags = ljung_box(r)
            c = r - r.mean()
            denominator = float(c @ c)
            lag_one = float(c[1:] @ c[:-1]) / denominator if denominator > 0 else 0.0
            entry.update(
                test="ljung-box",
                q=q,
                lags=lags,
                p_value=p,
                lag_one=lag_one,
                white=bool(p >= WHITENESS_P_VALUE),
            )
        out.append(entry)
    return out


def _held_out_mask(problem: Fit) -> np.ndarray:
    """True for the residuals of each experiment's last ``HELD_OUT_FRACTION``."""
    parts = []
    for n, name, _part in segments(problem):
        e = problem.experiments[n]
        t = e.measurement.t[problem.masks[n][name]]
        parts.append(t > (1.0 - HELD_OUT_FRACTION) * e.measurement.duration)
    return np.concatenate(parts) if parts else np.zeros(0, dtype=bool)


def cross_validation(
    problem: Fit, theta: np.ndarray, residuals: np.ndarray, jacobian: np.ndarray, factor: float
) -> dict:
    """Fit the first part of each experiment, predict the held-out rest (module
    description).

    Parameters
    ----------
    problem : Fit
    theta : ndarray
        The optimum (log-values).
    residuals, jacobian : ndarray
        At the optimum (the Jacobian of every parameter).
    factor : float
        The residuals' AR(1) widening: the samples that count as independent are the
        samples over it.

    Returns
    -------
    dict
        ``held_out_fraction``; ``applicable`` (False if the first part does not
        determine every value, with ``reason``); else ``chi2_per_sample_fitted``,
        ``chi2_per_sample_held_out``, their ``ratio``, the F test's ``limit``,
        ``passed``, and ``values`` (the estimates from the fitted part, log-values).
    """
    held = _held_out_mask(problem)
    fitted = ~held
    out: dict = {"held_out_fraction": HELD_OUT_FRACTION}
    p = theta.size
    n_fit, n_held = int(fitted.sum()), int(held.sum())
    if n_held < 10 or n_fit <= p + 10:
        return {**out, "applicable": False, "reason": "too few samples in a part"}
    full = np.linalg.pinv(jacobian.T @ jacobian)
    part = np.linalg.pinv(jacobian[fitted].T @ jacobian[fitted])
    wide = np.sqrt(np.maximum(np.diag(part), 0)) > UNDETERMINED_FACTOR * np.sqrt(
        np.maximum(np.diag(full), 1e-300)
    )
    if wide.any():
        names = ", ".join(problem.parameters[i].name for i in np.flatnonzero(wide))
        return {
            **out,
            "applicable": False,
            "reason": f"the first part alone does not determine {names}",
        }
    step = -part @ (jacobian[fitted].T @ residuals[fitted])
    trial = np.clip(theta + step, problem.low, problem.high)
    if not np.allclose(trial, theta + step):
        names = ", ".join(problem.parameters[i].name for i in np.flatnonzero(trial != theta + step))
        return {
            **out,
            "applicable": False,
            "reason": f"fitted to the first part alone, {names} would leave the bounds",
        }
    r = problem.residuals(trial)
    chi2_fit = float(r[fitted] @ r[fitted]) / (n_fit - p)
    chi2_held = float(r[held] @ r[held]) / n_held
    ratio = chi2_held / chi2_fit if chi2_fit > 0 else math.inf
    independent = max(float(factor), 1.0)
    limit = float(
        stats.f.ppf(CROSS_VALIDATION_LEVEL, n_held / independent, (n_fit - p) / independent)
    )
    return {
        **out,
        "applicable": True,
        "chi2_per_sample_fitted": chi2_fit,
        "chi2_per_sample_held_out": chi2_held,
        "ratio": ratio,
        "limit": limit,
        "passed": bool(ratio <= limit),
        "values": {q.name: float(math.exp(v)) for q, v in zip(problem.parameters, trial)},
    }


def stability_check(machine: Machine, designs: list[Design]) -> dict:
    """The identified machine's loop margins with each design (rigid shaft and shaft
    spring).

    Returns
    -------
    dict
        ``stable`` (every loop of every design and variant closed-loop stable),
        ``meets_requirement`` (the optimizers' 6 dB and 45 deg, rigid shaft), and per
        design ``designs``: ``design``, ``stable``, ``unstable`` (what is, in words),
        ``rigid``/``spring`` margins per axis.
    """
    from hydroservo.errors import InputError
    from hydroservo.simulation.margins import margins

    out = {"stable": True, "meets_requirement": True, "designs": []}
    seen = []
    for design in designs:
        if design.as_dict() in seen:
            continue
        seen.append(design.as_dict())
        entry = {"design": design.as_dict(), "stable": True, "unstable": []}
        try:
            result = margins(design, machine, compare=True)
        except InputError as exc:
            entry.update(stable=False, unstable=[f"no margins: {exc}"])
            out["stable"] = out["meets_requirement"] = False
            out["designs"].append(entry)
            continue
        # a drive's linearisation is one (its "rigid" and "spring" are the same)
        for variant in ("rigid",) if machine.drive else ("rigid", "spring"):
            axes = getattr(result, variant)
            entry[variant] = {
                axis: margin.to_dict() for axis, margin in zip(result.axis_names, axes)
            }
            for axis, margin in zip(result.axis_names, axes):
                for loop_name in ("velocity", "position"):
                    loop = getattr(margin, loop_name)
                    if not loop.closed_loop_stable or loop.phase_margin_deg < 0:
                        shaft = (
                            "linearised"
                            if machine.drive
                            else "rigid shaft"
                            if variant == "rigid"
                            else "shaft spring"
                        )
                        where = "" if len(result.axis_names) == 1 else f"{axis} axis, "
                        entry["unstable"].append(
                            f"{loop_name} loop ({where}{shaft}): phase margin "
                            f"{loop.phase_margin_deg:.3g} deg, gain margin "
                            f"{loop.gain_margin_db:.3g} dB"
                        )
        entry["stable"] = not entry["unstable"]
        out["stable"] &= entry["stable"]
        out["meets_requirement"] &= bool(result.meets_requirement)
        out["designs"].append(entry)
    return out
