"""Every future carries its spread over REST (the app in process, the shipped graph and its
card's spread): one covariance per position of the single future and of each mode, symmetric
positive definite and growing with the horizon, cut with the horizon, none for a planned
agent; and the engine's covariances are sfmgnet.uncertainty's function of its own
prediction."""

from __future__ import annotations

import numpy as np

from sfmgnet.engine import SceneInput
from sfmgnet.uncertainty import position_covariance
from tests.service.conftest import moved
from tests.service.test_plans import plan_from


def check_spread(trajectory: list, covariance: list) -> None:
    sigma = np.asarray(covariance)
    assert sigma.shape == (len(trajectory), 3)
    det = sigma[:, 0] * sigma[:, 2] - sigma[:, 1] ** 2
    assert (sigma[:, 0] > 0).all() and (det > 0).all()
    assert (np.diff(sigma[:, 0] + sigma[:, 2]) > 0).all()


def test_the_single_future_and_every_mode_carry_a_covariance_per_position(client,
                                                                         snapshot_body):
    for k in range(3):
        body = dict(moved(snapshot_body, dt=0.4 * k, dx=0.5 * k), modes=3)
        response = client.post("/v1/sessions/spread/snapshots", json=body)
        assert response.status_code == 200, response.text
    predicted = [a for a in response.json()["agents"] if a["status"] == "predicted"]
    assert predicted
    for agent in predicted:
        check_spread(agent["trajectory"], agent["covariance"])
        for mode in agent["modes"]:
            check_spread(mode["trajectory"], mode["covariance"])


def test_the_spread_is_cut_with_the_horizon_and_a_plan_has_none(client, predict_body):
    robot = predict_body["agents"][0]
    plan = plan_from(robot["history"][-1][1:], (0.0, 1.0), steps=6)
    body = dict(predict_body, horizon_steps=6, plans=[{"id": robot["id"], "trajectory": plan}])
    response = client.post("/v1/predict", json=body)
    assert response.status_code == 200, response.text
    agents = {a["id"]: a for a in response.json()["agents"]}
    assert agents[robot["id"]]["covariance"] is None
    others = [a for i, a in agents.items() if i != robot["id"]]
    assert others
    for agent in others:
        assert len(agent["trajectory"]) == 6
        check_spread(agent["trajectory"], agent["covariance"])


def test_the_batch_states_the_spread_too(client, predict_body):
    response = client.post("/v1/batch", json={"scenes": [predict_body, predict_body]})
    assert response.status_code == 200, response.text
    for result in response.json()["results"]:
        for agent in result["agents"]:
            check_spread(agent["trajectory"], agent["covariance"])


def test_the_engine_s_covariances_are_the_library_s_function_of_its_prediction(engine):
    assert engine.spread is not None, "the shipped card has a spread"
    rng = np.random.default_rng(0)
    t = np.arange(engine.window_steps)[None, :, None] * 0.1
    window = rng.uniform(-3, 3, (4, 1, 2)) + t * rng.uniform(-1.2, 1.2, (4, 1, 2))
    scene = SceneInput(window, window[:, -1] + 10.0)
    single, mode = engine.predict([scene, SceneInput(window, window[:, -1] + 10.0,
                                                     mode_copy=True)])
    expected = position_covariance(engine.spread, window, single.positions)
    np.testing.assert_allclose(single.covariance, expected, rtol=1e-12)
    np.testing.assert_allclose(mode.covariance, engine.spread.mode_variance_scale * expected,
                               rtol=1e-12)
