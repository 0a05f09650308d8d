"""The live tuner: a page in the browser (Panel and Bokeh) that re-simulates the contour
while a slider moves, beside the linear view of both loops.

:class:`Tuner` (:mod:`hydroservo.app.model`) is the state behind the page and needs no
browser; :func:`serve` (:mod:`hydroservo.app.server`) serves the page
(``hydroservo tune``): loopback only, its websocket open to its own page only, every file
in one working folder (:mod:`hydroservo.app.workdir`).
"""

from __future__ import annotations

from hydroservo.app.model import Frame, Tuner

__all__ = ["Tuner", "Frame", "serve", "TunerPage"]


def __getattr__(name: str):
    # the page imports Panel (about 1 s): only when asked for
    if name == "TunerPage":
        from hydroservo.app.page import TunerPage

        return TunerPage
    if name == "serve":
        from hydroservo.app.server import serve

        return serve
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
