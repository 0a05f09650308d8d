"""Identify a machine's parameters from its measured traces (``hydroservo identify``).

Each measurement (:mod:`hydroservo.studies.identify.measurement`) is simulated from its own measured
command with the design it ran with, from the state its first samples show
(:mod:`.start`); the chosen machine parameters are fitted to every measured signal by
weighted least squares (:mod:`.fit`), with 95 % intervals, their correlation, warnings
for what the data cannot separate (naming the experiment of :mod:`.experiments` that
would), checks that the model explains the data and that the identified machine's loops
are stable (:mod:`.checks`), and a validation on a held-out measurement.

On an SI drive machine (``plant = "ballscrew"``, ...) the same fit runs over the plant's
and the controller's values (:mod:`.drive_parameters`), in SI, each experiment simulated
on the drive kernel (:mod:`.drive_model`); its experiments (a chirp up past the
resonance, reversals) are those :mod:`.experiments` writes for the plant.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hydroservo.model.design import Design, as_design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.identify.bootstrap import MAX_BOOTSTRAP, bootstrap_fit
from hydroservo.studies.identify.checks import cross_validation, stability_check, whiteness
from hydroservo.studies.identify.drive_model import DriveExperiment
from hydroservo.studies.identify.drive_parameters import (
    CONTROLLER,
    drive_default_fit,
    fittable_keys,
)
from hydroservo.studies.identify.experiments import separating_experiment
from hydroservo.studies.identify.fit import (
    Z_95,
    Fit,
    FitStrategy,
    converged_in_time_step,
    fit,
    time_step_difference,
)
from hydroservo.studies.identify.information import (
    add_record_statistics,
    determinability,
    machine_modes,
    weak_directions,
)
from hydroservo.studies.identify.measurement import Measurement, load_measurement
from hydroservo.studies.identify.model import Experiment
from hydroservo.studies.identify.parameters import DEFAULT_FIT, fit_parameters, machine_with
from hydroservo.studies.identify.result import IdentificationResult, ParameterEstimate
from hydroservo.studies.identify.start_lag import position_gain, start_lag_notice

__all__ = [
    "identify",
    "IdentificationResult",
    "ParameterEstimate",
    "Experiment",
    "validation_fit",
    "DEFAULT_FIT",
]

CORRELATION_LIMIT = 0.95
# chi-square per degree of freedom above this: the residuals are twice the noise or more
MISFIT_LIMIT = 4.0
# the simulation at dt/4 may differ from the one at dt by this fraction of the noise
DT_CHECK_TOLERANCE = 0.1
DEFAULT_GLOBAL_EVALUATIONS = 40  # per fitted parameter
# a motor's place in the backlash (of thetaD) that moves this much at the optimum is
# fitted again from there
GAP_CHANGE = 0.05
GAP_ROUNDS = 3
LARGEST_LOG = math.log(np.finfo(float).max)  # a Jacobian interval's end beyond: inf


def _experiments(data, design, dt, machine: Machine | None = None) -> list[Experiment]:
    """The experiments of measurements (paths or Measurements, or ``(either, design)``
    with a design of their own), each with its design: the paper's ``Design``, or on a
    drive ``machine`` its controllers' (``model.axes.as_drive_design``: a design file,
    a mapping, or None for the machine's own controller values)."""
    from hydroservo.model.axes import as_drive_design

    out = []
    for item in data:
        own = None
        if isinstance(item, tuple):
            item, own = item
        m = item if isinstance(item, Measurement) else load_measurement(item)
        given = own if own is not None else design
        if machine is not None and machine.drive:
            chosen = as_drive_design(machine, given)
            out.append(DriveExperiment(m, chosen, Path(m.source).name, dt))
        else:
            out.append(Experiment(m, as_design(given), Path(m.source).name, dt))
    return out


def default_fit(machine: Machine) -> tuple[str, ...]:
    """What ``identify`` fits unless told: the paper's ``DEFAULT_FIT``, or a drive
    plant's mechanics and friction (its class's ``IDENTIFIED``)."""
    if machine.drive:
        return drive_default_fit(machine)
    return DEFAULT_FIT


def nrmse_fit(measured: np.ndarray, simulated: np.ndarray) -> float:
    """The NRMSE fit, %: ``100 (1 - |m - s| / |m - mean(m)|)`` over the finite samples
    (100 a perfect prediction, 0 no better than the mean, negative worse)."""
    ok = np.isfinite(measured) & np.isfinite(simulated)
    m, s = measured[ok], simulated[ok]
    spread = float(np.linalg.norm(m - m.mean()))
    if spread == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(m - s) / spread))


def validation_fit(experiment: Experiment, before: Machine, after: Machine) -> dict:
    """How well two machines predict a held-out experiment: the NRMSE fit (%) of the
    following error (command minus position, both axes) and of the path error (against
    the commanded path), before (``before``) and after (``after``) identification."""
    m = experiment.measurement
    measured = {"x": m.signals["x"], "y": m.signals["y"]}
    following = np.concatenate([m.xc - measured["x"], m.yc - measured["y"]])
    path = experiment.path_error(measured["x"], measured["y"])
    out = {"source": m.source, "design": experiment.design.as_dict()}
    for label, machine in (("before", before), ("after", after)):
        sim, status = experiment.simulate(machine)
        predicted = np.concatenate([sim["xc"] - sim["x"], sim["yc"] - sim["y"]])
        out[f"following_error_fit_pct_{label}"] = nrmse_fit(following, predicted)
        if path is not None:
            out[f"path_error_fit_pct_{label}"] = nrmse_fit(
                path, experiment.path_error(sim["x"], sim["y"])
            )
        out[f"status_{label}"] = status
    return out


def identify(
    data: Sequence,
    design: Design | str | Path | None = None,
    machine: Machine | str | Path = "paper",
    fit_names: Sequence[str] | None = None,
    per_axis: bool = False,
    bounds: dict[str, tuple[float, float]] | None = None,
    noise: dict[str, float] | None = None,
    validate=None,
    global_evaluations: int | None = None,
    seed: int | None = 0,
    dt: float | None = None,
    strategy: FitStrategy | None = None,
    bootstrap: int = 0,
    progress=None,
) -> IdentificationResult:
    """Fit machine parameters to measured experiments.

    Parameters
    ----------
    data : sequence
        Measurements: each a path, a :class:`Measurement`, or ``(either, design)`` for an
        experiment run with its own controller settings.
    design : Design, name or path
        The design the experiments ran with (unless their own is given); on a drive
        machine its controllers' values (a design file or a mapping; default the
        machine's own).
    machine : Machine, name or path
        The starting machine; values not fitted stay as they are.
    fit_names : sequence of str, optional
        Machine keys to fit (``TF``), or one axis's (``TF.x``); on a drive machine its
        plant's and controller's keys (``mass``, ``Kp``). Default :func:`default_fit`.
    per_axis : bool
        Fit each key on x and y separately.
    bounds : dict, optional
        ``{name: (low, high)}``; default a factor 10 either side of the start.
    noise : dict, optional
        A given noise level per signal (``{"x": 2e-6}``); else estimated from the data.
    validate : path, Measurement or (either, design), optional
        A held-out experiment to predict before and after.
    global_evaluations : int, optional
        Cost evaluations of the global (CMA-ES) stage (default 40 per parameter; 0: the
        local fit only, from the start).
    seed : int, optional
        Seed of the global stage.
    dt : float, optional
        Simulation time step, s (default: chosen from the data, ``Fit.choose_time_step``).
    strategy : FitStrategy, optional
        How the fit spends its simulations (default ``FitStrategy()``).
    bootstrap : int
        Block-bootstrap refits (:mod:`.bootstrap`, seeded by ``seed``; 0: none), their
        intervals beside the Jacobian's and the profile's.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after each bootstrap refit.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InputError
        For a bad measurement, design, machine, parameter name or bound.
    """
    from hydroservo.io import options

    seed = options.seed(seed, "seed")
    options.count(bootstrap, "bootstrap", minimum=0, maximum=MAX_BOOTSTRAP)
    if global_evaluations is not None:
        options.count(global_evaluations, "global_evaluations", minimum=0)
    given_dt, dt = dt, DEFAULT_DT if dt is None else dt
    loaded = machine if isinstance(machine, Machine) else load_machine(machine)
    names = default_fit(loaded) if fit_names is None else fit_names
    given = (data, design, validate, dt, per_axis, bounds, noise, strategy)
    problem, held_out = _problem(loaded, names, *given)
    notices, start_lags = [], None
    if fit_names is None:  # the default fit: can it follow the record's lag?
        notice, add, start_lags = start_lag_notice(problem)
        notices += [] if notice is None else [notice]
        if add:
            simulated = problem.evaluations
            problem, held_out = _problem(loaded, (*names, position_gain(loaded)), *given)
            problem.evaluations += simulated
    start_machine, parameters = problem.machine, problem.parameters
    evaluations = DEFAULT_GLOBAL_EVALUATIONS * len(parameters)
    evaluations = evaluations if global_evaluations is None else global_evaluations
    found, dt = _fit_in_time(problem, evaluations, seed, dt, given_dt is None)
    held_out = held_out if held_out is None or held_out.dt == dt else held_out.at_dt(dt)
    theta, cov = found["theta"], found["cov"]
    identified, stability = _identified_machine(problem, theta)
    resampled = bootstrap_fit(problem, found, bootstrap, seed, progress) if bootstrap else None
    estimates = _estimates(parameters, theta, found, resampled)
    correlation = _correlation(cov)
    experiment_info, curves = _experiment_summaries(problem, theta)
    information = _record_evidence(problem, found, estimates, identified, experiment_info, curves)
    dt_check = _time_step_check(problem, identified, dt)
    notes = _warnings(estimates, correlation, parameters)
    if problem.stopped:
        notes.insert(
            0,
            f"{problem.stopped}: the values are where it stopped, their intervals the "
            f"Jacobian's there, unchecked; fit fewer values (--fit: those the record shows) "
            f"or bound them (--bound)",
        )
    notes += [e["line"] for e in information["parameters"] if not e["determined"]]
    checks, more = _fit_checks(problem, found, parameters, stability, dt_check, dt)
    notes += more
    result = IdentificationResult(
        parameters=estimates,
        correlation=correlation,
        machine=identified,
        start_machine=start_machine,
        experiments=tuple(experiment_info),
        chi2=found["cost"],
        s2=found["s2"],
        autocorrelation_factor=found["factor"],
        warnings=tuple(notes),
        notices=tuple(notices),
        validation=None
        if held_out is None
        else validation_fit(held_out, start_machine, identified),
        residual_checks=checks,
        stability=stability,
        fit_info={
            "start_chi2": found["start_cost"],
            "global_chi2": found["global_cost"],
            "final_chi2": found["cost"],
            "global_evaluations": evaluations,
            "cost_evaluations": found["evaluations"],
            "elapsed_s": found["elapsed_s"],
            "samples": problem.size,
            "dt_s": dt,
            "dt_check": dt_check,
            "budget": problem.budget,
            "stopped_at_budget": bool(problem.stopped),
            "start_lags": start_lags,
        },
        curves=tuple(curves),
        information=information,
        bootstrap=None
        if resampled is None
        else {k: v for k, v in resampled.items() if k != "intervals"},
    )
    return result


def _identified_machine(problem: Fit, theta: np.ndarray):
    """The machine at ``theta``, named and described (flagged if unstable with the
    experiments' design), and its stability check."""
    start, parameters = problem.machine, problem.parameters
    identified = problem.machine_at(theta)
    stability = stability_check(identified, [e.design_on(identified) for e in problem.experiments])
    description = (
        f"{start.name} with {', '.join(p.name for p in parameters)} "
        f"identified from {', '.join(e.label for e in problem.experiments)}"
    )
    if not stability["stable"]:
        description += " (UNSTABLE with the experiments' design: see identify.json)"
    identified = identified.model_copy(
        update={"name": f"{start.name}-identified", "description": description}
    )
    return identified, stability


def _record_evidence(problem, found, estimates, identified, info, curves) -> dict:
    """What the records say directly, added to each experiment's summary ``info``
    (:func:`.information.add_record_statistics`), and whether the data determine each
    value: ``parameters`` (:func:`.information.determinability`), the identified
    machine's ``modes``, the Jacobian's scaled singular values and weak directions."""
    modes = machine_modes(identified, [e.design_on(identified) for e in problem.experiments])
    add_record_statistics(info, curves, problem, found, modes)
    return {
        "parameters": determinability(problem, found, estimates, modes),
        "modes": modes,
        **weak_directions(found, [p.name for p in problem.parameters]),
    }


def _fit_checks(problem, found, parameters, stability, dt_check, dt) -> tuple[dict, list]:
    """The residual checks at the optimum (:mod:`.checks`) and the warnings of the fit's
    checks that failed: a misfit, residuals not white or not predicting a held-out part,
    an unstable identified loop, a time step too coarse."""
    theta, notes = found["theta"], []
    free = ", ".join(p.name for p in parameters)
    if found["s2"] > MISFIT_LIMIT:
        notes.append(
            f"the residuals are {math.sqrt(found['s2']):.3g} times the noise (chi-square "
            f"{found['s2']:.3g} per degree of freedom): the model with only {free} free "
            f"does not explain these data, and the estimates and intervals carry that bias; "
            f"fit more values (--fit) or check the starting machine and the design"
        )
    checks = {
        "whiteness": whiteness(problem, found["residuals"]),
        "cross_validation": cross_validation(
            problem, theta, found["residuals"], found["jacobian"], found["factor"]
        ),
    }
    notes += model_warnings(checks, free)
    notes += stability_warnings(stability)
    if not dt_check["passed"]:
        notes.append(
            f"the simulation at dt = {dt:g} s differs from the one at dt/4 by "
            f"{dt_check['rms_over_noise']:.3g} times the noise: use a smaller --dt"
        )
    return checks, notes


def _problem(machine, fit_names, data, design, validate, dt, per_axis, bounds, noise, strategy):
    """The fit of ``fit_names`` on the loaded starting ``machine`` (a drive's:
    :func:`_drive_problem`) and the held-out experiment (None without ``validate``)."""
    if machine.drive:
        machine, parameters, experiments, held_out = _drive_problem(
            data, design, machine, fit_names, per_axis, bounds, validate, dt
        )
    else:
        parameters = fit_parameters(fit_names, machine, per_axis, bounds)
        own_designs = [*data, *([] if validate is None else [validate])]
        if design is None and any(not isinstance(d, tuple) for d in own_designs):
            from hydroservo.errors import InputError

            raise InputError("identify: no design: give --design (or file.csv:design.toml)")
        experiments = _experiments(data, design, dt)
        held_out = None if validate is None else _experiments([validate], design, dt)[0]
    return Fit(experiments, machine, parameters, noise, strategy), held_out


def _drive_problem(data, design, machine, fit_names, per_axis, bounds, validate, dt):
    """A drive machine's fit: its experiments (designs resolved on the machine, starts
    chosen on it: ``DriveExperiment.choose_starts``), the parameters (a controller key
    starting from the first experiment's design), the starting machine with the fitted
    controller keys' starts as its controller start, and the experiments taking those
    keys from the machine.

    Returns
    -------
    machine, parameters, experiments, held_out
    """
    experiments = _experiments(data, design, dt, machine)
    held_out = None if validate is None else _experiments([validate], design, dt, machine)[0]
    parameters = fit_parameters(fit_names, machine, per_axis, bounds, experiments[0].design)
    controller = [p for p in parameters if fittable_keys(machine)[p.key] == CONTROLLER]
    keys = sorted({p.key for p in controller})
    if keys:
        machine = machine_with(machine, controller, [p.start for p in controller])
        experiments = [e.fitting(keys) for e in experiments]
        held_out = None if held_out is None else held_out.fitting(keys)
    experiments = [e.choose_starts(machine) for e in experiments]
    held_out = None if held_out is None else held_out.choose_starts(machine)
    return machine, parameters, experiments, held_out


def _fit_with_gaps(problem: Fit, evaluations: int, seed: int | None) -> dict:
    """The fit (a global stage of ``evaluations``, then the local one); the motors' places
    in the backlash were chosen on the starting machine: chosen again on the fitted one,
    and the values fitted again from there, until they stay (``GAP_ROUNDS`` at most)."""
    found = fit(problem, evaluations, seed)
    for _ in range(GAP_ROUNDS):
        if problem.choose_start_gaps(found["theta"], refine=True) <= GAP_CHANGE:
            break
        again = fit(problem, 0, seed, theta0=found["theta"], from_start=False)
        found = {**again, "global_cost": found["global_cost"], "start_cost": found["start_cost"]}
    return found


def _fit_in_time(problem: Fit, evaluations: int, seed, dt: float, not_given: bool):
    """The fit (:func:`_fit_with_gaps`) at ``dt``, or, ``not_given`` and if the strategy
    chooses it, with the step chosen from the data (``Fit.choose_time_step``) and refined
    at the optimum until the values do not move with it (``fit.converged_in_time_step``).
    Returns the fit and its step."""
    chosen = not_given and problem.strategy.choose_time_step
    if chosen:
        dt = problem.choose_time_step(dt)
    found = _fit_with_gaps(problem, evaluations, seed)
    if chosen:
        found, dt = converged_in_time_step(problem, found, seed, DEFAULT_DT, _refit)
    return found, dt


def _refit(problem: Fit, found: dict) -> dict:
    """The fit made again from its optimum (no global stage), its stages' costs kept."""
    again = fit(problem, 0, None, theta0=found["theta"], from_start=False)
    return {**again, "global_cost": found["global_cost"], "start_cost": found["start_cost"]}


def _estimates(
    parameters, theta: np.ndarray, found: dict, resampled: dict | None = None
) -> tuple[ParameterEstimate, ...]:
    """Each fitted parameter's value, start, 95 % interval, how the interval was found
    and bounds (the fit works on logarithms); beside it the Jacobian's interval and the
    bootstrap's (``resampled``, :func:`.bootstrap.bootstrap_fit`), if run."""
    out = []
    for i, (p, (lo, hi)) in enumerate(zip(parameters, found["intervals"])):
        sd = math.sqrt(found["cov"][i, i])
        ends = (theta[i] - Z_95 * sd, theta[i] + Z_95 * sd)  # inf beyond a float's range
        jacobian = (
            tuple(math.exp(v) if v < LARGEST_LOG else math.inf for v in ends)
            if math.isfinite(sd)
            else (math.nan, math.nan)
        )
        boot = None if resampled is None else resampled["intervals"][p.name]
        out.append(
            ParameterEstimate(
                p.name,
                float(math.exp(theta[i])),
                p.start,
                (float(math.exp(lo)), float(math.exp(hi))),
                found["methods"][i],
                p.low,
                p.high,
                p.unit,
                jacobian_ci95=jacobian,
                bootstrap_ci95=None if boot is None else tuple(boot["ci95"]),
            )
        )
    return tuple(out)


def _correlation(cov: np.ndarray) -> np.ndarray:
    """The estimates' correlation from their covariance (NaN where undefined)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diag(cov))
        correlation = cov / np.outer(sd, sd)
    correlation[~np.isfinite(correlation)] = np.nan
    return correlation


def _time_step_check(problem: Fit, machine: Machine, dt: float) -> dict:
    """The identified machine simulated at dt and at dt/4: the largest RMS difference of a
    signal over its noise level (the estimates are converged in dt if it is small)."""
    worst = time_step_difference(problem, problem.experiments, machine)
    return {
        "dt_s": dt,
        "rms_over_noise": worst,
        "tolerance": DT_CHECK_TOLERANCE,
        "passed": bool(worst <= DT_CHECK_TOLERANCE),
    }


def _experiment_summaries(problem: Fit, theta: np.ndarray):
    """Per experiment: noise and residual RMS per signal; the curves for the plots."""
    info, curves = [], []
    after = problem.simulated(theta)
    before = problem.simulated(problem.start)
    for e, levels, (sim, _), (sim0, _) in zip(problem.experiments, problem.noise, after, before):
        m = e.measurement
        rms = {
            name: float(np.sqrt(np.nanmean((sim[name] - v) ** 2))) for name, v in m.signals.items()
        }
        info.append(
            {
                "label": e.label,
                "source": m.source,
                "design": e.design.as_dict(),
                "samples": int(m.t.size),
                "duration_s": m.duration,
                "noise": levels,
                "resolution": {
                    name: r.to_dict(m.signals[name]) for name, r in m.resolutions().items()
                },
                "start": {s.axis: s.to_dict() for s in e.starts},
                "residual_rms": rms,
                "notes": list(m.notes),
                "read": m.summary(),
            }
        )
        curves.append(
            {
                "label": e.label,
                "t": m.t,
                "command": {"x": m.xc, "y": m.yc},
                "signals": {
                    name: {"measured": v, "start": sim0[name], "identified": sim[name]}
                    for name, v in m.signals.items()
                },
            }
        )
    return info, curves


def _warnings(estimates, correlation, parameters) -> list[str]:
    """Pairs the data do not separate, values at a bound."""
    out = []
    names = [p.name for p in estimates]
    keys = [p.key for p in parameters]
    n = len(names)
    for i in range(n):
        for j in range(i + 1, n):
            c = correlation[i, j]
            if np.isfinite(c) and abs(c) > CORRELATION_LIMIT:
                out.append(
                    f"{names[i]} and {names[j]} are correlated {c:+.3f}: these data do not "
                    f"separate them; {separating_experiment(keys[i], keys[j])}"
                )
    for p in estimates:  # an interval wider than the value: .information's lines
        if p.at_bound:
            out.append(
                f"{p.name} = {p.value:.4g} sits on its bound [{p.low:.4g}, {p.high:.4g}]: "
                f"widen it with --bound {p.name}=LOW:HIGH"
            )
    if "B" in keys and "V" in keys:
        out.append("B and V enter the model only as B/V (the oil stiffness): fit one of them")
    return out


def model_warnings(checks: dict, free: str) -> list[str]:
    """Warnings of the residual checks (:mod:`.checks`) that failed."""
    out = []
    structured = [c for c in checks["whiteness"] if not c["white"]]
    if structured:
        shown = "; ".join(_structure(c) for c in structured[:4])
        more = f" and {len(structured) - 4} more" if len(structured) > 4 else ""
        out.append(
            f"the residuals are not the noise: {shown}{more}. They hold structure that "
            f"the model with only {free} free does not explain (or the noise is not white): "
            f"the estimates may be biased and their intervals too narrow; fit more values "
            f"(--fit) or check the starting machine and the design"
        )
    cv = checks["cross_validation"]
    if cv.get("applicable") and not cv["passed"]:
        out.append(
            f"the model fitted to the first {100 * (1 - cv['held_out_fraction']):.0f} % of "
            f"each experiment predicts the rest {cv['ratio']:.3g} times worse (chi-square "
            f"per sample {cv['chi2_per_sample_held_out']:.3g} against "
            f"{cv['chi2_per_sample_fitted']:.3g}; more than {cv['limit']:.3g} is not chance): "
            f"it does not carry over to data it was not fitted to"
        )
    return out


def _structure(check: dict) -> str:
    """One failed residual test, in words."""
    where = f"{check['signal']} of {check['experiment']}"
    if check["test"] == "ljung-box":
        return (
            f"{where} (Ljung-Box Q = {check['q']:.3g} over {check['lags']} lags, p = "
            f"{check['p_value']:.2g}; lag-one autocorrelation {check['lag_one']:+.2f})"
        )
    return (
        f"{where} ({100 * check['beyond']:.3g} % of its samples further from the simulation "
        f"than half its resolution, {check['step']:.3g}, and its noise allow)"
    )


def stability_warnings(stability: dict) -> list[str]:
    """A warning per design with which the identified machine has an unstable loop."""
    out = []
    for entry in stability["designs"]:
        if not entry["stable"]:
            design = ", ".join(f"{k} = {v:g}" for k, v in entry["design"].items())
            out.append(
                f"the identified machine is unstable with the design ({design}) its "
                f"experiments ran with: {'; '.join(entry['unstable'])}. The machine measured "
                f"followed its command, so this is not it: do not use it; check the data, "
                f"the design and the starting machine, or bound the values (--bound)"
            )
    return out
