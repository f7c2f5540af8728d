"""Headless Chromium for the tests of the HTML pages: Debian's chromium, driven by Selenium
through Debian's chromedriver (no browser download). ``inspect`` opens a page and reports its
images, videos, console errors and the screenshot's variance; ``assert_healthy`` and
``assert_self_contained`` are the checks every page passes.

Chromium and chromedriver are installed by scripts/system_deps.sh; without them these tests fail.
"""

from __future__ import annotations

import io
import re
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1200,900",
)


@contextmanager
def chromium(tmp_path: Path):
    for exe in (CHROMIUM, CHROMEDRIVER):
        assert Path(exe).is_file(), (
            f"{exe} is missing: run scripts/system_deps.sh as root (apt-get chromium chromium-driver)"
        )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    profile = tmp_path / "chromium-profile"
    profile.mkdir()
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


MEDIA_STATE = """
return {
  images: [...document.images].map(i => ({complete: i.complete, width: i.naturalWidth})),
  videos: [...document.querySelectorAll('video')].map(v => ({
    ready: v.readyState, duration: v.duration, error: v.error ? v.error.code : null})),
  scripts: document.scripts.length,
};
"""


def inspect(driver, page: Path, timeout: float = 20.0) -> dict:
    """Open ``page``; once every video has its metadata (or ``timeout``), its media state, the
    console's errors and the screenshot's pixel variance."""
    driver.get(page.as_uri())
    deadline = time.monotonic() + timeout
    while True:
        state = driver.execute_script(MEDIA_STATE)
        done = all(v["ready"] >= 1 or v["error"] for v in state["videos"]) and all(
            i["complete"] for i in state["images"]
        )
        if done or time.monotonic() > deadline:
            break
        time.sleep(0.1)
    from PIL import Image

    shot = Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("L")
    state["variance"] = float(np.var(np.asarray(shot, dtype=float)))
    state["errors"] = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
    return state


def assert_healthy(state: dict, images: int, videos: int) -> None:
    assert state["errors"] == []
    assert len(state["images"]) == images and len(state["videos"]) == videos
    assert all(i["complete"] and i["width"] > 0 for i in state["images"]), state["images"]
    for v in state["videos"]:
        assert v["error"] is None and v["ready"] >= 1 and v["duration"] > 0, v
    assert state["scripts"] == 0
    assert state["variance"] > 100.0, "the screenshot is (nearly) one colour"


def assert_self_contained(text: str) -> None:
    assert "<script" not in text.lower()
    refs = re.findall(r'(?:src|href)="([^"]*)"', text)
    assert refs and all(r.startswith("data:") or r.startswith("#") for r in refs), [
        r[:40] for r in refs if not r.startswith(("data:", "#"))
    ]
