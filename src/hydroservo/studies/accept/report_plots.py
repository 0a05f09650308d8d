"""The pictures of an acceptance report: each test's polar plot (magnified, the data and
the least-squares circles: :func:`hydroservo.studies.circle.plot.plot_circular_test`) and
its ranked contributions, drawn without pyplot."""

from __future__ import annotations

import base64
import io
from functools import lru_cache

__all__ = ["contributions_figure", "fix_figure", "png_base64", "polar_figure"]


@lru_cache(maxsize=4)
def polar_figure(test):
    """The polar plot and the deviation against angle of one test (a matplotlib Figure;
    drawn once for the HTML and the PDF of a report: do not change it)."""
    return test.result.plot().figure


@lru_cache(maxsize=4)
def fix_figure(test):
    """The predicted fix's polar plots (:meth:`.fix.PredictedFix.plot`): the measured test,
    then the identified machine's predicted test after each servo fault's fix, one row
    each (a matplotlib Figure, drawn once for the HTML and the PDF; None without a fix)."""
    from matplotlib.figure import Figure

    if test.fix is None:
        return None
    rows = 1 + len(test.fix.steps)
    fig = Figure(figsize=(13.0, 5.6 * rows))
    axes = fig.subplots(rows, 2, gridspec_kw={"width_ratios": [1.0, 1.25]})
    test.fix.plot(ax=axes)
    fig.suptitle(f"Predicted fix: {test.fix.machine}", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / fig.get_figheight()))  # room for the title
    return fig


def contributions_figure(test, units):
    """A horizontal bar per fault: its share of the faults' effects, %, largest on top."""
    from matplotlib.figure import Figure

    names = [n for n, c in test.contributions.items() if c["percent"] > 0][::-1]
    fig = Figure(figsize=(6.5, 0.45 * max(len(names), 1) + 1.1))
    ax = fig.subplots()
    shares = [test.contributions[n]["percent"] for n in names]
    ax.barh([n.replace("_", " ") for n in names], shares, color="#3b6ea8")
    for k, share in enumerate(shares):
        ax.text(share + 1, k, f"{share:.0f} %", va="center", fontsize=8)
    ax.set_xlim(0, 110)
    ax.set_xlabel("share of the faults' peak-to-valley effects, %")
    ax.set_title(f"Ranked contributions: {test.label(units)}", fontsize=10)
    fig.tight_layout()
    return fig


def png_base64(fig, dpi: int = 100) -> str:
    """The figure as a base64 PNG (for an ``<img src="data:image/png;base64,...">``)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return base64.b64encode(buffer.getvalue()).decode("ascii")
