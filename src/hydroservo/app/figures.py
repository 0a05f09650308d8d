"""The tuner page's plots (Bokeh): built once, then filled from each
:class:`~hydroservo.app.model.Frame` in place.

Every plot's data is a ``ColumnDataSource`` whose columns are replaced where they changed
(:func:`_send`), so a redraw sends only what moved; the sources a test reads are named
(``hs-path-error``, ``hs-contour``, ``hs-bode-x-position``, ``hs-step-x``,
``hs-circle-ccw``, ...).
"""

from __future__ import annotations

import math

import numpy as np
from bokeh.core.property.vectorization import value as text_value
from bokeh.models import (
    ColumnDataSource,
    CustomJS,
    DataRange1d,
    Div,
    Label,
    Legend,
    LegendItem,
    Range1d,
    Span,
)
from bokeh.plotting import figure

from hydroservo.app.circle_view import FEED_IN_PER_MIN, RADIUS_IN
from hydroservo.app.model import LOOP_NAMES, Frame, Tuner, magnified_path
from hydroservo.studies.circle.plot import COLORS as CIRCLE_COLORS

__all__ = ["PageFigures", "LiveText", "PLOT_HEIGHT"]

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")  # x vel, x pos, y vel, y pos
OK_COLOR, BAD_COLOR = "#2ca02c", "#d62728"
CURVES = tuple((axis, loop) for axis in ("x", "y") for loop in LOOP_NAMES)
PLOT_HEIGHT = 260
FLOAT32_LIMIT = 1e38


def _empty(*names: str) -> dict[str, list]:
    return {name: [] for name in names}


def _figure(title: str, x_label: str, y_label: str, **options):
    fig = figure(
        title=title,
        height=PLOT_HEIGHT,
        sizing_mode="stretch_width",
        tools="pan,wheel_zoom,box_zoom,reset,save",
        toolbar_location="right",
        # canvas, not WebGL: without a GPU, every WebGL renderer of a plot is copied into
        # the canvas on each paint (~30 read-backs a frame); measured in this headless
        # Chromium, canvas takes a third of the browser's CPU per frame (187 vs 513 ms)
        # and draws 4.5-5 frames a second while a slider is dragged (WebGL 1.8)
        output_backend="canvas",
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
    if isinstance(column, list) and column and isinstance(column[0], float):
        column = np.asarray(column)
    if isinstance(column, np.ndarray) and column.dtype.kind == "f":
        # a diverged run's numbers beyond float32 are drawn at its limit, not as overflow
        return np.clip(column, -FLOAT32_LIMIT, FLOAT32_LIMIT).astype(np.float32)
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


# In the browser: the new HTML of a LiveText written into its Div's element in place. A
# change of a Div's ``text`` makes Bokeh lay out the whole page again (every plot's axes
# measured: ~50 ms a Div here); the Div keeps its size, so nothing else needs to move.
# The model's text is set silently (no re-render, nothing sent back), so a later render
# of the Div shows the same.
_LIVE_TEXT_JS = """
const html = source.data.html[0];
const views = window.hsLiveTextViews ??= new Map();
let view = views.get(div.id);
if (view == null || !view.el.isConnected) {
  view = Bokeh.index.find_one(div);
  views.set(div.id, view);
}
if (view == null || view.markup_el == null) {
  div.text = html;  // not drawn yet: the ordinary way
  return;
}
div.setv({text: html}, {silent: true});
view.markup_el.innerHTML = html;
"""


class LiveText:
    """A block of HTML that changes every frame without a relayout of the page.

    The ``div`` (a fixed-height Bokeh ``Div``) is what the page lays out; once it is in
    a served document, new text travels in a one-row ``ColumnDataSource`` and a
    ``CustomJS`` writes it into the Div's element.

    Parameters
    ----------
    height : int
        Pixels (fixed: text that changes never moves the plots).
    css_class : str
        The Div's CSS class (the browser tests find it by it).
    """

    def __init__(self, height: int, css_class: str):
        self.div = Div(text="", sizing_mode="stretch_width", height=height, css_classes=[css_class])
        self.source = ColumnDataSource({"html": [""]})
        self.div.tags = [self.source]  # in the document with the Div (changes sent)
        self.source.js_on_change(
            "data", CustomJS(args={"source": self.source, "div": self.div}, code=_LIVE_TEXT_JS)
        )

    @property
    def text(self) -> str:
        """The HTML shown."""
        return self.source.data["html"][0]

    def set(self, html: str) -> None:
        """Show ``html`` (nothing sent when it is the same)."""
        if html == self.text:
            return
        if self.div.document is None:  # not served yet: the page starts with it
            self.div.text = html
        self.source.data = {"html": [html]}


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


def _required_margins(mag, phase, req) -> None:
    """The required margins on the Bode plots: dashed lines at -GM dB and -180 + PM deg,
    and a label saying what the bars are."""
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


def _linearisation_html(result, shown) -> str:
    """Where a cylinder's loop is linearised (its piston's position and direction), in
    the page's units; nothing for the other axes."""
    points = result.operating_points()
    if not points:
        return ""
    point = points["x"]
    where = shown.length_text(point["piston_position_in"], ".4g")
    return (
        '<br><small class="hs-operating-point">linearised with the piston at '
        f"{where} from the retracted end ({100 * point['piston_position_fraction']:.4g} % of "
        f"the stroke), {point['direction']}ing: hydraulic natural frequency "
        f"{point['natural_frequency_hz']:.4g} Hz</small>"
    )


class PageFigures:
    """The plots of one page and its margins table.

    Parameters
    ----------
    tuner : Tuner
        What the plots show (its comparison, anticipation, contour and requirement).
    circle : bool
        Whether the circular test's polar plot is filled (the page's worker does it).
    """

    def __init__(self, tuner: Tuner, circle: bool = True):
        self.tuner = tuner
        self.units = tuner.units  # lengths in in or mm, path errors in mils or um
        self.margins_table = LiveText(130, "hs-margins")
        self._build_plots()
        self._build_circle(circle)

    def draw(self, frame: Frame) -> None:
        """Copy a frame (and the tuner's comparison and anticipation) into the plots."""
        units = self.units
        _send(self.error_source, frame.path_error(units))
        _send(self.window_source, frame.peak_windows())
        _send(self.peak_source, frame.peaks(units))
        _send(self.tool_source, frame.magnified(units))
        self.path_fig.title.text = f"Contour, error magnified x{frame.magnification:g}"
        self._draw_bode(frame, self.bode_sources, self.margin_sources)
        self._draw_step(frame, self.step_sources)
        self._draw_reference(frame.magnification)
        kept = self.tuner.anticipation()
        if kept is not None:
            after = kept.result.after
            _send(
                self.anticipated_source,
                {"t_s": after.trace.t, "e": np.asarray(after.trace.path_error) * units.small},
            )
        else:
            _send(self.anticipated_source, _empty("t_s", "e"))
        self.margins_table.set(self._margins_html(frame))
        one_axis = len(frame.margins.axis_names) == 1
        for axis, item in self.step_legend.items():
            _set(item, "label", text_value("both axes" if one_axis else f"{axis} axis"))
        for fig in self.with_legends:
            _hide_empty_legend_items(fig)

    def _build_plots(self) -> None:
        """Every plot but the circular test's, and the ones whose legends follow the data."""
        self._build_error_plot()
        self._build_path_plot()
        self._build_bode_plots()
        self._build_step_plot()
        self.with_legends = (self.error_fig, self.path_fig, self.bode_mag_fig, self.step_fig)

    def _build_error_plot(self) -> None:
        """Path error against time: the design's, the compared one's, the anticipated
        command's, the contour's peak windows (shaded) and its peaks."""
        self.error_source = ColumnDataSource(_empty("t_s", "e"), name="hs-path-error")
        self.ref_error_source = ColumnDataSource(_empty("t_s", "e"))
        self.anticipated_source = ColumnDataSource(_empty("t_s", "e"))
        self.window_source = ColumnDataSource(_empty("left_s", "right_s"))
        self.peak_source = ColumnDataSource(_empty("t_s", "e"))
        err = _figure(
            "Path error against time (shaded: the contour's peak windows)",
            "t (s)",
            f"e_p ({self.units.small_label})",
        )
        line = err.line("t_s", "e", source=self.error_source, line_width=1.6, legend_label="design")
        ref = err.line(
            "t_s",
            "e",
            source=self.ref_error_source,
            color="#777",
            line_dash="dashed",
            legend_label="compared",
        )
        ant = err.line(
            "t_s",
            "e",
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
            "e",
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

    def _build_path_plot(self) -> None:
        """The contour (command and rapids) and the tool's path, its error magnified."""
        self.tool_source = ColumnDataSource(_empty("x", "y"), name="hs-contour")
        self.ref_tool_source = ColumnDataSource(_empty("x", "y"))
        length = self.units.length_label
        path = _figure(
            "Contour, error magnified", f"x ({length})", f"y ({length})", match_aspect=True
        )
        feed, rapid = self._command_path()
        path.line(feed[0], feed[1], color="black", line_width=1, legend_label="command")
        if rapid is not None:
            path.line(rapid[0], rapid[1], color="#888", line_dash="dashed", line_width=0.7)
        path.line(
            "x",
            "y",
            source=self.tool_source,
            color=COLORS[0],
            line_width=1.4,
            legend_label="tool",
        )
        path.line(
            "x",
            "y",
            source=self.ref_tool_source,
            color="#777",
            line_dash="dashed",
            legend_label="compared",
        )
        path.legend.location = "bottom_right"
        path.legend.label_text_font_size = "8pt"
        self.path_fig = path

    def _build_bode_plots(self) -> None:
        """Bode magnitude and phase of the four open loops, their margins as bars and the
        requirement (dashed)."""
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
            _required_margins(mag, phase, req)
        self.bode_mag_fig, self.bode_phase_fig = mag, phase

    def _build_step_plot(self) -> None:
        """Step response of the closed position loops (and the compared design's)."""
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

    def _build_circle(self, circle: bool) -> None:
        shown = self.units
        fig = _figure(
            f"Circular test, R {shown.length_text(RADIUS_IN, '.4g')}, "
            f"F {FEED_IN_PER_MIN * shown.length:.4g} {shown.speed_label('min')}"
            if circle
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

    def _command_path(self):
        """The contour's feed moves and rapids as NaN-separated polylines, in the page's
        length (in or mm)."""
        feed_x, feed_y, rapid_x, rapid_y = [], [], [], []
        for seg in self.tuner.contour.segments:
            px, py = (np.asarray(p) * self.units.length for p in seg.point_at(seg.samples(200)))
            xs, ys = (rapid_x, rapid_y) if seg.rapid else (feed_x, feed_y)
            xs += [*px, math.nan]
            ys += [*py, math.nan]
        return (feed_x, feed_y), ((rapid_x, rapid_y) if rapid_x else None)

    # --- machine ------------------------------------------------------------------------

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
            _send(self.ref_error_source, _empty("t_s", "e"))
            _send(self.ref_tool_source, _empty("x", "y"))
            for source in (*self.ref_bode_sources.values(), *self.ref_step_sources.values()):
                _send(source, {k: [] for k in source.data})
            return
        _send(self.ref_error_source, ref.path_error(self.units))
        gx, gy = magnified_path(ref.evaluation, magnification)  # the design's scale
        length = self.units.length
        _send(self.ref_tool_source, {"x": gx * length, "y": gy * length})
        self._draw_bode(ref, self.ref_bode_sources, None)
        self._draw_step(ref, self.ref_step_sources)

    def _margins_html(self, frame: Frame) -> str:
        """The margins table: red where a loop misses the requirement."""
        result = frame.margins
        req = result.requirement
        shown = self.units
        rows = []
        for curve in frame.bode:
            m = curve.margins
            closed = result.closed_loop(curve.axis, curve.loop)
            gm_ok = m.closed_loop_stable and m.gain_margin_db >= req.gain_margin_db
            pm_ok = m.closed_loop_stable and m.phase_margin_deg >= req.phase_margin_deg
            lag = (
                f"{shown.small * result.following_error_in(curve.axis):.3g}"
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
            f"(GM ≥ {req.gain_margin_db:g} dB, PM ≥ {req.phase_margin_deg:g} deg on "
            f"{'both loops' if len(result.loops) == 2 else 'its loop'})</b>"
        )
        feed = result.feed_in_per_s * 60 * shown.length
        model = "discrete" if self.tuner.machine.drive else "rigid shaft"
        return (
            f'<div style="font-size:10pt">{verdict}{_linearisation_html(result, shown)}'
            '<table class="hs-margins-table">'
            f"<tr><th>loop ({model})</th><th>GM dB</th><th>PM deg</th>"
            "<th>w_pc rad/s</th><th>w_gc rad/s</th><th>bandwidth rad/s</th><th>Kv 1/s</th>"
            f"<th>lag at {feed:.4g} {shown.speed_label('min')}, {shown.small_label}</th>"
            "<th>closed loop</th></tr>" + "".join(rows) + "</table></div>"
        )

    # --- plots --------------------------------------------------------------------------

    def draw_circle(self, data: dict | None, error: str | None) -> None:
        if error is not None:
            self.circle_figures.text = error
            return
        from hydroservo.studies.circle.plot import UM_PER_IN

        xs, ys = data["rings"]
        if self.ring_source.data["xs"] != xs:  # the same rings unless the scale changed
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
        mils = f" ({1e3 * g:.3g} mils)" if self.units.is_inch else ""
        state = "" if data["completed"] else " (a run oscillates)"
        spike = data["spike_in"]
        spike_text = (
            "spikes: when the slider rests"
            if spike is None
            else f"largest reversal spike {spike * UM_PER_IN:.3g} µm"
        )
        self.circle_figures.text = (
            f"G_b = {g * UM_PER_IN:.3g} µm{mils}{state}\n"
            f"{spike_text}, {data['step_um']:g} µm per ring"
        )
