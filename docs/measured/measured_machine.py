"""Figures of the measured-machine guide (docs/guides/measured-machine.md): the shipped
Michigan mill record read through its column map (what was read), the ball screw's
position-loop gain fitted to its first layer, and its default fit, which fits the gain
too.

``python docs/measured/measured_machine.py`` prints them.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from hydroservo.errors import Notice
from hydroservo.io.column_map import column_map, shipped_measurement
from hydroservo.io.time_column import Selection
from hydroservo.studies.identify.measurement import Reading, load_measurement

NAME = "michigan_mill_01"
WINDOW = (3.0, 35.0)  # s: layer 1, up and down
MACHINE = "ballscrew"
FIT = ("Kv",)
MM_PER_IN = 25.4
NIL_IN = 1e-6  # a residual below this (in, 25 nm: far below the 0.1 mm step) is nil


def _read(window=None):
    reading = Reading(columns=column_map("michigan_mill"), selection=Selection(window=window))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return load_measurement(shipped_measurement(NAME), reading=reading)


def michigan_read() -> dict[str, float]:
    """What ``identify --data michigan_mill_01`` reads: rows, rate, span, resolution (mm)
    of the whole record and of the window 3:35 s."""
    whole, layer = _read().summary(), _read(WINDOW).summary()
    return {
        "rows": whole["rows"],
        "rate_hz": whole["rate_hz"],
        "span_s": whole["span_s"],
        "layer.rows": layer["rows"],
        "layer.span_s": layer["span_s"],
        "x.step_mm": layer["resolution"]["x"]["step"],
        "y.step_mm": layer["resolution"]["y"]["step"],
        "y.coarsest_mm": layer["resolution"]["y"]["coarsest_step"],
        "y.figures": layer["resolution"]["y"]["significant_figures"],
    }


def michigan_fit() -> dict[str, float]:
    """``identify --data michigan_mill_01 --columns michigan_mill --window 3:35 --machine
    ballscrew --fit Kv --global-evaluations 0``: Kv, its interval, the lag 1/Kv, per axis
    the following lag from the data and the identified machine's (ms, +- their 95 %), the
    residual RMS (mm) beside the noise floor and the rounding's q/sqrt(12) (mm), the
    simulations and the time the fit took."""
    from hydroservo.studies.identify import identify
    from hydroservo.studies.identify.lag import Z_95

    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        record = _read(WINDOW)
        result = identify([record], machine=MACHINE, fit_names=FIT, global_evaluations=0)
    kv = result["Kv"]
    info = result.experiments[0]
    rms = info["residual_rms"]
    lags = {}
    for axis in ("x", "y"):
        lag = info["following_lag"][axis]
        lags[f"{axis}.lag_ms"] = 1e3 * lag["data"]["lag_s"]
        lags[f"{axis}.lag_pm_ms"] = 1e3 * Z_95 * lag["data"]["sd_s"]
        lags[f"{axis}.model_lag_ms"] = 1e3 * lag["model"]["lag_s"]
        lags[f"{axis}.model_lag_pm_ms"] = 1e3 * Z_95 * lag["model"]["sd_s"]
        lags[f"{axis}.floor_mm"] = info["noise_floor"][axis] * MM_PER_IN
        lags[f"{axis}.rounding_mm"] = info["rounding_floor"][axis] * MM_PER_IN
        lags[f"{axis}.over_floor"] = info["residual_over_noise_floor"][axis]
        # rows whose rounded position is their rounded command, and whose residual is nil
        signal = result.curves[0]["signals"][axis]
        command = record.xc if axis == "x" else record.yc
        lags[f"{axis}.equal_pct"] = 100 * np.mean(record.signals[axis] == command)
        residual = np.asarray(signal["identified"]) - np.asarray(signal["measured"])
        lags[f"{axis}.nil_pct"] = 100 * np.mean(np.abs(residual) < NIL_IN)
    return {
        "Kv.start": kv.start,
        "Kv": kv.value,
        "Kv.low": kv.ci95[0],
        "Kv.high": kv.ci95[1],
        "lag_ms": 1e3 / kv.value,
        "x.rms_mm": rms["x"] * MM_PER_IN,
        "y.rms_mm": rms["y"] * MM_PER_IN,
        **lags,
        "simulations": result.fit_info["cost_evaluations"],
        "fit_seconds": result.fit_info["elapsed_s"],
        "total_seconds": time.perf_counter() - started,
    }


def _default_fit(fit_names=None):
    from hydroservo.studies.identify import identify

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return identify([_read(WINDOW)], machine=MACHINE, fit_names=fit_names)


def michigan_default() -> dict[str, float]:
    """The same command without ``--fit``: per axis the record's lag (ms, +- 95 %) beside
    the starting machine's, which fits Kv too; mass and k_axial's correlation, the
    simulations and time of the fit, Kv and the friction over the shipped one; and the
    plant alone (``--fit mass,k_axial,friction_coulomb,J_motor``): its simulations and
    time, stopped at its budget."""
    from hydroservo.studies.identify.lag import Z_95

    result = _default_fit()
    lags = {}
    for lag in result.fit_info["start_lags"]:
        lags[f"{lag['axis']}.lag_ms"] = 1e3 * lag["data_lag_s"]
        lags[f"{lag['axis']}.lag_pm_ms"] = 1e3 * Z_95 * lag["data_sd_s"]
        lags[f"{lag['axis']}.machine_lag_ms"] = 1e3 * lag["machine_lag_s"]
    names = [p.name for p in result.parameters]
    friction = result["friction_coulomb"]
    plant = _default_fit(names[:-1])
    return {
        **lags,
        "correlation": result.correlation[names.index("mass"), names.index("k_axial")],
        "simulations": result.fit_info["cost_evaluations"],
        "fit_seconds": result.fit_info["elapsed_s"],
        "Kv": result["Kv"].value,
        "friction_factor": friction.value / friction.start,
        "plant.simulations": plant.fit_info["cost_evaluations"],
        "plant.fit_seconds": plant.fit_info["elapsed_s"],
    }


if __name__ == "__main__":
    for figures in (michigan_read(), michigan_fit(), michigan_default()):
        for name, value in figures.items():
            print(f"{name:16s} {value:.6g}")
