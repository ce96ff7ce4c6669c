"""The viewer: its page in headless Chromium with the internet cut off draws a live session
(the right number of people after a few snapshots, the selected person's five forces) from
the server-sent events of the same process, and never anything of another session; opened
after a replay, it draws the replay at once. The event stream is like the rest of the API:
404 for a session that is not there or not the caller's, closed when the session ends, capped
per key and in all. A screenshot goes to test-output/viewer.png (CI keeps it)."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import httpx
import pytest

from sfmgnet.contract import PREDICTED_FORCES
from tests.service.conftest import moved, start_server

SCREENSHOT = Path("test-output/viewer.png")


@pytest.mark.slow
def test_the_page_draws_a_live_session_and_the_selected_persons_forces(server, browser,
                                                                       snapshot_body):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    browser.set_window_size(1400, 900)
    browser.get(f"{server}/viewer/sessions/viewer-test")
    wait = WebDriverWait(browser, 60)
    # No such session yet: the page says so and looks again until there is.
    wait.until(lambda d: "waiting for it" in d.find_element(By.ID, "status").text)
    answers = [httpx.post(f"{server}/v1/sessions/viewer-test/snapshots",
                          json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k), timeout=30).json()
               for k in range(4)]
    people = len(snapshot_body["agents"])
    canvas = browser.find_element(By.ID, "scene")
    wait.until(lambda d: canvas.get_attribute("data-frames") == "4")
    assert canvas.get_attribute("data-people") == str(people)
    # Each predicted person's 90 % ellipses at 1.6, 3.2 and 4.8 s, from the answer's spread.
    predicted_now = [a for a in answers[-1]["agents"] if a["status"] == "predicted"]
    assert predicted_now and all(a["covariance"] for a in predicted_now)
    assert canvas.get_attribute("data-ellipses") == str(3 * len(predicted_now))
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


@pytest.mark.slow
def test_a_viewer_opened_after_a_replay_draws_it_at_once(server, browser, snapshot_body):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    for k in range(6):  # a replay that has finished: nobody watched it
        assert httpx.post(f"{server}/v1/sessions/replayed/snapshots",
                          json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k),
                          timeout=30).status_code == 200
    browser.set_window_size(1200, 800)
    browser.get(f"{server}/viewer/sessions/replayed")
    canvas = browser.find_element(By.ID, "scene")
    WebDriverWait(browser, 60).until(lambda d: canvas.get_attribute("data-frames") == "6")
    assert canvas.get_attribute("data-people") == str(len(snapshot_body["agents"]))
    assert "watching replayed" in browser.find_element(By.ID, "status").text
    # Deleted, the page says so and waits for the session to start again.
    assert httpx.delete(f"{server}/v1/sessions/replayed", timeout=10).status_code == 204
    WebDriverWait(browser, 30).until(
        lambda d: "replayed deleted" in d.find_element(By.ID, "status").text)


KEYS = ("key-a", "key-b")


@pytest.fixture(scope="module")
def guarded():
    running = start_server(env={"SFMGNET_API_KEYS": ",".join(KEYS),
                                "SFMGNET_MAX_EVENT_STREAMS_PER_KEY": "2",
                                "SFMGNET_MAX_EVENT_STREAMS": "3"})
    yield running.url
    running.process.terminate()
    running.process.wait(timeout=30)


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


class Listener:
    """An event stream read on a thread: its status, and each event as (name, data)."""

    def __init__(self, url: str, session: str, key: str) -> None:
        self.events: list[tuple[str, dict]] = []
        self.status: int | None = None
        self.opened, self.ended = threading.Event(), threading.Event()
        self.response = None
        self.thread = threading.Thread(target=self._listen, args=(url, session, key),
                                       daemon=True)
        self.thread.start()
        assert self.opened.wait(30)

    def _listen(self, url: str, session: str, key: str) -> None:
        try:
            with httpx.stream("GET", f"{url}/v1/sessions/{session}/events", timeout=60,
                              headers=bearer(key)) as response:
                self.status, self.response = response.status_code, response
                self.opened.set()
                name = "message"
                for line in response.iter_lines():
                    if line.startswith("event: "):
                        name = line[7:]
                    elif line.startswith("data: "):
                        self.events.append((name, json.loads(line[6:])))
                        name = "message"
        except httpx.HTTPError:
            pass
        finally:
            self.opened.set()
            self.ended.set()

    def wait_for(self, count: int, timeout_s: float = 30) -> list[tuple[str, dict]]:
        deadline = time.monotonic() + timeout_s
        while len(self.events) < count and time.monotonic() < deadline:
            time.sleep(0.05)
        return self.events


def post(url: str, session: str, key: str, body: dict) -> None:
    response = httpx.post(f"{url}/v1/sessions/{session}/snapshots", json=body,
                          headers=bearer(key), timeout=30)
    assert response.status_code == 200, response.text


def test_events_of_a_missing_or_anothers_session_are_404(guarded, snapshot_body):
    assert httpx.get(f"{guarded}/viewer").status_code == 200  # the page holds no data
    assert httpx.get(f"{guarded}/v1/sessions/mine/events", timeout=10).status_code == 401
    post(guarded, "mine", "key-a", snapshot_body)
    for key, session in (("key-a", "nowhere"), ("key-b", "mine")):
        response = httpx.get(f"{guarded}/v1/sessions/{session}/events", headers=bearer(key),
                             timeout=10)
        assert response.status_code == 404, response.text
        assert response.headers["content-type"] == "application/problem+json"


def test_a_stream_starts_with_the_recent_frames_and_ends_with_its_session(guarded,
                                                                          snapshot_body):
    for k in range(3):
        post(guarded, "ends", "key-a", moved(snapshot_body, dt=0.4 * k, dx=0.5 * k))
    listener = Listener(guarded, "ends", "key-a")
    assert listener.status == 200
    first = listener.wait_for(3)
    assert [name for name, _ in first] == ["snapshot"] * 3
    assert [f["prediction"]["timestamp"] for _, f in first] == [
        snapshot_body["timestamp"] + 0.4 * k for k in range(3)]
    # Another key's session of the same name never reaches this stream.
    post(guarded, "ends", "key-b", dict(snapshot_body, agents=snapshot_body["agents"][:2],
                                        groups=[]))
    post(guarded, "ends", "key-a", moved(snapshot_body, dt=1.2, dx=1.5))
    assert len(listener.wait_for(4)[3][1]["observed"]) == len(snapshot_body["agents"])
    assert httpx.delete(f"{guarded}/v1/sessions/ends", headers=bearer("key-a"),
                        timeout=10).status_code == 204
    assert listener.ended.wait(30)
    assert listener.events[-1] == ("closed", {"reason": "deleted"})
    # A new session under the same id is another one: the ended stream carried none of it.
    post(guarded, "ends", "key-a", snapshot_body)
    assert len(listener.events) == 5


def test_streams_are_capped_per_key_and_in_all(guarded, snapshot_body):
    for key in KEYS:
        post(guarded, "capped", key, snapshot_body)
    open_a = [Listener(guarded, "capped", "key-a") for _ in range(2)]
    assert [listener.status for listener in open_a] == [200, 200]
    refused = httpx.get(f"{guarded}/v1/sessions/capped/events", headers=bearer("key-a"),
                        timeout=10)
    assert refused.status_code == 429 and refused.headers["retry-after"]
    assert refused.json()["type"].endswith("/too-many-streams")
    open_b = Listener(guarded, "capped", "key-b")
    assert open_b.status == 200  # three in all: the server's cap
    full = httpx.get(f"{guarded}/v1/sessions/capped/events", headers=bearer("key-b"),
                     timeout=10)
    assert full.status_code == 503 and full.json()["type"].endswith("/event-streams-full")
    metrics = httpx.get(f"{guarded}/metrics", timeout=10).text
    assert "sfmgnet_event_streams 3.0" in metrics
    for key in KEYS:  # the sessions end, and so do their streams: the caps are free again
        httpx.delete(f"{guarded}/v1/sessions/capped", headers=bearer(key), timeout=10)
    assert all(listener.ended.wait(30) for listener in (*open_a, open_b))
    post(guarded, "capped", "key-b", snapshot_body)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        again = httpx.get(f"{guarded}/metrics", timeout=10).text
        if "sfmgnet_event_streams 0.0" in again:
            break
        time.sleep(0.1)
    assert "sfmgnet_event_streams 0.0" in again
