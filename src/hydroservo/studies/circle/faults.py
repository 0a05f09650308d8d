"""The faults of a circular test, for an acceptance report (issue 24): the diagnosis table,
the ranked contributions and the cross-talk between them.

:func:`fault_analysis` fits the radial deviation of the runs (one or both directions, one
R and feed) with the first-order signature of every fault (:func:`.diagnostics.diagnose`
with ``extended``: the mean radius and the centre of each run, scale mismatch,
squareness, servo mismatch, backlash, lateral play, straightness, cyclic error, on the
0.1 deg grid, the spike zones left out) and the steps and spikes at the reversals apart
(:mod:`.reversals`). It gives:

- the **diagnosis**: per fault its value, unit, 95 % confidence interval (from the least
  squares' covariance, the residual taken as white noise; for the spikes from their spread
  over the reversals), the per-axis values where there are two, the method, what the data
  cannot separate it from, and the test that would;
- the **contributions**: each fault's fitted signature (its radial effect on the grid,
  less what a mean radius and a centre offset take of it: what a plot about its
  least-squares circle shows), its peak to valley (the largest over the runs), that as a
  percentage of the sum over the faults (the shares add to 100 %), and delta G: G_b less
  G_b of the data with that fault's signature taken out (in, both on the grid);
- the **cross-talk**: for each pair (i, j) of the least-squares faults, fault j's fitted
  signature fitted with fault i's columns alone (over the whole grid of every run, both
  less what the mean radius and the centres take): what i's columns take of it is how
  much of j a fit would attribute to i were the two not told apart by the rest of their
  shapes (backlash of one axis, for one, has a sin(2 theta) part that is the servo
  mismatch's). Its peak to valley over the largest contribution's is the share, flagged
  above ``CROSS_TALK``: the joint fit still separates the pair, but its separation rests
  on what the shapes do not share, and a misfit of one moves the other. The spikes are
  fitted apart, in the zones the global fit leaves out, and have none by construction.

Lengths are in inches (as the circle code); ``to_dict`` puts the unit in every key.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io.files import json_ready
from hydroservo.studies.circle.diagnostics import diagnose
from hydroservo.studies.circle.figures import circular_deviation, least_squares_circle
from hydroservo.studies.circle.reversals import REVERSAL_METHOD, spike_signature
from hydroservo.studies.circle.runs import GRID_STEP_DEG, CircleRun

__all__ = ["CROSS_TALK", "FAULTS", "FaultAnalysis", "fault_analysis"]

FAULTS = (
    "backlash",
    "reversal_spikes",
    "lateral_play",
    "cyclic_error",
    "servo_mismatch",
    "squareness",
    "straightness",
    "scale_mismatch",
)
# the least-squares columns of each fault (diagnostics' names; cyclic: those of the fit)
COLUMNS = {
    "backlash": ("backlash_x", "backlash_y"),
    "lateral_play": ("lateral_x", "lateral_y"),
    "cyclic_error": ("cyc_xs", "cyc_xc", "cyc_ys", "cyc_yc"),
    "servo_mismatch": ("mismatch",),
    "squareness": ("squareness",),
    "straightness": ("straight_x", "straight_y"),
    "scale_mismatch": ("scale",),
}
CROSS_TALK = 0.10  # a cross-talk over this share of the largest contribution is flagged
Z95 = 1.959963984540054  # the normal distribution's two-sided 95 % quantile


@dataclass(frozen=True, eq=False)
class FaultAnalysis:
    """The faults of one circular test.

    Attributes
    ----------
    diagnosis : dict
        Fault name (``FAULTS``) -> ``value``, ``unit`` (``in``, ``urad``, ``ppm`` or
        ``ms``), ``ci95`` (the 95 % interval, (low, high), in that unit), ``per_axis``
        (``{"x": {"value", "ci95"}, "y": ...}`` or None; ``value`` is then the axis with
        the larger magnitude), ``method``, ``cannot_separate`` (text) and
        ``separating_test`` (text, or None when no further test would).
    contributions : dict
        Fault name -> ``percent``, ``peak_to_valley_in``, ``delta_G_in``; ordered by
        percent, largest first.
    cross_talk : list of dict
        Per ordered pair of the least-squares faults: ``fault`` (i), ``takes_from`` (j),
        ``share`` (the peak to valley of what i's columns take of j's signature, over the
        largest contribution's) and ``flagged`` (share > ``CROSS_TALK``); largest first.
    signatures : dict
        Fault name -> per run, its fitted radial effect on the grid, in.
    angles : ndarray
        The polar-angle grid, rad.
    directions : tuple of str
    radius_in, feed_in_per_min : float
    G_b_in : float
        G_b of the data, in.
    """

    diagnosis: dict
    contributions: dict
    cross_talk: list
    signatures: dict
    angles: np.ndarray
    directions: tuple
    radius_in: float
    feed_in_per_min: float
    G_b_in: float

    def __repr__(self) -> str:
        ranked = ", ".join(f"{k} {v['percent']:.0f} %" for k, v in self.contributions.items())
        return f"FaultAnalysis(G_b={self.G_b_in * 25.4e3:.3g} um: {ranked})"

    @property
    def flagged(self) -> list[dict]:
        """The cross-talk pairs over ``CROSS_TALK``."""
        return [pair for pair in self.cross_talk if pair["flagged"]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``diagnosis`` (keys with their unit: ``value_in``, ``ci95_in``,
        ``x_in``, ``x_ci95_in``, ...), ``contributions`` (``percent``,
        ``peak_to_valley_in``, ``delta_G_in``), ``cross_talk``, ``cross_talk_threshold``,
        ``G_b_in``, ``radius_in``, ``feed_in_per_min``, ``directions``."""
        diagnosis = {}
        for name, entry in self.diagnosis.items():
            unit = entry["unit"]
            row: dict[str, Any] = {
                "unit": unit,
                f"value_{unit}": entry["value"],
                f"ci95_{unit}": list(entry["ci95"]),
            }
            for axis, found in (entry["per_axis"] or {}).items():
                row[f"{axis}_{unit}"] = found["value"]
                row[f"{axis}_ci95_{unit}"] = list(found["ci95"])
                if "pitch_in" in found:
                    row[f"{axis}_pitch_in"] = found["pitch_in"]
            for key in ("method", "cannot_separate", "separating_test"):
                row[key] = entry[key]
            diagnosis[name] = row
        return json_ready(
            {
                "radius_in": self.radius_in,
                "feed_in_per_min": self.feed_in_per_min,
                "directions": list(self.directions),
                "G_b_in": self.G_b_in,
                "diagnosis": diagnosis,
                "contributions": {k: dict(v) for k, v in self.contributions.items()},
                "cross_talk": [dict(p) for p in self.cross_talk],
                "cross_talk_threshold": CROSS_TALK,
            }
        )

    def plot(self, path: str | Path | None = None, *, ax=None):
        """The ranked contributions (bars, percent, with delta G) and the signatures of
        the faults against the polar angle (the first run's).

        Parameters
        ----------
        path : str or Path, optional
            Write the figure here (format by suffix).
        ax : two matplotlib Axes, optional
            Draw on these (bars, signatures).

        Returns
        -------
        Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish

        fig, (bars, lines) = figure_and_axes(ax, (1, 2), (12.0, 4.8))
        names = list(self.contributions)[::-1]
        percent = [self.contributions[n]["percent"] for n in names]
        drawn = bars.barh(names, percent, color="#1f5fbf")
        for y, name in enumerate(names):
            delta = self.contributions[name]["delta_G_in"] * 25.4e3
            label = f"  {percent[y]:.1f} %, \u0394G {delta:.2g} \u00b5m"
            bars.text(percent[y], y, label, va="center", fontsize=8)
        bars.set_xlabel("share of the faults' peak-to-valley effects, %")
        bars.set_xlim(0, max([*percent, 1.0]) * 1.5)
        degrees = np.degrees(self.angles)
        for name in self.contributions:
            lines.plot(degrees, self.signatures[name][0] * 25.4e3, lw=1.0, label=name)
        lines.set_xlabel(f"polar angle, deg ({self.directions[0]})")
        lines.set_ylabel("fitted radial effect, \u00b5m")
        lines.legend(fontsize=7, ncol=2)
        return finish(fig, (bars, lines), list(drawn), path, own=ax is None)


def _pitch_columns(fit: dict, angles, radius: float, count: int, scanned) -> list:
    """The derivative of the fit with respect to each scanned pitch (the least squares is
    nonlinear in it), on the stacked grids: one column per scanned axis."""
    coef = dict(zip(fit["names"], fit["coef"]))
    out = []
    for axis, pitch, lever in zip("xy", fit["pitches"], (np.cos(angles), np.sin(angles))):
        if not scanned[axis] or f"cyc_{axis}s" not in coef:
            continue
        k = 2 * math.pi / pitch
        a, b = coef[f"cyc_{axis}s"], coef[f"cyc_{axis}c"]
        phase = k * radius * lever
        # d/dp of (a sin(k R l) + b cos(k R l)) l, dk/dp = -k/p
        column = (a * np.cos(phase) - b * np.sin(phase)) * radius * lever * lever * (-k / pitch)
        out.append(np.tile(column, count))
    return out


def _covariance(fit: dict, extra: list, spacing_deg: float) -> np.ndarray:
    """The coefficients' covariance, the residual as noise: white, or an AR(1) of the
    residual's lag-one correlation along each run (a misfit the model leaves is not
    white), and at least as many grid points to a sample as the data's spacing makes
    (data coarser than the grid are interpolated on it: its points are not as many
    readings); the ``extra`` columns (the pitches' derivatives) in the Jacobian so that
    a scanned pitch's uncertainty counts. Only the coefficients' block is returned."""
    keep = fit["keep"]
    x = np.column_stack([fit["matrix"], *extra])[keep]
    y = fit["observed"][keep]
    residual = y - fit["matrix"][keep] @ fit["coef"]
    dof = max(x.shape[0] - x.shape[1], 1)
    variance = float(residual @ residual) / dof
    rho = float(residual[1:] @ residual[:-1]) / max(float(residual @ residual), 1e-300)
    rho = min(max(rho, 0.0), 0.95)
    inflation = max((1 + rho) / (1 - rho), spacing_deg / GRID_STEP_DEG)
    norm = np.linalg.norm(x, axis=0)
    norm[norm == 0] = 1.0
    scaled = np.linalg.pinv((x / norm).T @ (x / norm))
    n = fit["matrix"].shape[1]
    return (inflation * variance * scaled / np.outer(norm, norm))[:n, :n]


def _entry(value, se, unit, per_axis=None, **texts) -> dict:
    """A diagnosis entry: value with its 95 % interval."""
    return {
        "value": float(value),
        "unit": unit,
        "ci95": (float(value - Z95 * se), float(value + Z95 * se)),
        "per_axis": per_axis,
        **texts,
    }


def _axes(values: dict, errors: dict, unit: str, extra=None) -> tuple[float, float, dict]:
    """The per-axis values and intervals, and the value (and its error) of the axis with
    the larger magnitude."""
    per_axis = {
        axis: {
            "value": float(values[axis]),
            "ci95": (
                float(values[axis] - Z95 * errors[axis]),
                float(values[axis] + Z95 * errors[axis]),
            ),
            **(extra or {}).get(axis, {}),
        }
        for axis in ("x", "y")
    }
    larger = max(("x", "y"), key=lambda a: abs(values[a]) if math.isfinite(values[a]) else -1)
    return values[larger], errors[larger], per_axis


def _spikes(reversals: list[dict]) -> tuple[dict, dict]:
    """Per axis, the spike (the mean height over its reversals, a reversal whose spike is
    within the noise counting 0) and its standard error (the spread over the reversals,
    at least the fit's noise over their count)."""
    from scipy.stats import t as student

    values, errors = {}, {}
    for axis in ("x", "y"):
        mine = [s for s in reversals if s["axis"] == axis and math.isfinite(s["height_in"])]
        heights = np.array([s["height_in"] if s["width_deg"] > 0 else 0.0 for s in mine])
        if heights.size == 0:
            values[axis] = errors[axis] = math.nan
            continue
        noise = float(np.mean([s["noise_in"] for s in mine]))
        spread = float(np.std(heights, ddof=1)) if heights.size > 1 else 0.0
        quantile = student.ppf(0.975, heights.size - 1) / Z95 if heights.size > 1 else 1.0
        values[axis] = float(heights.mean())
        errors[axis] = max(quantile * spread, noise) / math.sqrt(heights.size)
    return values, errors


def _texts(both: bool, omega: float) -> dict:
    """Per fault: what it cannot be told from with these runs, and the test that would."""
    second_direction = "a second direction (run ccw and cw)"
    return {
        "backlash": (
            "lost motion of the drive from a reversal error the servo holds (a friction "
            "offset the loop takes time to take up); the lateral play of the same axis is "
            "told apart by its shape (a kink where the backlash steps)",
            "a second feed: mechanical lost motion stays, a servo's reversal error changes",
        ),
        "reversal_spikes": (
            "stick-slip of the guideway from the controller's quadrant glitch (its "
            "integrator winding up at the reversal): both rise after the reversal and decay",
            "a second feed: a servo transient lasts a fixed time (wider in degrees at a "
            "higher feed), stick-slip a fixed travel",
        ),
        "lateral_play": (
            "x's from y's at their leading term: they share the direction-flipping "
            "cos(2 theta) and are told apart by the weaker 4 theta term"
            if both
            else "the scale mismatch: with one direction its leading cos(2 theta) term is "
            "the scale mismatch's",
            "a second radius: lateral play does not grow with R, scale mismatch does"
            if both
            else second_direction,
        ),
        "cyclic_error": (
            "an error of the scale or screw from a waviness of the guideway of the same "
            "period along the axis",
            "a second radius: a cyclic error follows the slide's position, so at another R "
            "the same pitch falls at other polar angles and its radial share changes",
        ),
        "servo_mismatch": (
            f"the lag difference at this w = F/R = {omega:.4g} rad/s only: the axes' "
            "unequal dynamic gains (|G(jw)|) read as scale mismatch, not here"
            if both
            else "squareness: one direction's sin(2 theta) ellipse is both",
            "a second feed: the mismatch's ellipse grows with w, squareness does not"
            if both
            else second_direction,
        ),
        "squareness": (
            "the linear part of a guideway's straightness (a bow off the test's centre "
            "tilts the path: that is squareness by definition)"
            if both
            else "the servo mismatch: one direction's sin(2 theta) ellipse is both",
            "a test at a second centre on the table: a bow's tilt moves with the place, "
            "squareness does not"
            if both
            else second_direction,
        ),
        "straightness": (
            "a bow of the guideway from a servo's three-lobed error (tri-lobe); a bow not "
            "simple (a wave, an S) is not a bow and shows in the residual",
            "a second feed: a bow is geometric and stays, a servo's lobes change",
        ),
        "scale_mismatch": (
            "a static scale mismatch from servo dynamics that leak into it: the axes' "
            "unequal closed-loop gains |G(jw)| at w = F/R give the same cos(2 theta) ellipse",
            "a second feed: a scale mismatch stays, the dynamic gain difference grows with "
            "w^2 (and a second radius at the same w: the scale's ellipse grows with R)",
        ),
    }


def _diagnosis(estimates, coef, cov, names, reversals, both, omega) -> dict:
    """The diagnosis table (see :class:`FaultAnalysis`)."""
    se = {n: math.sqrt(max(cov[i, i], 0.0)) for i, n in enumerate(names)}
    texts = _texts(both, omega)

    def words(name, method):
        cannot, test = texts[name]
        return dict(method=method, cannot_separate=cannot, separating_test=test)

    out = {}
    for name, key, unit in (
        ("backlash", "backlash", "in"),
        ("lateral_play", "lateral", "in"),
        ("straightness", "straight", "in"),
    ):
        v = {a: coef[f"{key}_{a}"] for a in ("x", "y")}
        e = {a: se[f"{key}_{a}"] for a in ("x", "y")}
        value, error, per_axis = _axes(v, e, unit)
        out[name] = _entry(value, error, unit, per_axis, **words(name, estimates[name]["method"]))
    heights, errors = _spikes(reversals)
    value, error, per_axis = _axes(heights, errors, "in")
    how = (
        "the mean spike height over each axis's reversals (a reversal whose spike is within "
        "the noise counts 0), its interval from their spread (the height is read at the "
        "largest sample, which the noise biases high by up to about its rms); "
    )
    out["reversal_spikes"] = _entry(
        value, error, "in", per_axis, **words("reversal_spikes", how + REVERSAL_METHOD)
    )
    out["cyclic_error"] = _cyclic(estimates["cyclic_error"], coef, cov, names)
    out["cyclic_error"].update(words("cyclic_error", estimates["cyclic_error"]["method"]))
    scale = estimates["scale_mismatch"]
    out["scale_mismatch"] = _entry(
        scale["ppm"], 1e6 * se["scale"], "ppm", **words("scale_mismatch", scale["method"])
    )
    square = estimates["squareness"]
    out["squareness"] = _entry(
        square["urad"], 1e6 * se["squareness"], "urad", **words("squareness", square["method"])
    )
    mismatch_se = 1e3 * se["mismatch"] / omega if "mismatch" in se else math.nan
    out["servo_mismatch"] = _entry(
        estimates["servo_mismatch_ms"],
        mismatch_se,
        "ms",
        **words("servo_mismatch", estimates["servo_mismatch_method"]),
    )
    return {name: out[name] for name in FAULTS}


def _cyclic(found: dict, coef: dict, cov, names) -> dict:
    """The cyclic error's entry: the amplitude per axis, its interval by the delta method
    (the pitch taken as known)."""
    values, errors, pitches = {}, {}, {}
    for axis in ("x", "y"):
        s, c = f"cyc_{axis}s", f"cyc_{axis}c"
        pitches[axis] = {"pitch_in": found[f"{axis}_pitch_in"]}
        if s not in coef:
            values[axis] = errors[axis] = math.nan
            continue
        i, j = names.index(s), names.index(c)
        a, b = coef[s], coef[c]
        amplitude = math.hypot(a, b)
        var = (a * a * cov[i, i] + b * b * cov[j, j] + 2 * a * b * cov[i, j]) / max(
            amplitude * amplitude, 1e-300
        )
        values[axis], errors[axis] = amplitude, math.sqrt(max(var, 0.0))
    value, error, per_axis = _axes(values, errors, "in", pitches)
    return _entry(value, error, "in", per_axis)


def _centred(effect: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """A radial effect on the grid less what a mean radius and a centre offset take of it
    (least squares): the part a plot about its least-squares circle shows."""
    basis = np.column_stack([np.ones_like(angles), np.cos(angles), np.sin(angles)])
    coef, *_ = np.linalg.lstsq(basis, effect, rcond=None)
    return effect - basis @ coef


def _signatures(fit: dict, angles: np.ndarray, count: int) -> dict:
    """Per least-squares fault, its fitted radial effect per run on the grid (centred)."""
    out = {}
    for name, columns in COLUMNS.items():
        index = [fit["names"].index(c) for c in columns if c in fit["names"]]
        effect = fit["matrix"][:, index] @ fit["coef"][index]
        out[name] = tuple(_centred(part, angles) for part in np.split(effect, count))
    return out


def _g_on_grid(radius: float, angles: np.ndarray, deviations) -> float:
    """G of radial deviations on the grid (one least-squares centre for all), in; the
    grid points at the reversals themselves (0, 90, 180, 270 deg: a step has no value
    there) left out."""
    away = np.abs(np.sin(2 * angles)) > 1e-9
    x = np.concatenate([(radius + dr[away]) * np.cos(angles[away]) for dr in deviations])
    y = np.concatenate([(radius + dr[away]) * np.sin(angles[away]) for dr in deviations])
    cx, cy, _ = least_squares_circle(x, y)
    distance = np.hypot(x - cx, y - cy)
    return float(np.ptp(distance))


def _contributions(runs, angles, signatures) -> dict:
    """The ranked contributions. delta G is taken on the grid the fit is on (the data as
    fitted, with and without the fault's signature), so that the signature is taken out
    where it was fitted."""
    data = [run.on_grid(GRID_STEP_DEG)[1] for run in runs]
    radius = runs[0].radius_in
    g_data = _g_on_grid(radius, angles, data)
    sizes = {name: max(float(np.ptp(s)) for s in signatures[name]) for name in FAULTS}
    total = sum(sizes.values())
    out = {}
    for name in FAULTS:
        removed = [dr - sig for dr, sig in zip(data, signatures[name])]
        out[name] = {
            "percent": 100.0 * sizes[name] / total if total > 0 else 0.0,
            "peak_to_valley_in": sizes[name],
            "delta_G_in": g_data - _g_on_grid(radius, angles, removed),
        }
    ranked = sorted(out, key=lambda n: -out[n]["percent"])
    return {name: out[name] for name in ranked}


def _cross_talk(fit: dict, signatures: dict, largest: float, count: int) -> list[dict]:
    """Per ordered pair (i, j) of the least-squares faults: the part of j's fitted
    signature that i's columns alone take (both less what each run's mean radius and
    centre take, over the whole grid of every run: what the two signatures share,
    whichever samples the fit kept), its peak to valley over the largest
    contribution's."""
    names, matrix = fit["names"], fit["matrix"]
    nuisance = [k for k, n in enumerate(names) if n.split("_")[0] in ("c0", "cx", "cy")]
    basis, _ = np.linalg.qr(matrix[:, nuisance])

    def clean(values):  # less the mean radius and centres
        return values - basis @ (basis.T @ values)

    groups = {f: [names.index(c) for c in cols if c in names] for f, cols in COLUMNS.items()}
    groups = {f: g for f, g in groups.items() if g}
    out = []
    for j in groups:
        target = clean(np.concatenate(signatures[j]))
        for i, theirs in groups.items():
            if i == j:
                continue
            beta, *_ = np.linalg.lstsq(clean(matrix[:, theirs]), target, rcond=None)
            taken = clean(matrix[:, theirs] @ beta)
            size = max(float(np.ptp(part)) for part in np.split(taken, count))
            share = size / largest if largest > 0 else 0.0
            out.append({"fault": i, "takes_from": j, "share": share, "flagged": share > CROSS_TALK})
    return sorted(out, key=lambda p: -p["share"])


def fault_analysis(
    runs: Sequence[CircleRun],
    feed_in_per_min: float,
    pitch_in: tuple[float | None, float | None] = (None, None),
) -> FaultAnalysis:
    """The diagnosis, the ranked contributions and the cross-talk of a circular test.

    Parameters
    ----------
    runs : sequence of CircleRun
        One or both directions, one R (in).
    feed_in_per_min : float
        The feed F, in/min (for the servo mismatch: w = F/R).
    pitch_in : (float or None, float or None)
        The lead-screw pitch of x and y, in, when known; else scanned.

    Returns
    -------
    FaultAnalysis
    """
    runs = list(runs)
    found = diagnose(runs, feed_in_per_min, pitch_in, extended=True)
    fit = found.fit
    count = len(runs)
    reversals, spikes = [], []
    for run, baselines in zip(runs, found.baselines):
        listed, signature = spike_signature(run, baselines)
        reversals += listed
        spikes.append(signature)
    scanned = {axis: given is None for axis, given in zip("xy", pitch_in)}
    extra = _pitch_columns(fit, found.angles, runs[0].radius_in, count, scanned)
    cov = _covariance(fit, extra, max(run.spacing_deg for run in runs))
    coef = dict(zip(fit["names"], fit["coef"]))
    omega = feed_in_per_min / 60.0 / runs[0].radius_in
    both = len({run.direction for run in runs}) == 2
    diagnosis = _diagnosis(found.estimates, coef, cov, fit["names"], reversals, both, omega)
    signatures = _signatures(fit, found.angles, count)
    signatures["reversal_spikes"] = tuple(_centred(spike, found.angles) for spike in spikes)
    signatures = {name: signatures[name] for name in FAULTS}
    contributions = _contributions(runs, found.angles, signatures)
    largest = max(c["peak_to_valley_in"] for c in contributions.values())
    return FaultAnalysis(
        diagnosis=diagnosis,
        contributions=contributions,
        cross_talk=_cross_talk(fit, signatures, largest, count),
        signatures=signatures,
        angles=found.angles,
        directions=tuple(run.direction for run in runs),
        radius_in=runs[0].radius_in,
        feed_in_per_min=feed_in_per_min,
        G_b_in=circular_deviation(runs)[0],
    )
