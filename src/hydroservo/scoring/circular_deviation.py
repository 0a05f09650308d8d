"""The circular test as an index: ``score = "G_b"`` index weights (the shipped
``circle-gb``) score a run by G_b, the circular deviation of the tool over every full
circle of the contour with one least-squares centre (the data arcs of
``--contour circle:R=..,F=..,dir=both``), so that optimize and anticipate tune a design
for the circular test."""

from __future__ import annotations

import math

import numpy as np

from hydroservo.errors import InputError
from hydroservo.motion.circle_command import on_segments

__all__ = ["data_arcs", "check_contour", "circular_deviation_index", "least_squares_circle"]


def least_squares_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """The algebraic least-squares circle (Kasa fit) of points: centre and radius, in.

    Minimises sum (x^2 + y^2 + D x + E y + F)^2; the centre is (-D/2, -E/2).
    """
    a = np.column_stack([x, y, np.ones_like(x)])
    b = -(x * x + y * y)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = -0.5 * d, -0.5 * e
    return float(cx), float(cy), float(math.sqrt(max(cx * cx + cy * cy - f, 0.0)))


def data_arcs(contour) -> list[int]:
    """The segments of ``contour`` that are full circles (feed moves), by index."""
    return [
        i
        for i, seg in enumerate(contour.segments)
        if not seg.rapid and getattr(seg, "sweep", 0.0) >= 2 * math.pi - 1e-9
    ]


def check_contour(contour, name: str) -> None:
    """Refuse a contour a G_b index cannot score: no full circle, or full circles about
    different centres or of different radii."""
    arcs = [contour.segments[i] for i in data_arcs(contour)]
    if not arcs:
        raise InputError(
            f"index '{name}' scores G_b over the contour's full circles, and contour "
            f"'{contour.name}' has none (try --contour circle:R=1,F=40,dir=both)"
        )
    first = arcs[0]
    for arc in arcs[1:]:
        if math.dist(arc.center, first.center) > 1e-9 or abs(arc.radius - first.radius) > 1e-9:
            raise InputError(
                f"index '{name}': contour '{contour.name}' has full circles of different "
                "centres or radii; G_b needs one circle"
            )


def circular_deviation_index(trace, contour) -> float:
    """G_b of a run (in): the range of the distance to the least-squares centre of the
    tool samples taken while the command is on a full circle of the contour (placed by
    the distance the command has travelled, planned or not)."""
    on = on_segments(trace, contour, data_arcs(contour))
    if np.count_nonzero(on) < 16:
        return math.inf
    x, y = trace.x[on], trace.y[on]
    cx, cy, _ = least_squares_circle(x, y)
    return float(np.ptp(np.hypot(x - cx, y - cy)))
