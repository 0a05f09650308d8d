"""The linearised closed loop of an axis and its regularised inverse, applied to signals.

T(s) is the command-to-slide transfer function of the full linear axis model (shaft
spring kept, no backlash, friction or limits: ``linear.axis_state_space``); of an SI drive
axis the discrete closed position loop of its linear limit at ``e^{j omega T}``
(:mod:`hydroservo.studies.response_linear`). Its inverse
is improper, so it is regularised: L = conj(T) / (|T|^2 + beta), then low-passed by a
zero-phase filter Q. Applied to a whole signal in the frequency domain this is the
zero-phase (ZPETC-like) inverse; truncated to a finite preview it is causal with that
preview.
"""

from __future__ import annotations

import numpy as np

from hydroservo.model.axes import DriveAxis
from hydroservo.model.design import Design
from hydroservo.model.linear import axis_state_space
from hydroservo.model.machine import AxisMachine

__all__ = ["closed_loop_response", "inverse_filter", "apply_filter"]


def closed_loop_response(axis: AxisMachine, design: Design, omega: np.ndarray) -> np.ndarray:
    """T(j omega) of one axis from command to slide position (an SI drive axis:
    ``design`` is its controller)."""
    if isinstance(axis, DriveAxis):
        from hydroservo.studies.response_linear import DriveLinearAxis

        return DriveLinearAxis(axis, design).closed_loop(omega)
    A, B, C, _ = axis_state_space(axis, design)
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(1j * w * eye - A, B))[0, 0] for w in omega])


def inverse_filter(
    axis: AxisMachine,
    design: Design,
    n: int,
    dt: float,
    beta: float,
    cutoff_hz: float,
    order: int = 4,
) -> np.ndarray:
    """Frequency response (rfft layout, length n//2 + 1) of Q * regularised inverse of T
    (an SI drive axis: ``design`` is its controller)."""
    omega = 2 * np.pi * np.fft.rfftfreq(n, dt)
    T = closed_loop_response(axis, design, omega)
    L = np.conj(T) / (np.abs(T) ** 2 + beta)
    Q = 1.0 / np.sqrt(1.0 + (omega / (2 * np.pi * cutoff_hz)) ** (2 * order))
    return L * Q


def apply_filter(signal: np.ndarray, response: np.ndarray, n: int) -> np.ndarray:
    """Filter a finite signal with a zero-phase frequency response (rfft length n).

    The straight line through the signal's end points is taken out first and added back
    unfiltered (the filter's DC gain is 1), so the zero padding leaves no step at the
    ends to ring on.
    """
    m = signal.size
    line = np.linspace(signal[0], signal[-1], m)
    rest = np.fft.irfft(np.fft.rfft(signal - line, n) * response, n)[:m]
    return line + rest
