"""The acceptance report (report.html) in a real headless browser: the system Chromium
driven by Playwright (:mod:`tuner_browser`, which says how it is started and when the
test is skipped), the file served by a local ``http.server``. The page shows the polar
plot (an image that decoded), the figure and diagnosis tables with their PASS/FAIL marks
as accept.json has them, and works offline (no request leaves the server). The screenshot
goes to ``$HYDROSERVO_SCREENSHOTS``, else a temporary folder.
"""

from __future__ import annotations

import contextlib
import json
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from accept_files import write_test
from hydroservo.io.units import report_units
from hydroservo.studies.accept import accept, load_conditions, load_tolerances
from tuner_browser import VIEWPORT, launched_browser, screenshot

pytestmark = pytest.mark.slow

TOLERANCES = """source = "test: G_b fails, the rest passes"
[classes.c]
[[classes.c.feeds]]
G_um = 1000
G_b_um = 0.5
H_um = 1000
F_um = 1000
[classes.c.diagnosis]
backlash_um = 100
squareness_urad = 1000
"""


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):  # the test's output stays the test's
        pass


@contextlib.contextmanager
def served(folder):
    """``folder`` over HTTP on a free local port; yields the base URL."""
    server = ThreadingHTTPServer(("127.0.0.1", 0), partial(_Quiet, directory=str(folder)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("accept-report")
    tolerances = folder / "t.toml"
    tolerances.write_text(TOLERANCES)
    paths = write_test(folder / "runs", backlash_um=(5.0, 3.0), lag_ms=(0.3, 0.0), noise_um=0.05)
    conditions = folder / "c.toml"
    conditions.write_text('machine = "mill 7"\ndate = 2026-12-22\noperator = "tester"\n')
    with report_units("mm"):
        accept(
            paths,
            units="mm",
            conditions=load_conditions(conditions),
            tolerances=load_tolerances(tolerances),
        ).write(folder / "out")
    return folder / "out"


def test_the_report_opens_in_chromium_with_its_plot_table_and_marks(report):
    data = json.loads((report / "accept.json").read_text())
    (name,) = data["figures"]
    marks = {
        "figures": [e["pass"] for e in data["figures"][name].values()],
        "diagnosis": [e["pass"] for e in data["diagnosis"][name].values()],
    }
    with launched_browser() as browser, served(report) as url:
        page = browser.new_page(viewport=VIEWPORT)
        outside = []
        page.on("request", lambda r: outside.append(r.url) if not r.url.startswith(url) else None)
        page.goto(url + "report.html")
        page.wait_for_load_state("load")
        polar = page.locator("img.polar")
        assert polar.count() == 1
        size = polar.evaluate("img => [img.complete, img.naturalWidth, img.naturalHeight]")
        assert size[0] and size[1] > 500 and size[2] > 300, size  # a decoded picture
        assert page.locator("#verdict").inner_text() == data["verdict"]["result"] == "FAIL"
        for table, expected in marks.items():
            rows = page.locator(f"table.{table} tr")
            assert rows.count() == len(expected) + 1  # and the header
            shown = [rows.nth(k + 1).locator("td").all_inner_texts() for k in range(len(expected))]
            column = 3 if table == "figures" else 6
            assert [r[column] for r in shown] == [
                "-" if p is None else "PASS" if p else "FAIL" for p in expected
            ]
        g_b = page.locator("table.figures tr", has_text="G_b").locator("td").nth(3)
        assert g_b.inner_text() == "FAIL"
        colour = g_b.locator(".mark").evaluate("el => getComputedStyle(el).backgroundColor")
        assert colour == "rgb(198, 40, 40)"  # the red of a FAIL
        assert page.locator("table.diagnosis .mark.pass").count() == 2  # backlash, squareness
        assert page.locator("#fixes").count() == 1
        # the predicted fix: its settings' table and its polar plots before and after
        fixes = page.locator("table.fixes tr")
        assert fixes.count() == len(data["fixes"][name]["rows"]) + 1 > 2
        shown = page.locator("img.fix").evaluate("img => [img.complete, img.naturalWidth]")
        assert shown[0] and shown[1] > 500, shown
        conditions = page.locator("table.conditions tr", has_text="machine").first
        assert conditions.locator("td").all_inner_texts() == ["machine", "mill 7"]
        assert (
            page.locator("table.conditions", has_text="temperature")
            .inner_text()
            .count("not stated")
            == 2
        )  # the centre and the temperature
        assert not outside, outside  # self-contained: nothing fetched from elsewhere
        shot = screenshot(page, "accept-report.png")
        page.close()
    assert shot.stat().st_size > 10_000
    print(f"screenshot: {shot}")
