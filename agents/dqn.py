"""DQN family (seed 003_...): DQN, double DQN and dueling double DQN on one seat of an arena.

Reads top to bottom like CleanRL's ``dqn.py``: the ``Args`` dataclass (one line of
doc per field), the presets, the Q-network, the replay buffer and the curriculum,
then ``train`` -- one loop that steps a few single-seat envs, learns from replay,
evaluates against reference opponents and keeps the best checkpoint.

- Actions are rows of the arena's discrete action table; observations are its
  named features (egocentric, so alternating seats each episode teaches both sides).
- Double DQN picks the next action with the online net and values it with the
  target net; the dueling head is ``Q = V + A - mean(A)``.
- Target updates are hard copies every ``target_network_frequency`` steps when
  ``tau == 1``, else a soft (Polyak) update with ``tau`` after every gradient step.
- epsilon anneals linearly over ``exploration_fraction`` of the budget (steps or
  minutes, whichever runs out first).
- Curriculum: the opponent starts at the first of ``curriculum_levels`` and moves
  up a level when the rolling win rate over ``curriculum_window`` games against the
  current level reaches ``curriculum_threshold``; a share ``curriculum_mix`` of
  episodes replays the easier levels so they are not forgotten.
- Rewards come from ``agents.rewards`` (named, weighted terms); evaluation counts
  only the sparse outcome (``agents.evaluation``).
- Demonstrations (optional, DQfD-style, Hester et al. as cited by seed 001_...): a
  demonstrator plays the first ``demo_steps`` decisions against every curriculum
  level into a buffer of its own; the network pretrains on it (TD loss plus a
  large-margin loss that ranks the demonstrated action first), then every minibatch
  keeps ``demo_fraction`` of demonstrations. ``--demos strafe`` is the tank pilot
  below. The demonstrator is scripted; what ships is the Q-network, greedy.
- Recorded demonstrations (seed 002_ section 4: a Q-network from human replays with
  artificial rewards at every decision): ``train(recorded=...)`` takes the transitions
  ``playground.recorded_transitions`` rebuilt from recorded rounds (each round replayed
  in a real arena, the run's reward terms scored per decision, the same n-step returns
  and ``net_input`` as online); they fill the demonstration buffer for the whole run and
  no demonstrator plays. ``offline`` trains on them alone: ``total_steps`` gradient
  steps, no env step, evaluated and checkpointed as usual.

TensorBoard: ``charts/episodic_return``, ``charts/episodic_length``,
``charts/win_rate``, ``charts/epsilon``, ``charts/opponent_level`` (the curriculum's level,
0 = its first; at the start, at every evaluation and when it rises), ``charts/SPS``,
``charts/eval_win_rate/<opponent>`` (with ``charts/eval_wilson_low|high/<opponent>``),
``charts/eval_mean_win_rate`` (what picks the checkpoint kept), ``charts/dense_reward_alpha``, ``losses/td_loss``, ``losses/q_values``,
and ``rewards/<term>``: each reward term's sum over a finished episode (weighted, annealed,
so they add up to ``charts/episodic_return``).

Presets name the seed's tables (``seed-table3``, ``seed-table8``) and record the paper's
budget (``paper_steps``) without running it: ``total_steps`` stays the budget.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import envs  # registers playground/<Arena>-v0; GYM_IDS
from agents.checkpoint import (CLOCK_ONLY_STEPS, Checkpoint, QPolicy, checkpoint_metadata, load_policy, recorded_args,
                               save_checkpoint, update_metadata)
from agents.evaluation import EVAL_SEED_BASE, REFERENCE_OPPONENTS, EvalResult, evaluate_many, overall_score
from agents.rewards import ShapedReward, parse_reward, reward_names
from agents.specs import make_policy

HEURISTIC_LADDER = ("random", "heuristic:1", "heuristic:2", "heuristic:3", "heuristic:4", "heuristic:5")


@dataclass
class Args:
    arena: str = "tank"
    """arena to train on"""
    algorithm: str = "dueling-dqn"
    """name recorded in the checkpoint: dqn, double-dqn or dueling-dqn"""
    seed: int = 1
    """seed of torch, numpy and the envs"""
    total_steps: int = 1_000_000
    """budget in decisions (env steps, summed over envs)"""
    paper_steps: int | None = None
    """the budget of the paper a preset follows, in decisions: recorded and printed, not run (total_steps is)"""
    preset: str = "default"
    """the preset these settings started from (recorded in the checkpoint)"""
    minutes: float | None = None
    """wall-clock budget; training stops at whichever of steps and minutes runs out first"""
    num_envs: int = 8
    """single-seat envs stepped in lockstep (batched action selection)"""
    opponent: str = "heuristic:5"
    """opponent spec when the curriculum is off"""
    curriculum: bool = True
    """raise the opponent's level as win-rate thresholds are met"""
    curriculum_levels: tuple[str, ...] = HEURISTIC_LADDER
    """opponent ladder, easiest first"""
    curriculum_threshold: float = 0.7
    """rolling win rate against the current level that unlocks the next"""
    curriculum_window: int = 100
    """games against the current level in the rolling win rate"""
    curriculum_mix: float = 0.2
    """share of episodes played against an easier level than the current one"""
    reward: str = "default"
    """reward set of agents.rewards (NAME or NAME:term=w,...)"""
    reward_anneal_steps: int | None = None
    """anneal the dense reward terms linearly to zero over this many steps (seed 001_... Eq. 1); None keeps them"""
    time_limit: float | None = None
    """seconds per training episode (arena default when None)"""
    deltas: bool = True
    """also feed each feature's change since the previous decision (bullet and rival motion); one step of memory"""
    hidden: tuple[int, ...] = (128, 128)
    """hidden layer sizes of the Q-network MLP"""
    double: bool = True
    """double DQN target"""
    dueling: bool = True
    """dueling value/advantage head"""
    optimizer: str = "adam"
    """adam or rmsprop"""
    learning_rate: float = 5e-4
    """optimizer learning rate"""
    loss: str = "huber"
    """huber or mse"""
    buffer_size: int = 300_000
    """replay memory size (transitions)"""
    gamma: float = 0.99
    """discount factor per decision (30 decisions/s)"""
    n_step: int = 3
    """n-step returns (1 = plain one-step TD)"""
    tau: float = 1.0
    """target update rate: 1.0 = hard copy every target_network_frequency steps, < 1 = soft update"""
    target_network_frequency: int = 2000
    """steps between hard target copies (used when tau == 1)"""
    batch_size: int = 64
    """replay minibatch size"""
    start_e: float = 1.0
    """initial exploration epsilon"""
    end_e: float = 0.05
    """final exploration epsilon"""
    exploration_fraction: float = 0.2
    """share of the budget over which epsilon anneals (ignored when exploration_steps is set)"""
    exploration_steps: int | None = None
    """anneal epsilon over this many steps instead of a share of the budget"""
    learning_starts: int = 5000
    """steps of pure exploration before learning"""
    demos: str | None = None
    """demonstrator for a DQfD-style start: 'strafe' (tank: TankStrafePilot below) or any policy spec"""
    demo_datasets: tuple[str, ...] = ()
    """recorded datasets whose replayed rounds fill the demonstration buffer instead (``train(recorded=...)``)"""
    offline: bool = False
    """train on the recorded transitions alone: total_steps gradient steps and no env step (seed 002_ section 4)"""
    demo_steps: int = 40_000
    """decisions of demonstration collected first (they count toward the budget)"""
    demo_pretrain: int = 2000
    """gradient steps on the demonstrations alone before the agent acts"""
    demo_fraction: float = 0.25
    """share of every later minibatch drawn from the demonstrations"""
    demo_margin: float = 0.8
    """large-margin loss: Q of the demonstrated action must beat the others by this much"""
    demo_weight: float = 1.0
    """weight of the large-margin loss"""
    demo_start_e: float = 0.1
    """initial epsilon after a demonstration start (instead of start_e)"""
    train_frequency: int = 4
    """env steps per gradient step"""
    eval_every: int = 50_000
    """steps between evaluations (also evaluated at the end)"""
    eval_games: int = 40
    """games per reference opponent at each evaluation (paired seeds, sides swapped)"""
    eval_opponents: tuple[str, ...] = REFERENCE_OPPONENTS
    """reference opponents of the periodic evaluation"""
    out: str = "runs/tank_dqn.safetensors"
    """where the best checkpoint goes (the learning curve goes beside it as .curve.csv and .png)"""
    log_dir: str | None = None
    """TensorBoard directory (default runs/<arena>_<algorithm>_<seed>_<time>)"""
    name: str | None = None
    """friendly name stored in the checkpoint (shown in menus)"""


# ALGO -> the switches that make the variant
VARIANTS: dict[str, dict] = {
    "dqn": {"double": False, "dueling": False},
    "double-dqn": {"double": True, "dueling": False},
    "dueling-dqn": {"double": True, "dueling": True},
}

# seed 003_... section 4.3: 10 games each against a random bot and the heuristic that "takes one heuristic step
# for every 100 random steps", which is heuristic:1 here (agents.heuristics.base)
PAPER_EVALUATION = {"eval_opponents": ("random", "heuristic:1"), "eval_games": 10}
SWITCH_NAMES = {"double": "double DQN", "dueling": "dueling head"}

PRESETS: dict[str, dict] = {
    # what works here: dueling double DQN, 3-step returns, curriculum up the heuristic ladder
    "default": {},
    # seed 003_... Table 3 (experiment 1): Dueling DQN [256], soft tau 0.01, RMSprop 1e-3, MSE, 10,000,000
    # (the table says "Episodes"; read as steps, keras-rl's budget, as epsilon's "10% of training steps" is).
    # Experiment 1's arena is tank-stationary (both tanks fixed, Table 1's four actions); its rival there is
    # random (section 3.1: "the opponent follows a random policy"), turning and firing on the spot.
    "seed-table3": {
        "hidden": (256,), "double": True, "dueling": True, "buffer_size": 1_000_000, "learning_starts": 2000,
        "tau": 0.01, "start_e": 1.0, "end_e": 0.1, "exploration_fraction": 0.1, "optimizer": "rmsprop",
        "learning_rate": 1e-3, "loss": "mse", "n_step": 1, "reward": "table4", "deltas": False,
        "batch_size": 32, "train_frequency": 1, "paper_steps": 10_000_000,
        "curriculum": False, "opponent": "random", **PAPER_EVALUATION,
    },
    # seed 003_... Table 8 (experiment 2): Dueling DQN [24, 24], Adam 5e-3, eps 1 -> 0.05 over 10k, curriculum
    # from random up the heuristic's skill, 5,000,000 steps
    "seed-table8": {
        "hidden": (24, 24), "double": True, "dueling": True, "buffer_size": 5_000_000, "learning_starts": 100,
        "tau": 0.01, "start_e": 1.0, "end_e": 0.05, "exploration_steps": 10_000, "optimizer": "adam",
        "learning_rate": 5e-3, "loss": "mse", "n_step": 1, "reward": "table10", "deltas": False,
        "batch_size": 32, "train_frequency": 1, "paper_steps": 5_000_000,
        "curriculum": True, **PAPER_EVALUATION,
    },
    # seed 002_... section 4: the BC net's widths (32, 8; the paper's batch normalisation is left out) and batches
    # of 100, one mean-squared-error loss, Adam, double Q with the target network switched now and then (hard
    # updates), gamma 0.7 (section 4.5: higher gammas converged too slowly or blew up), the section 4.1 rewards,
    # and no margin loss: a Q-network fitted to the recordings (use it with --demos DATASET --offline, as the
    # paper trained on its replays). The paper's net reads state and action and gives one Q, tried for each of
    # the 18 actions (section 4.2); ours reads the state and gives the 18 Qs at once: the same function of
    # (state, action) on that set, one pass instead of 18
    "seed-002": {
        "hidden": (32, 8), "double": True, "dueling": False, "gamma": 0.7, "batch_size": 100, "loss": "mse",
        "optimizer": "adam", "learning_rate": 1e-3, "n_step": 1, "tau": 1.0, "target_network_frequency": 2000,
        "reward": "sec4.1", "deltas": False, "demo_weight": 0.0, "curriculum": False, "opponent": "heuristic:1",
    },
}


# the arena each seed preset's experiment played in: a run of the preset elsewhere says where (preset_arena_note)
PRESET_ARENAS: dict[str, tuple[str, str]] = {
    "seed-table3": ("tank-stationary", "Table 3 was seed 003_'s Experiment 1, stationary tanks that only aim and fire"),
    "seed-table8": ("tank", "Table 8 was seed 003_'s Experiment 2, tanks that drive, aim and dodge"),
}


def preset_arena_note(preset: str, arena: str, algorithm: str = "dueling-dqn") -> str | None:
    """A line for a seed preset trained outside its experiment's arena, else None."""
    if preset not in PRESET_ARENAS or PRESET_ARENAS[preset][0] == arena:
        return None
    home, what = PRESET_ARENAS[preset]
    return (f"{what}: that arena is {home} (playground train {home} {algorithm} --preset {preset}); "
            f"this run trains on {arena}")


class QNetwork(nn.Module):
    """MLP Q-network; tensor names are what ``agents.checkpoint.QPolicy`` reads."""

    def __init__(self, n_features: int, n_actions: int, hidden: tuple[int, ...], dueling: bool, deltas: bool = False):
        super().__init__()
        self.deltas = deltas
        if deltas:
            n_features *= 2  # [obs, obs - previous obs]
        self.hidden = nn.ModuleList()
        prev = n_features
        for h in hidden:
            self.hidden.append(nn.Linear(prev, h))
            prev = h
        self.dueling = dueling
        if dueling:
            self.value = nn.Linear(prev, 1)
            self.advantage = nn.Linear(prev, n_actions)
        else:
            self.q = nn.Linear(prev, n_actions)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.hidden:
            x = F.relu(layer(x))
        if self.dueling:
            a = self.advantage(x)
            return self.value(x) + a - a.mean(dim=-1, keepdim=True)
        return self.q(x)

    def config(self) -> dict:
        return {"type": "q_mlp", "hidden": [layer.out_features for layer in self.hidden], "dueling": self.dueling,
                "activation": "relu", "inputs": "obs+delta" if self.deltas else "obs"}

    def numpy_tensors(self) -> dict[str, np.ndarray]:
        return {k: v.detach().cpu().numpy().copy() for k, v in self.state_dict().items()}


def net_input(o: np.ndarray, prev: np.ndarray, deltas: bool) -> np.ndarray:
    """What the network reads: the observation, and with ``deltas`` its change since the last
    decision (``prev`` is the observation itself at the start of a game: no change)."""
    return np.concatenate([o, o - prev]) if deltas else o


class NStepWindow:
    """n-step returns of one stream of decisions (one env, or one recorded round).

    ``push`` a decision and get the transitions it completes: the window's first decision is
    complete when the window holds ``n`` decisions or the game ends (then all are).
    A transition is ``(obs, action, return, next_obs, done, discount)``, the discount being
    ``gamma ** decisions to next_obs``. A decision pushed with ``action`` None starts no
    transition (a recording's decision the table cannot express), but its reward counts in
    the returns of the decisions before it. ``cut`` ends the stream without an end of game
    (a recording cut or left unfinished): the rest bootstrap from ``next_obs``.
    """

    def __init__(self, n: int, gamma: float):
        self.n = n
        self.gammas = gamma ** np.arange(n + 1)
        self.pending: collections.deque = collections.deque()

    def _emit(self, next_obs: np.ndarray, done: bool) -> tuple | None:
        w, g = self.pending, self.gammas
        o0, a0, _ = w[0]
        ret = sum(g[k] * w[k][2] for k in range(len(w)))
        out = (o0, a0, ret, next_obs, float(done), g[len(w)]) if a0 is not None else None
        w.popleft()
        return out

    def push(self, obs: np.ndarray, action: int | None, reward: float, next_obs: np.ndarray, done: bool) -> list[tuple]:
        self.pending.append((obs, action, reward))
        out = []
        while self.pending and (len(self.pending) == self.n or done):
            t = self._emit(next_obs, done)
            if t is not None:
                out.append(t)
            if not done:
                break
        return out

    def cut(self, next_obs: np.ndarray) -> list[tuple]:
        out = []
        while self.pending:
            t = self._emit(next_obs, False)
            if t is not None:
                out.append(t)
        return out


class DemoTransitions(NamedTuple):
    """Demonstration transitions built outside the trainer (``playground.recorded_transitions``),
    already in ``net_input`` form with n-step returns; ``sources`` goes into the checkpoint."""

    obs: np.ndarray  # (T, n_inputs) float32
    actions: np.ndarray  # (T,) int64, action-table rows
    returns: np.ndarray  # (T,) float32
    next_obs: np.ndarray  # (T, n_inputs) float32
    dones: np.ndarray  # (T,) float32
    discounts: np.ndarray  # (T,) float32
    sources: dict  # datasets (ids, episodes used / skipped, transitions), decisions skipped, table tolerance, n_step, gamma
    # transitions of rows executed without being decided (DART noise that landed on a row, random spells, a bot's
    # own decisions): (obs, actions, returns, next_obs, dones, discounts), learnt by the TD loss alone
    experience: tuple | None = None

    @property
    def size(self) -> int:
        """Transitions held (``len`` of a NamedTuple is its field count)."""
        return len(self.actions)


class ReplayBuffer:
    """Fixed-size numpy ring of (obs, action, return, next_obs, done, discount) transitions."""

    def __init__(self, size: int, n_features: int, rng: np.random.Generator):
        self.size = size
        self.obs = np.zeros((size, n_features), np.float32)
        self.next_obs = np.zeros((size, n_features), np.float32)
        self.actions = np.zeros(size, np.int64)
        self.rewards = np.zeros(size, np.float32)
        self.dones = np.zeros(size, np.float32)
        self.discounts = np.zeros(size, np.float32)  # gamma ** (steps to next_obs)
        self.pos = 0
        self.full = False
        self.rng = rng

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def add(self, obs, action, reward, next_obs, done, discount) -> None:
        i = self.pos
        self.obs[i], self.actions[i], self.rewards[i] = obs, action, reward
        self.next_obs[i], self.dones[i], self.discounts[i] = next_obs, done, discount
        self.pos = (i + 1) % self.size
        self.full = self.full or self.pos == 0

    def sample(self, batch_size: int):
        idx = self.rng.integers(0, len(self), batch_size)
        return (
            torch.from_numpy(self.obs[idx]),
            torch.from_numpy(self.actions[idx]),
            torch.from_numpy(self.rewards[idx]),
            torch.from_numpy(self.next_obs[idx]),
            torch.from_numpy(self.dones[idx]),
            torch.from_numpy(self.discounts[idx]),
        )


class TankStrafePilot:
    """Scripted tank demonstrator speaking only the action table (so a Q-network can copy it).

    Every other decision it moves sideways to the line of fire (reversing near walls); the
    others turn the turret toward the rival, or fire when within 2.4 degrees and loaded.
    A moving target is what heuristic:5, which aims where the target is, cannot hit.
    """

    spec = "strafe"
    MOVES = ((0, 0.0, 1.0), (1, 0.0, -1.0), (2, -1.0, 0.0), (3, 1.0, 0.0))  # (action, x, y)

    def __init__(self, arena_cls):
        self.f = arena_cls.features.index
        self.table = arena_cls.actions.table
        self.k, self.sign = 0, 1.0

    def reset(self, seed: int | None = None) -> None:
        self.k, self.sign = 0, 1.0

    def _sideways(self, sx: float, sy: float, dx: float, dy: float, d: float) -> int:
        for _ in range(2):
            px, py = -dy / d * self.sign, dx / d * self.sign
            a, mx, my = max(self.MOVES, key=lambda m: m[1] * px + m[2] * py)
            if abs(sx + 1.2 * mx) <= 9.0 and abs(sy + 1.2 * my) <= 9.0:
                break
            self.sign = -self.sign
        return a

    def act_index(self, obs: np.ndarray) -> int:
        f = self.f
        self.k += 1
        sx, sy = obs[f["self_x"]] * 10.0, obs[f["self_y"]] * 10.0
        dx, dy = obs[f["rival_dx"]] * 20.0, obs[f["rival_dy"]] * 20.0
        d = math.hypot(dx, dy) + 1e-9
        err = obs[f["aim_error"]] * 180.0
        aimed = abs(err) <= 2.4
        if self.k % 2 == 0 or (aimed and obs[f["self_cooldown"]] > 0):
            return self._sideways(sx, sy, dx, dy, d)
        if aimed:
            return 6  # fire
        return 4 if err > 0 else 5  # turret_ccw / turret_cw

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.table[self.act_index(obs)]


def make_demonstrator(spec: str, arena: str):
    """``(policy, obs -> action index)`` for a demonstration spec."""
    from envs.registry import arena_class

    cls = arena_class(arena)
    if spec == "strafe":
        if arena != "tank":
            raise ValueError("the 'strafe' demonstrator plays tank only; give a policy spec instead")
        pilot = TankStrafePilot(cls)
        return pilot, pilot.act_index
    policy = make_policy(spec, arena)
    return policy, lambda obs: cls.actions.nearest(policy.act(obs))


class Curriculum:
    """Opponent ladder raised by the rolling win rate against the current level."""

    def __init__(self, levels: tuple[str, ...], threshold: float, window: int, mix: float, rng: np.random.Generator):
        if not levels:
            raise ValueError("the curriculum needs at least one opponent level")
        self.levels = tuple(levels)
        self.threshold = threshold
        self.window = window
        self.mix = mix
        self.rng = rng
        self.level = 0
        self.recent: collections.deque[bool] = collections.deque(maxlen=window)
        self.raised_on = 0  # the wins of the window that raised the level last
        self.raises: list[tuple[int, str]] = []  # (training step, new level): the learning curve marks them

    @property
    def current(self) -> str:
        return self.levels[self.level]

    @property
    def win_rate(self) -> float:
        return sum(self.recent) / len(self.recent) if self.recent else 0.0

    def sample(self) -> str:
        """The opponent of the next episode: mostly the current level, sometimes an easier one."""
        if self.level > 0 and self.rng.random() < self.mix:
            return self.levels[int(self.rng.integers(self.level))]
        return self.current

    def record(self, opponent: str, won: bool) -> bool:
        """Count a finished game; return True when this raised the level."""
        if opponent != self.current:
            return False
        self.recent.append(bool(won))
        if (
            self.level + 1 < len(self.levels)
            and len(self.recent) == self.window
            and self.win_rate >= self.threshold
        ):
            self.level += 1
            self.raised_on = sum(self.recent)
            self.recent.clear()
            return True
        return False


@dataclass
class TrainResult:
    out: Path
    steps: int
    seconds: float
    best_step: int
    best_score: float
    best_results: dict[str, dict]
    history: list[dict] = field(default_factory=list)
    interrupted: bool = False
    curriculum_level: str = ""
    unevaluated: bool = False  # stopped before any evaluation: ``out`` holds the net as it was, unmeasured
    # the kept checkpoint replayed on seeds no evaluation used ({} when nothing was picked):
    # picking the best of several evaluations flatters it on their own games
    fresh_results: dict[str, dict] = field(default_factory=dict)
    curriculum_climbed: bool = False  # the opponent was raised at least once
    curriculum_raises: list[tuple[int, str]] = field(default_factory=list)  # (step, new opponent level)
    check_seconds: float = 0.0  # after ``seconds`` of training: checking the kept checkpoint on fresh seeds


def make_args(algorithm: str = "dueling-dqn", preset: str = "default", **overrides) -> Args:
    """Args for an ALGO and a preset, then explicit overrides (None values are ignored)."""
    if algorithm not in VARIANTS:
        raise ValueError(f"unknown DQN variant {algorithm!r}; choose one of: {', '.join(VARIANTS)}")
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of: {', '.join(PRESETS)}")
    values = {**PRESETS[preset], **VARIANTS[algorithm], "algorithm": algorithm, "preset": preset}
    given = {k: v for k, v in overrides.items() if v is not None}
    arena = given.get("arena", Args.arena)
    if "reward" in PRESETS[preset] and "reward" not in given and PRESETS[preset]["reward"] not in reward_names(arena):
        from agents.rewards import REWARD_SETS

        reward = PRESETS[preset]["reward"]
        owners = [a for a, sets in REWARD_SETS.items() if reward in sets]
        raise ValueError(f"the {preset} preset's reward {reward} is {' and '.join(owners)}'s; for {arena} give --reward "
                         f"too (one of {', '.join(reward_names(arena))}) to train with its other settings, or use the "
                         f"default preset")
    values.update(given)
    return Args(**values)


def variant_overrides(algorithm: str, preset: str) -> list[str]:
    """What ALGO's switches change of the preset's, as "dueling head off (the preset's: on)"."""
    mine = PRESETS[preset]
    return [f"{SWITCH_NAMES[k]} {'on' if v else 'off'} (the preset's: {'on' if mine[k] else 'off'})"
            for k, v in VARIANTS[algorithm].items() if k in mine and mine[k] != v]


def linear_schedule(start: float, end: float, fraction_done: float) -> float:
    return start + (end - start) * min(1.0, max(0.0, fraction_done))


def policy_from_network(net: QNetwork, meta: dict, out: Path) -> QPolicy:
    """A numpy greedy policy of the network's current weights (what a checkpoint would load)."""
    return QPolicy(Checkpoint(out, meta, net.numpy_tensors()), spec=f"dqn:{out}")


def fit_to_budget(args: Args) -> tuple[Args, list[str]]:
    """Shrink the warm-up phases (and a schedule of ε in fixed steps) to fit a small step budget, and say so.

    With the defaults, a run of fewer than ``learning_starts`` steps (or ``demo_steps`` with
    demonstrations) would end before its first gradient step and save an untrained net as its
    "best checkpoint". A timed run's budget is unknown up front, so it is left alone, and so is
    an offline run (no warm-up) or one with recorded demonstrations (it learns from the start).
    """
    if args.minutes is not None or args.offline:
        return args, []
    notes, changes = [], {}
    if args.demos and args.demo_steps > args.total_steps // 2:  # keep at least half for learning
        changes["demo_steps"] = max(args.num_envs, args.total_steps // 4)
        notes.append(f"demonstrations: {changes['demo_steps']:,} decisions (not {args.demo_steps:,})")
    if args.learning_starts > args.total_steps // 2 and not args.demo_datasets:
        changes["learning_starts"] = args.total_steps // 5
        notes.append(f"learning starts after {changes['learning_starts']:,} steps (not {args.learning_starts:,})")
    if args.exploration_steps and args.exploration_steps > args.total_steps // 2:
        # a preset's schedule in the paper's steps (Table 8: 10,000) would keep a short run exploring to its end
        changes["exploration_steps"] = max(1, args.total_steps // 2)
        notes.append(f"ε anneals over {changes['exploration_steps']:,} steps (not {args.exploration_steps:,})")
    if not changes:
        return args, []
    return dataclasses.replace(args, **changes), [f"a {args.total_steps:,}-step budget: " + ", ".join(notes)]


def train(args: Args, progress: bool = True, log=print, command: dict | None = None,
          recorded: DemoTransitions | None = None) -> TrainResult:
    """Train, evaluate periodically, keep the best checkpoint at ``args.out``; Ctrl-C stops cleanly.

    ``command``: the command line's arguments, recorded in the checkpoint's ``training`` section.
    ``recorded``: demonstration transitions rebuilt from recordings (``playground.recorded_transitions``),
    for ``args.demo_datasets``: the demonstration buffer holds them all run long and no
    demonstrator plays; the net pretrains on them, then acts (or, ``args.offline``, only learns).
    """
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    if progress and log is print:
        log = tqdm.write  # log lines above the progress bar instead of through it
    if (recorded is not None) != bool(args.demo_datasets):
        raise ValueError("args.demo_datasets and recorded= go together: the transitions rebuilt from those datasets")
    if args.offline and recorded is None:
        raise ValueError("offline training learns from recorded demonstrations alone: give demo_datasets and recorded=")
    if recorded is not None and args.demos:
        raise ValueError(f"demonstrations come from a demonstrator ({args.demos}) or from recordings, not both")
    if recorded is not None:
        built = {k: recorded.sources.get(k) for k in ("n_step", "gamma")}
        if built != {"n_step": args.n_step, "gamma": args.gamma}:
            raise ValueError(f"recorded transitions built with {built}, but this run has n_step {args.n_step} and gamma "
                             f"{args.gamma}: build them with the run's settings (recorded_transitions(..., n_step=, gamma=))")
    if recorded is not None and not recorded.size:
        raise ValueError("the recorded demonstrations hold no transitions")
    args, notes = fit_to_budget(args)
    for note in notes:
        log(note)
    torch.set_num_threads(1)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    out = Path(args.out)
    run_name = f"{args.arena}_{args.algorithm}_{args.seed}_{int(time.time())}"
    writer = SummaryWriter(args.log_dir or f"runs/{run_name}")
    writer.add_text("hyperparameters", "|param|value|\n|-|-|\n" + "\n".join(f"|{k}|{v}|" for k, v in dataclasses.asdict(args).items()))

    # envs: single seats with the opponent inside, shaped rewards outside
    weights = parse_reward(args.arena, args.reward)
    env_list = [
        ShapedReward(
            gym.make(envs.GYM_IDS[args.arena], opponent="random", time_limit=args.time_limit).unwrapped, weights,
            anneal_steps=-(-args.reward_anneal_steps // args.num_envs) if args.reward_anneal_steps else None,  # per env
        )
        for _ in range(1 if args.offline else args.num_envs)  # offline: one, never stepped (sizes, term names)
    ]
    base = env_list[0].unwrapped
    n_features, n_actions = len(base.arena_cls.features), len(base.arena_cls.actions)
    levels = args.curriculum_levels if args.curriculum else (args.opponent,)
    for spec in levels:
        make_policy(spec, args.arena)  # fail early on a bad spec
    curriculum = Curriculum(levels, args.curriculum_threshold, args.curriculum_window, args.curriculum_mix, rng)
    opponents: dict[tuple[int, str], object] = {}

    demonstrators = [make_demonstrator(args.demos, args.arena) for _ in range(args.num_envs)] if args.demos else []
    demo_episode = [False] * args.num_envs  # this env's current game is played by the demonstrator

    def start_episode(i: int, episode: int):
        demo_episode[i] = demo_left > 0
        if demo_episode[i]:  # demonstrations against every level; they do not move the curriculum
            demonstrators[i][0].reset(int(rng.integers(2**31)))
            spec = levels[int(rng.integers(len(levels)))]
        else:
            spec = curriculum.sample()
        if (i, spec) not in opponents:
            opponents[i, spec] = make_policy(spec, args.arena)
        env = env_list[i]
        env.unwrapped.seat = episode % 2  # alternate seats: the policy plays both sides
        env.unwrapped.set_opponent(opponents[i, spec])
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        return obs, spec

    # networks
    q_network = QNetwork(n_features, n_actions, tuple(args.hidden), args.dueling, args.deltas)
    target_network = QNetwork(n_features, n_actions, tuple(args.hidden), args.dueling, args.deltas)
    target_network.load_state_dict(q_network.state_dict())
    n_inputs = n_features * (2 if args.deltas else 1)

    if args.optimizer == "adam":
        optimizer = torch.optim.Adam(q_network.parameters(), lr=args.learning_rate)
    elif args.optimizer == "rmsprop":
        optimizer = torch.optim.RMSprop(q_network.parameters(), lr=args.learning_rate)
    else:
        raise ValueError(f"optimizer must be adam or rmsprop, got {args.optimizer!r}")
    if args.loss not in ("huber", "mse"):
        raise ValueError(f"loss must be huber or mse, got {args.loss!r}")
    loss_fn = F.smooth_l1_loss if args.loss == "huber" else F.mse_loss
    rb = ReplayBuffer(1 if args.offline else min(args.buffer_size, max(args.total_steps, 1)), n_inputs, rng)
    db = None  # demonstrations, kept all run
    xb = None  # recordings' executed-row experience (TD only), kept all run
    if args.demos:
        db = ReplayBuffer(max(1, args.demo_steps), n_inputs, rng)
    elif recorded is not None:
        if recorded.obs.shape[1:] != (n_inputs,) or int(recorded.actions.max()) >= n_actions:
            raise ValueError(f"recorded transitions of {recorded.obs.shape[1:]} inputs and actions up to "
                             f"{int(recorded.actions.max())}: this net reads {n_inputs} and has {n_actions} actions")
        db = ReplayBuffer(recorded.size, n_inputs, rng)
        for t in zip(recorded.obs, recorded.actions, recorded.returns, recorded.next_obs, recorded.dones, recorded.discounts):
            db.add(*t)
        if recorded.experience is not None:  # off-policy rows: sampled with the demonstrations, no margin on them
            if int(recorded.experience[1].max()) >= n_actions:
                raise ValueError(f"recorded experience has actions up to {int(recorded.experience[1].max())}: this net "
                                 f"has {n_actions}")
            xb = ReplayBuffer(len(recorded.experience[1]), n_inputs, rng)
            for t in zip(*recorded.experience):
                xb.add(*t)
    demo_left = args.demo_steps if args.demos else 0

    def learn(batch_size: int, demo_share: float):
        """One gradient step: n-step (double) TD loss, plus the large-margin loss on demonstrations.

        A share ``demo_share`` of the batch comes from the recordings: their demonstrations and,
        by their sizes, their executed-row experience (``xb``), which the margin loss leaves out."""
        have_rb, have_db = len(rb) > 0, db is not None and len(db) > 0
        if not (have_rb or have_db):  # nothing stored yet: a budget of a few dozen steps ends before the n-step windows fill
            return None, None
        n_rec = 0 if not have_db else (batch_size if not have_rb else int(round(batch_size * demo_share)))
        n_exp = 0 if xb is None or not n_rec else int(rng.binomial(n_rec, len(xb) / (len(xb) + len(db))))
        n_demo = n_rec - n_exp
        parts = ([rb.sample(batch_size - n_rec)] if n_rec < batch_size else []) + ([xb.sample(n_exp)] if n_exp else []) \
            + ([db.sample(n_demo)] if n_demo else [])  # (the demonstrations last: the margin loss takes the tail)
        b_obs, b_act, b_ret, b_next, b_done, b_disc = (torch.cat(t) for t in zip(*parts))
        with torch.no_grad():
            if args.double:
                next_a = q_network(b_next).argmax(dim=1, keepdim=True)
                next_q = target_network(b_next).gather(1, next_a).squeeze(1)
            else:
                next_q = target_network(b_next).max(dim=1).values
            td_target = b_ret + b_disc * next_q * (1.0 - b_done)
        q_all = q_network(b_obs)
        q = q_all.gather(1, b_act.unsqueeze(1)).squeeze(1)
        loss = loss_fn(q, td_target)
        if n_demo:
            qd, ad = q_all[-n_demo:], b_act[-n_demo:]
            margins = torch.full_like(qd, args.demo_margin).scatter_(1, ad.unsqueeze(1), 0.0)
            loss = loss + args.demo_weight * ((qd + margins).max(dim=1).values - q[-n_demo:]).mean()
        optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(q_network.parameters(), 10.0)
        optimizer.step()
        if args.tau < 1.0:
            with torch.no_grad():
                for tp, p in zip(target_network.parameters(), q_network.parameters()):
                    tp.mul_(1.0 - args.tau).add_(p, alpha=args.tau)
        return loss, q

    meta_base = dict(arena=args.arena, algorithm=args.algorithm, network=q_network.config(), name=args.name)
    history: list[dict] = []
    best = {"score": -1.0, "step": 0, "results": {}}
    start = time.time()
    budget_seconds = args.minutes * 60.0 if args.minutes else None
    unit = "updates" if args.offline else "steps"  # what a step of the budget is

    def training_info(step: int) -> dict:
        """The checkpoint's ``training`` section at ``step`` (offline: gradient steps)."""
        return {"steps": step, "seconds": round(time.time() - start, 1), "preset": args.preset, "args": _jsonable(args),
                **({} if args.offline else {"curriculum_level": curriculum.current}),
                **({"curriculum_raises": [list(r) for r in curriculum.raises]} if curriculum.raises else {}),
                "reward": {"set": args.reward, "weights": weights},
                **({"demonstrations": recorded.sources} if recorded is not None else {}),
                **({"command": command} if command is not None else {})}

    def elapsed_fraction(step: int) -> float:
        f = step / max(1, args.total_steps)
        if budget_seconds:
            f = max(f, (time.time() - start) / budget_seconds)
        return f

    def evaluate_and_keep(step: int) -> dict[str, EvalResult]:
        meta = checkpoint_metadata(**meta_base)
        policy = policy_from_network(q_network, meta, out)
        results = evaluate_many(args.arena, policy, tuple(args.eval_opponents), args.eval_games, EVAL_SEED_BASE)
        score = overall_score(results)
        row = {"step": step, "seconds": time.time() - start, "score": score, "results": {k: r.as_dict() for k, r in results.items()}}
        history.append(row)
        for opp, r in results.items():
            lo, hi = r.interval
            writer.add_scalar(f"charts/eval_win_rate/{opp}", r.win_rate, step)
            writer.add_scalar(f"charts/eval_wilson_low/{opp}", lo, step)
            writer.add_scalar(f"charts/eval_wilson_high/{opp}", hi, step)
        writer.add_scalar("charts/eval_mean_win_rate", score, step)  # (a win rate: draws count nothing here)
        writer.add_scalar("charts/opponent_level", curriculum.level, step)
        kept = score > best["score"]
        if kept:
            best.update(score=score, step=step, results=row["results"])
            meta = checkpoint_metadata(
                **meta_base,
                training=training_info(step),
                evaluation={"step": step, "seed": EVAL_SEED_BASE, **row["results"]},
            )
            save_checkpoint(out, q_network.numpy_tensors(), meta)
        log(f"[eval @ {step:,} {unit}, {time.time() - start:.0f}s] " + "; ".join(str(r) for r in results.values())
            + (f"  -> best, saved {out}" if kept else ""))
        return results

    def pretrain(step: int, source: str) -> None:
        """Learn from the demonstrations alone before the agent acts, then evaluate."""
        loss = None
        for k in range(args.demo_pretrain):
            loss, _ = learn(args.batch_size, 1.0)
            if args.tau >= 1.0 and (k + 1) % copy_every == 0:
                target_network.load_state_dict(q_network.state_dict())
        target_network.load_state_dict(q_network.state_dict())
        log(f"[demos @ {step:,} steps] {len(db):,} demonstrated transitions from {source}, "
            + (f"{len(xb):,} of executed rows beside them (TD only), " if xb is not None else "")
            + (f"{args.demo_pretrain} pretraining steps (loss {loss.item():.3f})" if loss is not None
               else "too few to pretrain on"))
        evaluate_and_keep(step)

    # the loop
    num_envs = len(env_list)
    copy_every = max(1, args.target_network_frequency // args.train_frequency)  # gradient steps between hard target copies
    learning_starts = 0 if recorded is not None else args.learning_starts  # recordings: the pretraining was the warm-up
    episode = 0
    raw = np.zeros((num_envs, n_features), np.float32)  # the arena's observations
    obs = np.zeros((num_envs, n_inputs), np.float32)  # what the network reads
    specs = [""] * num_envs
    for i in range(0 if args.offline else num_envs):
        raw[i], specs[i] = start_episode(i, episode)
        obs[i] = net_input(raw[i], raw[i], args.deltas)
        episode += 1
    ep_return = np.zeros(num_envs)
    ep_length = np.zeros(num_envs, np.int64)
    term_names = [name for name, *_ in env_list[0].terms]
    ep_terms = [dict.fromkeys(term_names, 0.0) for _ in range(num_envs)]  # each reward term's sum this episode
    writer.add_scalar("charts/opponent_level", curriculum.level, 0)
    windows = [NStepWindow(args.n_step, args.gamma) for _ in range(num_envs)]  # n-step returns per env
    recent_wins: collections.deque[float] = collections.deque(maxlen=100)
    global_step, updates_due, next_eval = 0, 0.0, args.eval_every
    loss = q = None
    interrupted = False
    planned = args.total_steps if args.offline else -(-args.total_steps // num_envs) * num_envs  # (whole env steps)
    bar = tqdm(total=None if budget_seconds and args.total_steps >= CLOCK_ONLY_STEPS else planned, disable=not progress,
               unit="update" if args.offline else "step", dynamic_ncols=True, smoothing=0.05)
    sps_clock, sps_step = time.time(), 0

    def log_learning(step: int, loss, q) -> None:
        """The learner's TensorBoard scalars at ``step``: TD loss, mean Q and steps per second since the last."""
        nonlocal sps_clock, sps_step
        writer.add_scalar("losses/td_loss", loss.item(), step)
        writer.add_scalar("losses/q_values", q.mean().item(), step)
        now = time.time()
        writer.add_scalar("charts/SPS", (step - sps_step) / max(1e-9, now - sps_clock), step)
        sps_clock, sps_step = now, step

    try:
        if args.offline:  # seed 002_ section 4: the recorded transitions alone, one gradient step per step
            while global_step < args.total_steps and not (budget_seconds and time.time() - start >= budget_seconds):
                loss, q = learn(args.batch_size, 1.0)
                global_step += 1
                bar.update(1)
                if args.tau >= 1.0 and global_step % copy_every == 0:
                    target_network.load_state_dict(q_network.state_dict())
                if global_step % 1000 == 0:
                    log_learning(global_step, loss, q)
                    bar.set_postfix(loss=f"{loss.item():.3f}", q=f"{q.mean().item():.2f}")
                if global_step >= next_eval:
                    next_eval += args.eval_every
                    evaluate_and_keep(global_step)
        else:
            if recorded is not None:  # DQfD-style: learn from the recordings alone first
                pretrain(0, ", ".join(args.demo_datasets))
            while global_step < args.total_steps and not (budget_seconds and time.time() - start >= budget_seconds):
                epsilon = linear_schedule(
                    args.demo_start_e if db is not None else args.start_e, args.end_e,
                    global_step / args.exploration_steps if args.exploration_steps else elapsed_fraction(global_step) / args.exploration_fraction,
                )
                demo_phase = demo_left > 0
                if demo_phase:  # the demonstrator drives; its decisions fill the demonstration buffer
                    actions = np.array([demonstrators[i][1](raw[i]) for i in range(num_envs)])
                    demo_left -= num_envs
                else:
                    with torch.inference_mode():
                        greedy = q_network(torch.from_numpy(obs)).argmax(dim=1).numpy()
                    explore = rng.random(num_envs) < epsilon
                    actions = np.where(explore, rng.integers(0, n_actions, num_envs), greedy)
                buffer = db if demo_phase else rb

                for i, env in enumerate(env_list):
                    next_raw, reward, terminated, truncated, info = env.step(int(actions[i]))
                    next_obs = net_input(next_raw, raw[i], args.deltas)
                    done = terminated or truncated  # time running out is the real end of a game (time_left is observed)
                    ep_return[i] += reward
                    ep_length[i] += 1
                    for name, share in info["reward_terms"].items():
                        ep_terms[i][name] += share
                    for t in windows[i].push(obs[i].copy(), int(actions[i]), float(reward), next_obs, done):  # n-step returns
                        buffer.add(*t)
                    if done:
                        won = info.get("winner") == env.unwrapped.seat
                        recent_wins.append(float(won))
                        writer.add_scalar("charts/episodic_return", ep_return[i], global_step)
                        writer.add_scalar("charts/episodic_length", ep_length[i], global_step)
                        for name, total in ep_terms[i].items():
                            writer.add_scalar(f"rewards/{name}", total, global_step)
                        ep_terms[i] = dict.fromkeys(term_names, 0.0)
                        if not demo_episode[i] and curriculum.record(specs[i], won):
                            curriculum.raises.append((global_step, curriculum.current))
                            # training games, exploring moves and all: early on, ε's random moves can win them
                            log(f"[curriculum @ {global_step:,} steps] opponent raised to {curriculum.current}: won "
                                f"{curriculum.raised_on} of the last {curriculum.window} training games against "
                                f"{specs[i]} at ε {epsilon:.2f} (training games, exploring moves and all; the "
                                f"greedy evaluations can read lower while the net catches up)")
                            writer.add_scalar("charts/opponent_level", curriculum.level, global_step)
                        ep_return[i], ep_length[i] = 0.0, 0
                        next_raw, specs[i] = start_episode(i, episode)
                        next_obs = net_input(next_raw, next_raw, args.deltas)
                        episode += 1
                    raw[i], obs[i] = next_raw, next_obs
                global_step += num_envs
                bar.update(num_envs)

                # learning
                if demo_phase and demo_left <= 0:  # demonstrations complete: learn from them alone first
                    pretrain(global_step, args.demos)
                elif not demo_phase and global_step > learning_starts:
                    updates_due += num_envs / args.train_frequency
                    while updates_due >= 1.0:
                        updates_due -= 1.0
                        loss, q = learn(args.batch_size, args.demo_fraction)
                    if args.tau >= 1.0 and global_step % args.target_network_frequency < num_envs:
                        target_network.load_state_dict(q_network.state_dict())
                    if loss is not None and global_step % 1000 < num_envs:
                        log_learning(global_step, loss, q)
                        writer.add_scalar("charts/epsilon", epsilon, global_step)
                        writer.add_scalar("charts/dense_reward_alpha", env_list[0].alpha, global_step)
                        if recent_wins:  # (no game has ended yet: no rate, rather than a 0)
                            writer.add_scalar("charts/win_rate", float(np.mean(recent_wins)), global_step)
                        bar.set_postfix(eps=f"{epsilon:.2f}", opp=curriculum.current,
                                        wins_last_100=f"{np.mean(recent_wins):.2f}" if recent_wins else "-")

                if global_step >= next_eval:
                    next_eval += args.eval_every
                    if not history or history[-1]["step"] != global_step:
                        evaluate_and_keep(global_step)
    except KeyboardInterrupt:  # stop now: no final evaluation (a minute of games a second Ctrl-C would lose)
        interrupted = True
        log(f"\ninterrupted at {global_step:,} {unit}; "
            + (f"keeping the best checkpoint so far (step {best['step']:,})" if history
               else "no evaluation had finished: saving the net as it is, unevaluated"))
    finally:
        bar.close()
    if not interrupted and (not history or history[-1]["step"] != global_step):
        try:
            evaluate_and_keep(global_step)
        except KeyboardInterrupt:
            interrupted = True
    trained = time.time() - start  # the clock budget's part; the fresh check below comes on top
    fresh: dict[str, dict] = {}
    if not interrupted and len(history) > 1:
        try:
            fresh = fresh_check(args, out)
        except KeyboardInterrupt:  # the training finished and its checkpoint is written: only the check is lost
            log("\nstopped during the fresh-seed check: the kept checkpoint stands, unchecked")
    unevaluated = interrupted and not history
    if unevaluated:  # hours of training are not thrown away for want of a measurement
        save_checkpoint(out, q_network.numpy_tensors(), checkpoint_metadata(
            **meta_base, training={**training_info(global_step), "unevaluated": True}))
    check_seconds = time.time() - start - trained
    writer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    # the learning curve as CSV (not .json: a .json path reads as a Markov ensemble's spec)
    lines = ["step,seconds,opponent,games,wins,losses,draws,win_rate,wilson_low,wilson_high"]
    for row in history:
        for opp, r in row["results"].items():
            lines.append(f"{row['step']},{row['seconds']:.1f},{opp},{r['games']},{r['wins']},{r['losses']},{r['draws']},"
                         f"{r['win_rate']:.4f},{r['wilson_low']:.4f},{r['wilson_high']:.4f}")
    out.with_suffix(".curve.csv").write_text("\n".join(lines) + "\n")
    return TrainResult(out, global_step, trained, best["step"], best["score"], best["results"], history, interrupted,
                       curriculum.current if args.curriculum and not args.offline else "", unevaluated, fresh,
                       curriculum_climbed=curriculum.level > 0, curriculum_raises=list(curriculum.raises),
                       check_seconds=check_seconds)


FRESH_SEED_BASE = 2_000_000  # far from EVAL_SEED_BASE's games, which picked the checkpoint


def fresh_check(args: Args, out: Path) -> dict[str, dict]:
    """The kept checkpoint against the evaluation opponents on seeds no evaluation played, written
    into its metadata (``fresh_check``): the best of several evaluations is picked on their games,
    so their numbers flatter it."""
    policy = load_policy(out, args.arena)
    results = evaluate_many(args.arena, policy, tuple(args.eval_opponents), args.eval_games, FRESH_SEED_BASE)
    rows = {k: r.as_dict() for k, r in results.items()}
    update_metadata(out, {"fresh_check": {"seed": FRESH_SEED_BASE, **rows}})
    return rows


def _jsonable(args: Args) -> dict:
    return recorded_args(json.loads(json.dumps(dataclasses.asdict(args), default=list)))
