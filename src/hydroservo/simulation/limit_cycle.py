"""The verdicts of a run that may end in a sustained oscillation (a limit cycle), as both
runs give them: at the end of a rapid's settle, and in the lead-out simulated on past the
end of the run (:mod:`hydroservo.scoring.oscillation` finds the swings; the one-piece run,
:class:`~hydroservo.simulation.run.Simulation`, and the streamed one,
:class:`~hydroservo.simulation.stream.StreamedRun`, gather them their own way)."""

from __future__ import annotations

import math

import numpy as np

from hydroservo.model import kernel
from hydroservo.scoring import oscillation as osc
from hydroservo.simulation.prepared import MAX_DEVIATION

__all__ = ["SETTLE_EDGE_STEPS", "lead_out_end", "settle_oscillation", "lead_out_oscillation"]

# A rapid's settle is checked for a limit cycle up to this many steps before it ends: a
# sample nearer the end has the next segment's start in its command-velocity difference.
SETTLE_EDGE_STEPS = 2


def lead_out_end(t_end: float, half_period: float) -> float:
    """How far a run still swinging at ``t_end`` (s) is simulated on, s: long enough for
    ``osc.EXTENSION_HALF_PERIODS`` of its half-periods, at least ``osc.MIN_EXTENSION``."""
    return t_end + max(osc.MIN_EXTENSION, osc.EXTENSION_HALF_PERIODS * half_period)


def settle_oscillation(
    axis: str, amplitude: float, half_period: float, dwell: float, stop: float
) -> osc.Oscillation:
    """The oscillation found at the end of a rapid's settle.

    Parameters
    ----------
    axis : {"x", "y"}
    amplitude : float
        Largest velocity error in the settle's last half, in/s.
    half_period : float
        Time between the last two reversals, s.
    dwell, stop : float
        The settle's length and when it ends, s.

    Returns
    -------
    Oscillation
    """
    return osc.Oscillation(
        axis,
        amplitude,
        2.0 * half_period,
        f"at the end of the {dwell:g} s settle after the rapid that ends at t = {stop:.4g} s",
    )


def lead_out_oscillation(
    axis: str,
    threshold: float,
    t_end: float,
    t_to: float,
    status: int,
    t: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    xc: np.ndarray,
    yc: np.ndarray,
) -> osc.Oscillation | None:
    """Whether the lead-out, simulated on from ``t_end`` to ``t_to`` with nothing left to
    excite it, confirms a sustained oscillation of ``axis``.

    Parameters
    ----------
    axis : {"x", "y"}
    threshold : float
        The velocity error that counts as a swing, in/s (``osc.threshold``).
    t_end, t_to : float
        End of the run and of its lead-out (:func:`lead_out_end`), s.
    status : int
        How the lead-out's simulation ended (a key of ``kernel.STATUS``).
    t, vx, vy, xc, yc : ndarray
        The lead-out's samples: time (s), slide velocities (in/s), command (in).

    Returns
    -------
    Oscillation or None
        A run that diverged in its lead-out, or still swings in its second half; None if
        it settles.
    """
    if status == kernel.DIVERGED:
        return osc.Oscillation(
            axis,
            math.nan,
            math.nan,
            f"{MAX_DEVIATION:g} in off the command {t[-1] - t_end:.3g} s after the end of the run",
        )
    u = dict(zip(osc.AXES, osc.velocity_errors(t, vx, vy, xc, yc)))[axis]
    found = osc.sustained_after(t, u, threshold, 0.5 * (t_end + t_to), t_to)
    if found is None:
        return None
    return osc.Oscillation(
        axis,
        *found,
        f"{t_to - t_end:.3g} s after the end of the run, with nothing left to excite it",
    )
