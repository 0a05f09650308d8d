"""Bode plot of a drive axis's discrete loops: the open velocity and position loops up to
their Nyquist frequencies, their margins marked, optionally the closed loops
(:mod:`~hydroservo.model.stability.drive_linear`)."""

from __future__ import annotations

import math

import numpy as np

from hydroservo.model.stability.discrete import frequency_response, grid
from hydroservo.model.stability.drive_linear import drive_loops, drive_margins, loop_names
from hydroservo.model.stability.operating import OperatingPoint, is_cylinder, operating_arguments

__all__ = ["drive_bode_plot"]


def drive_bode_plot(
    design, machine, path=None, ax=None, *, hz: bool = False, closed_loop=False, operating=None
):
    """Bode plot of the loops of every axis of a machine of SI drive axes: the cascade's
    velocity and position loops, a one-loop controller's position loop (LinuxCNC's PID,
    the cylinder's P + feedforward); a cylinder's at its operating point (its position
    and direction in the title).

    Parameters
    ----------
    design : DriveDesign
    machine : Machine
        Its axes are drive axes.
    path : str or Path, optional
        Write the figure there.
    ax : pair of Axes, optional
        Gain and phase axes (default: a new figure).
    hz : bool
        Frequencies in Hz (default rad/s).
    closed_loop : bool
        Add the closed loops T = L/(1+L) (dash-dotted).
    operating : OperatingPoint, optional
        Where a cylinder axis is linearised (default mid-stroke, extending).

    Returns
    -------
    hydroservo.io.plots.Drawn
    """
    from hydroservo.io.plots import figure_and_axes, finish

    fig, (ax_mag, ax_phase) = figure_and_axes(ax, (2, 1), (8.5, 7), sharex=True)
    same = machine.x == machine.y and design.x == design.y
    axes = (
        [("", machine.x, design.x)] if same else list(zip(("x ", "y "), machine.axes, design.axes))
    )
    scale = 1 / (2 * math.pi) if hz else 1.0
    artists = []
    for a, (name, axis, controller) in enumerate(axes):
        point = operating_arguments(axis.plant, operating)
        loops = drive_loops(axis.plant, controller, point)
        margins = drive_margins(axis.plant, controller, point)
        shown = (
            ("velocity loop", loops.velocity, margins.velocity),
            ("position loop", loops.position, margins.position),
        )
        for k, (label, system, m) in enumerate(shown):
            if label.split()[0] not in loop_names(controller):
                continue
            omega = grid(float(system.dt))
            response = frequency_response(system, omega)
            color = f"C{2 * a + k}"
            gain = 20 * np.log10(np.abs(response))
            phase = np.unwrap(np.angle(response)) * 180 / np.pi
            artists += ax_mag.semilogx(omega * scale, gain, color=color, label=name + label)
            artists += ax_phase.semilogx(omega * scale, phase, color=color, label=name + label)
            if closed_loop:
                closed = np.abs(response / (1 + response))
                artists += ax_mag.semilogx(
                    omega * scale,
                    20 * np.log10(closed),
                    "-.",
                    color=color,
                    lw=0.9,
                    label=name + label + " closed",
                )
            if math.isfinite(m.gain_crossover):
                w = m.gain_crossover * scale
                ax_mag.axvline(w, color=color, lw=0.6, ls=":")
    ax_mag.axhline(0, color="0.5", lw=0.8)
    ax_phase.axhline(-180, color="0.5", lw=0.8)
    ax_mag.set_ylabel("gain (dB)")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)" if hz else "frequency (rad/s)")
    ax_mag.set_title(_title(design, machine, operating), fontsize=9)
    ax_mag.set_ylim(max(ax_mag.get_ylim()[0], -120.0), ax_mag.get_ylim()[1])
    ax_mag.legend(fontsize=7, loc="lower left")
    ax_mag.grid(alpha=0.3, which="both")
    ax_phase.grid(alpha=0.3, which="both")
    return finish(fig, (ax_mag, ax_phase), artists, path, own=ax is None)


def _title(design, machine, operating) -> str:
    """What the curves are: where each loop is cut, and a cylinder's operating point."""
    if loop_names(design.x) == ("position",):
        title = "discrete open position loop (cut at the controller's output)"
    else:
        title = (
            "discrete open loops (velocity loop cut at the current set point, position "
            "loop at the velocity set point)"
        )
    if is_cylinder(machine.x.plant):
        point = (operating or OperatingPoint()).describe(machine.x.plant)
        title += (
            f"\npiston at {100 * point['piston_position_fraction']:.4g} % of the stroke, "
            f"{point['direction']}ing; hydraulic natural frequency "
            f"{point['natural_frequency_hz']:.4g} Hz"
        )
    return title + "; dotted: gain crossovers"
