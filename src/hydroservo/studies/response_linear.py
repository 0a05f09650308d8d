"""The linear model a response of one axis is predicted by (:mod:`hydroservo.studies.response`),
for each kind of axis: :func:`linear_axis` gives, for an axis of a machine's linear limit,
what the response needs of its linearisation through one interface.

- :class:`PaperLinearAxis`: the paper's servo, continuous: the state space of
  :func:`hydroservo.model.linear.axis_state_space`, simulated by ``scipy.signal.lsim`` from
  the linear limit's steady state (what the responses did before the axis was a choice).
- :class:`DriveLinearAxis`: an SI drive axis under its sampled controller, discrete: the
  exact discretisation of :mod:`hydroservo.model.stability.drive_linear`, stepped cycle by
  cycle on the command as the controller samples it; the response's time step must then be
  a whole number of velocity cycles (the nonlinear trace is compared at cycle instants).

Units: the command and positions in inches (the contour's unit; the drive model is SI
inside, converted at this edge), time in s, frequencies in rad/s.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model.axes import LENGTH_UNIT_M, DriveAxis

__all__ = [
    "PaperLinearAxis",
    "DriveLinearAxis",
    "linear_axis",
    "settling_time",
    "SETTLING_TIME_CONSTANTS",
]

# The transient is taken as settled after this many time constants of the slowest
# closed-loop pole of the linear axis (e^-8 = 0.03 %).
SETTLING_TIME_CONSTANTS = 8.0
# A sampled closed loop's steady lag behind a ramp is read from its response this far
# below its Nyquist frequency (T = 1 - j w lag + O(w^2): relative error ~1e-12).
LAG_FREQUENCY_FRACTION = 1e-6


def _settling(rates: np.ndarray) -> float:
    """``SETTLING_TIME_CONSTANTS`` over the slowest decay rate (inf if one is not > 0)."""
    if rates.size == 0:
        return 0.0
    if np.any(rates <= 0):
        return math.inf
    return SETTLING_TIME_CONSTANTS / float(rates.min())


def settling_time(axis, design) -> float:
    """Time for the linear axis's transients to settle, s: ``SETTLING_TIME_CONSTANTS``
    time constants of its slowest closed-loop pole (inf if a pole is not stable).

    Parameters
    ----------
    axis : AxisMachine or DriveAxis
        The paper's servo axis, or an SI drive axis (its plant's linear limit is used).
    design : Design, or the drive axis's controller (Cascade or Pid)
    """
    if isinstance(axis, DriveAxis):
        return DriveLinearAxis(axis, design).settling_time()
    from hydroservo.model.linear import axis_state_space

    return _settling(-np.linalg.eigvals(axis_state_space(axis, design)[0]).real)


class PaperLinearAxis:
    """The paper's servo axis in its linear limit (continuous state space).

    Parameters
    ----------
    machine : Machine
        The linear limit of the machine (``Machine.linear_limit``).
    design : Design
    index : int
        The axis, 0 (x) or 1 (y).
    """

    highest_frequency = math.inf  # rad/s: a continuous model's response has no end

    def __init__(self, machine, design, index: int):
        self.machine, self.design, self.index = machine, design, index
        self.axis = machine.axes[index]

    @cached_property
    def _state_space(self):
        from hydroservo.model.linear import axis_state_space

        return axis_state_space(self.axis, self.design)

    def check_dt(self, dt: float) -> float:
        """The time step as given (any step suits a continuous model)."""
        return dt

    def settling_time(self) -> float:
        """Time for the transients to settle, s (inf if a pole is not stable)."""
        return settling_time(self.axis, self.design)

    def predict(self, t, commanded, t_rows, x_rows, start_velocity: float) -> np.ndarray:
        """The slide position (in) at the times ``t`` following ``commanded`` (in, at
        ``t``), from the steady state of following the first move (``start_velocity``
        in/s from ``x_rows[0]``)."""
        from scipy import signal

        from hydroservo.model import kernel

        rows = kernel.parameter_rows(self.design, base=kernel.machine_rows(self.machine))
        y0, _ = kernel.steady_state(rows[self.index], start_velocity, float(x_rows[0]))
        system = signal.StateSpace(*self._state_space)
        with np.errstate(all="ignore"):
            _, linear, _ = signal.lsim(system, commanded, t, X0=y0, interp=True)
        return np.asarray(linear, dtype=float)

    def closed_loop(self, omega) -> np.ndarray:
        """x/xc at the frequencies (rad/s)."""
        A, B, C, D = self._state_space
        eye = np.eye(A.shape[0])
        return np.array(
            [complex((C @ np.linalg.solve(1j * w * eye - A, B) + D)[0, 0]) for w in omega]
        )

    def _loop_figures(self):
        from hydroservo.model.stability.closed_loop import closed_loop_figures
        from hydroservo.model.stability.loops import loop_polynomials

        return closed_loop_figures, loop_polynomials(self.axis, self.design)[1]

    def ramp_lag(self, speed: float) -> float:
        """The position loop's steady lag behind a ramp at ``speed`` in/s, in: v/Kv."""
        figures, polynomials = self._loop_figures()
        return figures(*polynomials, stable=True).following_error_in(speed)

    def bandwidth_hz(self) -> float:
        """The closed position loop's bandwidth, Hz (nan if it has none)."""
        figures, polynomials = self._loop_figures()
        return figures(*polynomials).bandwidth_hz


class DriveLinearAxis:
    """An SI drive axis in its linear limit under its sampled controller (discrete).

    Parameters
    ----------
    axis : DriveAxis
        The axis (its plant's linear limit is used).
    controller : Cascade or Pid
        Its controller's values.
    """

    def __init__(self, axis: DriveAxis, controller):
        self.axis, self.controller = axis, controller
        self.plant = axis.plant.linear_limit()

    @property
    def highest_frequency(self) -> float:
        """The Nyquist frequency of the position cycle, rad/s (the discrete closed loop's
        response is periodic beyond)."""
        return 0.999 * math.pi / float(self._loops.closed.dt)

    @cached_property
    def _loops(self):
        from hydroservo.model.stability.drive_linear import drive_loops

        return drive_loops(self.plant, self.controller)

    @cached_property
    def _closed(self):
        """The closed position loop without the states it only holds (unit rows of A with
        no input: the memory of notches not used), which stay 0 and whose poles at z = 1
        would make its response at z = 1 (0 Hz) singular."""
        import control

        closed = self._loops.closed
        a, b, c = (np.asarray(m, dtype=float) for m in (closed.A, closed.B, closed.C))
        held = [
            i
            for i in range(a.shape[0])
            if a[i, i] == 1.0 and np.count_nonzero(a[i]) == 1 and b[i, 0] == 0.0
        ]
        keep = [i for i in range(a.shape[0]) if i not in held]
        return control.ss(
            a[np.ix_(keep, keep)], b[keep], c[:, keep], np.asarray(closed.D), closed.dt
        )

    @cached_property
    def _margins(self):
        from hydroservo.model.stability.drive_linear import drive_margins

        return drive_margins(self.plant, self.controller)

    def check_dt(self, dt: float) -> float:
        """``dt`` if it is a whole number of velocity cycles, else InputError (the
        discrete model is known at the cycle instants only)."""
        cycle = self.controller.cycle_velocity
        cycles = round(dt / cycle)
        if cycles < 1 or abs(cycles * cycle - dt) > 1e-9 * dt:
            raise InputError(
                f"dt: on a drive axis a whole number of its velocity cycles "
                f"({cycle:g} s), got {dt:g} s"
            )
        return dt

    def settling_time(self) -> float:
        """Time for the transients to settle, s: ``SETTLING_TIME_CONSTANTS`` time
        constants of the slowest pole of the closed position loop (poles as log(z)/T;
        inf if one is not stable)."""
        position = self._margins.position
        if not position.closed_loop_stable:
            return math.inf
        return _settling(-np.real(np.asarray(position.poles, dtype=complex)))

    def predict(self, t, commanded, t_rows, x_rows, start_velocity: float) -> np.ndarray:
        """The table position (in) at the times ``t`` (on the velocity cycles) following
        the command table (``t_rows`` s, ``x_rows`` in) as the controller samples it, from
        rest at ``x_rows[0]`` (``start_velocity`` must be 0: a response starts at rest)."""
        from hydroservo.model.stability.drive_linear import linear_response

        if start_velocity != 0.0:
            raise InputError("a drive axis's linear response starts at rest")
        cycle = self.controller.cycle_velocity
        t = np.asarray(t, dtype=float)
        count = round(t[-1] / cycle) + 1
        samples = np.interp(np.arange(count) * cycle, t_rows, x_rows)
        x0 = float(x_rows[0])
        table = linear_response(self.plant, self.controller, (samples - x0) * LENGTH_UNIT_M)
        return table[np.rint(t / cycle).astype(np.int64)] / LENGTH_UNIT_M + x0

    def closed_loop(self, omega) -> np.ndarray:
        """x/xc of the discrete closed position loop at the frequencies (rad/s)."""
        from hydroservo.model.stability.discrete import frequency_response

        return frequency_response(self._closed, omega)

    def ramp_lag(self, speed: float) -> float:
        """The steady lag behind a ramp at ``speed`` in/s, in, of the closed loop with its
        feedforward (v (1 - ff_velocity)/Kv for the cascade; inf if T(1) != 1)."""
        period = float(self._loops.closed.dt)
        w = LAG_FREQUENCY_FRACTION * math.pi / period
        near = self.closed_loop([w])[0]
        if abs(near.real - 1.0) > 1e-6:  # T(1) != 1: the lag grows without bound
            return math.inf
        return float(-near.imag / w) * speed

    def bandwidth_hz(self) -> float:
        """The position loop's closed-loop bandwidth, Hz (nan if it has none)."""
        from hydroservo.model.stability.drive_linear import drive_closed_loop

        stable = self._margins.position.closed_loop_stable
        return drive_closed_loop(self.plant, self.controller, "position", stable).bandwidth_hz


def linear_axis(machine, design, index: int) -> PaperLinearAxis | DriveLinearAxis:
    """The linear model of one axis of ``machine`` (its linear limit is taken here).

    Parameters
    ----------
    machine : Machine
    design : Design or DriveDesign
        The paper's design, or the drive machine's controllers (``design.axes[index]``).
    index : int
        0 (x) or 1 (y).
    """
    linear = machine.linear_limit()
    if machine.drive:
        return DriveLinearAxis(linear.axes[index], design.axes[index])
    return PaperLinearAxis(linear, design, index)
