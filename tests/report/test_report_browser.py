"""The report in a real browser: Debian's Chromium in headless mode, driven by chromedriver
through Selenium, the page served over http://127.0.0.1 on a free port. At 1400 and 400 px
wide: every image loaded, no console error, no horizontal overflow of the page, every table
of contents link lands on a heading; and the same checks fail when an image is missing.

Selenium rather than a hand-made DevTools client: it is the maintained W3C WebDriver binding
for the chromedriver Debian ships matched to its Chromium, it gives the browser console log
and passes DevTools commands (device metrics) through, and it needs no websocket code of
ours. The binary and driver paths are given, so Selenium Manager never downloads anything.
`.ci/run` installs `chromium` and `chromium-driver` when they are missing."""

import functools
import shutil
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
WIDTHS = (1400, 400)  # px: a desktop window and a phone


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no request lines in the test output
        pass


@contextmanager
def served(folder: Path) -> Iterator[str]:
    """The folder over HTTP on 127.0.0.1, a free port; yields the page's URL."""
    handler = functools.partial(_Quiet, directory=str(folder))
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/index.html"
    finally:
        server.shutdown()
        server.server_close()
        thread.join()


@pytest.fixture(scope="module")
def chrome(tmp_path_factory):
    for path in (CHROMIUM, CHROMEDRIVER):
        if not path.exists():
            pytest.fail(f"{path} missing: apt-get install chromium chromium-driver (.ci/run)")
    options = Options()
    options.binary_location = str(CHROMIUM)
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield driver
    finally:
        driver.quit()


_BROKEN_IMAGES = """return Array.from(document.images)
    .filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));"""
_TOC = """return Array.from(document.querySelectorAll('nav a[href^="#"]'))
    .map(a => a.getAttribute('href').slice(1));"""
_LANDS = """const el = document.getElementById(arguments[0]);
if (!el || !/^H[1-6]$/.test(el.tagName)) return false;
el.scrollIntoView();
const top = el.getBoundingClientRect().top;
const bottom = window.innerHeight + window.scrollY >= document.documentElement.scrollHeight - 1;
return Math.abs(top) <= 1 || bottom;"""


def problems(driver, url: str, width: int) -> list[str]:
    """What a reader would meet on the page at `width` px: broken images, console errors,
    a page wider than the screen, table of contents links that land on no heading."""
    driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": width < 800},
    )
    driver.get_log("browser")  # drop what an earlier page logged
    driver.get(url)
    found = [
        f"{width} px: image not loaded: {src}" for src in driver.execute_script(_BROKEN_IMAGES)
    ]
    found += [
        f"{width} px: console: {entry['message']}"
        for entry in driver.get_log("browser")
        if entry["level"] == "SEVERE"
    ]
    inner = driver.execute_script("return window.innerWidth")
    scroll = driver.execute_script("return document.documentElement.scrollWidth")
    if inner != width:
        found.append(f"{width} px: the page lays out {inner} px wide (viewport meta?)")
    if scroll > inner:
        found.append(f"{width} px: page {scroll} px wide, wider than the {inner} px screen")
    toc = driver.execute_script(_TOC)
    if not toc:
        found.append(f"{width} px: no table of contents")
    found += [
        f"{width} px: contents link #{anchor} lands on no heading"
        for anchor in toc
        if not driver.execute_script(_LANDS, anchor)
    ]
    return found


@pytest.mark.parametrize("width", WIDTHS)
def test_report_renders_cleanly_in_chromium(chrome, quick_report, width):
    with served(quick_report) as url:
        assert problems(chrome, url, width) == []


def test_browser_check_fails_when_an_image_is_missing(chrome, quick_report, tmp_path):
    copy = tmp_path / "report"
    shutil.copytree(quick_report, copy)
    removed = sorted(copy.glob("*.png"))[0]
    removed.unlink()
    with served(copy) as url:
        found = problems(chrome, url, 400)
    assert f"400 px: image not loaded: {removed.name}" in found
    assert any("console:" in line and removed.name in line for line in found), found
