"""The web viewer served by the ground station loads in headless Chromium and shows the dashboard
(real stack: four services as processes over Zenoh, the ground station in `--viewer web` mode).

Checked on the screenshot, not only "the page answered": the path-flown view draws the path in its
colour (recorder.PATH_COLOR), which the viewer can only do after it has connected to the ground
station's gRPC server, received the recording and applied the blueprint. The screenshot is kept in
test-artifacts/web_dashboard.png.
"""

from __future__ import annotations

import io
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ftc_stack import scenario as scenario_mod
from ftc_stack.launcher import Stack, free_loopback_port
from ground_station.recorder import PATH_COLOR

ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1600,1000")
LOAD_TIMEOUT_S = 150


def browser(profile: Path):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    assert chromium and driver, "Debian's chromium and chromium-driver are missing: run scripts/setup.sh"
    options = Options()
    options.binary_location = chromium
    for flag in CHROMIUM_FLAGS + (f"--user-data-dir={profile}",):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(driver), options=options)


def path_pixels(png: bytes) -> int:
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return int(np.sum(np.all(np.abs(rgb - np.array(PATH_COLOR)) <= 12, axis=2)))


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_the_web_viewer_shows_the_dashboard_in_headless_chromium(tmp_path):
    web_port, grpc_port = free_loopback_port(), free_loopback_port()
    stack = Stack(str(scenario_mod.DEFAULT_SCENARIO), tmp_path / "run", viewer="web", echo_alerts=False,
                  ground_args=("--web-port", str(web_port), "--grpc-port", str(grpc_port)))
    driver = None
    try:
        stack.start()
        deadline = time.monotonic() + 240
        while not (tmp_path / "run" / "summary.json").exists():        # the flight is over, the viewer still served
            assert time.monotonic() < deadline and stack.procs["ground"].poll() is None, "the run did not finish"
            time.sleep(0.5)
        assert json.loads((tmp_path / "run" / "summary.json").read_text())["run_state"] == "finished"
        driver = browser(tmp_path / "profile")
        driver.get(f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy")
        assert "rerun" in driver.title.lower()                             # the viewer's page loaded
        png, found = b"", 0
        deadline = time.monotonic() + LOAD_TIMEOUT_S
        while time.monotonic() < deadline and found < 200:
            time.sleep(2.0)
            png = driver.get_screenshot_as_png()
            found = path_pixels(png)
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "web_dashboard.png").write_bytes(png)
        image = np.asarray(Image.open(io.BytesIO(png)).convert("L"))
        assert image.std() > 10, "blank screenshot"
        assert found >= 200, f"the path flown is not drawn ({found} pixels of its colour): the viewer did not connect"
        assert stack.procs["ground"].poll() is None                        # still serving after the run
    finally:
        if driver is not None:
            driver.quit()
        stack.stop()
    assert stack.procs["ground"].returncode == 0                           # stopped cleanly by SIGTERM
