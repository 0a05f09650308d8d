"""report.pdf: the report as A4 pages through matplotlib's PdfPages (no browser at run
time), from the same data as accept.json (:mod:`.report_data`): a first page with the
verdict, the summary and the conditions; per test its polar plot, then its figures,
diagnoses and contributions; then the trends and the predicted fix."""

from __future__ import annotations

import textwrap
from pathlib import Path

from hydroservo.studies.accept.report_data import (
    FIX_HEADER,
    diagnosis_rows,
    figure_rows,
    fix_rows,
    fix_summary,
    number,
    report_data,
)
from hydroservo.studies.accept.report_plots import contributions_figure, fix_figure, polar_figure
from hydroservo.studies.accept.values import stated_conditions

__all__ = ["write_pdf"]

A4 = (8.27, 11.69)  # in
COLOURS = {"PASS": "#2e7d32", "FAIL": "#c62828"}


ROW_CHARACTERS = 115  # characters a table row holds across the page at 7 pt


def _page():
    from matplotlib.figure import Figure

    fig = Figure(figsize=A4)
    return fig


def _table(fig, top: float, title: str, header, rows, marks: int | None = None, height=0.018):
    """A table across the page from ``top`` (figure fraction) down; returns its bottom."""
    fig.text(0.06, top, title, fontsize=11, weight="bold", va="top")
    if not rows:
        return top - 0.03
    top -= 0.02
    bottom = top - height * (len(rows) + 1)
    ax = fig.add_axes((0.06, bottom, 0.88, top - bottom))
    ax.axis("off")
    # each column as wide as its longest text, the page's width shared so (no cell clipped)
    longest = [max(len(str(r[k])) for r in [header, *rows]) + 2 for k in range(len(header))]
    widths = [n / sum(longest) for n in longest]
    table = ax.table(
        cellText=rows, colLabels=header, cellLoc="left", colWidths=widths, bbox=(0, 0, 1, 1)
    )
    table.auto_set_font_size(False)
    table.set_fontsize(min(7.0, 7.0 * ROW_CHARACTERS / sum(longest)))  # smaller, not clipped
    for cell in table.get_celld().values():
        cell.PAD = 0.02  # of the cell's width: the text near its left edge
    if marks is not None:
        for k, row in enumerate(rows):
            colour = COLOURS.get(row[marks])
            if colour:
                cell = table[k + 1, marks]
                cell.set_facecolor(colour)
                cell.get_text().set_color("white")
                cell.get_text().set_weight("bold")
    return bottom - 0.03


def _first_page(acceptance, data):
    fig = _page()
    result = data["verdict"]["result"]
    fig.text(0.06, 0.95, "Circular test acceptance (ISO 230-4)", fontsize=15, weight="bold")
    fig.text(
        0.06,
        0.915,
        f" {result} ",
        fontsize=14,
        weight="bold",
        color="white",
        bbox={"facecolor": COLOURS.get(result, "#757575"), "edgecolor": "none"},
    )
    lines = [textwrap.fill(line, 100, subsequent_indent="  ") for line in data["summary"]]
    fig.text(0.06, 0.885, "\n".join(lines), fontsize=8.5, va="top", family="monospace")
    rows = [[k, textwrap.shorten(v, 90)] for k, v in stated_conditions(acceptance)]
    top = 0.885 - 0.018 * sum(line.count("\n") + 1 for line in lines) - 0.02
    bottom = _table(fig, top, "Test conditions", ["condition", "value"], rows)
    tolerances = data["tolerances"]
    text = (
        "tolerances: none given (figures reported, not judged)"
        if tolerances is None
        else f"tolerances: {tolerances['file']}, class {tolerances['machine_class']}: "
        f"{tolerances['source']}"
    )
    fig.text(0.06, bottom, textwrap.fill(text, 110), fontsize=7.5, va="top")
    return fig


def _test_page(test, data, units):
    fig = _page()
    small = units.small_label
    fig.text(0.06, 0.96, f"Test {test.label(units)}", fontsize=12, weight="bold")
    top = _table(
        fig,
        0.94,
        "Figures",
        ["figure", "value", f"limit {small}", "result"],
        figure_rows(data, test.name),
        3,
    )
    rows = [[textwrap.shorten(c, 75) for c in row] for row in diagnosis_rows(data, test.name)]
    header = ["fault", "value", "unit", "95 %", "per axis", "limit", "result", "cannot separate"]
    top = _table(fig, top, "Diagnosis", header, rows, 6)
    contributions = [
        [
            n.replace("_", " "),
            number(c["percent"], ".1f"),
            *(number(v) for k, v in c.items() if k not in ("percent", "cross_talk_with")),
        ]
        for n, c in data["contributions"][test.name].items()
    ]
    header = ["fault", "share %", f"peak to valley {small}", f"G_b less G_b without it, {small}"]
    _table(fig, top, "Ranked contributions", header, contributions)
    return fig


def _last_page(acceptance, data):
    fig = _page()
    top = 0.96
    for trend in data["history"]:
        keys = list(trend["now"])
        rows = [[r["date"], *(number(r.get(k)) for k in keys)] for r in trend["reports"]]
        rows.append(["this report", *(number(trend["now"][k]) for k in keys)])
        rows.append(
            ["since last", *(number(trend["change_since_last"].get(k), "+.3g") for k in keys)]
        )
        top = _table(fig, top, f"Trends: {trend['test']}", ["date", *keys], rows)
    _fix_tables(fig, top, acceptance, data)
    return fig


def _fix_tables(fig, top: float, acceptance, data) -> None:
    """The predicted fix of each test: its one line and its table of settings."""
    units = acceptance.report_units
    small = units.small_label
    if not data["fixes"]:
        fig.text(0.06, top, "Predicted fix", fontsize=11, weight="bold", va="top")
        fig.text(0.06, top - 0.025, "No fix predicted for this report.", fontsize=8.5, va="top")
        return
    header = [h if "G_b" not in h else f"{h}, {small}" for h in FIX_HEADER]
    for test in acceptance.tests:
        entry = data["fixes"][test.name]
        fig.text(
            0.06, top, f"Predicted fix: {test.label(units)}", fontsize=11, weight="bold", va="top"
        )
        line = textwrap.fill(fix_summary(entry, small), 125)
        fig.text(0.06, top - 0.022, line, fontsize=7, va="top")
        top -= 0.022 + 0.011 * (line.count("\n") + 1)
        rows = [[textwrap.shorten(c, 45) for c in row] for row in fix_rows(entry, small)]
        if rows:
            top = _table(fig, top + 0.01, "", header, rows, height=0.016)


def write_pdf(acceptance, target: str | Path) -> Path:
    """Write the PDF report (through a temporary name, :func:`hydroservo.io.files.written`)."""
    from matplotlib.backends.backend_pdf import PdfPages

    from hydroservo.io.files import written

    data = report_data(acceptance)
    units = acceptance.report_units
    with written(target) as staged, PdfPages(staged) as pdf:
        pdf.savefig(_first_page(acceptance, data))
        for test in acceptance.tests:
            pdf.savefig(polar_figure(test))
            pdf.savefig(_test_page(test, data, units))
            pdf.savefig(contributions_figure(test, units))
        pdf.savefig(_last_page(acceptance, data))
        for test in acceptance.tests:
            figure = fix_figure(test)
            if figure is not None:
                pdf.savefig(figure)
        info = pdf.infodict()
        info["Title"] = "Circular test acceptance (ISO 230-4)"
        info["Creator"] = "hydroservo accept"
    return Path(target)
