"""PettingZoo face: both seats of an arena as a ``ParallelEnv``.

Agents are ``player_0`` (seat 0) and ``player_1`` (seat 1). Each env step repeats
the given actions for ``decision_interval`` physics steps. Actions are indices
into the arena's action table (``action_mode="discrete"``, the default) or raw
controller vectors (``"continuous"``). Rewards are the sparse outcome: +1 to the
winner and -1 to the loser when the match is decided, 0 otherwise. Every end of a
match terminates (the clock is part of the game and observed as ``time_left``). Infos carry
the step's events and the outcome, the same for both agents: ``events``, ``(kind, seat)``
pairs with the absolute seat the arena credits (a sumo ``ring_out`` names the seat that
stayed in, a tank ``hit`` the shooter; -1 for an event of neither seat, a ``timeout``), and at the end ``winner`` (a seat or None) and
``end_cause``.

Seeding: ``reset(seed=s)`` starts the arena with ``Arena.reset(s)``, the very match
``agents.play.play_game(..., seed=s)`` and ``playground match`` / ``eval`` play on seed
``s`` (and the Gymnasium face's ``reset(seed=s)``). A ``reset()`` without a seed takes the
next arena seed from a generator that the last seeded reset started (OS entropy before any),
so a run seeded once is reproducible, as in Gymnasium.

``action_mode`` may also be a dict per agent, e.g. ``{"player_0": "discrete", "player_1":
"continuous"}``: a table-index learner against one of the project's bots, which return
controller vectors.

``render_mode="rgb_array"``: ``render()`` returns a top-down picture of the match
(``envs.drawing``); the web UI draws it in 3-D.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from envs.arena import DECISION_INTERVAL, PHYSICS_DT, Arena
from envs.controls import ControlError
from envs.registry import arena_class

AGENTS = ("player_0", "player_1")
RENDER_MODES = ("rgb_array",)
ACTION_MODES = ("discrete", "continuous")


def action_space_for(arena_cls: type[Arena], action_mode: str) -> spaces.Space:
    if action_mode == "discrete":
        return spaces.Discrete(len(arena_cls.actions))
    if action_mode == "continuous":
        c = arena_cls.controller
        return spaces.Box(c.low, c.high, dtype=np.float32)
    raise ValueError(f"action_mode must be 'discrete' or 'continuous', got {action_mode!r}")


def check_render_mode(render_mode) -> None:
    """``None`` or ``"rgb_array"`` (a top-down picture); the 3-D view is the web UI's."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(
            f"render_mode={render_mode!r} is not supported: use None or 'rgb_array' (a top-down picture "
            f"from render()); the arenas' 3-D view is the web UI's (`playground` to play or spectate, "
            f"`playground demos replay ID` for a recorded round)"
        )


def render_metadata(decision_interval: int) -> dict:
    """The faces' ``metadata`` entries for rendering: one picture per env step."""
    return {"render_modes": list(RENDER_MODES), "render_fps": round(1.0 / (PHYSICS_DT * decision_interval))}


def render_picture(env, arena: Arena):
    """What ``render()`` returns: the picture in ``rgb_array`` mode, else None (with Gymnasium's warning)."""
    if env.render_mode is None:
        from gymnasium import logger

        logger.warn("render() was called with render_mode=None; make the env with render_mode='rgb_array'")
        return None
    from envs.drawing import draw

    return draw(arena)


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
    metadata = {"name": "playground_arena_v0", "render_modes": list(RENDER_MODES)}

    def __init__(
        self,
        arena: str = "tank",
        action_mode: str | dict[str, str] = "discrete",
        decision_interval: int = DECISION_INTERVAL,
        time_limit: float | None = None,
        render_mode: str | None = None,
    ):
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.arena_cls = arena_class(arena)
        self.arena: Arena = self.arena_cls(time_limit=time_limit)
        self.action_mode = action_mode
        self._modes = _modes_by_agent(action_mode)
        # one space object per agent: seeding one agent's sampler must not reseed the other's
        self._action_spaces = {a: action_space_for(self.arena_cls, self._modes[a]) for a in AGENTS}
        self._observation_spaces = {a: observation_space_for(self.arena_cls) for a in AGENTS}
        if int(decision_interval) < 1:
            raise ValueError(f"decision_interval must be >= 1, got {decision_interval!r}")
        self.decision_interval = int(decision_interval)
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._seeds: np.random.Generator | None = None  # the unseeded resets' arena seeds
        self.metadata = {"name": f"playground_{arena}_v0", **render_metadata(self.decision_interval)}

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
        if seed is not None:
            self._seeds = np.random.default_rng(int(seed))
        elif self._seeds is None:
            self._seeds = np.random.default_rng()
        self.arena.reset(int(seed) if seed is not None else int(self._seeds.integers(2**31)))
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
        c0 = to_controls(self.arena_cls, actions["player_0"], self._modes["player_0"], "player_0")
        c1 = to_controls(self.arena_cls, actions["player_1"], self._modes["player_1"], "player_1")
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


    def render(self):
        return render_picture(self, self.arena)


def _modes_by_agent(action_mode) -> dict[str, str]:
    if isinstance(action_mode, dict):
        if sorted(action_mode) != sorted(AGENTS):
            raise ValueError(f"action_mode as a dict needs exactly the agents {list(AGENTS)}, got {sorted(action_mode)}")
        modes = dict(action_mode)
    else:
        modes = {a: action_mode for a in AGENTS}
    for a, m in modes.items():
        if m not in ACTION_MODES:
            raise ValueError(f"action_mode must be 'discrete' or 'continuous' (or a dict of them per agent), "
                             f"got {m!r}" + ("" if isinstance(action_mode, str) else f" for {a}"))
    return modes


def parallel_env(arena: str = "tank", **kwargs) -> ArenaParallelEnv:
    return ArenaParallelEnv(arena, **kwargs)
