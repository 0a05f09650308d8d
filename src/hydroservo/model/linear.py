"""Linearised servo axis: state-space model and the loops of docs/model.md section 7.

The full linear model keeps the shaft spring and has the kernel's 8 states
``[ef, z, iv, P, wM, thM, wL, thL]`` (no backlash, friction or limits: the response the
nonlinear kernel must reproduce when those are removed).
"""

from __future__ import annotations

import numpy as np

from hydroservo.model.design import Design
from hydroservo.model.machine import AxisMachine

__all__ = ["axis_state_space", "fastest_rate"]


def axis_state_space(axis: AxisMachine, design: Design):
    """State-space matrices (A, B, C, D) of one axis from command xc to slide position x.

    The shaft spring acts on the whole twist thM - thL (no dead zone), the load has no
    Coulomb friction and the flow and pressure limits are absent; everything else is the
    model of docs/model.md section 1.

    Returns
    -------
    A : ndarray, shape (8, 8)
    B : ndarray, shape (8, 1)
    C : ndarray, shape (1, 8)
    D : ndarray, shape (1, 1)
    """
    m, d = axis, design
    A = np.zeros((8, 8))
    B = np.zeros((8, 1))
    EF, Z, IV, P, WM, THM, WL, THL = range(8)
    A[EF, EF] = -1.0 / m.Trf
    A[EF, THL] = -m.KG / m.Trf
    B[EF, 0] = 1.0 / m.Trf
    # ve = K1 ef - K5 wM ; dz = (ve - z)/T1 ; ull = z + T2 dz
    ve = np.zeros(8)
    ve[EF], ve[WM] = d.K1, -m.K5
    dz = (ve - np.eye(8)[Z]) / d.T1
    A[Z] = dz
    ull = np.eye(8)[Z] + d.T2 * dz
    A[IV] = (d.K3 * ull - np.eye(8)[IV]) / m.TV
    flow = m.K4 * m.KQ
    A[P, IV] = flow * m.B / m.V
    A[P, WM] = -m.dm * m.B / m.V
    A[P, P] = -d.Lm * m.B / m.V
    A[WM, P] = m.dm / m.JM
    A[WM, WM] = -(m.alpha + m.alphaB) / m.JM
    A[WM, WL] = m.alphaB / m.JM
    A[WM, THM] = -m.KS / m.JM
    A[WM, THL] = m.KS / m.JM
    A[THM, WM] = 1.0
    A[WL, THM] = m.KS / m.JL
    A[WL, THL] = -m.KS / m.JL
    A[WL, WM] = m.alphaB / m.JL
    A[WL, WL] = -m.alphaB / m.JL
    A[THL, WL] = 1.0
    C = np.zeros((1, 8))
    C[0, THL] = m.KG
    return A, B, C, np.zeros((1, 1))


def fastest_rate(axis: AxisMachine, design: Design) -> float:
    """Largest eigenvalue magnitude of the linearised axis, 1/s (sets the stable time step)."""
    A = axis_state_space(axis, design)[0]
    return float(np.max(np.abs(np.linalg.eigvals(A))))
