"""Headless Chromium driven by selenium (the ``dev`` extra), for the page's tests and its
benchmark: Debian's ``chromium`` and ``chromium-driver``, a fresh profile, no network."""

from __future__ import annotations

import shutil
import tempfile
from typing import Any

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,900")


def browser_paths() -> tuple[str, str] | None:
    """(chromium, chromedriver) on PATH, or None when either is missing."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    return (chromium, driver) if chromium and driver else None


def open_browser() -> Any:
    """A headless Chromium session whose console and network events can be read
    (``get_log("browser")``, ``get_log("performance")``)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    paths = browser_paths()
    if paths is None:
        raise FileNotFoundError("chromium and chromedriver must be on PATH "
                                "(apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    for flag in FLAGS:
        options.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="pe-mujoco-chromium-")
    options.add_argument(f"--user-data-dir={profile}")
    options.binary_location = paths[0]
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(paths[1]))
    driver.profile_dir = profile
    return driver


def close_browser(driver: Any) -> None:
    try:
        driver.quit()
    finally:
        shutil.rmtree(driver.profile_dir, ignore_errors=True)


def network_requests(driver: Any) -> list[str]:
    """URLs that pages opened from disk asked for since the last read, other than files and
    inline data (the browser's own new-tab page, which its first tab loads, is no page of
    ours)."""
    import json

    urls = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message.get("method") == "Network.requestWillBeSent":
            params = message["params"]
            url = params["request"]["url"]
            if (params.get("documentURL", "").startswith("file:")
                    and not url.startswith(("file:", "data:", "about:"))):
                urls.append(url)
    return urls


def open_page(driver: Any, path: Any) -> float:
    """Load the page at ``path`` and wait until it is interactive; the seconds it took, by
    the page's own clock (``performance.now()`` when its script has drawn the first frame)."""
    from pathlib import Path

    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(Path(path).resolve().as_uri())
    WebDriverWait(driver, 10).until(
        lambda d: d.execute_script("return document.body.dataset.ready === '1'"))
    return float(driver.execute_script("return window.replay.readyAt")) / 1000.0
