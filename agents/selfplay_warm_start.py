"""Self-play PPO's warm start: learning from a scripted bot's demonstrations (seed 001_ §2.1 / §3.2).

- ``TableDemonstrator``: a scripted policy played through the arena's action table, so its
  choices are rows the learner can take;
- ``collect_demonstrations``: its games (both seats, against the given opponents) as
  observations, action rows and discounted Eq. 1 returns at ``alpha = 1``;
- ``pretrain``: cross-entropy on those rows plus value regression on those returns, applied
  to the PPO model's actor and critic before PPO starts (``--warm-start``).

Kept apart from the trainer because it is a separate step with its own data. It is not
``agents.bc``, which clones recorded controller values (people's or a bot's) into a
standalone ``q_mlp`` checkpoint; here the demonstrator is a live policy spec and the
result is the starting point of an SB3 model.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from agents.selfplay_rewards import DENSE_TERMS, AnnealedReward
from agents.specs import make_policy
from envs.registry import arena_class

if TYPE_CHECKING:
    from agents.selfplay import SelfPlayArgs


class TableDemonstrator:
    """A scripted policy played through the arena's action table (what the learner can do).

    Sumo: the compass row nearest the script's force (idle when it barely pushes),
    in its shove-held variant (the ``push_*_shove`` rows, or the bare shove row) whenever the
    script holds shove. Other arenas: ``ActionTable.nearest``.
    """

    def __init__(self, spec: str, arena: str):
        self.inner = make_policy(spec, arena)
        self.arena = arena
        self.cls = arena_class(arena)
        self.table = self.cls.actions.table
        self.spec = f"table({spec})"
        if arena == "sumo":
            names = self.cls.actions.names
            self.pushes = [i for i, n in enumerate(names) if n.startswith("push_") and not n.endswith("_shove")]
            self.with_shove = [names.index(names[i] + "_shove") for i in self.pushes]
            self.idle, self.shove = names.index("idle"), names.index("shove")
            self.push_dirs = self.table[self.pushes, :2]  # each push row's force direction

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)

    def index(self, obs: np.ndarray) -> int:
        c = np.asarray(self.inner.act(obs), np.float32)
        if self.arena != "sumo":
            return self.cls.actions.nearest(c)
        shove = c[2] > 0.5
        if math.hypot(float(c[0]), float(c[1])) < 0.3:
            return self.shove if shove else self.idle
        k = int(np.argmax(self.push_dirs @ c[:2]))
        return self.with_shove[k] if shove else self.pushes[k]

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.table[self.index(obs)]


def collect_demonstrations(args: SelfPlayArgs, opponents: list[str], seed: int = 50_000):
    """(observations, action indices, discounted Eq. 1 returns at alpha = 1) from the demonstrator."""
    from agents.gym_env import SingleSeatEnv

    demo = TableDemonstrator(args.warm_start, args.arena)
    obs_l, act_l, ret_l = [], [], []
    for g in range(args.warm_games):
        env = AnnealedReward(
            SingleSeatEnv(args.arena, opponent=opponents[g % len(opponents)], seat=g % 2),
            DENSE_TERMS[args.dense], lambda: 1.0, args.stalemate,
        )
        obs, _ = env.reset(seed=seed + g)
        demo.reset(seed + g)
        rewards = []
        done = False
        while not done:
            a = demo.index(obs)
            obs_l.append(obs)
            act_l.append(a)
            obs, r, term, trunc, _ = env.step(a)
            rewards.append(r)
            done = term or trunc
        ret, out = 0.0, []
        for r in reversed(rewards):
            ret = r + args.gamma * ret
            out.append(ret)
        ret_l.extend(reversed(out))
    return np.asarray(obs_l, np.float32), np.asarray(act_l, np.int64), np.asarray(ret_l, np.float32)


def pretrain(model, obs: np.ndarray, act: np.ndarray, ret: np.ndarray, epochs: int, seed: int = 0) -> dict:
    """Cross-entropy on the demonstrator's actions plus value regression on its returns."""
    import torch

    policy = model.policy
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    o, a, r = torch.as_tensor(obs), torch.as_tensor(act), torch.as_tensor(ret)
    gen = torch.Generator().manual_seed(seed)
    n = len(o)
    for _ in range(epochs):
        perm = torch.randperm(n, generator=gen)
        for k in range(0, n, 1024):
            idx = perm[k : k + 1024]
            values, logp, _ = policy.evaluate_actions(o[idx], a[idx])
            loss = -logp.mean() + 0.5 * torch.nn.functional.mse_loss(values.flatten(), r[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    with torch.no_grad():
        dist = policy.get_distribution(o)
        acc = float((dist.distribution.probs.argmax(dim=1) == a).float().mean())
    return {"samples": n, "accuracy": acc}
