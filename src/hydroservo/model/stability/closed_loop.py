"""The closed loop T = L/(1+L) of one open loop: bandwidth, error constants, resonance
peaks and disk margins (:class:`ClosedLoopFigures`, :func:`closed_loop_figures`);
frequencies in rad/s with Hz beside them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.io.files import json_ready
from hydroservo.model.stability.loops import hz

__all__ = [
    "ResonancePeak",
    "ClosedLoopFigures",
    "closed_loop_figures",
    "response_figures",
    "disk_margins",
]

# A bandwidth is where |T| has fallen this far below |T(0)| (the -3 dB point), dB.
BANDWIDTH_DROP_DB = 3.0
# A local maximum of |T| counts as a resonance peak when it stands out of the curve around
# it by at least this much (its prominence), dB.
PEAK_PROMINENCE_DB = 0.1
# Points of the frequency grid the figures are searched on (log-spaced, see _grid).
GRID_POINTS = 1500


@dataclass(frozen=True)
class ResonancePeak:
    """A local maximum of the closed-loop gain |T(jw)|.

    Attributes
    ----------
    frequency : float
        rad/s.
    gain_db : float
        |T| at the peak relative to |T(0)|, dB (> 0: above the low-frequency gain).
    """

    frequency: float
    gain_db: float

    @property
    def frequency_hz(self) -> float:
        """The peak's frequency, Hz."""
        return hz(self.frequency)

    def to_dict(self) -> dict:
        """JSON-ready: ``frequency_rad_s``, ``frequency_hz``, ``gain_db``."""
        return {
            "frequency_rad_s": self.frequency,
            "frequency_hz": self.frequency_hz,
            "gain_db": self.gain_db,
        }


@dataclass(frozen=True)
class ClosedLoopFigures:
    """What one loop does closed, T = L/(1+L): the figures servo engineers read besides
    the margins (see :func:`closed_loop_figures`).

    Attributes
    ----------
    bandwidth : float
        Closed-loop bandwidth, rad/s: the lowest frequency where |T(jw)| is 3 dB below
        |T(0)| (nan if it never falls that far, or the closed loop is unstable).
    dc_gain : float
        L(0), the static loop gain (the position error constant Kp of a loop without an
        integrator; inf for a loop with one).
    kv : float
        Velocity error constant, 1/s: lim s->0 of s L(s) (0 for a loop without an
        integrator, such as the velocity loop; inf with two or more). For the position
        loop, a ramp command at speed v is followed at the steady lag v/Kv.
    resonance_peaks : tuple of ResonancePeak
        Local maxima of |T(jw)| (empty for a monotone closed loop, or an unstable one).
    disk_margin : float
        Balanced disk margin alpha (as ``control.disk_margins``, skew 0: see
        :func:`disk_margins`; 0 for an unstable closed loop).
    disk_gain_margin_db, disk_phase_margin_deg : float
        The gain (dB) and phase (deg) variations the loop tolerates together (disk-based;
        0 for an unstable closed loop).
    """

    bandwidth: float
    dc_gain: float
    kv: float
    resonance_peaks: tuple
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float

    @property
    def bandwidth_hz(self) -> float:
        """Closed-loop bandwidth, Hz."""
        return hz(self.bandwidth)

    def following_error_in(self, feed_in_per_s: float) -> float:
        """Steady lag behind a ramp command at ``feed_in_per_s`` (in/s), in: v/Kv (inf
        for a loop without an integrator, 0 with two or more)."""
        if self.kv == 0.0:
            return math.inf
        return feed_in_per_s / self.kv

    def to_dict(self) -> dict:
        """JSON-ready: ``bandwidth_rad_s``, ``bandwidth_hz``, ``dc_gain``, ``kv_per_s``,
        ``resonance_peaks`` (``frequency_rad_s``, ``frequency_hz``, ``gain_db``),
        ``disk_margin``, ``disk_gain_margin_db``, ``disk_phase_margin_deg``; non-finite
        values None."""
        return json_ready(
            {
                "bandwidth_rad_s": self.bandwidth,
                "bandwidth_hz": self.bandwidth_hz,
                "dc_gain": self.dc_gain,
                "kv_per_s": self.kv,
                "resonance_peaks": [p.to_dict() for p in self.resonance_peaks],
                "disk_margin": self.disk_margin,
                "disk_gain_margin_db": self.disk_gain_margin_db,
                "disk_phase_margin_deg": self.disk_phase_margin_deg,
            }
        )

    @classmethod
    def from_dict(cls, data: dict) -> ClosedLoopFigures:
        """The figures :meth:`to_dict` gave (None -> nan, or inf for ``dc_gain`` and
        ``kv_per_s``, whose only non-finite value is inf)."""

        def number(key, missing=math.nan):
            return missing if data[key] is None else float(data[key])

        return cls(
            number("bandwidth_rad_s"),
            number("dc_gain", math.inf),
            number("kv_per_s", math.inf),
            tuple(
                ResonancePeak(float(p["frequency_rad_s"]), float(p["gain_db"]))
                for p in data["resonance_peaks"]
            ),
            number("disk_margin"),
            number("disk_gain_margin_db", math.inf),
            number("disk_phase_margin_deg", math.inf),
        )


def _integrators(poly: np.ndarray) -> int:
    """How many roots at s = 0 a polynomial (highest power first) has."""
    poly = np.trim_zeros(np.asarray(poly, dtype=float), "f")
    return int(poly.size - np.trim_zeros(poly, "b").size)


def _error_constants(num, den) -> tuple[float, float]:
    """L(0) and lim s->0 s L(s) from the loop's polynomials."""
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    kind = _integrators(den) - _integrators(num)
    n = np.trim_zeros(num, "b")[-1]
    d = np.trim_zeros(den, "b")[-1]
    if kind <= 0:
        dc = n / d if kind == 0 else 0.0
        return float(dc), 0.0
    return math.inf, float(n / d) if kind == 1 else math.inf


def _grid(num, den) -> np.ndarray:
    """Log-spaced frequencies, rad/s, two decades beyond the loop's slowest and fastest
    nonzero pole or zero (and of its closed-loop poles)."""
    roots = np.concatenate([np.roots(num), np.roots(den), np.roots(np.polyadd(num, den))])
    size = np.abs(roots[np.isfinite(roots)])
    size = size[size > 1e-12]
    low, high = (size.min(), size.max()) if size.size else (1.0, 1.0)
    return np.logspace(math.log10(low) - 2, math.log10(high) + 2, GRID_POINTS)


def _closed_loop_gain(num, den, omega) -> np.ndarray:
    """|T(jw)| of T = L/(1+L) = num/(den + num)."""
    s = 1j * np.asarray(omega, dtype=float)
    return np.abs(np.polyval(num, s) / np.polyval(np.polyadd(den, num), s))


def _bandwidth(closed_gain, omega, gain, reference) -> float:
    """The first frequency of the grid interval where |T| crosses reference - 3 dB,
    refined by root finding (nan if it never does); ``closed_gain(w)``: |T| at the
    frequencies w."""
    from scipy.optimize import brentq

    level = reference * 10.0 ** (-BANDWIDTH_DROP_DB / 20.0)
    below = np.flatnonzero(gain < level)
    if below.size == 0 or below[0] == 0:
        return math.nan
    k = int(below[0])
    return float(
        math.exp(
            brentq(
                lambda u: closed_gain([math.exp(u)])[0] - level,
                math.log(omega[k - 1]),
                math.log(omega[k]),
                xtol=1e-12,
            )
        )
    )


def _resonance_peaks(closed_gain, omega, gain, reference) -> tuple:
    """Local maxima of |T| on the grid (prominence ``PEAK_PROMINENCE_DB``), each refined
    between its grid neighbours."""
    from scipy.optimize import minimize_scalar
    from scipy.signal import find_peaks

    gain_db = 20.0 * np.log10(np.maximum(gain, 1e-300) / reference)
    found, _ = find_peaks(gain_db, prominence=PEAK_PROMINENCE_DB)
    peaks = []
    for k in found:
        best = minimize_scalar(
            lambda u: -closed_gain([math.exp(u)])[0],
            bounds=(math.log(omega[k - 1]), math.log(omega[k + 1])),
            method="bounded",
            options={"xatol": 1e-10},
        )
        w = math.exp(best.x)
        peaks.append(ResonancePeak(w, 20.0 * math.log10(closed_gain([w])[0] / reference)))
    return tuple(peaks)


def _balanced_distance(num, den, omega) -> np.ndarray:
    """|S(jw) - 1/2| with S = 1/(1+L) = den/(den + num): the balanced (skew 0) sensitivity
    whose inverse is the disk margin at w."""
    s = 1j * np.asarray(omega, dtype=float)
    return np.abs(np.polyval(den, s) / np.polyval(np.polyadd(den, num), s) - 0.5)


def disk_margins(num, den, omega) -> tuple[float, float, float]:
    """Balanced disk margin alpha and its gain (dB) and phase (deg) margins, as
    ``control.disk_margins(L, omega)`` gives them for a SISO loop (skew 0), vectorised
    and with the worst frequency refined between its grid neighbours.

    alpha = 1 / max_w |S(jw) - 1/2|; the loop tolerates any gain in [g_min, g_max] and
    phase up to the disk's, g_max = (1 + alpha/2)/(1 - alpha/2) = 1/g_min.

    Returns
    -------
    alpha, gain_margin_db, phase_margin_deg : float
        inf for the margins when alpha >= 2 (every gain tolerated).
    """
    return _disk_margins(lambda w: _balanced_distance(num, den, w), omega)


def _disk_margins(distance_of, omega) -> tuple[float, float, float]:
    """:func:`disk_margins` of a loop whose ``|S(jw) - 1/2|`` is ``distance_of(w)``."""
    from scipy.optimize import minimize_scalar

    omega = np.asarray(omega, dtype=float)
    distance = distance_of(omega)
    k = int(np.argmax(distance))
    worst = float(distance[k])
    if 0 < k < omega.size - 1:
        best = minimize_scalar(
            lambda u: -distance_of([math.exp(u)])[0],
            bounds=(math.log(omega[k - 1]), math.log(omega[k + 1])),
            method="bounded",
            options={"xatol": 1e-10},
        )
        worst = max(worst, -float(best.fun))
    alpha = 1.0 / worst
    if alpha >= 2.0:
        return alpha, math.inf, math.inf
    g_min = (1 - 0.5 * alpha) / (1 + 0.5 * alpha)
    g_max = 1.0 / g_min
    cos_pm = (1 + g_min * g_max) / (g_min + g_max)
    return alpha, 20 * math.log10(g_max), math.degrees(math.acos(min(cos_pm, 1.0)))


def response_figures(open_loop, omega, dc: float, kv: float, stable: bool) -> ClosedLoopFigures:
    """:func:`closed_loop_figures` of a loop given by its frequency response (a sampled
    loop, :mod:`~hydroservo.model.stability.drive_linear`).

    Parameters
    ----------
    open_loop : callable
        ``open_loop(w)``: L at the frequencies w (rad/s), complex.
    omega : ndarray
        The grid the figures are searched on, rad/s (up to the Nyquist frequency).
    dc, kv : float
        L(0) and lim s->0 s L(s) (inf for a loop with more integrators).
    stable : bool
        Whether the closed loop is stable.
    """
    if not stable:
        return ClosedLoopFigures(math.nan, dc, kv, (), 0.0, 0.0, 0.0)

    def closed_gain(w):
        value = open_loop(np.asarray(w, dtype=float))
        return np.abs(value / (1.0 + value))

    def distance(w):
        return np.abs(1.0 / (1.0 + open_loop(np.asarray(w, dtype=float))) - 0.5)

    gain = closed_gain(omega)
    reference = dc / (1.0 + dc) if math.isfinite(dc) else 1.0
    reference = abs(reference) if reference != 0 else float(gain[0])
    alpha, disk_gm, disk_pm = _disk_margins(distance, omega)
    return ClosedLoopFigures(
        _bandwidth(closed_gain, omega, gain, reference),
        dc,
        kv,
        _resonance_peaks(closed_gain, omega, gain, reference),
        float(alpha),
        float(disk_gm),
        float(disk_pm),
    )


def closed_loop_figures(num, den, stable: bool | None = None) -> ClosedLoopFigures:
    """Bandwidth, error constants, resonance peaks and disk margins of T = L/(1+L).

    Parameters
    ----------
    num, den : array_like
        The open loop L's numerator and denominator (highest power first), as
        :func:`loop_polynomials` gives them.
    stable : bool, optional
        Whether the closed loop is stable (default: computed from its poles). An unstable
        closed loop has no bandwidth, peaks or disk margins (nan, none, 0): its frequency
        response describes no steady state.

    Returns
    -------
    ClosedLoopFigures
    """
    num = np.trim_zeros(np.asarray(num, dtype=float), "f")
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    dc, kv = _error_constants(num, den)
    if stable is None:
        stable = bool(np.all(np.roots(np.polyadd(den, num)).real < 0))
    if not stable:
        return ClosedLoopFigures(math.nan, dc, kv, (), 0.0, 0.0, 0.0)
    omega = _grid(num, den)
    gain = _closed_loop_gain(num, den, omega)
    reference = dc / (1.0 + dc) if math.isfinite(dc) else 1.0
    reference = abs(reference) if reference != 0 else float(gain[0])
    alpha, disk_gm, disk_pm = disk_margins(num, den, omega)

    def closed_gain(w):
        return _closed_loop_gain(num, den, w)

    return ClosedLoopFigures(
        _bandwidth(closed_gain, omega, gain, reference),
        dc,
        kv,
        _resonance_peaks(closed_gain, omega, gain, reference),
        float(alpha),
        float(disk_gm),
        float(disk_pm),
    )
