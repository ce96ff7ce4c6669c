"""A batched interacting-multiple-model (IMM) filter: N tracks × K linear Kalman filters.

numpy only (the service runs it without torch). One call advances every track by one
predict + update cycle, in the order and with the equations of filterpy's ``IMMEstimator``
and ``KalmanFilter`` (likelihood floored at the smallest float), which the tests use as the
reference to 1e-8.

Transition-matrix convention (stated because filterpy's docstring and code disagree):
``M[i, j]`` is the probability that the mode is ``j`` at step t given that it was ``i`` at step
t − 1; rows sum to one. This is what filterpy's code computes (``cbar = mu @ M``); its
docstring says the opposite.

References:
    Bar-Shalom, Li & Kirubarajan (2001), Estimation with Applications to Tracking and
    Navigation, section 11.6.6 (the IMM cycle).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

#: filterpy floors a likelihood that underflows to 0 at the smallest positive normal float so
#: the mode probabilities stay defined.
LIKELIHOOD_FLOOR = sys.float_info.min


@dataclass
class IMMState:
    """State of N tracks, each with K mode-matched filters over a 4-d state [x, y, vx, vy].

    Attributes:
        x: (N, K, 4) each filter's state [m, m, m/s, m/s].
        P: (N, K, 4, 4) each filter's covariance.
        mu: (N, K) mode probabilities (rows sum to 1).
    """

    x: np.ndarray
    P: np.ndarray
    mu: np.ndarray

    def combined(self) -> tuple[np.ndarray, np.ndarray]:
        """The IMM estimate: x̂ = Σ_k μ_k x_k, P̂ = Σ_k μ_k (P_k + (x_k − x̂)(x_k − x̂)ᵀ).

        Returns:
            (x̂ (N, 4), P̂ (N, 4, 4)).
        """
        x_hat, P_hat = mix_moments(self.mu[:, None, :], self.x, self.P)
        return x_hat[:, 0], P_hat[:, 0]

    def combined_mean(self) -> np.ndarray:
        """x̂ = Σ_k μ_k x_k alone, (N, 4)."""
        return (self.mu[:, None, :] @ self.x)[:, 0]


def mix_moments(weights: np.ndarray, x: np.ndarray, P: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Moment-matched mixtures of Gaussians, several per track.

    Mixture j of track n: x̄_j = Σ_i w[n, j, i] x_i and
    P̄_j = Σ_i w[n, j, i] (P_i + (x_i − x̄_j)(x_i − x̄_j)ᵀ), computed as
    Σ_i w (P_i + x_i x_iᵀ) − x̄_j x̄_jᵀ since each row of weights sums to one.

    Args:
        weights: (N, J, K); x: (N, K, 4); P: (N, K, 4, 4).

    Returns:
        (x̄ (N, J, 4), P̄ (N, J, 4, 4)).
    """
    n, k, d = x.shape
    mean = weights @ x
    second = (P + x[..., :, None] * x[..., None, :]).reshape(n, k, d * d)
    covariance = (weights @ second).reshape(n, weights.shape[1], d, d) - (
        mean[..., :, None] * mean[..., None, :])
    return mean, covariance


def mixing(mu: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predicted mode probabilities and mixing weights.

    cbar_j = Σ_i μ_i M[i, j];  ω[i, j] = M[i, j] μ_i / cbar_j.

    Returns:
        (cbar (N, K), omega (N, K, K)).
    """
    cbar = mu @ M
    omega = M[None, :, :] * mu[:, :, None] / cbar[:, None, :]
    return cbar, omega


@dataclass(frozen=True)
class GoalDirectedModel:
    """The goal-directed motion model of N tracks over their own time steps ``dt_s`` (N,).

    v ← v + (dt/τ)(v⁰ e_k − v), then x ← x + v dt (the new velocity moves the walker), so with
    a = dt/τ (capped at 1: a gap longer than τ would overshoot the desired velocity):

        x' = x + dt(1 − a) v + dt·a·w,   v' = (1 − a) v + a·w,   w = v⁰ e_k (the control).

    In 2×2 blocks F = [[I, c I], [0, d I]] with c = dt(1 − a), d = 1 − a, and B = [dt·a I; a I].
    Process noise: a white acceleration of std σ held over each step, Q = G Gᵀ σ² per axis with
    G = [dt²/2, dt].

    Attributes:
        c, d: (N,) the F coefficients; b_pos, b_vel: (N,) the B coefficients;
        q_pp, q_pv, q_vv: (N,) position, cross and velocity process noise per axis.
    """

    c: np.ndarray
    d: np.ndarray
    b_pos: np.ndarray
    b_vel: np.ndarray
    q_pp: np.ndarray
    q_pv: np.ndarray
    q_vv: np.ndarray

    @classmethod
    def build(cls, dt_s: np.ndarray, tau_s: float, accel_std_mps2: float) -> GoalDirectedModel:
        dt = np.asarray(dt_s, dtype=np.float64)
        a = np.minimum(dt / tau_s, 1.0)
        g_pos, g_vel = dt**2 / 2, dt
        var = accel_std_mps2**2
        return cls(c=dt * (1 - a), d=1 - a, b_pos=dt * a, b_vel=a,
                   q_pp=g_pos**2 * var, q_pv=g_pos * g_vel * var, q_vv=g_vel**2 * var)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Dense (F (N, 4, 4), B (N, 4, 2), Q (N, 4, 4)), e.g. for a reference filter."""
        return self._dense_F_Q()

    def _dense_F_Q(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(self.c)
        eye2 = np.eye(2)[None]
        F = np.zeros((n, 4, 4))
        F[:, :2, :2] = eye2
        F[:, :2, 2:] = self.c[:, None, None] * eye2
        F[:, 2:, 2:] = self.d[:, None, None] * eye2
        B = np.concatenate([self.b_pos[:, None, None] * eye2, self.b_vel[:, None, None] * eye2], 1)
        Q = np.zeros((n, 4, 4))
        Q[:, :2, :2] = self.q_pp[:, None, None] * eye2
        Q[:, :2, 2:] = Q[:, 2:, :2] = self.q_pv[:, None, None] * eye2
        Q[:, 2:, 2:] = self.q_vv[:, None, None] * eye2
        return F, B, Q

    def predict(self, x: np.ndarray, P: np.ndarray, w: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """x⁻ = F x + B w, P⁻ = F P Fᵀ + Q, with the block structure written out.

        Args:
            x: (N, K, 4); P: (N, K, 4, 4); w: (N, K, 2) desired velocities v⁰ e_k [m/s].
        """
        c, d = self.c[:, None, None, None], self.d[:, None, None, None]
        x_prior = np.empty_like(x)
        x_prior[..., :2] = x[..., :2] + c[..., 0] * x[..., 2:] + self.b_pos[:, None, None] * w
        x_prior[..., 2:] = d[..., 0] * x[..., 2:] + self.b_vel[:, None, None] * w
        # With P = [[A, Bm], [Bmᵀ, C]] in 2×2 blocks:
        # F P Fᵀ = [[A + c(Bm + Bmᵀ) + c² C, d(Bm + c C)], [d(Bmᵀ + c C), d² C]]
        A, Bm, Bt, C = P[..., :2, :2], P[..., :2, 2:], P[..., 2:, :2], P[..., 2:, 2:]
        eye2 = np.eye(2)
        dC = d * C
        P_prior = np.empty_like(P)
        P_prior[..., :2, :2] = A + c * (Bm + Bt + c * C) + self.q_pp[:, None, None, None] * eye2
        P_prior[..., :2, 2:] = d * Bm + c * dC + self.q_pv[:, None, None, None] * eye2
        P_prior[..., 2:, :2] = d * Bt + c * dC + self.q_pv[:, None, None, None] * eye2
        P_prior[..., 2:, 2:] = d * dC + self.q_vv[:, None, None, None] * eye2
        return x_prior, P_prior


def predict_update(
    state: IMMState,
    M: np.ndarray,
    model: GoalDirectedModel,
    desired_velocity: np.ndarray,
    z: np.ndarray,
    R: np.ndarray,
) -> tuple[IMMState, np.ndarray]:
    """One IMM cycle for every track: mix, predict each filter, update each with ``z``.

    The measurement is the position: H = [I₂ 0].

    Args:
        state: the tracks' current state.
        M: (K, K) transition matrix, ``M[i, j]`` = P(mode j next | mode i now).
        model: the motion model over each track's time step.
        desired_velocity: (N, K, 2) the control w = v⁰ e_k of each filter [m/s].
        z: (N, 2) measured positions [m]; R: (2, 2) measurement noise [m²].

    Returns:
        (new state, likelihood (N, K) of the measurement under each filter).
    """
    cbar, omega = mixing(state.mu, M)
    # x0_j = Σ_i ω[i, j] x_i;  P0_j = Σ_i ω[i, j] (P_i + (x_i − x0_j)(x_i − x0_j)ᵀ)
    x0, P0 = mix_moments(omega.transpose(0, 2, 1), state.x, state.P)
    # x⁻ = F x0 + B w;  P⁻ = F P0 Fᵀ + Q
    x_prior, P_prior = model.predict(x0, P0, desired_velocity)

    # y = z − H x⁻;  S = H P⁻ Hᵀ + R
    innovation = z[:, None, :] - x_prior[..., :2]
    a, b = P_prior[..., 0, 0] + R[0, 0], P_prior[..., 0, 1] + R[0, 1]
    c, d = P_prior[..., 1, 0] + R[1, 0], P_prior[..., 1, 1] + R[1, 1]
    # S⁻¹ of a 2×2 in closed form: [[d, −b], [−c, a]] / (ad − bc)
    det = a * d - b * c
    S_inv = np.empty((*det.shape, 2, 2))
    S_inv[..., 0, 0], S_inv[..., 0, 1] = d / det, -b / det
    S_inv[..., 1, 0], S_inv[..., 1, 1] = -c / det, a / det
    # K = P⁻ Hᵀ S⁻¹
    gain = P_prior[..., :, :2] @ S_inv
    x_post = x_prior + (gain @ innovation[..., None])[..., 0]
    # P = (I − KH) P⁻: for the optimal gain this equals filterpy's Joseph form
    # (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ at a quarter of the products (the test checks 1e-8).
    P_post = P_prior - gain @ P_prior[..., :2, :]
    # L = N(y; 0, S)
    y0, y1 = innovation[..., 0], innovation[..., 1]
    mahalanobis_sq = (y0 * (S_inv[..., 0, 0] * y0 + S_inv[..., 0, 1] * y1)
                      + y1 * (S_inv[..., 1, 0] * y0 + S_inv[..., 1, 1] * y1))
    likelihood = np.exp(-0.5 * mahalanobis_sq) / (2 * np.pi * np.sqrt(det))
    likelihood = np.where(likelihood == 0, LIKELIHOOD_FLOOR, likelihood)
    # μ = cbar · L / Σ
    mu = cbar * likelihood
    mu = mu / mu.sum(axis=1, keepdims=True)
    return IMMState(x_post, P_post, mu), likelihood
