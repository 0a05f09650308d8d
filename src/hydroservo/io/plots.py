"""Matplotlib figures: path error against time (the paper's Fig. 9) and the magnified path.

matplotlib is imported inside the functions, so importing hydroservo stays light.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io.units import current_report_units

__all__ = [
    "Drawn",
    "auto_magnification",
    "figure_and_axes",
    "finish",
    "plot_command_change",
    "plot_evaluations",
]

# The automatic magnification draws the largest path error at about this share of the
# contour's size (its larger side), rounded down to 1, 2 or 5 times a power of ten.
MAGNIFIED_SHARE = 0.25


@dataclass(frozen=True)
class Drawn:
    """What a plot function drew: its figure, its axes and the artists it added.

    ``drawn.axes[0]`` and ``drawn.figure`` read as on a matplotlib figure; ``artists``
    holds the lines, bars and patches of the data (not the grid or the legend).
    """

    figure: Any
    axes: tuple
    artists: list = field(default_factory=list)

    def __repr__(self) -> str:
        return f"Drawn({len(self.axes)} axes, {len(self.artists)} artists)"


def figure_and_axes(ax, shape: tuple[int, int], figsize: tuple[float, float], **subplots):
    """The axes to draw on: those given (``ax``: one Axes or a sequence of them), or new
    ones on a :class:`matplotlib.figure.Figure` made without pyplot (never switching the
    backend of a notebook).

    Returns
    -------
    figure, list of Axes
    """
    count = shape[0] * shape[1]
    if ax is not None:
        axes = list(np.atleast_1d(np.asarray(ax, dtype=object)).ravel())
        if len(axes) != count:
            raise ValueError(f"this plot needs {count} axes, got {len(axes)}")
        return axes[0].figure, axes
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    axes = fig.subplots(*shape, **subplots)
    return fig, list(np.atleast_1d(axes).ravel())


def finish(fig, axes, artists, path=None, own: bool = True) -> Drawn:
    """Lay out a figure this module made and write it to ``path`` (format by suffix).

    Every result's ``plot(path=None, *, ax=None, ...)`` ends here: ``path`` is a file
    name (or a binary file object), ``ax`` the axes to draw on."""
    if path is not None and not isinstance(path, str | os.PathLike) and not hasattr(path, "write"):
        raise TypeError(
            f"plot(path): expected a file name, got {type(path).__name__}; "
            "to draw on existing axes pass them as ax=..."
        )
    if own:
        fig.tight_layout()
    if path is not None:
        from hydroservo.io.files import written

        with written(path) as staged:
            fig.savefig(staged, dpi=110)
    return Drawn(fig, tuple(axes), list(artists))


def contour_size(contour) -> float:
    """Larger side of the bounding box of the contour's feed moves, in (``Contour.size``)."""
    return contour.size


def auto_magnification(evaluations: Sequence) -> float:
    """The error magnification that draws the largest |e_p| of the evaluations at
    ``MAGNIFIED_SHARE`` of the contour size: 1, 2 or 5 x 10^k, and at least 1 (an error
    as large as the contour is drawn to scale)."""
    worst = max(
        (ev.max_abs_error for ev in evaluations if np.isfinite(ev.max_abs_error)), default=0.0
    )
    if worst <= 0.0:
        return 1.0
    raw = MAGNIFIED_SHARE * contour_size(evaluations[0].contour) / worst
    if raw <= 1.0:
        return 1.0
    decade = 10.0 ** np.floor(np.log10(raw))
    return float(next(m * decade for m in (5.0, 2.0, 1.0) if m * decade <= raw))


def plot_evaluations(
    evaluations: Sequence,
    labels: Sequence[str] | None = None,
    path: str | Path | None = None,
    magnification: float | None = None,
    reference_peaks: Sequence[tuple[float, float]] | None = None,
    reference_label: str = "paper Table 1",
    title: str | None = None,
    ax=None,
) -> Drawn:
    """Draw e_p(t) in mils and the contour with each tool path's error magnified (in um
    and mm when the report units in force are mm: :mod:`hydroservo.io.units`).

    Parameters
    ----------
    evaluations : sequence of Evaluation
    labels : sequence of str, optional
        Legend entries (default: the index of each).
    path : str or Path, optional
        Write the figure there (PNG, SVG, PDF by suffix).
    magnification : float, optional
        The tool is drawn at nearest point + magnification * (tool - nearest point), on
        the feed moves only (rapids are drawn as thin dashed lines, to scale). Default
        (None): :func:`auto_magnification`, from the largest error and the contour size.
    reference_peaks : sequence of (t, mils), optional
        Peaks to mark on the error plot (e.g. the paper's Table 1).
    title : str, optional
    ax : pair of Axes, optional
        Draw e_p(t) on the first and the path on the second (default: a new figure).

    Returns
    -------
    Drawn
        The figure, the two axes and the lines of the evaluations.
    """
    fig, (ax_err, ax_path) = figure_and_axes(ax, (1, 2), (13, 4.6))
    shown = current_report_units()  # lengths in in or mm, errors in mils or um
    size = shown.length
    artists = []
    labels = labels or [f"design, I={ev.index:.4g}" for ev in evaluations]
    contour = evaluations[0].contour
    if magnification is None:
        magnification = auto_magnification(evaluations)
    if not (np.isfinite(magnification) and magnification > 0):
        raise ValueError(f"magnification must be a positive number, got {magnification!r}")
    last = len(contour.segments) - 1
    for ev, label in zip(evaluations, labels):
        artists += ax_err.plot(ev.trace.t, ev.trace.path_error * shown.small, label=label, lw=1.4)
        gx = ev.trace.xd + magnification * (ev.trace.x - ev.trace.xd)
        gy = ev.trace.yd + magnification * (ev.trace.y - ev.trace.yd)
        # the path error is not counted on rapids: no magnified tool there (gaps); where
        # the nearest point moves to the next segment at a corner, the magnified point
        # jumps across the corner: a gap too, not a chord
        times = contour.times if ev.segment_times is None else ev.segment_times  # planned
        seg = np.clip(np.searchsorted(times, ev.trace.t, side="right") - 1, 0, last)
        hidden = (contour.counted[seg] == 0) | (ev.trace.t > ev.t_end)
        hidden[1:] |= ev.trace.seg[1:] != ev.trace.seg[:-1]
        gx[hidden] = np.nan
        gy[hidden] = np.nan
        artists += ax_path.plot(
            gx * size,
            gy * size,
            lw=1.1,
            label=f"tool, {label.split(',')[0]}, error x{magnification:g}",
        )
    if reference_peaks:
        t_ref, e_ref = zip(*reference_peaks)
        e_ref = np.asarray(e_ref) * (shown.small / 1e3)  # the table's mils
        ax_err.plot(t_ref, e_ref, "k^", ms=7, label=reference_label)
    times = evaluations[0].segment_times
    for t_corner in (contour.times if times is None else times)[1:-1]:
        ax_err.axvline(t_corner, color="0.8", lw=0.8, zorder=0)
    ax_err.axhline(0.0, color="0.6", lw=0.6)
    ax_err.set_xlabel("t (s)")
    ax_err.set_ylabel(f"path error e_p ({shown.small_label}), + = tool left")
    ax_err.grid(alpha=0.3)
    ax_err.legend(fontsize=8)
    for seg in contour.segments:
        s = seg.samples(200)
        px, py = seg.point_at(s)
        px, py = px * size, py * size
        if seg.rapid:
            ax_path.plot(px, py, "--", color="0.55", lw=0.7)
        else:
            ax_path.plot(px, py, "k-", lw=1.0)
    ax_path.plot([], [], "k-", lw=1.0, label="command")
    if any(seg.rapid for seg in contour.segments):
        ax_path.plot([], [], "--", color="0.55", lw=0.7, label="rapid (not contoured, to scale)")
    ax_path.set_xlabel(f"x ({shown.length_label})")
    ax_path.set_ylabel(f"y ({shown.length_label})")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.grid(alpha=0.3)
    ax_path.legend(fontsize=8)
    if title:
        ax_err.set_title(title)
    return finish(fig, (ax_err, ax_path), artists, path, own=ax is None)


def plot_command_change(
    command,
    contour,
    path: str | Path | None = None,
    t_end: float | None = None,
    ax=None,
    reference=None,
    corner_times=None,
) -> Drawn:
    """The anticipated command minus the contour's own command, per axis, in mils (um
    when the report units in force are mm).

    Parameters
    ----------
    command : CommandTable
    contour : Contour
    path : str or Path, optional
        Write the figure there.
    t_end : float, optional
        Draw up to this time, s.
    ax : Axes, optional
        Draw here (default: a new figure).
    reference : CommandTable, optional
        The command replaced (default the contour's own; a planned one on a machine with
        motion limits).
    corner_times : sequence of float, optional
        Where to mark the corners, s (default the contour's segment times).

    Returns
    -------
    Drawn
    """
    own = ax is None
    fig, (ax,) = figure_and_axes(ax, (1, 1), (8, 3.8))
    if reference is None:
        ct, cx, cy = contour.command_table(max(command.t[-1], contour.duration))
    else:
        ct, cx, cy = reference.t, reference.xc, reference.yc
    t = command.t if t_end is None else command.t[command.t <= t_end]
    xc, yc = command.at(t)
    shown = current_report_units()
    artists = ax.plot(t, (xc - np.interp(t, ct, cx)) * shown.small, label="x: xc* - xc")
    artists += ax.plot(t, (yc - np.interp(t, ct, cy)) * shown.small, label="y: yc* - yc")
    corners = contour.times if corner_times is None else corner_times
    for t_corner in corners[1:-1]:
        ax.axvline(t_corner, color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"command change ({shown.small_label})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return finish(fig, (ax,), artists, path, own=own)
