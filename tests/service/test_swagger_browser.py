"""The Swagger page in headless Chromium with the internet cut off: it renders the operations
from assets the app serves itself, and "Try it out" on POST /v1/predict returns 200 with the
shipped example as is.

The browser is tests/service/conftest.py's ``browser`` fixture."""

from __future__ import annotations

import pytest


@pytest.mark.slow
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
