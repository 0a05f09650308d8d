"""A circular test's figures and diagnostics from its runs (simulated or measured)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from hydroservo.studies.circle import figures
from hydroservo.studies.circle.diagnostics import diagnose
from hydroservo.studies.circle.resolution import data_resolution
from hydroservo.studies.circle.reversals import REVERSAL_METHOD
from hydroservo.studies.circle.runs import CircleRun

__all__ = ["analyse_runs"]


def analyse_runs(
    runs: Sequence[CircleRun],
    feed_in_per_min: float,
    pitch_in: tuple[float | None, float | None] = (None, None),
    diagnosis: bool = True,
) -> tuple[dict, object]:
    """The figures (inches, keyed as ISO 230-4 / the JSON names them) and the diagnosis.

    Parameters
    ----------
    diagnosis : bool
        False: only the figures that need no fit (no ``reversal_spikes``, no estimates;
        the diagnosis's pitch scan is most of the analysis's time).

    Returns
    -------
    figures : dict
        ``F_max_<dir>``, ``F_min_<dir>``, ``G_<dir>`` per run, ``G_b``, ``H`` (NaN with
        one direction), ``mean_radius_change`` (dict), ``resolution`` (dict: what the data
        resolve, :func:`~hydroservo.studies.circle.resolution.data_resolution`),
        ``reversal_spikes`` (list: the step and the spike at each reversal,
        :mod:`~hydroservo.studies.circle.reversals`) with ``reversal_method``, and the estimates of
        :func:`~hydroservo.studies.circle.diagnostics.diagnose`.
    diagnosis : Diagnosis or None
    """
    by_direction = {run.direction: run for run in runs}
    found = diagnose(runs, feed_in_per_min, pitch_in) if diagnosis else None
    out: dict = {}
    for run in runs:
        d = run.direction
        out[f"F_max_{d}"] = float(run.dr_in.max())
        out[f"F_min_{d}"] = float(run.dr_in.min())
        out[f"G_{d}"] = figures.circular_deviation([run])[0]
    out["G_b"] = figures.circular_deviation(runs)[0]
    both = len(by_direction) == 2
    out["H"] = figures.hysteresis(by_direction["ccw"], by_direction["cw"]) if both else math.nan
    changes = {run.direction: figures.mean_radius_change(run) for run in runs}
    out["mean_radius_change"] = {
        "in": sum(changes.values()) / len(changes),
        **{f"{d}_in": v for d, v in changes.items()},
        "method": "mean distance to each direction's least-squares centre, uniform in "
        "polar angle, minus R; the mean of the directions",
    }
    out["resolution"] = data_resolution(runs, feed_in_per_min)
    if found is None:
        return out, None
    spikes = []
    for run, baselines in zip(runs, found.baselines):
        spikes += figures.reversal_spikes(run, baselines)
    out["reversal_spikes"] = spikes
    out["reversal_method"] = REVERSAL_METHOD
    out.update(found.estimates)
    return out, found
