"""Linear stability analysis with python-control: the velocity and position loops of
docs/model.md section 7, their margins and crossovers, closed-loop poles, and a Bode plot.

Rigid shaft (J = JM + JL), no backlash, friction or limits, fixed multiplier:
Gm = w/q, F = K3 (1+T2 s)/(1+T1 s) K4 KQ/(TV s+1), Lv = K5 F Gm (cut at the tachometer),
Lp = K1/(Trf s+1) F Gm/(1+Lv) KG/s (cut at the position feedback, velocity loop closed).
The stability constraint of the optimizers uses these two loops. The shaft-spring
variant (twist as the state, so no spurious pole-zero pair at 0) is reported beside them.

Beside the margins (:class:`LoopMargins`, cheap: the optimizers' constraint), each loop's
closed loop T = L/(1+L) is described by :class:`ClosedLoopFigures` (bandwidth, error
constants, resonance peaks, disk margins), computed on demand by
:meth:`MarginsResult.closed_loop`; frequencies are in rad/s with Hz beside them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io.files import json_ready
from hydroservo.model.design import DESIGN_KEYS, Design, as_design
from hydroservo.model.machine import AxisMachine, Machine, load_machine

__all__ = [
    "LoopMargins",
    "ClosedLoopFigures",
    "closed_loop_figures",
    "disk_margins",
    "loop_frequency_response",
    "AxisMargins",
    "MarginsResult",
    "StabilityRequirement",
    "loops",
    "axis_margins",
    "margins",
    "loop_polynomials",
    "bode_plot",
]

# Margins above this are reported as this (no crossover: the margin is unbounded).
MARGIN_CAP_DB = 200.0
MARGIN_CAP_DEG = 360.0

LOOP_NAMES = ("velocity", "position")


def hz(omega: float) -> float:
    """A frequency in rad/s as Hz (nan stays nan)."""
    return omega / (2.0 * math.pi)


@dataclass(frozen=True)
class LoopMargins:
    """Gain and phase margins of one open loop and the stability of its closed loop.

    Attributes
    ----------
    gain_margin_db : float
        Gain margin, dB (``MARGIN_CAP_DB`` if the phase never crosses -180 deg).
    phase_margin_deg : float
        Phase margin, deg.
    phase_crossover : float
        Frequency where the phase is -180 deg, rad/s (nan if none).
    gain_crossover : float
        Frequency where the loop gain is 1, rad/s (nan if none).
    closed_loop_stable : bool
        All closed-loop poles in the open left half plane.
    poles : tuple of complex
        Closed-loop poles.
    """

    gain_margin_db: float
    phase_margin_deg: float
    phase_crossover: float
    gain_crossover: float
    closed_loop_stable: bool
    poles: tuple

    @property
    def gain_crossover_hz(self) -> float:
        """Gain crossover, Hz (nan if none)."""
        return hz(self.gain_crossover)

    @property
    def phase_crossover_hz(self) -> float:
        """Phase crossover, Hz (nan if none)."""
        return hz(self.phase_crossover)

    def to_dict(self) -> dict:
        """JSON-ready values (poles as [re, im] pairs); the crossovers in rad/s
        (``gain_crossover``, ``phase_crossover``) and in Hz (``..._hz``)."""
        data = asdict(self)
        data["poles"] = [[float(p.real), float(p.imag)] for p in self.poles]
        data["gain_crossover_hz"] = self.gain_crossover_hz
        data["phase_crossover_hz"] = self.phase_crossover_hz
        for key in ("phase_crossover", "gain_crossover", "gain_crossover_hz", "phase_crossover_hz"):
            if not math.isfinite(data[key]):
                data[key] = None
        return data

    @classmethod
    def from_dict(cls, data: dict) -> LoopMargins:
        """The margins :meth:`to_dict` gave (crossovers None -> nan)."""
        return cls(
            float(data["gain_margin_db"]),
            float(data["phase_margin_deg"]),
            *(
                math.nan if data[k] is None else float(data[k])
                for k in ("phase_crossover", "gain_crossover")
            ),
            bool(data["closed_loop_stable"]),
            tuple(complex(re, im) for re, im in data["poles"]),
        )


@dataclass(frozen=True)
class AxisMargins:
    """Margins of the velocity loop and the position loop of one axis."""

    velocity: LoopMargins
    position: LoopMargins

    def to_dict(self) -> dict:
        """JSON-ready: ``{"velocity": ..., "position": ...}``."""
        return {"velocity": self.velocity.to_dict(), "position": self.position.to_dict()}

    @classmethod
    def from_dict(cls, data: dict) -> AxisMargins:
        """The margins :meth:`to_dict` gave."""
        return cls(LoopMargins.from_dict(data["velocity"]), LoopMargins.from_dict(data["position"]))


@dataclass(frozen=True)
class StabilityRequirement:
    """Minimum margins on both loops (docs/model.md section 6: 6 dB and 45 deg).

    Attributes
    ----------
    gain_margin_db, phase_margin_deg : float
    enabled : bool
        False switches the stability constraint off.
    """

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 45.0
    enabled: bool = True

    def __post_init__(self):
        from hydroservo.io import options

        options.non_negative(self.gain_margin_db, "gain_margin_db", options.MAX_GAIN_MARGIN_DB)
        options.non_negative(
            self.phase_margin_deg, "phase_margin_deg", options.MAX_PHASE_MARGIN_DEG
        )

    def slack(self, axes: Sequence[AxisMargins]) -> np.ndarray:
        """Constraint values c >= 0 when met, normalised by the requirement:
        [GM_v, PM_v, GM_p, PM_p] of the worst axis. An unstable closed loop gives -1."""
        worst = np.full(4, np.inf)
        for axis in axes:
            for i, loop in enumerate((axis.velocity, axis.position)):
                gm = (loop.gain_margin_db - self.gain_margin_db) / max(self.gain_margin_db, 1.0)
                pm = (loop.phase_margin_deg - self.phase_margin_deg) / max(
                    self.phase_margin_deg, 1.0
                )
                if not loop.closed_loop_stable:
                    gm = min(gm, -1.0)
                    pm = min(pm, -1.0)
                worst[2 * i] = min(worst[2 * i], gm)
                worst[2 * i + 1] = min(worst[2 * i + 1], pm)
        return worst

    def met(self, axes: Sequence[AxisMargins]) -> bool:
        """Whether every loop of every axis meets the requirement."""
        return (not self.enabled) or bool(np.all(self.slack(axes) >= 0.0))

    def loop_met(self, loop: LoopMargins) -> bool:
        """Whether one loop meets the requirement (stable, both margins at least the minimum)."""
        return (not self.enabled) or (
            loop.closed_loop_stable
            and loop.gain_margin_db >= self.gain_margin_db
            and loop.phase_margin_deg >= self.phase_margin_deg
        )

    def to_dict(self) -> dict:
        """JSON-ready: ``gain_margin_db``, ``phase_margin_deg``, ``enabled``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> StabilityRequirement:
        """The requirement :meth:`to_dict` gave."""
        return cls(
            float(data["gain_margin_db"]),
            float(data["phase_margin_deg"]),
            bool(data.get("enabled", True)),
        )


def _motor_polynomials(m: AxisMachine, d: Design, spring: bool):
    """Numerators of wM/q and wL/q and their common denominator (polynomials in s)."""
    c = m.V / m.B
    if not spring:
        J = m.JM + m.JL
        den = np.array([c * J, d.Lm * J + m.alpha * c, m.dm**2 + m.alpha * d.Lm])
        return np.array([m.dm]), np.array([m.dm]), den
    # States P, wM, wL, twist = thM - thL: minimal (no angle the tachometer cannot see).
    A = np.array(
        [
            [-d.Lm / c, -m.dm / c, 0.0, 0.0],
            [m.dm / m.JM, -(m.alpha + m.alphaB) / m.JM, m.alphaB / m.JM, -m.KS / m.JM],
            [0.0, m.alphaB / m.JL, -m.alphaB / m.JL, m.KS / m.JL],
            [0.0, 1.0, -1.0, 0.0],
        ]
    )
    B = np.array([[1.0 / c], [0.0], [0.0], [0.0]])
    C = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    from scipy import signal  # imported here: scipy.signal costs 0.5 s at start-up

    num, den = signal.ss2tf(A, B, C, np.zeros((2, 1)))
    return np.trim_zeros(num[0], "f"), np.trim_zeros(num[1], "f"), den


def loop_polynomials(axis: AxisMachine, design: Design, spring: bool = False):
    """Numerator and denominator polynomials of the open loops Lv and Lp of one axis.

    With cross-coupled contour control on (docs/model.md section 12), Lp is the loop
    across the path, ``Lp*(1 + Kc + Ki/s)`` (an axis that carries the whole normal: the
    worst case); feedforward, backlash and quadrant compensation leave the loops alone.

    Returns
    -------
    (num_v, den_v), (num_p, den_p) : tuples of ndarray
    """
    m, d = axis, design
    pm = np.polymul
    num_wm, num_wl, den = _motor_polynomials(m, d, spring)
    f_num = d.K3 * m.K4 * m.KQ * np.array([d.T2, 1.0])
    f_den = pm([d.T1, 1.0], [m.TV, 1.0])
    lv = (m.K5 * pm(f_num, num_wm), pm(f_den, den))
    inner_den = np.polyadd(pm(f_den, den), m.K5 * pm(f_num, num_wm))
    lp = (d.K1 * m.KG * pm(f_num, num_wl), pm(pm([m.Trf, 1.0], inner_den), [1.0, 0.0]))
    if d.ccc_integral_per_s > 0.0:  # cross-coupling: the loop across the path (section 12)
        lp = (pm(lp[0], [1.0 + d.ccc_gain, d.ccc_integral_per_s]), pm(lp[1], [1.0, 0.0]))
    elif d.ccc_gain > 0.0:
        lp = ((1.0 + d.ccc_gain) * lp[0], lp[1])
    return lv, lp


def loops(axis: AxisMachine, design: Design, spring: bool = False):
    """The open velocity loop Lv and position loop Lp of one axis as transfer functions.

    Parameters
    ----------
    axis : AxisMachine
    design : Design
    spring : bool
        Keep the shaft spring (twist state) instead of a rigid shaft.

    Returns
    -------
    Lv, Lp : control.TransferFunction
    """
    import control  # imported here: python-control costs 1 s at start-up

    (nv, dv), (np_, dp) = loop_polynomials(axis, design, spring)
    return control.tf(nv, dv), control.tf(np_, dp)


def _loop_margins(num, den) -> LoopMargins:
    import control

    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den))
    gm_db = (
        MARGIN_CAP_DB
        if not np.isfinite(gm)
        else (20.0 * math.log10(gm) if gm > 0 else -MARGIN_CAP_DB)
    )
    pm = MARGIN_CAP_DEG if not np.isfinite(pm) else float(pm)
    poles = tuple(complex(p) for p in np.roots(np.polyadd(den, num)))
    stable = all(p.real < 0 for p in poles)
    return LoopMargins(
        float(min(gm_db, MARGIN_CAP_DB)),
        pm,
        float(wpc) if np.isfinite(wpc) else math.nan,
        float(wgc) if np.isfinite(wgc) else math.nan,
        stable,
        poles,
    )


# --- the closed loop of one open loop: bandwidth, error constants, peaks, disk margins ------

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


def _bandwidth(num, den, omega, gain, reference) -> float:
    """The first frequency of the grid interval where |T| crosses reference - 3 dB,
    refined by root finding (nan if it never does)."""
    from scipy.optimize import brentq

    level = reference * 10.0 ** (-BANDWIDTH_DROP_DB / 20.0)
    below = np.flatnonzero(gain < level)
    if below.size == 0 or below[0] == 0:
        return math.nan
    k = int(below[0])
    return float(
        math.exp(
            brentq(
                lambda u: _closed_loop_gain(num, den, [math.exp(u)])[0] - level,
                math.log(omega[k - 1]),
                math.log(omega[k]),
                xtol=1e-12,
            )
        )
    )


def _resonance_peaks(num, den, omega, gain, reference) -> tuple:
    """Local maxima of |T| on the grid (prominence ``PEAK_PROMINENCE_DB``), each refined
    between its grid neighbours."""
    from scipy.optimize import minimize_scalar
    from scipy.signal import find_peaks

    gain_db = 20.0 * np.log10(np.maximum(gain, 1e-300) / reference)
    found, _ = find_peaks(gain_db, prominence=PEAK_PROMINENCE_DB)
    peaks = []
    for k in found:
        best = minimize_scalar(
            lambda u: -_closed_loop_gain(num, den, [math.exp(u)])[0],
            bounds=(math.log(omega[k - 1]), math.log(omega[k + 1])),
            method="bounded",
            options={"xatol": 1e-10},
        )
        w = math.exp(best.x)
        peaks.append(
            ResonancePeak(w, 20.0 * math.log10(_closed_loop_gain(num, den, [w])[0] / reference))
        )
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
    from scipy.optimize import minimize_scalar

    omega = np.asarray(omega, dtype=float)
    distance = _balanced_distance(num, den, omega)
    k = int(np.argmax(distance))
    worst = float(distance[k])
    if 0 < k < omega.size - 1:
        best = minimize_scalar(
            lambda u: -_balanced_distance(num, den, [math.exp(u)])[0],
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
    return ClosedLoopFigures(
        _bandwidth(num, den, omega, gain, reference),
        dc,
        kv,
        _resonance_peaks(num, den, omega, gain, reference),
        float(alpha),
        float(disk_gm),
        float(disk_pm),
    )


def loop_frequency_response(
    axis: AxisMachine,
    design: Design,
    omega,
    loop: str = "position",
    closed: bool = False,
    spring: bool = False,
) -> np.ndarray:
    """The frequency response of one loop, open L(jw) or closed T = L/(1+L), by
    evaluating its polynomials (fast: no python-control objects; for live plots).

    Parameters
    ----------
    axis : AxisMachine
    design : Design
    omega : array_like
        Frequencies, rad/s.
    loop : {"velocity", "position"}
    closed : bool
        The closed loop T instead of the open loop L.
    spring : bool
        The shaft-spring variant instead of the rigid shaft.

    Returns
    -------
    ndarray of complex
    """
    if loop not in LOOP_NAMES:
        raise InputError(f"loop must be one of {', '.join(LOOP_NAMES)}, got {loop!r}")
    num, den = loop_polynomials(axis, design, spring)[LOOP_NAMES.index(loop)]
    if closed:
        den = np.polyadd(den, num)
    s = 1j * np.asarray(omega, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


# Numerical failures of the analysis (ill-conditioned or overflowing polynomials).
NUMERICAL_ERRORS = (
    np.linalg.LinAlgError,
    ValueError,
    OverflowError,
    FloatingPointError,
    ZeroDivisionError,
)


def _most_extreme(axis: AxisMachine, design: Design) -> str:
    """The machine or design value farthest (in decades) from the paper's, as ``KEY = v``."""
    from hydroservo.model.design import load_design
    from hydroservo.model.machine import MACHINE_KEYS, load_machine

    paper, start = load_machine("paper").x, load_design("A")
    worst, text = -1.0, ""
    for source, reference, keys in ((axis, paper, MACHINE_KEYS), (design, start, DESIGN_KEYS)):
        for key in keys:
            value, ref = float(getattr(source, key)), float(getattr(reference, key))
            if value > 0 and ref > 0 and math.isfinite(value):
                decades = abs(math.log10(value / ref))
                if decades > worst:
                    worst, text = decades, f"{key} = {value:g} (paper: {ref:g})"
    return text


def axis_margins(axis: AxisMachine, design: Design, spring: bool = False) -> AxisMargins:
    """Margins, crossovers and closed-loop poles of both loops of one axis.

    Raises
    ------
    InputError
        If the analysis fails numerically (values so extreme, e.g. KS = 1e300, that the
        loop polynomials overflow or cannot be factored): one line naming the most
        extreme value. Not a flagged result: no margin can be computed for this machine
        and design, so neither a requirement nor a report can use it.
    """
    variant = "shaft-spring" if spring else "rigid-shaft"
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lv, lp = loop_polynomials(axis, design, spring)
            for num, den in (lv, lp):
                if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
                    raise OverflowError("the loop polynomials overflow")
            result = AxisMargins(_loop_margins(*lv), _loop_margins(*lp))
        for loop in (result.velocity, result.position):
            values = (
                loop.gain_margin_db,
                loop.phase_margin_deg,
                *(v for p in loop.poles for v in (p.real, p.imag)),
            )
            if not all(math.isfinite(v) for v in values):
                raise FloatingPointError("margins or poles are not finite")
    except NUMERICAL_ERRORS as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(
            f"stability analysis ({variant}) failed numerically ({exc}); the "
            f"most extreme value is {_most_extreme(axis, design)}"
        ) from None
    return result


def _axis_margins(design: Design, machine: Machine, spring: bool) -> tuple[AxisMargins, ...]:
    axes = (machine.x,) if machine.x == machine.y else machine.axes
    names = ("x", "y") if len(axes) == 2 else ("x",)
    out = []
    for name, axis in zip(names, axes):
        try:
            out.append(axis_margins(axis, design, spring))
        except InputError as exc:
            raise InputError(f"machine {machine.name} ({name} axis): {exc}") from None
    return tuple(out)


@dataclass(frozen=True)
class MarginsResult(Sequence):
    """Margins of the velocity and position loops of every axis, and the requirement.

    A sequence of :class:`AxisMargins` (one per axis; one entry when both axes are the
    same machine) of the ``primary`` variant, so ``StabilityRequirement.met(result)``
    reads it directly. The closed-loop figures of each loop (bandwidth, Kv, peaks, disk
    margins: :meth:`closed_loop`) and the following error at the contour's feed
    (:meth:`following_error_in`) are computed when first asked for (about 1 ms a loop;
    the margins alone, the optimizers' constraint, cost 3.5 ms here).

    Attributes
    ----------
    design : Design
    machine_name : str
    axis_names : tuple of str
        ``("x",)`` for a machine whose axes are the same, else ``("x", "y")``.
    rigid, spring : tuple of AxisMargins or None
        The rigid-shaft loops (the optimizers' constraint) and the shaft-spring variant,
        each None when not computed.
    requirement : StabilityRequirement
        What :attr:`meets_requirement` checks (default 6 dB and 45 deg).
    primary : {"rigid", "spring"}
        The variant the sequence holds.
    machine : Machine or None
        The machine analysed (None for a result read back from JSON).
    contour : Contour, str, Path or None
        Whose feed :attr:`feed_in_per_s` is (None: the paper's contour).
    """

    design: Design
    machine_name: str
    axis_names: tuple
    rigid: tuple | None
    spring: tuple | None
    requirement: StabilityRequirement = field(default_factory=StabilityRequirement)
    primary: str = "rigid"
    machine: Machine | None = field(default=None, repr=False, compare=False)
    contour: Any = field(default=None, repr=False, compare=False)

    @property
    def axes(self) -> tuple:
        """The AxisMargins of the primary variant."""
        return getattr(self, self.primary)

    def __iter__(self) -> Iterator[AxisMargins]:
        return iter(self.axes)

    def __len__(self) -> int:
        return len(self.axes)

    def __getitem__(self, i):
        return self.axes[i]

    @property
    def meets_requirement(self) -> bool:
        """Whether every loop of every axis (primary variant) meets the requirement."""
        return self.requirement.met(self.axes)

    def _axis_index(self, axis: str) -> int:
        if axis not in ("x", "y"):
            raise InputError(f"axis must be x or y, got {axis!r}")
        return self.axis_names.index(axis) if axis in self.axis_names else 0

    def _variant(self, variant: str | None) -> str:
        variant = variant or self.primary
        if variant not in ("rigid", "spring") or getattr(self, variant) is None:
            raise ValueError(f"this result has no {variant!r} variant")
        return variant

    def loop(self, axis: str, loop: str, variant: str | None = None) -> LoopMargins:
        """One loop: ``axis`` "x" or "y", ``loop`` "velocity" or "position"."""
        axes = getattr(self, self._variant(variant))
        return getattr(axes[self._axis_index(axis)], loop)

    @property
    def _cache(self) -> dict:
        """Figures computed so far (or read back by :meth:`from_dict`)."""
        if "_figures" not in self.__dict__:
            object.__setattr__(self, "_figures", {})
        return self.__dict__["_figures"]

    @property
    def feed_in_per_s(self) -> float:
        """The contour's feed, in/s: its fastest feed move (rapids excluded)."""
        if "feed" not in self._cache:
            from hydroservo.motion.loaders import load_contour

            contour = self.contour
            if not hasattr(contour, "segments"):
                contour = load_contour("paper" if contour is None else contour)
            self._cache["feed"] = contour.feed_in_per_s
        return self._cache["feed"]

    def closed_loop(self, axis: str, loop: str, variant: str | None = None) -> ClosedLoopFigures:
        """Bandwidth, error constants, resonance peaks and disk margins of one closed loop
        (``axis`` "x" or "y", ``loop`` "velocity" or "position"; see
        :func:`closed_loop_figures`)."""
        variant = self._variant(variant)
        if loop not in LOOP_NAMES:
            raise InputError(f"loop must be one of {', '.join(LOOP_NAMES)}, got {loop!r}")
        name = self.axis_names[self._axis_index(axis)]
        key = (variant, name, loop)
        if key not in self._cache:
            if self.machine is None:
                raise ValueError("this result has no machine to analyse (loaded from JSON)")
            axis_machine = self.machine.x if name == "x" else self.machine.y
            num, den = loop_polynomials(axis_machine, self.design, variant == "spring")[
                LOOP_NAMES.index(loop)
            ]
            with np.errstate(all="ignore"):
                self._cache[key] = closed_loop_figures(
                    num, den, self.loop(name, loop, variant).closed_loop_stable
                )
        return self._cache[key]

    def following_error_in(self, axis: str, variant: str | None = None) -> float:
        """Steady following error of one axis moving alone at :attr:`feed_in_per_s`, in:
        the feed over the position loop's Kv (linear: no friction or backlash)."""
        return self.closed_loop(axis, "position", variant).following_error_in(self.feed_in_per_s)

    def __repr__(self) -> str:
        worst = min(
            (getattr(a, lp).phase_margin_deg for a in self.axes for lp in LOOP_NAMES),
            default=math.nan,
        )
        return (
            f"MarginsResult(machine={self.machine_name!r}, axes={len(self)}, "
            f"{self.primary}, worst PM {worst:.2f} deg, meets "
            f"{self.requirement.gain_margin_db:g} dB / "
            f"{self.requirement.phase_margin_deg:g} deg: {self.meets_requirement})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: design, machine, requirement, ``meets_requirement``,
        ``feed_in_per_s``, ``axes_identical`` (both axes the same machine: ``y`` repeats
        ``x``) and, per variant (``rigid``, ``spring``), axis (``x``, ``y``) and loop, the
        loop's margins (dB, deg; crossovers in rad/s and Hz) and poles, whether it meets
        the requirement (``meets_requirement``) and its closed-loop figures
        (:meth:`ClosedLoopFigures.to_dict`: ``bandwidth_rad_s``, ``bandwidth_hz``,
        ``kv_per_s``, ``dc_gain``, ``resonance_peaks``, disk margins); the position loop
        also gives ``following_error_in`` and ``following_error_mil`` at the feed."""

        def loop_entry(variant, name, loop):
            margins_ = self.loop(name, loop, variant)
            entry = {
                **margins_.to_dict(),
                "meets_requirement": self.requirement.loop_met(margins_),
                **self.closed_loop(name, loop, variant).to_dict(),
            }
            if loop == "position":
                error = self.following_error_in(name, variant)
                entry["following_error_in"] = error
                entry["following_error_mil"] = 1e3 * error
            return entry

        def block(variant):
            if getattr(self, variant) is None:
                return None
            entries = {
                name: {loop: loop_entry(variant, name, loop) for loop in LOOP_NAMES}
                for name in self.axis_names
            }
            return {name: entries.get(name, entries["x"]) for name in ("x", "y")}

        return json_ready(
            {
                "design": self.design.as_dict(),
                "machine": self.machine_name,
                "requirement": self.requirement.to_dict(),
                "primary": self.primary,
                "meets_requirement": self.meets_requirement,
                "feed_in_per_s": self.feed_in_per_s,
                "axes_identical": self.axis_names == ("x",),
                "rigid": block("rigid"),
                "spring": block("spring"),
            }
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MarginsResult:
        """The result :meth:`to_dict` gave (without the machine object; its closed-loop
        figures and feed are read back, not recomputed)."""

        names = tuple(next(b for b in (data["rigid"], data["spring"]) if b is not None))
        if data.get("axes_identical", False):
            names = ("x",)

        def variant(block):
            if block is None:
                return None
            return tuple(
                AxisMargins(*(LoopMargins.from_dict(block[name][loop]) for loop in LOOP_NAMES))
                for name in names
            )

        result = cls(
            Design(**data["design"]),
            data["machine"],
            names,
            variant(data["rigid"]),
            variant(data["spring"]),
            StabilityRequirement.from_dict(data["requirement"]),
            data.get("primary", "rigid"),
        )
        if data.get("feed_in_per_s") is not None:
            result._cache["feed"] = float(data["feed_in_per_s"])
        for kind in ("rigid", "spring"):
            for name in names if data[kind] is not None else ():
                loops_ = data[kind][name]
                for loop in LOOP_NAMES:
                    if "kv_per_s" in loops_[loop]:
                        result._cache[(kind, name, loop)] = ClosedLoopFigures.from_dict(
                            loops_[loop]
                        )
        return result

    def plot(
        self,
        path: str | Path | None = None,
        *,
        ax=None,
        spring: bool | None = None,
        hz: bool = False,
        closed_loop: bool = False,
    ):
        """Bode plot of both loops of every axis (see :func:`bode_plot`); ``spring``
        adds the shaft-spring variant (default: when it was computed), ``hz`` draws
        against Hz, ``closed_loop`` adds the closed loops."""
        if self.machine is None:
            raise ValueError("this result has no machine to draw (loaded from JSON)")
        with_spring = self.spring is not None if spring is None else spring
        return bode_plot(
            self.design,
            self.machine,
            path,
            spring=with_spring,
            ax=ax,
            hz=hz,
            closed_loop=closed_loop,
        )


def margins(
    design: Design | str | Path | dict,
    machine: Machine | str | Path = "paper",
    spring: bool = False,
    *,
    requirement: StabilityRequirement | None = None,
    compare: bool = False,
    contour=None,
) -> MarginsResult:
    """Margins of each axis (one entry when both axes are the same machine).

    Parameters
    ----------
    design : Design, mapping, name or path
        As for :func:`hydroservo.evaluate` (``"A"``, a TOML file, a dict).
    machine : Machine, name or path
        Default: the paper's.
    spring : bool
        Make the shaft-spring variant the primary one (the sequence and
        ``meets_requirement``); default the rigid shaft, as the optimizers' constraint.
    requirement : StabilityRequirement, optional
        Minimum margins (default 6 dB and 45 deg).
    compare : bool
        Also compute the other variant (``result.rigid`` and ``result.spring``).
    contour : Contour, name or path, optional
        Whose feed the following error is taken at (default: the paper's, 24 in/min);
        read only when the following error is first asked for.

    Returns
    -------
    MarginsResult
        The margins now; the closed-loop figures (:meth:`MarginsResult.closed_loop`) and
        following errors when first asked for (``to_dict`` asks for all).

    Raises
    ------
    InputError
        A bad design or machine, or an analysis that fails numerically for an axis (see
        :func:`axis_margins`).

    Examples
    --------
    >>> import hydroservo as hs
    >>> result = hs.margins("A")
    >>> result.meets_requirement
    True
    >>> round(result.closed_loop("x", "position").kv, 2)
    31.37
    """
    design = as_design(design)
    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    names = ("x",) if machine.x == machine.y else ("x", "y")
    rigid = _axis_margins(design, machine, False) if (compare or not spring) else None
    with_spring = _axis_margins(design, machine, True) if (compare or spring) else None
    return MarginsResult(
        design,
        machine.name,
        names,
        rigid,
        with_spring,
        requirement or StabilityRequirement(),
        "spring" if spring else "rigid",
        machine,
        contour,
    )


def bode_plot(
    design,
    machine,
    path=None,
    spring: bool = True,
    ax=None,
    *,
    hz: bool = False,
    closed_loop: bool = False,
    marks: bool = True,
):
    """Bode plot of the open velocity and position loops (rigid, and with spring if
    asked), their gain and phase margins marked, and optionally the closed loops.

    A machine whose axes differ (a ``[y]`` or ``[x]`` table) gets the loops of both axes,
    labelled by axis; otherwise the one axis stands for both. Several designs (a mapping
    of label to design, e.g. a study's start and optimum) are overlaid, one line style
    each, labelled by design.

    Parameters
    ----------
    design : Design, name, path, or mapping of str to one of those
    machine : Machine, name or path
    path : str or Path, optional
        Write the figure there.
    spring : bool
        Add the shaft-spring variant (dotted; one design only).
    ax : pair of Axes, optional
        Gain and phase axes (default: a new figure).
    hz : bool
        Frequencies in Hz (default rad/s).
    closed_loop : bool
        Add the closed loops T = L/(1+L) (dash-dotted, labelled "closed").
    marks : bool
        Mark each rigid-shaft open loop's gain margin (at its phase crossover, on the gain
        plot) and phase margin (at its gain crossover, on the phase plot).

    Returns
    -------
    hydroservo.io.plots.Drawn
        Its ``artists`` are the response curves (not the margin marks).
    """
    from hydroservo.io.plots import figure_and_axes, finish

    named = dict(design) if isinstance(design, dict) and not _is_design_mapping(design) else None
    designs = (
        [("", as_design(design))]
        if named is None
        else [(f"{label}: ", as_design(d)) for label, d in named.items()]
    )
    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    fig, (ax_mag, ax_phase) = figure_and_axes(ax, (2, 1), (8.5, 7), sharex=True)
    omega = np.logspace(0, 4.5, 800)
    x = omega / (2 * math.pi) if hz else omega
    variants = [(False, "-")] + ([(True, ":")] if spring and len(designs) == 1 else [])
    design_styles = ("-", "--", "-.", ":")
    axes = [("", machine.x)] if machine.x == machine.y else [("x ", machine.x), ("y ", machine.y)]
    artists, gm_notes, pm_notes = [], [], []
    for d_index, (design_label, d) in enumerate(designs):
        for a, (axis_name, axis) in enumerate(axes):
            for with_spring, style in variants:
                if len(designs) > 1:
                    style = design_styles[d_index % len(design_styles)]
                for k, name in enumerate(("velocity loop", "position loop")):
                    loop = LOOP_NAMES[k]
                    L = loop_frequency_response(axis, d, omega, loop, spring=with_spring)
                    label = design_label + axis_name + name
                    label += " (shaft spring)" if with_spring else ""
                    color = f"C{2 * (d_index * len(axes) + a) + k}"
                    gain = 20 * np.log10(np.abs(L))
                    phase = np.unwrap(np.angle(L)) * 180 / np.pi
                    artists += ax_mag.semilogx(x, gain, style, color=color, label=label)
                    artists += ax_phase.semilogx(x, phase, style, color=color, label=label)
                    if closed_loop and not with_spring:
                        T = loop_frequency_response(axis, d, omega, loop, closed=True)
                        artists += ax_mag.semilogx(
                            x,
                            20 * np.log10(np.abs(T)),
                            "-." if len(designs) == 1 else style,
                            color=color,
                            lw=0.9,
                            alpha=0.7,
                            label=label + " closed",
                        )
                    if marks and not with_spring:
                        gm, pm = _mark_margins(ax_mag, ax_phase, axis, d, loop, color, hz)
                        who = design_label + axis_name + loop
                        gm_notes += [(f"{who}: {gm}", color)] if gm else []
                        pm_notes += [(f"{who}: {pm}", color)] if pm else []
    ax_mag.axhline(0, color="0.5", lw=0.8)
    ax_phase.axhline(-180, color="0.5", lw=0.8)
    ax_mag.set_ylabel("gain (dB)")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)" if hz else "frequency (rad/s)")
    title = "open loops L(jw) (velocity loop cut at the tachometer, position loop at x)"
    if closed_loop:
        title += "; dash-dot: closed loops T = L/(1+L)"
    ax_mag.set_title(title, fontsize=9)
    if marks:
        ax_phase.set_title(
            "bars: gain margin at the phase crossover, phase margin at the gain crossover",
            fontsize=8,
        )
        _margin_notes(ax_mag, gm_notes, upper_right=True)
        _margin_notes(ax_phase, pm_notes)
    ax_mag.set_ylim(max(ax_mag.get_ylim()[0], -120.0), ax_mag.get_ylim()[1])
    ax_mag.legend(fontsize=7, ncol=2 if len(artists) > 8 else 1, loc="lower left")
    ax_mag.grid(alpha=0.3, which="both")
    ax_phase.grid(alpha=0.3, which="both")
    return finish(fig, (ax_mag, ax_phase), artists, path, own=ax is None)


def _is_design_mapping(value: dict) -> bool:
    """A dict of design values (``{"K1": ...}``) rather than of labelled designs."""
    return set(value) <= set(DESIGN_KEYS)


def _mark_margins(ax_mag, ax_phase, axis, design, loop, color, hz: bool) -> tuple[str, str]:
    """Draw one loop's gain margin (a bar from its gain at the phase crossover up to
    0 dB) and phase margin (a bar from -180 deg up to its phase at the gain crossover);
    return their descriptions (the gain margin's, the phase margin's)."""
    num, den = loop_polynomials(axis, design)[LOOP_NAMES.index(loop)]
    m = _loop_margins(num, den)
    scale, unit = (1 / (2 * math.pi), "Hz") if hz else (1.0, "rad/s")
    gm_text = pm_text = ""
    if math.isfinite(m.phase_crossover):
        w = m.phase_crossover * scale
        ax_mag.plot([w, w], [-m.gain_margin_db, 0.0], color=color, lw=2.5, alpha=0.8)
        gm_text = f"GM {m.gain_margin_db:.1f} dB at {w:.4g} {unit}"
    if math.isfinite(m.gain_crossover):
        w = m.gain_crossover * scale
        ax_phase.plot([w, w], [-180.0, -180.0 + m.phase_margin_deg], color=color, lw=2.5, alpha=0.8)
        pm_text = f"PM {m.phase_margin_deg:.1f} deg at {w:.4g} {unit}"
    return gm_text, pm_text


def _margin_notes(ax, notes: list[tuple[str, str]], upper_right: bool = False) -> None:
    """The margins' descriptions stacked in a corner (lower left, or upper right), each in
    its curve's colour."""
    for i, (text, color) in enumerate(notes if upper_right else reversed(notes)):
        ax.text(
            0.99 if upper_right else 0.01,
            0.95 - 0.06 * i if upper_right else 0.03 + 0.06 * i,
            text,
            transform=ax.transAxes,
            fontsize=7,
            color=color,
            ha="right" if upper_right else "left",
            va="top" if upper_right else "bottom",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )
