"""Open fixverify's HTML reports in Debian's Chromium, headless, through selenium: the
browser tests (tests/report/test_page_browser.py) and screenshots of the 3-D view.

    python scripts/browser.py REPORT.html OUT.png [--pin c3] [--trial 0]

Needs ``apt install chromium chromium-driver`` and ``pip install selenium`` (`.ci/run`
installs them). The flags keep Chromium off the network by itself and give it a
software WebGL (SwiftShader).
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import sys
import tempfile

import numpy as np

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic")


def missing() -> str | None:
    """Why no browser test can run here, or None."""
    if CHROMIUM is None:
        return "no Chromium on this machine (apt install chromium)"
    if DRIVER is None:
        return "no chromedriver on this machine (apt install chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    return None


def start(width: int = 1200, height: int = 1400, profile: str | None = None):
    """A headless Chromium with its console and network logs kept."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS + (f"--window-size={width},{height}",
                         f"--user-data-dir={profile or tempfile.mkdtemp(prefix='chromium')}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(DRIVER))
    driver.set_page_load_timeout(60)
    return driver


def open_report(driver, uri: str) -> dict:
    """Load a report and wait until its 3-D view is ready (or says why not)."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("performance")  # drop what came before
    driver.get_log("browser")
    driver.get(uri)
    WebDriverWait(driver, 60).until(lambda d: d.execute_script(
        "const v = window.fixverifyViewer; return v && (v.ready || v.error) ? true : false"))
    return driver.execute_script(
        "const v = window.fixverifyViewer; return {ready: v.ready, error: v.error, frames: v.frames}")


#: Chromium's own pages (its new-tab page at start-up) load these; they are not the page's
_INTERNAL = ("chrome://", "chrome-untrusted://", "devtools://")


def requests(driver) -> list[str]:
    """Every URL asked for since the last call (Chromium's DevTools events), but for the
    browser's own internal pages."""
    urls = []
    for entry in driver.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg["method"] == "Network.requestWillBeSent":
            url = msg["params"]["request"]["url"]
            if not url.startswith(_INTERNAL):
                urls.append(url)
    return urls


def canvas(driver) -> np.ndarray:
    """(h, w, 3) floats: what WebGL drew in the view's canvas (no border, no labels)."""
    import matplotlib.image as mpimg

    url = driver.execute_script(
        "return document.querySelector('canvas[data-fv=canvas]').toDataURL('image/png')")
    return mpimg.imread(io.BytesIO(base64.b64decode(url.split(",", 1)[1])), format="png")[..., :3]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("report")
    ap.add_argument("out", help="PNG of the 3-D view (the stage: canvas and its labels)")
    ap.add_argument("--pin", help="frame this contact first (c1..c7)")
    ap.add_argument("--trial", type=int, help="show this trial's contact forces")
    ap.add_argument("--page", action="store_true", help="the whole window, not just the view")
    a = ap.parse_args(argv)
    why = missing() or (None if os.path.isfile(a.report) else f"{a.report}: no such file")
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    import pathlib

    from selenium.webdriver.common.by import By

    driver = start()
    try:
        state = open_report(driver, pathlib.Path(a.report).resolve().as_uri())
        if state["error"]:
            print(f"error: the 3-D view failed: {state['error']}", file=sys.stderr)
            return 1
        if a.pin:
            driver.find_element(By.CSS_SELECTOR, f"button[data-pin={a.pin}]").click()
        if a.trial is not None:
            driver.execute_script(f"window.fixverifyViewer.showTrial({int(a.trial)})")
        target = driver if a.page else driver.find_element(By.CSS_SELECTOR, ".fv-stage")
        png = target.get_screenshot_as_png() if a.page else target.screenshot_as_png
        with open(a.out, "wb") as fh:
            fh.write(png)
        urls = [u if not u.startswith("data:") else u[:30] + "..." for u in requests(driver)]
        print(f"{a.out}: {len(png)} bytes; the page asked for {urls}")
    finally:
        driver.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main())
