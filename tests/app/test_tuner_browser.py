"""The tuner's page in a real headless browser: ``hydroservo tune --no-browser --port 0``
(the port it binds is in the URL it prints), Chromium from the system packages driven by
Playwright.

Playwright's own browser download is not used (not reachable here): Chromium is launched
from its system path. Without Playwright or Chromium these tests are skipped, except in CI
(``CI`` set), where ``.ci/run`` installs Chromium and a missing browser fails.

The page's document arrives over the websocket after the HTML loads, so every test waits
for the plots; Panel's widgets live in shadow roots, which Playwright's CSS locators
pierce. Screenshots go to ``$HYDROSERVO_SCREENSHOTS`` (``docs/screenshots/`` for the
README), else to a temporary folder.

The tuner's security is tested here too: a page served from another local port (a plain
``http.server``: a foreign origin) tries to open the tuner's websocket, to embed the tuner
with ``autoload.js`` (which gives it a session's token) as Bokeh embeds a server's
document, and to frame it; on ``--port 0`` (the command) and on a fixed
port (:func:`hydroservo.app.serve` in this process, without a second start), none of
it may open a websocket or show the tuner. The same probe run from the tuner's own page
opens the websocket (the probe can tell).

Slow: 25-60 s here with the machine shared (loading Panel's scripts into the browser and
the server's start take most of it). Start-up time is reported, never asserted (a loaded
machine took 26-32 s); a generous timeout only stops a server that never answers.
"""

from __future__ import annotations

import contextlib
import math
import re
import socket
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.model.design import COMPENSATION_KEYS, DESIGN_KEYS
from hydroservo.studies.circle import simulate_circular_test
from tuner_browser import STARTUP_HANG_S, VIEWPORT, WATCH_JS, drag_slider, launched_browser, report
from tuner_browser import screenshot as _screenshot
from tuner_browser import shown_index as _shown_index
from tuner_browser import tune as _tune
from tuner_browser import type_into as _type
from tuner_browser import wait_for_plots as _wait_for_plots
from tuner_browser import wait_index_change as _wait_index_change

pytestmark = pytest.mark.slow
LATENCY_MOVES = 20


@pytest.fixture(scope="module")
def browser():
    with launched_browser() as chromium:
        yield chromium


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def _served_here(folder: Path, port: int):
    """:func:`hydroservo.app.serve` in a thread of this process (the command's server,
    without a new interpreter's start); yields its URL."""
    import asyncio

    from hydroservo.app import Tuner, serve

    tuner = Tuner("A", workdir=folder)
    servers, ready = [], threading.Event()

    def run() -> None:
        asyncio.set_event_loop(asyncio.new_event_loop())
        try:
            server = serve(tuner, port=port, show=False)
            server.start()
            servers.append(server)
        finally:
            ready.set()
        server.io_loop.start()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(STARTUP_HANG_S) and servers, "serve() did not start"
    server = servers[0]
    try:
        yield f"http://127.0.0.1:{server.port}/"
    finally:

        def stop() -> None:
            server.stop()
            server.io_loop.stop()

        server.io_loop.add_callback(stop)
        thread.join(10)


@pytest.fixture(scope="module")
def server(browser, tmp_path_factory):
    """``hydroservo tune --no-browser --port 0`` as a real process (the port it bound is
    in the URL it prints); yields its URL, the seconds until it answered, and its working
    folder."""
    folder = tmp_path_factory.mktemp("tune")
    with _tune(folder, 0) as (url, started):
        yield url, started, folder


@pytest.fixture(scope="module")
def server_fixed_port(browser, tmp_path_factory):
    """The tuner's server on a fixed port, in this process: as ``server``."""
    folder = tmp_path_factory.mktemp("tune-fixed-port")
    port = _free_port()
    with _served_here(folder, port) as url:
        assert url == f"http://127.0.0.1:{port}/"
        yield url, None, folder


@pytest.fixture(scope="module")
def loaded_page(browser, server):
    """One page for the module's tests (loading Panel's and Bokeh's scripts takes seconds)."""
    page = browser.new_page(viewport=VIEWPORT)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server[0])
    page.locator("#hs-index").wait_for(timeout=20_000)
    _wait_for_plots(page)
    page.evaluate(WATCH_JS)
    yield page, errors
    page.close()


@pytest.fixture
def page(loaded_page):
    """The page showing design A, without a comparison; no script error in the test."""
    page, errors = loaded_page
    if _shown_design(page) != hs.load_design("A").as_dict():
        before = _shown_index(page)
        _type(page, ".hs-file", "A")
        page.locator(".hs-load button").click()
        _wait_index_change(page, before)
    page.locator(".hs-clear button").click()
    yield page
    assert not errors, f"errors in the page: {errors}"


FIELD_VALUES_JS = """() => {
  const out = {};
  for (const model of Bokeh.documents[0].all_models) {
    const name = (model.css_classes || []).find((c) => c.startsWith('hs-value-'));
    if (name) out[name.slice('hs-value-'.length)] = model.value;
  }
  return out;
}"""


def _shown_design(page) -> dict[str, float]:
    """The design the fields show, as ``Design.as_dict`` gives it (compensations when on)."""
    shown = {
        key: float(page.locator(f".hs-value-{key} input").input_value()) for key in DESIGN_KEYS
    }
    fields = page.evaluate(FIELD_VALUES_JS)
    on = {key: float(fields[key]) for key in COMPENSATION_KEYS if float(fields[key]) != 0.0}
    return {**shown, **on}


def test_served_and_loads_with_all_plots(page, server, capsys):
    _, started, _ = server
    report(capsys, f"hydroservo tune answered in {started:.1f} s")
    # the six plots: path error, magnified contour, Bode magnitude and phase, step, and
    # the circular test's polar plot (computed in a worker process: it follows)
    assert page.locator(".bk-Figure").count() == 6
    sources = ["hs-path-error", "hs-contour", "hs-step-x", "hs-circle-ccw", "hs-circle-cw"]
    sources += [f"hs-bode-x-{loop}" for loop in ("velocity", "position")]
    page.wait_for_function(
        """(names) => {
          const doc = Bokeh.documents[0];
          return names.every((n) => {
            const source = doc.get_model_by_name(n);
            return source && Object.values(source.data)[0].length > 0;
          }) && doc.get_model_by_name('hs-circle-figures').text.startsWith('G_b =');
        }""",
        arg=sources,
        timeout=60_000,
    )
    shown = page.evaluate("Bokeh.documents[0].get_model_by_name('hs-circle-figures').text")
    g_b = simulate_circular_test("A").figures["G_b"]  # the circle module's own test
    assert shown.startswith(f"G_b = {g_b * 25400:.3g} µm ({1e3 * g_b:.3g} mils)")
    shown = _shown_design(page)
    assert shown == hs.load_design("A").as_dict()
    assert _shown_index(page) == pytest.approx(hs.evaluate("A").index, rel=1e-12)
    page.locator(".hs-margins").get_by_text("meets the stability requirement").wait_for()
    _screenshot(page, "tuner.png")


CIRCLE_TEXT_JS = "Bokeh.documents[0].get_model_by_name('hs-circle-figures').text"
# every text the polar plot's figures show from now on (one per drawn test)
CIRCLE_WATCH_JS = """() => {
  window.hsCircleTexts = [];
  const label = Bokeh.documents[0].get_model_by_name('hs-circle-figures');
  label.connect(label.properties.text.change, () => window.hsCircleTexts.push(label.text));
}"""


def _k1_handle(page):
    handle = page.locator(".hs-slider-K1 .noUi-handle")
    box = handle.bounding_box()
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def test_dragging_k1_shows_the_index_of_that_design_and_redraws_fast(page, capsys):
    start = _shown_index(page)
    x, y = _k1_handle(page)
    page.evaluate(CIRCLE_WATCH_JS)
    page.mouse.move(x, y)
    page.mouse.down()
    began = page.evaluate("performance.now()")
    latencies, server_ms = [], []
    index = start
    for i in range(1, LATENCY_MOVES + 1):
        moves_before = page.evaluate("window.hsMoves.length")
        page.mouse.move(x + 3 * i, y)
        index = _wait_index_change(page, index)
        moved, changed = page.evaluate(
            "(n) => [window.hsMoves[n], window.hsChanges.at(-1)[0]]", moves_before
        )
        latencies.append(changed - moved)
        server_ms.append(float(page.locator("#hs-index").get_attribute("data-ms")))
    dragged_s = (page.evaluate("performance.now()") - began) / 1e3
    quick = page.evaluate("window.hsCircleTexts.filter((t) => t.includes('when the slider rests'))")
    page.mouse.up()
    page.wait_for_timeout(300)  # the release's own value, if any, drawn
    design = _shown_design(page)
    assert design["K1"] > hs.load_design("A").K1
    expected = hs.evaluate(design)
    assert _shown_index(page) == pytest.approx(expected.index, rel=1e-12)
    assert page.locator("#hs-index").inner_text() == f"{expected.index:.6g}"
    p50, p95 = np.percentile(latencies, [50, 95])
    s50, s95 = np.percentile(server_ms, [50, 95])
    report(
        capsys,
        f"slider-to-redraw latency over {LATENCY_MOVES} moves (browser, pointer move to the "
        f"painted frame): median {p50:.0f} ms, p95 {p95:.0f} ms, max {max(latencies):.0f} ms; "
        f"server side (event in to data out): median {s50:.1f} ms, p95 {s95:.1f} ms; "
        f"the polar plot redrawn {len(quick)} times while dragging "
        f"({len(quick) / dragged_s:.1f} a second)",
    )
    assert len(latencies) == LATENCY_MOVES and all(math.isfinite(v) for v in latencies)
    # the polar plot follows the drag (the quick test), then the whole test once it rests
    assert len(quick) >= 2
    page.wait_for_function(
        f"() => {CIRCLE_TEXT_JS}.includes('largest reversal spike')", timeout=30_000
    )
    expected = simulate_circular_test(design).figures["G_b"]
    assert page.evaluate(CIRCLE_TEXT_JS).startswith(f"G_b = {expected * 25400:.3g} µm")
    _screenshot(page, "tuner-k1-moved.png")


def test_a_compensation_slider_shows_the_index_of_that_design(page):
    start = _shown_index(page)
    card = page.locator(".hs-compensations")
    card.locator(".card-header").first.click()  # open the Compensations card
    x, y = drag_slider(page, "ccc_gain", 40, steps=4)
    _wait_index_change(page, start)
    page.wait_for_timeout(300)  # the release's own value, if any, drawn
    design = _shown_design(page)
    assert set(design) == {*DESIGN_KEYS, "ccc_gain"} and 0.0 < design["ccc_gain"] < 1.0
    assert float(page.locator(".hs-value-ccc_gain input").input_value()) == design["ccc_gain"]
    expected = hs.Simulation().run(design)  # independently of the page
    assert expected.index != pytest.approx(start, rel=1e-3)
    assert _shown_index(page) == pytest.approx(expected.index, rel=1e-12)
    assert page.locator("#hs-index").inner_text() == f"{expected.index:.6g}"
    page.locator(".hs-summary").get_by_text(f"compensations: ccc_gain {design['ccc_gain']:.4g}")
    # the margins shown are those of the loop across the path, Lp (1 + Kc)
    gm = hs.margins(design).loop("x", "position").gain_margin_db
    assert gm < hs.margins("A").loop("x", "position").gain_margin_db
    page.locator(".hs-margins").get_by_text(f"{gm:.2f}").first.wait_for()
    page.mouse.move(x + 400, y)  # the slider's tooltip away
    _screenshot(page, "tuner-compensations.png")
    before = _shown_index(page)
    page.locator(".hs-compensations-off button").click()
    assert _wait_index_change(page, before) == hs.evaluate("A").index
    assert _shown_design(page) == hs.load_design("A").as_dict()
    card.locator(".card-header").first.click()  # closed again for the other screenshots


def test_a_bad_typed_value_shows_a_message_and_the_page_goes_on(page):
    start = _shown_index(page)
    _type(page, ".hs-value-T2", "abc")
    message = page.locator(".hs-message")
    message.get_by_text("T2: 'abc' is not a number").wait_for()
    assert page.locator(".hs-value-T2 input").input_value() == "0.02863"  # field restored
    _type(page, ".hs-value-K3", "-5")
    message.get_by_text(re.compile("K3.*greater than 0")).wait_for()
    _screenshot(page, "tuner-bad-value.png")
    assert _shown_index(page) == start
    _type(page, ".hs-value-T2", "0.03")
    index = _wait_index_change(page, start)
    design = _shown_design(page)
    assert design["T2"] == 0.03
    assert index == pytest.approx(hs.evaluate(design).index, rel=1e-12)
    page.wait_for_function("() => true")
    assert not message.is_visible()


def test_save_stays_in_the_working_folder_asks_before_overwriting_and_loads_back(
    page, server, tmp_path
):
    folder = server[2]
    _type(page, ".hs-value-K1", "7.25")
    _wait_index_change(page, hs.evaluate("A").index)
    # names outside the working folder are refused: nothing is written there
    outside = tmp_path / "mine.toml"
    for name in (str(outside), "../mine.toml"):
        _type(page, ".hs-file", name)
        page.locator(".hs-save button").click()
        page.locator(".hs-message").get_by_text(f"{name!r} is not a name inside").wait_for()
    assert not outside.exists() and not (folder.parent / "mine.toml").exists()
    # a file that exists is replaced only once the page is told to
    (folder / "mine.toml").write_text("an old file\n")
    _type(page, ".hs-file", "mine.toml")
    page.locator(".hs-save button").click()
    page.locator(".hs-confirm").get_by_text("exists in the working folder").wait_for()
    assert (folder / "mine.toml").read_text() == "an old file\n"
    page.locator(".hs-overwrite button").click()
    page.locator(".hs-notice").get_by_text("design saved to mine.toml").wait_for()
    assert not page.locator(".hs-confirm").is_visible()
    saved = hs.load_design(folder / "mine.toml")
    assert saved.as_dict() == _shown_design(page)
    assert saved.K1 == 7.25
    # load another design, then the saved one back: the sliders follow
    _type(page, ".hs-file", "B")
    before = _shown_index(page)
    page.locator(".hs-load button").click()
    _wait_index_change(page, before)
    assert _shown_design(page) == hs.load_design("B").as_dict()
    _type(page, ".hs-file", "mine.toml")
    page.locator(".hs-compare button").click()
    page.locator(".hs-notice").get_by_text("comparing with").wait_for()
    page.locator(".hs-summary").get_by_text("compared with").wait_for()
    _screenshot(page, "tuner-compare.png")
    before = _shown_index(page)
    page.locator(".hs-load button").click()
    _wait_index_change(page, before)
    assert _shown_design(page) == saved.as_dict()


def test_optimize_shows_progress_and_moves_the_sliders(page):
    start_design, start_index = _shown_design(page), _shown_index(page)
    page.wait_for_function(f"() => {CIRCLE_TEXT_JS}.startsWith('G_b =')", timeout=60_000)
    start_circle = page.evaluate(CIRCLE_TEXT_JS)
    _type(page, ".hs-max-evals", "60")
    page.locator(".hs-optimize button").click()
    page.locator(".hs-optimized").wait_for(timeout=60_000)
    text = page.locator(".hs-optimized").inner_text()
    nfev = int(re.search(r"after (\d+) evaluations", text).group(1))
    progress = page.locator("progress")
    assert int(progress.get_attribute("max")) == 60
    assert int(progress.get_attribute("value")) == nfev > 0
    assert "the sliders moved to the optimum" in text
    index = _wait_index_change(page, start_index)
    design = _shown_design(page)
    assert design != start_design
    assert index < start_index
    assert index == pytest.approx(hs.evaluate(design).index, rel=1e-12)
    assert hs.margins(design).meets_requirement
    # the circular test follows the new design (in its worker process)
    page.wait_for_function(f"(old) => {CIRCLE_TEXT_JS} !== old", arg=start_circle, timeout=60_000)
    _screenshot(page, "tuner-optimized.png")


def test_optimize_is_cancelled_from_the_page(page):
    _type(page, ".hs-max-evals", "3000")
    page.locator(".hs-optimize button").click()
    page.locator(".hs-progress").get_by_text(re.compile(r"evaluation \d+ of 3000")).wait_for()
    page.locator(".hs-cancel button").click()
    text = page.locator(".hs-optimized").inner_text(timeout=60_000)
    nfev = int(re.search(r"cancelled after (\d+) evaluations", text).group(1))
    assert 0 < nfev < 3000
    assert int(page.locator("progress").get_attribute("value")) == nfev
    assert page.locator(".hs-optimize button").is_enabled()  # ready for the next run


# --- a foreign origin cannot drive the tuner --------------------------------------------

# The websocket probe: open the tuner's websocket bare (Bokeh checks the origin before
# anything else), and with a session's token; "open" if the browser opened the socket.
# Run from the foreign page (bare: its embedding below uses a token) and, as the control,
# from a page of the tuner's own origin.
SOCKET_PROBE_JS = """
async function probeSockets(target, withToken) {
  const ws = target.replace(/^http/, "ws") + "ws";
  const opens = (protocols) => new Promise((resolve) => {
    let socket;
    try { socket = new WebSocket(ws, protocols); } catch (e) { resolve("throws"); return; }
    socket.onopen = () => { socket.close(); resolve("open"); };
    socket.onerror = () => resolve("error");
    socket.onclose = (event) => resolve("closed " + event.code);
  });
  const result = {bare: await opens(undefined)};
  if (withToken) {  // a session's token, as autoload.js gives it (it makes the session)
    const autoload = await (await fetch(target + "autoload.js?bokeh-autoload-element=x"
      + "&bokeh-app-path=/&bokeh-absolute-url=" + encodeURIComponent(target))).text();
    const found = autoload.match(/token\\\\?"\\s*:\\s*\\\\?"([A-Za-z0-9_.-]+)/);
    result.withToken = found ? await opens(["bokeh", found[1]]) : "no token";
  }
  return result;
}
"""

# The foreign page: the probe, then the tuner embedded as Bokeh embeds a server's
# document (a script tag of its autoload.js, with a session's token: no CORS needed),
# and framed. Every websocket
# the page makes is recorded; ``window.hsResult`` is set once each one has settled.
FOREIGN_PAGE = """<!doctype html>
<meta charset="utf-8"><title>another site</title>
<iframe id="framed" width="800" height="300"></iframe>
<script>
%(probe)s
const target = new URLSearchParams(location.search).get("target");
const Native = window.WebSocket;
window.hsSockets = [];
window.WebSocket = function (url, protocols) {
  const socket = new Native(url, protocols);
  const record = {url: String(url), state: "connecting"};
  window.hsSockets.push(record);
  socket.addEventListener("open", () => { record.state = "open"; });
  socket.addEventListener("error", () => {
    if (record.state !== "open") record.state = "error";
  });
  socket.addEventListener("close", (event) => {
    if (record.state === "connecting") record.state = "closed " + event.code;
  });
  return socket;
};
Object.assign(window.WebSocket, {CONNECTING: 0, OPEN: 1, CLOSING: 2, CLOSED: 3});
window.WebSocket.prototype = Native.prototype;
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
const deep = (root, selector) => {
  if (root.querySelector(selector)) return true;
  const roots = [...root.querySelectorAll("*")].map((el) => el.shadowRoot).filter(Boolean);
  return roots.some((shadow) => deep(shadow, selector));
};
(async () => {
  const began = performance.now();
  const sockets = await probeSockets(target, false);
  const probed = performance.now();
  const framed = new Promise((resolve) => {
    document.getElementById("framed").onload = () => resolve(true);
  });
  document.getElementById("framed").src = target;
  const before = window.hsSockets.length;
  const script = document.createElement("script");
  script.id = "hs-embed";
  script.src = target + "autoload.js?bokeh-autoload-element=hs-embed&bokeh-app-path=/"
    + "&bokeh-absolute-url=" + encodeURIComponent(target);
  document.body.appendChild(script);
  // until the embedding's websocket has settled (or the document came), 120 s at most
  for (let i = 0; i < 1200; i++) {
    const made = window.hsSockets.slice(before);
    const documents = window.Bokeh ? window.Bokeh.documents.length : 0;
    if (documents || (made.length && made.every((s) => s.state !== "connecting"))) break;
    await sleep(100);
  }
  await sleep(1000);  // a retry, if any, recorded too
  const embedded = performance.now();
  await framed;
  window.hsResult = {
    seconds: [probed - began, embedded - probed, performance.now() - embedded].map(
      (ms) => Math.round(ms / 100) / 10),
    ...sockets,
    embedSockets: window.hsSockets.slice(before).map((s) => s.state),
    documents: window.Bokeh ? window.Bokeh.documents.length : 0,
    shown: deep(document, "#hs-index"),
  };
})();
</script>
"""


class _QuietHandler(SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # no request lines in the test's output
        pass


@pytest.fixture(scope="module")
def foreign_site(tmp_path_factory):
    """Another local site (a plain http.server on its own port): its page's URL."""
    folder = tmp_path_factory.mktemp("foreign-site")
    (folder / "index.html").write_text(FOREIGN_PAGE % {"probe": SOCKET_PROBE_JS})
    handler = partial(_QuietHandler, directory=str(folder))
    site = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=site.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{site.server_address[1]}/index.html"
    site.shutdown()
    site.server_close()


@pytest.mark.parametrize("which", ["server", "server_fixed_port"])
def test_a_page_of_another_origin_cannot_drive_the_tuner(
    request, which, browser, foreign_site, capsys
):
    url, _, folder = request.getfixturevalue(which)
    before = sorted(p.name for p in folder.iterdir())
    probe = f"(target) => {{ {SOCKET_PROBE_JS}; return probeSockets(target, true); }}"
    # the control: from a page of the tuner's own origin the probe opens the websocket
    own = browser.new_page()
    try:
        own.goto(url + "no-such-page")  # the tuner's origin, without loading the tuner
        own_result = own.evaluate(probe, url)
    finally:
        own.close()
    foreign = browser.new_page()
    try:
        foreign.goto(f"{foreign_site}?target={url}")
        foreign.wait_for_function("() => window.hsResult", timeout=180_000)
        result = foreign.evaluate("window.hsResult")
        framed = next(frame for frame in foreign.frames if frame.parent_frame is not None)
        framed_bokeh = framed.evaluate("() => typeof window.Bokeh")
    finally:
        foreign.close()
    report(
        capsys, f"{which} {url}: own origin {own_result}; foreign {result}; framed {framed_bokeh}"
    )
    assert own_result["bare"] == own_result["withToken"] == "open"
    assert result["bare"] != "open"
    assert result["embedSockets"] and "open" not in result["embedSockets"]
    assert result["documents"] == 0 and not result["shown"]
    assert framed_bokeh == "undefined"  # the tuner refuses to be framed
    assert sorted(p.name for p in folder.iterdir()) == before
