"""Self-play PPO's rewards: seed 001_...'s Eq. 1 exactly as written, with its sumo dense terms.

``AnnealedReward`` gives ``r_t = alpha_t * s_t + (1 - alpha_t) * R``: ``s_t`` a dense term
of the observations before and after the step (``DENSE_TERMS``, chosen with ``--dense``),
``R`` the sparse Eq. 2 outcome (win +1, loss -1, stalemate -1) and ``alpha_t`` read from the
trainer's shared schedule. ``DENSE_ARENA`` says which arena each term reads.

Why not ``agents.rewards``: that module is the DQN family's ``ShapedReward``, named and
weighted terms of a ``StepContext`` chosen with ``--reward``, and it keeps the outcome at full
weight instead of ``(1 - alpha_t)`` (its docstring says why). Its sumo terms (``sumo_push``
among them) are different functions with different signatures from the ones here; the two
reward systems share no code.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np


def sumo_dense(prev: np.ndarray, obs: np.ndarray, index: dict[str, int]) -> float:
    """Exploration reward: push the rival toward the edge, keep away from your own, close in."""
    e, r, d = index["self_edge_distance"], index["rival_edge_distance"], index["rival_distance"]
    return 2.0 * (prev[r] - obs[r]) - 2.0 * (prev[e] - obs[e]) + 0.5 * (prev[d] - obs[d])


def sumo_push(prev: np.ndarray, obs: np.ndarray, index: dict[str, int]) -> float:
    """``sumo_dense`` plus the rival's outward speed while in contact and a penalty for
    heading outward near my own edge (both per decision, small)."""
    base = sumo_dense(prev, obs, index)
    contact = obs[index["in_reach"]] > 0.5 or prev[index["in_reach"]] > 0.5
    push = 0.05 * max(0.0, float(obs[index["rival_outward_speed"]])) if contact else 0.0
    near = max(0.0, 0.3 - float(obs[index["self_edge_distance"]])) / 0.3  # 0 inside 1.5 m of the edge
    risk = 0.05 * near * max(0.0, float(obs[index["self_outward_speed"]]))
    return base + push - risk


def sumo_pin(prev: np.ndarray, obs: np.ndarray, index: dict[str, int]) -> float:
    """``sumo_push`` plus a small bonus per decision while the rival is within 1.5 m of its
    edge and I am further in (pinning it is how games against a careful rival are won)."""
    base = sumo_push(prev, obs, index)
    r, e = float(obs[index["rival_edge_distance"]]), float(obs[index["self_edge_distance"]])
    return base + (0.02 * (0.3 - r) / 0.3 if r < 0.3 and e > r else 0.0)


DENSE_TERMS: dict[str, Callable[[np.ndarray, np.ndarray, dict[str, int]], float] | None] = {
    "sumo": sumo_dense,
    "sumo_push": sumo_push,
    "sumo_pin": sumo_pin,
    "none": None,  # no dense term: the sparse Eq. 2 outcome alone, for any arena
}
DENSE_ARENA = {"sumo": "sumo", "sumo_push": "sumo", "sumo_pin": "sumo"}


class AnnealedReward(gym.Wrapper):
    """Seed 001_...'s Eq. 1 as written, ``r = alpha * dense + (1 - alpha) * R``, with R the Eq. 2
    outcome (stalemate counts -1). (``agents.rewards.ShapedReward``, for the DQN family, keeps
    the outcome at full weight instead: see its module docstring.)

    ``alpha`` is read from a shared schedule so every env anneals together. The
    sparse outcome is kept in ``info["sparse_reward"]``.
    """

    def __init__(self, env: gym.Env, dense, schedule: Callable[[], float], stalemate: float = -1.0):
        super().__init__(env)
        self.dense = dense
        self.schedule = schedule
        self.stalemate = stalemate
        self.base_env = env.unwrapped  # looked up once: ``unwrapped`` walks the wrapper chain
        self.index = self.base_env.arena_cls.features.index
        self.prev: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.prev = obs
        return obs, info

    def step(self, action):
        obs, sparse, terminated, truncated, info = self.env.step(action)
        # the match's own end: a truncation from an outer wrapper (TimeLimit) is no stalemate
        if self.base_env.arena.done and info.get("winner") is None:
            sparse = self.stalemate
        alpha = self.schedule() if self.dense else 0.0  # no dense term: the outcome at full weight from the start
        dense = self.dense(self.prev, obs, self.index) if self.dense else 0.0
        self.prev = obs
        info["sparse_reward"] = sparse
        return obs, alpha * dense + (1.0 - alpha) * sparse, terminated, truncated, info
