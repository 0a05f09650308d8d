"""What the tuner's headless-browser tests share (tests/app/testtuner_browser*.py): the
system Chromium driven by Playwright, ``hydroservo tune`` run as a process, and the page's
shown index, fields and screenshots.

Playwright's own browser download is not used (not reachable here): Chromium is launched
from its system path. Without Playwright or Chromium the tests are skipped, except in CI
(``CI`` set), where ``.ci/run`` installs Chromium and a missing browser fails.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

# The README's screenshots are made by this run with HYDROSERVO_SCREENSHOTS=docs/screenshots;
# otherwise they go to a temporary folder (the tree stays as checked out).
SCREENSHOTS = Path(
    os.environ.get("HYDROSERVO_SCREENSHOTS") or tempfile.mkdtemp(prefix="tuner-screenshots-")
)
STARTUP_HANG_S = 300.0  # a hang guard only: how long start-up takes is reported, not tested
VIEWPORT = {"width": 1500, "height": 1000}

# In the page: a poller that records when the shown index changes (checked every
# animation frame, so the time is that of the first frame painted with the new value)
# and when the pointer last moved. Elements are found through the shadow roots.
WATCH_JS = """
() => {
  const deep = (root, sel) => {
    const hit = root.querySelector(sel);
    if (hit) return hit;
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { const found = deep(el.shadowRoot, sel); if (found) return found; }
    }
    return null;
  };
  window.hsChanges = []; window.hsMoves = [];
  let last = null, node = null;
  window.addEventListener('pointermove', () => window.hsMoves.push(performance.now()), true);
  const tick = () => {
    if (!node || !node.isConnected) node = deep(document, '#hs-index');
    const now = node ? node.dataset.index : null;
    if (now !== last) { window.hsChanges.push([performance.now(), now]); last = now; }
    requestAnimationFrame(tick);
  };
  tick();
}
"""


def browser_missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    if chromium() is None:
        return "chromium is not installed (apt-get install -y chromium; .ci/run does it)"
    return None


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


@contextlib.contextmanager
def launched_browser():
    """The system Chromium under Playwright (a module's ``browser`` fixture: skipped
    where it is missing, but in CI)."""
    missing = browser_missing()
    if missing is not None:
        if os.environ.get("CI"):
            pytest.fail(f"CI: the browser tests must run, but {missing}")
        pytest.skip(missing)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(
            executable_path=chromium(), args=["--no-sandbox", "--disable-gpu"]
        )
        yield launched
        launched.close()


def serving_line(process: subprocess.Popen, timeout_s: float) -> tuple[str, str]:
    """The line where the process says it serves, and all it printed before; a failure if
    it stops or says nothing of the kind in ``timeout_s``. The rest of its output is read
    and dropped (a full pipe would stop the server)."""
    lines: list[str] = []
    found = threading.Event()

    def read() -> None:
        for line in process.stdout:
            if not found.is_set():
                lines.append(line)
                if "serving http" in line:
                    found.set()
        found.set()  # it stopped

    threading.Thread(target=read, daemon=True).start()
    if not found.wait(timeout_s):
        process.kill()
        pytest.fail(f"hydroservo tune did not serve in {timeout_s:.0f} s: {''.join(lines)}")
    return (lines[-1] if lines else ""), "".join(lines)


@contextlib.contextmanager
def tune(folder: Path, port: int, *options: str):
    """``hydroservo tune --no-browser --port PORT [OPTIONS]`` run in ``folder``; yields its
    URL (as it printed it) and the seconds until it answered."""
    began = time.perf_counter()
    command = [sys.executable, "-m", "hydroservo.cli", "tune", "--no-browser"]
    process = subprocess.Popen(
        [*command, "--port", str(port), *options],
        cwd=folder,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        line, output = serving_line(process, STARTUP_HANG_S)  # "...: serving URL (s)"
        started = time.perf_counter() - began
        found = re.search(r"serving (http://127\.0\.0\.1:(\d+)/) ", line)
        assert found, output
        assert port == 0 or int(found.group(2)) == port
        yield found.group(1), started
    finally:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def wait_for_plots(page) -> None:
    """Until every Bokeh plot has drawn its canvas (the document comes over the websocket)."""
    page.wait_for_function(
        """() => {
          const plots = [];
          const walk = (root) => root.querySelectorAll('*').forEach((el) => {
            if (el.classList && el.classList.contains('bk-Figure')) plots.push(el);
            if (el.shadowRoot) walk(el.shadowRoot);
          });
          walk(document);
          return plots.length >= 6 && plots.every((p) => p.getBoundingClientRect().height > 100);
        }""",
        timeout=20_000,
    )


def shown_index(page) -> float:
    return float(page.locator("#hs-index").get_attribute("data-index"))


def wait_index_change(page, old: float, timeout: float = 10_000) -> float:
    page.wait_for_function(
        "(old) => window.hsChanges.length && window.hsChanges.at(-1)[1] !== old",
        arg=repr(old),
        timeout=timeout,
    )
    return shown_index(page)


def type_into(page, selector: str, text: str) -> None:
    field = page.locator(f"{selector} input")
    field.fill(text)
    field.press("Enter")


def screenshot(page, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / name
    page.screenshot(path=str(path), full_page=True)
    return path


def report(capsys, text: str) -> None:
    """Print past pytest's capture (seen with ``-s`` or without xdist workers)."""
    with capsys.disabled():
        print(f"\n[tuner] {text}")


def drag_slider(page, key: str, dx: float, steps: int = 4) -> tuple[float, float]:
    """Drag the handle of ``key``'s slider ``dx`` pixels to the right with the mouse (as a
    user does: press, move in ``steps``, release); the handle's start (x, y), px."""
    handle = page.locator(f".hs-slider-{key} .noUi-handle")
    handle.scroll_into_view_if_needed()
    box = handle.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y, steps=steps)
    page.mouse.up()
    return x, y
