"""The circular test's picture: a magnified polar plot of both directions and the radial
deviation against angle (the two views ballbar software opens with)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from hydroservo.io.plots import figure_and_axes, finish
from hydroservo.io.units import current_report_units
from hydroservo.scoring.circular_deviation import least_squares_circle
from hydroservo.studies.circle.resolution import figure_text
from hydroservo.studies.circle.reversals import SPIKE_NOISE

__all__ = ["plot_circular_test", "nice_step"]

UM_PER_IN = 25400.0
UM = "\u00b5m"
COLORS = {"ccw": "#1f5fbf", "cw": "#d03a2a"}
COMPARE_COLORS = {"ccw": "#7fa8e6", "cw": "#eb9a8f"}
RINGS = 4  # rings of the deviation scale on either side of the nominal circle
NOMINAL = 1.0  # the nominal circle's radius on the plot
BAND = 0.45  # the rings span this share of the nominal radius either side
TITLE_WIDTH = 120  # characters a line of the figure's title
LABEL_WIDTH = 70  # characters a compared test's source is wrapped to in the title


def nice_step(value: float) -> float:
    """The smallest 1, 2 or 5 times a power of ten that is at least ``value`` (> 0)."""
    if not value > 0:
        return 1.0
    power = 10.0 ** math.floor(math.log10(value))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * power >= value * (1 - 1e-9):
            return m * power
    return 10.0 * power


def _tests(result):
    """The tests drawn: (test, colours, line style, label suffix). A compared test is
    labelled short (its source, which may be long file names, is in the polar view's
    title), so that the legends stay small."""
    yield result, COLORS, "-", ""
    if result.compare is not None:
        yield result.compare, COMPARE_COLORS, "--", " (compared)"


def plot_circular_test(result, path: str | Path | None = None, *, scale_um=None, ax=None):
    """Draw the polar plot and the deviation against angle.

    Parameters
    ----------
    result : CircularTestResult
    path : str or Path, optional
        Write the figure here (format by suffix).
    scale_um : float, optional
        Radial deviation per ring, um (default: from the data, so that the largest
        deviation fills the rings).
    ax : two matplotlib Axes, optional
        Draw on these (polar view, deviation against angle).

    Returns
    -------
    Drawn
    """
    fig, (polar, line) = figure_and_axes(
        ax, (1, 2), (13.0, 8.0), gridspec_kw={"width_ratios": [1.0, 1.25]}
    )
    largest = max(
        float(np.abs(run.dr_in).max()) for test, *_ in _tests(result) for run in test.runs
    )
    centre_dr = 0.0  # the nominal circle is the zero ring
    step_um = scale_um or nice_step(largest * UM_PER_IN / RINGS)
    gain = BAND / (RINGS * step_um / UM_PER_IN)  # plot units per inch of deviation
    shown = current_report_units()  # R and F in in or mm; mils beside um in inches only
    artists = []
    angle = np.linspace(0, 2 * math.pi, 721)
    _draw_rings(polar, step_um, gain, angle)
    for test, colors, style, suffix in _tests(result):
        for run in test.runs:
            color = colors[run.direction]
            rho = NOMINAL + (run.dr_in - centre_dr) * gain
            (drawn,) = polar.plot(
                rho * np.cos(run.theta),
                rho * np.sin(run.theta),
                color=color,
                lw=1.4,
                ls=style,
                label=f"{run.direction}{suffix}",
                zorder=3,
            )
            artists.append(drawn)
            g = test.figures[f"G_{run.direction}"]
            angles, dr = run.on_grid()
            line.plot(
                np.degrees(angles),
                dr * UM_PER_IN,
                color=color,
                lw=1.2,
                ls=style,
                label=f"{run.direction}{suffix}: G = {g * UM_PER_IN:.3g} {UM}"
                + (f" ({g * 1e3:.3g} mils)" if shown.is_inch else ""),
            )
            if suffix:
                continue
            cx, cy, radius = least_squares_circle(run.x_in, run.y_in)
            fit = np.hypot(radius * np.cos(angle) + cx, radius * np.sin(angle) + cy) - run.radius_in
            fit_rho = NOMINAL + (fit - centre_dr) * gain
            polar.plot(
                fit_rho * np.cos(angle + 0.0),
                fit_rho * np.sin(angle),
                color=color,
                lw=0.7,
                ls=(0, (4, 3)),
                alpha=0.8,
                zorder=2,
            )
    _annotate_spikes(result, polar, line, gain, centre_dr)
    polar.plot([], [], color="0.4", lw=0.7, ls=(0, (4, 3)), label="least-squares circles")
    radius = f"{result.radius_in * shown.length:g} {shown.length_label}"
    polar.plot([], [], color="0.25", lw=1.2, label=f"nominal R = {radius}")
    polar.set_aspect("equal")
    polar.set_anchor("N")  # the room the square leaves goes below it, to the legend and text
    polar.set_xlim(-1.8, 1.8)
    polar.set_ylim(-1.8, 1.8)
    polar.axis("off")
    f = result.figures
    rows = [(f"G_{d}", f"G_{d}") for d in result.directions] + [("G_b", "G_b")]
    if np.isfinite(f.get("H", np.nan)):
        rows.append(("H", "H"))
    radial = f["resolution"]["radial_in"]
    summary = [
        f"{name:<6}{figure_text(f[key], radial, UM_PER_IN, '.3g'):>8} \u00b5m"
        + (f" {figure_text(f[key], radial, 1e3, '.3g'):>8} mils" if shown.is_inch else "")
        for name, key in rows
    ]
    # the legend below the polar view, outside it (inside, it covers the +Y labels), then
    # the figures and the diagnosis below the legend
    legend = polar.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.01),
        ncol=3 if result.compare is None else 2,
        fontsize=8,
        frameon=False,
    )
    for x, lines in ((0.0, summary), (0.58, _diagnosis_lines(f))):
        polar.annotate(  # x along the polar view, y just below the legend, whatever its size
            "\n".join(lines),
            (x, 0.0),
            xycoords=(polar.transAxes, legend),
            xytext=(0, -6),
            textcoords="offset points",
            fontsize=8.5,
            va="top",
            family="monospace",
        )
    feed = f"{result.feed_in_per_min * shown.length:g} {shown.speed_label('min')}"
    title = f"R = {radius}, F = {feed}; radial scale {step_um:g} \u00b5m per ring"
    if result.compare is not None:
        title += "\n" + textwrap.fill(f"dashed (compared): {result.compare.source}", LABEL_WIDTH)
    polar.set_title(title, fontsize=10)
    if ax is None:
        title = textwrap.fill(f"Circular test (ISO 230-4): {result.source}", TITLE_WIDTH)
        fig.suptitle(title, fontsize=11)  # long file names wrapped, not cut off
    _style_deviation_view(line, mils=shown.is_inch)
    if ax is None:
        _room_below(fig, polar)
    return finish(fig, [polar, line], artists, path, own=ax is None)


def _draw_rings(polar, step_um: float, gain: float, angle: np.ndarray) -> None:
    """The polar view's scale: the nominal circle (bold), ``RINGS`` deviation rings either
    side labelled in um, the axis lines and their +X, +Y, -X, -Y labels."""
    for k in range(-RINGS, RINGS + 1):
        rho = NOMINAL + k * step_um / UM_PER_IN * gain
        polar.plot(
            rho * np.cos(angle),
            rho * np.sin(angle),
            color="0.25" if k == 0 else "0.85",
            lw=1.2 if k == 0 else 0.6,
            ls="-" if k == 0 else ":",
            zorder=1,
        )
        if k:
            polar.text(
                rho * math.cos(math.radians(120)),
                rho * math.sin(math.radians(120)),
                f"{k * step_um:+g}",
                fontsize=7,
                color="0.45",
                ha="center",
                va="center",
            )
    for deg in (0, 90, 180, 270):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        polar.plot([0.35 * c, 1.55 * c], [0.35 * s, 1.55 * s], color="0.85", lw=0.6, zorder=1)
    for deg, text in ((0, "+X"), (90, "+Y"), (180, "-X"), (270, "-Y")):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        polar.text(1.62 * c, 1.62 * s, text, ha="center", va="center", fontsize=9, color="0.3")


def _style_deviation_view(line, mils: bool = True) -> None:
    """The deviation-against-angle view's axes: quadrant lines, the zero line, degrees
    along, um (left) and mils (right; not in a mm report) up, its legend below and its
    title."""
    for deg in (90, 180, 270):
        line.axvline(deg, color="0.8", lw=0.6)
    line.axhline(0.0, color="0.25", lw=0.8)
    line.set_xlim(0, 360)
    line.set_xticks(range(0, 361, 45))
    line.set_xlabel("polar angle (deg)")
    line.set_ylabel("radial deviation |(x, y)| - R (\u00b5m)")
    if mils:
        right = line.secondary_yaxis("right", functions=(lambda u: u / 25.4, lambda m: m * 25.4))
        right.set_ylabel("mils")
    line.grid(alpha=0.3)
    line.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, frameon=False)
    line.set_title("radial deviation against angle (about the nominal centre)", fontsize=10)


def _room_below(fig, polar, margin_in: float = 0.08) -> None:
    """Make the figure tall enough for what hangs below the polar view (the legend, the
    figures and the diagnosis, which the layout does not move): laid out once, the lowest
    of them measured, the figure grown by what it lacks (the square polar view, anchored
    at the top of its cell, keeps its size)."""
    fig.tight_layout()
    below = [polar.get_legend(), *polar.texts]
    lowest = min(a.get_window_extent().y0 for a in below if a is not None) / fig.dpi
    if lowest < margin_in:
        width, height = fig.get_size_inches()
        fig.set_size_inches(width, height + margin_in - lowest)


def _diagnosis_lines(f) -> list[str]:
    """The diagnostics as short lines (the estimates' JSON has how each was made); a
    figure below the data's resolution shows as 0."""
    b, c, limits = f["backlash"], f["cyclic_error"], f["resolution"]
    radial = limits["radial_in"]

    def um(value):
        return figure_text(value, radial, UM_PER_IN, ".2g")

    squareness = figure_text(f["squareness"]["urad"], limits["squareness_urad"], 1, ".3g")
    scale = figure_text(f["scale_mismatch"]["ppm"], limits["scale_mismatch_ppm"], 1, ".3g")
    lines = [
        f"backlash x/y  {um(b['x_in'])}/{um(b['y_in'])} {UM} (step)",
        f"squareness    {squareness} \u00b5rad",
        f"scale x-y     {scale} ppm",
        f"cyclic x/y    {um(c['x_amplitude_in'])}/{um(c['y_amplitude_in'])} {UM}",
    ]
    if np.isfinite(f["servo_mismatch_ms"]):
        mismatch = figure_text(f["servo_mismatch_ms"], limits["servo_mismatch_ms"], 1, ".3g")
        lines.append(f"servo x-y lag {mismatch} ms")
    if "gear_gap_x_in" in b:
        gaps = f"{b['gear_gap_x_in'] * UM_PER_IN:.4g}/{b['gear_gap_y_in'] * UM_PER_IN:.4g}"
        lines.append(f"(gear gap x/y  {gaps} {UM})")
    lines.append(f"samples \u2264 {limits['spacing_deg']:.2g}\u00b0 apart")
    return lines


def _annotate_spikes(result, polar, line, gain, centre_dr):
    """Mark and label the reversal spikes that stand out (>= 1/4 of the largest, above 2 %
    of the figure's range, and above ``SPIKE_NOISE`` times their fit's residual rms)."""
    spikes = [s for s in result.figures.get("reversal_spikes", []) if math.isfinite(s["height_in"])]
    if not spikes:  # none, or the samples too far apart for any
        return
    span = max(float(np.ptp(run.dr_in)) for run in result.runs)
    tallest = max(abs(s["height_in"]) for s in spikes)
    runs = {run.direction: run for run in result.runs}
    for spike in spikes:
        height = spike["height_in"]
        if abs(height) < max(0.25 * tallest, 0.02 * span) or height == 0:
            continue
        if abs(height) <= SPIKE_NOISE * spike.get("noise_in", 0.0):  # nan: kept
            continue  # within the noise of its reversal's fit
        run = runs[spike["direction"]]
        angles, dr = run.on_grid()
        k = round(spike["at_deg"] / 0.1) % angles.size
        a = angles[k]
        rho = NOMINAL + (dr[k] - centre_dr) * gain
        color = COLORS[run.direction]
        at_least = "" if spike["resolved"] else "\u2265"  # narrower than the data show
        text = f"{at_least}{height * UM_PER_IN:+.2g} \u00b5m"
        out = rho + (0.22 if height > 0 else -0.22)
        b = a + run.turn * math.radians(7)  # the label a little along the travel
        # the text runs away from the point, so the two directions' labels of one
        # reversal (placed either side of it) do not overlap
        dx = out * math.cos(b) - rho * math.cos(a)
        polar.annotate(
            text,
            (rho * math.cos(a), rho * math.sin(a)),
            xytext=(out * math.cos(b), out * math.sin(b)),
            fontsize=7,
            color=color,
            ha="left" if dx > 0.02 else ("right" if dx < -0.02 else "center"),
            va="center",
            arrowprops={"arrowstyle": "-", "color": color, "lw": 0.6},
        )
        line.annotate(
            text,
            (math.degrees(a), dr[k] * UM_PER_IN),
            xytext=(4 * run.turn, 4 if height > 0 else -10),
            textcoords="offset points",
            fontsize=7,
            color=color,
            ha="left" if run.turn > 0 else "right",
        )
