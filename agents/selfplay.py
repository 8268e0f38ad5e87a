"""Competitive self-play PPO with an opponent pool of past snapshots (seed 001_…).

The learner plays one seat of a ``SingleSeatEnv`` (env ``i`` plays seat ``i % 2``,
so both seats are learnt); the other seat is an opponent drawn from a pool,
following Bansal et al. as the seed does (and Unity ML-Agents' self-play
settings, whose names we keep):

- every ``save_steps`` learner steps the current policy is frozen into the pool;
- every ``swap_steps`` each env's opponent is resampled (the swap takes effect at
  that env's next episode): the latest snapshot with probability
  ``play_against_latest_ratio``, otherwise a uniform pick among the last
  ``window`` snapshots. With probability ``anchor_share`` a swap picks a scripted
  anchor instead (``anchors`` plus the current rung of ``curriculum``), so the
  pool never forgets how the fixed bots play;
- ``curriculum`` is a ladder of scripted rungs (e.g. heuristic:3 → 4 → 5); the
  learner climbs a rung once its recent training games against the current one
  reach ``promote_at`` win rate;
- rewards anneal from dense to sparse (Eq. 1): ``r_t = alpha_t * s_t + (1 - alpha_t) * R``
  with the sparse Eq. 2 outcome ``R`` (win +1, loss -1, stalemate -1) and ``alpha``
  falling linearly from 1 to 0 over ``anneal_fraction`` of training;
- with ``warm_start`` (e.g. ``heuristic:5``) the actor and critic are first trained on
  that scripted bot's play through the action table (learning from demonstration,
  the seed's §2.1 / §3.2 plan; ``agents.selfplay_warm_start.TableDemonstrator``), and that
  policy is snapshot 0;
- each snapshot's Elo is rated after training from games against its predecessor
  and the anchors (Bradley–Terry fit, ``agents.snapshot_elo.rate_snapshots``) and plotted
  (``plot_elo``).

This module is the trainer: ``SelfPlayArgs`` and the ``RECIPES`` presets, the env plumbing
(``SelfPlayEnvs``, which the env workers build), the training loop (``train_selfplay``: build the
model, warm start, ``learn`` with the pool's callback, choose the export, export and rate),
the export, the TensorBoard logger and the CLI. Its parts live beside it:
``agents.snapshot_pool`` (``SnapshotPolicy``, ``OpponentPool``, ``Ladder``),
``agents.selfplay_rewards`` (the dense terms and ``AnnealedReward``, Eq. 1),
``agents.selfplay_warm_start`` (the demonstrations and the pretraining) and
``agents.snapshot_elo`` (the snapshots' Elo).

``python -m agents.selfplay --help`` runs it from the shell (flags = the
``SelfPlayArgs`` fields); ``static/bots/sumo_ppo.md`` has the shipped bot's command
and measurements.

The trained actor is exported as a greedy MLP checkpoint (argmax over its logits,
``network.type = "q_mlp"``), so it loads anywhere a policy spec is accepted. The
export is the evaluated snapshot that scored best against ``target`` (greedy,
on evaluation seeds away from the ones ``playground match`` uses).

With ``lstm`` the learner is sb3-contrib's RecurrentPPO (``MlpLstmPolicy``): pool
snapshots are numpy copies of its LSTM actor (``agents.sb3_policy.NumpyActor``),
each env playing its own copy so the hidden states never mix, and the export is
the SB3 model file ``OUT.zip`` (with ``OUT.json`` holding the metadata), played
as ``sb3:OUT.zip`` by the safe loader, which keeps the LSTM state in the policy
object. The warm start (an MLP trained on single decisions) is refused there.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from typing import Any
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np

from agents.checkpoint import recorded_args
from agents.interrupts import redelivered_interrupts
from agents.policy import Policy
from agents.selfplay_rewards import DENSE_ARENA, DENSE_TERMS, AnnealedReward
from agents.selfplay_warm_start import collect_demonstrations, pretrain
from agents.snapshot_elo import MIN_TREND_SNAPSHOTS, elo_trend, log_snapshot_elo, plot_elo, rate_snapshots
from agents.snapshot_pool import Ladder, OpponentPool, SnapshotPolicy, freeze
from agents.specs import make_policy
from envs.registry import arena_class

REFERENCES = ("random", "heuristic:1", "heuristic:5")


@dataclass
class SelfPlayArgs:
    arena: str = "sumo"
    """arena to train on"""
    total_steps: int = 4_000_000
    """learner env steps (decisions) to train for"""
    minutes: float | None = None
    """wall-clock budget; training stops at whichever of steps / minutes comes first"""
    seed: int = 0
    """seed of the envs, the pool sampling and the network initialisation"""
    n_envs: int = 8
    """parallel envs feeding PPO"""
    workers: int = 0
    """processes the envs are stepped in, a share each (0: in the trainer's own process);
    on a 2-core machine 2 lets the envs use the second core while PPO runs"""
    save_steps: int = 100_000
    """snapshot the learner into the opponent pool every this many steps"""
    swap_steps: int = 10_000
    """resample the opponents every this many steps"""
    play_against_latest_ratio: float = 0.5
    """probability that a snapshot pick is the newest snapshot"""
    window: int = 10
    """how many of the most recent snapshots stay in the pool"""
    anchors: tuple[str, ...] = ("heuristic:5",)
    """scripted opponents always in the pool"""
    curriculum: tuple[str, ...] = ()
    """scripted ladder whose current rung joins the anchors; climbed by win rate"""
    promote_at: float = 0.5
    """climb the ladder when the recent training win rate vs the current rung reaches this"""
    promote_window: int = 200
    """training games vs the current rung that the promotion rule looks at"""
    anchor_share: float = 0.5
    """probability that a swap picks a scripted anchor instead of a snapshot"""
    dense: str = "sumo"
    """dense (exploration) reward term, a key of DENSE_TERMS ("none": the sparse outcome alone, any arena)"""
    anneal_fraction: float = 0.5
    """dense-to-sparse: alpha falls from 1 to 0 over this share of training (Eq. 1): of
    total_steps, or of minutes when that budget runs out first"""
    stalemate: float = -1.0
    """sparse reward of a draw (Eq. 2: -1)"""
    hidden: tuple[int, ...] = (64, 64)
    """actor and critic hidden layer sizes"""
    learning_rate: float = 3e-4
    """Adam step size of the PPO updates"""
    lr_decay: bool = False
    """decay the step size linearly to 5% of ``learning_rate`` over the budget (steps, or
    minutes when that runs out first)"""
    n_steps: int = 512
    """rollout length per env between PPO updates"""
    batch_size: int = 512
    """PPO minibatch size"""
    n_epochs: int = 4
    """passes over each rollout per PPO update"""
    gamma: float = 0.995
    """discount factor"""
    gae_lambda: float = 0.95
    """GAE lambda of the advantage estimate"""
    ent_coef: float = 0.01
    """entropy bonus weight (exploration)"""
    target: str = "heuristic:5"
    """the opponent the exported (best) snapshot is picked by"""
    eval_games: int = 40
    """games per reference opponent at each evaluation"""
    eval_every: int = 200_000
    """evaluate the greedy learner against the reference opponents every this many steps"""
    finalists: int = 1
    """replay the top this many evaluations against ``target`` on fresh seeds at the end and
    export the best of them (1: export the best evaluation as it is)"""
    final_games: int = 200
    """games per finalist in that replay"""
    elo_games: int = 0
    """games per pairing for the snapshot Elo after training (0: skip)"""
    warm_start: str = ""
    """demonstrator spec (e.g. heuristic:5) whose table-discretised play the actor and
    critic are pretrained on before PPO (learning from demonstration); "" for none"""
    warm_games: int = 200
    """demonstration games (both seats, against the anchors, ladder and random)"""
    warm_epochs: int = 10
    """passes over the demonstrations"""
    lstm: bool = False
    """RecurrentPPO (sb3-contrib, MlpLstmPolicy): an LSTM before the actor and critic MLPs.
    The export is then a Stable-Baselines3 file ``OUT.zip`` (play it as ``sb3:OUT.zip``;
    the loader keeps the LSTM state in the policy object) plus ``OUT.json`` metadata"""
    lstm_hidden: int = 64
    """LSTM units with ``lstm``"""
    out: str = "runs/sumo_selfplay.safetensors"
    """where the checkpoint goes; the learning curve and Elo plots go beside it"""
    name: str = ""
    """friendly name stored in the checkpoint ("": "<Arena> self-play PPO")"""
    log_dir: str | None = None
    """TensorBoard directory (None: no TensorBoard logs; the CLIs default to runs/<arena>_ppo_<seed>_<time>)"""


# The settings the shipped sumo bot (static/bots/sumo_ppo.safetensors) was trained with;
# ``playground train sumo ppo`` starts from these (its "default" preset), so the documented
# command reproduces the shipped file. The "seed-001" preset is the seed's plain self-play:
# the dataclass defaults with every swap picking a past snapshot (a scripted anchor only
# before the first snapshot exists) and each snapshot's Elo rated and plotted at the end.
SEED_001 = {"anchor_share": 0.0, "elo_games": 10}
RECIPES: dict[str, dict[str, Any]] = {
    "sumo": {
        # the second anchor is heuristic:5 with its middle radius held to 0.75-1.25 m: styles a bot
        # trained on plain heuristic:5 seldom beat, though they can be beaten (sumo_ppo.md, "Where it wins")
        "n_envs": 16, "n_steps": 256, "warm_start": "heuristic:5",
        "anchors": ("heuristic:5", "heuristic:5:middle_radius=0.75-1.25"),
        "anchor_share": 0.8, "dense": "sumo_pin", "anneal_fraction": 1.0, "save_steps": 400_000,
        "eval_every": 400_000, "eval_games": 60, "elo_games": 20, "ent_coef": 0.003, "hidden": (128, 128),
        "finalists": 4,
    },
}


def recipe_args(arena: str, preset: str = "default", **overrides: Any) -> SelfPlayArgs:
    """``SelfPlayArgs`` of a preset: "default" is the arena's shipped recipe (``RECIPES``;
    the plain defaults where it has none), "seed-001" the seed's plain self-play (``SEED_001``
    over the dataclass defaults). ``overrides`` (None values ignored) win over both."""
    if preset not in PPO_PRESETS:
        raise ValueError(f"unknown ppo preset {preset!r}; choose one of: {', '.join(PPO_PRESETS)}")
    base = dict(RECIPES.get(arena, {})) if preset == "default" else dict(SEED_001)
    base.update({k: v for k, v in overrides.items() if v is not None})
    return SelfPlayArgs(arena=arena, **base)


PPO_PRESETS = ("default", "seed-001")


# ---------------------------------------------------------------------- the envs
class PoolOpponent:
    """The opponent seat of one env: plays whatever the pool picked, switching at episode starts."""

    def __init__(self, first: Policy):
        self.current = first
        self.pending: Policy | None = None
        self.spec = "pool"

    def reset(self, seed: int | None = None) -> None:
        if self.pending is not None:
            self.current, self.pending = self.pending, None
        self.current.reset(seed)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.current.act(observation)


class _Outcome(gym.Wrapper):
    """Tag each finished episode with the opponent it was played against (for the ladder)."""

    def __init__(self, env: gym.Env, opponent: PoolOpponent):
        super().__init__(env)
        self.opponent = opponent

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            seat = self.env.unwrapped.seat
            w = info.get("winner")
            info["outcome"] = 0 if w is None else (1 if w == seat else -1)
            info["opponent"] = self.opponent.current.spec
        return obs, reward, terminated, truncated, info


def describe(pick) -> tuple:
    """A pool pick as ``SelfPlayEnvs.set_opponent`` takes it (picklable for worker processes)."""
    if isinstance(pick, SnapshotPolicy):
        return ("snapshot", pick.layers if pick.actor is None else pick.actor, pick.spec, pick.step)
    return ("policy", pick.spec)


class SelfPlayEnvs:
    """The learner's envs of one ``ChunkedVecEnv`` worker (or of the trainer's process).

    ``config``: arena, dense term, stalemate reward and the first opponent's spec. Env
    ``i`` plays seat ``i % 2``. The trainer reaches in with ``set_alpha`` (Eq. 1's weight,
    shared by all envs) and ``set_opponent`` (the pool's pick, played from that env's next
    episode).
    """

    def __init__(self, config: dict[str, Any], indices: list[int]):
        from agents.gym_env import SingleSeatEnv

        self.arena = config["arena"]
        self.table = arena_class(self.arena).actions.table
        self.alpha = 1.0
        self.offset = {g: k for k, g in enumerate(indices)}
        # every env gets its own opponent objects (heuristics keep per-episode state)
        self.opponents = [PoolOpponent(make_policy(config["first_opponent"], self.arena)) for _ in indices]
        self.own: list[dict[str, Policy]] = [{} for _ in indices]
        self.envs = [
            _Outcome(AnnealedReward(SingleSeatEnv(self.arena, opponent=opp, seat=i % 2), DENSE_TERMS[config["dense"]],
                                    self.schedule, config["stalemate"]), opp)
            for i, opp in zip(indices, self.opponents)
        ]

    def schedule(self) -> float:
        return self.alpha

    def set_alpha(self, alpha: float) -> None:
        self.alpha = float(alpha)

    def set_opponent(self, env: int, pick: tuple) -> None:
        """Each env plays its own instance of the pick: a scripted policy's rng and style, and
        a snapshot's sampling rng, are per episode, so envs must not reseed each other's."""
        k = self.offset[env]
        own = self.own[k]
        if pick[0] == "policy":
            spec = pick[1]
            if spec not in own:
                own[spec] = make_policy(spec, self.arena)
            policy = own[spec]
        else:  # a snapshot, built for this pick: the weights are shared (in one process) or a copy
            # (in a worker), the sampling rng and any LSTM state are the env's own; nothing is
            # cached, so memory does not grow with the snapshots played
            _, net, tag, step = pick
            snap = SnapshotPolicy(net, self.table, tag, step=step)
            policy = snap if isinstance(net, list) else snap.fork()
        self.opponents[k].pending = policy


def export_tensors(layers: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """An actor's layers under ``QPolicy``'s tensor names (greedy argmax over the logits)."""
    tensors = {}
    for i, (w, b) in enumerate(layers[:-1]):
        tensors[f"hidden.{i}.weight"] = w.T
        tensors[f"hidden.{i}.bias"] = b
    tensors["q.weight"], tensors["q.bias"] = layers[-1][0].T, layers[-1][1]
    return tensors


# ---------------------------------------------------------------------- training
def train_selfplay(args: SelfPlayArgs, progress: bool = True, log=None) -> dict:
    """Train, export the checkpoint to ``args.out`` and return a summary dict.

    Summary keys: ``checkpoint`` (and ``out``, a Path), ``steps``, ``seconds``, ``pool`` (the OpponentPool,
    snapshots included), ``evaluation`` (= ``best_results``: EvalResult per reference
    opponent of the exported policy), ``history`` (periodic evaluations), ``best_step``, ``ladder``
    (rung reached), ``promotions`` and, with ``elo_games``, ``elo``.

    ``progress``: a progress bar; ``log``: where the run's lines go (each evaluation with its
    Wilson intervals, the warm start, the finalists), by default ``print`` with the bar and
    nowhere without it.
    """
    log = log if log is not None else (print if progress else None)
    import torch

    from agents.vec_env import ChunkedVecEnv

    torch.set_num_threads(1)
    if args.lstm and args.warm_start:
        raise ValueError("--warm-start trains an MLP actor on single decisions; it is not available with --lstm")
    if args.lstm and args.finalists > 1:
        raise ValueError("--finalists replays MLP snapshots; it is not available with --lstm")
    rollout = args.n_envs * args.n_steps
    if args.total_steps % rollout and not args.minutes:  # PPO learns in whole rollouts: say what will run
        rounded = -(-args.total_steps // rollout) * rollout
        if log:
            log(f"steps rounded up from {args.total_steps:,} to {rounded:,}: PPO learns in whole rollouts "
                  f"of {args.n_envs} envs x {args.n_steps} steps", flush=True)
        args = replace(args, total_steps=rounded)
    started = time.monotonic()  # the wall time includes the warm start
    cls = arena_class(args.arena)
    if args.dense != "none" and DENSE_ARENA.get(args.dense) != args.arena:
        raise ValueError(f"no dense reward {args.dense!r} for {args.arena!r}; known: {sorted(DENSE_TERMS)}")
    rng = np.random.default_rng(args.seed)
    pool = OpponentPool(args, cls.actions.table, rng)
    ladder = Ladder(args.curriculum, args.promote_at, args.promote_window)
    cache: dict[str, Policy] = {}

    def anchor(spec: str) -> Policy:
        if spec not in cache:
            cache[spec] = make_policy(spec, args.arena)
        return cache[spec]

    def refresh_anchors() -> None:
        specs = list(dict.fromkeys(([ladder.current] if ladder.current else []) + list(args.anchors)))
        pool.anchors = [anchor(s) for s in specs]

    refresh_anchors()
    state = {"steps": 0, "alpha": 1.0}
    anneal_steps = max(1, int(args.anneal_fraction * args.total_steps))

    first = ladder.current or (args.anchors[0] if args.anchors else "random")
    config = {"arena": args.arena, "dense": args.dense, "stalemate": args.stalemate, "first_opponent": first}
    venv = ChunkedVecEnv(partial(SelfPlayEnvs, config), args.n_envs, workers=args.workers)
    try:
        return _learn_and_export(args, venv, pool, ladder, refresh_anchors, state, started, anneal_steps,
                                 progress, log)
    finally:  # the env workers must not outlive a failure (or Ctrl-C) in the set-up or the training
        venv.close()


def _learn_and_export(args: SelfPlayArgs, venv, pool: OpponentPool, ladder: Ladder, refresh_anchors, state: dict,
                      started: float, anneal_steps: int, progress: bool, log) -> dict:
    """The PPO model, its warm start, the training loop with the pool, and the export, as the
    named steps below (each takes what it needs and returns what the next ones use)."""
    model = _build_model(args, venv, started)
    warm = _warm_start(args, model, log)
    pool.add(freeze(model), 0)  # the starting policy (after any warm start) opens the pool
    say = _Lines(log)
    evaluate = _Evaluator(args, model, ladder, state, started, say)
    promotions: list[tuple[int, str]] = []
    interrupted = _train_against_pool(args, model, venv, pool, ladder, refresh_anchors, state, started, anneal_steps,
                                      evaluate, promotions, say, progress)
    wall = time.monotonic() - started
    last = state["steps"]
    _finish_training(model, pool, evaluate, last)
    skipped = [what for what, on in (("no finalists' replay", len(evaluate.finalists) > 1),
                                     ("no snapshot Elo", bool(args.elo_games))) if on]
    if interrupted and skipped:  # a stop asked for is not kept waiting
        say(f"  (stopped: {' and '.join(skipped)}; the best evaluation is exported as it is)")
    layers, best_step, replayed = _choose_export(args, evaluate, log, replay=not interrupted)
    training = {
        "steps": last, "exported_step": best_step, "seconds": wall, "args": recorded_args(_jsonable(asdict(args))),
        "ladder": ladder.current, "promotions": promotions, "opponents": pool.history[-50:],
        "warm_start": warm, "finalists": replayed,
    }
    out, results = _export(args, model, layers, best_step, evaluate.best["weights"], evaluate.history, training)
    summary = {
        "checkpoint": str(out), "out": out, "best_results": results, "steps": last, "seconds": wall, "pool": pool, "evaluation": results,
        "history": evaluate.history, "best_step": best_step, "ladder": ladder.current, "promotions": promotions, "finalists": replayed,
        "warm_start": warm, "interrupted": interrupted,
    }
    if args.elo_games and not interrupted:
        summary["elo"] = _rate_the_pool(args, pool, out)
        summary["elo_plot"] = str(elo_plot_path(out))
    summary["check_seconds"] = time.monotonic() - started - wall  # finalists, export check, snapshot Elo
    return summary


def _learning_rate(args: SelfPlayArgs, started: float) -> Callable[[float], float]:
    """The step size SB3 asks for before every update; with ``lr_decay`` the share of the budget
    used decides (of the steps, or of the wall clock when ``minutes`` runs out first)."""

    def learning_rate(progress_remaining: float) -> float:
        if not args.lr_decay:
            return args.learning_rate
        used = 1.0 - progress_remaining
        if args.minutes:
            used = max(used, (time.monotonic() - started) / (args.minutes * 60.0))
        return args.learning_rate * max(0.05, 1.0 - used)

    return learning_rate


def _build_model(args: SelfPlayArgs, venv, started: float):
    """Seed the envs and make the SB3 learner (PPO, or RecurrentPPO with ``lstm``) logging to TensorBoard."""
    import torch
    from stable_baselines3 import PPO

    venv.seed(args.seed)
    policy_kwargs = {"net_arch": list(args.hidden), "activation_fn": torch.nn.ReLU}
    if args.lstm:
        from sb3_contrib import RecurrentPPO as algorithm

        policy_kwargs["lstm_hidden_size"] = args.lstm_hidden
    else:
        algorithm = PPO
    model = algorithm(
        "MlpLstmPolicy" if args.lstm else "MlpPolicy",
        venv,
        learning_rate=_learning_rate(args, started),
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        ent_coef=args.ent_coef,
        policy_kwargs=policy_kwargs,
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    model.set_logger(tensorboard_logger(args.log_dir))
    return model


def _warm_start(args: SelfPlayArgs, model, log) -> dict | None:
    """With ``warm_start``, pretrain the actor and critic on the demonstrator's table play
    (``agents.selfplay_warm_start``); its sample count and accuracy, or None."""
    if not args.warm_start:
        return None
    opps = list(dict.fromkeys([*(args.anchors or ()), *(args.curriculum or ()), "random"]))
    try:
        warm = pretrain(model, *collect_demonstrations(args, opps), epochs=args.warm_epochs, seed=args.seed)
    except KeyboardInterrupt:  # nothing learnt yet that is worth a file: say so, then stop
        print("\ninterrupted during the warm start, before any training: no checkpoint written", flush=True)
        raise
    if log:
        log(f"warm start from {args.warm_start}: {warm['samples']} samples, accuracy {warm['accuracy']:.0%}")
    return warm


class _Lines:
    """Where the run's lines go: above the progress bar while it runs (``bar``), else to ``log``."""

    def __init__(self, log):
        self.log = log
        self.bar = None

    def __call__(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line)
        elif self.log:
            self.log(line)


class _Evaluator:
    """Greedy games of the learner against the references, and their record: the learning
    curve (``history``), the best evaluation so far (``best``, the export unless finalists are
    replayed) and, with ``finalists`` > 1, the top few (``finalists``)."""

    def __init__(self, args: SelfPlayArgs, model, ladder: Ladder, state: dict, started: float, say: _Lines):
        self.args, self.model, self.ladder, self.state, self.started, self.say = args, model, ladder, state, started, say
        self.table = arena_class(args.arena).actions.table
        self.history: list[dict] = []
        self.best = {"key": None, "layers": None, "step": 0, "results": None, "weights": None}
        self.finalists: list[tuple[tuple, int, list]] = []  # the top evaluations, replayed on fresh seeds at the end

    def __call__(self, t: int, final: bool = False) -> dict:
        """Evaluate at step ``t``: the learning curve, TensorBoard, the best so far."""
        from agents.evaluation import evaluate_many, overall_score

        args, model, best, finalists = self.args, self.model, self.best, self.finalists
        layers = freeze(model)
        policy = SnapshotPolicy(layers, self.table, f"learner@{t}", greedy=True, step=t)
        refs = list(dict.fromkeys([*REFERENCES, args.target]))
        results = evaluate_many(args.arena, policy, tuple(refs), games=args.eval_games, seed=10_000)
        for k, v in results.items():
            lo, hi = v.interval
            model.logger.record(f"charts/eval_win_rate/{k}", v.win_rate)
            model.logger.record(f"charts/eval_wilson_low/{k}", lo)
            model.logger.record(f"charts/eval_wilson_high/{k}", hi)
        if final:  # after learn(): nothing else dumps these
            model.logger.dump(t)
        self.say(f"{'last ' if final else ''}evaluation @ {t:,} steps ({args.eval_games} games each): "
                 + "; ".join(str(v) for v in results.values()))
        row = {"step": t, "seconds": time.monotonic() - self.started, "alpha": self.state["alpha"],
               "ladder": self.ladder.current, "results": {k: v.as_dict() for k, v in results.items()}}
        self.history.append(row)
        key = (results[args.target].win_rate, overall_score(results))
        if best["key"] is None or key > best["key"]:
            best.update(key=key, layers=layers, step=t, results=results)
            if args.lstm:  # the zip export saves the whole model, so keep the weights themselves
                best["weights"] = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
        if not args.lstm and args.finalists > 1:
            finalists.append((key, t, layers))
            finalists.sort(key=lambda f: f[0], reverse=True)
            del finalists[args.finalists:]
        return results


def _train_against_pool(args: SelfPlayArgs, model, venv, pool: OpponentPool, ladder: Ladder, refresh_anchors,
                        state: dict, started: float, anneal_steps: int, evaluate: _Evaluator,
                        promotions: list[tuple[int, str]], say: _Lines, progress: bool) -> bool:
    """PPO's ``learn`` with the pool run from its callback after every step: Eq. 1's alpha, the
    ladder, snapshots every ``save_steps``, opponent swaps every ``swap_steps``, evaluations
    every ``eval_every``, the wall-clock deadline. True when Ctrl-C stopped it (what was learnt is kept)."""
    from stable_baselines3.common.callbacks import BaseCallback

    deadline = started + args.minutes * 60.0 if args.minutes else math.inf

    class PoolCallback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.bar = None
            self.next_save = args.save_steps
            self.next_swap = args.swap_steps
            self.next_eval = args.eval_every
            self.games: deque[float] = deque(maxlen=400)

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                # a timed run's step budget is a placeholder: no total, so no made-up ETA
                self.bar = tqdm(total=None if args.minutes else args.total_steps, unit="step", desc=f"self-play {args.arena}")
                say.bar = self.bar

        def _on_step(self) -> bool:
            t = self.num_timesteps
            state["steps"] = t
            state["alpha"] = _eq1_alpha(args, t, started, anneal_steps)
            venv.call("set_alpha", state["alpha"])  # read by every env's reward from its next step
            self._count_games(t)
            if self.bar is not None:
                self.bar.update(t - self.bar.n)
            if t >= self.next_save:
                pool.add(freeze(model), t)
                self.next_save += args.save_steps
            if t >= self.next_swap:
                for i in range(args.n_envs):
                    venv.call("set_opponent", i, describe(pool.sample(t)), env=i)
                self.next_swap += args.swap_steps
            if t >= self.next_eval:
                self.next_eval += args.eval_every
                evaluate(t)
                self.logger.record("charts/ladder_level", ladder.level)
                if self.games:
                    self.logger.record("charts/train_win_rate", sum(self.games) / len(self.games))
            return time.monotonic() < deadline

        def _count_games(self, t: int) -> None:
            """The training win rate, and the ladder's promotions, from the games that just ended."""
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done and "outcome" in info:
                    self.games.append(float(info["outcome"] == 1))
                    if ladder.record(info["opponent"], info["outcome"] == 1):
                        promotions.append((t, ladder.current))
                        refresh_anchors()
                        say(f"step {t:,}: ladder -> {ladder.current}")

        def _on_rollout_end(self) -> None:
            # once per rollout (SB3 writes its logs after each): Eq. 1's anneal as a curve, not a point per evaluation
            self.logger.record("charts/dense_reward_alpha", state["alpha"])

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
                say.bar = None

    try:
        model.learn(total_timesteps=args.total_steps, callback=PoolCallback(), progress_bar=False)
    except KeyboardInterrupt:  # keep what was learnt; the best checkpoint is written either way
        if say.bar is not None:
            say.bar.close()
            say.bar = None
        say(f"\ninterrupted at {state['steps']:,} steps; evaluating and keeping the best snapshot so far")
        return True
    return False


def _eq1_alpha(args: SelfPlayArgs, t: int, started: float, anneal_steps: int) -> float:
    """Eq. 1's alpha at step ``t``: it anneals from 1 to 0 over a share of the budget, of the
    steps or of the wall time when that ends first."""
    done = t / anneal_steps
    if args.minutes:
        done = max(done, (time.monotonic() - started) / (args.anneal_fraction * args.minutes * 60.0 + 1e-9))
    return max(0.0, 1.0 - done)


def _finish_training(model, pool: OpponentPool, evaluate: _Evaluator, last: int) -> None:
    """The last policy joins the pool and is evaluated (unless that just happened at ``last``);
    the TensorBoard events so far are then on disk, whatever happens next."""
    if not pool.snapshots or pool.snapshots[-1].step != last:
        pool.add(freeze(model), last)
    try:
        if not evaluate.history or evaluate.history[-1]["step"] != last:
            evaluate(last, final=True)
    finally:
        model.logger.close()


def _choose_export(args: SelfPlayArgs, evaluate: _Evaluator, log, replay: bool = True) -> tuple[Any, int, list[dict]]:
    """The snapshot to export, as ``(layers, step, finalists replayed)``: the best evaluation or,
    with ``finalists`` > 1 and ``replay``, whichever of the top few wins most when replayed
    against ``target`` on fresh seeds (the best of many short, noisy evaluations flatters itself)."""
    from agents.evaluation import evaluate_many

    layers, best_step = evaluate.best["layers"], evaluate.best["step"]
    if len(evaluate.finalists) <= 1 or not replay:
        return layers, best_step, []

    def final_rate(f) -> float:
        pol = SnapshotPolicy(f[2], evaluate.table, f"snapshot@{f[1]}", greedy=True, step=f[1])
        return evaluate_many(args.arena, pol, (args.target,), games=args.final_games, seed=30_000)[args.target].win_rate

    try:
        rates = [(final_rate(f), f[0], f) for f in evaluate.finalists]
    except KeyboardInterrupt:  # Ctrl-C here still writes the checkpoint: the best evaluation
        rates = []
    replayed = [{"step": f[1], "win_rate": r, "games": args.final_games} for r, _, f in rates]
    if rates:
        _, best_step, layers = max(rates, key=lambda r: (r[0], r[1]))[2]
    if log and rates:
        log("finalists vs " + args.target + f" ({args.final_games} games each): "
              + ", ".join(f"@{f[1]:,} {r:.0%}" for r, _, f in rates) + f"; exporting @{best_step:,}")
    return layers, best_step, replayed


def _export(args: SelfPlayArgs, model, layers, best_step: int, best_weights: dict | None, history: list[dict],
            training: dict) -> tuple[Path, dict]:
    """Measure the chosen snapshot against the references and write it with that measurement
    and ``training`` in its metadata (a greedy ``q_mlp`` checkpoint, or with ``lstm`` the SB3
    file ``OUT.zip`` plus ``OUT.json``), and the learning curve beside it. Returns the file
    written and the measurement."""
    from agents.checkpoint import checkpoint_metadata, save_checkpoint
    from agents.evaluation import evaluate_many, plot_learning_curve

    table = arena_class(args.arena).actions.table
    final = SnapshotPolicy(layers, table, f"snapshot@{best_step}", greedy=True, step=best_step)
    results = evaluate_many(args.arena, final, REFERENCES, games=args.eval_games * 2, seed=20_000)
    out = Path(args.out)
    network = {"type": "q_mlp", "hidden": list(args.hidden), "dueling": False, "outputs": "policy_logits"}
    if args.lstm:
        network = {"type": "sb3_recurrent", "lstm_hidden": args.lstm_hidden, "hidden": list(args.hidden)}
    meta = checkpoint_metadata(
        args.arena,
        "recurrent-ppo-selfplay" if args.lstm else "ppo-selfplay",
        # greedy argmax over the actor's logits acts exactly like a Q-network MLP
        network,
        training=training,
        evaluation={k: v.as_dict() for k, v in results.items()},
        name=args.name or f"{args.arena.capitalize()} self-play PPO",
    )
    if args.lstm:
        # an LSTM needs its state between decisions: ship the SB3 file (sb3:OUT.zip loads it
        # without unpickling) and the metadata beside it
        import json

        model.policy.load_state_dict(best_weights)
        out = out.with_suffix(".zip")
        model.save(out)
        out.with_suffix(".json").write_text(json.dumps(meta, indent=1, default=str))
    else:
        save_checkpoint(out, export_tensors(layers), meta)
    if history:
        plot_learning_curve(history, out.with_suffix(".png"), title=f"{args.arena} self-play PPO",
                            marks=training.get("promotions", ()))  # the ladder's rungs, where it climbed
    return out, results


def elo_plot_path(out: Path) -> Path:
    """Where the snapshots' Elo plot goes: beside the checkpoint, ``NAME_elo.png``."""
    return out.with_name(out.stem + "_elo.png")


def _rate_the_pool(args: SelfPlayArgs, pool: OpponentPool, out: Path) -> list[tuple[str, int | None, float]]:
    """Every snapshot's Elo (``agents.snapshot_elo``), plotted beside the checkpoint and logged to TensorBoard."""
    ratings = rate_snapshots(args.arena, pool, list(dict.fromkeys([*REFERENCES, *args.anchors])), games=args.elo_games)
    plot_elo(ratings, elo_plot_path(out), title=f"{args.arena} self-play PPO: snapshot Elo")
    if args.log_dir:
        log_snapshot_elo(args.log_dir, ratings)
    return ratings


# SB3's names for its training statistics -> the layout the DQN trainer logs (charts/..., losses/...)
SB3_TAGS = {
    "train/loss": "losses/loss",
    "train/value_loss": "losses/value_loss",
    "train/policy_gradient_loss": "losses/policy_loss",
    "train/entropy_loss": "losses/entropy_loss",  # minus the policy entropy, as SB3 logs it
    "train/approx_kl": "losses/approx_kl",
    "train/clip_fraction": "losses/clipfrac",
    "train/explained_variance": "losses/explained_variance",
    "train/learning_rate": "charts/learning_rate",
    "time/fps": "charts/SPS",
}


def default_log_dir(args: SelfPlayArgs) -> str:
    """Where the CLIs put TensorBoard logs unless told: beside the DQN trainer's."""
    return f"runs/{args.arena}_ppo_{args.seed}_{int(time.time())}"


def tensorboard_logger(log_dir: str | None):
    """An SB3 logger writing TensorBoard events to ``log_dir`` under the DQN trainer's tag names,
    or nothing at all when ``log_dir`` is None (SB3's own default makes an empty /tmp/SB3-* folder
    on every run)."""
    from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat

    class TaggedLogger(Logger):
        def record(self, key, value, exclude=None):
            super().record(SB3_TAGS.get(key, key), value, exclude)

        def record_mean(self, key, value, exclude=None):
            super().record_mean(SB3_TAGS.get(key, key), value, exclude)

    return TaggedLogger(folder=log_dir, output_formats=[TensorBoardOutputFormat(log_dir)] if log_dir else [])


def _jsonable(d: dict) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


# ---------------------------------------------------------------------- python -m agents.selfplay
def _field_docs(cls) -> dict[str, str]:
    """The string literal under each dataclass field (how ``SelfPlayArgs`` documents its
    fields), read from the source so ``--help`` can say what every flag does."""
    import ast
    import inspect

    try:
        body = ast.parse(inspect.getsource(cls)).body[0].body
    except (OSError, TypeError):  # no source to read (a frozen or .pyc-only install): flags without help
        return {}
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _parse(argv: list[str] | None = None) -> SelfPlayArgs:
    """Flags from the SelfPlayArgs fields (``--total-steps 4000000 --anchors heuristic:5 ...``)."""
    import argparse
    import dataclasses

    p = argparse.ArgumentParser(prog="python -m agents.selfplay", description=__doc__.splitlines()[0], allow_abbrev=False,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    docs = _field_docs(SelfPlayArgs)
    for f in dataclasses.fields(SelfPlayArgs):
        flag = "--" + f.name.replace("_", "-")
        default = f.default
        help_ = docs.get(f.name, " ").replace("%", "%%")  # argparse formats help with %
        if isinstance(default, tuple):
            kind = int if f.name == "hidden" else str
            p.add_argument(flag, nargs="*", type=kind, default=default, help=help_)
        elif default is None:  # optional values: minutes, log_dir
            p.add_argument(flag, type=float if f.name == "minutes" else str, default=None, help=help_)
        elif isinstance(default, bool):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_)
        else:
            p.add_argument(flag, type=type(default), default=default, help=help_)
    ns = p.parse_args(argv)
    return SelfPlayArgs(**{k: tuple(v) if isinstance(v, list) else v for k, v in vars(ns).items()})


def main(argv: list[str] | None = None) -> dict:
    args = _parse(argv)
    if args.log_dir is None:
        args = replace(args, log_dir=default_log_dir(args))
    with redelivered_interrupts():  # a Ctrl-C that lands in a pymunk finalizer still stops the run
        summary = train_selfplay(args, progress=True)
    print(f"{summary['steps']:,} steps in {summary['seconds'] / 60:.1f} min; exported snapshot @{summary['best_step']:,}")
    for r in summary["evaluation"].values():
        print(f"  {r}")
    for row in summary["history"]:
        print(f"  eval @{row['step']:>9,} ({row['seconds'] / 60:4.1f} min, ladder {row['ladder']}): "
              + ", ".join(f"{k} {v['win_rate']:.0%}" for k, v in row["results"].items()))
    if "elo" in summary:
        for tag, step, e in summary["elo"]:
            print(f"  Elo {tag:>18} {e:+7.0f}")
        snapshots = sum(step is not None for _, step, _ in summary["elo"])
        print(f"  snapshot Elo trend {elo_trend(summary['elo']):+.0f} per 1M steps" if snapshots >= MIN_TREND_SNAPSHOTS
              else f"  snapshot Elo: {snapshots} snapshots, too few for a trend")
    print(f"checkpoint {summary['checkpoint']}")
    return summary


if __name__ == "__main__":
    main()
