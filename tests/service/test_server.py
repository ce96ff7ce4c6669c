"""A real uvicorn process on a free loopback port, driven by the typed clients; and a replay of
a real ETH stretch through a session, which must predict what `sfmgnet evaluate`'s ONNX path
predicts on the same windows."""

from __future__ import annotations

import asyncio
import os
import signal
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from clients.http_client import AsyncSFMGNetClient, SFMGNetAPIError, SFMGNetClient
from clients.replay import recording_frames, replay
from tests.service.conftest import free_port, moved, start_server

DATA_ROOT = Path(os.environ.get("SFMGNET_DATA", "../shared/datasets/opentraj"))


def test_the_client_against_a_real_server(server, predict_body, snapshot_body):
    with SFMGNetClient(server) as client:
        prediction = client.predict(predict_body)
        assert [a.status for a in prediction.agents] == ["predicted"] * len(predict_body["agents"])
        assert len(prediction.agents[0].trajectory) == 12
        assert client.model()["loaded"]["ready"]
        client.snapshot("real-1", snapshot_body)
        state = client.snapshot("real-1", moved(snapshot_body))
        assert state.agents[0].status == "predicted"
        with pytest.raises(SFMGNetAPIError) as refused:
            client.snapshot("real-1", snapshot_body)  # older than the last
        assert refused.value.status == 409
        assert refused.value.problem["errors"][0]["field"] == "timestamp"
        assert client.session("real-1").snapshots == 2
        client.delete_session("real-1")


def test_the_async_client(server, snapshot_body):
    async def run() -> list[str]:
        async with AsyncSFMGNetClient(server) as client:
            await client.snapshot("async-1", snapshot_body)
            response = await client.snapshot("async-1", moved(snapshot_body))
            await client.delete_session("async-1")
            return [a.status for a in response.agents]

    assert set(asyncio.run(run())) == {"predicted"}


def test_connection_errors_are_retried_with_backoff_then_raised():
    import httpx

    client = SFMGNetClient(f"http://127.0.0.1:{free_port()}", retries=2, backoff_s=0.1,
                           timeout_s=1.0)
    started = time.perf_counter()
    with pytest.raises(httpx.ConnectError):
        client.model()
    assert time.perf_counter() - started >= 0.3  # 0.1 + 0.2 of backoff


@pytest.mark.slow
def test_replaying_eth_matches_the_evaluation_onnx_path(server):
    from sfmgnet.data import load_scene
    from sfmgnet.engine import Engine
    from sfmgnet.evaluate.graph_predictor import SFMGNetONNXPredictor, network_inputs
    from sfmgnet.evaluate.windows import OBSERVED_STEPS, scene_windows
    from sfmgnet.noise_history import NoiseHistory

    scene = load_scene(DATA_ROOT, "eth")
    recording = scene.recording()
    frames = recording_frames(recording, 4630, 4880, frame_id="eth_world")
    assert frames[-1].timestamp_s - frames[0].timestamp_s < 30.0  # the state keeps it all
    with SFMGNetClient(server) as client:
        result = replay(client, frames, "replay-test", speed=0)
        goal_source = client.model()["goal_source"]
        noise = client.session("replay-test").noise_history
    assert result.summary()["scored"] > 20
    windows = scene_windows(scene)
    stride = recording.tracks.frame_stride
    now_frame = windows.start_frame + (OBSERVED_STEPS - 1) * stride
    keep = (windows.start_frame >= 4630) & (now_frame + 12 * stride <= 4880)
    windows = windows.select(keep)
    engine = Engine(Path("models/sfmgnet.onnx"))
    predictor = SFMGNetONNXPredictor(engine, goal_source=goal_source)
    inputs = network_inputs(windows, predictor.goal_config, goal_source, "full",
                            engine.window_steps)
    # The session pooled its earlier snapshots' noise sums (GET /v1/sessions/{id} lists them):
    # the evaluation path pools the same.
    history = NoiseHistory.from_timed_bins([(b.start_s, b.lag0_m2, b.lag1_m2) for b in noise])
    timestamp = {f.frame: f.timestamp_s for f in frames}
    inputs["noise_history"] = np.array([history.pooled(timestamp[int(f)])
                                        for f in now_frame[keep]])
    assert (inputs["noise_history"][:, 0] > 0).all()
    evaluated = predictor.run_inputs(inputs)
    differences = []
    for s, a in zip(*np.nonzero(windows.target_mask), strict=True):
        key = (str(int(windows.agent_id[s, a])), int(now_frame[keep][s]))
        if key in result.predictions:
            differences.append(np.abs(result.predictions[key] - evaluated.positions[s, a]).max())
    assert len(differences) > 20
    differences = np.array(differences)
    # The same windows, goals and neighbours give the same rollout, to the 1e-4 m
    # (measured: all 47 within 2e-6 m, most within 1e-11).
    assert differences.max() < 1e-4, np.sort(differences)[-5:]


@pytest.mark.slow
def test_sigterm_during_a_burst_finishes_in_flight_requests_and_refuses_new_ones(
        predict_body):
    running = start_server()
    process, url = running.process, running.url

    async def burst() -> list[int]:
        async with httpx.AsyncClient(base_url=url, timeout=60) as http:
            tasks = [asyncio.create_task(http.post("/v1/predict", json=predict_body))
                     for _ in range(12)]
            await asyncio.sleep(0.15)  # all sent and accepted; most still waiting for the engine
            process.send_signal(signal.SIGTERM)
            return [r.status_code for r in await asyncio.gather(*tasks)]

    statuses = asyncio.run(burst())
    assert statuses == [200] * 12  # every request in flight at SIGTERM was answered
    process.wait(timeout=30)
    with pytest.raises(httpx.ConnectError):
        httpx.post(f"{url}/v1/predict", json=predict_body, timeout=5)
    assert "Application shutdown complete" in running.output()


def test_a_large_answer_arrives_whole_with_its_length(server, predict_body):
    """An answer over 1 MiB is sent in parts as the connection takes them (not one write into
    the transport's buffer): it arrives whole, with its Content-Length and without chunked
    encoding, and says what the same scene alone says."""
    from service.api.encoding import STREAMED_ABOVE_BYTES

    single = httpx.post(f"{server}/v1/predict", json=predict_body, timeout=60).json()
    scenes = [dict(predict_body, modes=5) for _ in range(40)]
    response = httpx.post(f"{server}/v1/batch", json={"scenes": scenes}, timeout=120)
    assert response.status_code == 200, response.text
    assert len(response.content) > STREAMED_ABOVE_BYTES
    assert int(response.headers["content-length"]) == len(response.content)
    assert "transfer-encoding" not in response.headers
    results = response.json()["results"]
    assert len(results) == 40
    for result in (results[0], results[-1]):
        for got, alone in zip(result["agents"], single["agents"], strict=True):
            np.testing.assert_allclose(got["trajectory"], alone["trajectory"], atol=1e-6)
