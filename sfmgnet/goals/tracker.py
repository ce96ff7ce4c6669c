"""GoalTracker: a stateful, batched IMM goal estimate for many tracks at once.

Each track has K CTRV goal hypotheses (plus the scene's destinations, if any) and one
goal-directed Kalman filter per hypothesis; an IMM mixes them. ``update`` feeds the positions
of one timestamp (tracks may skip timestamps: each uses its own time since it was last seen);
``estimate`` reads the goal, the desired direction e_α and the mode probabilities. The whole
state converts to plain arrays and JSON-safe values and back (no pickle), so a service can
keep it in any store.

Hypothesis regeneration: after each update, a track's CTRV hypotheses are drawn anew from its
current estimate when its heading points more than ``regenerate_angle_rad`` away from the
direction to every one of them (it turned away from all of them); the filters then restart
from the combined estimate with uniform mode probabilities. When instead the most probable
one is closer than ``regenerate_distance_fraction`` of the look-ahead (the walker has nearly
reached it), every CTRV hypothesis is pushed back out to the look-ahead along its current
direction, keeping the filters and the mode probabilities.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sfmgnet.config import GoalConfig
from sfmgnet.goals.estimate import GoalEstimate
from sfmgnet.goals.hypotheses import ctrv_endpoints, turn_angles
from sfmgnet.goals.imm import GoalDirectedModel, IMMState, combined_mean, predict_update

STATE_VERSION = 1


def _norm(vec: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (np.linalg.norm's sum of squares, without its
    per-call overhead: the tracker calls it on tiny arrays at every snapshot)."""
    return np.sqrt((vec * vec).sum(axis=-1))


def _unit(vec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = _norm(vec)
    # Floor: a zero vector stays zero instead of NaN.
    return vec / np.maximum(norm, 1e-12)[..., None], norm


class GoalTracker:
    """Many tracks' IMM goal estimates; see the module docstring.

    Args:
        config: estimator parameters.
        destinations: (D, 2) exits of the scene [m], added to every track's hypotheses.
    """

    def __init__(self, config: GoalConfig | None = None,
                 destinations: np.ndarray | Sequence[Sequence[float]] | None = None) -> None:
        self.config = config or GoalConfig()
        self.destinations = self._check_destinations(destinations)
        self.turns_rad = turn_angles(self.config.n_hypotheses, self.config.max_turn_rad)
        n_modes = self.n_modes
        stay = self.config.stay_probability
        off = (1 - stay) / (n_modes - 1) if n_modes > 1 else 0.0
        # M[i, j] = P(mode j next | mode i now): sticky, rows sum to 1.
        self.transition = np.full((n_modes, n_modes), off) + np.eye(n_modes) * (
            (stay - off) if n_modes > 1 else 1.0)
        self.R = np.eye(2) * self.config.position_std_m**2
        self.ids: list[str] = []
        self._row: dict[str, int] = {}
        self.x = np.zeros((0, n_modes, 4))
        self.P = np.zeros((0, n_modes, 4, 4))
        self.mu = np.zeros((0, n_modes))
        self.hypotheses = np.zeros((0, n_modes, 2))
        self.last_time = np.zeros(0)
        self.last_position = np.zeros((0, 2))
        self.n_updates = np.zeros(0, np.int64)
        self.last_timestamp: float | None = None

    @staticmethod
    def _check_destinations(destinations: Any) -> np.ndarray:
        if destinations is None:
            return np.zeros((0, 2))
        array = np.asarray(destinations, dtype=np.float64)
        if array.size == 0:
            return np.zeros((0, 2))
        if array.ndim != 2 or array.shape[1] != 2:
            raise ValueError(f"destinations must have shape (D, 2), got {array.shape}")
        if not np.isfinite(array).all():
            raise ValueError("destinations must be finite")
        return array

    @property
    def n_modes(self) -> int:
        return self.config.n_hypotheses + len(self.destinations)

    def __len__(self) -> int:
        return len(self.ids)

    def __contains__(self, track_id: object) -> bool:
        return str(track_id) in self._row

    # ------------------------------------------------------------------ updating
    def update(self, ids: Sequence[object], positions: np.ndarray | Sequence[Sequence[float]],
               timestamp: float,
               accelerations: np.ndarray | Sequence[Sequence[float]] | None = None,
               forget: bool = True) -> None:
        """Feed the positions [m] of ``ids`` observed at ``timestamp`` [s].

        ``accelerations`` (n, 2) [m/s²], optional: known non-goal accelerations (the social
        forces of obstacles, neighbours and group) that acted on each track since it was last
        seen. They enter every mode's prediction, so the modes compete on the goal alone:
        v' = v + a (v⁰ e_k − v) + dt f, i.e. the control becomes v⁰ e_k + (dt / a) f.

        New ids start tracks; known ids advance by their own time since last seen; tracks unseen
        for more than ``forget_after_s`` are dropped afterwards (unless ``forget`` is False:
        the caller then drops them with :meth:`forget`, e.g. only those of one scene when one
        tracker holds the tracks of several).

        Raises:
            ValueError: on duplicate ids, a shape mismatch, non-finite values, or a timestamp
                not after the previous one. Nothing is changed then.
        """
        keys, z, found = self._observations(ids, positions)
        if not np.isfinite(timestamp):
            raise ValueError("timestamp must be finite")
        f = np.zeros_like(z) if accelerations is None else np.asarray(
            accelerations, dtype=np.float64).reshape(-1, 2)
        if f.shape != z.shape or not np.isfinite(f).all():
            raise ValueError(f"accelerations must be finite with shape {z.shape}, got {f.shape}")
        if self.last_timestamp is not None and not timestamp > self.last_timestamp:
            raise ValueError(f"timestamp {timestamp} is not after the previous update's "
                             f"{self.last_timestamp}")
        known = found >= 0
        self._advance(found[known], z[known], f[known], timestamp)
        self._add_tracks(list(itertools.compress(keys, ~known)), z[~known], timestamp)
        self.last_timestamp = float(timestamp)
        if forget:
            self.forget(timestamp)

    def update_each_at(self, ids: Sequence[object],
                       positions: np.ndarray | Sequence[Sequence[float]],
                       times_s: np.ndarray | Sequence[float]) -> None:
        """Feed one observation of each of ``ids``, each at its own time ``times_s`` [s], in
        one call: each track advances exactly as :meth:`update` at that time would advance it
        (tracks do not interact). Nothing is forgotten and no order across tracks is kept, so
        :meth:`update` may not follow on this tracker (service/core/stateless_goals.py).

        Raises:
            ValueError: as :meth:`update`, or a time not after its track's previous one.
        """
        keys, z, found = self._observations(ids, positions)
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        if times.shape != (len(keys),) or not np.isfinite(times).all():
            raise ValueError(f"times must be finite with shape ({len(keys)},)")
        known = found >= 0
        if not (times[known] > self.last_time[found[known]]).all():
            raise ValueError("a time is not after its track's previous one")
        self._advance(found[known], z[known], np.zeros_like(z[known]), times[known])
        self._add_tracks(list(itertools.compress(keys, ~known)), z[~known], times[~known])

    def _observations(self, ids: Sequence[object],
                      positions: np.ndarray | Sequence[Sequence[float]]
                      ) -> tuple[list[str], np.ndarray, np.ndarray]:
        """(keys, positions (n, 2), each key's row or −1 if new).

        Raises:
            ValueError: a shape mismatch, duplicate ids or non-finite positions."""
        keys = list(map(str, ids))
        z = np.asarray(positions, dtype=np.float64).reshape(-1, 2) if keys else np.zeros((0, 2))
        if z.shape != (len(keys), 2):
            raise ValueError(f"positions must have shape ({len(keys)}, 2), got {z.shape}")
        if len(set(keys)) != len(keys):
            raise ValueError("ids must be unique within one update")
        if not np.isfinite(z).all():
            raise ValueError("positions must be finite")
        # map keeps the 1000-track loop in C.
        return keys, z, np.array(list(map(self._row.get, keys, itertools.repeat(-1))),
                                 dtype=np.int64)

    def _add_tracks(self, keys: list[str], z: np.ndarray,
                    timestamp: float | np.ndarray) -> None:
        if not keys:
            return
        n, n_modes = len(keys), self.n_modes
        start = len(self.ids)
        self.ids.extend(keys)
        self._row.update({k: start + i for i, k in enumerate(keys)})
        self.x = np.concatenate([self.x, np.zeros((n, n_modes, 4))])
        self.x[start:, :, :2] = z[:, None, :]
        self.P = np.concatenate([self.P, np.tile(self._initial_covariance(), (n, n_modes, 1, 1))])
        self.mu = np.concatenate([self.mu, np.full((n, n_modes), 1.0 / n_modes)])
        self.hypotheses = np.concatenate(
            [self.hypotheses, np.repeat(z[:, None, :], n_modes, axis=1)])
        self.last_time = np.concatenate(
            [self.last_time, np.broadcast_to(np.asarray(timestamp, dtype=np.float64), (n,))])
        self.last_position = np.concatenate([self.last_position, z])
        self.n_updates = np.concatenate([self.n_updates, np.ones(n, np.int64)])

    def _initial_covariance(self) -> np.ndarray:
        cfg = self.config
        return np.diag([cfg.position_std_m**2] * 2 + [cfg.initial_speed_std_mps**2] * 2)

    def _advance(self, rows: np.ndarray, z: np.ndarray, f: np.ndarray,
                 timestamp: float | np.ndarray) -> None:
        """Advance ``rows`` to their observations ``z`` at ``timestamp`` (one for all, or (n,)
        one each) [s]."""
        if len(rows) == 0:
            return
        dt = timestamp - self.last_time[rows]
        second = self.n_updates[rows] == 1
        if second.any():
            # Second sighting: the velocity from two positions starts the filters.
            r = rows[second]
            velocity = (z[second] - self.last_position[r]) / dt[second, None]
            self.x[r] = np.concatenate([z[second], velocity], axis=1)[:, None, :]
            self.P[r] = self._initial_covariance()
            self.mu[r] = 1.0 / self.n_modes
            self._regenerate(r, z[second], velocity)
        later = ~second
        if later.any():
            r = rows[later]
            self._filter(r, z[later], f[later], dt[later])
        self.last_time[rows] = timestamp
        self.last_position[rows] = z
        self.n_updates[rows] += 1

    def _filter(self, rows: np.ndarray, z: np.ndarray, f: np.ndarray, dt: np.ndarray) -> None:
        cfg = self.config
        state = IMMState(self.x[rows], self.P[rows], self.mu[rows])
        x_hat = state.combined_mean()
        model = GoalDirectedModel.build(dt, cfg.tau_s, cfg.accel_std_mps2)
        # Control of mode k: w_k = v⁰ e_k, e_k from the current estimate towards hypothesis k,
        # v⁰ the current estimated speed.
        e, _ = _unit(self.hypotheses[rows] - x_hat[:, None, :2])
        speed = _norm(x_hat[:, 2:])
        # The known acceleration f adds dt f to v' and dt² f to x': as a control, (dt / a) f.
        social = (dt / model.b_vel)[:, None] * f
        control = speed[:, None, None] * e + social[:, None, :]
        state, _ = predict_update(state, self.transition, model, control, z, self.R)
        self.x[rows], self.P[rows], self.mu[rows] = state.x, state.P, state.mu
        self._maybe_regenerate(rows)

    def _regenerate(self, rows: np.ndarray, position: np.ndarray, velocity: np.ndarray) -> None:
        heading = np.arctan2(velocity[:, 1], velocity[:, 0])
        ctrv = ctrv_endpoints(position, heading, self.turns_rad, self.config.look_ahead_m)
        self.hypotheses[rows, : self.config.n_hypotheses] = ctrv
        self.hypotheses[rows, self.config.n_hypotheses:] = self.destinations[None]

    def _maybe_regenerate(self, rows: np.ndarray) -> None:
        cfg = self.config
        x_hat = combined_mean(self.mu[rows], self.x[rows])
        heading, speed = _unit(x_hat[:, 2:])
        to_ctrv = self.hypotheses[rows, : cfg.n_hypotheses] - x_hat[:, None, :2]
        direction, distance = _unit(to_ctrv)
        cos_best = np.einsum("nkd,nd->nk", direction, heading).max(axis=1)
        turned_away = cos_best < np.cos(cfg.regenerate_angle_rad)
        # "Reached" looks at the most probable CTRV hypothesis: the sharpest turns end close to
        # a straight path, and passing them is no reason to start again.
        likeliest = self.mu[rows, : cfg.n_hypotheses].argmax(axis=1)
        reached = (distance[np.arange(len(rows)), likeliest]
                   < cfg.regenerate_distance_fraction * cfg.look_ahead_m)
        moving = speed >= cfg.min_speed_mps
        renew = turned_away & moving
        extend = reached & moving & ~renew
        if extend.any():
            # Push every CTRV hypothesis out to the look-ahead again along its current
            # direction: the goal directions, the filters and μ all stay as they are.
            r = rows[extend]
            self.hypotheses[r, : cfg.n_hypotheses] = (
                x_hat[extend, None, :2] + cfg.look_ahead_m * direction[extend])
        if not renew.any():
            return
        r = rows[renew]
        _, P_hat = IMMState(self.x[r], self.P[r], self.mu[r]).combined()
        self.x[r] = x_hat[renew][:, None, :]
        self.P[r] = P_hat[:, None, :, :]
        self.mu[r] = 1.0 / self.n_modes
        self._regenerate(r, x_hat[renew, :2], x_hat[renew, 2:])

    def forget(self, now: float, among: Sequence[object] | None = None,
               after_s: float | None = None) -> list[str]:
        """Drop tracks unseen for more than ``after_s`` (default ``forget_after_s``) before
        ``now``, only those of ``among`` if given; returns them."""
        after_s = self.config.forget_after_s if after_s is None else after_s
        stale = now - self.last_time > after_s
        if not stale.any():
            return []
        if among is not None:
            chosen = np.zeros(len(self.ids), dtype=bool)
            chosen[[self._row[k] for k in map(str, among) if k in self._row]] = True
            stale &= chosen
        if not stale.any():
            return []
        dropped = [k for k, s in zip(self.ids, stale, strict=True) if s]
        self._keep(~stale)
        return dropped

    def remove(self, ids: Sequence[object]) -> None:
        """Forget the given tracks now (unknown ids are ignored)."""
        drop = {str(i) for i in ids}
        self._keep(np.array([k not in drop for k in self.ids], dtype=bool))

    def _keep(self, keep: np.ndarray) -> None:
        self.ids = [k for k, kept in zip(self.ids, keep, strict=True) if kept]
        self._row = {k: i for i, k in enumerate(self.ids)}
        for name in ("x", "P", "mu", "hypotheses", "last_time", "last_position", "n_updates"):
            setattr(self, name, getattr(self, name)[keep])

    # ------------------------------------------------------------------ reading
    def estimate(self, ids: Sequence[object]) -> GoalEstimate:
        """Goal estimates of ``ids``.

        Raises:
            KeyError: an id that is not tracked.
        """
        keys = [str(i) for i in ids]
        if missing := [k for k in keys if k not in self._row]:
            raise KeyError(f"not tracked: {', '.join(missing)}")
        rows = np.array([self._row[k] for k in keys], dtype=np.int64)
        x_hat = combined_mean(self.mu[rows], self.x[rows])
        hypotheses = self.hypotheses[rows]
        mu = self.mu[rows]
        ready = self.n_updates[rows] >= 2
        e_k, _ = _unit(hypotheses - x_hat[:, None, :2])
        direction, _ = _unit(np.einsum("nk,nkd->nd", mu, e_k))
        best = mu.argmax(axis=1) if len(rows) else np.zeros(0, np.int64)
        return GoalEstimate(
            ready=ready,
            position=x_hat[:, :2],
            velocity=np.where(ready[:, None], x_hat[:, 2:], 0.0),
            goal_mixture=np.einsum("nk,nkd->nd", mu, hypotheses),
            goal_most_likely=hypotheses[np.arange(len(rows)), best],
            direction=np.where(ready[:, None], direction, 0.0),
            probability=mu[np.arange(len(rows)), best],
            mode_probabilities=mu,
            hypotheses=hypotheses,
        )

    # ------------------------------------------------------------------ state
    def to_state(self) -> dict[str, Any]:
        """The whole state as numpy arrays and JSON-safe values (see :func:`state_to_json`)."""
        return {
            "version": STATE_VERSION,
            "config": self.config.to_dict(),
            "destinations": self.destinations.copy(),
            "ids": list(self.ids),
            "x": self.x.copy(),
            "P": self.P.copy(),
            "mu": self.mu.copy(),
            "hypotheses": self.hypotheses.copy(),
            "last_time": self.last_time.copy(),
            "last_position": self.last_position.copy(),
            "n_updates": self.n_updates.copy(),
            "last_timestamp": self.last_timestamp,
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> GoalTracker:
        """Rebuild a tracker from :meth:`to_state` output (arrays or nested lists).

        Raises:
            ValueError: wrong version or inconsistent shapes.
        """
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"goal tracker state version {state.get('version')!r}, expected "
                             f"{STATE_VERSION}")
        tracker = cls(GoalConfig(**state["config"]), state["destinations"])
        n, n_modes = len(state["ids"]), tracker.n_modes
        shapes = {"x": (n, n_modes, 4), "P": (n, n_modes, 4, 4), "mu": (n, n_modes),
                  "hypotheses": (n, n_modes, 2), "last_time": (n,), "last_position": (n, 2),
                  "n_updates": (n,)}
        for name, shape in shapes.items():
            dtype = np.int64 if name == "n_updates" else np.float64
            array = np.asarray(state[name], dtype=dtype)
            if n == 0 and array.size == 0:  # JSON turns empty arrays into [] of any shape
                array = array.reshape(shape)
            if array.shape != shape:
                raise ValueError(f"goal tracker state: {name} has shape {array.shape}, "
                                 f"expected {shape}")
            setattr(tracker, name, array.copy())
        tracker.ids = [str(i) for i in state["ids"]]
        tracker._row = {k: i for i, k in enumerate(tracker.ids)}
        last = state["last_timestamp"]
        tracker.last_timestamp = None if last is None else float(last)
        return tracker


def state_to_json(state: Mapping[str, Any]) -> dict[str, Any]:
    """A :meth:`GoalTracker.to_state` dict with its arrays as nested lists (json.dumps-able;
    float64 values round-trip exactly through JSON's repr)."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in state.items()}
