"""What the plants driven by a motor current share (the ball screw, the linear motor): the
current in their state, and the integration rate their current loop and mechanics set."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CurrentDriven"]


class CurrentDriven:
    """A plant whose state holds the motor current at ``CURRENT_STATE`` (a class constant)
    behind a current loop of ``current_bandwidth_hz``."""

    CURRENT_STATE: int

    def integration_rate(self) -> float:
        """The rate the kernel's Runge-Kutta steps must resolve, 1/s: the fastest mode of
        the linear limit's mechanics, or half the current loop's bandwidth (the kernel
        integrates the loop exactly; its stages only take the current's change within a
        step by Simpson's rule, 1e-4 of it at this rate), whichever is faster."""
        a = self.linear_limit().state_space()[0]
        keep = [k for k in range(a.shape[0]) if k != self.CURRENT_STATE]
        mechanics = float(np.max(np.abs(np.linalg.eigvals(a[np.ix_(keep, keep)]))))
        return max(mechanics, math.pi * self.current_bandwidth_hz)

    def current(self, state: np.ndarray) -> float:
        """The motor current (A)."""
        return float(state[self.CURRENT_STATE])
