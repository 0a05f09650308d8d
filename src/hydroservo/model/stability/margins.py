"""Gain and phase margins of the open loops (:class:`LoopMargins`, :class:`AxisMargins`,
:func:`axis_margins`) and the minimum margins a design must have
(:class:`StabilityRequirement`, the optimizers' stability constraint)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.design import DESIGN_KEYS, Design
from hydroservo.model.machine import AxisMachine
from hydroservo.model.stability.loops import hz, loop_polynomials

__all__ = [
    "LoopMargins",
    "AxisMargins",
    "StabilityRequirement",
    "loop_margins",
    "axis_margins",
    "MARGIN_CAP_DB",
    "MARGIN_CAP_DEG",
]

# Margins above this are reported as this (no crossover: the margin is unbounded).
MARGIN_CAP_DB = 200.0
MARGIN_CAP_DEG = 360.0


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
    """Margins of the velocity loop and the position loop of one axis.

    Attributes
    ----------
    velocity : LoopMargins
        The velocity loop, cut at the tachometer.
    position : LoopMargins
        The position loop, cut at the position feedback (velocity loop closed).
    """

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
    gain_margin_db : float
        The smallest gain margin each loop must keep, dB.
    phase_margin_deg : float
        The smallest phase margin each loop must keep, deg.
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
        """How far the margins are from the requirement: the optimizers' constraint values.

        Each value is the worst axis's margin less the minimum, over the minimum (or over
        1 dB or 1 deg for a smaller minimum): c >= 0 where it is met. An unstable closed
        loop gives -1 or less.

        Parameters
        ----------
        axes : sequence of AxisMargins
            The margins of each axis (a :class:`~hydroservo.MarginsResult` is one).

        Returns
        -------
        ndarray of shape (4,)
            The normalised slack of the velocity loop's gain margin (dB) and phase margin
            (deg), then of the position loop's, each that of the worst axis (no unit).

        Examples
        --------
        >>> import hydroservo as hs
        >>> hs.StabilityRequirement().slack(hs.margins("A")).round(2)
        array([1.61, 0.4 , 1.25, 0.52])
        """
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
        """Whether every loop of every axis meets the requirement.

        Parameters
        ----------
        axes : sequence of AxisMargins
            The margins of each axis (a :class:`~hydroservo.MarginsResult` is one).

        Returns
        -------
        bool
            True if every closed loop is stable with at least the minimum gain (dB) and
            phase (deg) margins, or if the requirement is not ``enabled``.

        Examples
        --------
        >>> import hydroservo as hs
        >>> result = hs.margins("A")  # velocity loop: 63 deg of phase margin
        >>> hs.StabilityRequirement().met(result)  # 6 dB and 45 deg
        True
        >>> hs.StabilityRequirement(phase_margin_deg=65.0).met(result)
        False
        """
        return (not self.enabled) or bool(np.all(self.slack(axes) >= 0.0))

    def loop_met(self, loop: LoopMargins) -> bool:
        """Whether one loop meets the requirement.

        Parameters
        ----------
        loop : LoopMargins
            The margins of one loop (e.g. :meth:`MarginsResult.loop`).

        Returns
        -------
        bool
            True if its closed loop is stable and both margins are at least the minimum
            (dB, deg), or if the requirement is not ``enabled``.

        Examples
        --------
        >>> import hydroservo as hs
        >>> velocity = hs.margins("A").loop("x", "velocity")  # 63 deg of phase margin
        >>> hs.StabilityRequirement(phase_margin_deg=65.0).loop_met(velocity)
        False
        """
        return (not self.enabled) or (
            loop.closed_loop_stable
            and loop.gain_margin_db >= self.gain_margin_db
            and loop.phase_margin_deg >= self.phase_margin_deg
        )

    def to_dict(self) -> dict:
        """The requirement as plain values that :func:`json.dumps` accepts.

        Returns
        -------
        dict
            ``gain_margin_db`` (dB), ``phase_margin_deg`` (deg) and ``enabled``.
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> StabilityRequirement:
        """Read back a requirement that :meth:`to_dict` wrote.

        Parameters
        ----------
        data : dict
            ``gain_margin_db`` (dB) and ``phase_margin_deg`` (deg); ``enabled`` is
            optional (default True).

        Returns
        -------
        StabilityRequirement

        Raises
        ------
        InputError
            If a margin is negative or beyond its upper bound.
        """
        return cls(
            float(data["gain_margin_db"]),
            float(data["phase_margin_deg"]),
            bool(data.get("enabled", True)),
        )


def loop_margins(num, den) -> LoopMargins:
    """Margins, crossovers and closed-loop poles of one open loop ``num/den``
    (polynomials in s, highest power first, as :func:`loop_polynomials` gives them).

    Returns
    -------
    LoopMargins
        Margins beyond ``MARGIN_CAP_DB`` / ``MARGIN_CAP_DEG`` (no crossover) read as the cap.
    """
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

    Parameters
    ----------
    axis : AxisMachine
    design : Design
    spring : bool
        Keep the shaft spring (twist as a state) instead of a rigid shaft.

    Returns
    -------
    AxisMargins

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
            result = AxisMargins(loop_margins(*lv), loop_margins(*lp))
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
