"""What a record can show, and what the fit could not determine from it.

**The information limit** of a record (:func:`information_limit`): rows every ``T``
resolve frequencies up to the Nyquist frequency ``1 / (2 T)`` (5 Hz at 100 ms); a mode
of the machine faster than that is invisible in the record (it aliases), and only its
share of the lag shows. Beyond the lag, a time constant ``tau`` leaves ``tau^2`` times
the command's acceleration in the following error (of a first-order lag: ``e = tau v -
tau^2 a + ...``): where that is below the noise of one sample (the position's and the
command's rounding and noise, ``Z_95`` of them), the dynamics are seen only as their
lag. The lag itself is determined far more finely, from every steady sample at once
(:mod:`.lag`): its 95 % half-width is the smallest lag the record determines.

**Determinability** of each fitted value (:func:`determinability`): from the Jacobian
at the optimum (of the weighted residuals, in the logarithm of each value), the
value's sensitivity on its own (doubling it moves the signals by ``|J_i| ln 2`` noise
levels in all) and its interval with the others free (the covariance). A value whose
95 % interval is wider than the value (or spans as wide a factor, ``e^(2 asinh(1/2))
= 2.62``, with the value at one end), or whose sensitivity alone is below the noise
(its interval would be as wide even with the others known), is not determined:
*below the noise* if even alone, the others known, its interval would be that wide
(the data do not see it: a resonance above the Nyquist frequency, a friction that never
acts); else *correlated*
(the data see it only with another, named). Either way the line names the experiment
that would determine it (:func:`experiment_for`): a chirp up past the mode the value
sets most (found from the identified machine's linearised loops, the value moved by
10 %), logged at least ``ROWS_PER_PERIOD`` rows per period of its top frequency; a
reversal for friction and backlash; ... (:data:`.experiments.EXCITES`).
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.io.quantisation import SQRT12
from hydroservo.studies.identify.experiments import (
    DRIVE_EXCITES,
    EXCITES,
    MIN_CHIRP_HZ,
    separating_experiment,
)
from hydroservo.studies.identify.lag import Z_95, command_steps

__all__ = [
    "information_limit",
    "determinability",
    "experiment_for",
    "machine_modes",
    "ROWS_PER_PERIOD",
]

ROWS_PER_PERIOD = 20  # rows per period of the highest frequency a record is to show
CHIRP_TOP_FACTOR = 1.5  # a chirp rises to this many times the mode it is to show
MAX_CHIRP_HZ = 200.0  # experiment --frequencies' highest end
MODE_STEP = 0.1  # a value moved by this fraction to find the mode it sets
ACCELERATION_QUANTILE = 0.95  # of the command's |acceleration|, the one a record holds
MODE_DIGITS = 3  # modes equal to this many significant figures are one
# a value's interval wider than the value: in its logarithm, a 95 % half-width over
# asinh(1/2) (then exp(+h) - exp(-h) > 1)
WIDE_HALF_WIDTH = math.asinh(0.5)


def _period(t: np.ndarray) -> float:
    steps = np.diff(t)
    return float(np.median(steps)) if steps.size else math.nan


def _acceleration(t: np.ndarray, xc: np.ndarray, steps: np.ndarray) -> float:
    """The command's acceleration a record holds: the ``ACCELERATION_QUANTILE`` of its
    magnitude, from velocities over spans long enough to cross several of its steps
    (the rounding of a coarse record would be all there is over one row)."""
    period = _period(t)
    moving = np.isfinite(xc)
    if moving.sum() < 8 or not period > 0:
        return 0.0
    t, xc, steps = t[moving], xc[moving], steps[moving]
    step = float(np.median(steps)) if steps.size else 0.0
    span = max(1, round(0.02 / period))
    if step > 0:
        speeds = np.abs(np.diff(xc)) / np.diff(t)
        typical = float(np.median(speeds[speeds > 0])) if np.any(speeds > 0) else 0.0
        if typical > 0:
            span = max(span, math.ceil(4 * step / typical / period))
    if t.size <= 2 * span:
        return 0.0
    v = (xc[span:] - xc[:-span]) / (t[span:] - t[:-span])
    tv = 0.5 * (t[span:] + t[:-span])
    a = np.abs(v[span:] - v[:-span]) / (tv[span:] - tv[:-span])
    return float(np.quantile(a, ACCELERATION_QUANTILE)) if a.size else 0.0


def machine_modes(machine, designs) -> list[dict]:
    """The closed position loops' modes of a machine with each design (the shaft spring
    kept where the paper's axis has one; a drive's discrete linearisation): frequency
    (the poles' magnitude, Hz) and damping, the fastest first, each once."""
    from hydroservo.errors import InputError
    from hydroservo.simulation.margins import margins

    seen: dict[float, dict] = {}
    for design in designs:
        try:
            result = margins(design, machine, compare=True)
        except InputError:
            continue
        variant = result.rigid if machine.drive else result.spring
        for axis, margin in zip(result.axis_names, variant):
            for p in margin.position.poles:
                w = abs(complex(p))
                if w <= 0 or not math.isfinite(w):
                    continue
                f = float(f"{w / (2 * math.pi):.{MODE_DIGITS}g}")
                seen.setdefault(
                    f,
                    {"frequency_hz": f, "damping": -complex(p).real / w, "axis": axis},
                )
    return sorted(seen.values(), key=lambda m: -m["frequency_hz"])


def information_limit(problem, n: int, lags: dict, modes: list[dict]) -> dict:
    """What experiment ``n`` of a fit can show (the module's description).

    Parameters
    ----------
    problem : Fit
    n : int
    lags : dict
        Its axes' lag comparisons (:func:`.lag.experiment_lags`).
    modes : list of dict
        The identified machine's modes (:func:`machine_modes`).

    Returns
    -------
    dict
        ``sample_period_s``, ``sample_period_range_s``, ``nyquist_hz``,
        ``shortest_period_s`` (of the Nyquist frequency); per axis ``axes``:
        ``lag_resolution_s`` (the data lag's 95 % half-width), ``acceleration``
        (of the command, the position's unit per s^2), ``following_noise`` (one
        sample's), ``shortest_time_constant_s`` (the shortest whose dynamics show
        beyond its lag); ``modes`` with ``visible`` (below the Nyquist frequency);
        ``statement``, the same in words.
    """
    m = problem.experiments[n].measurement
    period = _period(m.t)
    nyquist = 0.5 / period if period > 0 else math.nan
    spacing = np.diff(m.t)
    axes = {}
    for axis, comparison in lags.items():
        ok = problem.masks[n][axis]
        command = m.xc if axis == "x" else m.yc
        steps = command_steps(m, axis)
        noise = math.sqrt(
            float(np.mean(problem.sigmas[n][axis] ** 2)) + float(np.mean((steps[ok] / SQRT12) ** 2))
        )
        accel = _acceleration(m.t, command, steps)
        seen = math.sqrt(Z_95 * noise / accel) if accel > 0 else math.inf
        data = comparison["data"]
        axes[axis] = {
            "lag_resolution_s": Z_95 * data["sd_s"],
            "acceleration": accel,
            "following_noise": noise,
            "shortest_time_constant_s": max(1.0 / (2 * math.pi * nyquist), seen),
        }
    shown = [{**mode, "visible": bool(mode["frequency_hz"] < nyquist)} for mode in modes]
    out = {
        "sample_period_s": period,
        "sample_period_range_s": [float(spacing.min()), float(spacing.max())],
        "nyquist_hz": nyquist,
        "shortest_period_s": 2 * period,
        "axes": axes,
        "modes": shown,
    }
    out["statement"] = _statement(out)
    return out


def _statement(limit: dict) -> str:
    """The information limit in words."""
    period, nyquist = limit["sample_period_s"], limit["nyquist_hz"]
    text = (
        f"rows every {_seconds(period)}: the record resolves frequencies up to "
        f"{nyquist:.3g} Hz (Nyquist); faster dynamics are invisible in it"
    )
    hidden = [m for m in limit["modes"] if not m["visible"]]
    if hidden:
        listed = ", ".join(f"{m['frequency_hz']:.3g}" for m in hidden[:4])
        text += (
            f": the identified machine's modes at {listed} Hz lie above it, and only "
            f"their share of the lag shows"
        )
    for axis, a in limit["axes"].items():
        if math.isfinite(a["lag_resolution_s"]):
            text += f"; {axis}: the lag is determined to +-{_seconds(a['lag_resolution_s'])}"
        else:
            text += f"; {axis}: too little steady motion to determine the lag"
        if math.isfinite(a["shortest_time_constant_s"]):
            text += (
                f", and a time constant shorter than {_seconds(a['shortest_time_constant_s'])} "
                f"shows only as its lag (beyond it, less than the noise of a sample)"
            )
    return text


def _seconds(value: float) -> str:
    """A time readably: ms below a second."""
    if not math.isfinite(value):
        return "-"
    return f"{value * 1e3:.3g} ms" if abs(value) < 1 else f"{value:.3g} s"


def _mode_of(problem, theta: np.ndarray, i: int, modes: list[dict]) -> float | None:
    """The frequency (Hz) of the identified machine's mode that parameter ``i`` moves
    most (relatively, the value moved by ``MODE_STEP``); None if it moves none."""
    if not modes:
        return None
    moved = theta.copy()
    moved[i] += math.log1p(MODE_STEP)
    machine = problem.machine_at(moved)
    designs = [e.design_on(machine) for e in problem.experiments[:1]]
    others = machine_modes(machine, designs)
    if len(others) != len(modes):
        return None
    change = [abs(b["frequency_hz"] / a["frequency_hz"] - 1) for a, b in zip(modes, others)]
    k = int(np.argmax(change))
    return modes[k]["frequency_hz"] if change[k] > 1e-3 else None


def experiment_for(key: str, machine, mode_hz: float | None, period: float) -> str:
    """The ``hydroservo experiment`` that would determine ``key``, with its options and
    the logging rate it needs, as a sentence.

    Parameters
    ----------
    key : str
        The machine key.
    machine : Machine
        The machine (a drive's experiment is made for it: ``--machine``).
    mode_hz : float or None
        The mode the key sets (a chirp rises past it).
    period : float
        The record's sample period, s (a faster logging is asked where it is too slow).
    """
    kind = EXCITES.get(key, ("chirp",))[0]
    command = f"hydroservo experiment --kind {kind}"
    if machine.drive or key in DRIVE_EXCITES:
        command += f" --machine {machine.name}"
    top = None
    if kind == "chirp" and mode_hz is not None:
        top = float(f"{min(MAX_CHIRP_HZ, CHIRP_TOP_FACTOR * mode_hz):.2g}")
        low = max(MIN_CHIRP_HZ, float(f"{top / 20:.2g}"))
        command += f" --frequencies {low:g}:{top:g}"
    elif mode_hz is not None:
        top = mode_hz
    text = f"measure `{command}`"
    if top is not None:
        rate = ROWS_PER_PERIOD * top
        if not (period > 0) or 1.0 / period < rate:
            text += f", logged at {rate:.3g} Hz or faster (rows every {_seconds(1 / rate)} or less)"
    if kind == "chirp" and mode_hz is not None:
        if CHIRP_TOP_FACTOR * mode_hz <= MAX_CHIRP_HZ:
            text += f" (a chirp up past the {mode_hz:.3g} Hz mode it sets)"
        else:
            text += (
                f" (a chirp as far toward the {mode_hz:.3g} Hz mode it sets as a chirp "
                f"goes: its sensitivity grows toward the mode)"
            )
    return text + ", and add it with --data"


def determinability(problem, found: dict, estimates, modes: list[dict]) -> list[dict]:
    """Whether each fitted value is determined by the data, why not, and the experiment
    that would determine it (the module's description).

    Parameters
    ----------
    problem : Fit
    found : dict
        The fit (:func:`.fit.fit`): ``theta``, ``jacobian``, ``cov``, ``s2``, ``factor``.
    estimates : sequence of ParameterEstimate
    modes : list of dict
        The identified machine's modes (:func:`machine_modes`).

    Returns
    -------
    list of dict
        Per parameter: ``name``, ``determined``, ``reason`` ("", "below the noise" or
        "correlated with NAME"), ``sensitivity`` (doubling it: the change of the signals
        in noise levels, all samples together), ``sensitivity_rms`` (per sample),
        ``sd_alone`` and ``sd`` (of its logarithm, alone and with the others free),
        ``experiment`` and ``line`` (the warning, for an undetermined value).
    """
    theta, jac, cov = found["theta"], found["jacobian"], found["cov"]
    scale = math.sqrt(max(found["s2"] * found["factor"], 1e-300))
    norms = np.linalg.norm(jac, axis=0)
    samples = max(jac.shape[0], 1)
    period = min(_period(e.measurement.t) for e in problem.experiments)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(np.diag(cov))
        correlation = cov / np.outer(sd, sd)
    out = []
    for i, (p, estimate) in enumerate(zip(problem.parameters, estimates)):
        alone = scale / norms[i] if norms[i] > 0 else math.inf
        lo, hi = estimate.ci95
        wide = (  # the interval is in the value's logarithm: judged there too
            not (0 < lo <= hi < math.inf)
            or hi - lo > estimate.value
            or math.log(hi / lo) > 2 * WIDE_HALF_WIDTH  # as wide, the value at one end
            or Z_95 * alone > WIDE_HALF_WIDTH  # its sensitivity alone below the noise
        )
        entry = {
            "name": p.name,
            "determined": not wide,
            "reason": "",
            "sensitivity": float(norms[i] * math.log(2.0)),
            "sensitivity_rms": float(norms[i] * math.log(2.0) / math.sqrt(samples)),
            "sd_alone": alone,
            "sd": float(sd[i]),
        }
        if wide:
            below = Z_95 * alone > WIDE_HALF_WIDTH
            partner = _partner(correlation, i)
            if below or partner is None:
                entry["reason"] = "below the noise"
                why = (
                    f"doubling it moves the signals by {entry['sensitivity']:.3g} noise "
                    f"levels in all ({entry['sensitivity_rms']:.2g} per sample): these data "
                    f"do not see it"
                )
            else:
                name, c = problem.parameters[partner].name, correlation[i, partner]
                entry["reason"] = f"correlated with {name}"
                why = f"these data see it only with {name} (correlated {c:+.3f})"
            both = {"B", "V"} <= {q.key for q in problem.parameters}
            if p.key in ("B", "V") and both:  # one stiffness B/V: no experiment parts them
                entry["experiment"] = separating_experiment("B", "V")
            else:
                mode = _mode_of(problem, theta, i, modes)
                entry["experiment"] = experiment_for(p.key, problem.machine, mode, period)
            entry["line"] = (
                f"{p.name} is not determined by these data: its 95 % interval "
                f"[{lo:.4g}, {hi:.4g}] is wider than its value {estimate.value:.4g}; {why}; "
                f"{entry['experiment']}"
            )
        out.append(entry)
    return out


def _partner(correlation: np.ndarray, i: int) -> int | None:
    """The parameter most correlated with ``i`` (None without any)."""
    row = np.abs(np.where(np.isfinite(correlation[i]), correlation[i], 0.0))
    row[i] = 0.0
    return int(np.argmax(row)) if row.size > 1 and row.max() > 0 else None


def weak_directions(found: dict, names: list[str]) -> dict:
    """The Jacobian's singular values, scaled (each column to unit length, so that a
    value's own sensitivity does not count: 1 for a value the others cannot stand in
    for, near 0 for values the data see only together), and the data's blind spots:
    the directions of the values' logarithms (the right singular vectors of the
    Jacobian) along which the 95 % half-width is over ``WIDE_HALF_WIDTH``, each with its
    standard deviation and its weights."""
    jac = found["jacobian"]
    scale = math.sqrt(max(found["s2"] * found["factor"], 1e-300))
    norms = np.linalg.norm(jac, axis=0)
    scaled = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), compute_uv=False)
    _u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    directions = []
    for value, row in zip(sv, vt):
        sd = scale / value if value > sv.max(initial=0.0) * 1e-12 else math.inf
        if Z_95 * sd > WIDE_HALF_WIDTH:
            k = int(np.argmax(np.abs(row)))
            row = row * np.sign(row[k])
            directions.append({"sd_log": sd, "weights": dict(zip(names, row.tolist()))})
    return {"singular_values": scaled.tolist(), "weak_directions": directions}


def add_record_statistics(info: list[dict], curves: list[dict], problem, found: dict, modes):
    """Each experiment's summary (``info``, from the identification) with what its record
    says directly: ``noise_floor`` per signal (the RMS of the noise each sample is
    fitted with: its noise, at least its rounding's), ``rounding_floor`` per signal (the
    RMS of its rounding's own ``step / sqrt(12)`` over the same samples: 0 if it lies on
    no grid), ``residual_over_noise_floor``,
    ``following_lag`` per axis (:func:`.lag.experiment_lags`, the data's beside the
    identified machine's, simulated in ``curves``) and ``information_limit``
    (:func:`information_limit`)."""
    from hydroservo.studies.identify.checks import signal_sensitivities
    from hydroservo.studies.identify.lag import experiment_lags

    sensitivities = signal_sensitivities(problem, found["jacobian"])
    for n, (entry, curve) in enumerate(zip(info, curves)):
        floor = {
            name: float(np.sqrt(np.mean(sigmas**2))) if sigmas.size else 0.0
            for name, sigmas in problem.sigmas[n].items()
        }
        entry["noise_floor"] = floor
        entry["rounding_floor"] = _rounding_floor(
            problem.experiments[n].measurement, problem.masks[n]
        )
        entry["residual_over_noise_floor"] = {
            name: (rms / floor[name] if floor.get(name) else math.nan)
            for name, rms in entry["residual_rms"].items()
        }
        simulated = {name: s["identified"] for name, s in curve["signals"].items()}
        lags = experiment_lags(problem, n, simulated, sensitivities[n], found["cov"])
        entry["following_lag"] = lags
        entry["information_limit"] = information_limit(problem, n, lags, modes)


def _rounding_floor(measurement, masks: dict) -> dict[str, float]:
    """Each fitted signal's rounding noise: the RMS of ``step / sqrt(12)`` of its own
    resolution over its fitted samples (``masks``), the signal's unit (0: no grid)."""
    out = {}
    for name, resolution in measurement.resolutions().items():
        quanta = resolution.noise_floor(measurement.signals[name][masks[name]])
        out[name] = float(np.sqrt(np.mean(quanta**2))) if quanta.size else 0.0
    return out
