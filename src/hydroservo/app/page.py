"""The tuner's page (Panel widgets, Bokeh plots) and the server that serves it.

One :class:`TunerPage` per browser session, on its own :class:`~hydroservo.app.Tuner`.
A slider streams its value while dragged (``value``, not ``value_throttled``); every
change asks for one redraw on the next tick of the server's loop, so a burst of slider
events while a frame is computed is drawn once, with the latest values. A redraw
replaces the data of the Bokeh ``ColumnDataSource`` of every plot in place, in one
message to the browser. The five design values have logarithmic sliders; the
controller's compensations (docs/model.md section 12) linear ones in a card of their
own. On a machine of SI drive axes the sliders are its controller's
(:mod:`hydroservo.app.controls`): logarithmic for its gains, linear from 0 for its
feedforward and what starts off, in a card of their own, and its compensations (backlash,
quadrant pulse, cross-coupling; docs/guides/drives.md) in the compensations' card.
Optimization and anticipation run in a thread and report through the page's loop.
"""

from __future__ import annotations

import html
import math
import threading
import time
from collections import deque
from functools import partial

import panel as pn
from bokeh.models import CustomJSTickFormatter, Slider
from panel.io.state import set_curdoc

from hydroservo.app.circle_view import CircleWorker
from hydroservo.app.controls import (
    COMPENSATION_GROUPS,
    DRIVE_COMPENSATION_GROUPS,
    DRIVE_GROUP,
    SMALL_LENGTHS,
    machine_unit,
    shown_unit,
)
from hydroservo.app.figures import BAD_COLOR, LiveText, PageFigures
from hydroservo.app.model import (
    Frame,
    Tuner,
    linear_slider_value,
    parse_value,
    slider_value,
)
from hydroservo.app.workdir import WouldOverwrite
from hydroservo.errors import InputError, SearchFailed
from hydroservo.model.controllers.compensation import COMPENSATION_OPTIONS as DRIVE_OPTIONS
from hydroservo.model.design import COMPENSATION_OPTIONS
from hydroservo.studies.machine_values import axis_value

__all__ = ["TunerPage", "SLIDER_STEPS"]

SLIDER_STEPS = 400  # positions of a slider across its range
LOG_TICKS_JS = "return (10 ** tick).toPrecision(4)"
LINEAR_TICKS_JS = "return String(Number(tick.toPrecision(4)))"
PROGRESS_INTERVAL_S = 0.1  # the optimizer's progress is drawn at most this often
PAPER_CARD_TEXT = (
    "<small>The controller's compensations (docs/model.md section 12): linear "
    "sliders over the optimizer's ranges (the backlash offset's a fraction of the "
    "machine's lost motion 2&nbsp;θD&nbsp;KG), 0 = off. The margins, Bode and step "
    "plots include cross-coupling (the loop across the path, Lp (1 + Kc + Ki/s))."
    "</small>"
)
DRIVE_CARD_TEXT = (
    "<small>The compensations every drive controller takes (docs/guides/drives.md, "
    "Compensations on drives): linear sliders over the optimizer's ranges (the backlash "
    "offset's 0 to twice the plant's backlash, 20&nbsp;µm where it has none; its ramp "
    "0 to 0.1&nbsp;s), 0 = off. The margins, Bode and step plots are each axis's own "
    "loops, without cross-coupling (on identical axes it takes 20&nbsp;log10(1&nbsp;+&nbsp;"
    "Kc) dB of the position loop's gain margin).</small>"
)


def _shown(value: float) -> str:
    """A value as typed back into its field: every digit it has (the shortest text that
    reads back as the same float, so that an optimum shown is the optimum simulated;
    ``7``, not ``7.0``)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


class _ParameterControl:
    """One design parameter or compensation: a slider (logarithmic for the five design
    values, linear for a compensation, whose 0 is off; a drive controller's as its
    ``Control`` says), its exact value, its bounds; a length or speed in the page's units
    (``shown_unit``: slider, field and bounds alike), the tuner's value in the model's."""

    def __init__(self, page: TunerPage, key: str):
        self.page, self.key = page, key
        control = page.tuner.control(key)
        self.linear = control.linear
        self.unit = shown_unit(control.unit, page.tuner.units, control.small)
        name = self.unit.key(key)  # backlash_in -> backlash_mm, backlash_m -> backlash_um
        start, end = self._range()
        value = self._shown_value()
        # a Bokeh slider: its changes reach the page at once (a Panel widget's come
        # debounced by 50 ms); the page's own redraw scheduling is the throttle
        self.slider = Slider(
            title=f"{name} ({self.unit.label})",
            start=start,
            end=end,
            value=self._position(value),
            step=(end - start) / SLIDER_STEPS,
            format=CustomJSTickFormatter(code=LINEAR_TICKS_JS if self.linear else LOG_TICKS_JS),
            sizing_mode="stretch_width",
            css_classes=[f"hs-slider-{key}"],
        )
        self.text = pn.widgets.TextInput(
            value=_shown(value), width=105, css_classes=[f"hs-value-{key}"], margin=(18, 5, 5, 5)
        )
        self.bounds = pn.pane.HTML(self._bounds_html(), width=120, margin=(22, 5, 5, 5))
        self.slider.on_change("value", self._slid)
        self.slider.on_change("value_throttled", self._released)
        self.text.param.watch(self._typed, "value")
        self.view = pn.Row(
            pn.pane.Bokeh(self.slider, sizing_mode="stretch_width"),
            self.text,
            self.bounds,
            sizing_mode="stretch_width",
        )

    def _position(self, value: float) -> float:
        return value if self.linear else math.log10(value)

    def _shown_value(self) -> float:
        """The tuner's value, as shown."""
        return self.unit.shown(self.page.tuner.value(self.key))

    def _shown_bounds(self) -> tuple[float, float]:
        low, high = self.page.tuner.bounds[self.key]
        return self.unit.shown(low), self.unit.shown(high)

    def _range(self) -> tuple[float, float]:
        """The slider's ends (positions) at the tuner's bounds."""
        low, high = self._shown_bounds()
        return (low, high) if self.linear else (math.log10(low), math.log10(high))

    def _value(self, position: float) -> float:
        """The value at a slider position, as simulated and shown (in the page's units)."""
        if self.linear:
            return linear_slider_value(position, *self._shown_bounds(), SLIDER_STEPS)
        return slider_value(position)

    def _set(self, shown: float) -> None:
        """Set the tuner's value from one shown (slid or typed)."""
        self.page.tuner.set(self.key, self.unit.model(shown))

    def _bounds_html(self) -> str:
        low, high = self._shown_bounds()
        return f'<span style="font-size:9pt;color:#555">{low:.4g} … {high:.4g}</span>'

    def _released(self, attr: str, old: float, new: float) -> None:
        self.page.dragging = False
        self.page.redraw()  # the circular test of where the slider stopped

    def _slid(self, attr: str, old: float, new: float) -> None:
        if self.page.syncing:
            return
        self.page.dragging = True
        self.page.changed()
        self._set(self._value(new))
        self.page.redraw()  # which shows the value in the field (in the frame's message)

    def _typed(self, event) -> None:
        if self.page.syncing:
            return
        self.page.changed()
        try:
            self._set(parse_value(event.new, self.key))
        except InputError as exc:
            self.page.fail(str(exc))
            with self.page.sync():
                self.text.value = _shown(self._shown_value())
            return
        self.page.redraw()  # which moves the slider (a Bokeh model: only while drawing)

    def show(self) -> None:
        """Move the slider, the field and the bounds to the tuner's design, where they
        differ (a slider already at the value, to the digits shown, is not moved: one
        being dragged would jump). Call while drawing (the document locked)."""
        start, end = self._range()
        value = self._shown_value()
        with self.page.sync():
            if (self.slider.start, self.slider.end) != (start, end):
                self.slider.update(start=start, end=end, step=(end - start) / SLIDER_STEPS)
                self.bounds.object = self._bounds_html()
            if self._value(self.slider.value) != value:
                self.slider.value = min(max(self._position(value), start), end)
            if self.text.value != _shown(value):
                self.text.value = _shown(value)


class TunerPage:
    """The page of one session: widgets, plots, and the redraw that joins them.

    Parameters
    ----------
    tuner : Tuner
        The state this page shows and changes (the page's own).
    circle : bool
        Draw the circular test's polar plot (computed in a worker process).
    connected : bool
        Whether the browser is connected already; a served page says ``False`` and calls
        :meth:`connected` when the browser has loaded it.

    Attributes
    ----------
    view : panel layout
        What is served.
    latencies_ms : deque of float
        Server side, per redraw: milliseconds from the first change it draws (a slider
        or field event arriving) to its data being handed to the browser.
    """

    def __init__(self, tuner: Tuner, circle: bool = True, connected: bool = True):
        self.tuner = tuner
        # changes made from another thread before the browser connects can be lost: the
        # circular test starts once the page is loaded (``connected``)
        self.is_connected = connected
        self.syncing = False
        self.dragging = False  # a slider is held (the circular test is the quick one)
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
        self.controls = {key: _ParameterControl(self, key) for key in tuner.slider_keys}
        # a Bokeh Div, not a Panel HTML pane: a pane's update re-sends its styles (a walk
        # of the whole document, tens of ms); its text replaced in place (LiveText)
        self.summary = LiveText(105, "hs-summary")
        self.figures = PageFigures(tuner, circle)
        self.circle_worker = CircleWorker(self._circle_done) if circle else None
        self._build_machine()
        self._build_compensations()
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

    def connected(self) -> None:
        """The browser has loaded the page: start what reports from other threads."""
        self.is_connected = True
        self.redraw()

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
        """Show a message (bad input, a failed operation); the page goes on working. Its
        text is shown as text (a typed name is never markup)."""
        self.message.object = html.escape(message, quote=False)
        self.message.visible = True

    def _clear_message(self) -> None:
        if self.message.visible:
            self.message.visible = False

    def _draw(self, frame: Frame) -> None:
        began = self._changed_at
        self._changed_at = None
        self._clear_message()
        self.figures.draw(frame)
        ms = None if began is None else 1e3 * (time.perf_counter() - began)
        if ms is not None:
            self.latencies_ms.append(ms)
        self.summary.set(self._summary_html(frame, ms))
        for control in self.controls.values():
            control.show()
        if self.circle_worker is not None and self.is_connected:
            # while a slider is held, the quick test (the whole one once it rests)
            self.circle_worker.request(frame.design, self.tuner.machine, quick=self.dragging)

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
            f"<br>compared with {html.escape(self.tuner.reference_name, quote=False)}: "
            f"I = {ref.evaluation.index:.6g}"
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
            f"max |e_p| = {self.tuner.units.small * ev.max_abs_error:.4g} "
            f"{self.tuner.units.small_label}{self._compensations_html(frame)}"
            f'<table style="font-size:10pt"><tr>{terms}</tr></table>'
            f'<small style="color:#666">frame computed in {1e3 * frame.seconds:.1f} ms{timing}'
            f"</small>{compared}{anticipated}</div>"
        )

    def _compensations_html(self, frame: Frame) -> str:
        """The compensations that are on, each named and valued as its slider shows it."""
        on = frame.design.compensations
        if not on:
            return ""
        shown = {key: self.controls[key].unit for key in on}
        values = ", ".join(
            f"{shown[key].key(key)} {shown[key].shown(value):.4g}" for key, value in on.items()
        )
        return f'<br><small class="hs-compensations-on">compensations: {values}</small>'

    def _circle_done(self, data: dict | None, error: str | None) -> None:
        def draw():
            with pn.io.hold(self.doc):
                self.figures.draw_circle(data, error)

        self._in_page(draw)

    def _machine_shown(self, key: str):
        """How a machine value is shown (a drive plant's length or speed in the page's
        units; the paper machine's values in the paper's)."""
        unit = machine_unit(self.tuner.machine, key)
        return shown_unit(unit, self.tuner.units, key in SMALL_LENGTHS)  # a gap in um

    def _build_machine(self) -> None:
        length = self.tuner.units.length_label
        gap = SMALL_LENGTHS & set(self.tuner.machine_keys())  # a ball screw's backlash
        small = f", {', '.join(sorted(gap))} in {self.tuner.units.small_label}" if gap else ""
        units = (
            f"SI (lengths and speeds in {length}{small}): kg, s, N, A, Pa (the plant's keys, "
            "docs/guides/axes.md)"
            if self.tuner.machine.drive
            else "in, s, psi, in-lb, rad, ma (docs/model.md section 1)"
        )
        rows = [
            pn.pane.HTML(
                f"<small>Units: {units}. A value that differs between the axes has a field "
                "per axis.</small>"
            )
        ]
        self.machine_fields: dict[tuple[str, str | None], pn.widgets.TextInput] = {}
        for key in self.tuner.machine_keys():
            axes = ("x", "y") if self.tuner.per_axis(key) else (None,)
            fields = []
            shown = self._machine_shown(key)
            unit = f" ({shown.label})" if shown.label else ""  # a drive plant's: every value
            for axis in axes:
                value = axis_value(
                    self.tuner.machine.x if axis is None else getattr(self.tuner.machine, axis), key
                )
                field = pn.widgets.TextInput(
                    value=_shown(shown.shown(value)),
                    width=130 if unit else 110,  # room for the unit in the label
                    label=f"{key}{unit}" if axis is None else f"{key} ({axis}){unit}",
                    css_classes=[f"hs-machine-{key}" + ("" if axis is None else f"-{axis}")],
                )
                field.param.watch(partial(self._machine_typed, key, axis), "value")
                self.machine_fields[(key, axis)] = field
                fields.append(field)
            rows.append(pn.Row(*fields))
        self.machine_card = pn.Card(
            pn.Column(rows[0], pn.GridBox(*rows[1:], ncols=3), margin=0),  # one child (below)
            title="Machine parameters",
            collapsed=True,
            sizing_mode="stretch_width",  # its header as wide as the other cards'
        )

    def _build_compensations(self) -> None:
        """The compensations' card (the paper controller's, or a drive's), and on a
        drive the card of its controller's linear sliders (``drive_card``)."""
        drive = self.tuner.machine.drive
        self.drive_card = self._build_drive_card() if drive else None
        rows = [
            pn.pane.HTML(DRIVE_CARD_TEXT if drive else PAPER_CARD_TEXT, sizing_mode="stretch_width")
        ]
        for heading, keys in (DRIVE_COMPENSATION_GROUPS if drive else COMPENSATION_GROUPS).items():
            rows.append(
                pn.pane.HTML(f"<b style='font-size:10pt'>{heading}</b>", margin=(6, 5, 0, 5))
            )
            rows.extend(self.controls[key].view for key in keys)
        self.compensations_off_button = pn.widgets.Button(
            label="All off (the controller alone)" if drive else "All off (the paper's controller)",
            css_classes=["hs-compensations-off"],
        )
        self.compensations_off_button.on_click(self._compensations_off)
        rows.append(self.compensations_off_button)
        # one child: the card shows or hides each of its children, and every one of
        # those changes lays the page out again (measured headless: 1.9-2.5 s to open the
        # card with its 16 rows as children, 0.3-0.4 s with one column)
        self.compensation_card = pn.Card(
            pn.Column(*rows, sizing_mode="stretch_width", margin=0),
            title="Compensations",
            collapsed=True,
            sizing_mode="stretch_width",
            css_classes=["hs-compensations"],
        )

    def _build_drive_card(self) -> pn.Card:
        """An SI drive controller's linear sliders (feedforward, filters, what starts off)
        in a card of their own."""
        keys = [c.key for c in self.tuner.controls if c.group == DRIVE_GROUP]
        rows = [
            pn.pane.HTML(
                "<small>The controller's feedforward and filters, and its values that start "
                "off: linear sliders from 0 (off).</small>",
                sizing_mode="stretch_width",
            ),
            *(self.controls[key].view for key in keys),
        ]
        return pn.Card(
            pn.Column(*rows, sizing_mode="stretch_width", margin=0),
            title=DRIVE_GROUP[0].upper() + DRIVE_GROUP[1:],
            collapsed=True,
            sizing_mode="stretch_width",
            css_classes=["hs-drive-card"],
        )

    def _compensations_off(self, event) -> None:
        self.changed()
        self.tuner.compensations_off()
        self.redraw()

    def _machine_typed(self, key: str, axis: str | None, event) -> None:
        if self.syncing:
            return
        self.changed()
        shown = self._machine_shown(key)
        try:
            self.tuner.set_machine(key, shown.model(parse_value(event.new, key)), axis)
        except InputError as exc:
            self.fail(str(exc))
            machine = self.tuner.machine
            with self.sync():
                event.obj.value = _shown(
                    shown.shown(
                        axis_value(machine.x if axis is None else getattr(machine, axis), key)
                    )
                )
            return
        self.redraw()

    # --- buttons ------------------------------------------------------------------------

    def _build_actions(self) -> None:
        from hydroservo.studies.optimize import METHODS

        self.method = pn.widgets.Select(
            label="method", options=list(METHODS), value="hill-climb", width=130
        )
        self.max_evals = pn.widgets.TextInput(
            label="evaluations", value="200", width=90, css_classes=["hs-max-evals"]
        )
        self.tune_compensations = pn.widgets.CheckBoxGroup(
            # a drive's feedforward is its controller's (a slider of its own card)
            options=list(DRIVE_OPTIONS if self.tuner.machine.drive else COMPENSATION_OPTIONS),
            value=[],
            inline=True,
            css_classes=["hs-tune-compensations"],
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

        anticipation = import_module("hydroservo.studies.anticipate").METHODS
        self.anticipation_method = pn.widgets.Select(
            label="anticipation", options=list(anticipation), value="learning", width=130
        )
        self.anticipate_button = pn.widgets.Button(
            label="Anticipate", css_classes=["hs-anticipate"]
        )
        self.anticipate_button.on_click(self._anticipate)

        shipped = "" if self.tuner.machine.drive else " or shipped name (A, B)"  # the paper's
        self.file = pn.widgets.TextInput(
            label=f"design file (.toml, in the working folder){shipped}",
            value="tuned.toml",
            sizing_mode="stretch_width",
            css_classes=["hs-file"],
        )
        self.save_button = pn.widgets.Button(label="Save design", css_classes=["hs-save"])
        self.load_button = pn.widgets.Button(label="Load design", css_classes=["hs-load"])
        self.compare_button = pn.widgets.Button(label="Compare with", css_classes=["hs-compare"])
        self.clear_button = pn.widgets.Button(label="Clear comparison", css_classes=["hs-clear"])
        self.folder = pn.widgets.TextInput(
            label="figures folder (in the working folder)",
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
        # a write that would replace files waits here for the user's answer
        self.confirm_text = pn.pane.HTML("", css_classes=["hs-confirm-text"])
        self.overwrite_button = pn.widgets.Button(
            label="Overwrite", color="danger", css_classes=["hs-overwrite"]
        )
        self.keep_button = pn.widgets.Button(label="Keep the file", css_classes=["hs-keep"])
        self.overwrite_button.on_click(lambda e: self._answered(True))
        self.keep_button.on_click(lambda e: self._answered(False))
        self.confirm = pn.Column(
            self.confirm_text,
            pn.Row(self.overwrite_button, self.keep_button),
            visible=False,
            css_classes=["hs-confirm"],
        )
        self._pending: tuple[str, str] | None = None  # (action, name) asked about

    def _file_action(self, action: str) -> None:
        """A button of the Files section: with the name in its field, as typed now."""
        self._ask(None)
        name = self.folder.value if action == "export" else self.file.value
        self._do_file_action(action, name.strip(), overwrite=False)

    def _ask(self, pending: tuple[str, str] | None, question: str = "") -> None:
        """Show the overwrite question for ``pending`` (None: hide it)."""
        self._pending = pending
        self.confirm_text.object = question
        self.confirm.visible = pending is not None

    def _answered(self, overwrite: bool) -> None:
        pending = self._pending
        self._ask(None)
        if pending is None:
            return
        if overwrite:
            self._do_file_action(*pending, overwrite=True)
        else:
            self.notice.object = f"{pending[0]}: nothing written"

    def _do_file_action(self, action: str, name: str, overwrite: bool) -> None:
        tuner = self.tuner

        def shown(path) -> str:  # relative to the working folder, as text (not markup)
            return html.escape(tuner.workdir.shown(path), quote=False)

        typed = html.escape(name, quote=False)
        try:
            if action == "save":
                self.notice.object = f"design saved to {shown(tuner.save(name, overwrite))}"
            elif action == "load":
                tuner.load(name)
                self.notice.object = f"loaded {typed}"
            elif action == "compare":
                tuner.compare(name)
                self.notice.object = f"comparing with {typed} (dashed)"
            elif action == "clear":
                tuner.compare(None)
                self.notice.object = "comparison removed"
            else:
                folder, new = tuner.export_folder(name)
                paths = tuner.export(name, overwrite)
                made = f"folder {shown(folder)} made; " if new else ""
                self.notice.object = f"{made}figures written: " + ", ".join(map(shown, paths))
        except WouldOverwrite as exc:
            names = html.escape(", ".join(exc.names), quote=False)
            self._ask((action, name), f"<b>{names}</b> exists in the working folder: overwrite?")
            return
        except InputError as exc:
            self.fail(f"{action}: {exc}" if not str(exc).startswith(action) else str(exc))
            return
        except OSError as exc:  # the file system's reason, not the file's content
            self.fail(f"{action}: {name}: {exc.strerror or 'cannot write there'}")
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
        method, compensations = self.method.value, tuple(self.tune_compensations.value)
        threading.Thread(
            target=self._optimize_thread, args=(method, max_evals, compensations), daemon=True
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

    def _optimize_thread(self, method: str, max_evals: int, compensations: tuple) -> None:
        last = [0.0]

        def progress(event) -> None:
            now = time.perf_counter()
            if now - last[0] >= PROGRESS_INTERVAL_S or event.done == event.total:
                last[0] = now
                self._in_page(self._show_progress, event.done, event.total, event.best)

        start = self.tuner.design  # what the optimizer starts from (the sliders may move)
        try:
            result = self.tuner.optimize(
                method, max_evals, progress, self._cancel, compensations=compensations
            )
        except (InputError, SearchFailed) as exc:
            self._in_page(self._optimized, None, str(exc))
            return
        self._in_page(self._optimized, result, None, start)

    def _show_progress(self, done: int, total: int | None, best: float | None) -> None:
        self.progress.value = min(done, self.progress.max)
        best_text = "none feasible yet" if best is None else f"best I = {best:.6g}"
        self.progress_text.object = f"evaluation {done} of {total}: {best_text}"

    def _optimized(self, result, error: str | None, start=None) -> None:
        cancelled = self._cancel.is_set()
        self._busy_with(None)
        if error is not None:
            self.fail(f"optimize: {error}")
            self.progress_text.object = "optimization failed"
            return
        how = "cancelled" if cancelled else "finished"
        self.progress.value = min(result.nfev, self.progress.max)
        if result.success:
            self.tuner.use(self.tuner.optimum(result, start))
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
            f"dt {t.dt:g} s, lengths in <span class='hs-units'>{t.units.length_label}</span>; "
            f"files in <span class='hs-workdir'>{html.escape(str(t.workdir.root))}"
            "</span></small>"
        )
        controls = pn.Column(
            title,
            pn.pane.HTML(
                "<b>Design</b> <small>(logarithmic sliders, bounds at the right; "
                "type an exact value; "
                f"{'the feedforward and ' if t.machine.drive else ''}the compensations "
                "below)</small>"
            ),
            *(self.controls[c.key].view for c in t.controls if c.group is None),
            self.message,
            *([self.drive_card] if self.drive_card is not None else []),
            self.compensation_card,
            self.machine_card,
            pn.pane.HTML("<b>Optimize</b>"),
            pn.Row(self.method, self.max_evals),
            pn.Row(
                pn.pane.HTML("<small>also tune</small>", margin=(8, 5, 5, 10)),
                self.tune_compensations,
            ),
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
            self.confirm,
            self.notice,
            width=470,
        )
        plots = pn.Column(
            pn.pane.Bokeh(self.summary.div, sizing_mode="stretch_width"),
            pn.Row(
                pn.pane.Bokeh(self.figures.error_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.figures.path_fig, sizing_mode="stretch_width"),
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.Bokeh(self.figures.bode_mag_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.figures.bode_phase_fig, sizing_mode="stretch_width"),
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.Bokeh(self.figures.step_fig, sizing_mode="stretch_width"),
                pn.pane.Bokeh(self.figures.circle_fig),
                sizing_mode="stretch_width",
            ),
            pn.pane.Bokeh(self.figures.margins_table.div, sizing_mode="stretch_width"),
            sizing_mode="stretch_width",
        )
        return pn.Row(controls, plots, sizing_mode="stretch_width")
