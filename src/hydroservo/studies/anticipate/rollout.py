"""Runs of one servo on one machine along the reference grid that can be resumed from a
saved state: the nominal run keeps its state at every knot of a command correction, and a
correction that changes the command only after a knot is simulated from that knot on, for
a window of time (the finite-difference columns of ``optimal``'s Jacobian).

The compiled kernel simulates a chunk from any grid step and writes back the state it
ended in (``kernel.simulate`` with ``k0``, ``k_stop``; an SI drive's kernel, which takes
and gives the same, through the simulation's ``axes``); a run resumed from a saved state
is the same run, sample for sample, as one simulated from the start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroservo.model import kernel
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.simulation.prepared import MAX_DEVIATION, path_history_steps
from hydroservo.simulation.run import Simulation

__all__ = ["Rollout", "Samples"]

# The kernel's finish test never fires: a run goes on to the end of the grid.
_NO_FINISH = np.array([0.0, 0.0, 1.0, 0.0, math.inf])


@dataclass
class Samples:
    """The tool's samples from grid step ``k0`` on, with their path errors.

    Attributes
    ----------
    k0 : int
        Grid step of the first sample.
    t, x, y, vx, vy : ndarray
        Time (s), tool position (in) and velocity (in/s).
    e, xd, yd, vxd, vyd, position : ndarray
        Path error (in), nearest path point (in), desired velocity (in/s) and path
        position of the nearest point (in).
    seg : ndarray of int
        Segment of the nearest point.
    diverged : bool
        The run left the command by more than ``MAX_DEVIATION`` or turned non-finite.
    """

    k0: int
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    e: np.ndarray
    xd: np.ndarray
    yd: np.ndarray
    vxd: np.ndarray
    vyd: np.ndarray
    position: np.ndarray
    seg: np.ndarray
    diverged: bool = False


class Rollout:
    """One design on one machine, simulated on the reference grid ``t_k = k dt``,
    ``k = 0 .. n - 1``, resumable at every ``knot_steps``-th step.

    Parameters
    ----------
    simulation : Simulation
        The machine, contour and time step (on a rapid the path error is scored as the
        simulation scores it: the nearest-point search pinned to the next pass, 0).
    design : Design
    n : int
        Samples of the grid (the reference's).
    knot_steps : int
        Steps between saved states.
    """

    def __init__(self, simulation: Simulation, design: Design, n: int, knot_steps: int):
        self.simulation, self.design = simulation, design
        self.n, self.knot_steps, self.dt = int(n), int(knot_steps), simulation.dt
        self.params = simulation.parameters(design)
        self.substeps = simulation.substeps(design, self.params)
        self.t_max = (self.n - 1) * self.dt * (1 + 1e-12)
        # (state, friction modes, the compensations' memory) at every knot
        self.knot_states: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.coupled = (  # an SI drive's design has no cross-coupling
            getattr(design, "ccc_gain", 0.0) != 0.0
            or getattr(design, "ccc_integral_per_s", 0.0) != 0.0
        )
        self.samples: Samples | None = None
        self._rows = [kernel.OUTPUT_NAMES.index(k) for k in ("t", "x", "y", "vx", "vy")]

    def start_state(self, command: CommandTable) -> tuple[np.ndarray, np.ndarray]:
        """The steady-state start that the simulation gives this command."""
        velocity = command.start_velocity()
        return self.simulation.initial_state(
            self.params, velocity, (float(command.xc[0]), float(command.yc[0])), self.design
        )

    def _simulate(self, ct, cxy, y0, modes, memory, k0: int, k_stop: int, out: np.ndarray):
        """Steps k0 .. k_stop; ``y0``, ``modes`` and the compensations' ``memory`` carry
        on (cross-coupling's path holds the command's steps before k0 too)."""
        history = min(k0, path_history_steps(self.dt)) if self.coupled else 0
        path = kernel.grid_command(ct, cxy, self.dt, k_stop - k0 + history, k0 - history)
        grid = np.ascontiguousarray(path[:, 2 * history :]) if history else path
        n, status, _ = self.simulation.axes.simulate(
            self.params,
            y0,
            modes,
            ct,
            cxy,
            grid,
            np.empty(0),
            self.dt,
            self.substeps,
            self.t_max,
            _NO_FINISH,
            MAX_DEVIATION,
            out,
            k0,
            k_stop,
            None,
            memory,
            path,
        )
        return n, status

    def nominal(self, command: CommandTable) -> Samples:
        """Simulate the whole grid, keeping the state at every knot; returns the samples
        (also kept as ``self.samples``)."""
        ct = np.ascontiguousarray(command.t, dtype=np.float64)  # one compiled layout
        cxy = np.ascontiguousarray(np.vstack([command.xc, command.yc]))
        y0, modes = self.start_state(command)
        out = np.empty((kernel.NOUT, self.n))
        chunk = np.empty((kernel.NOUT, self.knot_steps + 1))
        memory = np.zeros((3, kernel.NMEMORY))
        self.knot_states = [(y0.copy(), modes.copy(), memory.copy())]
        diverged = False
        k0 = 0
        while k0 < self.n - 1:
            k_stop = min(k0 + self.knot_steps, self.n - 1)
            m, status = self._simulate(ct, cxy, y0, modes, memory, k0, k_stop, chunk)
            out[:, k0 : k0 + m] = chunk[:, :m]
            if status == kernel.DIVERGED or m < k_stop - k0 + 1:
                out[:, k0 + m :] = out[:, k0 + m - 1 : k0 + m]
                diverged = True
                break
            self.knot_states.append((y0.copy(), modes.copy(), memory.copy()))
            k0 = k_stop
        self.samples = self._scored(0, out, diverged)
        return self.samples

    def resumed(self, command_xy: np.ndarray, ct: np.ndarray, knot: int, steps: int) -> Samples:
        """The samples from the state saved at ``knot`` for ``steps`` steps (to the end
        of the grid at most) under another command (``ct``, ``command_xy`` (2, m)) that
        equals the nominal one up to the knot."""
        k0 = knot * self.knot_steps
        k_stop = min(k0 + steps, self.n - 1)
        y0, modes, memory = (a.copy() for a in self.knot_states[knot])
        out = np.empty((kernel.NOUT, k_stop - k0 + 1))
        m, status = self._simulate(ct, command_xy, y0, modes, memory, k0, k_stop, out)
        diverged = status == kernel.DIVERGED or m < k_stop - k0 + 1
        if diverged:
            out[:, m:] = out[:, m - 1 : m]
        return self._scored(k0, out, diverged)

    def restarted(self, command: CommandTable, steps: int) -> Samples:
        """The first ``steps`` steps from the steady-state start of another command (a
        correction at t = 0 moves the start)."""
        y0, modes = self.start_state(command)
        cxy = np.ascontiguousarray(np.vstack([command.xc, command.yc]))
        k_stop = min(steps, self.n - 1)
        out = np.empty((kernel.NOUT, k_stop + 1))
        memory = np.zeros((3, kernel.NMEMORY))
        ct = np.ascontiguousarray(command.t, dtype=np.float64)
        m, status = self._simulate(ct, cxy, y0, modes, memory, 0, k_stop, out)
        diverged = status == kernel.DIVERGED or m < k_stop + 1
        if diverged:
            out[:, m:] = out[:, m - 1 : m]
        return self._scored(0, out, diverged)

    def _scored(self, k0: int, out: np.ndarray, diverged: bool) -> Samples:
        t, x, y, vx, vy = (np.ascontiguousarray(out[r]) for r in self._rows)
        x, y, vx, vy = self.simulation.machine.geometric_errors.apply(x, y, vx, vy)
        m = t.size
        e, xd, yd, vxd, vyd, position = (np.empty(m) for _ in range(6))
        seg = np.empty(m, dtype=np.int64)
        if k0 == 0 or self.samples is None:
            hint, last = 0, 0.0
        else:
            hint, last = int(self.samples.seg[k0]), float(self.samples.e[k0])
        self.simulation.locate(t, x, y, hint, last, e, xd, yd, vxd, vyd, seg, position)
        return Samples(k0, t, x, y, vx, vy, e, xd, yd, vxd, vyd, position, seg, diverged)
