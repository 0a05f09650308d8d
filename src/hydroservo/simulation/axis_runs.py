"""The dispatch of a run to its axes' model: :func:`axis_runs` gives, for a machine, what a
run needs of its plant and controller (the kernel's parameter rows of a design, the steady
start, the Runge-Kutta steps, the compiled kernel itself) through one interface, so
:class:`~hydroservo.simulation.prepared.PreparedRun` and its runs are the same for every
axis.

- :class:`PaperRuns`: the paper's servo (:mod:`hydroservo.model.kernel`), exactly the
  calls a run made before the axis was a choice (its results bit for bit);
- :class:`DriveRuns`: SI drive axes, a plant under a sampled controller
  (:mod:`hydroservo.model.axes`, :mod:`hydroservo.model.kernels.drive`), in SI inside and
  the contour's inches at its edge.
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.errors import InputError
from hydroservo.model import axes, kernel
from hydroservo.model import drive_layout as layout
from hydroservo.model.compilation import announce_drive_kernel
from hydroservo.model.design import Design, as_design
from hydroservo.model.linear import fastest_rate
from hydroservo.model.machine import Machine

__all__ = ["PaperRuns", "DriveRuns", "axis_runs", "ACCURATE_RATE_STEP"]

# |lambda| h at most this in the drive kernel's Runge-Kutta steps (of the mechanics: the
# current loop is integrated exactly): RK4's error per step is then 3e-4 of the fastest
# mode's change, so a run matches the exact discretisation of its linear limit
# (tests/model/test_drive_linear.py).
ACCURATE_RATE_STEP = 0.5


class PaperRuns:
    """The paper's servo: the calls of :mod:`hydroservo.model.kernel` as they were."""

    state_output_names = kernel.STATE_OUTPUT_NAMES
    nstate = kernel.NSTATE

    def __init__(self, machine: Machine):
        self.machine = machine
        self._rows = kernel.machine_rows(machine)
        self.simulate = kernel.simulate

    def design(self, design) -> Design:
        """A Design from what a caller gives (``model.design.as_design``)."""
        if design is None:
            raise InputError("no design: give the five values K1, T1, T2, K3, Lm or a design file")
        return as_design(design)

    def rows(self, design: Design) -> np.ndarray:
        """The kernel's parameter table (2, NPAR), ``kernel.parameter_rows``."""
        return kernel.parameter_rows(design, base=self._rows)

    def initial_state(self, params, velocity, start, design=None):
        """Steady-state start of both axes (``kernel.steady_state``)."""
        y0 = np.empty((2, kernel.NSTATE))
        modes = np.empty(2, dtype=np.int64)
        for a in range(2):
            y0[a], modes[a] = kernel.steady_state(params[a], velocity[a], start[a])
        return y0, modes

    def substeps(self, design: Design, dt: float) -> int:
        """RK4 steps per grid step (``kernel.stable_substeps`` of the linearised axes)."""
        machine = self.machine
        axes_ = machine.axes if machine.x != machine.y else (machine.x,)
        rate = max(fastest_rate(axis, design) for axis in axes_)
        return kernel.stable_substeps(rate, dt)


class DriveRuns:
    """SI drive axes: plants under sampled controllers (``model.axes``)."""

    state_output_names = None  # set on first use: the drive kernel's (numba)
    nstate = layout.NSTATE

    def __init__(self, machine: Machine):
        if not all(isinstance(axis, axes.DriveAxis) for axis in machine.axes):
            raise InputError(
                f"machine {machine.name}: both axes must be SI drives, or both the paper's servo"
            )
        self.machine = machine
        from hydroservo.model.kernels import drive  # numba: once a run is set up

        self.simulate = drive.drive_kernel()
        self.state_output_names = drive.STATE_OUTPUT_NAMES
        pairs = {f"{a.plant_name} + {a.controller_name}" for a in machine.axes}
        announce_drive_kernel(self.simulate, ", ".join(sorted(pairs)))

    def design(self, design) -> axes.DriveDesign:
        """The controllers' design (``model.axes.as_drive_design``)."""
        return axes.as_drive_design(self.machine, design)

    def rows(self, design: axes.DriveDesign) -> np.ndarray:
        """The drive kernel's parameter rows (2, ``layout.NPAR``)."""
        return axes.parameter_rows(self.machine, design)

    def initial_state(self, params, velocity, start, design=None):
        """Both axes following the first move since long (``model.axes.initial_state``)."""
        return axes.initial_state(self.machine, design, velocity, start)

    def substeps(
        self, design: axes.DriveDesign, dt: float, rate_step: float = ACCURATE_RATE_STEP
    ) -> int:
        """RK4 steps per controller cycle: the fastest mode of the plants' mechanics
        (``plant.integration_rate``) times the step at most ``rate_step`` (default
        ``ACCURATE_RATE_STEP``; a fit checks a coarser one against a quarter of it)."""
        steps = 1
        for axis, controller in zip(self.machine.axes, design.axes):
            rate = axis.plant.integration_rate()
            steps = max(steps, math.ceil(rate * controller.cycle_velocity / rate_step))
        return min(steps, kernel.MAX_SUBSTEPS)


def axis_runs(machine: Machine) -> PaperRuns | DriveRuns:
    """What a run needs of the machine's axes: the paper's servo or SI drives."""
    return DriveRuns(machine) if machine.drive else PaperRuns(machine)
