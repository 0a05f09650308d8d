"""Margins and frequency responses of discrete loops given as state space (the sampled
drive axes, :mod:`~hydroservo.model.stability.drive_linear`).

The margins are found on the loop's own frequency response ``L(e^{jwT})`` up to the
Nyquist frequency (a dense logarithmic grid, each crossing refined by bisection), not by
python-control's ``stability_margins``: a sampled velocity loop measures speed as the
encoder's difference over a cycle, whose zero at z = 1 cancels the motor angle's pole
there, and the polynomial method stumbles on that cancellation (its frequency-response
fallback reported crossovers the response does not have).
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.model.stability.margins import MARGIN_CAP_DB, MARGIN_CAP_DEG, LoopMargins

__all__ = ["frequency_response", "discrete_margins", "discrete_poles", "grid", "GRID_POINTS"]

GRID_POINTS = 3000
LOWEST_HZ = 1e-3  # the grid starts here (a loop's crossovers lie far above)


def frequency_response(system, omega) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` at ``z = exp(j w T)`` of a discrete SISO system.

    Parameters
    ----------
    system : control.StateSpace
        Discrete (``system.dt`` its period, s).
    omega : array_like
        Frequencies, rad/s.

    Returns
    -------
    ndarray of complex
    """
    a, b, c, d = (np.asarray(m, dtype=float) for m in (system.A, system.B, system.C, system.D))
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    z = np.exp(1j * omega * system.dt)
    n = a.shape[0]
    lhs = z[:, None, None] * np.eye(n)[None] - a[None]
    rhs = np.broadcast_to(b.astype(complex), (omega.size, n, 1))
    x = np.linalg.solve(lhs, rhs)
    return (c[None] @ x)[:, 0, 0] + d[0, 0]


def grid(period: float) -> np.ndarray:
    """The frequencies the loops are searched on, rad/s: log-spaced up to Nyquist."""
    nyquist = math.pi / period
    return np.geomspace(2 * math.pi * LOWEST_HZ, nyquist * (1 - 1e-9), GRID_POINTS)


def _refine(f, lo: float, hi: float) -> float:
    """The root of f between lo and hi (a sign change), by bisection on log w."""
    u, v = math.log(lo), math.log(hi)
    f_u = f(lo)
    for _ in range(60):
        m = 0.5 * (u + v)
        f_m = f(math.exp(m))
        if (f_m > 0) == (f_u > 0):
            u, f_u = m, f_m
        else:
            v = m
    return math.exp(0.5 * (u + v))


def _wrap(deg: float) -> float:
    """An angle in (-180, 180], deg."""
    return deg - 360.0 * math.ceil((deg - 180.0) / 360.0)


def discrete_poles(a: np.ndarray, period: float, rigid: int = 0) -> tuple[tuple, bool]:
    """A closed loop's poles as ``log(z)/T`` (1/s) and whether it is stable.

    Parameters
    ----------
    a : ndarray
        The closed loop's system matrix.
    period : float
        s.
    rigid : int
        Poles at z = 1 to leave out: the axis's free position, when the loop leaves it
        free (a velocity loop with the position loop open).

    Returns
    -------
    poles : tuple of complex
        Without the poles at z = 0 (pure delays: no continuous counterpart).
    stable : bool
        All the poles (but the left-out ones) inside the unit circle.
    """
    z = np.linalg.eigvals(a)
    for _ in range(rigid):
        k = int(np.argmin(np.abs(z - 1.0)))
        if abs(z[k] - 1.0) < 1e-6:
            z = np.delete(z, k)
    stable = bool(np.all(np.abs(z) < 1.0))
    kept = z[np.abs(z) > 1e-12]
    return tuple(complex(p) for p in np.log(kept.astype(complex)) / period), stable


def discrete_margins(loop, closed_a: np.ndarray, rigid: int = 0) -> LoopMargins:
    """Gain and phase margins of a discrete open loop ``L`` and its closed loop's poles.

    Parameters
    ----------
    loop : control.StateSpace
        The open loop (negative feedback: the closed loop is L/(1+L)).
    closed_a : ndarray
        The closed loop's system matrix (for its poles).
    rigid : int
        See :func:`discrete_poles`.

    Returns
    -------
    LoopMargins
        The smallest phase margin over the gain crossovers, each the phase the loop may
        lose or gain there before it passes through -1 (a crossover at a resonance may
        lie on either side), and the smallest gain margin over the phase crossovers where
        |L| < 1 (the gain the loop may still rise by); the caps without a crossover.
        Whether the closed loop is stable is its poles' word (``closed_loop_stable``).
    """
    period = float(loop.dt)
    omega = grid(period)
    response = frequency_response(loop, omega)
    magnitude = np.abs(response)

    def gain_minus_one(w):
        return float(np.abs(frequency_response(loop, [w])[0])) - 1.0

    def imaginary(w):
        return float(frequency_response(loop, [w])[0].imag)

    phase_margin, gain_crossover = MARGIN_CAP_DEG, math.nan
    for k in np.flatnonzero(np.diff(np.sign(magnitude - 1.0)) != 0):
        w = _refine(gain_minus_one, omega[k], omega[k + 1])
        pm = abs(_wrap(math.degrees(np.angle(frequency_response(loop, [w])[0])) + 180.0))
        if pm < phase_margin:
            phase_margin, gain_crossover = pm, w
    gain_margin, phase_crossover = MARGIN_CAP_DB, math.nan
    for k in np.flatnonzero(np.diff(np.sign(response.imag)) != 0):
        if response.real[k] >= 0 and response.real[k + 1] >= 0:
            continue
        w = _refine(imaginary, omega[k], omega[k + 1])
        value = frequency_response(loop, [w])[0]
        if value.real < 0 and abs(value) < 1.0:
            gm = -20.0 * math.log10(abs(value))
            if gm < gain_margin:
                gain_margin, phase_crossover = gm, w
    poles, stable = discrete_poles(closed_a, period, rigid)
    return LoopMargins(
        float(min(gain_margin, MARGIN_CAP_DB)),
        float(phase_margin),
        phase_crossover,
        gain_crossover,
        stable,
        poles,
    )
