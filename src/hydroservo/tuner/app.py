"""The tuner's page (Panel widgets, Bokeh plots) and the server that serves it.

One :class:`TunerPage` per browser session, on its own :class:`~hydroservo.tuner.Tuner`.
A slider streams its value while dragged (``value``, not ``value_throttled``); every
change asks for one redraw on the next tick of the server's loop, so a burst of slider
events while a frame is computed is drawn once, with the latest values. A redraw
replaces the data of the Bokeh ``ColumnDataSource`` of every plot in place, in one
message to the browser. Optimization and anticipation run in a thread and report
through the page's loop.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from functools import partial

import numpy as np
import panel as pn
from bokeh.core.property.vectorization import value as text_value
from bokeh.models import (
    ColumnDataSource,
    CustomJSTickFormatter,
    DataRange1d,
    Div,
    Label,
    Legend,
    LegendItem,
    Range1d,
    Slider,
    Span,
)
from bokeh.plotting import figure
from panel.io.state import set_curdoc

from ..circle.plot import COLORS as CIRCLE_COLORS
from ..design import DESIGN_KEYS
from ..errors import InputError, SearchFailed
from ..machine import MACHINE_KEYS
from .circle_view import FEED_IN_PER_MIN, RADIUS_IN, CircleWorker
from .model import DESIGN_UNITS, LOOP_NAMES, Frame, Tuner, slider_value

__all__ = ["TunerPage", "serve", "SLIDER_STEPS"]

SLIDER_STEPS = 400  # positions of a slider across its (logarithmic) range
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")  # x vel, x pos, y vel, y pos
OK_COLOR, BAD_COLOR = "#2ca02c", "#d62728"
PROGRESS_INTERVAL_S = 0.1  # the optimizer's progress is drawn at most this often
CURVES = tuple((axis, loop) for axis in ("x", "y") for loop in LOOP_NAMES)
PLOT_HEIGHT = 260


def _shown(value: float) -> str:
    """A value as typed back into its field: every digit it has."""
    return f"{value:.12g}"


def _empty(*names: str) -> dict[str, list]:
    return {name: [] for name in names}


def _figure(title: str, x_label: str, y_label: str, **options):
    fig = figure(
        title=title,
        height=PLOT_HEIGHT,
        sizing_mode="stretch_width",
        tools="pan,wheel_zoom,box_zoom,reset,save",
        toolbar_location="right",
        output_backend="webgl",  # measured: 25-35 ms less per redraw than canvas here
        **options,
    )
    fig.xaxis.axis_label = x_label
    fig.yaxis.axis_label = y_label
    fig.title.text_font_size = "11pt"
    return fig


def _set(model, name: str, value) -> None:
    """Set a Bokeh property only when it changes (every set is a message to the page)."""
    if getattr(model, name) != value:
        setattr(model, name, value)


def _same(old, new) -> bool:
    if isinstance(new, np.ndarray) and isinstance(old, np.ndarray):
        return old.shape == new.shape and np.array_equal(old, new, equal_nan=True)
    return list(old) == list(new)


def _plotted(column):
    """A column of numbers as float32; anything else (colours) as it is."""
    if isinstance(column, np.ndarray) and column.dtype.kind == "f":
        return column.astype(np.float32)
    if isinstance(column, list) and column and isinstance(column[0], float):
        return np.asarray(column, dtype=np.float32)
    return column


def _send(source: ColumnDataSource, data: dict) -> None:
    """Update a plot's data in place, sending only the columns that changed.

    Numbers go as float32 (7 digits: plenty on a screen, half the bytes); a column set
    or length that changes replaces the whole data, else only changed columns are sent
    (the Bode frequencies, the time grid of an unchanged run length are not).
    """
    data = {k: _plotted(v) for k, v in data.items()}
    old = source.data
    lengths = {len(v) for v in data.values()}
    if set(old) != set(data) or {len(v) for v in old.values()} != lengths:
        source.data = data
        return
    changed = {k: v for k, v in data.items() if not _same(old[k], v)}
    if changed:
        source.data.update(changed)


def _hide_empty_legend_items(fig) -> None:
    """Legend entries only for lines that have data (no 'compared' without a comparison)."""
    for legend in fig.legend:
        for item in legend.items:
            _set(
                item,
                "visible",
                any(len(next(iter(r.data_source.data.values()), ())) > 0 for r in item.renderers),
            )


def _cell(text: str, ok: bool) -> str:
    """A table cell, green when the requirement is met, red when not."""
    return f'<td style="color:{OK_COLOR if ok else BAD_COLOR}">{text}</td>'


def _hz(w: float) -> str:
    """A frequency in rad/s with its Hz."""
    return "—" if not math.isfinite(w) else f"{w:.1f} ({w / (2 * math.pi):.2f} Hz)"


class _ParameterControl:
    """One design parameter: a logarithmic slider, its exact value, its bounds."""

    def __init__(self, page: TunerPage, key: str):
        self.page, self.key = page, key
        low, high = page.tuner.bounds[key]
        value = getattr(page.tuner.design, key)
        # a Bokeh slider: its changes reach the page at once (a Panel widget's come
        # debounced by 50 ms); the page's own redraw scheduling is the throttle
        self.slider = Slider(
            title=f"{key} ({DESIGN_UNITS[key]})",
            start=math.log10(low),
            end=math.log10(high),
            value=math.log10(value),
            step=(math.log10(high) - math.log10(low)) / SLIDER_STEPS,
            format=CustomJSTickFormatter(code="return (10 ** tick).toPrecision(4)"),
            sizing_mode="stretch_width",
            css_classes=[f"hs-slider-{key}"],
        )
        self.text = pn.widgets.TextInput(
            value=_shown(value), width=105, css_classes=[f"hs-value-{key}"], margin=(18, 5, 5, 5)
        )
        self.bounds = pn.pane.HTML(self._bounds_html(), width=120, margin=(22, 5, 5, 5))
        self.slider.on_change("value", self._slid)
        self.text.param.watch(self._typed, "value")
        self.view = pn.Row(
            pn.pane.Bokeh(self.slider, sizing_mode="stretch_width"),
            self.text,
            self.bounds,
            sizing_mode="stretch_width",
        )

    def _bounds_html(self) -> str:
        low, high = self.page.tuner.bounds[self.key]
        return f'<span style="font-size:9pt;color:#555">{low:.4g} … {high:.4g}</span>'

    def _slid(self, attr: str, old: float, new: float) -> None:
        if self.page.syncing:
            return
        self.page.changed()
        value = slider_value(new)
        self.page.tuner.set(self.key, value)
        with self.page.sync(), self.page.in_doc():
            self.text.value = _shown(value)
        self.page.redraw()

    def _typed(self, event) -> None:
        if self.page.syncing:
            return
        self.page.changed()
        try:
            self.page.tuner.set(self.key, event.new)
        except InputError as exc:
            self.page.fail(str(exc))
            with self.page.sync():
                self.text.value = _shown(getattr(self.page.tuner.design, self.key))
            return
        self.page.redraw()  # which moves the slider (a Bokeh model: only while drawing)

    def show(self) -> None:
        """Move the slider, the field and the bounds to the tuner's design, where they
        differ (a slider already at the value, to the digits shown, is not moved: one
        being dragged would jump). Call while drawing (the document locked)."""
        low, high = self.page.tuner.bounds[self.key]
        value = getattr(self.page.tuner.design, self.key)
        with self.page.sync():
            if (self.slider.start, self.slider.end) != (math.log10(low), math.log10(high)):
                self.slider.update(
                    start=math.log10(low),
                    end=math.log10(high),
                    step=(math.log10(high) - math.log10(low)) / SLIDER_STEPS,
                )
                self.bounds.object = self._bounds_html()
            if slider_value(self.slider.value) != value:
                self.slider.value = min(max(math.log10(value), self.slider.start), self.slider.end)
            if self.text.value != _shown(value):
                self.text.value = _shown(value)


class TunerPage:
    """The page of one session: widgets, plots, and the redraw that joins them.

    Parameters
    ----------
    tuner : Tuner
        The state this page shows and changes (the page's own).

    Attributes
    ----------
    view : panel layout
        What is served.
    latencies_ms : deque of float
        Server side, per redraw: milliseconds from the first change it draws (a slider
        or field event arriving) to its data being handed to the browser.
    """

    def __init__(self, tuner: Tuner, circle: bool = True):
        self.tuner = tuner
        self.syncing = False
        self.latencies_ms: deque[float] = deque(maxlen=2000)
        self._changed_at: float | None = None
        self._scheduled = False
        self._cancel = threading.Event()
        self._busy = False
        self.doc = None
        self.message = pn.pane.Alert(
            "", alert_type="danger", visible=False, css_classes=["hs-message"]
        )
        self.notice = pn.pane.HTML("", css_classes=["hs-notice"], sizing_mode="stretch_width")
        self.controls = {key: _ParameterControl(self, key) for key in DESIGN_KEYS}
        # Bokeh Divs, not Panel HTML panes: a pane's update re-sends its styles (a walk of
        # the whole document, tens of ms), a Div's text is one property
        # fixed heights: text that changes never moves the plots (a relayout of every plot)
        self.summary = Div(
            text="", sizing_mode="stretch_width", height=105, css_classes=["hs-summary"]
        )
        self.margins_table = Div(
            text="", sizing_mode="stretch_width", height=130, css_classes=["hs-margins"]
        )
        self._build_plots()
        self.circle_worker = CircleWorker(self._circle_done) if circle else None
        self._build_circle()
        self._build_machine()
        self._build_actions()
        self.view = self._layout()
        self._draw(self.tuner.frame())

    # --- redraw -------------------------------------------------------------------------

    class _Sync:
        def __init__(self, page):
            self.page = page

        def __enter__(self):
            self.before = self.page.syncing
            self.page.syncing = True

        def __exit__(self, *exc):
            self.page.syncing = self.before

    def sync(self) -> TunerPage._Sync:
        """While it lasts, widget changes are the page's own (not the user's)."""
        return TunerPage._Sync(self)

    def in_doc(self):
        """A context in which Panel widgets update this page's document at once."""
        from contextlib import nullcontext

        return nullcontext() if self.doc is None else set_curdoc(self.doc)

    def changed(self) -> None:
        """Note when the first change of the next redraw arrived."""
        if self._changed_at is None:
            self._changed_at = time.perf_counter()

    def redraw(self) -> None:
        """Ask for one redraw with the tuner's state on the next tick (at once without a
        server, e.g. in a test)."""
        if self.doc is None:
            self.doc = pn.state.curdoc
        if self.doc is None or self.doc.session_context is None:
            self._redraw()
            return
        if not self._scheduled:
            self._scheduled = True
            self.doc.add_next_tick_callback(self._redraw)

    def _redraw(self) -> None:
        self._scheduled = False
        try:
            frame = self.tuner.frame()
        except InputError as exc:  # a machine the linear analysis cannot take
            self.fail(str(exc))
            self._changed_at = None
            return
        if self.doc is not None:
            with set_curdoc(self.doc), pn.io.hold(self.doc):
                self._draw(frame)
        else:
            self._draw(frame)

    def fail(self, message: str) -> None:
        """Show a message (bad input, a failed operation); the page goes on working."""
        self.message.object = message
        self.message.visible = True

    def _clear_message(self) -> None:
        if self.message.visible:
            self.message.visible = False

    def _draw(self, frame: Frame) -> None:
        began = self._changed_at
        self._changed_at = None
        self._clear_message()
        _send(self.error_source, frame.path_error())
        _send(self.window_source, frame.peak_windows())
        _send(self.peak_source, frame.peaks())
        _send(self.tool_source, frame.magnified())
        self.path_fig.title.text = f"Contour, error magnified x{frame.magnification:g}"
        self._draw_bode(frame, self.bode_sources, self.margin_sources)
        self._draw_step(frame, self.step_sources)
        self._draw_reference(frame.magnification)
        kept = self.tuner.anticipation()
        if kept is not None:
            after = kept.result.after
            _send(
                self.anticipated_source,
                {"t_s": after.trace.t, "e_mils": np.asarray(after.trace.path_error) * 1e3},
            )
        else:
            _send(self.anticipated_source, _empty("t_s", "e_mils"))
        self.margins_table.text = self._margins_html(frame)
        one_axis = len(frame.margins.axis_names) == 1
        for axis, item in self.step_legend.items():
            _set(item, "label", text_value("both axes" if one_axis else f"{axis} axis"))
        for fig in self.figures:
            _hide_empty_legend_items(fig)
        ms = None if began is None else 1e3 * (time.perf_counter() - began)
        if ms is not None:
            self.latencies_ms.append(ms)
        self.summary.text = self._summary_html(frame, ms)
        for control in self.controls.values():
            control.show()
        if self.circle_worker is not None:
            self.circle_worker.request(frame.design, self.tuner.machine)

    def _draw_bode(self, frame: Frame, sources: dict, marks: dict | None) -> None:
        shown = {(c.axis, c.loop): c for c in frame.bode}
        both = len(frame.margins.axis_names) == 1
        gm_marks, pm_marks = (
            _empty("w", "low", "high", "color"),
            _empty("w", "low", "high", "color"),
        )
        for (axis, loop), source in sources.items():
            curve = shown.get((axis, loop))
            if curve is None:
                _send(source, _empty("omega", "mag_db", "phase_deg"))
                continue
            _send(
                source,
                {
                    "omega": curve.omega_rad_s,
                    "mag_db": curve.magnitude_db,
                    "phase_deg": curve.phase_deg,
                },
            )
            m = curve.margins
            color = OK_COLOR if curve.met else BAD_COLOR
            if math.isfinite(m.phase_crossover):
                gain = float(
                    np.interp(
                        np.log(m.phase_crossover), np.log(curve.omega_rad_s), curve.magnitude_db
                    )
                )
                gm_marks["w"].append(m.phase_crossover)
                gm_marks["low"].append(gain)
                gm_marks["high"].append(0.0)
                gm_marks["color"].append(color)
            if math.isfinite(m.gain_crossover):
                phase = float(
                    np.interp(np.log(m.gain_crossover), np.log(curve.omega_rad_s), curve.phase_deg)
                )
                pm_marks["w"].append(m.gain_crossover)
                pm_marks["low"].append(-180.0)
                pm_marks["high"].append(phase)
                pm_marks["color"].append(color)
        if marks is not None:
            _send(marks["gm"], gm_marks)
            _send(marks["pm"], pm_marks)
            for (axis, loop), item in self.bode_legend.items():
                _set(item, "visible", (axis, loop) in shown)
                _set(item, "label", text_value(f"{loop} loop" if both else f"{axis} {loop} loop"))

    def _draw_step(self, frame: Frame, sources: dict) -> None:
        curves = {c.axis: c for c in frame.step}
        for axis, source in sources.items():
            curve = curves.get(axis)
            _send(
                source,
                {"t_s": curve.t_s, "position": curve.position}
                if curve is not None
                else _empty("t_s", "position"),
            )

    def _draw_reference(self, magnification: float) -> None:
        ref = self.tuner.reference
        if ref is None:
            _send(self.ref_error_source, _empty("t_s", "e_mils"))
            _send(self.ref_tool_source, _empty("x_in", "y_in"))
            for source in (*self.ref_bode_sources.values(), *self.ref_step_sources.values()):
                _send(source, {k: [] for k in source.data})
            return
        _send(self.ref_error_source, ref.path_error())
        from .model import magnified_path

        gx, gy = magnified_path(ref.evaluation, magnification)  # the design's scale
        _send(self.ref_tool_source, {"x_in": gx, "y_in": gy})
        self._draw_bode(ref, self.ref_bode_sources, None)
        self._draw_step(ref, self.ref_step_sources)

    def _summary_html(self, frame: Frame, ms: float | None) -> str:
        ev = frame.evaluation
        total = sum(ev.terms.values())
        terms = "".join(
            f"<td>{name} = {value:.4g} <small>({100 * value / total:.0f} %)</small></td>"
            if total > 0 and math.isfinite(total)
            else f"<td>{name} = {value:.4g}</td>"
            for name, value in ev.terms.items()
        )
        state = "completed"
        if not ev.completed:
            state = f'<b style="color:{BAD_COLOR}">{ev.reason}</b>'
        elif ev.oscillating:
            state = f'<b style="color:{BAD_COLOR}">oscillating: {ev.reason}</b>'
        ref = self.tuner.reference
        compared = (
            f"<br>compared with {self.tuner.reference_name}: I = {ref.evaluation.index:.6g}"
            if ref is not None
            else ""
        )
        kept = self.tuner.anticipation()
        anticipated = (
            f"<br>anticipated command ({kept.method}): I = {kept.result.after.index:.6g}"
            if kept is not None
            else ""
        )
        shown_ms = "" if ms is None else f"{ms:.3f}"
        timing = "" if ms is None else f" · redrawn {ms:.0f} ms after the change"
        return (
            f'<div style="font-size:11pt">performance index '
            f'<span id="hs-index" data-index="{ev.index!r}" data-ms="{shown_ms}" '
            f'style="font-size:20pt;font-weight:bold">{ev.index:.6g}</span> '
            f"= f1 + f2 + f3 + f4 &nbsp; {state}, t_f = {ev.t_f:.4g} s, "
            f"max |e_p| = {1e3 * ev.max_abs_error:.4g} mils"
            f'<table style="font-size:10pt"><tr>{terms}</tr></table>'
            f'<small style="color:#666">frame computed in {1e3 * frame.seconds:.1f} ms{timing}'
            f"</small>{compared}{anticipated}</div>"
        )

    def _margins_html(self, frame: Frame) -> str:
        result = frame.margins
        req = result.requirement
        rows = []
        for curve in frame.bode:
            m = curve.margins
            closed = result.closed_loop(curve.axis, curve.loop)
            gm_ok = m.closed_loop_stable and m.gain_margin_db >= req.gain_margin_db
            pm_ok = m.closed_loop_stable and m.phase_margin_deg >= req.phase_margin_deg
            lag = (
                f"{1e3 * result.following_error_in(curve.axis):.3g}"
                if curve.loop == "position"
                else "—"
            )
            rows.append(
                f"<tr><td>{curve.label}</td>{_cell(f'{m.gain_margin_db:.2f}', gm_ok)}"
                f"{_cell(f'{m.phase_margin_deg:.2f}', pm_ok)}<td>{_hz(m.phase_crossover)}</td>"
                f"<td>{_hz(m.gain_crossover)}</td><td>{_hz(closed.bandwidth)}</td>"
                f"<td>{closed.kv:.4g}</td><td>{lag}</td>"
                + _cell("stable" if m.closed_loop_stable else "UNSTABLE", m.closed_loop_stable)
                + "</tr>"
            )
        met = result.meets_requirement
        verdict = (
            f'<b style="color:{OK_COLOR if met else BAD_COLOR}">'
            f"{'meets' if met else 'VIOLATES'} the stability requirement "
            f"(GM ≥ {req.gain_margin_db:g} dB, PM ≥ {req.phase_margin_deg:g} deg on both loops)</b>"
        )
        return (
            f'<div style="font-size:10pt">{verdict}<table class="hs-margins-table">'
            "<tr><th>loop (rigid shaft)</th><th>GM dB</th><th>PM deg</th>"
            "<th>w_pc rad/s</th><th>w_gc rad/s</th><th>bandwidth rad/s</th><th>Kv 1/s</th>"
            f"<th>lag at {result.feed_in_per_s:g} in/s, mils</th><th>closed loop</th></tr>"
            + "".join(rows)
            + "</table></div>"
        )

    # --- plots --------------------------------------------------------------------------

    def _build_plots(self) -> None:
        self.error_source = ColumnDataSource(_empty("t_s", "e_mils"), name="hs-path-error")
        self.ref_error_source = ColumnDataSource(_empty("t_s", "e_mils"))
        self.anticipated_source = ColumnDataSource(_empty("t_s", "e_mils"))
        self.window_source = ColumnDataSource(_empty("left_s", "right_s"))
        self.peak_source = ColumnDataSource(_empty("t_s", "e_mils"))
        err = _figure(
            "Path error against time (shaded: the contour's peak windows)", "t (s)", "e_p (mils)"
        )
        line = err.line(
            "t_s", "e_mils", source=self.error_source, line_width=1.6, legend_label="design"
        )
        ref = err.line(
            "t_s",
            "e_mils",
            source=self.ref_error_source,
            color="#777",
            line_dash="dashed",
            legend_label="compared",
        )
        ant = err.line(
            "t_s",
            "e_mils",
            source=self.anticipated_source,
            color="#ff7f0e",
            legend_label="anticipated command",
        )
        err.y_range = DataRange1d(renderers=[line, ref, ant])
        err.quad(
            left="left_s",
            right="right_s",
            bottom=-1e9,
            top=1e9,
            source=self.window_source,
            fill_color="#1f77b4",
            fill_alpha=0.07,
            line_alpha=0,
        )
        err.scatter(
            "t_s",
            "e_mils",
            source=self.peak_source,
            size=8,
            marker="triangle",
            color="black",
            legend_label="peaks",
        )
        err.add_layout(Span(location=0, dimension="width", line_color="#999", line_width=0.8))
        err.legend.location = "top_left"
        err.legend.label_text_font_size = "8pt"
        err.legend.click_policy = "hide"
        self.error_fig = err

        self.tool_source = ColumnDataSource(_empty("x_in", "y_in"), name="hs-contour")
        self.ref_tool_source = ColumnDataSource(_empty("x_in", "y_in"))
        path = _figure("Contour, error magnified", "x (in)", "y (in)", match_aspect=True)
        feed, rapid = self._command_path()
        path.line(feed[0], feed[1], color="black", line_width=1, legend_label="command")
        if rapid is not None:
            path.line(rapid[0], rapid[1], color="#888", line_dash="dashed", line_width=0.7)
        path.line(
            "x_in",
            "y_in",
            source=self.tool_source,
            color=COLORS[0],
            line_width=1.4,
            legend_label="tool",
        )
        path.line(
            "x_in",
            "y_in",
            source=self.ref_tool_source,
            color="#777",
            line_dash="dashed",
            legend_label="compared",
        )
        path.legend.location = "bottom_right"
        path.legend.label_text_font_size = "8pt"
        self.path_fig = path

        req = self.tuner.requirement
        mag = _figure(
            "Bode magnitude of the open loops", "ω (rad/s)", "gain (dB)", x_axis_type="log"
        )
        phase = _figure(
            "Bode phase", "ω (rad/s)", "phase (deg)", x_axis_type="log", x_range=mag.x_range
        )
        self.bode_sources = {
            c: ColumnDataSource(
                _empty("omega", "mag_db", "phase_deg"), name=f"hs-bode-{c[0]}-{c[1]}"
            )
            for c in CURVES
        }
        self.ref_bode_sources = {
            c: ColumnDataSource(_empty("omega", "mag_db", "phase_deg")) for c in CURVES
        }
        self.bode_legend = {}
        items = []
        for color, curve in zip(COLORS, CURVES):
            a = mag.line(
                "omega", "mag_db", source=self.bode_sources[curve], color=color, line_width=1.5
            )
            b = phase.line(
                "omega", "phase_deg", source=self.bode_sources[curve], color=color, line_width=1.5
            )
            for fig in (mag, phase):
                fig.line(
                    "omega",
                    "mag_db" if fig is mag else "phase_deg",
                    source=self.ref_bode_sources[curve],
                    color=color,
                    line_dash="dashed",
                    alpha=0.6,
                )
            item = LegendItem(label=f"{curve[0]} {curve[1]} loop", renderers=[a, b])
            self.bode_legend[curve] = item
            items.append(item)
        mag.add_layout(Legend(items=items, location="top_right", label_text_font_size="8pt"))
        self.margin_sources = {
            "gm": ColumnDataSource(_empty("w", "low", "high", "color")),
            "pm": ColumnDataSource(_empty("w", "low", "high", "color")),
        }
        mag.segment(
            "w", "low", "w", "high", source=self.margin_sources["gm"], color="color", line_width=4
        )
        phase.segment(
            "w", "low", "w", "high", source=self.margin_sources["pm"], color="color", line_width=4
        )
        mag.add_layout(Span(location=0, dimension="width", line_color="#999"))
        phase.add_layout(Span(location=-180, dimension="width", line_color="#999"))
        if req.enabled:
            mag.add_layout(
                Span(
                    location=-req.gain_margin_db,
                    dimension="width",
                    line_color="#999",
                    line_dash="dashed",
                )
            )
            phase.add_layout(
                Span(
                    location=-180 + req.phase_margin_deg,
                    dimension="width",
                    line_color="#999",
                    line_dash="dashed",
                )
            )
            mag.add_layout(
                Label(
                    x=5,
                    y=5,
                    x_units="screen",
                    y_units="screen",
                    text_font_size="8pt",
                    text="bars: gain margin at the phase crossover "
                    f"(dashed: -{req.gain_margin_db:g} dB required)",
                )
            )
            phase.add_layout(
                Label(
                    x=5,
                    y=5,
                    x_units="screen",
                    y_units="screen",
                    text_font_size="8pt",
                    text="bars: phase margin at the gain crossover "
                    f"(dashed: {req.phase_margin_deg:g} deg required)",
                )
            )
        self.bode_mag_fig, self.bode_phase_fig = mag, phase

        step = _figure(
            "Step response of the closed position loop (linear)", "t (s)", "position / step"
        )
        self.step_sources = {
            a: ColumnDataSource(_empty("t_s", "position"), name=f"hs-step-{a}") for a in ("x", "y")
        }
        self.ref_step_sources = {a: ColumnDataSource(_empty("t_s", "position")) for a in ("x", "y")}
        self.step_legend, compared = {}, []
        for color, axis in zip((COLORS[1], COLORS[3]), ("x", "y")):
            line = step.line(
                "t_s", "position", source=self.step_sources[axis], color=color, line_width=1.5
            )
            self.step_legend[axis] = LegendItem(label=f"{axis} axis", renderers=[line])
            compared.append(
                step.line(
                    "t_s",
                    "position",
                    source=self.ref_step_sources[axis],
                    color=color,
                    line_dash="dashed",
                    alpha=0.6,
                )
            )
        step.add_layout(
            Legend(
                items=[
                    *self.step_legend.values(),
                    LegendItem(label="compared", renderers=compared),
                ],
                location="bottom_right",
                label_text_font_size="8pt",
            )
        )
        step.add_layout(Span(location=1, dimension="width", line_color="#999"))
        self.step_fig = step
        self.figures = (err, path, mag, step)

    def _build_circle(self) -> None:
        fig = _figure(
            f"Circular test, R {RADIUS_IN:g} in, F {FEED_IN_PER_MIN:g} in/min"
            if self.circle_worker
            else "Circular test: off",
            "",
            "",
            match_aspect=True,
        )
        fig.x_range = Range1d(-1.8, 1.8)
        fig.y_range = Range1d(-1.8, 1.8)
        # square: the rings are circles (match_aspect does not hold fixed ranges)
        fig.sizing_mode = "fixed"
        fig.width = fig.height = PLOT_HEIGHT + 70
        fig.axis.visible = False
        fig.grid.visible = False
        self.ring_source = ColumnDataSource({"xs": [], "ys": [], "color": [], "width": []})
        fig.multi_line("xs", "ys", source=self.ring_source, color="color", line_width="width")
        self.circle_sources = {
            d: ColumnDataSource(_empty("x", "y"), name=f"hs-circle-{d}") for d in CIRCLE_COLORS
        }
        for direction, color in CIRCLE_COLORS.items():
            fig.line(
                "x",
                "y",
                source=self.circle_sources[direction],
                color=color,
                line_width=1.4,
                legend_label=direction,
            )
        for deg, text in ((0, "+X"), (90, "+Y"), (180, "-X"), (270, "-Y")):
            c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
            fig.add_layout(
                Label(x=1.6 * c, y=1.6 * s, text=text, text_font_size="8pt", text_align="center")
            )
        self.circle_figures = Label(
            x=4,
            y=4,
            x_units="screen",
            y_units="screen",
            text="",
            text_font_size="8pt",
            name="hs-circle-figures",
        )
        fig.add_layout(self.circle_figures)
        fig.legend.location = "top_right"
        fig.legend.label_text_font_size = "8pt"
        self.circle_fig = fig

    def _circle_done(self, data: dict | None, error: str | None) -> None:
        def draw():
            with pn.io.hold(self.doc):
                self._draw_circle(data, error)

        self._in_page(draw)

    def _draw_circle(self, data: dict | None, error: str | None) -> None:
        if error is not None:
            self.circle_figures.text = error
            return
        from ..circle.plot import UM_PER_IN

        xs, ys = data["rings"]
        self.ring_source.data = {
            "xs": xs,
            "ys": ys,
            "color": ["#404040"] + ["#d9d9d9"] * (len(xs) - 1),
            "width": [1.2] + [0.6] * (len(xs) - 1),
        }
        for direction, source in self.circle_sources.items():
            x, y = data["runs"].get(direction, ([], []))
            _send(source, {"x": x, "y": y})
        g = data["G_b_in"]
        state = "" if data["completed"] else " (a run oscillates)"
        self.circle_figures.text = (
            f"G_b = {g * UM_PER_IN:.3g} µm ({1e3 * g:.3g} mils){state}\n"
            f"{data['step_um']:g} µm per ring"
        )

    def _command_path(self):
        """The contour's feed moves and rapids as NaN-separated polylines, in."""
        feed_x, feed_y, rapid_x, rapid_y = [], [], [], []
        for seg in self.tuner.contour.segments:
            px, py = seg.point_at(seg.samples(200))
            xs, ys = (rapid_x, rapid_y) if seg.rapid else (feed_x, feed_y)
            xs += [*px, math.nan]
            ys += [*py, math.nan]
        return (feed_x, feed_y), ((rapid_x, rapid_y) if rapid_x else None)

    # --- machine ------------------------------------------------------------------------

    def _build_machine(self) -> None:
        rows = [
            pn.pane.HTML(
                "<small>Units: in, s, psi, in-lb, rad, ma (docs/model.md section 1). A value "
                "that differs between the axes has a field per axis.</small>"
            )
        ]
        self.machine_fields: dict[tuple[str, str | None], pn.widgets.TextInput] = {}
        for key in MACHINE_KEYS:
            axes = ("x", "y") if self.tuner.per_axis(key) else (None,)
            fields = []
            for axis in axes:
                value = getattr(
                    self.tuner.machine.x if axis is None else getattr(self.tuner.machine, axis), key
                )
                field = pn.widgets.TextInput(
                    value=_shown(value),
                    width=110,
                    label=key if axis is None else f"{key} ({axis})",
                    css_classes=[f"hs-machine-{key}" + ("" if axis is None else f"-{axis}")],
                )
                field.param.watch(partial(self._machine_typed, key, axis), "value")
                self.machine_fields[(key, axis)] = field
                fields.append(field)
            rows.append(pn.Row(*fields))
        self.machine_card = pn.Card(
            rows[0], pn.GridBox(*rows[1:], ncols=3), title="Machine parameters", collapsed=True
        )

    def _machine_typed(self, key: str, axis: str | None, event) -> None:
        if self.syncing:
            return
        self.changed()
        try:
            self.tuner.set_machine(key, event.new, axis)
        except InputError as exc:
            self.fail(str(exc))
            machine = self.tuner.machine
            with self.sync():
                event.obj.value = _shown(
                    getattr(machine.x if axis is None else getattr(machine, axis), key)
                )
            return
        self.redraw()

    # --- buttons ------------------------------------------------------------------------

    def _build_actions(self) -> None:
        from ..optimize import METHODS

        self.method = pn.widgets.Select(
            label="method", options=list(METHODS), value="hill-climb", width=130
        )
        self.max_evals = pn.widgets.TextInput(
            label="evaluations", value="200", width=90, css_classes=["hs-max-evals"]
        )
        self.optimize_button = pn.widgets.Button(
            label="Optimize from here", color="primary", css_classes=["hs-optimize"]
        )
        self.cancel_button = pn.widgets.Button(
            label="Cancel", disabled=True, css_classes=["hs-cancel"]
        )
        self.progress = pn.indicators.Progress(
            value=0, max=100, sizing_mode="stretch_width", height=14, active=False
        )
        self.progress_text = pn.pane.HTML(
            "", css_classes=["hs-progress"], sizing_mode="stretch_width"
        )
        self.optimize_button.on_click(self._optimize)
        self.cancel_button.on_click(lambda event: self._cancel.set())

        from importlib import import_module

        anticipation = import_module("hydroservo.anticipate").METHODS
        self.anticipation_method = pn.widgets.Select(
            label="anticipation", options=list(anticipation), value="learning", width=130
        )
        self.anticipate_button = pn.widgets.Button(
            label="Anticipate", css_classes=["hs-anticipate"]
        )
        self.anticipate_button.on_click(self._anticipate)

        self.file = pn.widgets.TextInput(
            label="design file (TOML) or shipped name",
            value="tuned.toml",
            sizing_mode="stretch_width",
            css_classes=["hs-file"],
        )
        self.save_button = pn.widgets.Button(label="Save design", css_classes=["hs-save"])
        self.load_button = pn.widgets.Button(label="Load design", css_classes=["hs-load"])
        self.compare_button = pn.widgets.Button(label="Compare with", css_classes=["hs-compare"])
        self.clear_button = pn.widgets.Button(label="Clear comparison", css_classes=["hs-clear"])
        self.folder = pn.widgets.TextInput(
            label="figures folder",
            value="tuner-figures",
            sizing_mode="stretch_width",
            css_classes=["hs-folder"],
        )
        self.export_button = pn.widgets.Button(
            label="Export figures (PNG)", css_classes=["hs-export"]
        )
        self.save_button.on_click(lambda e: self._file_action("save"))
        self.load_button.on_click(lambda e: self._file_action("load"))
        self.compare_button.on_click(lambda e: self._file_action("compare"))
        self.clear_button.on_click(lambda e: self._file_action("clear"))
        self.export_button.on_click(lambda e: self._file_action("export"))

    def _file_action(self, action: str) -> None:
        tuner = self.tuner
        try:
            if action == "save":
                path = tuner.save(self.file.value)
                self.notice.object = f"design saved to {path.resolve()}"
            elif action == "load":
                tuner.load(self.file.value)
                self.notice.object = f"loaded {self.file.value.strip()}"
            elif action == "compare":
                tuner.compare(self.file.value)
                self.notice.object = f"comparing with {self.file.value.strip()} (dashed)"
            elif action == "clear":
                tuner.compare(None)
                self.notice.object = "comparison removed"
            else:
                paths = tuner.export(self.folder.value)
                self.notice.object = "figures written: " + ", ".join(
                    str(p.resolve()) for p in paths
                )
        except (InputError, OSError) as exc:
            self.fail(f"{action}: {exc}" if action not in str(exc) else str(exc))
            return
        self.changed()
        self.redraw()

    def _busy_with(self, what: str | None) -> None:
        busy = what is not None
        self._busy = busy
        for button in (self.optimize_button, self.anticipate_button, self.load_button):
            button.disabled = busy
        self.cancel_button.disabled = not busy
        self.progress.active = busy

    def _optimize(self, event) -> None:
        if self._busy:
            return
        try:
            max_evals = int(self.max_evals.value.strip())
            if max_evals < 7:
                raise ValueError
        except ValueError:
            self.fail(f"evaluations: {self.max_evals.value.strip()!r} is not a whole number >= 7")
            return
        self.doc = self.doc or pn.state.curdoc
        self._cancel.clear()
        self._busy_with("optimize")
        self.progress.max, self.progress.value = max_evals, 0
        self.progress_text.object = f"optimizing ({self.method.value}) from the design shown…"
        method = self.method.value
        threading.Thread(
            target=self._optimize_thread, args=(method, max_evals), daemon=True
        ).start()

    def _in_page(self, callback, *args) -> None:
        """Run ``callback(*args)`` on the page's loop (from a worker thread)."""

        def run():
            with set_curdoc(self.doc):
                callback(*args)

        if self.doc is None or self.doc.session_context is None:
            run()
        else:
            self.doc.add_next_tick_callback(run)

    def _optimize_thread(self, method: str, max_evals: int) -> None:
        last = [0.0]

        def progress(event) -> None:
            now = time.perf_counter()
            if now - last[0] >= PROGRESS_INTERVAL_S or event.done == event.total:
                last[0] = now
                self._in_page(self._show_progress, event.done, event.total, event.best)

        try:
            result = self.tuner.optimize(method, max_evals, progress, self._cancel)
        except (InputError, SearchFailed) as exc:
            self._in_page(self._optimized, None, str(exc))
            return
        self._in_page(self._optimized, result, None)

    def _show_progress(self, done: int, total: int | None, best: float | None) -> None:
        self.progress.value = min(done, self.progress.max)
        best_text = "none feasible yet" if best is None else f"best I = {best:.6g}"
        self.progress_text.object = f"evaluation {done} of {total}: {best_text}"

    def _optimized(self, result, error: str | None) -> None:
        cancelled = self._cancel.is_set()
        self._busy_with(None)
        if error is not None:
            self.fail(f"optimize: {error}")
            self.progress_text.object = "optimization failed"
            return
        how = "cancelled" if cancelled else "finished"
        if result.success:
            self.tuner.use(result.design)
            self.progress_text.object = (
                f'<span class="hs-optimized">optimization {how} after {result.nfev} evaluations: '
                f"I = {result.fun:.6g}; the sliders moved to the optimum</span>"
            )
        else:
            self.progress_text.object = (
                f'<span class="hs-optimized">optimization {how} after {result.nfev} evaluations: '
                f"{result.message}; the design is unchanged</span>"
            )
        self.changed()
        self.redraw()

    def _anticipate(self, event) -> None:
        if self._busy:
            return
        self.doc = self.doc or pn.state.curdoc
        self._busy_with("anticipate")
        self.cancel_button.disabled = True  # one short run: nothing to cancel
        method = self.anticipation_method.value
        self.progress_text.object = f"anticipating ({method})…"

        def run():
            try:
                result = self.tuner.anticipate(method)
            except (InputError, SearchFailed) as exc:
                self._in_page(self._anticipated, None, str(exc))
                return
            self._in_page(self._anticipated, result, None)

        threading.Thread(target=run, daemon=True).start()

    def _anticipated(self, result, error: str | None) -> None:
        self._busy_with(None)
        if error is not None:
            self.fail(f"anticipate: {error}")
            self.progress_text.object = ""
            return
        self.progress_text.object = f"anticipation: {result!r} (orange)"
        self.changed()
        self.redraw()

    # --- layout -------------------------------------------------------------------------

    def _layout(self):
        t = self.tuner
        title = pn.pane.HTML(
            f"<h2 style='margin:4px 0'>hydroservo tune</h2><small>machine {t.machine.name}, "
            f"contour {t.contour.name}, index {t.index.name if hasattr(t.index, 'name') else ''}, "
            f"dt {t.dt:g} s</small>"
        )
        controls = pn.Column(
            title,
            pn.pane.HTML(
                "<b>Design</b> <small>(logarithmic sliders, bounds at the right; "
                "type an exact value)</small>"
            ),
            *(c.view for c in self.controls.values()),
            self.message,
            self.machine_card,
            pn.pane.HTML("<b>Optimize</b>"),
            pn.Row(self.method, self.max_evals),
            pn.Row(self.optimize_button, self.cancel_button),
            self.progress,
            self.progress_text,
            pn.pane.HTML("<b>Anticipate</b>"),
            pn.Row(self.anticipation_method, self.anticipate_button),
            pn.pane.HTML("<b>Files</b>"),
            self.file,
            pn.Row(self.save_button, self.load_button),
            pn.Row(self.compare_button, self.clear_button),
            self.folder,
            self.export_button,
            self.notice,
            width=470,
        )
        plots = pn.Column(
            pn.pane.Bokeh(self.summary, sizing_mode="stretch_width"),
            pn.Row(
                pn.pane.Bokeh(self.error_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.path_fig, sizing_mode="stretch_width"),
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.Bokeh(self.bode_mag_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.bode_phase_fig, sizing_mode="stretch_width"),
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.Bokeh(self.step_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.circle_fig),
                sizing_mode="stretch_width",
            ),
            pn.pane.Bokeh(self.margins_table, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )
        return pn.Row(controls, plots, sizing_mode="stretch_width")


def serve(
    tuner: Tuner,
    port: int = 0,
    address: str = "127.0.0.1",
    show: bool = True,
    threaded: bool = False,
    start: bool = True,
):
    """Serve the tuner's page: a fresh copy of ``tuner`` for every browser session.

    Parameters
    ----------
    tuner : Tuner
        The start of every session (its set-up, design and bounds).
    port : int
        0: any free port.
    address : str
        The interface to listen on (default the local machine only).
    show : bool
        Open the page in the browser.
    threaded : bool
        Serve from a new thread and return it (``thread.stop()`` ends it); else serve
        until interrupted.
    start : bool
        False: return the server unstarted (``server.start()``, then run its
        ``io_loop``).

    Returns
    -------
    panel.io.server.StoppableThread or bokeh Server
    """

    def session():
        page = TunerPage(tuner.copy())
        page.doc = pn.state.curdoc
        return page.view

    origins = [f"{host}:{port}" for host in (address, "localhost", "127.0.0.1")] if port else ["*"]
    return pn.serve(
        {"/": session},
        port=port,
        address=address,
        websocket_origin=origins,
        show=show,
        threaded=threaded,
        start=start,
        title="hydroservo tune",
        verbose=False,
    )
