"""The Swagger page in headless Chromium with the internet cut off: it renders the operations
from assets the app serves itself, and "Try it out" on POST /v1/predict returns 200 with the
shipped example as is.

CI (.ci/run) installs Debian's chromium and chromium-driver and sets SFMGNET_REQUIRE_BROWSER=1,
so there a missing browser fails the test instead of skipping it."""

from __future__ import annotations

import os
import shutil

import pytest

REQUIRED = os.environ.get("SFMGNET_REQUIRE_BROWSER") == "1"
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.fixture
def browser():
    missing = [name for name, path in (("chromium", CHROMIUM), ("chromedriver", DRIVER))
               if path is None]
    if missing:
        what = " and ".join(missing)
        if REQUIRED:
            pytest.fail(f"{what} not installed (.ci/run installs Debian's chromium and "
                        "chromium-driver)")
        pytest.skip(f"no {what} here; CI runs this test (SFMGNET_REQUIRE_BROWSER=1)")
    from selenium import webdriver

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     # No name resolves and every other request goes to a dead proxy: the
                     # page can only use what the local server serves.
                     "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
                     "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=127.0.0.1"):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(DRIVER))
    yield driver
    driver.quit()


def test_swagger_renders_offline_and_try_it_out_predicts(server, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get(f"{server}/docs")
    wait = WebDriverWait(browser, 60)
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, ".opblock-summary-path"))
    paths = {e.text.replace("\u200b", "") for e in
             browser.find_elements(By.CSS_SELECTOR, ".opblock-summary-path")}
    assert {"/v1/predict", "/v1/batch", "/v1/sessions/{session_id}/snapshots",
            "/healthz"} <= paths, paths
    block = next(b for b in browser.find_elements(By.CSS_SELECTOR, ".opblock-post")
                 if b.find_element(By.CSS_SELECTOR, ".opblock-summary-path").text.replace(
                     "\u200b", "") == "/v1/predict")
    block.find_element(By.CSS_SELECTOR, ".opblock-summary").click()
    wait.until(lambda d: block.find_elements(By.CSS_SELECTOR, ".try-out__btn"))
    block.find_element(By.CSS_SELECTOR, ".try-out__btn").click()
    wait.until(lambda d: block.find_elements(By.CSS_SELECTOR, ".execute"))
    block.find_element(By.CSS_SELECTOR, ".execute").click()
    wait.until(lambda d: block.find_elements(By.CSS_SELECTOR,
                                             ".live-responses-table tbody .response-col_status"))
    status = block.find_element(By.CSS_SELECTOR,
                                ".live-responses-table tbody .response-col_status").text
    assert status.strip().startswith("200"), status
    body = block.find_element(By.CSS_SELECTOR, ".live-responses-table .microlight").text
    assert '"status": "predicted"' in body
