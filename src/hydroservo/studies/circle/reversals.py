"""The axis reversals of a circular test: the step and the spike at each, separated.

Where an axis reverses (x at 0 and 180 deg, y at 90 and 270 deg) a ballbar plot shows two
different things, which ballbar software reports apart:

- a **step**: the radius shifts at the reversal and stays shifted until the axis reverses
  again (backlash, lateral play: lost motion of the reversing axis);
- a **spike**: a transient that rises after the reversal and decays (stick-slip, a
  quadrant glitch: the slide sticks, then catches up).

Both are fitted together, by linear least squares, over a window along the travel
(``BEFORE_DEG`` before the reversal to ``AFTER_DEG`` after it), on the radial deviation
less the diagnostics' fit of everything else (the other axis's step included; that fit
leaves the ``SPIKE_SEARCH_DEG`` after each reversal out, :func:`spike_zones`)::

    dr(u) = a |l| + c u + H(u) s |l| + H(u) sum_k p_k exp(-u/tau_k) + noise

with u the travel since the reversal (deg), H the unit step, l the lever of the reversing
axis (cos theta for x, sin theta for y: the radial share of its motion), ``a`` and ``c`` a
local baseline, ``s`` the step and the decaying shapes (``DECAYS_DEG``, those at least the
data's angular spacing) the spike. The reversal is placed where the fit is best, within
``SHIFT_DEG`` of its nominal angle (a servo's lag, or ``t,dr`` data placed in angle at the
nominal feed, move it). A pure step then gives no spike and a pure spike no step.

The spike's height is read off the data, not the fitted shapes (any shape is measured as
it is): the largest deviation from the fitted baseline and step within
``SPIKE_SEARCH_DEG`` after the reversal; its width is the span around it above half the
height. A spike whose width is less than ``RESOLVED_SAMPLES`` samples of the data cannot be
resolved: its height is then at least the value given (``resolved`` False).
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.studies.circle.runs import GRID_STEP_DEG, CircleRun

__all__ = [
    "REVERSAL_ANGLES_DEG",
    "REVERSAL_METHOD",
    "reversal_spikes",
    "spike_signature",
    "spike_zones",
]

REVERSAL_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
BEFORE_DEG = 45.0  # the fit's window along the travel, from the reversal
AFTER_DEG = 80.0  # (the next reversal, of the other axis, is 90 deg on)
SPIKE_SEARCH_DEG = 30.0
DECAYS_DEG = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
SHIFT_DEG = 2.0
SHIFT_STEP_DEG = 0.1
RESOLVED_SAMPLES = 3
SPIKE_NOISE = 5.0  # a spike within this many of the fit's residual rms has no width

REVERSAL_METHOD = (
    "at each axis reversal, one linear least-squares fit over "
    f"{BEFORE_DEG:g} deg before to {AFTER_DEG:g} deg after it (along the travel) of the radial "
    "deviation less the diagnostics' fit of everything else: a local baseline, a step that "
    "persists (step_in: backlash or lateral play as the ballbar sees it, > 0 outward) and "
    f"decaying shapes e^(-u/tau), tau {DECAYS_DEG[0]:g}..{DECAYS_DEG[-1]:g} deg (the spike: "
    "stick-slip, a quadrant glitch); the reversal placed where the fit is best within "
    f"{SHIFT_DEG:g} deg (step_at_deg). height_in is the largest deviation of the data from "
    f"the baseline and step within {SPIKE_SEARCH_DEG:g} deg after the reversal (> 0 outward), "
    "width_deg its span above half the height, noise_in the fit's residual rms; a spike "
    f"narrower than {RESOLVED_SAMPLES} samples is not resolved (resolved false: its height is "
    "at least the value given)"
)


def decays(spacing_deg: float) -> list[float]:
    """The spike's shapes' decays (deg) data of this spacing can tell apart: those of
    ``DECAYS_DEG`` at least the spacing (and the grid's step)."""
    return [tau for tau in DECAYS_DEG if tau >= max(spacing_deg, GRID_STEP_DEG)]


def spike_zones(run: CircleRun, angles: np.ndarray) -> np.ndarray:
    """Where a spike may be (a mask of ``angles``, rad): the ``SPIKE_SEARCH_DEG`` of travel
    after each reversal of ``run``. The diagnostics' fit leaves them out, so that a spike's
    tail does not pass for an ellipse, a cyclic error or a step."""
    inside = np.zeros(np.shape(angles), dtype=bool)
    for reversal in REVERSAL_ANGLES_DEG:
        u = np.mod(run.turn * (np.degrees(angles) - reversal), 360.0)
        inside |= (u > 0) & (u <= SPIKE_SEARCH_DEG)
    return inside


def _local_samples(run: CircleRun, baseline):
    """The polar angles (rad), radial deviation less the baseline (in) and the angular
    spacing (deg) the reversals are fitted on: the 0.1 deg grid, or the samples themselves
    when they are further apart than that."""
    if run.spacing_deg <= GRID_STEP_DEG:
        angles, dr = run.on_grid(GRID_STEP_DEG)
        if baseline is not None:
            dr = dr - baseline
        return angles, dr, GRID_STEP_DEG
    dr = run.dr_in
    if baseline is not None:
        grid = np.radians(np.arange(0.0, 360.0, GRID_STEP_DEG))
        phase = np.mod(run.theta, 2 * math.pi)
        dr = dr - np.interp(phase, grid, baseline, period=2 * math.pi)
    return run.theta, dr, run.spacing_deg


def _fit_at_shift(travel, lever, values, shift, shapes):
    """Least squares of the window's model with the reversal at ``shift`` (deg): the
    coefficients, the residual variance, the baseline-and-step part of the model at
    every sample of the window and its spike part (the decaying shapes)."""
    u = travel - shift
    after = u > 0
    columns = [lever, travel / 90.0, after * lever]
    columns += [np.where(after, np.exp(-np.maximum(u, 0.0) / tau), 0.0) for tau in shapes]
    a = np.column_stack(columns)
    gram = a.T @ a
    norm = np.sqrt(np.diag(gram))
    norm[norm == 0] = 1.0
    scaled, *_ = np.linalg.lstsq(gram / np.outer(norm, norm), a.T @ values / norm, rcond=None)
    coef = scaled / norm
    residual = values - a @ coef
    variance = float(residual @ residual) / max(values.size - a.shape[1], 1)
    return coef, variance, a[:, :3] @ coef[:3], a[:, 3:] @ coef[3:]


def _best_shift(travel, lever, values, shapes, spacing):
    """The reversal's place (deg from nominal) where the model fits best: a scan of
    ``SHIFT_DEG`` (at least one spacing) either side in 0.5 deg, then in
    ``SHIFT_STEP_DEG`` round the best; ties go to the nominal angle."""
    reach = max(SHIFT_DEG, spacing)

    def best_of(shifts, found=None):
        for shift in sorted(shifts, key=abs):
            fit = _fit_at_shift(travel, lever, values, float(shift), shapes)
            if found is None or fit[1] < found[1][1] * (1 - 1e-9):
                found = (float(shift), fit)
        return found

    coarse = best_of(np.arange(-reach, reach + 1e-9, 0.5))
    fine = coarse[0] + np.arange(-0.4, 0.4 + 1e-9, SHIFT_STEP_DEG)
    return best_of(fine[np.abs(fine) <= reach + 1e-9], coarse)


def _one_reversal(run, angles, dr, spacing, reversal, shapes_out=None):
    """The step and spike at one reversal; with ``shapes_out`` (a list), the window's
    travel (deg) and the fitted spike there (in, zero for no spike) are appended to it."""
    axis = "x" if reversal in (0.0, 180.0) else "y"
    travel = np.mod(run.turn * (np.degrees(angles) - reversal) + 180.0, 360.0) - 180.0
    # the window, without the samples within half a spacing of the nominal reversal (one
    # may be caught mid-step)
    window = (travel >= -BEFORE_DEG) & (travel < AFTER_DEG) & (np.abs(travel) >= 0.5 * spacing)
    order = np.argsort(travel[window], kind="stable")
    travel, values = travel[window][order], dr[window][order]
    theta = np.radians(reversal + run.turn * travel)
    lever = np.abs(np.cos(theta) if axis == "x" else np.sin(theta))
    shapes = decays(spacing)
    found = {"angle_deg": reversal, "axis": axis, "direction": run.direction}
    if travel.size < len(shapes) + 8 or (travel < -spacing).sum() < 3:
        return {
            **found,
            "step_in": math.nan,
            "step_at_deg": reversal,
            "height_in": math.nan,
            "width_deg": math.nan,
            "at_deg": reversal,
            "noise_in": math.nan,
            "resolved": False,
        }
    shift, (coef, variance, base, spike) = _best_shift(travel, lever, values, shapes, spacing)
    noise = math.sqrt(variance)
    excess = values - base
    u = travel - shift
    near = np.flatnonzero((u > 0) & (u <= SPIKE_SEARCH_DEG))
    k = near[int(np.argmax(np.abs(excess[near])))]
    height = float(excess[k])
    width = 0.0
    # a spike to measure: above the noise, the reading's step and what the first-order
    # model leaves out (the cross term of the two slides' errors, up to 2 dr^2 / R)
    second_order = 2 * float(np.max(np.abs(run.dr_in))) ** 2 / run.radius_in
    if abs(height) > max(SPIKE_NOISE * noise, run.radial_resolution_in, second_order):
        above = np.abs(excess) >= 0.5 * abs(height)
        lo = hi = k
        while lo > 0 and above[lo - 1]:
            lo -= 1
        while hi < above.size - 1 and above[hi + 1]:
            hi += 1
        width = float(travel[hi] - travel[lo] + spacing)
    if shapes_out is not None:
        shapes_out.append((reversal, travel, spike if width > 0 else np.zeros_like(spike)))
    return {
        **found,
        "step_in": float(coef[2]),
        "step_at_deg": float((reversal + run.turn * shift) % 360.0),
        "height_in": height,
        "width_deg": width,
        "at_deg": float((reversal + run.turn * travel[k]) % 360.0),
        "noise_in": noise,
        "resolved": bool(width >= (RESOLVED_SAMPLES - 1e-6) * spacing),
    }


def reversal_spikes(run: CircleRun, baselines: dict | None = None) -> list[dict]:
    """The step and the spike at each axis reversal (0, 90, 180, 270 deg) of one run.

    Parameters
    ----------
    run : CircleRun
    baselines : dict, optional
        ``{"x": ..., "y": ...}``: per reversing axis, the diagnostics' fit of this run on
        the 0.1 deg grid without that axis's step (in), taken off first. Without it the
        raw radial deviation is fitted (the local baseline then has to take the rest).

    Returns
    -------
    list of dict
        Per reversal: ``angle_deg``, ``axis`` (the axis that reverses), ``direction``,
        ``step_in`` (the radial step that persists, > 0 outward), ``step_at_deg`` (where
        the fit places the reversal), ``height_in`` (the spike, signed: > 0 outward),
        ``width_deg`` (0 for a spike within the noise, the reading's step or the model's
        second-order terms), ``at_deg`` (where it peaks), ``noise_in`` (the fit's residual rms)
        and ``resolved`` (False: narrower than the data can show). NaN where the data have
        too few samples near the reversal for the fit.
    """
    return _reversals(run, baselines)


def _reversals(run: CircleRun, baselines: dict | None, shapes_out: list | None = None):
    out = []
    for axis in ("x", "y"):
        baseline = None if baselines is None else baselines[axis]
        angles, dr, spacing = _local_samples(run, baseline)
        for reversal in REVERSAL_ANGLES_DEG:
            if (reversal in (0.0, 180.0)) == (axis == "x"):
                out.append(_one_reversal(run, angles, dr, spacing, reversal, shapes_out))
    return sorted(out, key=lambda s: s["angle_deg"])


def spike_signature(run: CircleRun, baselines: dict) -> tuple[list[dict], np.ndarray]:
    """The reversals of one run (:func:`reversal_spikes`) and its spikes as fitted (the
    decaying shapes; zero at a reversal whose spike is within the noise) on the 0.1 deg
    polar-angle grid.

    Parameters
    ----------
    run : CircleRun
    baselines : dict
        ``{"x": ..., "y": ...}`` as for :func:`reversal_spikes`.

    Returns
    -------
    reversals : list of dict
        As :func:`reversal_spikes` gives them.
    signature : ndarray
        The radial deviation the spikes add (in, > 0 outward) at the grid's angles
        ``0 .. 360 - 0.1`` deg.
    """
    found: list = []
    reversals = _reversals(run, baselines, found)
    grid = np.radians(np.arange(0.0, 360.0, GRID_STEP_DEG))
    out = np.zeros_like(grid)
    for at, travel, spike in found:
        along = np.mod(run.turn * (np.degrees(grid) - at) + 180.0, 360.0) - 180.0
        inside = (along >= travel[0]) & (along <= travel[-1])
        out[inside] += np.interp(along[inside], travel, spike)
    return reversals, out
