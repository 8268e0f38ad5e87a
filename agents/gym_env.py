"""Gymnasium face: one seat of an arena, with the opponent policy inside.

Registered as ``playground/Tank-v0``, ``playground/Sumo-v0``, ``playground/Soccer-v0``
and ``playground/Shooter-v0`` when ``envs`` is imported::

    env = gymnasium.make("playground/Tank-v0", opponent="heuristic:3")

Arguments
    opponent: a policy spec (``random``, ``heuristic:3``, ...) or a Policy object.
    seat: which seat the learner plays (0 or 1); observations are egocentric either way.
    action_mode: ``"discrete"`` (action table index) or ``"continuous"`` (controller vector).
    decision_interval: physics steps per env step (action repeat), default 2.
    time_limit: seconds of play per episode (arena default when None).

Rewards are the sparse outcome (+1 win, -1 loss, 0 otherwise); shaping lives in
wrappers so evaluation always counts the real result. Every end of a match
terminates, a draw on time included: the clock is observed as ``time_left``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from agents.policy import Policy
from agents.specs import make_policy
from envs.arena import DECISION_INTERVAL
from envs.parallel import action_space_for, observation_space_for, to_controls
from envs.registry import arena_class


class SingleSeatEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        arena: str = "tank",
        opponent: str | Policy = "random",
        seat: int = 0,
        action_mode: str = "discrete",
        decision_interval: int = DECISION_INTERVAL,
        time_limit: float | None = None,
    ):
        self.arena_name = arena
        self.arena_cls = arena_class(arena)
        self.arena = self.arena_cls(time_limit=time_limit)
        if seat not in (0, 1):
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        self.seat = seat
        self.opponent = self._resolve(opponent)
        self.action_mode = action_mode
        self.action_space = action_space_for(self.arena_cls, action_mode)
        self.observation_space = observation_space_for(self.arena_cls)
        if int(decision_interval) < 1:
            raise ValueError(f"decision_interval must be >= 1, got {decision_interval!r}")
        self.decision_interval = int(decision_interval)

    def _resolve(self, opponent: str | Policy) -> Policy:
        if isinstance(opponent, str):
            return make_policy(opponent, self.arena_name)
        if not isinstance(opponent, Policy):
            raise TypeError(f"opponent must be a policy spec string or a Policy, got {opponent!r}")
        return opponent

    def set_opponent(self, opponent: str | Policy) -> None:
        """Swap the opponent. It acts from the next step; call reset() to reseed it too."""
        self.opponent = self._resolve(opponent)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        arena_seed = int(self.np_random.integers(2**31))
        self.arena.reset(arena_seed)
        self.opponent.reset(int(self.np_random.integers(2**31)))
        return self.arena.observe(self.seat), {}

    def step(self, action):
        mine = to_controls(self.arena_cls, action, self.action_mode, "action")
        theirs = np.asarray(self.opponent.act(self.arena.observe(1 - self.seat)), np.float32)
        c0, c1 = (mine, theirs) if self.seat == 0 else (theirs, mine)
        events = []
        a = self.arena
        for _ in range(self.decision_interval):
            events.extend(a.step_trusted(c0, c1))
            if a.done:
                break
        reward = 0.0
        terminated = truncated = False
        info: dict = {"events": [(e.kind, e.seat) for e in events]}
        if a.done:
            if a.winner is not None:
                reward = 1.0 if a.winner == self.seat else -1.0
            terminated = True  # the clock is part of the game: a draw on time terminates too
            info.update(winner=a.winner, end_cause=a.end_cause)
        return a.observe(self.seat), reward, terminated, truncated, info
