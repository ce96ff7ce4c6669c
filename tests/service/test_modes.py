"""Several futures per person over REST (the app in process, the shipped graph and its card's
mode calibration): M modes most probable first, summing to one with the remainder, the single
future unchanged by asking for modes, bad requests refused without touching the session, and
the batch's min ADE/FDE per scene."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.api.app import create_app
from service.core.settings import Settings
from sfmgnet.contract import PREDICTED_FORCES
from sfmgnet.engine import Engine
from tests.service.conftest import SHIPPED, moved


def warmed(client: TestClient, session: str, snapshot: dict, modes: int) -> dict:
    for k in range(3):
        body = dict(moved(snapshot, dt=0.4 * k, dx=0.5 * k), modes=modes)
        response = client.post(f"/v1/sessions/{session}/snapshots", json=body)
        assert response.status_code == 200, response.text
    return response.json()


def test_snapshot_modes_are_ranked_probabilities_beside_the_unchanged_single_future(
        client, snapshot_body):
    single = warmed(client, "one-future", snapshot_body, 1)
    several = warmed(client, "three-futures", snapshot_body, 3)
    predicted = [a for a in several["agents"] if a["status"] == "predicted"]
    assert predicted
    for agent, alone in zip(several["agents"], single["agents"], strict=True):
        # Modes do not change the answer (the same graph, run in a batch of 1 + M scenes
        # instead of alone: equal to rounding).
        np.testing.assert_allclose(agent["trajectory"] or [], alone["trajectory"] or [],
                                   atol=1e-6)
        assert alone["modes"] is None and alone["mode_remainder"] is None
    for agent in predicted:
        modes = agent["modes"]
        assert len(modes) == 3
        probabilities = [m["probability"] for m in modes]
        assert probabilities == sorted(probabilities, reverse=True)
        assert sum(probabilities) + agent["mode_remainder"] == pytest.approx(1.0)
        for mode in modes:
            assert len(mode["trajectory"]) == len(agent["trajectory"])
            assert set(mode["forces"]) == set(PREDICTED_FORCES)
            assert np.isfinite(mode["trajectory"]).all()
    # The modes differ: some agent's futures are not all one path.
    spread = max(np.ptp([m["trajectory"][-1] for m in a["modes"]], axis=0).max()
                 for a in predicted)
    assert spread > 0.1


@pytest.mark.parametrize("modes", [0, 10, 2.5, "3"])
def test_bad_modes_are_refused_and_leave_the_session_as_it_was(client, snapshot_body, modes):
    warmed(client, "kept", snapshot_body, 2)
    before = client.get("/v1/sessions/kept").json()
    response = client.post("/v1/sessions/kept/snapshots",
                           json=dict(moved(snapshot_body, dt=1.2, dx=1.5), modes=modes))
    assert response.status_code == 422
    assert '"modes"' in json.dumps(response.json()["errors"]), response.text
    assert client.get("/v1/sessions/kept").json() == before


def test_a_graph_without_mode_calibration_refuses_modes_by_name(tmp_path, predict_body):
    card = json.loads(SHIPPED.with_suffix(".json").read_text())
    card.pop("mode_calibration")
    card.pop("compiled", None)
    shutil.copy(SHIPPED, tmp_path / "bare.onnx")
    (tmp_path / "bare.json").write_text(json.dumps(card))
    engine = Engine(tmp_path / "bare.onnx", warm_up=False, compiled=False)
    app = create_app(Settings(model=tmp_path / "bare.onnx", engine_cpu="none"), engine=engine)
    with TestClient(app, raise_server_exceptions=False) as bare:
        assert bare.post("/v1/predict", json=predict_body).status_code == 200
        refused = bare.post("/v1/predict", json=dict(predict_body, modes=2))
        assert refused.status_code == 422
        assert "mode calibration" in refused.text and "modes" in refused.text
        batch = bare.post("/v1/batch", json={"scenes": [predict_body,
                                                         dict(predict_body, modes=2)]})
        assert batch.status_code == 422 and "scenes[1].modes" in batch.text


def test_batch_scores_min_errors_over_the_modes_per_scene(client, predict_body):
    single = client.post("/v1/predict", json=predict_body).json()
    agent = next(a for a in single["agents"] if a["status"] == "predicted")
    future = {agent["id"]: [[x + 1.0, y] for x, y in agent["trajectory"]]}
    scenes = [dict(predict_body, future=future),
              dict(predict_body, future=future, modes=4)]
    response = client.post("/v1/batch", json={"scenes": scenes})
    assert response.status_code == 200, response.text
    body = response.json()
    plain, multi = body["scene_metrics"]
    assert plain["ade"] == pytest.approx(1.0) and plain["min_ade"] is None
    assert multi["ade"] == pytest.approx(1.0)  # the single future, as in the first scene
    scored = next(a for a in body["results"][1]["agents"] if a["id"] == agent["id"])
    truth = np.asarray(future[agent["id"]])
    by_mode = [np.linalg.norm(np.asarray(m["trajectory"]) - truth, axis=1).mean()
               for m in scored["modes"]]
    assert scored["min_ade_m"] == pytest.approx(min(by_mode))
    assert multi["min_ade"] == pytest.approx(min(by_mode))
    assert body["metrics"]["min_ade"] == pytest.approx(min(by_mode))
    # Stateless prediction with modes answers the same single future.
    again = client.post("/v1/predict", json=dict(predict_body, modes=4)).json()
    for mine, alone in zip(again["agents"], single["agents"], strict=True):
        np.testing.assert_allclose(mine["trajectory"] or [], alone["trajectory"] or [],
                                   atol=1e-6)
    assert all(len(a["modes"]) == 4 for a in again["agents"] if a["status"] == "predicted")


def test_a_card_with_a_broken_mode_calibration_is_refused_at_load(tmp_path):
    from sfmgnet.engine import ModelCardError

    card = json.loads(SHIPPED.with_suffix(".json").read_text())
    card["mode_calibration"] = {"rank_logits": [0.0, float("nan")], "log_mu_weight": 1.0}
    card.pop("compiled", None)
    shutil.copy(SHIPPED, tmp_path / "broken.onnx")
    (tmp_path / "broken.json").write_text(json.dumps(card))
    with pytest.raises(ModelCardError, match="mode_calibration"):
        Engine(tmp_path / "broken.onnx", warm_up=False, compiled=False)
