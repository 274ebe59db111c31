"""The HTML report in a real browser: Debian's Chromium, headless, driven by selenium
(scripts/browser.py). `.ci/run` installs chromium, chromium-driver (apt) and selenium;
where any is missing the tests skip and say which. The page is opened from file://; every
request it makes is read from Chromium's own network log (DevTools events), so a fetch of
any kind is caught.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from fixverify import plan
from fixverify.report.page import write_html
from fixverify.sim.verify import verify

from ..conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, "scripts"))
import browser as chromium  # noqa: E402

#: one worker runs this module, so that its module fixture (Chromium and the page) is made once
pytestmark = [pytest.mark.skipif(chromium.missing() is not None, reason=str(chromium.missing())),
              pytest.mark.xdist_group(__name__)]


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    driver = chromium.start(profile=str(tmp_path_factory.mktemp("chromium")))
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def page(small_cube, tmp_path_factory):
    p = plan(small_cube, max_visits=600)
    r = verify(p, part=small_cube, trials=2)
    path = tmp_path_factory.mktemp("page") / "report.html"
    write_html(str(path), p, r, small_cube)
    return path, p, small_cube


def test_the_3d_view_draws_the_part_and_its_pins(browser, page):
    from selenium.webdriver.common.by import By

    path, p, part = page
    state = chromium.open_report(browser, path.as_uri())
    assert state["error"] is None and state["ready"] and state["frames"] >= 1
    img = chromium.canvas(browser)
    assert img.std() > 0.05  # not blank: the part stands out from the background
    red = (img[..., 0] > 0.6) & (img[..., 1] < 0.35) & (img[..., 2] < 0.35)
    assert red.sum() > 30  # locator pins are drawn
    # a button per contact, by the table's names
    buttons = [b.get_attribute("data-pin") for b in
               browser.find_elements(By.CSS_SELECTOR, "button[data-fv=pin]")]
    assert buttons == [f"c{k + 1}" for k in range(len(p.contacts))]
    # clicking a pin's button frames that pin: the camera moves and the picture changes
    before = browser.execute_script("return window.fixverifyViewer.camera()")
    browser.find_element(By.CSS_SELECTOR, "button[data-pin=c3]").click()
    after = browser.execute_script("return window.fixverifyViewer.camera()")
    assert browser.execute_script("return window.fixverifyViewer.framed") == 2
    assert np.abs(np.subtract(after[3:], p.points[2] - part.center_mass)).max() < 1e-9
    assert not np.allclose(before, after)
    framed = chromium.canvas(browser)
    assert np.abs(framed - img).mean() > 0.01
    # the forces of a trial: arrows appear (the picture changes again)
    browser.execute_script("window.fixverifyViewer.showTrial(0)")
    assert np.abs(chromium.canvas(browser) - framed).mean() > 0.001
    # no console errors, and no request but the page itself
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []
    urls = chromium.requests(browser)
    assert urls and all(u == path.as_uri() or u.startswith("data:") for u in urls), urls


def test_the_checks_catch_a_page_that_fetches(browser, tmp_path, page):
    # the request detector and the console check are not vacuous: a page that asks the
    # network for an image is caught, and its failed load is a console error
    bad = tmp_path / "bad.html"
    bad.write_text(page[0].read_text().replace(
        "<h2>Checks</h2>", '<img src="http://127.0.0.1:9/x.png"><h2>Checks</h2>', 1))
    chromium.open_report(browser, bad.as_uri())
    assert any(u.startswith("http://127.0.0.1:9/") for u in chromium.requests(browser))
    assert any(e["level"] == "SEVERE" for e in browser.get_log("browser"))


def test_a_blank_view_is_told_from_a_drawn_one(browser, page):
    # the pixel test can fail: with the part, pins and normals hidden the canvas is flat
    chromium.open_report(browser, page[0].as_uri())
    browser.execute_script("const v = window.fixverifyViewer;"
                           "['part', 'pins', 'normals'].forEach((w) => v.show(w, false))")
    assert chromium.canvas(browser).std() < 0.01
