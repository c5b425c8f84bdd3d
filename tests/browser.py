"""Headless Chromium for the report test (issue 13): the Debian ``chromium`` and
``chromium-driver`` packages driven by selenium, never a browser or driver downloaded at run time
(``make test`` installs the packages when they are missing)."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
         # WebGL (Plotly's 3D scene) on the software rasterizer, without a deprecation warning
         "--enable-unsafe-swiftshader", "--disable-dev-shm-usage", "--window-size=1280,1000")


@contextlib.contextmanager
def chromium():
    """A selenium driver on a fresh profile, logging the browser console."""
    os.environ["SE_OFFLINE"] = "true"           # Selenium Manager: never download anything
    from selenium import webdriver
    profile = tempfile.mkdtemp(prefix="octopod-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=webdriver.ChromeService(executable_path=CHROMEDRIVER),
                              options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def open_report(driver, path, timeout=60.0):
    """Load a report.html and wait until its player is ready."""
    driver.get(f"file://{os.path.abspath(path)}")
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if driver.execute_script("return !!(window.octopodReport && window.octopodReport.ready)"):
            return
        time.sleep(0.1)
    raise TimeoutError(f"{path}: the report did not become ready in {timeout} s")


def screenshot(report, png, size=(1600, 1250)):
    """Open ``report`` and save a screenshot of it to ``png`` (how docs/report.png is made)."""
    with chromium() as d:
        d.set_window_size(*size)
        open_report(d, report)
        d.execute_script("window.octopodReport.show(Math.floor(window.octopodReport.frames/2))")
        time.sleep(1.0)
        d.save_screenshot(str(png))
