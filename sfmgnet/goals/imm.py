"""A batched interacting-multiple-model (IMM) filter: N tracks × K linear Kalman filters.

numpy only (the service runs it without torch). One call advances every track by one
predict + update cycle, in the order and with the equations of filterpy's ``IMMEstimator``
and ``KalmanFilter`` (likelihood floored at the smallest float), which the tests use as the
reference to 1e-8.

Layout inside a cycle: from the mixing on, every quantity is held component-major, one
contiguous (N, K) array per state entry and per entry of the covariance's upper triangle (ten,
``UPPER_ROWS/COLS``; the covariances stay exactly symmetric), and the 4×4 algebra is written
out entry by entry. numpy then runs each line over all N·K filters at once on contiguous
memory instead of over strided 2×2 and 4×4 blocks (one cycle of 1000 tracks × 9 modes:
10.3 → 7.1 ms, 4.1 ms with raised malloc thresholds; docs/benchmarks.md). The state between
cycles keeps the plain (N, K, 4) and (N, K, 4, 4) layout.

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


#: The upper triangle of a symmetric 4×4 matrix, row-major: (0,0) (0,1) (0,2) (0,3) (1,1) (1,2)
#: (1,3) (2,2) (2,3) (3,3). Component-major covariances hold these ten entries in this order.
UPPER_ROWS, UPPER_COLS = np.triu_indices(4)
_UPPER_FLAT = UPPER_ROWS * 4 + UPPER_COLS  # their positions in a row-major 4×4
_UPPER_INDEX = {(int(r), int(c)): i
                for i, (r, c) in enumerate(zip(UPPER_ROWS, UPPER_COLS, strict=True))}
#: For each entry of a row-major 4×4, its place in the upper triangle.
_UPPER_OF_ENTRY = np.array([_UPPER_INDEX[(min(r, c), max(r, c))] for r in range(4)
                            for c in range(4)])
#: The upper-triangle places of columns 0 and 1 of a symmetric 4×4 (P Hᵀ for H = [I₂ 0]).
_COLUMN0, _COLUMN1 = _UPPER_OF_ENTRY[0::4], _UPPER_OF_ENTRY[1::4]


def upper_triangle(P: np.ndarray) -> np.ndarray:
    """(..., 4, 4) symmetric → (..., 10) its upper triangle (order: ``UPPER_ROWS/COLS``)."""
    return P.reshape(*P.shape[:-2], 16)[..., _UPPER_FLAT]


def symmetric_from_upper(upper: np.ndarray) -> np.ndarray:
    """(10, ...) a component-major upper triangle → (..., 4, 4) the symmetric matrices."""
    full = upper[_UPPER_OF_ENTRY]  # (16, ...): whole rows, contiguous
    return full.transpose(*range(1, full.ndim), 0).copy().reshape(*upper.shape[1:], 4, 4)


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
        return combined_mean(self.mu, self.x)


def combined_mean(mu: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x̂ = Σ_k μ_k x_k (N, 4) of mode probabilities (N, K) and states (N, K, 4): the IMM
    estimate's mean, without the covariances."""
    return (mu[:, None, :] @ x)[:, 0]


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
    mean, covariance = _mix_moments_component_major(weights, x, P)
    return mean.transpose(1, 2, 0).copy(), symmetric_from_upper(covariance)


def _mix_moments_component_major(weights: np.ndarray, x: np.ndarray, P: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mix_moments` component-major: (x̄ (4, N, J), P̄'s upper triangle (10, N, J)).
    The means and the second moments go through one batched product."""
    x_rows = x.transpose(2, 0, 1).copy()  # (4, N, K)
    moments = np.empty((*x.shape[:-1], 14))  # per filter: x, then the upper(P + x xᵀ)
    moments[..., :4] = x
    np.add(upper_triangle(P), (x_rows[UPPER_ROWS] * x_rows[UPPER_COLS]).transpose(1, 2, 0),
           out=moments[..., 4:])
    mixed = (weights @ moments).transpose(2, 0, 1).copy()  # (14, N, J)
    mean = mixed[:4]
    return mean, mixed[4:] - mean[UPPER_ROWS] * mean[UPPER_COLS]


def mixing(mu: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predicted mode probabilities and mixing weights.

    cbar_j = Σ_i μ_i M[i, j];  ω[i, j] = M[i, j] μ_i / cbar_j.

    Returns:
        (cbar (N, K), omega (N, K, K)).
    """
    cbar = mu @ M
    omega = M[None, :, :] * mu[:, :, None] * (1 / cbar)[:, None, :]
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
        """x⁻ = F x + B w, P⁻ = F P Fᵀ + Q, component-major with the blocks written out.

        With P = [[A, Bm], [Bmᵀ, C]] in 2×2 blocks,
        F P Fᵀ = [[A + c(Bm + Bmᵀ) + c² C, d(Bm + c C)], [d(Bmᵀ + c C), d² C]].

        Args:
            x: (4, N, K) [x, y, vx, vy]; P: (10, N, K) the covariances' upper triangles
                (``UPPER_ROWS/COLS``); w: (2, N, K) desired velocities v⁰ e_k [m/s].

        Returns:
            (x⁻ (4, N, K), P⁻ (10, N, K)).
        """
        c, d = self.c[:, None], self.d[:, None]
        b_pos, b_vel = self.b_pos[:, None], self.b_vel[:, None]
        q_pp, q_pv, q_vv = self.q_pp[:, None], self.q_pv[:, None], self.q_vv[:, None]
        px, py, vx, vy = x
        x_prior = np.array([px + c * vx + b_pos * w[0], py + c * vy + b_pos * w[1],
                            d * vx + b_vel * w[0], d * vy + b_vel * w[1]])
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = P
        cc, cd, dd = c * c, c * d, d * d
        P_prior = np.array([
            p00 + 2 * c * p02 + cc * p22 + q_pp,  # A
            p01 + c * (p03 + p12) + cc * p23,
            d * p02 + cd * p22 + q_pv,  # Bm
            d * p03 + cd * p23,
            p11 + 2 * c * p13 + cc * p33 + q_pp,  # A
            d * p12 + cd * p23,  # Bm
            d * p13 + cd * p33 + q_pv,
            dd * p22 + q_vv,  # C
            dd * p23,
            dd * p33 + q_vv,
        ])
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
    # (component-major from here on: (4, N, K) and (10, N, K))
    x0, P0 = _mix_moments_component_major(omega.transpose(0, 2, 1), state.x, state.P)
    # x⁻ = F x0 + B w;  P⁻ = F P0 Fᵀ + Q
    x_prior, P_prior = model.predict(x0, P0, desired_velocity.transpose(2, 0, 1))

    # y = z − H x⁻;  S = H P⁻ Hᵀ + R
    y0, y1 = z[:, 0, None] - x_prior[0], z[:, 1, None] - x_prior[1]
    # P⁻ Hᵀ: the first two columns of P⁻, (4, N, K) each; H P⁻ Hᵀ their first two rows
    column0, column1 = P_prior[_COLUMN0], P_prior[_COLUMN1]
    s00, s01 = column0[0] + R[0, 0], column1[0] + R[0, 1]
    s10, s11 = column0[1] + R[1, 0], column1[1] + R[1, 1]
    # S⁻¹ of a 2×2 in closed form: [[s11, −s01], [−s10, s00]] / det
    det = s00 * s11 - s01 * s10
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    # K = P⁻ Hᵀ S⁻¹
    gain0, gain1 = column0 * i00 + column1 * i10, column0 * i01 + column1 * i11
    x_post = x_prior + gain0 * y0 + gain1 * y1
    # P = (I − KH) P⁻: for the optimal gain this equals filterpy's Joseph form
    # (I − KH) P⁻ (I − KH)ᵀ + K R Kᵀ at a quarter of the products (the test checks 1e-8).
    # Entry (r, c): P⁻[r, c] − K[r, 0] P⁻[0, c] − K[r, 1] P⁻[1, c], and P⁻[i, c] = P⁻[c, i].
    P_post = (P_prior - gain0[UPPER_ROWS] * column0[UPPER_COLS]
              - gain1[UPPER_ROWS] * column1[UPPER_COLS])
    # L = N(y; 0, S)
    mahalanobis_sq = y0 * (i00 * y0 + i01 * y1) + y1 * (i10 * y0 + i11 * y1)
    likelihood = np.exp(-0.5 * mahalanobis_sq) / (2 * np.pi * np.sqrt(det))
    likelihood = np.where(likelihood == 0, LIKELIHOOD_FLOOR, likelihood)
    # μ = cbar · L / Σ
    mu = cbar * likelihood
    mu = mu / mu.sum(axis=1, keepdims=True)
    x_out = x_post.transpose(1, 2, 0).copy()
    return IMMState(x_out, symmetric_from_upper(P_post), mu), likelihood
