"""PettingZoo face: both seats of an arena as a ``ParallelEnv``.

Agents are ``player_0`` (seat 0) and ``player_1`` (seat 1). Each env step repeats
the given actions for ``decision_interval`` physics steps. Actions are indices
into the arena's action table (``action_mode="discrete"``, the default) or raw
controller vectors (``"continuous"``). Rewards are the sparse outcome: +1 to the
winner and -1 to the loser when the match is decided, 0 otherwise. Every end of a
match terminates (the clock is part of the game and observed as ``time_left``). Infos carry
the step's events and the outcome.

Seeding: ``reset(seed=s)`` starts the arena with ``Arena.reset(s)``, the very match
``agents.play.play_game(..., seed=s)`` and ``playground match`` / ``eval`` play on seed
``s`` (and the Gymnasium face's ``reset(seed=s)``); ``reset()`` without a seed draws a
fresh arena seed from OS entropy.

Nothing renders here (``render_mode`` must be None): matches are drawn by the web UI.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from envs.arena import DECISION_INTERVAL, Arena
from envs.controls import ControlError
from envs.registry import arena_class

AGENTS = ("player_0", "player_1")


def action_space_for(arena_cls: type[Arena], action_mode: str) -> spaces.Space:
    if action_mode == "discrete":
        return spaces.Discrete(len(arena_cls.actions))
    if action_mode == "continuous":
        c = arena_cls.controller
        return spaces.Box(c.low, c.high, dtype=np.float32)
    raise ValueError(f"action_mode must be 'discrete' or 'continuous', got {action_mode!r}")


def check_render_mode(render_mode) -> None:
    """Only ``None``: the arenas hand numbers to the web UI's scene and draw nothing here."""
    if render_mode is not None:
        raise ValueError(
            f"render_mode={render_mode!r} is not supported: the arenas render only in the web UI "
            f"(`playground` to play or spectate, `playground demos replay ID` for a recorded round); "
            f"pass render_mode=None"
        )


def observation_space_for(arena_cls: type[Arena]) -> spaces.Box:
    f = arena_cls.features
    return spaces.Box(f.low, f.high, dtype=np.float32)


def to_controls(arena_cls: type[Arena], action, action_mode: str, who: str) -> np.ndarray:
    """An env action (index or vector) as validated controller values."""
    if action_mode == "discrete":
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
            if not (isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)):
                raise ControlError(
                    f"{who}: expected an integer action index 0..{len(arena_cls.actions) - 1}, got {action!r}"
                )
        return arena_cls.actions.controls(int(action))
    return arena_cls.controller.validate(action, who)


class ArenaParallelEnv(ParallelEnv):
    metadata = {"name": "playground_arena_v0", "render_modes": []}

    def __init__(
        self,
        arena: str = "tank",
        action_mode: str = "discrete",
        decision_interval: int = DECISION_INTERVAL,
        time_limit: float | None = None,
        render_mode: str | None = None,
    ):
        check_render_mode(render_mode)
        self.render_mode = None
        self.arena_cls = arena_class(arena)
        self.arena: Arena = self.arena_cls(time_limit=time_limit)
        self.action_mode = action_mode
        # one space object per agent: seeding one agent's sampler must not reseed the other's
        self._action_spaces = {a: action_space_for(self.arena_cls, action_mode) for a in AGENTS}
        self._observation_spaces = {a: observation_space_for(self.arena_cls) for a in AGENTS}
        if int(decision_interval) < 1:
            raise ValueError(f"decision_interval must be >= 1, got {decision_interval!r}")
        self.decision_interval = int(decision_interval)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self.metadata = {"name": f"playground_{arena}_v0", "render_modes": []}

    # plain per-instance dicts, not lru_cache: a cache on the method would keep every env alive
    def observation_space(self, agent: str) -> spaces.Space:
        return self._space(self._observation_spaces, agent)

    def action_space(self, agent: str) -> spaces.Space:
        return self._space(self._action_spaces, agent)

    @staticmethod
    def _space(by_agent: dict, agent: str) -> spaces.Space:
        try:
            return by_agent[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; agents are {list(AGENTS)}") from None

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.arena.reset(seed)
        self.agents = list(AGENTS)
        obs = {a: self.arena.observe(i) for i, a in enumerate(AGENTS)}
        return obs, {a: {} for a in AGENTS}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset()")
        missing = [a for a in AGENTS if a not in actions]
        extra = [a for a in actions if a not in AGENTS]
        if missing or extra:
            raise ValueError(f"actions must have exactly {list(AGENTS)}; missing {missing}, unknown {extra}")
        c0 = to_controls(self.arena_cls, actions["player_0"], self.action_mode, "player_0")
        c1 = to_controls(self.arena_cls, actions["player_1"], self.action_mode, "player_1")
        events = []
        for _ in range(self.decision_interval):
            events.extend(self.arena.step_trusted(c0, c1))
            if self.arena.done:
                break
        a = self.arena
        rewards = {ag: 0.0 for ag in AGENTS}
        terminated = {ag: False for ag in AGENTS}
        truncated = {ag: False for ag in AGENTS}
        if a.done:
            if a.winner is not None:
                rewards[AGENTS[a.winner]] = 1.0
                rewards[AGENTS[1 - a.winner]] = -1.0
            # the match clock is part of the game (time_left is observed), so every end,
            # a draw on time included, terminates; nothing here truncates
            for ag in AGENTS:
                terminated[ag] = True
        obs = {ag: a.observe(i) for i, ag in enumerate(AGENTS)}
        info = {"events": [(e.kind, e.seat) for e in events]}
        if a.done:
            info.update(winner=a.winner, end_cause=a.end_cause)
        infos = {ag: dict(info) for ag in AGENTS}
        if a.done:
            self.agents = []
        return obs, rewards, terminated, truncated, infos


def parallel_env(arena: str = "tank", **kwargs) -> ArenaParallelEnv:
    return ArenaParallelEnv(arena, **kwargs)
