"""The linearised loops of one axis (docs/model.md section 7): polynomials, transfer
functions and frequency responses of the velocity loop and the position loop.

Rigid shaft (J = JM + JL), no backlash, friction or limits, fixed multiplier:
Gm = w/q, F = K3 (1+T2 s)/(1+T1 s) K4 KQ/(TV s+1), Lv = K5 F Gm (cut at the tachometer),
Lp = K1/(Trf s+1) F Gm/(1+Lv) KG/s (cut at the position feedback, velocity loop closed).
The shaft-spring variant (twist as the state, so no spurious pole-zero pair at 0) is
reported beside them.
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.design import Design
from hydroservo.model.machine import AxisMachine

__all__ = ["LOOP_NAMES", "hz", "loop_polynomials", "loops", "loop_frequency_response"]

LOOP_NAMES = ("velocity", "position")


def hz(omega: float) -> float:
    """A frequency in rad/s as Hz (nan stays nan)."""
    return omega / (2.0 * math.pi)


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

    Parameters
    ----------
    axis : AxisMachine
    design : Design
    spring : bool
        Keep the shaft spring (twist as a state) instead of a rigid shaft.

    Returns
    -------
    (num_v, den_v), (num_p, den_p) : tuples of ndarray
        Polynomials in s, highest power first.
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
