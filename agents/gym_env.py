"""Gymnasium face: one seat of an arena, with the opponent policy inside.

Registered as ``playground/Tank-v0``, ``playground/Sumo-v0``, ``playground/Soccer-v0``
and ``playground/Shooter-v0``, and the variants ``playground/TankStationary-v0`` and
``playground/SoccerSuddenDeath-v0``, when ``envs`` is imported (``envs.GYM_IDS``)::

    env = gymnasium.make("playground/Tank-v0", opponent="heuristic:3")

Arguments
    opponent: a policy spec (``random``, ``heuristic:3``, ``sb3:model.zip``, ...), a Policy
        object, an object with ``act(observation)`` or a plain function of the observation;
        either returns the controller vector or an int, a row of the action table (so
        ``lambda obs: model.predict(obs, deterministic=True)[0]`` plays an SB3 model). An
        object already playing in another live env (``gymnasium.make_vec`` hands every
        sub-env the same one) is copied (``agents.play.own_copy``), so envs never share an
        opponent's rng or memory; the first env plays the object itself.
    seat: which seat the learner plays (0 or 1); observations are egocentric either way.
    action_mode: ``"discrete"`` (action table index) or ``"continuous"`` (controller vector).
    decision_interval: physics steps per env step (action repeat), default 2.
    time_limit: seconds of play per episode (arena default when None).
    render_mode: None or ``"rgb_array"``: ``render()`` returns a top-down picture
        (``envs.drawing``; the web UI draws the arenas in 3-D).

Rewards are the sparse outcome (+1 win, -1 loss, 0 otherwise); shaping lives in
wrappers so evaluation always counts the real result. Every end of a match
terminates, a draw on time included: the clock is observed as ``time_left``.

``info`` of a step: ``events``, the step's ``(kind, seat)`` pairs (kinds per arena:
``playground arenas ARENA``); the seat is the absolute one (0 or 1, not "me"), and it is
the seat the arena credits: a sumo ``ring_out`` names the seat that stayed in, a tank
``hit`` the shooter; an event of neither seat (``timeout``, soccer's ``kickoff``) has -1. At the end also ``winner`` (a seat, or None for a draw) and
``end_cause`` (the arena's ``end_causes``). ``reset`` returns an empty info.

Seeding: ``reset(seed=s)`` starts the match that ``agents.play.play_game`` (so
``playground match`` / ``eval``) and the PettingZoo face play on seed ``s``: the arena
starts with ``Arena.reset(s)`` and the opponent is reset with ``policy_seeds(s)`` of its
seat. Each reset also draws two numbers from the env's ``np_random``; a reset without a
seed plays those (arena seed, opponent seed), so the episodes after a seeded one follow
from it as they always did.

The opponent's controls are checked every step like the learner's (shape and range): a
policy for another arena or one out of range fails with a ControlError naming it.
"""

from __future__ import annotations

import weakref

import gymnasium as gym
import numpy as np

from agents.play import checked_controls, control_bounds, own_copy, policy_seeds
from agents.policy import Policy, as_policy, model_hint
from agents.specs import make_policy
from envs.arena import DECISION_INTERVAL
from envs.parallel import (
    action_space_for,
    check_render_mode,
    observation_space_for,
    render_metadata,
    render_picture,
    to_controls,
)
from envs.registry import arena_class

# id(policy object) -> the live env it is the opponent of: a second env given that object plays a copy
_PLAYING: dict[int, weakref.ref] = {}


class SingleSeatEnv(gym.Env):
    metadata = render_metadata(DECISION_INTERVAL)

    def __init__(
        self,
        arena: str = "tank",
        opponent: str | Policy = "random",
        seat: int = 0,
        action_mode: str = "discrete",
        decision_interval: int = DECISION_INTERVAL,
        time_limit: float | None = None,
        render_mode: str | None = None,
    ):
        check_render_mode(render_mode)
        self.render_mode = render_mode
        self.arena_name = arena
        self.arena_cls = arena_class(arena)
        self.arena = self.arena_cls(time_limit=time_limit)
        self._opponent_bounds = control_bounds(self.arena_cls.controller)
        self._opponent_table = self.arena_cls.actions.table  # (an opponent may answer with a row of it)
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
        self.metadata = render_metadata(self.decision_interval)

    def _resolve(self, opponent: str | Policy) -> Policy:
        if isinstance(opponent, str):
            return make_policy(opponent, self.arena_name)
        if not isinstance(opponent, Policy):
            if not callable(getattr(opponent, "act", None)) and not callable(opponent):
                raise TypeError(f"opponent must be a policy spec string, an object with act(observation) "
                                f"or a function of the observation, got {opponent!r}{model_hint(opponent)}")
            opponent = as_policy(opponent)  # a notebook's bot: just act (and maybe reset), or a function
        holder = _PLAYING.get(id(opponent))
        other = holder() if holder is not None else None
        if other is not None and other is not self and getattr(other, "opponent", None) is opponent:
            opponent = own_copy(opponent, self.arena_name)
        for key in [k for k, ref in _PLAYING.items() if ref() is None]:
            del _PLAYING[key]
        _PLAYING[id(opponent)] = weakref.ref(self)
        return opponent

    def set_opponent(self, opponent: str | Policy) -> None:
        """Swap the opponent. It acts from the next step; call reset() to reseed it too."""
        self.opponent = self._resolve(opponent)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # drawn even when a seed is given, so the unseeded episodes after it are what they were
        arena_seed = int(self.np_random.integers(2**31))
        opponent_seed = int(self.np_random.integers(2**31))
        if seed is not None:  # the seed's own match, as play_game and the PettingZoo face play it
            arena_seed, opponent_seed = int(seed), policy_seeds(int(seed))[1 - self.seat]
        self.arena.reset(arena_seed)
        self.opponent.reset(opponent_seed)
        return self.arena.observe(self.seat), {}

    def step(self, action):
        mine = to_controls(self.arena_cls, action, self.action_mode, "action")
        opp = self.opponent
        theirs = checked_controls(opp.act(self.arena.observe(1 - self.seat)), self.arena_cls.controller,
                                  self._opponent_bounds, opp, role="opponent ", table=self._opponent_table)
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

    def render(self):
        return render_picture(self, self.arena)
