"""What acts: the one small protocol every bot, trained or scripted, implements.

A policy reads one seat's egocentric observation (the arena's named features)
and returns controller values for that seat, once per decision.
"""

from __future__ import annotations

import inspect
from typing import Protocol, runtime_checkable

import numpy as np

from envs.arena import Arena


@runtime_checkable
class Policy(Protocol):
    spec: str  # the string that names this policy everywhere (CLI, UI, store)

    def reset(self, seed: int | None = None) -> None:
        """Forget any per-episode state; reseed the policy's own randomness."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Controller values for the observation (see the arena's ``controller``)."""


class RandomPolicy:
    """Uniformly random rows of the arena's discrete action table, one per decision."""

    def __init__(self, arena_cls: type[Arena], spec: str = "random"):
        self.spec = spec
        self.table = arena_cls.actions.table
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.table[int(self.rng.integers(len(self.table)))]


class EpsilonGreedy:
    """Another policy that, with probability ``epsilon`` per decision, plays a uniformly random
    row of the arena's action table instead: a DQN's test-time ε (seed 003_'s tables play 0.05).
    Reseeded with the inner policy, from a seed of its own, so paired games stay paired."""

    def __init__(self, inner: Policy, epsilon: float, arena_cls: type[Arena], spec: str):
        self.inner, self.epsilon, self.spec = inner, float(epsilon), spec
        self.table = arena_cls.actions.table
        self.rng = np.random.default_rng()
        if hasattr(inner, "reload_if_changed"):  # an edited py: bot reloads behind its ε as without it
            self.reload_if_changed = inner.reload_if_changed

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)
        self.rng = np.random.default_rng(None if seed is None else [seed, 0xE95])

    def act(self, observation: np.ndarray) -> np.ndarray:
        chosen = self.inner.act(observation)  # asked every decision: a bot with memory keeps it
        if self.rng.random() < self.epsilon:
            return self.table[int(self.rng.integers(len(self.table)))]
        return chosen


class _Function:
    """A plain function of the observation, with ``act`` and a spec: its name."""

    def __init__(self, fn):
        self.act = fn
        self.spec = getattr(fn, "__name__", None) or type(fn).__name__


class _Adapted:
    """An object with just ``act`` (a notebook's bot class) behind the full protocol."""

    def __init__(self, bot):
        self.bot = bot
        self.spec = getattr(bot, "spec", None) or type(bot).__name__

    def reset(self, seed: int | None = None) -> None:
        reset = getattr(self.bot, "reset", None)
        if reset is not None:
            reset(seed) if takes_an_argument(reset) else reset()

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.bot.act(observation)


def as_policy(bot) -> Policy:
    """``bot`` as a Policy: itself if it is one; an object with only ``act`` (and perhaps
    ``reset``) wrapped with a spec named after its class; a plain function of the
    observation (as a ``py:`` file may give) named after the function; anything else a TypeError."""
    if isinstance(bot, Policy):
        return bot
    if callable(getattr(bot, "act", None)):
        return _Adapted(bot)
    if callable(bot) and not isinstance(bot, type):
        return _Adapted(_Function(bot))
    raise TypeError(f"a bot needs an act(observation) method, or is a function of the observation; "
                    f"got {type(bot).__name__} {bot!r}{model_hint(bot)}")


def model_hint(obj) -> str:
    """What to pass instead of a model object that predicts but does not act (a Stable-Baselines3
    model): "" for anything else."""
    if not callable(getattr(obj, "predict", None)):
        return ""
    return ("; a Stable-Baselines3 model plays as the spec 'sb3:PATH.zip' once saved (model.save(PATH)), "
            "or wrap it: lambda obs: model.predict(obs, deterministic=True)[0]")


def takes_an_argument(fn) -> bool:
    """Whether ``fn`` can be called with one positional argument (``reset(seed)`` or ``reset()``)."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return True
    return any(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL) for p in params)
