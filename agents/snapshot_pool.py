"""The opponent pool of self-play PPO (``agents.selfplay``): frozen snapshots of the learner
and the scripted ladder.

- ``SnapshotPolicy``: a frozen copy of the learner's actor, run in numpy (an MLP's layers, or
  for ``--lstm`` a ``NumpyActor`` whose LSTM state it keeps); ``freeze`` / ``actor_layers``
  take that copy from an SB3 model.
- ``OpponentPool``: the snapshots plus the scripted anchors, and the seed's sampling rule
  (``play_against_latest_ratio``, ``window``, ``anchor_share``); it records every pick.
- ``Ladder``: the scripted curriculum, climbed once the recent win rate reaches ``promote_at``.

Kept apart from the trainer because the pool is read outside it too: the env plumbing
builds snapshots in worker processes, and ``agents.snapshot_elo`` rates the pool after
training. Nothing here imports torch or SB3 until a model is frozen.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from agents.policy import Policy

if TYPE_CHECKING:
    from agents.selfplay import SelfPlayArgs


class SnapshotPolicy:
    """A frozen copy of the learner's actor, run in numpy; samples its logits (or argmax).

    ``net`` is the MLP's ``(weight, bias)`` layers or, for ``--lstm``, a
    ``NumpyActor`` whose LSTM state lives in this object (``fork`` gives each env its
    own copy; ``reset`` clears it at every episode start).
    """

    def __init__(self, net, table: np.ndarray, tag: str, greedy: bool = False, step: int = 0):
        self.actor = None if isinstance(net, list) else net
        self.layers = net if self.actor is None else None
        self.table = table
        self.spec = tag
        self.greedy = greedy
        self.step = step
        self.rng = np.random.default_rng()

    @property
    def recurrent(self) -> bool:
        return self.actor is not None

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        if self.actor is not None:
            self.actor.reset()

    def logits(self, observation: np.ndarray) -> np.ndarray:
        if self.actor is not None:
            return self.actor.logits(observation)
        h = np.asarray(observation, np.float32)
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < len(self.layers) - 1:
                np.maximum(h, 0.0, out=h)
        return h

    def act(self, observation: np.ndarray) -> np.ndarray:
        z = self.logits(observation)
        if self.greedy:
            return self.table[int(np.argmax(z))]
        p = np.exp(z - z.max())
        p /= p.sum()
        return self.table[int(self.rng.choice(len(p), p=p))]

    def as_greedy(self, greedy: bool = True) -> SnapshotPolicy:
        return SnapshotPolicy(self.net_copy(), self.table, self.spec, greedy=greedy, step=self.step)

    def net_copy(self):
        return self.layers if self.actor is None else self.actor.fork()

    def fork(self) -> SnapshotPolicy:
        """A copy that one env can play: the same object for a stateless MLP."""
        return self if self.actor is None else self.as_greedy(self.greedy)


def freeze(model):
    """The learner's actor as a snapshot ``net``: MLP layers, or a ``NumpyActor`` for RecurrentPPO."""
    if hasattr(model.policy, "lstm_actor"):
        from agents.sb3_policy import NumpyActor

        return NumpyActor(model.policy, "recurrent")
    return actor_layers(model)


def actor_layers(model) -> list[tuple[np.ndarray, np.ndarray]]:
    """(weight[in, out], bias) pairs of an SB3 MlpPolicy's actor: hidden layers then logits."""
    import torch

    layers = []
    for module in list(model.policy.mlp_extractor.policy_net) + [model.policy.action_net]:
        if isinstance(module, torch.nn.Linear):
            layers.append(
                (module.weight.detach().cpu().numpy().T.copy(), module.bias.detach().cpu().numpy().copy())
            )
    return layers


@dataclass
class OpponentPool:
    args: SelfPlayArgs
    table: np.ndarray
    rng: np.random.Generator
    snapshots: list[SnapshotPolicy] = field(default_factory=list)
    anchors: list[Policy] = field(default_factory=list)
    history: list[tuple[int, str]] = field(default_factory=list)  # (step, opponent tag)

    def add(self, net, step: int) -> SnapshotPolicy:
        snap = SnapshotPolicy(net, self.table, f"snapshot@{step}", step=step)
        self.snapshots.append(snap)
        return snap

    def window_view(self) -> list[SnapshotPolicy]:
        return self.snapshots[-self.args.window :] if self.args.window > 0 else []

    def sample(self, step: int) -> Policy:
        a = self.args
        recent = self.window_view()
        if self.anchors and (not recent or self.rng.random() < a.anchor_share):
            pick = self.anchors[int(self.rng.integers(len(self.anchors)))]
        elif self.rng.random() < a.play_against_latest_ratio:
            pick = recent[-1]
        else:
            pick = recent[int(self.rng.integers(len(recent)))]
        self.history.append((step, pick.spec))
        return pick


class Ladder:
    """Scripted curriculum: the current rung is played until its recent win rate reaches ``promote_at``."""

    def __init__(self, rungs: tuple[str, ...], promote_at: float, window: int):
        self.rungs = tuple(rungs)
        self.promote_at = promote_at
        self.level = 0
        self.recent: deque[float] = deque(maxlen=max(1, window))

    @property
    def current(self) -> str | None:
        return self.rungs[self.level] if self.rungs else None

    def record(self, opponent: str, won: bool) -> bool:
        """Count a training game; return True when it promotes the learner to the next rung."""
        if opponent != self.current or self.level >= len(self.rungs) - 1:
            return False
        self.recent.append(1.0 if won else 0.0)
        if len(self.recent) == self.recent.maxlen and sum(self.recent) / len(self.recent) >= self.promote_at:
            self.level += 1
            self.recent.clear()
            return True
        return False
