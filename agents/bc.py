"""Behavioural cloning and DAgger: a policy from (observation, controller values) pairs.

Entry points (plain functions, numpy in, a usable policy out):

- ``train_bc(arena, observations, actions, ...)`` -> ``BCResult``: the recorded controller
  values are mapped to the nearest row of an action table (the arena's fixed one, or the
  demonstrations' own combinations from ``agents.demo_actions.extract_table``, stored in
  the checkpoint) and an MLP (Linear -> BatchNorm -> ReLU per hidden layer)
  is trained with cross-entropy on those row indices. Options: the last n actions as
  extra one-hot input (``history``), split heads (``heads="split"``: the axes' combinations
  from one wide hidden layer, the buttons' from a small MLP, seed 000_), per-row weights. On export the batch-norm
  statistics are **folded into the linear layers**, so the checkpoint is a plain
  ``q_mlp`` (``hidden.{i}.weight/bias`` + ``q.weight/bias``, argmax over the logits) that
  ``agents.checkpoint.QPolicy`` / ``make_policy(path, arena)`` load everywhere.
- ``dagger(arena, expert_spec, rounds, ...)`` -> ``BCResult``: the learner plays, the expert
  (any policy spec, usually a heuristic) labels every state the learner visits, the
  labelled states join the aggregate dataset and the learner is retrained. The other
  expert, a person correcting the bot in the UI, comes in through ``takeover_data``.
- ``SamplingPolicy(checkpoint)`` / ``sampling_policy_from_spec``: the same checkpoint, acting by
  sampling softmax(logits / T) instead of argmax (spec ``distilled:PATH`` or ``bc:PATH`` once
  registered); ``make_policy(PATH)`` gives the greedy argmax policy.
- ``collect(arena, actor, opponent, games, ...)``: play games and return the actor's
  observations with the actions of a labeller (the actor itself by default), plus a
  kill/death tally; the Markov bootstrap uses it too.
- ``kill_death(arena, policy, opponent, pairs)``: kills, deaths and games against an opponent.

Recorded episodes become these arrays in ``agents.demo_data`` (``demo_episodes``, and
``takeover_data`` for the UI's takeover corrections, trained as
``train_bc(..., sample_weight=data.weights, starts=data.starts)``).

The policies act over table rows; ``continuous=True`` adds tanh/sigmoid heads over the raw
controls (``ControlPolicy``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoint import MAX_HISTORY, Checkpoint, CheckpointError, QPolicy, checkpoint_metadata, save_checkpoint
from agents.demo_actions import (
    DEFAULT_AXIS_LEVELS,
    check_expressible,
    history_features,
    label_actions,
    previous_actions,
    resolve_table,
    table_doc,
)
from agents.demo_data import BCDataError, check_data
from agents.policy import Policy
from envs.arena import DECISION_INTERVAL
from envs.controls import ActionTable
from envs.registry import arena_class


@dataclass
class BCResult:
    """What a trainer returns: the greedy policy, its checkpoint parts, and training stats."""

    policy: QPolicy
    tensors: dict[str, np.ndarray]
    metadata: dict[str, Any]
    path: Path | None = None
    stats: dict[str, Any] = field(default_factory=dict)

    def control_policy(self) -> ControlPolicy:
        """The continuous heads' policy (only for ``train_bc(..., continuous=True)``)."""
        ckpt = Checkpoint(self.path or Path("<memory>"), self.metadata, self.tensors)
        return ControlPolicy(ckpt, spec=f"bc:{self.path}" if self.path else self.policy.spec)

    def sampling_policy(self, temperature: float | None = None) -> SamplingPolicy:
        """The same network acting by sampling softmax(logits / T) (see ``SamplingPolicy``)."""
        ckpt = Checkpoint(self.path or Path("<memory>"), self.metadata, self.tensors)
        return SamplingPolicy(ckpt, spec=f"distilled:{self.path}" if self.path else self.policy.spec,
                              temperature=temperature)


# ---------------------------------------------------------------------- the network
def _build_net(n_in: int, hidden: tuple[int, ...], n_out: int, batch_norm: bool):
    import torch.nn as nn

    layers: list[nn.Module] = []
    prev = n_in
    for h in hidden:
        layers.append(nn.Linear(prev, h))
        if batch_norm:
            layers.append(nn.BatchNorm1d(h))
        layers.append(nn.ReLU())
        prev = h
    layers.append(nn.Linear(prev, n_out))
    return nn.Sequential(*layers)


STD_FLOOR = 0.05  # input standardisation never scales a feature up by more than 20x


def _fold_input_scaling(w: np.ndarray, b: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights acting on raw inputs x that equal (w, b) acting on (x - mu) / sd."""
    w2 = w / sd[None, :]
    return w2, b - w2 @ mu


def export_tensors(net, hidden: tuple[int, ...], batch_norm: bool) -> dict[str, np.ndarray]:
    """``q_mlp`` tensors of a trained net, batch norm (eval statistics) folded into the linears."""
    import torch.nn as nn

    mods = list(net)
    out: dict[str, np.ndarray] = {}
    i = 0
    for h_i in range(len(hidden)):
        lin = mods[i]
        assert isinstance(lin, nn.Linear)
        w = lin.weight.detach().double().numpy()
        b = lin.bias.detach().double().numpy()
        i += 1
        if batch_norm:
            bn = mods[i]
            assert isinstance(bn, nn.BatchNorm1d)
            s = bn.weight.detach().double().numpy() / np.sqrt(bn.running_var.detach().double().numpy() + bn.eps)
            w = w * s[:, None]
            b = (b - bn.running_mean.detach().double().numpy()) * s + bn.bias.detach().double().numpy()
            i += 1
        i += 1  # ReLU
        out[f"hidden.{h_i}.weight"] = w.astype(np.float32)
        out[f"hidden.{h_i}.bias"] = b.astype(np.float32)
    last = mods[i]
    out["q.weight"] = last.weight.detach().numpy().astype(np.float32)
    out["q.bias"] = last.bias.detach().numpy().astype(np.float32)
    return out


def _class_weights(labels: np.ndarray, n_classes: int, class_balance: float):
    """Per-class loss weights ``(N / count) ** class_balance``, normalised to mean 1 per sample."""
    import torch

    counts = np.bincount(labels, minlength=n_classes).astype(np.float64)
    cw = np.where(counts > 0, (counts.sum() / np.maximum(counts, 1.0)) ** float(class_balance), 0.0)
    cw = cw / (cw * counts).sum() * counts.sum()
    return torch.tensor(cw, dtype=torch.float32)


def _weighted_ce(logits, y, class_w, sample_w):
    """Cross-entropy weighted per class and per sample (= ``F.cross_entropy(weight=...)`` when
    every sample weight is 1)."""
    import torch.nn.functional as F

    per = F.cross_entropy(logits, y, weight=class_w, reduction="none")
    return (per * sample_w).sum() / (class_w[y] * sample_w).sum()


def _combos(part: np.ndarray) -> np.ndarray:
    """Index of each row's distinct combination (first-seen order) in ``part`` ``[K, c]``."""
    seen: dict[tuple, int] = {}
    return np.asarray([seen.setdefault(tuple(r), len(seen)) for r in part.tolist()], np.int64)


def train_bc(
    arena: str,
    observations: np.ndarray,
    actions: np.ndarray,
    *,
    hidden: tuple[int, ...] = (128, 128),
    epochs: int = 30,
    seed: int = 0,
    batch_size: int = 256,
    lr: float = 2e-3,
    weight_decay: float = 1e-5,
    batch_norm: bool = True,
    class_balance: float = 0.5,
    continuous: bool = False,
    control_weight: float = 10.0,
    standardize: bool = True,
    path: str | Path | None = None,
    algorithm: str = "bc",
    name: str | None = None,
    training_info: dict[str, Any] | None = None,
    threads: int | None = 1,
    table: ActionTable | None = None,
    table_source: str = "fixed",
    history: int = 0,
    starts: np.ndarray | None = None,
    executed: np.ndarray | None = None,
    sample_weight: np.ndarray | None = None,
    heads: str = "single",
    discrete_hidden: tuple[int, ...] = (32, 32),
    progress: Callable[[int, int, float], None] | None = None,
) -> BCResult:
    """Behavioural cloning: fit an MLP classifier of action-table rows to (obs, controls) pairs.

    ``observations`` is float32 ``[N, F]`` (the arena's features), ``actions`` ``[N, C]``
    controller values (recorded clean controls); each action becomes its nearest row of
    ``table`` (default the arena's fixed table; ``agents.demo_actions.extract_table`` gives
    the demonstrations' own, stored in the checkpoint with ``table_source``). Inputs are standardised (z-scores, std floored at ``STD_FLOOR``; folded into the
    first layer on export, so the checkpoint reads raw observations). Training: Adam on
    cross-entropy weighted by ``(N / count(row)) ** class_balance``
    (0 = plain, 1 = fully balanced: rare rows such as full turns matter) and by
    ``sample_weight`` (e.g. takeover corrections counted more), cosine-decayed learning rate, batch norm after
    every hidden linear layer; the batch norm is folded into the weights on export.
    With ``history`` = n > 0 the net also reads the one-hot rows of the n actions taken
    before each decision (within its episode: ``starts`` marks episode starts; the rows
    taken are those of ``executed`` controls when they differ from the labels, as in
    DAgger); the policy keeps that history at play time.
    ``heads="split"`` (seed 000_): the axes' combinations come from a net with one wide
    hidden layer (``hidden``), the buttons' combinations from a small MLP
    (``discrete_hidden``); a row's logit is the sum of both log-softmaxes (network
    ``split_mlp``). ``heads="single"``: one MLP over the rows (``q_mlp``).
    With ``continuous``, two more heads share the hidden layers: the controller's axes
    (tanh, MSE against the recorded values) and its buttons (sigmoid, binary cross-entropy);
    the losses are summed, the two control losses weighted by ``control_weight``. Their tensors (``axes.*``, ``buttons.*``) ride along in the
    same checkpoint: ``make_policy(path)`` still acts from the table head, ``ControlPolicy``
    from the continuous heads (recorded controls that no table row expresses, such as a
    proportional turn while moving, are imitated as recorded).
    With ``path`` (``*.safetensors``) the checkpoint is written atomically, algorithm
    ``algorithm`` ("bc"), network ``{"type": "q_mlp", "hidden": [...]}``; it loads with
    ``make_policy(path, arena)``. Raises ``BCDataError`` for empty or mismatched data.
    ``progress(epochs_done, epochs, mean_loss_of_that_epoch)`` is called after every epoch
    (for a progress bar).
    """
    import torch
    import torch.nn.functional as F

    if threads:
        torch.set_num_threads(threads)
    obs, act = check_data(arena, observations, actions)
    cls = arena_class(arena)
    table = table or cls.actions
    if heads not in ("single", "split"):
        raise ValueError(f"heads must be 'single' or 'split', got {heads!r}")
    if heads == "split" and continuous:
        raise ValueError("continuous heads ride on the single MLP; use heads='single' with continuous=True")
    if not 0 <= history <= MAX_HISTORY:
        raise ValueError(f"history must be 0..{MAX_HISTORY} decisions (under a second at 30/s), got {history}")
    if history and starts is None:
        raise ValueError("history > 0 needs starts (True at each episode's first decision): "
                         "without them the history would run on across episodes")
    labels, dist = label_actions(table, act)
    n_rows = len(table)
    hidden = tuple(int(h) for h in hidden)
    discrete_hidden = tuple(int(h) for h in discrete_hidden)
    if epochs < 1:
        raise ValueError(f"epochs must be at least 1, got {epochs}")
    n = len(obs)
    sw = np.ones(n, np.float32) if sample_weight is None else np.asarray(sample_weight, np.float32)
    if sw.shape != (n,) or not np.all(np.isfinite(sw)) or sw.min() < 0 or sw.sum() <= 0:
        raise BCDataError(f"sample_weight must be {n} finite non-negative numbers, not all zero "
                          f"(no row left to learn from)")
    start = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    if standardize:  # z-scored inputs (folded into the first layer on export)
        mu = obs.mean(axis=0).astype(np.float64)
        sd = np.maximum(obs.std(axis=0).astype(np.float64), STD_FLOOR)
    else:
        mu, sd = np.zeros(obs.shape[1]), np.ones(obs.shape[1])
    x = ((obs - mu) / sd).astype(np.float32)
    if history:
        taken = labels if executed is None else label_actions(table, check_data(arena, obs, executed)[1])[0]
        x = np.concatenate([x, history_features(previous_actions(taken, starts, history), n_rows)], axis=1)
        mu = np.concatenate([mu, np.zeros(history * n_rows)])  # one-hot inputs stay as they are
        sd = np.concatenate([sd, np.ones(history * n_rows)])
    if sample_weight is not None and (sw == 0).any():  # rows kept only as history context, never as labels
        keep = sw > 0
        x, labels, dist, act, sw = x[keep], labels[keep], dist[keep], act[keep], sw[keep]
        n = len(x)
    n_in = x.shape[1]
    x_all = torch.from_numpy(x)
    sw_all = torch.from_numpy(sw)
    n_axes, n_buttons = len(cls.controller.axes), len(cls.controller.buttons)
    if heads == "split":
        motion_of_row, buttons_of_row = _combos(table.table[:, :n_axes]), _combos(table.table[:, n_axes:])
        nets = {"motion.": (_build_net(n_in, hidden, int(motion_of_row.max()) + 1, batch_norm), hidden, motion_of_row),
                "discrete.": (_build_net(n_in, discrete_hidden, int(buttons_of_row.max()) + 1, batch_norm),
                              discrete_hidden, buttons_of_row)}
    else:
        nets = {"": (_build_net(n_in, hidden, n_rows, batch_norm), hidden, np.arange(n_rows))}
    targets = {k: torch.from_numpy(of_row[labels]) for k, (_, _, of_row) in nets.items()}
    weights = {k: _class_weights(of_row[labels], int(of_row.max()) + 1, class_balance) for k, (_, _, of_row) in nets.items()}
    params = [p for net, _, _ in nets.values() for p in net.parameters()]
    net = nets[""][0] if heads == "single" else None
    if continuous:
        extra = torch.nn.Linear(hidden[-1] if hidden else n_in, n_axes + n_buttons)
        params += list(extra.parameters())
        trunk = net[:-1]
        ax_all = torch.from_numpy(act[:, :n_axes].copy())
        bt_all = torch.from_numpy(np.clip(act[:, n_axes:], 0.0, 1.0).copy())
    opt = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    bs = max(2, min(batch_size, n))  # batch norm needs two samples per batch
    steps_per_epoch = max(1, n // bs)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch)
    for m, _, _ in nets.values():
        m.train()
    losses = []
    for _ in range(epochs):
        perm = torch.from_numpy(rng.permutation(n))
        total = 0.0
        for s in range(steps_per_epoch):
            b = perm[s * bs:(s + 1) * bs]
            if continuous:
                h = trunk(x_all[b])
                e = extra(h)
                loss = (_weighted_ce(net[-1](h), targets[""][b], weights[""], sw_all[b])
                        + control_weight * F.mse_loss(torch.tanh(e[:, :n_axes]), ax_all[b])
                        + control_weight * F.binary_cross_entropy_with_logits(e[:, n_axes:], bt_all[b]))
            else:
                loss = sum(_weighted_ce(m(x_all[b]), targets[k][b], weights[k], sw_all[b]) for k, (m, _, _) in nets.items())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach())
        losses.append(total / steps_per_epoch)
        if progress is not None:
            progress(len(losses), epochs, losses[-1])
    for m, _, _ in nets.values():
        m.eval()
    with torch.no_grad():
        if heads == "split":
            lm = torch.log_softmax(nets["motion."][0](x_all), dim=1)[:, torch.from_numpy(nets["motion."][2])]
            ld = torch.log_softmax(nets["discrete."][0](x_all), dim=1)[:, torch.from_numpy(nets["discrete."][2])]
            pred = (lm + ld).argmax(dim=1).numpy()
        else:
            pred = net(x_all).argmax(dim=1).numpy()
    control_fit = {}
    if continuous:
        extra = extra.eval()
        with torch.no_grad():  # how well the heads the bot plays fit the recorded controls
            e = extra(trunk(x_all))
            control_fit = {"axes_mse": round(float(F.mse_loss(torch.tanh(e[:, :n_axes]), ax_all)), 5),
                           "buttons_accuracy": round(float(((e[:, n_axes:] > 0).float() == (bt_all > 0.5).float())
                                                           .float().mean()), 4)}
    seconds = time.perf_counter() - start
    tensors: dict[str, np.ndarray] = {}
    for prefix, (m, hid, _) in nets.items():
        part = export_tensors(m, hid, batch_norm)
        first = "hidden.0" if hid else "q"
        w0, b0 = _fold_input_scaling(part[f"{first}.weight"].astype(np.float64), part[f"{first}.bias"].astype(np.float64), mu, sd)
        part[f"{first}.weight"], part[f"{first}.bias"] = w0.astype(np.float32), b0.astype(np.float32)
        if prefix:  # split heads: motion.hidden.i / motion.out, discrete.hidden.i / discrete.out
            part = {prefix + ("out" + k[1:] if k.startswith("q.") else k): v for k, v in part.items()}
        tensors.update(part)
    if continuous:
        w, bias = extra.weight.detach().double().numpy(), extra.bias.detach().double().numpy()
        if not hidden:
            w, bias = _fold_input_scaling(w, bias, mu, sd)
        tensors.update({"axes.weight": w[:n_axes].astype(np.float32), "axes.bias": bias[:n_axes].astype(np.float32),
                        "buttons.weight": w[n_axes:].astype(np.float32), "buttons.bias": bias[n_axes:].astype(np.float32)})
    stats = {
        "samples": int(n),
        "epochs": int(epochs),
        "seconds": round(seconds, 2),
        "final_loss": round(losses[-1], 4),
        "train_accuracy": round(float((pred == labels).mean()), 4),
        "table_distance_mean": round(float(dist.mean()), 4),
        "exact_table_rows": round(float((dist < 1e-4).mean()), 4),
        "actions": n_rows,
        **control_fit,
    }
    training = {
        **stats,
        "args": {"hidden": list(hidden), "epochs": epochs, "seed": seed, "batch_size": batch_size, "lr": lr,
                 "weight_decay": weight_decay, "batch_norm": batch_norm,
                 "class_balance": class_balance, "continuous": continuous, "standardize": standardize,
                 "history": history, "heads": heads, "action_table": table_source,
                 **({"discrete_hidden": list(discrete_hidden)} if heads == "split" else {}),
                 **({"weighted_samples": int((sw != 1).sum())} if sample_weight is not None else {}),
                 **({"control_weight": control_weight} if continuous else {})},
        **(training_info or {}),
    }
    common = {"dueling": False, "inputs": "obs", "head": "logits", "batch_norm": "folded" if batch_norm else "none",
              "temperature": 1.0, **({"history": history} if history else {})}
    if heads == "split":
        network = {"type": "split_mlp", "motion_hidden": list(hidden), "discrete_hidden": list(discrete_hidden),
                   "motion_of_row": nets["motion."][2].tolist(), "buttons_of_row": nets["discrete."][2].tolist(), **common}
    else:
        network = {"type": "q_mlp", "hidden": list(hidden), **common,
                   **({"control_heads": ["axes", "buttons"]} if continuous else {})}
    stored = None if table is cls.actions else table_doc(table, table_source)
    meta = checkpoint_metadata(cls.name, algorithm, network, training=training, name=name, action_table=stored)
    out_path = save_checkpoint(path, tensors, meta) if path is not None else None
    ckpt = Checkpoint(out_path or Path(f"<{algorithm}>"), meta, tensors)
    spec = str(out_path) if out_path else f"{algorithm}:<memory>"
    return BCResult(QPolicy(ckpt, spec=spec), tensors, meta, out_path, stats)


# ---------------------------------------------------------------------- acting
class SamplingPolicy(QPolicy):
    """A ``q_mlp`` classifier checkpoint that **samples** its action from softmax(logits / T)
    instead of taking the argmax.

    A clone trained on a stochastic teacher (the Markov ensemble, a human) models a
    distribution; the argmax of it is a different, deterministic policy that can freeze in
    a state forever (for instance idling out of sight, where the teacher only waits for a
    while). Sampling reproduces the teacher's mix. ``temperature`` defaults to the
    checkpoint's ``network.temperature`` (1.0 when absent).
    """

    def __init__(self, ckpt: Checkpoint, spec: str | None = None, temperature: float | None = None):
        super().__init__(ckpt, spec=spec)
        t = ckpt.metadata["network"].get("temperature", 1.0) if temperature is None else temperature
        if not (isinstance(t, (int, float)) and t > 0 and np.isfinite(t)):
            raise CheckpointError(f"temperature must be a positive number, got {t!r}")
        self.temperature = float(t)
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.rng = np.random.default_rng(seed)

    def probabilities(self, observation: np.ndarray) -> np.ndarray:
        z = self.q_values(observation) / self.temperature
        p = np.exp(z - z.max())
        return p / p.sum()

    def act(self, observation: np.ndarray) -> np.ndarray:
        cum = np.cumsum(self.probabilities(observation))
        i = min(int(np.searchsorted(cum, self.rng.random() * cum[-1], side="right")), len(self.table) - 1)
        self.remember(i)
        return self.table[i]


class ControlPolicy(QPolicy):
    """A clone with continuous heads (``train_bc(..., continuous=True)``): axes from tanh,
    buttons pressed when their sigmoid exceeds 0.5 -- controller values as recorded, not
    table rows. Deterministic."""

    def __init__(self, ckpt: Checkpoint, spec: str | None = None):
        super().__init__(ckpt, spec=spec)
        t = ckpt.tensors
        where = f"checkpoint {str(ckpt.path)!r}"
        cls = arena_class(ckpt.arena)
        try:
            self.axes = (np.ascontiguousarray(t["axes.weight"].T), t["axes.bias"].copy())
            self.buttons = (np.ascontiguousarray(t["buttons.weight"].T), t["buttons.bias"].copy())
        except KeyError as exc:
            raise CheckpointError(f"{where} has no continuous heads (missing {exc.args[0]!r}); train with continuous=True") from None
        if self.axes[0].shape[1] != len(cls.controller.axes) or self.buttons[0].shape[1] != len(cls.controller.buttons):
            raise CheckpointError(f"{where}: continuous heads do not match {cls.name}'s controls")
        if self.deltas:
            raise CheckpointError(f"{where}: continuous heads need plain observation inputs")

    def act(self, observation: np.ndarray) -> np.ndarray:
        h = self._inputs(observation)
        for w, b in self.layers:
            h = np.maximum(h @ w + b, 0.0)
        axes = np.tanh(h @ self.axes[0] + self.axes[1])
        buttons = (h @ self.buttons[0] + self.buttons[1] > 0.0).astype(np.float32)
        out = np.concatenate([axes, buttons]).astype(np.float32)
        if self.history_len:  # the history holds table rows: the one nearest to what was played
            self.remember(int(np.argmin(np.abs(self.table - out).sum(axis=1))))
        return out


def sampling_policy_from_spec(arena: str, arg: str | None, spec: str) -> QPolicy:
    """``SPEC_KINDS`` factory for ``distilled:PATH`` / ``bc:PATH``: a ``ControlPolicy`` when the
    checkpoint has continuous heads, otherwise a ``SamplingPolicy`` (sampled table rows)."""
    from agents.checkpoint import load_checkpoint

    if not arg:
        kind = spec.partition(":")[0]  # bc or distilled; the example is a shipped file
        raise CheckpointError(f"{spec!r}: give a checkpoint path, e.g. {kind}:static/bots/soccer_bc.safetensors")
    ckpt = load_checkpoint(arg, arena)
    if "axes.weight" in ckpt.tensors:
        return ControlPolicy(ckpt, spec=spec)
    return SamplingPolicy(ckpt, spec=spec)


# ---------------------------------------------------------------------- playing
def collect(
    arena: str,
    actor: Policy,
    opponent: Policy,
    games: int,
    *,
    labeller: Policy | None = None,
    seed: int = 0,
    beta: float = 0.0,
    noise: float = 0.0,
    time_limit: float | None = None,
    trace: dict[str, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
    """Play ``games`` games of ``actor`` against ``opponent`` (seats alternate, game i on
    arena seed ``seed + i``); return the actor's observations ``[N, F]``, the labels
    ``[N, C]`` (the ``labeller``'s controls for each visited state, or the actor's own when
    no labeller is given) and ``{"kills", "deaths", "games", "wins", "losses", "draws"}`` of the actor.

    With ``beta`` > 0 and a labeller, each decision executes the labeller's controls with
    probability ``beta`` instead of the actor's (DAgger's mixture policy). With ``noise`` > 0
    each decision executes a uniformly random action-table row with that probability while
    the clean label is recorded (DART-style: the data then shows how to recover).
    A ``trace`` dict is filled with ``executed`` (the controls played, ``[N, C]``) and
    ``starts`` (True at each game's first decision), which a history-reading learner needs.
    """
    cls = arena_class(arena)
    a = cls(time_limit=time_limit)
    rng = np.random.default_rng(seed)
    obs_out: list[np.ndarray] = []
    lab_out: list[np.ndarray] = []
    exe_out: list[np.ndarray] = []
    starts: list[bool] = []
    kills = deaths = wins = losses = 0
    for g in range(games):
        seat = g % 2
        a.reset(seed + g)
        ss = np.random.SeedSequence(seed + g)
        s_a, s_o, s_l = (int(x.generate_state(1)[0]) for x in ss.spawn(3))
        actor.reset(s_a)
        opponent.reset(s_o)
        if labeller is not None:
            labeller.reset(s_l)
        first = True
        while not a.done:
            o = a.observe(seat)
            # the coins first: when something else drives this decision, a history-reading
            # actor must remember what was executed, not the pick it never played
            expert_drives = labeller is not None and beta > 0 and rng.random() < beta
            noisy = cls.actions.table[int(rng.integers(len(cls.actions)))] if noise > 0 and rng.random() < noise else None
            label = None if labeller is None else np.asarray(labeller.act(o), np.float32)
            executed = noisy if noisy is not None else label if expert_drives else None
            if executed is not None and label is not None and hasattr(actor, "observe_executed"):
                actor.observe_executed(o, executed)  # the actor did not drive this decision
            else:  # without a labeller the actor's own pick is the (clean) label
                pick = np.asarray(actor.act(o), np.float32)
                label = pick if label is None else label
                executed = pick if executed is None else executed
            mine = executed
            obs_out.append(o)
            lab_out.append(label)
            exe_out.append(mine)
            starts.append(first)
            first = False
            theirs = np.asarray(opponent.act(a.observe(1 - seat)), np.float32)
            c0, c1 = (mine, theirs) if seat == 0 else (theirs, mine)
            for _ in range(DECISION_INTERVAL):
                for e in a.step(c0, c1):
                    if e.kind == "kill":
                        if e.seat == seat:
                            kills += 1
                        else:
                            deaths += 1
                if a.done:
                    break
        wins += a.winner == seat
        losses += a.winner == 1 - seat
    n_f = len(cls.features)
    obs_arr = np.asarray(obs_out, np.float32).reshape(-1, n_f)
    lab_arr = np.asarray(lab_out, np.float32).reshape(-1, cls.controller.size)
    if trace is not None:
        trace["executed"] = np.asarray(exe_out, np.float32).reshape(-1, cls.controller.size)
        trace["starts"] = np.asarray(starts, bool)
    return obs_arr, lab_arr, {"kills": kills, "deaths": deaths, "games": games, "wins": int(wins), "losses": int(losses),
                              "draws": games - int(wins) - int(losses)}


def kill_death(arena: str, policy: Policy, opponent: Policy | str, pairs: int, *, seed: int = 1_000_000) -> dict[str, Any]:
    """Kills, deaths, wins/losses/draws of ``policy`` over ``pairs`` seeded pairs of games
    (``agents.play.play_pair``: both seats on each seed) against ``opponent``.

    ``kd`` is kills / max(deaths, 1) (so a deathless run still gets a finite ratio).
    """
    from agents.play import play_pair
    from agents.specs import make_policy

    opp = make_policy(opponent, arena) if isinstance(opponent, str) else opponent
    k = d = w = lo = dr = 0
    for i in range(pairs):
        for r in play_pair(arena, policy, opp, seed + i):
            k += r.events.get("kill:A", 0)
            d += r.events.get("kill:B", 0)
            if r.winner == "A":
                w += 1
            elif r.winner == "B":
                lo += 1
            else:
                dr += 1
    return {"games": 2 * pairs, "kills": k, "deaths": d, "kd": k / max(d, 1), "wins": w, "losses": lo, "draws": dr}


def dagger(
    arena: str,
    expert_spec: str,
    rounds: int,
    *,
    observations: np.ndarray | None = None,
    actions: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    starts: np.ndarray | None = None,
    opponent: str = "heuristic:3",
    games_per_round: int = 10,
    initial_games: int = 10,
    beta0: float = 0.5,
    hidden: tuple[int, ...] = (128, 128),
    epochs: int = 20,
    seed: int = 0,
    path: str | Path | None = None,
    name: str | None = None,
    log=None,
    action_table: str | None = None,
    axis_levels: int = DEFAULT_AXIS_LEVELS,
    max_unexpressed: float = 1.0,
    **train_kwargs: Any,
) -> BCResult:
    """DAgger: rounds of "the learner plays, the expert labels, retrain on the aggregate".

    Starts from the given demonstrations (``observations``/``actions``, optionally with
    per-row ``weights`` and episode ``starts``, e.g. ``takeover_data`` output), or, without
    them, from ``initial_games`` games of the expert itself. Round ``r`` (1..rounds) plays
    ``games_per_round`` games against ``opponent`` with the mixture policy that executes the
    expert's controls with probability ``beta0 ** r`` and the learner's otherwise; every
    visited state is labelled with the expert's controls (weight 1). The final learner is returned
    (and written to ``path`` if given, algorithm "dagger"). ``log(round, stats)`` is called
    after each round when given. ``train_kwargs`` go to ``train_bc`` (``table``, ``history``, ``heads``...).

    The action table: with ``action_table`` (``"fixed"`` / ``"extracted"``) it is resolved
    before every training from all labelled rows so far (``agents.demo_actions.resolve_table``
    with ``axis_levels`` / ``max_unexpressed``; the expert's first games when no
    demonstrations are given), so an extracted table takes in the expert's combinations
    and a fixed one refuses them past ``max_unexpressed``. Otherwise it is
    ``train_kwargs["table"]`` (default the arena's), and more than ``max_unexpressed`` of a
    round's expert labels on combinations no row has raise ``ActionTableError``; up to that
    share they snap to the nearest row (the default, 1.0, always snaps). The learner
    collects with the sampling policy it is played with (``SamplingPolicy``).
    """
    from agents.specs import make_policy

    expert = make_policy(expert_spec, arena)
    opp = make_policy(opponent, arena)
    if observations is None:
        trace: dict[str, np.ndarray] = {}
        obs, act, _ = collect(arena, expert, opp, initial_games, seed=seed, trace=trace)
        starts = trace["starts"]
    else:
        obs, act = check_data(arena, observations, actions)
    w = np.ones(len(obs), np.float32) if weights is None else np.asarray(weights, np.float32)
    if starts is None and train_kwargs.get("history"):
        raise BCDataError("history > 0 needs the episode starts of the given demonstrations (starts=...)")
    st = np.zeros(len(obs), bool) if starts is None else np.asarray(starts, bool)
    if action_table is not None and train_kwargs.get("table") is not None:
        raise ValueError("give action_table (resolved here each round) or table, not both")
    given = train_kwargs.get("table") or arena_class(arena).actions

    def with_table(labels: np.ndarray) -> dict[str, Any]:
        """train_bc keywords with the table this round's learner acts over."""
        if action_table is None:
            return train_kwargs
        table, source = resolve_table(arena, labels, action_table, axis_levels=axis_levels, max_unexpressed=max_unexpressed)
        return {**train_kwargs, "table": table, "table_source": source}

    executed = act
    train_kwargs = {"algorithm": "dagger", "hidden": hidden, "epochs": epochs, **train_kwargs}
    history = []
    result = train_bc(arena, obs, act, seed=seed, sample_weight=w, starts=st, **with_table(act[w > 0]))
    for r in range(1, rounds + 1):
        trace = {}
        learner = result.control_policy() if "axes.weight" in result.tensors else result.sampling_policy()
        new_obs, new_act, tally = collect(
            arena, learner, opp, games_per_round, labeller=expert,
            seed=seed + 10_000 * r, beta=beta0 ** r, trace=trace,
        )
        if action_table is None:  # a table fixed by the caller: the expert's labels must fit it
            check_expressible(arena, given, new_act, max_unexpressed, axis_levels=axis_levels,
                              what=f"the clone's given action table ({len(given)} rows)",
                              subject=f"decisions {expert_spec} labelled in round {r}",
                              remedy="resolve the table each round (action_table='extracted'), or snap them to the nearest row")
        obs, act = np.concatenate([obs, new_obs]), np.concatenate([act, new_act])
        executed = np.concatenate([executed, trace["executed"]])
        w = np.concatenate([w, np.ones(len(new_obs), np.float32)])
        st = np.concatenate([st, trace["starts"]])
        last = r == rounds
        result = train_bc(
            arena, obs, act, seed=seed + r, path=path if last else None, name=name, sample_weight=w, starts=st,
            executed=executed,
            training_info={"dagger": {"expert": expert_spec, "rounds": rounds, "opponent": opponent,
                                      "games_per_round": games_per_round, "history": history + [tally]}},
            **with_table(act[w > 0]),
        )
        history.append(tally)
        if log is not None:
            log(r, {**tally, "samples": int(len(obs)), **result.stats})
    if rounds == 0 and path is not None:
        result = train_bc(arena, obs, act, seed=seed, path=path, name=name, sample_weight=w, starts=st,
                          **with_table(act[w > 0]))
    return result
