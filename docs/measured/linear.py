"""Figures of the linear analysis and of the responses (README "Linear analysis and
responses"): ``hydroservo margins --design A --hz`` and ``hydroservo response``."""

from __future__ import annotations

import math

import numpy as np

import hydroservo as hs
from hydroservo.studies.response import ramp_response, sine_sweep, step_response

HZ = 1 / (2 * math.pi)


def margins() -> dict[str, float]:
    """Design A's loops on the paper machine (rigid shaft): margins, crossovers (Hz),
    bandwidth (Hz), Kv, following error at 24 in/min (mil), disk margins; design B's
    velocity-loop resonance peak."""
    a = hs.margins("A", compare=True)
    out: dict[str, float] = {}
    for loop in ("position", "velocity"):
        m, c = a.loop("x", loop), a.closed_loop("x", loop)
        out[f"{loop}.gm_db"] = m.gain_margin_db
        out[f"{loop}.gm_hz"] = m.phase_crossover * HZ
        out[f"{loop}.pm_deg"] = m.phase_margin_deg
        out[f"{loop}.pm_hz"] = m.gain_crossover * HZ
        out[f"{loop}.bandwidth_hz"] = c.bandwidth * HZ
        out[f"{loop}.dc_gain"] = c.dc_gain
        out[f"{loop}.kv"] = c.kv
        out[f"{loop}.disk_margin"] = c.disk_margin
        out[f"{loop}.disk_gm_db"] = c.disk_gain_margin_db
        out[f"{loop}.disk_pm_deg"] = c.disk_phase_margin_deg
    out["position.following_mil"] = a.following_error_in("x") * 1e3
    (peak,) = hs.margins("B", compare=True).closed_loop("x", "velocity").resonance_peaks
    out["B.velocity_peak_db"] = peak.gain_db
    out["B.velocity_peak_rad_s"] = peak.frequency
    return out


def responses() -> dict[str, float]:
    """Design A's x axis: the nonlinear axis against its linear model, % departures, on
    the linear limit (``linear``) and the paper machine (``paper``)."""
    out: dict[str, float] = {}
    for machine in ("linear", "paper"):
        step = step_response("A", machine, amplitude=0.01)
        out[f"{machine}.step_pct"] = 100 * step.relative_departure
        out[f"{machine}.step_mil"] = 1e3 * step.departure_in
        metrics = step.metrics()
        out[f"{machine}.rise_ms"] = 1e3 * metrics["nonlinear"]["rise_time_s"]
        out[f"{machine}.linear_rise_ms"] = 1e3 * metrics["linear"]["rise_time_s"]
        ramp = ramp_response("A", machine)
        out[f"{machine}.ramp_pct"] = 100 * ramp.relative_departure
        out[f"{machine}.ramp_lag_mil"] = 1e3 * ramp.metrics()["nonlinear"]["final_lag_in"]
        sweep = sine_sweep("A", machine)
        errors = 100 * sweep.relative_error
        out[f"{machine}.sine_pct"] = float(errors.max())
        out[f"{machine}.sine_first_pct"] = float(errors[0])
        out[f"{machine}.sine_last_pct"] = float(errors[-1])
        out[f"{machine}.sine_first_hz"] = float(sweep.frequencies_hz[0])
        out[f"{machine}.sine_last_hz"] = float(sweep.frequencies_hz[-1])
    fast = sine_sweep("A", "paper", amplitude=0.1, frequencies_hz=[5.0])
    out["paper.flow_limited_residual_pct"] = 100 * float(fast.distortion[0])
    sines, sines_fine = sine_sweep("A", "paper"), sine_sweep("A", "paper", dt=5e-5)
    out["paper.sine_dt4"] = float(np.max(np.abs(sines.nonlinear / sines_fine.nonlinear - 1)))
    return out


def response_convergence() -> dict[str, float]:
    """The paper machine's step departure (%) at dt = 2e-4 s and dt/4."""
    return {
        "dt": 100 * step_response("A", "paper", amplitude=0.01).relative_departure,
        "dt4": 100 * step_response("A", "paper", amplitude=0.01, dt=5e-5).relative_departure,
    }
