"""The following lag the data show directly, beside the identified machine's.

Where an axis moves steadily (its command a straight line in time, within its
resolution, since the settling time before the sample and over the samples around it),
a servo follows at a lag: the following error ``xc - x`` is the velocity times the lag
(plus an offset: a sensor's zero, the friction a loop holds). The lag is the slope of
a least-squares regression of the following error on the command's velocity over those
samples (:func:`following_lag`), with its uncertainty from the regression's scatter
(widened by the scatter's lag-one autocorrelation) and at least what the resolution and
noise of the command and the position allow (a coarse record's rounding, not random,
may scatter less than it hides).

The identified machine's lag is the same regression on its simulated trace, over the
same samples and velocities (:func:`lag_comparison`): its steady following error over
velocity, read as the data's is, so that the two compare whatever the machine's plant
and controller (a friction offset or a feed-forward shows in both alike). Its
uncertainty comes from the parameters' covariance through the fit's Jacobian (the
simulated position's derivative in each parameter is that signal's Jacobian column
times its noise). The two agree when their difference is within ``Z_95`` standard
deviations of the difference.

The settling time is itself found from the data: a first pass with ``SETTLE_SAMPLES``
samples, then ``SETTLE_LAGS`` lags (a first-order loop settles to 3e-4 of a change in
eight of its lags).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from hydroservo.io.quantisation import SQRT12

__all__ = ["LagEstimate", "following_lag", "steady_samples", "lag_comparison", "Z_95"]

Z_95 = 1.959963984540054
SETTLE_SAMPLES = 3  # samples after a change of velocity before a sample counts as steady
SETTLE_LAGS = 8.0  # ... then this many lags (found in a first pass)
AHEAD_SAMPLES = 2  # the command must also go straight on this many samples after
MIN_STEADY = 8  # samples needed for a regression
# a line through the window may miss a sample by half its step and this many noise levels
LINE_SIGMAS = 3.0
LINE_TOLERANCE = 0.6  # ... of its step: a rounded straight command is within 0.5 of one
# with no speed but one (a single feed, one direction) the offset and the lag are one
# thing: the regression goes through the origin
SPEEDS_FOR_OFFSET = 0.05  # the speeds' spread over their RMS needed to fit an offset
WINDOW_STEPS = 4  # a window spans at least this many steps of a quantised command ...
TYPICAL_SPAN_S = 0.5  # ... at its typical speed, over spans of this long
WINDOW_VALUES = 2_000_000  # values per chunk of windows
MIN_PIECE = 3  # samples of a straight piece of a stretch
MIN_STRETCHES = 5  # stretches of steady motion needed for their jackknife


@dataclass(frozen=True)
class LagEstimate:
    """One axis's following lag from one trace.

    Attributes
    ----------
    lag_s : float
        The slope of the following error over the velocity, s (nan: too few steady
        samples).
    sd_s : float
        Its standard deviation: the larger of ``sd_regression_s`` and
        ``sd_resolution_s``.
    sd_regression_s, sd_resolution_s : float
        From the regression's scatter (the jackknife over the stretches of steady
        motion, or as independent samples with fewer than ``MIN_STRETCHES``); from the
        resolution and noise alone (as independent samples).
    offset : float
        The regression's offset (the position's unit; 0 through the origin).
    samples : int
        The steady samples used.
    speed_rms : float
        Their velocities' RMS (the unit of position per s).
    settle_s : float
        The settling time used.
    through_origin : bool
        One speed only: no offset fitted.
    """

    lag_s: float
    sd_s: float
    sd_regression_s: float
    sd_resolution_s: float
    offset: float
    samples: int
    speed_rms: float
    settle_s: float
    through_origin: bool

    @property
    def ci95(self) -> tuple[float, float]:
        """The lag's 95 % interval, s."""
        half = Z_95 * self.sd_s
        return (self.lag_s - half, self.lag_s + half)

    def to_dict(self) -> dict:
        """JSON-ready: the attributes and ``ci95_s``."""
        return {
            "lag_s": self.lag_s,
            "sd_s": self.sd_s,
            "ci95_s": list(self.ci95),
            "sd_regression_s": self.sd_regression_s,
            "sd_resolution_s": self.sd_resolution_s,
            "offset": self.offset,
            "samples": self.samples,
            "speed_rms": self.speed_rms,
            "settle_s": self.settle_s,
            "through_origin": self.through_origin,
        }


def _nan_estimate(samples: int, settle: float) -> LagEstimate:
    nan = math.nan
    return LagEstimate(nan, nan, nan, nan, nan, samples, nan, settle, False)


def steady_samples(
    t: np.ndarray, xc: np.ndarray, steps: np.ndarray, noise: float, settle_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Where the command moves steadily, and its velocity there.

    A sample is steady when a straight line fitted to the command over the window from
    ``settle_s`` before it to ``AHEAD_SAMPLES`` after passes within half a step (of each
    sample's resolution ``steps``) and ``LINE_SIGMAS`` noise levels of every command
    sample of the window, and the line moves by at least one step over the window
    (a window spans at least ``WINDOW_STEPS`` steps at the command's typical speed).
    (Half a step is ``LINE_TOLERANCE``: a rounded straight line lies within half a step
    of its line, and a sample on that edge must not be left out by its rounding.)

    Returns
    -------
    steady : ndarray of bool
    velocity : ndarray
        The slope of the line through the piece of steady motion a sample is in (a
        stretch of steady samples split where one line does not hold, within the same
        tolerance; after such a split, the samples within ``settle_s`` left out); nan
        where not steady.
    """
    n = t.size
    velocity = np.full(n, np.nan)
    steady = np.zeros(n, dtype=bool)
    period = float(np.median(np.diff(t))) if n > 1 else 0.0
    if period <= 0:
        return steady, velocity
    behind = max(SETTLE_SAMPLES, math.ceil(settle_s / period), _resolved(t, xc, steps))
    width = behind + AHEAD_SAMPLES + 1
    if n < width + 1:
        return steady, velocity
    scale = 1e-12 * float(np.nanmax(np.abs(xc)))
    tw = sliding_window_view(t, width)
    xw = sliding_window_view(xc, width)
    sw = sliding_window_view(steps, width)
    rows = max(1, WINDOW_VALUES // width)
    for first in range(0, tw.shape[0], rows):  # in chunks: a long record's windows are many
        part = slice(first, first + rows)
        tc = tw[part] - tw[part].mean(axis=1, keepdims=True)
        xm = xw[part].mean(axis=1, keepdims=True)
        slope = (tc * (xw[part] - xm)).sum(axis=1) / (tc * tc).sum(axis=1)
        line = xm + slope[:, None] * tc
        near = np.abs(xw[part] - line) <= LINE_TOLERANCE * sw[part] + LINE_SIGMAS * noise + scale
        span = np.abs(slope) * (tc[:, -1] - tc[:, 0])
        moving = span >= np.maximum(sw[part].max(axis=1), scale)
        ok = near.all(axis=1) & moving
        centre = np.flatnonzero(ok) + first + behind  # the window ends AHEAD_SAMPLES after
        steady[centre] = True
        velocity[centre] = slope[ok]
    tolerance = LINE_TOLERANCE * steps + LINE_SIGMAS * noise + scale
    index = np.flatnonzero(steady)
    steady[:] = False
    for run in np.split(index, np.flatnonzero(np.diff(index) > 1) + 1):
        for number, piece in enumerate(_straight_pieces(t, xc, tolerance, run)):
            if number:  # after a corner the window's test did not see: settled first
                piece = piece[t[piece] >= t[piece[0]] + settle_s]
            if piece.size:
                steady[piece] = True
                tr = t[piece] - t[piece].mean()
                denominator = float(tr @ tr)
                if denominator > 0:
                    velocity[piece] = float(tr @ (xc[piece] - xc[piece].mean())) / denominator
    velocity[~steady] = math.nan
    return steady, velocity


def _straight_pieces(t, xc, tolerance, run) -> list[np.ndarray]:
    """A stretch of steady samples split into pieces each on one straight line within
    ``tolerance``: the stretch's own line, or split where it misses the command most
    (a corner too gentle for a window to show, within the resolution, is one between
    two velocities); pieces under ``MIN_PIECE`` samples are dropped."""
    out, pending = [], [run]
    while pending:
        piece = pending.pop()
        if piece.size < MIN_PIECE:
            continue
        tr = t[piece] - t[piece].mean()
        slope = float(tr @ (xc[piece] - xc[piece].mean())) / float(tr @ tr)
        miss = np.abs(xc[piece] - xc[piece].mean() - slope * tr) - tolerance[piece]
        worst = int(np.argmax(miss))
        if miss[worst] <= 0:
            out.append(piece)
            continue
        pending += [piece[:worst], piece[worst + 1 :]]
    return sorted(out, key=lambda p: p[0])


def _resolved(t: np.ndarray, xc: np.ndarray, steps: np.ndarray) -> int:
    """Samples a window needs for the command to move ``WINDOW_STEPS`` of its steps at
    its typical speed (the median of its moving speeds over half-second spans): a
    quantised command sampled much faster than it crosses its steps shows a straight
    line only over several of them."""
    moving = steps[steps > 0]
    if moving.size == 0:
        return 0
    period = float(np.median(np.diff(t)))
    m = max(1, round(TYPICAL_SPAN_S / period))
    if t.size <= m:
        return 0
    speeds = np.abs(xc[m:] - xc[:-m]) / (t[m:] - t[:-m])
    speeds = speeds[np.isfinite(speeds) & (speeds > 0)]
    if speeds.size == 0:
        return 0
    wanted = WINDOW_STEPS * float(np.median(moving)) / float(np.median(speeds))
    return min(math.ceil(wanted / period), t.size // 4)


def _regression(v: np.ndarray, e: np.ndarray):
    """Least squares of ``e`` on ``v`` (and an offset, unless one speed only): the
    coefficients, the weights giving the slope (``slope = w @ e``), the residuals and
    whether it went through the origin."""
    rms = float(np.sqrt(np.mean(v**2)))
    through = float(np.std(v)) <= SPEEDS_FOR_OFFSET * rms
    a = v[:, None] if through else np.column_stack([v, np.ones_like(v)])
    pinv = np.linalg.pinv(a)
    coefficients = pinv @ e
    return coefficients, pinv[0], e - a @ coefficients, through


def _stretches(use: np.ndarray) -> np.ndarray:
    """A label per used sample: which run of consecutive used samples it is in."""
    index = np.flatnonzero(use)
    return np.concatenate([[0], np.cumsum(np.diff(index) > 1)]) if index.size else index


def _jackknife_sd(v: np.ndarray, e: np.ndarray, labels: np.ndarray, through: bool) -> float:
    """The slope's standard deviation by the delete-one-stretch jackknife: the regression
    again without each stretch of steady motion in turn (from the stretches' sums), the
    spread of those slopes times ``sqrt((C - 1) / C)``; the residuals may be correlated
    within a stretch in any way. nan for fewer than ``MIN_STRETCHES`` stretches."""
    count = int(labels.max()) + 1 if labels.size else 0
    if count < MIN_STRETCHES:
        return math.nan

    def per(values):
        return np.bincount(labels, weights=values, minlength=count)

    parts = [per(v * v), per(v * e), per(v), per(e), per(np.ones_like(v))]
    vv, ve, sv, se, n = (float(p.sum()) - p for p in parts)  # each stretch left out
    if through:
        slopes = ve / vv
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            slopes = (n * ve - sv * se) / (n * vv - sv * sv)
    slopes = slopes[np.isfinite(slopes)]
    if slopes.size < MIN_STRETCHES:
        return math.nan
    return math.sqrt((slopes.size - 1) / slopes.size * float(np.sum((slopes - slopes.mean()) ** 2)))


def following_lag(
    t: np.ndarray, xc: np.ndarray, x: np.ndarray, steps_xc: np.ndarray, sigma_x
) -> LagEstimate:
    """The lag of a position ``x`` behind its command ``xc`` where the axis moves
    steadily (the module's description).

    Parameters
    ----------
    t : ndarray
        Sample times, s.
    xc, x : ndarray
        Command and position (one unit; NaN samples are left out).
    steps_xc : ndarray
        Each sample's resolution of the command (0: not quantised).
    sigma_x : float or ndarray
        The position's noise level, its rounding's included (per sample or one).

    Returns
    -------
    LagEstimate
    """
    t = np.asarray(t, dtype=float)
    xc, x = np.asarray(xc, dtype=float), np.asarray(x, dtype=float)
    sigma_x = np.broadcast_to(np.asarray(sigma_x, dtype=float), x.shape)
    settle = SETTLE_SAMPLES * (float(np.median(np.diff(t))) if t.size > 1 else 0.0)
    estimate = _nan_estimate(0, settle)
    for _ in range(2):  # with the settling of a few samples, then of the lag found
        steady, velocity = steady_samples(t, xc, steps_xc, 0.0, settle)
        use = steady & np.isfinite(x)
        if use.sum() < MIN_STEADY:
            return _nan_estimate(int(use.sum()), settle)
        v, e = velocity[use], (xc - x)[use]
        coefficients, weights, residuals, through = _regression(v, e)
        dof = max(v.size - coefficients.size, 1)
        scatter = float(residuals @ residuals) / dof
        floor = float(np.mean((steps_xc[use] / SQRT12) ** 2 + sigma_x[use] ** 2))
        norm = float(np.sqrt(weights @ weights))
        sd_regression = _jackknife_sd(v, e, _stretches(use), through)
        if not math.isfinite(sd_regression):  # too few stretches: as independent samples
            sd_regression = math.sqrt(scatter) * norm
        sd_resolution = math.sqrt(floor) * norm
        estimate = LagEstimate(
            lag_s=float(coefficients[0]),
            sd_s=max(sd_regression, sd_resolution),
            sd_regression_s=sd_regression,
            sd_resolution_s=sd_resolution,
            offset=0.0 if through else float(coefficients[1]),
            samples=int(v.size),
            speed_rms=float(np.sqrt(np.mean(v**2))),
            settle_s=settle,
            through_origin=through,
        )
        wanted = max(settle, SETTLE_LAGS * abs(estimate.lag_s))
        if not math.isfinite(wanted) or wanted <= settle * 1.0001:
            break
        settle = wanted
    return estimate


def lag_comparison(
    t: np.ndarray,
    xc: np.ndarray,
    measured: np.ndarray,
    simulated: np.ndarray,
    steps_xc: np.ndarray,
    sigma_x,
    sensitivity: np.ndarray | None = None,
    cov: np.ndarray | None = None,
) -> dict:
    """The data's lag beside the identified machine's, for one axis of one experiment.

    Parameters
    ----------
    t, xc : ndarray
        Times and the measured command.
    measured, simulated : ndarray
        The measured position and the identified machine's simulated one.
    steps_xc : ndarray
        The command's resolution per sample.
    sigma_x : float or ndarray
        The position's noise level (its rounding's included).
    sensitivity : ndarray, shape (n, p), optional
        d simulated / d log(parameter) at every sample (NaN where not fitted).
    cov : ndarray, shape (p, p), optional
        The parameters' covariance (of their logarithms).

    Returns
    -------
    dict
        ``data`` (:meth:`LagEstimate.to_dict`), ``model`` (``lag_s``, ``sd_s``,
        ``ci95_s``), ``difference_s``, ``z`` (the difference over its standard
        deviation) and ``agrees`` (``|z| <= Z_95``); ``data`` only, with ``reason``,
        where the data have too few steady samples.
    """
    data = following_lag(t, xc, measured, steps_xc, sigma_x)
    out: dict = {"data": data.to_dict()}
    if not math.isfinite(data.lag_s):
        out["reason"] = (
            f"only {data.samples} samples where the axis moves steadily "
            f"(at least {MIN_STEADY} needed)"
        )
        return out
    steady, velocity = steady_samples(t, xc, steps_xc, 0.0, data.settle_s)
    use = steady & np.isfinite(measured) & np.isfinite(simulated)
    v = velocity[use]
    coefficients, weights, _res, _through = _regression(v, (xc - simulated)[use])
    model_sd = 0.0
    if sensitivity is not None and cov is not None:
        rows = sensitivity[use]
        if np.all(np.isfinite(rows)):
            gradient = -(weights @ rows)  # d lag / d log(parameter)
            with np.errstate(invalid="ignore"):
                variance = float(gradient @ cov @ gradient)
            model_sd = math.sqrt(variance) if variance >= 0 else math.nan
        else:
            model_sd = math.nan
    lag = float(coefficients[0])
    difference = lag - data.lag_s
    spread = math.hypot(data.sd_s, model_sd) if math.isfinite(model_sd) else math.inf
    z = difference / spread if spread > 0 else (0.0 if difference == 0 else math.inf)
    out.update(
        model={
            "lag_s": lag,
            "sd_s": model_sd,
            "ci95_s": [lag - Z_95 * model_sd, lag + Z_95 * model_sd],
        },
        difference_s=difference,
        z=z,
        agrees=bool(abs(z) <= Z_95),
    )
    return out


def command_steps(measurement, axis: str) -> np.ndarray:
    """The resolution per sample of an axis's measured command (found from its values in
    the unit its position was read in: a command kept to significant figures is coarser
    where larger)."""
    from hydroservo.io.quantisation import detect_resolution

    command = measurement.xc if axis == "x" else measurement.yc
    resolution = measurement.resolutions().get(axis)
    factor = resolution.factor if resolution is not None else 1.0
    finite = np.isfinite(command)
    found = detect_resolution(command[finite] / factor, factor)
    return found.steps(command)


def experiment_lags(problem, n: int, simulated: dict, sensitivity: dict, cov) -> dict:
    """Each measured axis's lag in experiment ``n`` of a fit, the data's beside the
    identified machine's (:func:`lag_comparison`).

    Parameters
    ----------
    problem : Fit
    n : int
    simulated : dict
        The experiment's signals simulated on the identified machine.
    sensitivity : dict
        Per signal, d simulated / d log(parameter) at every sample (n, p), NaN where not
        fitted.
    cov : ndarray
        The parameters' covariance (log).

    Returns
    -------
    dict
        ``{axis: comparison}`` for the axes whose position was measured and fitted.
    """
    e = problem.experiments[n]
    m = e.measurement
    out = {}
    for axis in ("x", "y"):
        ok = problem.masks[n].get(axis)
        if axis not in m.signals or ok is None or not ok.any():
            continue
        sigma = np.full(m.t.shape, np.nan)
        sigma[ok] = problem.sigmas[n][axis]
        command = m.xc if axis == "x" else m.yc
        measured = np.where(ok, m.signals[axis], np.nan)
        out[axis] = lag_comparison(
            m.t,
            command,
            measured,
            simulated[axis],
            command_steps(m, axis),
            np.where(ok, sigma, 0.0),
            sensitivity.get(axis),
            cov,
        )
    return out
