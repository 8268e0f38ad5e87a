"""Skill levels shared by every arena's heuristic bot.

Level 5 plays its rules at every decision. Lower levels play their rules only once
every {100, 30, 10, 3} decisions (levels 1..4) and uniformly random rows of the
action table otherwise; level 1 is the evaluation bot of seed 003_… §3.2.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from envs.arena import Arena
from envs.features import FeatureSpec

RULE_PERIOD = {1: 100, 2: 30, 3: 10, 4: 3, 5: 1}
LEVELS = tuple(RULE_PERIOD)


class StyleError(ValueError):
    """A pinned style range the heuristic cannot play."""


class HeuristicPolicy(ABC):
    arena_name: str  # set by subclasses; checked by the spec parser
    # per-episode style draws (name -> (low, high), uniform), for heuristics that have a style;
    # ``pin_style`` narrows them, e.g. to train on the styles a learner loses to
    STYLE_RANGES: dict[str, tuple[float, float]] = {}

    def __init__(self, arena_cls: type[Arena], level: int = 5):
        if level not in RULE_PERIOD:
            raise ValueError(f"heuristic level must be one of {list(LEVELS)}, got {level!r}")
        self.level = level
        self.period = RULE_PERIOD[level]
        self.spec = f"heuristic:{level}"
        self.arena_cls = arena_cls
        self.table = arena_cls.actions.table
        self.f = arena_cls.features.index  # feature name -> position
        self.rng = np.random.default_rng()
        self.decision = 0
        self.style_ranges = dict(self.STYLE_RANGES)
        self.reset_rules()  # so it can act before its first reset (its episode state exists)

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.decision = 0
        self.reset_rules()

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.decision += 1
        if self.period == 1 or self.decision % self.period == 0:
            return np.asarray(self.rules(observation), dtype=np.float32)
        return self.table[int(self.rng.integers(len(self.table)))]

    def reset_rules(self) -> None:
        """Clear rule state at the start of an episode (override when there is any)."""

    def pin_style(self, ranges: dict[str, tuple[float, float]]) -> None:
        """Draw these style entries from narrower ranges, each inside the heuristic's own
        (so it is still a style this level could draw); the others keep their ranges."""
        if not self.STYLE_RANGES:
            raise StyleError(f"the {self.arena_name} heuristic has no per-episode style to pin")
        for name, (lo, hi) in ranges.items():
            if name not in self.STYLE_RANGES:
                raise StyleError(f"the {self.arena_name} heuristic has no style {name!r}; "
                                 f"its styles: {', '.join(self.STYLE_RANGES)}")
            own_lo, own_hi = self.STYLE_RANGES[name]
            if not own_lo <= lo <= hi <= own_hi:
                asked = f"{name}={lo:g}" if lo == hi or (lo != lo and hi != hi) else f"{name}={lo:g}-{hi:g}"  # (nan: once)
                raise StyleError(f"{asked} is not inside the heuristic's own range {own_lo:g}-{own_hi:g} (low first)")
        self.style_ranges.update(ranges)
        self.reset_rules()

    def draw_style(self, name: str) -> float:
        return float(self.rng.uniform(*self.style_ranges[name]))

    @abstractmethod
    def rules(self, obs: np.ndarray) -> np.ndarray:
        """The scripted decision for this observation, as controller values."""

    def get(self, obs: np.ndarray, name: str) -> float:
        return float(obs[self.f[name]])


def feature(spec: FeatureSpec, obs: np.ndarray, name: str) -> float:
    return float(obs[spec.index[name]])
