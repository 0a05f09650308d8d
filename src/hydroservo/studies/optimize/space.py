"""The search space: the design parameters in log-scaled coordinates with bounds.

u_i = ln(p_i / p_i,start): the parameters span six orders of magnitude, so steps are
relative. Bounds default to a factor 10 either way of the start. Extra parameters are
linear coordinates; those named in ``design.COMPENSATION_KEYS`` (``--options
ff,backlash,quadrant,ccc``, :func:`compensation_extra`; on an SI drive the keys of
``controllers.compensation.COMPENSATION_OPTIONS``) are the controller's compensations
and go into the design, the others to a command builder.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.controllers.compensation import COMPENSATION_OPTIONS as DRIVE_OPTIONS
from hydroservo.model.design import COMPENSATION_KEYS, COMPENSATION_OPTIONS, DESIGN_KEYS, Design

__all__ = [
    "ParameterSpace",
    "parse_bounds",
    "parse_options",
    "compensation_extra",
    "design_keys",
]

DEFAULT_FACTOR = 10.0

# (start when off, low, high) of each compensation key in the searched space; the backlash
# compensation's bounds are fractions of the machine's lost motion 2*thetaD*KG (x axis).
COMPENSATION_RANGES = {
    "FF1": (0.0, 0.0, 1.2),
    "FF2": (0.0, -2.0, 2.0),
    "backlash_in": (0.0, 0.0, 1.5),  # x lost motion
    "backlash_ramp_s": (0.05, 0.0, 0.3),
    "quadrant_gain_s": (0.0, 0.0, 1.0),
    "quadrant_tau_s": (0.05, 0.002, 0.3),
    "quadrant_hold_s": (0.0, 0.0, 0.3),
    "quadrant_max_in_per_s": (0.0, 0.0, 0.2),
    "ccc_gain": (0.0, 0.0, 1.0),
    "ccc_integral_per_s": (0.0, 0.0, 50.0),
}
# The same on an SI drive (m, s, m/s): the backlash compensation's bounds are fractions
# of the x axis's plant backlash (``DRIVE_BACKLASH_M`` where it has none; up to twice it: an
# axis read at the motor loses the screw's stretch under the friction too), the pulse's
# within the drive's faster loops (tau 1 ms .. 0.1 s, at most 5 mm/s).
DRIVE_COMPENSATION_RANGES = {
    "backlash_m": (0.0, 0.0, 2.0),  # x backlash (read at the motor: with the stretch)
    "quadrant_gain_s": (0.0, 0.0, 1.0),
    "quadrant_tau_s": (0.01, 0.001, 0.1),
    "quadrant_hold_s": (0.0, 0.0, 0.1),
    "quadrant_max_m_per_s": (0.0, 0.0, 0.005),
    "ccc_gain": (0.0, 0.0, 1.0),
    "ccc_integral_per_s": (0.0, 0.0, 50.0),
}
DRIVE_BACKLASH_M = 20e-6  # a worn nut's lost motion, the range of a plant without any
# Every compensation key (the paper's and the drives'): extra coordinates of the design.
TUNED_KEYS = frozenset(COMPENSATION_KEYS) | {k for ks in DRIVE_OPTIONS.values() for k in ks}


def parse_options(text: str | None) -> tuple[str, ...]:
    """``"ff,ccc"`` -> ``("ff", "ccc")`` (CLI ``--options``); unknown names raise InputError."""
    names = tuple(n.strip() for n in (text or "").split(",") if n.strip())
    for name in names:
        if name not in COMPENSATION_OPTIONS:
            raise InputError(
                f"--options: unknown compensation '{name}' "
                f"(known: {', '.join(COMPENSATION_OPTIONS)})"
            )
    return tuple(dict.fromkeys(names))


def compensation_extra(
    options, start: Design, machine=None
) -> dict[str, tuple[float, float, float]]:
    """The extra parameters (start, low, high, scale) that tune the compensations
    ``options``, each coordinate a fraction of its range (scale = high - low), so that an
    optimizer's steps suit every key alike.

    Each starts at the start design's value when it is on there, else off (``ramp`` and
    ``tau`` at 0.05 s); ``backlash_in`` spans 0 .. 1.5 times the machine's lost motion.
    On an SI drive (``DriveDesign``) the options are ``backlash``, ``quadrant`` and
    ``ccc`` (:data:`DRIVE_COMPENSATION_RANGES`; ``backlash_m`` up to twice the x
    axis's plant backlash); its feedforward is its controller's own.
    """
    from hydroservo.model.machine import lost_motion_in

    if not isinstance(start, Design):
        return _drive_extra(options, start, machine)
    lost = lost_motion_in(machine.x) if machine is not None else 0.004
    extra = {}
    for option in options:
        for key in COMPENSATION_OPTIONS[option]:
            off, low, high = COMPENSATION_RANGES[key]
            if key == "backlash_in":
                low, high = low * lost, high * lost
            value = float(getattr(start, key)) or off
            extra[key] = (min(max(value, low), high), low, high, high - low)
    return extra


def _drive_extra(options, start, machine) -> dict[str, tuple[float, float, float, float]]:
    """:func:`compensation_extra` of an SI drive's design."""
    extra = {}
    for option in options:
        if option not in DRIVE_OPTIONS:
            raise InputError(
                f"--options: '{option}' is one of the paper's compensations; an SI drive "
                f"tunes {', '.join(DRIVE_OPTIONS)} (its feedforward is its controller's: "
                "--parameters ff_velocity,...)"
            )
        for key in DRIVE_OPTIONS[option]:
            off, low, high = DRIVE_COMPENSATION_RANGES[key]
            if key == "backlash_m":
                gap = getattr(machine.x.plant, "backlash", 0.0) if machine is not None else 0.0
                low, high = low * (gap or DRIVE_BACKLASH_M), high * (gap or DRIVE_BACKLASH_M)
            value = float(getattr(start.compensation, key)) or off
            extra[key] = (min(max(value, low), high), low, high, high - low)
    return extra


def _start_values(start, keys) -> np.ndarray:
    """The start's values of the log-scaled keys (each positive and finite)."""
    if isinstance(start, Design):
        return start.as_array()
    p0 = []
    for key in keys:
        try:
            value = _value(start, key)
        except (AttributeError, TypeError):
            raise InputError(f"parameters: '{key}' is not a number of the design") from None
        if not (math.isfinite(value) and value > 0):
            raise InputError(
                f"parameters: '{key}' starts at {value:g}: only positive finite values are "
                "tuned (log-scaled)"
            )
        p0.append(value)
    return np.array(p0, dtype=np.float64)


def parse_bounds(items: list[str] | None, keys=DESIGN_KEYS) -> dict[str, tuple[float, float]]:
    """``["K3=100:10000", ...]`` -> ``{"K3": (100.0, 10000.0)}`` (CLI ``--bound``).

    Parameters
    ----------
    items : list of str, optional
        ``KEY=LOW:HIGH`` items: a design key, positive finite numbers, LOW below HIGH.
    keys : tuple of str
        The keys bounds may be given for (default the paper's five).

    Returns
    -------
    dict
        ``{key: (low, high)}``.

    Raises
    ------
    InputError
        Naming ``--bound`` and the item: malformed, an unknown key, a key given twice,
        a bound that is not a positive number, LOW not below HIGH.
    """
    bounds = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        low, colon, high = text.partition(":")
        try:
            if not sep or not colon:
                raise ValueError
            pair = (float(low), float(high))
        except ValueError:
            raise InputError(
                f"--bound {item!r}: expected KEY=LOW:HIGH, e.g. K3=100:10000"
            ) from None
        if key not in keys:
            raise InputError(
                f"--bound {item!r}: unknown parameter '{key}' (known: {', '.join(keys)})"
            )
        if key in bounds:
            raise InputError(f"--bound {item!r}: bounds of '{key}' given twice")
        if not all(math.isfinite(v) and v > 0 for v in pair):
            raise InputError(f"--bound {item!r}: bounds must be positive numbers")
        if not pair[0] < pair[1]:
            raise InputError(f"--bound {item!r}: the lower bound must be below the upper")
        bounds[key] = pair
    return bounds


def design_keys(design) -> tuple[str, ...]:
    """The keys a space around ``design`` tunes by default: the paper's five, or the loop
    gains an SI drive controller declares (its class's ``LOOP_GAINS``: the cascade's Kv,
    Kp, Tn, the PID's P, I, D, the cylinder's Kv and pressure_gain) of those that start
    above 0 and finite (the search is log-scaled)."""
    if isinstance(design, Design):
        return DESIGN_KEYS
    gains = type(design.x).LOOP_GAINS
    return tuple(k for k in gains if 0 < getattr(design.x, k) < math.inf)


def _value(design, key: str) -> float:
    """A design's value by key (an SI drive design's: its x axis's controller's)."""
    return float(getattr(design if isinstance(design, Design) else design.x, key))


def _values(design, keys) -> np.ndarray:
    return np.array([_value(design, k) for k in keys], dtype=np.float64)


@dataclass(frozen=True)
class ParameterSpace:
    """Log-scaled coordinates around a start design, with per-parameter bounds: where
    the optimizers search (u = ln(p/p_start) for each design value).

    Build one with :meth:`from_bounds` (or :meth:`around`), which checks the bounds.

    Parameters
    ----------
    start : Design or DriveDesign
        The design at u = 0.
    lower, upper : ndarray
        Bounds of each coordinate (scaled: ln(bound/start) for the design's values).
    extra : tuple of tuple
        Parameters beyond the design, each ``(name, start value[, scale])``: linear
        coordinates, value = start + scale*u (scale 1 unless given; the compensations'
        coordinates are fractions of their range).
    keys : tuple of str
        The log-scaled coordinates: the paper's five design keys, or an SI drive
        controller's positive values (set on both axes alike).
    """

    start: Design
    lower: np.ndarray
    upper: np.ndarray
    # (name, start value[, scale]): linear coordinates, value = start + scale*u (scale 1
    # unless given; the compensations' coordinates are fractions of their range)
    extra: tuple[tuple, ...] = ()
    keys: tuple[str, ...] = DESIGN_KEYS

    @property
    def dimension(self) -> int:
        """Number of coordinates (the design parameters plus any extra ones)."""
        return len(self.keys) + len(self.extra)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names: the design keys, the start's compensations that stay fixed,
        then the extra ones (the coordinates: the design keys and the extra ones)."""
        return tuple(self.parameters(np.zeros(self.dimension)))

    def extras(self, u: np.ndarray) -> dict[str, float]:
        """The values of the extra parameters at some coordinates.

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        dict
            Each extra parameter's value (start value + scale * coordinate).
        """
        n = len(self.keys)
        return {
            e[0]: float(e[1] + (e[2] if len(e) > 2 else 1.0) * u[n + i])
            for i, e in enumerate(self.extra)
        }

    @property
    def command_extra(self) -> bool:
        """True if some extra parameter is for a command builder (not a compensation)."""
        return any(e[0] not in TUNED_KEYS for e in self.extra)

    def command_extras(self, u: np.ndarray) -> dict[str, float]:
        """The extra parameters a command builder takes (not compensations).

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        dict
            Their values by name.
        """
        return {k: v for k, v in self.extras(u).items() if k not in TUNED_KEYS}

    def parameters(self, u: np.ndarray) -> dict[str, float]:
        """Every parameter's value at some coordinates.

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        dict
            The values by name, in :attr:`names` order, in their own units.
        """
        design = self.design(u)
        extras = self.extras(u)
        fixed = {k: v for k, v in design.compensations.items() if k not in extras}
        return {**{k: _value(design, k) for k in self.keys}, **fixed, **extras}

    def values(self, u: np.ndarray) -> np.ndarray:
        """Every parameter's value at some coordinates, as an array.

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        ndarray
            The values in :attr:`names` order, in their own units.
        """
        return np.array(list(self.parameters(u).values()), dtype=float)

    @classmethod
    def from_bounds(
        cls,
        start,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        factor: float = DEFAULT_FACTOR,
        extra: Mapping[str, tuple[float, float, float]] | None = None,
        keys: tuple[str, ...] | None = None,
    ) -> ParameterSpace:
        """Build the space around a start given in any form.

        Parameters
        ----------
        start : Design, mapping, str or Path
            The start design (a Design, the five values, or a design's name or path).
        bounds : mapping, optional
            ``{key: (low, high)}`` in the parameters' own units; a key left out gets
            ``start / factor .. start * factor``.
        factor : float
            Default bound factor.
        extra : mapping, optional
            Parameters beyond the design, ``{name: (start, low, high[, scale])}`` (see
            :meth:`around`).
        keys : tuple of str, optional
            The log-scaled coordinates (see :meth:`around`).

        Returns
        -------
        ParameterSpace
            The space; see :meth:`around`.
        """
        from hydroservo.model.design import as_design

        return cls.around(as_design(start), bounds, factor, extra, keys)

    @classmethod
    def around(
        cls,
        start: Design,
        bounds: Mapping[str, tuple[float, float]] | None = None,
        factor: float = DEFAULT_FACTOR,
        extra: Mapping[str, tuple[float, float, float]] | None = None,
        keys: tuple[str, ...] | None = None,
    ) -> ParameterSpace:
        """Build the space around a start design.

        Parameters
        ----------
        start : Design or DriveDesign
            The design at u = 0.
        bounds : mapping, optional
            ``{key: (low, high)}`` in the parameters' own units; a key left out gets
            ``start / factor .. start * factor``.
        factor : float
            Default bound factor (> 1).
        extra : mapping, optional
            Parameters beyond the design, ``{name: (start, low, high)}``, in linear
            coordinates (e.g. a feedforward gain that starts at 0); a fourth value is the
            coordinate's scale (value = start + scale*u).
        keys : tuple of str, optional
            The log-scaled coordinates (default ``design_keys(start)``; an SI drive design
            may name any of its controller's values that are positive and finite at the
            start).

        Returns
        -------
        ParameterSpace
            The space.

        Raises
        ------
        InputError
            For a bad bound or an unknown parameter, naming it.
        """
        keys = design_keys(start) if keys is None else tuple(keys)
        if isinstance(start, Design) and keys != DESIGN_KEYS:
            raise InputError(f"parameters: the paper's design tunes {', '.join(DESIGN_KEYS)}")
        bounds = dict(bounds or {})
        for key in bounds:
            if key not in keys:
                raise InputError(f"bounds: unknown parameter '{key}' (known: {', '.join(keys)})")
        if not (math.isfinite(factor) and factor > 1.0):
            raise InputError(f"bound_factor: must be a number > 1, got {factor!r}")
        p0 = _start_values(start, keys)
        lower, upper = np.empty(len(keys)), np.empty(len(keys))
        for i, key in enumerate(keys):
            low, high = bounds.get(key, (p0[i] / factor, p0[i] * factor))
            if not (math.isfinite(low) and math.isfinite(high) and low > 0 and high > 0):
                raise InputError(f"bounds of '{key}': must be positive numbers, got {low}:{high}")
            if low > high:
                raise InputError(f"bounds of '{key}': lower {low:g} is above upper {high:g}")
            if not (low <= p0[i] <= high):
                raise InputError(
                    f"start value {key} = {p0[i]:g} lies outside its bounds {low:g}:{high:g}"
                )
            lower[i], upper[i] = math.log(low / p0[i]), math.log(high / p0[i])
        extras = []
        for name, (value, low, high, *scaled) in (extra or {}).items():
            if not low <= value <= high:
                raise InputError(f"extra parameter '{name}': start {value} outside {low}:{high}")
            scale = float(scaled[0]) if scaled else 1.0
            extras.append((name, float(value), scale) if scaled else (name, float(value)))
            lower = np.append(lower, (low - value) / scale)
            upper = np.append(upper, (high - value) / scale)
        return cls(start, lower, upper, tuple(extras), keys)

    def design(self, u: np.ndarray) -> Design:
        """The design at some coordinates.

        ``math.exp`` element by element: numpy's own SIMD exp (AVX-512 machines) rounds
        otherwise than the C library, and a design must not depend on the CPU (see
        :mod:`hydroservo.studies.optimize.exact`).

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        Design or DriveDesign
            The design there, with the start's compensations and those the extra
            coordinates tune.
        """
        scaled = np.asarray(u, dtype=float)[: len(self.keys)]
        values = _values(self.start, self.keys) * np.array([math.exp(x) for x in scaled])
        tuned = {k: v for k, v in self.extras(u).items() if k in TUNED_KEYS}
        if not isinstance(self.start, Design):  # an SI drive design: both axes alike
            return self.start.replace(**dict(zip(self.keys, map(float, values))), **tuned)
        return Design(
            **dict(zip(DESIGN_KEYS, map(float, values))), **{**self.start.compensations, **tuned}
        )

    def coordinates(self, design: Design) -> np.ndarray:
        """The scaled coordinates of a design (``math.log``: the same bits on every CPU).

        Parameters
        ----------
        design : Design or DriveDesign
            A design of the space.

        Returns
        -------
        ndarray
            u = ln(p/p_start) of its log-scaled values.
        """
        ratios = _values(design, self.keys) / _values(self.start, self.keys)
        return np.array([math.log(r) for r in ratios])

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Move coordinates into the bounds.

        Parameters
        ----------
        u : ndarray
            Scaled coordinates: u = ln(p/p_start) for the design's values, then the extra
            parameters' linear coordinates.

        Returns
        -------
        ndarray
            ``u`` with each coordinate clipped to its bounds.
        """
        return np.minimum(np.maximum(u, self.lower), self.upper)

    def bounds_dict(self) -> dict[str, list[float]]:
        """The bounds of the design's values.

        Returns
        -------
        dict
            ``{key: [low, high]}`` in the parameters' own units.
        """
        p0 = _values(self.start, self.keys)
        return {
            k: [float(p0[i] * math.exp(self.lower[i])), float(p0[i] * math.exp(self.upper[i]))]
            for i, k in enumerate(self.keys)
        }
