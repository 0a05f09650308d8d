"""Figures of the measured-machine guide (docs/guides/measured-machine.md): the shipped
Michigan mill record read through its column map (what was read), and the ball screw's
position-loop gain fitted to its first layer.

``python docs/measured/measured_machine.py`` prints both.
"""

from __future__ import annotations

import time
import warnings

from hydroservo.errors import Notice
from hydroservo.io.column_map import column_map, shipped_measurement
from hydroservo.io.time_column import Selection
from hydroservo.studies.identify.measurement import Reading, load_measurement

NAME = "michigan_mill_01"
WINDOW = (3.0, 35.0)  # s: layer 1, up and down
MACHINE = "ballscrew"
FIT = ("Kv",)
MM_PER_IN = 25.4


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
    """``identify --data michigan_mill_01 --window 3:35 --machine ballscrew --fit Kv
    --global-evaluations 0``: Kv, its interval, the lag 1/Kv, the residual RMS (mm) beside
    the resolution, the simulations and the time the fit took."""
    from hydroservo.studies.identify import identify

    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = identify([_read(WINDOW)], machine=MACHINE, fit_names=FIT, global_evaluations=0)
    kv = result["Kv"]
    rms = result.experiments[0]["residual_rms"]
    return {
        "Kv.start": kv.start,
        "Kv": kv.value,
        "Kv.low": kv.ci95[0],
        "Kv.high": kv.ci95[1],
        "lag_ms": 1e3 / kv.value,
        "x.rms_mm": rms["x"] * MM_PER_IN,
        "y.rms_mm": rms["y"] * MM_PER_IN,
        "simulations": result.fit_info["cost_evaluations"],
        "fit_seconds": result.fit_info["elapsed_s"],
        "total_seconds": time.perf_counter() - started,
    }


if __name__ == "__main__":
    for figures in (michigan_read(), michigan_fit()):
        for name, value in figures.items():
            print(f"{name:16s} {value:.6g}")
