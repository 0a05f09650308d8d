"""The live tuner: a page in the browser (Panel and Bokeh) that re-simulates the contour
while a slider moves, beside the linear view of both loops.

:class:`Tuner` (:mod:`hydroservo.tuner.model`) is the state behind the page and needs no
browser; :func:`serve` (:mod:`hydroservo.tuner.app`) serves the page
(``hydroservo tune``).
"""

from __future__ import annotations

from .model import Frame, Tuner

__all__ = ["Tuner", "Frame", "serve", "TunerPage"]


def __getattr__(name: str):
    # the page imports Panel (about 1 s): only when asked for
    if name in ("serve", "TunerPage"):
        from . import app

        return getattr(app, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
