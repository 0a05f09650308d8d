"""What a circular test's data can resolve, and the rule its report prints figures by.

Two resolutions limit the analysis:

- in angle, the spacing of the samples (:attr:`CircleRun.spacing_deg`, the largest step
  between successive samples). Coarse data are analysed as they are: the spacing sets the
  narrowest reversal spike that can be resolved (``RESOLVED_SAMPLES`` samples; a narrower
  one is reported as not resolved, its height a lower bound) and the shortest cyclic-error
  pitch looked for (:func:`~hydroservo.studies.circle.diagnostics.shortest_pitch`);
- radially, the reading's step (:attr:`CircleRun.radial_resolution_in`): the step of the
  values as the file writes them (:func:`decimal_quantum`), or the floating-point round-off
  of simulated positions (``runs.ROUND_OFF`` R). A figure whose radial size is below it is zero as
  far as the data can tell, and prints as 0 (:func:`figure_text`); the JSON keeps the
  values and states the resolution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hydroservo.studies.circle.diagnostics import PITCH_SCAN, shortest_pitch
from hydroservo.studies.circle.reversals import RESOLVED_SAMPLES
from hydroservo.studies.circle.runs import GRID_STEP_DEG, ROUND_OFF, CircleRun

__all__ = ["decimal_quantum", "data_resolution", "figure_text"]

MAX_PLACES = 15  # decimal places looked at (beyond them a value is a float's, not a step)


def decimal_quantum(values) -> float:
    """The step of values as a file writes them: 10^-d, d the median over the values (the
    higher of two middle ones) of the decimal places each needs (``2.5`` one, ``0.0125``
    four, ``3`` none; at most ``MAX_PLACES``). In the values' own units."""
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 10.0**-MAX_PLACES
    places = np.full(v.shape, MAX_PLACES)
    settled = np.zeros(v.shape, dtype=bool)
    for d in range(MAX_PLACES + 1):
        scaled = v * 10.0**d
        exact = np.abs(scaled - np.round(scaled)) <= 8 * np.finfo(float).eps * scaled + 1e-300
        places[exact & ~settled] = d
        settled |= exact
    return 10.0 ** -float(np.percentile(places, 50, method="higher"))


def data_resolution(runs: Sequence[CircleRun], feed_in_per_min: float) -> dict:
    """The resolutions of the runs (the coarser of them) and what they limit.

    Returns
    -------
    dict
        ``spacing_deg`` (angular), ``radial_in`` (radial); the smallest figures the data
        resolve: ``spike_width_deg``, ``cyclic_pitch_in`` (the shortest pitch looked for),
        ``squareness_urad``, ``scale_mismatch_ppm``, ``servo_mismatch_ms`` (their radial
        size R e/2, R s/2, R w tau/2 at the radial resolution); and ``method``.
    """
    radius = runs[0].radius_in
    spacing = max(run.spacing_deg for run in runs)
    radial = max(run.radial_resolution_in for run in runs)
    omega = feed_in_per_min / 60.0 / radius
    shortest = shortest_pitch(radius, spacing)
    where = (
        "the reading's step as the files write it"
        if any(r.resolution_in is not None for r in runs)
        else f"floating-point round-off of simulated positions, {ROUND_OFF:g} R"
    )
    return {
        "spacing_deg": spacing,
        "radial_in": radial,
        "spike_width_deg": RESOLVED_SAMPLES * max(spacing, GRID_STEP_DEG),
        "cyclic_pitch_in": shortest if shortest < PITCH_SCAN[1] * radius else math.nan,
        "squareness_urad": 2e6 * radial / radius,
        "scale_mismatch_ppm": 2e6 * radial / radius,
        "servo_mismatch_ms": 2e3 * radial / (radius * omega),
        "method": (
            f"angular: the largest step in polar angle between samples; radial: {where}. "
            f"A spike narrower than {RESOLVED_SAMPLES} samples (or grid steps of "
            f"{GRID_STEP_DEG:g} deg) is not resolved; no cyclic pitch below cyclic_pitch_in "
            "is looked for; the printed report shows a figure whose radial size is below "
            "radial_in as 0"
        ),
    }


def figure_text(value: float, smallest: float, scale: float = 1.0, spec: str = ".4g") -> str:
    """A figure as the report prints it: ``-`` for none (NaN), ``0`` below the data's
    resolution ``smallest`` (in the value's units), else ``value * scale`` by ``spec``."""
    if not math.isfinite(value):
        return "-"
    if abs(value) < smallest or value == 0:
        return "0"
    return format(value * scale, spec)
