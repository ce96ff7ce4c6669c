"""The viewer on a crossing, as docs/viewer_crossing.png shows it: a server of the shipped
model on a free local port, three walkers at 1.2 m/s (two head-on 0.3 m off each other's
line, one crossing them) fed as eight snapshots of one session, then the viewer page in
headless Chromium with one walker's forces selected, saved as a screenshot.

Run: ``.venv/bin/python clients/examples/crossing_in_the_viewer.py [--out PNG] [--person ID]``
(needs chromium and chromedriver, as the viewer's tests do)."""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import time
from pathlib import Path

import httpx

SPEED_MPS, STEP_S, SNAPSHOTS = 1.2, 0.4, 8


def crossing_snapshot(t_s: float) -> dict:
    """The three walkers at ``t_s`` [s]: east and west head-on, 0.3 m apart sideways; north
    crossing both."""
    return {"timestamp": t_s, "groups": [], "horizon_steps": 12, "agents": [
        {"id": "east", "position": [-4.0 + SPEED_MPS * t_s, 0.0]},
        {"id": "west", "position": [4.0 - SPEED_MPS * t_s, 0.3]},
        {"id": "north", "position": [0.6, -4.5 + SPEED_MPS * t_s]}]}


def main() -> None:
    from selenium import webdriver
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/viewer_crossing.png"))
    parser.add_argument("--person", default="east", help="whose forces the page lists")
    args = parser.parse_args()
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    base = f"http://127.0.0.1:{port}"
    server = subprocess.Popen([shutil.which("sfmgnet") or ".venv/bin/sfmgnet", "serve",
                               "--host", "127.0.0.1", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(240):
            try:
                if httpx.get(f"{base}/readyz").status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.5)
        for k in range(SNAPSHOTS):
            httpx.post(f"{base}/v1/sessions/crossing/snapshots",
                       json=crossing_snapshot(STEP_S * k), timeout=30).raise_for_status()
        options = webdriver.ChromeOptions()
        options.binary_location = shutil.which("chromium") or ""
        for argument in ("--headless=new", "--no-sandbox", "--disable-gpu",
                         "--disable-dev-shm-usage"):
            options.add_argument(argument)
        driver = webdriver.Chrome(options=options,
                                  service=webdriver.ChromeService(shutil.which("chromedriver")))
        try:
            driver.set_window_size(1400, 900)
            driver.get(f"{base}/viewer/sessions/crossing")
            canvas = driver.find_element(By.ID, "scene")
            WebDriverWait(driver, 60).until(
                lambda d: canvas.get_attribute("data-frames") == str(SNAPSHOTS))
            Select(driver.find_element(By.ID, "person")).select_by_value(args.person)
            WebDriverWait(driver, 60).until(
                lambda d: len(d.find_elements(By.CSS_SELECTOR, "#forces li")) == 5)
            driver.save_screenshot(str(args.out))
        finally:
            driver.quit()
    finally:
        server.terminate()
        server.wait(timeout=30)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
