"""The batched IMM against filterpy's IMMEstimator + KalmanFilter, track by track."""

from __future__ import annotations

import numpy as np
from filterpy.kalman import IMMEstimator, KalmanFilter

from sfmgnet.goals.imm import GoalDirectedModel, IMMState, predict_update

#: Asymmetric on purpose: with a symmetric M an i→j / j→i mix-up would go unnoticed.
M = np.array([[0.90, 0.07, 0.03], [0.02, 0.95, 0.03], [0.10, 0.15, 0.75]])


def test_batched_imm_matches_filterpy_on_random_tracks():
    rng = np.random.default_rng(42)
    n_tracks, n_modes, n_steps = 6, 3, 25
    R = np.diag([0.04, 0.09])
    x = np.tile(np.r_[rng.normal(0, 2, 2), rng.normal(0, 1, 2)], (n_tracks, n_modes, 1))
    x += rng.normal(0, 0.1, x.shape)
    P = np.tile(np.diag([0.5, 0.5, 1.0, 1.0]), (n_tracks, n_modes, 1, 1))
    mu = rng.dirichlet(np.ones(n_modes), n_tracks)
    ours = IMMState(x.copy(), P.copy(), mu.copy())

    references = []
    for n in range(n_tracks):
        filters = []
        for k in range(n_modes):
            kf = KalmanFilter(dim_x=4, dim_z=2, dim_u=1)
            kf.x, kf.P, kf.R = x[n, k].copy(), P[n, k].copy(), R.copy()
            kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
            filters.append(kf)
        references.append(IMMEstimator(filters, mu[n].copy(), M))

    goals = rng.normal(0, 8, (n_tracks, n_modes, 2))
    for _ in range(n_steps):
        dt = rng.uniform(0.1, 0.9, n_tracks)  # irregular steps, as from missed frames
        model = GoalDirectedModel.build(dt, tau_s=0.5, accel_std_mps2=0.7)
        F, B, Q = model.matrices()
        x_hat, _ = ours.combined()
        to_goal = goals - x_hat[:, None, :2]
        e = to_goal / np.linalg.norm(to_goal, axis=-1, keepdims=True)
        desired = 1.2 * e  # v⁰ e_k per track and mode
        control = np.einsum("nab,nkb->nka", B, desired)
        z = x_hat[:, :2] + rng.normal(0, 0.3, (n_tracks, 2))
        ours, _ = predict_update(ours, M, model, desired, z, R)
        for n, imm in enumerate(references):
            for k, kf in enumerate(imm.filters):
                kf.F, kf.Q = F[n], Q[n]
                kf.B = control[n, k][:, None]  # the mode's own control, with u = [1]
            imm.predict(u=np.array([1.0]))
            imm.update(z[n])

    for n, imm in enumerate(references):
        np.testing.assert_allclose(ours.mu[n], imm.mu, atol=1e-8, rtol=0)
        for k, kf in enumerate(imm.filters):
            np.testing.assert_allclose(ours.x[n, k], kf.x, atol=1e-8, rtol=0)
            np.testing.assert_allclose(ours.P[n, k], kf.P, atol=1e-8, rtol=0)
        x_hat, P_hat = ours.combined()
        np.testing.assert_allclose(x_hat[n], imm.x, atol=1e-8, rtol=0)
        np.testing.assert_allclose(P_hat[n], imm.P, atol=1e-8, rtol=0)
    # The modes must actually differ, or the comparison proves little.
    assert ours.mu.std(axis=1).min() > 1e-3
