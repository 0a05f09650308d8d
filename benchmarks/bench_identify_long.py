"""Long, coarse records fitted: 100 s of data, identify's default fit, wall time and values.

Run: python benchmarks/bench_identify_long.py [--seconds 100] [--cases paper:10 ...]
     [--reference-seconds 10] [--no-reference] [--json out.json]

Four cases (issue 23, "Fit long, coarse records fast"): the paper's axis (design A) and
the shipped ball screw (cascade), each logged at 10 Hz (the University of Michigan mill's
100 ms rows) and at 1 kHz. Each is 100 s of one motion: moves with settles, slow
reversals, a chirp and circles (:func:`motion`), run on a machine whose default-fitted
values are changed by 10-20 % from the shipped one (:data:`CHANGES`), simulated at a
quarter of the default time step. The 10 Hz rows are kept as the Michigan positions
are: in mm to 3 significant figures, but no finer than 1 um (velocities in mm/s alike);
the 1 kHz rows carry Gaussian noise (2e-6 in on the paper's axis, 0.1 um on the ball
screw) and an encoder's 0.1 um step. The command the servos followed is the logged one
(linear between its rows: at 10 Hz a 100 ms interpolator), so the model can represent
the data and the recovered values can be judged against the truth.

Each case is fitted from the shipped machine by ``identify`` as it runs by default
(``FitStrategy()``) and by today's reference path (``REFERENCE_STRATEGY``: the fit before
issue 23), in the same process; the reference's time for a long record may be estimated
from a shorter one (``--reference-seconds``: the same motion cut to that length, its time
scaled by the length ratio), and is marked so. The table gives wall time, the ratio, the
fitted values against the truth with their 95 % intervals, chi-square per degree of
freedom, and the values' error taken together (its chi-square under the fit's covariance
and the chance of one as large: one value of four outside its 95 % interval may be
chance). The CPU time (of every thread) is printed beside the wall time: on a machine
others load, the wall time of the two threads grows with their load.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import warnings

import numpy as np

from hydroservo.errors import Notice
from hydroservo.model.machine import load_machine
from hydroservo.motion.command import CommandTable
from hydroservo.studies.identify import identify
from hydroservo.studies.identify.fit import REFERENCE_STRATEGY, Z_95, FitStrategy
from hydroservo.studies.identify.measurement import Measurement

MM = 25.4  # mm per in
# the default-fitted values of each machine, changed by 10-20 %
CHANGES = {
    "paper": {"TF": 1.15, "thetaD": 0.88, "JL": 1.18, "B": 0.86},
    "ballscrew": {"mass": 1.16, "k_axial": 0.87, "friction_coulomb": 1.19, "J_motor": 1.12},
}
DESIGN = {"paper": "A", "ballscrew": None}
NOISE_IN = {"paper": 2e-6, "ballscrew": 0.1e-3 / MM}
ENCODER_IN = 0.1e-3 / MM  # the 1 kHz rows' step: 0.1 um
COARSE_FIGURES = 3  # significant figures of the 10 Hz rows, in mm
COARSE_FLOOR_MM = 1e-3  # ... but no finer than 1 um
FINE_STEP_S = 1e-3  # the motion's own rows (its command), s
TRUTH_DT = 5e-5  # the truth simulated at a quarter of the default step


def _trapezoid(distance: float, speed: float, accel: float, step: float) -> np.ndarray:
    """Positions of a move of ``distance`` (in) at ``speed`` (in/s) with ramps of
    ``accel`` (in/s^2), sampled every ``step`` s from 0 to ``distance``."""
    d = abs(distance)
    ramp = min(speed / accel, math.sqrt(d / accel))
    top = accel * ramp
    cruise = max(d - accel * ramp**2, 0.0) / top
    total = 2 * ramp + cruise
    t = np.arange(0.0, total + step, step)
    t = np.minimum(t, total)
    s = np.where(
        t < ramp,
        0.5 * accel * t**2,
        np.where(
            t < ramp + cruise,
            0.5 * accel * ramp**2 + top * (t - ramp),
            d - 0.5 * accel * np.maximum(total - t, 0.0) ** 2,
        ),
    )
    return math.copysign(1.0, distance) * s


def motion(duration: float = 100.0, step: float = FINE_STEP_S) -> CommandTable:
    """A realistic test motion of ``duration`` s, sampled every ``step`` s: a still start,
    then, repeated, moves of each axis at several feeds with settles, slow reversals of
    0.05 in, a chirp (each axis a swept sine of 0.005 in, 0.5 to 8 Hz over 10 s) and a
    circle of 0.2 in at 40 in/min; cut to ``duration``."""
    xs, ys = [np.zeros(int(1.0 / step))], [np.zeros(int(1.0 / step))]  # a still second
    x = y = 0.0

    def hold(seconds):
        n = round(seconds / step)
        xs.append(np.full(n, x))
        ys.append(np.full(n, y))

    def move(axis, to, feed_in_min, accel=4.0):
        nonlocal x, y
        here = x if axis == "x" else y
        p = here + _trapezoid(to - here, feed_in_min / 60.0, accel, step)
        other = np.full(p.size, y if axis == "x" else x)
        xs.append(p if axis == "x" else other)
        ys.append(other if axis == "x" else p)
        if axis == "x":
            x = to
        else:
            y = to
        hold(0.3)

    total = 1.0
    rounds = 0
    while total < duration + 1.0:
        for axis, to, feed in (("x", 0.3, 40), ("y", -0.2, 30), ("x", -0.1, 60), ("y", 0.1, 20)):
            move(axis, to, feed)
        for axis in ("x", "y"):
            for to in (0.05, -0.05, 0.05, 0.0):
                move(axis, (x if axis == "x" else y) * 0 + to, 6, accel=1.0)
        t = np.arange(0.0, 10.0, step)
        f0, f1 = 0.5, 8.0
        phase = 2 * math.pi * (f0 * t + 0.5 * (f1 - f0) / 10.0 * t**2)
        fade = np.minimum(1.0, np.minimum(t, 10.0 - t) / 0.5)  # in and out over 0.5 s
        xs.append(x + 0.005 * fade * np.sin(phase))
        ys.append(y + 0.005 * fade * np.sin(phase + 0.5 * math.pi) - 0.005 * fade)
        hold(0.3)
        radius, speed = 0.2, 40.0 / 60.0
        t = np.arange(0.0, 2 * math.pi * radius / speed, step)
        angle = speed * t / radius
        xs.append(x + radius * (1 - np.cos(angle)))
        ys.append(y + radius * np.sin(angle))
        hold(0.5)
        total = sum(a.size for a in xs) * step
        rounds += 1
    xc, yc = np.concatenate(xs), np.concatenate(ys)
    n = round(duration / step) + 1
    t = step * np.arange(n)
    return CommandTable(t, xc[:n], yc[:n])


def truth_machine(name: str):
    """The shipped machine with its default-fitted values changed (``CHANGES``)."""
    shipped = load_machine(name)
    if shipped.drive:
        plant = shipped.x.plant
        return shipped.replace(**{k: getattr(plant, k) * f for k, f in CHANGES[name].items()})
    return shipped.replace(**{k: getattr(shipped.x, k) * f for k, f in CHANGES[name].items()})


def _coarse_mm(values_in: np.ndarray) -> np.ndarray:
    """Values in in, kept as a Michigan row keeps them: in mm to 3 significant figures,
    no finer than 1 um."""
    mm = values_in * MM
    with np.errstate(divide="ignore"):
        exponent = np.floor(np.log10(np.abs(mm)))
    step = np.where(np.isfinite(exponent), 10.0 ** (exponent - COARSE_FIGURES + 1), 0.0)
    step = np.maximum(step, COARSE_FLOOR_MM)
    return np.round(mm / step) * step


def measurement(name: str, rate_hz: float, duration: float = 100.0, seed: int = 1):
    """One case's measurement: the motion's command logged at ``rate_hz`` and the truth's
    slides simulated following it, kept as that rate's logger keeps them (in mm: at
    10 Hz to 3 significant figures, at 1 kHz noisy on a 0.1 um grid).

    Returns
    -------
    Measurement, Machine
        The record and the truth it was made on.
    """
    from hydroservo.io.quantisation import detect_resolution
    from hydroservo.model.axes import as_drive_design
    from hydroservo.model.design import as_design
    from hydroservo.studies.identify.drive_model import DriveExperiment
    from hydroservo.studies.identify.model import Experiment

    truth = truth_machine(name)
    fine = motion(duration)
    every = max(1, round(1.0 / (rate_hz * FINE_STEP_S)))
    t, xc, yc = fine.t[::every], fine.xc[::every], fine.yc[::every]
    coarse = rate_hz < 100
    names = ("x", "y", "vx", "vy") if coarse else ("x", "y")
    placeholder = {n: (xc if n == "x" else yc if n == "y" else 0 * t) for n in names}
    rows = np.arange(t.size) + 2
    logged = Measurement(f"{name}-{rate_hz:g}Hz", t, xc, yc, placeholder, rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        if truth.drive:
            experiment = DriveExperiment(logged, as_drive_design(truth), dt=TRUTH_DT)
        else:
            experiment = Experiment(logged, as_design(DESIGN[name]), dt=TRUTH_DT)
        simulated, status = experiment.simulate(truth)
    if status != "time limit reached":
        raise RuntimeError(f"{name} at {rate_hz:g} Hz: the truth's run {status}")
    rng = np.random.default_rng(seed)
    columns = [t, xc * MM, yc * MM]
    for n in names:
        v = simulated[n]
        if coarse:
            columns.append(_coarse_mm(v))
        else:
            noisy = (v + rng.normal(0.0, NOISE_IN[name], v.size)) * MM
            step = ENCODER_IN * MM
            columns.append(np.round(noisy / step) * step)
    # as read from such a file: each signal's grid found in its own unit (mm); the
    # reader's spike check is left out (a 10 Hz record's moves are its "spikes")
    signals = {n: v / MM for n, v in zip(names, columns[3:])}
    resolution = {n: detect_resolution(v, 1.0 / MM) for n, v in zip(names, columns[3:])}
    return Measurement(logged.source, t, xc, yc, signals, rows, resolution=resolution), truth


def _truth_value(truth, key: str) -> float:
    return float(getattr(truth.x.plant if truth.drive else truth.x, key))


def fit_case(name: str, rate_hz: float, duration: float, strategy: FitStrategy) -> dict:
    """One fit of a case: wall time, the values against the truth."""
    m, truth = measurement(name, rate_hz, duration)
    started, cpu = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        result = identify([m], design=DESIGN[name], machine=name, strategy=strategy)
    wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    values = {}
    for p in result.parameters:
        true = _truth_value(truth, p.name.partition(".")[0])
        lo, hi = p.ci95
        values[p.name] = {
            "value": p.value,
            "truth": true,
            "error_pct": 100 * (p.value / true - 1),
            "ci95": [lo, hi],
            "covered": bool(lo <= true <= hi),
        }
    joint_chi2, joint_p = _joint_error(result, truth)
    return {
        "case": f"{name} {rate_hz:g} Hz",
        "seconds_of_data": duration,
        "samples": int(m.t.size),
        "wall_s": wall,
        "cpu_s": cpu,
        "evaluations": result.fit_info["cost_evaluations"],
        "dt_s": result.fit_info["dt_s"],
        "chi2_per_dof": result.s2,
        "values": values,
        "joint_chi2": joint_chi2,
        "joint_p": joint_p,
    }


def _joint_error(result, truth) -> tuple[float, float]:
    """The fitted values' error from the truth taken together: its chi-square under the
    fit's covariance (of the logarithms: the Jacobian intervals' standard deviations and
    the correlation), and the chance of one as large (degrees of freedom: the values)."""
    from scipy.stats import chi2

    error, sd = [], []
    for p in result.parameters:
        error.append(math.log(p.value / _truth_value(truth, p.name.partition(".")[0])))
        lo, hi = p.jacobian_ci95
        sd.append(math.log(hi / lo) / (2 * Z_95))
    error, sd = np.array(error), np.array(sd)
    cov = np.asarray(result.correlation) * np.outer(sd, sd)
    value = float(error @ np.linalg.solve(cov, error))
    return value, float(chi2.sf(value, error.size))


def _warm_up() -> None:
    """Load both kernels (a short fit of each machine), so no case pays their compiling."""
    for name in ("paper", "ballscrew"):
        fit_case(name, 1000, 2.0, FitStrategy())


def run(
    cases: list[tuple[str, float]],
    seconds: float = 100.0,
    reference_seconds: float | None = 10.0,
) -> list[dict]:
    """Each case fitted by the default strategy and by the reference (on a record of
    ``reference_seconds`` scaled to ``seconds``, or the whole record if None; no
    reference if ``reference_seconds`` is 0)."""
    _warm_up()
    rows = []
    for name, rate in cases:
        row = fit_case(name, rate, seconds, FitStrategy())
        if reference_seconds != 0:
            length = seconds if reference_seconds is None else min(reference_seconds, seconds)
            ref = fit_case(name, rate, length, REFERENCE_STRATEGY)
            row["reference"] = {
                **ref,
                "wall_s_scaled": ref["wall_s"] * seconds / length,
                "estimated": length < seconds,
            }
            row["speed_up"] = row["reference"]["wall_s_scaled"] / row["wall_s"]
        rows.append(row)
        print(_line(row), flush=True)
    return rows


def _estimated(ref: dict) -> str:
    return f" (est. from {ref['seconds_of_data']:g} s)" if ref["estimated"] else ""


def _line(row: dict) -> str:
    ref = row.get("reference")
    reference = (
        ""
        if ref is None
        else (f"  reference {ref['wall_s_scaled']:7.1f} s{_estimated(ref)}  x{row['speed_up']:.1f}")
    )
    values = ", ".join(
        f"{k} {v['error_pct']:+.2f} % {'in' if v['covered'] else 'OUT of'} CI"
        for k, v in row["values"].items()
    )
    return (
        f"{row['case']:16s} {row['samples']:7d} rows  {row['wall_s']:6.1f} s "
        f"(cpu {row['cpu_s']:.0f} s) "
        f"({row['evaluations']} evaluations, dt {row['dt_s']:g} s){reference}\n"
        f"{'':16s} chi2/dof {row['chi2_per_dof']:.3g}; {values}; the values' joint error "
        f"chi-square {row['joint_chi2']:.3g} (p = {row['joint_p']:.2g})"
    )


def figures() -> dict[str, float]:
    """The identify guide's table (docs/figures.toml ``identify_long``): per case
    (``paper_10``, ``paper_1000``, ``ballscrew_10``, ``ballscrew_1000``) the fit's wall
    and CPU time (s), the reference's wall time scaled from 10 s (s), the simulations,
    the time step (ms), the largest error of a fitted value over its 95 % interval's
    half-width on that side (under 1: within it) and the chance of the values' joint
    error (:func:`_joint_error`); and the load average while they ran."""
    out = {}
    cases = [(name, rate) for name in ("paper", "ballscrew") for rate in (10, 1000)]
    for row, (name, rate) in zip(run(cases), cases):
        key = f"{name}_{rate}"
        worst = 0.0
        for v in row["values"].values():
            lo, hi = v["ci95"]
            half = (hi - v["value"]) if v["truth"] >= v["value"] else (v["value"] - lo)
            worst = max(worst, abs(v["truth"] - v["value"]) / half)
        out.update(
            {
                f"{key}.wall_s": row["wall_s"],
                f"{key}.cpu_s": row["cpu_s"],
                f"{key}.reference_s": row["reference"]["wall_s_scaled"],
                f"{key}.simulations": row["evaluations"],
                f"{key}.dt_ms": 1e3 * row["dt_s"],
                f"{key}.worst_of_interval": worst,
                f"{key}.joint_p": row["joint_p"],
            }
        )
    out["load"] = os.getloadavg()[0]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=100.0)
    parser.add_argument(
        "--cases",
        nargs="+",
        default=["paper:10", "paper:1000", "ballscrew:10", "ballscrew:1000"],
        help="MACHINE:RATE_HZ",
    )
    parser.add_argument(
        "--reference-seconds",
        type=float,
        default=10.0,
        help="record length the reference path is timed on (scaled); 0: no reference",
    )
    parser.add_argument("--full-reference", action="store_true", help="time it on the whole")
    parser.add_argument("--json", help="write the rows to this file")
    args = parser.parse_args()
    cases = [(c.split(":")[0], float(c.split(":")[1])) for c in args.cases]
    rows = run(cases, args.seconds, None if args.full_reference else args.reference_seconds)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
