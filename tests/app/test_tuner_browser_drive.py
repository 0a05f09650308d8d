"""The tuner's page on a drive axis in a real headless browser (issue 22):
``hydroservo tune --machine ballscrew --no-browser --port 0``, the system Chromium driven
by Playwright (tests/tuner_browser.py; skipped without them, but in CI).

The page shows the cascade's sliders (Kv, Kp, Tn; its feedforward and filter in a card,
the compensations in another), its lengths in mm (the SI machine's default units: path
errors in um, the contour in mm, the screw's lead in mm/rev, the backlash offset in um);
moving Kv or a compensation re-simulates and shows that design's index and margins; a
saved design file, compensations and all, is what ``hydroservo evaluate --machine
ballscrew --design FILE`` reads back. Slow: the server's start and the drive kernel's
first compilation (a minute of CPU on a fresh clone).
"""

from __future__ import annotations

import json
import math
import re
import time

import pytest

import hydroservo as hs
from tuner_browser import (
    VIEWPORT,
    WATCH_JS,
    drag_slider,
    launched_browser,
    report,
    screenshot,
    shown_index,
    tune,
    type_into,
    wait_for_plots,
    wait_index_change,
)

pytestmark = pytest.mark.slow

CASCADE = ("Kv", "Kp", "Tn")
CARD = ("ff_velocity", "ff_accel", "setpoint_filter_s")
# Every axis label, widget title and text (a plot's title) in the document.
LABELS_JS = """() => {
  const out = {axes: [], titles: [], texts: []};
  for (const model of Bokeh.documents[0].all_models) {
    if (model.axis_label) out.axes.push(model.axis_label);
    if (typeof model.title === 'string' && model.title) out.titles.push(model.title);
    if (typeof model.text === 'string' && model.text) out.texts.push(model.text);
  }
  return out;
}"""


@pytest.fixture(scope="module")
def browser():
    with launched_browser() as chromium:
        yield chromium


@pytest.fixture(scope="module")
def drive_page(browser, tmp_path_factory):
    """The page of ``hydroservo tune --machine ballscrew`` (one for the module), its
    working folder and the seconds the server took to answer."""
    folder = tmp_path_factory.mktemp("tune-drive")
    with tune(folder, 0, "--machine", "ballscrew") as (url, started):
        page = browser.new_page(viewport=VIEWPORT)
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(url)
        page.locator("#hs-index").wait_for(timeout=60_000)
        wait_for_plots(page)
        page.evaluate(WATCH_JS)
        yield page, folder, started
        assert not errors, f"errors in the page: {errors}"
        page.close()


# The index shown and its summary's text, read at once (one redraw writes both).
FRAME_JS = """() => {
  const deep = (root) => {
    const hit = root.querySelector('#hs-index');
    if (hit) return hit;
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { const found = deep(el.shadowRoot); if (found) return found; }
    }
    return null;
  };
  const node = deep(document);
  return [node.dataset.index, node.parentElement.textContent];
}"""


def _frame(page) -> tuple[float, dict[str, float]]:
    """The index shown and the compensations its summary says are on (as named and
    valued on the page: ``backlash_um``), of one redraw."""
    index, text = page.evaluate(FRAME_JS)
    found = re.search(r"compensations: ((?:\w+ [-+.e0-9]+(?:, )?)+)", text)
    pairs = found.group(1).split(", ") if found else []
    return float(index), {key: float(value) for key, value in map(str.split, pairs)}


def _shown(page, key: str) -> float:
    return float(page.locator(f".hs-value-{key} input").input_value())


def _settled(page, key: str, timeout_s: float = 30.0, stable_s: float = 0.5) -> tuple[float, float]:
    """The value of ``key`` and the index shown once both stay the same for ``stable_s``
    (a loaded machine may draw the slider's release late)."""
    last, ends = None, time.monotonic() + timeout_s
    while time.monotonic() < ends:
        now = (_shown(page, key), shown_index(page))
        if now == last:
            return now
        last = now
        page.wait_for_timeout(1e3 * stable_s)
    pytest.fail(f"{key} and the index did not settle in {timeout_s:g} s")


def test_the_page_is_the_cascades_in_mm(drive_page, capsys):
    page, _, started = drive_page
    report(capsys, f"hydroservo tune --machine ballscrew answered in {started:.1f} s")
    design = hs.margins(None, "ballscrew").design.x
    for key in CASCADE:
        assert page.locator(f".hs-slider-{key}").is_visible()
        assert _shown(page, key) == getattr(design, key)
    assert not page.locator(".hs-slider-K1").count()  # no paper sliders
    also_tune = page.locator(".hs-tune-compensations")  # "also tune": a drive's three
    for name in ("backlash", "quadrant", "ccc"):
        assert also_tune.get_by_text(name, exact=True).is_visible()
    assert not also_tune.get_by_text("ff", exact=True).count()  # its controller's own
    labels = page.evaluate(LABELS_JS)
    assert {"e_p (um)", "x (mm)", "y (mm)"} <= set(labels["axes"])
    titles = set(labels["titles"])
    assert {"Kv (1/s)", "Kp (A s/rad)", "Tn (s)", "ff_velocity (1)"} <= titles
    assert {"backlash_um (um)", "quadrant_max_mm_per_s (mm/s, 0 = no limit)"} <= titles
    assert {"lead (mm/rev)", "mass (kg)", "k_axial (N/m)"} <= titles  # the machine's fields
    assert "Circular test, R 25.4 mm, F 1016 mm/min" in labels["texts"]  # the plot's title
    assert page.locator(".hs-units").inner_text() == "mm"
    assert shown_index(page) == pytest.approx(hs.evaluate(None, machine="ballscrew").index)
    summary = page.locator(".hs-summary")
    summary.get_by_text(re.compile(r"max \|e_p\| = [0-9.]+ um")).wait_for()
    margins = page.locator(".hs-margins")
    for text in ("x velocity loop", "x position loop", re.compile("mm/min, um")):
        margins.get_by_text(text).first.wait_for()
    assert margins.get_by_text("shaft").count() == 0
    card = page.locator(".hs-drive-card")
    card.locator(".card-header").first.click()  # the feedforward card
    for key in CARD:
        page.locator(f".hs-slider-{key}").wait_for()
    screenshot(page, "tuner-ballscrew.png")
    card.locator(".card-header").first.click()
    assert "design file (.toml, in the working folder)" in titles  # no shipped A, B
    machine = page.locator(".card-header").filter(has_text="Machine parameters").first
    machine.click()
    page.locator(".hs-machine-lead input").wait_for()
    lead = hs.load_machine("ballscrew").x.plant.lead
    assert float(page.locator(".hs-machine-lead input").input_value()) == 1e3 * lead
    screenshot(page, "tuner-ballscrew-machine.png")
    machine.click()


def test_moving_kv_resimulates_and_shows_that_design(drive_page):
    page, _, _ = drive_page
    start = shown_index(page)
    drag_slider(page, "Kv", 30, steps=3)
    wait_index_change(page, start, timeout=30_000)
    # the release's own value, if any, drawn (a drive's frame takes most of a second on
    # a loaded machine: it may come seconds after the drag's last)
    kv, index = _settled(page, "Kv", stable_s=3.0)
    assert kv > hs.margins(None, "ballscrew").design.x.Kv
    assert index != start
    assert index == pytest.approx(hs.evaluate({"Kv": kv}, machine="ballscrew").index, rel=1e-12)
    gm = hs.margins({"Kv": kv}, "ballscrew").loop("x", "position").gain_margin_db
    page.locator(".hs-margins").get_by_text(f"{gm:.2f}").first.wait_for()
    before = hs.margins(None, "ballscrew").loop("x", "position").gain_margin_db
    assert f"{gm:.2f}" != f"{before:.2f}"  # the margins shown moved with Kv


def test_a_saved_design_is_what_evaluate_reads_back(drive_page, cli):
    page, folder, _ = drive_page
    before = shown_index(page)
    type_into(page, ".hs-value-Tn", "0.004")
    wait_index_change(page, before, timeout=30_000)
    type_into(page, ".hs-file", "drive.toml")
    page.locator(".hs-save button").click()
    page.locator(".hs-notice").get_by_text("design saved to drive.toml").wait_for()
    shown = {key: _shown(page, key) for key in CASCADE}
    assert shown["Tn"] == 0.004
    run = cli(
        "evaluate", "--machine", "ballscrew", "--design", str(folder / "drive.toml"), "--json"
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert {key: data["design"][key] for key in CASCADE} == shown
    assert data["index"] == pytest.approx(shown_index(page), rel=1e-12)
    assert math.isfinite(data["index"])


def test_a_compensation_slider_shows_that_designs_index_and_is_saved(drive_page, cli):
    """ccc_gain dragged, a backlash offset typed in um: the index shown is
    ``hs.evaluate``'s of the design shown (its summary's compensations, read with it),
    and the saved file carries both."""
    page, folder, _ = drive_page
    card = page.locator(".hs-compensations")
    card.locator(".card-header").first.click()  # open the Compensations card
    start = shown_index(page)
    x, y = drag_slider(page, "ccc_gain", 40, steps=4)
    wait_index_change(page, start, timeout=30_000)
    ccc, _ = _settled(page, "ccc_gain", stable_s=3.0)  # the release's value drawn (as Kv's)
    cascade = {key: _shown(page, key) for key in CASCADE}
    index, on = _frame(page)
    assert on == {"ccc_gain": ccc} and 0.0 < ccc < 1.0 and index != start
    assert index == pytest.approx(hs.evaluate(cascade | on, machine="ballscrew").index, rel=1e-12)
    type_into(page, ".hs-value-backlash_m", "3")  # um: the field's unit
    page.wait_for_function(f"() => ({FRAME_JS})()[1].includes('backlash_um 3,')", timeout=60_000)
    index, on = _frame(page)
    assert on == {"backlash_um": 3.0, "ccc_gain": ccc}
    assert index == pytest.approx(hs.evaluate(cascade | on, machine="ballscrew").index, rel=1e-9)
    page.mouse.move(x + 400, y)  # the slider's tooltip away
    screenshot(page, "tuner-ballscrew-compensations.png")
    type_into(page, ".hs-file", "compensated.toml")
    page.locator(".hs-save button").click()
    page.locator(".hs-notice").get_by_text("design saved to compensated.toml").wait_for()
    run = cli(
        "evaluate", "--machine", "ballscrew", "--design", str(folder / "compensated.toml"), "--json"
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["design"]["ccc_gain"] == ccc
    assert data["design"]["backlash_m"] == pytest.approx(3e-6, rel=1e-12)
    assert data["index"] == pytest.approx(index, rel=1e-12)
    page.locator(".hs-compensations-off button").click()
    assert wait_index_change(page, index, timeout=30_000) == pytest.approx(
        hs.evaluate(cascade, machine="ballscrew").index, rel=1e-12
    )
    card.locator(".card-header").first.click()  # closed again
