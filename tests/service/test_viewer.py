"""The viewer: its page in headless Chromium with the internet cut off draws a live session
(the right number of people after a few snapshots, the selected person's five forces) from
the server-sent events of the same process, and never anything of another session; its event
stream keeps to the caller's own sessions when auth is on. A screenshot goes to
test-output/viewer.png (CI keeps it in its output)."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import httpx
import pytest

from sfmgnet.contract import PREDICTED_FORCES
from tests.service.conftest import moved, start_server

SCREENSHOT = Path("test-output/viewer.png")


def test_the_page_draws_a_live_session_and_the_selected_persons_forces(server, browser,
                                                                       snapshot_body):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    browser.set_window_size(1400, 900)
    browser.get(f"{server}/viewer/sessions/viewer-test")
    wait = WebDriverWait(browser, 60)
    wait.until(lambda d: "watching" in d.find_element(By.ID, "status").text)
    answers = [httpx.post(f"{server}/v1/sessions/viewer-test/snapshots",
                          json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k), timeout=30).json()
               for k in range(4)]
    people = len(snapshot_body["agents"])
    canvas = browser.find_element(By.ID, "scene")
    wait.until(lambda d: canvas.get_attribute("data-frames") == "4")
    assert canvas.get_attribute("data-people") == str(people)
    # Another session's snapshots never reach this page.
    small = dict(moved(snapshot_body, dt=2.0, dx=2.0), agents=snapshot_body["agents"][:2],
                 groups=[])
    assert httpx.post(f"{server}/v1/sessions/someone-else/snapshots", json=small,
                      timeout=30).status_code == 200
    predicted = next(a["id"] for a in answers[-1]["agents"] if a["status"] == "predicted")
    Select(browser.find_element(By.ID, "person")).select_by_value(predicted)
    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#forces li")) == 5)
    shown = [li.get_attribute("data-force")
             for li in browser.find_elements(By.CSS_SELECTOR, "#forces li")]
    assert shown == list(PREDICTED_FORCES)
    assert canvas.get_attribute("data-frames") == "4"  # still: the other session is not here
    SCREENSHOT.parent.mkdir(exist_ok=True)
    browser.save_screenshot(str(SCREENSHOT))
    assert SCREENSHOT.stat().st_size > 10_000
    print(f"viewer screenshot: {SCREENSHOT.resolve()}")


@pytest.fixture(scope="module")
def guarded():
    running = start_server(env={"SFMGNET_API_KEYS": "key-a,key-b"})
    yield running.url
    running.process.terminate()
    running.process.wait(timeout=30)


def first_event(url: str, session: str, key: str, post) -> dict:
    """Open the session's event stream with ``key``, run ``post``, return the first frame."""
    found: list[dict] = []
    opened = threading.Event()

    def listen() -> None:
        with httpx.stream("GET", f"{url}/v1/sessions/{session}/events", timeout=30,
                          headers={"Authorization": f"Bearer {key}"}) as response:
            for line in response.iter_lines():
                opened.set()
                if line.startswith("data: "):
                    found.append(json.loads(line[6:]))
                    return

    thread = threading.Thread(target=listen, daemon=True)
    thread.start()
    assert opened.wait(30)
    post()
    thread.join(30)
    return found[0] if found else {}


def test_with_auth_the_events_need_a_key_and_keep_to_its_owner(guarded, snapshot_body):
    assert httpx.get(f"{guarded}/viewer").status_code == 200  # the page holds no data
    refused = httpx.get(f"{guarded}/v1/sessions/shared/events", timeout=10)
    assert refused.status_code == 401
    headers = {"Authorization": "Bearer key-b"}

    def both_post() -> None:
        # key-b's session of the same name first: key-a's watcher must not see it.
        other = dict(snapshot_body, agents=snapshot_body["agents"][:3], groups=[])
        assert httpx.post(f"{guarded}/v1/sessions/shared/snapshots", json=other,
                          headers=headers, timeout=30).status_code == 200
        assert httpx.post(f"{guarded}/v1/sessions/shared/snapshots", json=snapshot_body,
                          headers={"Authorization": "Bearer key-a"}, timeout=30
                          ).status_code == 200

    frame = first_event(guarded, "shared", "key-a", both_post)
    assert len(frame["observed"]) == len(snapshot_body["agents"])
    assert frame["prediction"]["session_id"] == "shared"
