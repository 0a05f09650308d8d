"""report.html: one self-contained file (inline CSS, the plots as base64 PNG, no external
URL), made from the same data as accept.json (:mod:`.report_data`): the summary and the
verdict, the test conditions, per test the polar plot, the figures and the diagnoses with
PASS/FAIL, the ranked contributions, then the trends and the predicted fix."""

from __future__ import annotations

from html import escape

from hydroservo.studies.accept.report_data import (
    FIX_HEADER,
    diagnosis_rows,
    figure_rows,
    fix_rows,
    fix_summary,
    number,
    report_data,
)
from hydroservo.studies.accept.report_plots import (
    contributions_figure,
    fix_figure,
    png_base64,
    polar_figure,
)
from hydroservo.studies.accept.values import stated_conditions

__all__ = ["html_report"]

STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.mark { font-weight: bold; padding: 0 0.4em; border-radius: 3px; }
.mark.pass { color: #fff; background: #2e7d32; } .mark.fail { color: #fff; background: #c62828; }
.verdict { font-size: 1.3em; padding: 0.5em 0.8em; border-radius: 4px; color: #fff; }
.verdict.PASS { background: #2e7d32; } .verdict.FAIL { background: #c62828; }
.verdict.NOT { background: #757575; }
.summary { background: #f4f4f4; padding: 0.6em 1em; border-left: 4px solid #555; }
img { max-width: 100%; } .note { color: #555; font-size: 0.88em; }
"""


def _mark(text: str) -> str:
    if text in ("PASS", "FAIL"):
        return f'<span class="mark {text.lower()}">{text}</span>'
    return escape(text)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _table(header: list[str], rows: list[list[str]], css: str, marks: int | None = None) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = []
        for k, cell in enumerate(row):
            if k == marks:
                cells.append(f"<td>{_mark(cell)}</td>")
            else:
                cls = ' class="num"' if _is_number(cell) else ""
                cells.append(f"<td{cls}>{escape(cell)}</td>")
        body.append(f"<tr>{''.join(cells)}</tr>")
    return f'<table class="{css}"><tr>{head}</tr>{"".join(body)}</table>'


def _test_section(test, data, units) -> str:
    name = test.name
    label = escape(test.label(units))
    polar = png_base64(polar_figure(test))
    bars = png_base64(contributions_figure(test, units))
    rows = [
        [
            n.replace("_", " "),
            number(c["percent"], ".1f"),
            *(number(v) for k, v in c.items() if k not in ("percent", "cross_talk_with")),
            ", ".join(n.replace("_", " ") for n in c["cross_talk_with"]) or "-",
        ]
        for n, c in data["contributions"][name].items()
    ]
    small = units.small_label
    return f"""
<section class="test" id="test-{escape(name)}">
<h2>Test {label}</h2>
<p class="note">files: {escape(", ".join(run.label for run in test.result.runs))};
faults from {escape(test.fault_source)}</p>
<img class="polar" alt="polar plot {label}" src="data:image/png;base64,{polar}">
<h3>Figures (ISO 230-4)</h3>
{_table(["figure", "value", f"limit {small}", "result"], figure_rows(data, name), "figures", 3)}
<h3>Diagnosis</h3>
{
        _table(
            [
                "fault",
                "value",
                "unit",
                "95 % interval",
                "per axis",
                "limit",
                "result",
                "cannot separate",
            ],
            diagnosis_rows(data, name),
            "diagnosis",
            6,
        )
    }
<h3>Ranked contributions</h3>
<p class="note">each fault's fitted peak-to-valley effect on the radial deviation as a share
of the sum of all faults' effects (the shares add to 100 %), and G_b less G_b of the data
with that fault alone removed; cross-talk: the faults whose fitted shapes overlap it by over
10 % of the largest contribution (the fit separates them, but a misfit of one moves the
other).</p>
{
        _table(
            [
                "fault",
                "share %",
                f"peak to valley {small}",
                f"G_b less G_b without it, {small}",
                "cross-talk",
            ],
            rows,
            "contributions",
        )
    }
<img class="contributions" alt="ranked contributions {label}" src="data:image/png;base64,{bars}">
</section>"""


def _history(data) -> str:
    if not data["history"]:
        return ""
    parts = ["<h2>Trends: earlier reports of this machine</h2>"]
    for trend in data["history"]:
        keys = list(trend["now"])
        rows = [[r["date"], *(number(r.get(k)) for k in keys)] for r in trend["reports"]]
        rows.append(["this report", *(number(trend["now"][k]) for k in keys)])
        rows.append(
            [
                "change since last",
                *(number(trend["change_since_last"].get(k), "+.3g") for k in keys),
            ]
        )
        rows.append(
            [
                "change since first",
                *(number(trend["change_since_first"].get(k), "+.3g") for k in keys),
            ]
        )
        parts.append(f"<h3>{escape(trend['test'])}</h3>")
        parts.append(_table(["date", *keys], rows, "history"))
    return "\n".join(parts)


def _fixes(acceptance, data) -> str:
    small = acceptance.report_units.small_label
    if not data["fixes"]:
        return (
            '<h2>Predicted fix</h2><section id="fixes"><p class="note">No fix predicted '
            "for this report.</p></section>"
        )
    parts = []
    for test in acceptance.tests:
        entry = data["fixes"][test.name]
        label = escape(test.label(acceptance.report_units))
        parts.append(f"<h3>{label}</h3>")
        parts.append(f'<p class="note fix-note">{escape(fix_summary(entry, small))}</p>')
        if entry["rows"]:
            header = [h if "G_b" not in h else f"{h}, {small}" for h in FIX_HEADER]
            parts.append(_table(header, fix_rows(entry, small), "fixes"))
        figure = fix_figure(test)
        if figure is not None:
            parts.append(
                f'<img class="fix" alt="predicted fix {label}" '
                f'src="data:image/png;base64,{png_base64(figure, dpi=70)}">'
            )
    return f'<h2>Predicted fix</h2><section id="fixes">{"".join(parts)}</section>'


def html_report(acceptance) -> str:
    """The report as one HTML document (text)."""
    data = report_data(acceptance)
    units = acceptance.report_units
    result = data["verdict"]["result"]
    summary = "".join(f"<li>{escape(line)}</li>" for line in data["summary"])
    conditions = stated_conditions(acceptance)
    tolerances = data["tolerances"]
    judged = (
        "no tolerance file: figures reported, not judged"
        if tolerances is None
        else f"{tolerances['file']}, class {tolerances['machine_class']}: {tolerances['source']}"
    )
    tests = "".join(_test_section(t, data, units) for t in acceptance.tests)
    title = "Circular test acceptance" + (
        f": {acceptance.conditions.machine}" if acceptance.conditions is not None else ""
    )
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>
<style>{STYLE}</style></head><body>
<h1>{escape(title)}</h1>
<p><span class="verdict {result.split()[0]}" id="verdict">{escape(result)}</span></p>
<ul class="summary" id="summary">{summary}</ul>
<h2>Test conditions (ISO 230-4)</h2>
{_table(["condition", "value"], conditions, "conditions")}
<p class="note">tolerances: {escape(judged)}</p>
{tests}
{_history(data)}
{_fixes(acceptance, data)}
<p class="note">{escape(data["units"])}; made by hydroservo accept</p>
</body></html>
"""
