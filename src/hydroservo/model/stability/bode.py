"""Bode plot of the open (and closed) velocity and position loops with their margins
marked: :func:`bode_plot`."""

from __future__ import annotations

import math

import numpy as np

from hydroservo.model.design import DESIGN_KEYS, as_design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.model.stability.loops import LOOP_NAMES, loop_frequency_response, loop_polynomials
from hydroservo.model.stability.margins import loop_margins

__all__ = ["bode_plot"]


def bode_plot(
    design,
    machine,
    path=None,
    spring: bool = True,
    ax=None,
    *,
    hz: bool = False,
    closed_loop: bool = False,
    marks: bool = True,
):
    """Bode plot of the open velocity and position loops (rigid, and with spring if
    asked), their gain and phase margins marked, and optionally the closed loops.

    A machine whose axes differ (a ``[y]`` or ``[x]`` table) gets the loops of both axes,
    labelled by axis; otherwise the one axis stands for both. Several designs (a mapping
    of label to design, e.g. a study's start and optimum) are overlaid, one line style
    each, labelled by design.

    Parameters
    ----------
    design : Design, name, path, or mapping of str to one of those
    machine : Machine, name or path
    path : str or Path, optional
        Write the figure there.
    spring : bool
        Add the shaft-spring variant (dotted; one design only).
    ax : pair of Axes, optional
        Gain and phase axes (default: a new figure).
    hz : bool
        Frequencies in Hz (default rad/s).
    closed_loop : bool
        Add the closed loops T = L/(1+L) (dash-dotted, labelled "closed").
    marks : bool
        Mark each rigid-shaft open loop's gain margin (at its phase crossover, on the gain
        plot) and phase margin (at its gain crossover, on the phase plot).

    Returns
    -------
    hydroservo.io.plots.Drawn
        Its ``artists`` are the response curves (not the margin marks).
    """
    from hydroservo.io.plots import figure_and_axes, finish

    named = dict(design) if isinstance(design, dict) and not _is_design_mapping(design) else None
    designs = (
        [("", as_design(design))]
        if named is None
        else [(f"{label}: ", as_design(d)) for label, d in named.items()]
    )
    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    fig, (ax_mag, ax_phase) = figure_and_axes(ax, (2, 1), (8.5, 7), sharex=True)
    omega = np.logspace(0, 4.5, 800)
    x = omega / (2 * math.pi) if hz else omega
    variants = [(False, "-")] + ([(True, ":")] if spring and len(designs) == 1 else [])
    design_styles = ("-", "--", "-.", ":")
    axes = [("", machine.x)] if machine.x == machine.y else [("x ", machine.x), ("y ", machine.y)]
    artists, gm_notes, pm_notes = [], [], []
    for d_index, (design_label, d) in enumerate(designs):
        for a, (axis_name, axis) in enumerate(axes):
            for with_spring, style in variants:
                if len(designs) > 1:
                    style = design_styles[d_index % len(design_styles)]
                for k, name in enumerate(("velocity loop", "position loop")):
                    loop = LOOP_NAMES[k]
                    L = loop_frequency_response(axis, d, omega, loop, spring=with_spring)
                    label = design_label + axis_name + name
                    label += " (shaft spring)" if with_spring else ""
                    color = f"C{2 * (d_index * len(axes) + a) + k}"
                    gain = 20 * np.log10(np.abs(L))
                    phase = np.unwrap(np.angle(L)) * 180 / np.pi
                    artists += ax_mag.semilogx(x, gain, style, color=color, label=label)
                    artists += ax_phase.semilogx(x, phase, style, color=color, label=label)
                    if closed_loop and not with_spring:
                        T = loop_frequency_response(axis, d, omega, loop, closed=True)
                        artists += ax_mag.semilogx(
                            x,
                            20 * np.log10(np.abs(T)),
                            "-." if len(designs) == 1 else style,
                            color=color,
                            lw=0.9,
                            alpha=0.7,
                            label=label + " closed",
                        )
                    if marks and not with_spring:
                        gm, pm = _mark_margins(ax_mag, ax_phase, axis, d, loop, color, hz)
                        who = design_label + axis_name + loop
                        gm_notes += [(f"{who}: {gm}", color)] if gm else []
                        pm_notes += [(f"{who}: {pm}", color)] if pm else []
    ax_mag.axhline(0, color="0.5", lw=0.8)
    ax_phase.axhline(-180, color="0.5", lw=0.8)
    ax_mag.set_ylabel("gain (dB)")
    ax_phase.set_ylabel("phase (deg)")
    ax_phase.set_xlabel("frequency (Hz)" if hz else "frequency (rad/s)")
    title = "open loops L(jw) (velocity loop cut at the tachometer, position loop at x)"
    if closed_loop:
        title += "; dash-dot: closed loops T = L/(1+L)"
    ax_mag.set_title(title, fontsize=9)
    if marks:
        ax_phase.set_title(
            "bars: gain margin at the phase crossover, phase margin at the gain crossover",
            fontsize=8,
        )
        _margin_notes(ax_mag, gm_notes, upper_right=True)
        _margin_notes(ax_phase, pm_notes)
    ax_mag.set_ylim(max(ax_mag.get_ylim()[0], -120.0), ax_mag.get_ylim()[1])
    ax_mag.legend(fontsize=7, ncol=2 if len(artists) > 8 else 1, loc="lower left")
    ax_mag.grid(alpha=0.3, which="both")
    ax_phase.grid(alpha=0.3, which="both")
    return finish(fig, (ax_mag, ax_phase), artists, path, own=ax is None)


def _is_design_mapping(value: dict) -> bool:
    """A dict of design values (``{"K1": ...}``) rather than of labelled designs."""
    return set(value) <= set(DESIGN_KEYS)


def _mark_margins(ax_mag, ax_phase, axis, design, loop, color, hz: bool) -> tuple[str, str]:
    """Draw one loop's gain margin (a bar from its gain at the phase crossover up to
    0 dB) and phase margin (a bar from -180 deg up to its phase at the gain crossover);
    return their descriptions (the gain margin's, the phase margin's)."""
    num, den = loop_polynomials(axis, design)[LOOP_NAMES.index(loop)]
    m = loop_margins(num, den)
    scale, unit = (1 / (2 * math.pi), "Hz") if hz else (1.0, "rad/s")
    gm_text = pm_text = ""
    if math.isfinite(m.phase_crossover):
        w = m.phase_crossover * scale
        ax_mag.plot([w, w], [-m.gain_margin_db, 0.0], color=color, lw=2.5, alpha=0.8)
        gm_text = f"GM {m.gain_margin_db:.1f} dB at {w:.4g} {unit}"
    if math.isfinite(m.gain_crossover):
        w = m.gain_crossover * scale
        ax_phase.plot([w, w], [-180.0, -180.0 + m.phase_margin_deg], color=color, lw=2.5, alpha=0.8)
        pm_text = f"PM {m.phase_margin_deg:.1f} deg at {w:.4g} {unit}"
    return gm_text, pm_text


def _margin_notes(ax, notes: list[tuple[str, str]], upper_right: bool = False) -> None:
    """The margins' descriptions stacked in a corner (lower left, or upper right), each in
    its curve's colour."""
    for i, (text, color) in enumerate(notes if upper_right else reversed(notes)):
        ax.text(
            0.99 if upper_right else 0.01,
            0.95 - 0.06 * i if upper_right else 0.03 + 0.06 * i,
            text,
            transform=ax.transAxes,
            fontsize=7,
            color=color,
            ha="right" if upper_right else "left",
            va="top" if upper_right else "bottom",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )
