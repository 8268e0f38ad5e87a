"""Recorded demonstrations as training rows: the arrays behind bc, dagger, distill and Q-learning.

Recordings come in as anything with ``observations`` (one more row than actions, Minari's
convention), ``actions`` and optionally ``infos`` and ``metadata``, such as
``playground.demos.Demonstration`` (duck-typed: agents never import playground).

- ``demo_arrays(demos)`` / ``demo_episodes(demos)``: training arrays from recorded episodes,
  split at discard cuts (``infos/cut``).
- ``takeover_data(demos, correction_weight)`` -> ``TakeoverData``: DAgger from the UI's
  takeover labels. While "bot drives me" is on (``infos/assisted``, per decision) the bot
  played the seat and the person's decisions are the rows flagged ``infos/takeover``
  (corrections in states the bot led to);
  those rows are labels weighted ``correction_weight``, the bot's own rows are no labels
  (weight 0; they still fill the action history), and ordinary rounds are demonstrations
  (weight 1). A discard cut (``infos/cut``) starts the action history afresh, as an
  episode start does.
- ``check_data(arena, observations, actions)``: the arrays checked against the arena's
  features and controls, with a ``BCDataError`` that says what does not fit.
- ``action_indices`` / ``axes_snapped_to_zero``: how the arena's action table expresses
  recorded controls.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.demo_actions import label_actions
from envs.controls import ActionTable
from envs.registry import arena_class


class BCDataError(ValueError):
    """Training data that cannot be used (empty, wrong shape, another arena's features)."""


SMALL_AXIS = 0.05  # |axis| under this is a stick at rest (pad noise), not movement a table row could lose


def axes_snapped_to_zero(table: ActionTable, actions: np.ndarray) -> dict[str, Any]:
    """How much stick movement the action table drops: the share of decisions with an axis
    at |value| >= ``SMALL_AXIS`` whose row (``label_actions``, what a clone learns) plays that
    axis at 0 -- ``share`` over any axis, ``axes`` per axis. With 3 axis levels every value
    under 0.5 goes: a teacher's small aim corrections vanish from the clone's repertoire."""
    a = np.asarray(actions, np.float32).reshape(-1, table.table.shape[1])
    names = table.controller.axes
    if not len(a) or not names:
        return {"share": 0.0, "axes": {}, "threshold": SMALL_AXIS}
    rows = table.table[label_actions(table, a)[0]][:, :len(names)]
    lost = (np.abs(a[:, :len(names)]) >= SMALL_AXIS) & (rows == 0.0)
    return {"share": round(float(lost.any(axis=1).mean()), 4),
            "axes": {n: round(float(v), 4) for n, v in zip(names, lost.mean(axis=0))}, "threshold": SMALL_AXIS}


def action_indices(arena: str, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest action-table row of each controller vector (as ``ActionTable.nearest``).

    Returns (indices int64[N], L1 distance to that row float32[N]); the distance says how
    well the table expresses what was recorded (0 = exactly a table row).
    """
    cls = arena_class(arena)
    a = np.asarray(actions, np.float32)
    if a.ndim != 2 or a.shape[1] != cls.controller.size:
        raise BCDataError(
            f"actions must have shape (N, {cls.controller.size}) for {cls.name}'s controls "
            f"{list(cls.controller.names)}, got {a.shape}"
        )
    d = np.abs(a[:, None, :] - cls.actions.table[None, :, :]).sum(axis=2)
    idx = np.argmin(d, axis=1)
    return idx.astype(np.int64), d[np.arange(len(a)), idx].astype(np.float32)


def check_data(arena: str, observations, actions) -> tuple[np.ndarray, np.ndarray]:
    cls = arena_class(arena)
    obs = np.asarray(observations, np.float32)
    act = np.asarray(actions, np.float32)
    if obs.ndim != 2 or len(obs) == 0:
        raise BCDataError(f"no training data: observations have shape {obs.shape}, need (N > 0, {len(cls.features)})")
    if obs.shape[1] != len(cls.features):
        raise BCDataError(
            f"observations have {obs.shape[1]} features, {cls.name} has {len(cls.features)} "
            f"(data of another arena?)"
        )
    if len(act) != len(obs):
        raise BCDataError(f"{len(obs)} observations but {len(act)} actions")
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(act))):
        raise BCDataError("observations or actions contain NaN or infinity")
    if act.ndim != 2 or act.shape[1] != cls.controller.size:
        raise BCDataError(
            f"actions must have shape (N, {cls.controller.size}) for {cls.name}'s controls "
            f"{list(cls.controller.names)}, got {act.shape}"
        )
    lo, hi = cls.controller.low, cls.controller.high
    bad = (act < lo - 1e-4) | (act > hi + 1e-4)
    if bad.any():
        row, col = (int(v[0]) for v in np.nonzero(bad))
        raise BCDataError(
            f"{int(bad.any(axis=1).sum())} recorded actions lie outside {cls.name}'s controls, e.g. step {row}: "
            f"{cls.controller.names[col]}={act[row, col]:g} not in [{lo[col]:g}, {hi[col]:g}]; "
            f"the action table cannot express them"
        )
    return obs, act


def demo_arrays(demonstrations) -> tuple[np.ndarray, np.ndarray]:
    """Flat (observations[N, F], actions[N, C]) of recorded episodes: anything with
    ``observations`` (one more row than actions, Minari's convention) and ``actions``,
    such as ``playground.demos.Demonstration``. The final observation of each episode
    (after its last action) is dropped."""
    eps = demo_episodes(demonstrations)
    if not eps:
        raise BCDataError("no training data: no demonstrations given")
    return np.concatenate([o for o, _ in eps]), np.concatenate([a for _, a in eps])


def demo_episodes(demonstrations) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per episode (observations[N, F], actions[N, C]), observations aligned with the actions.
    An episode with discard cuts (``infos/cut``) is split there: the decisions before a
    cut are not what came just before the decision after it, so each piece is its own
    episode for anything that reads the action history."""
    out = []
    for d in demonstrations:
        obs, act = episode_arrays(d)
        cut = step_flags(d, "cut", len(act))
        bounds = [0, *np.flatnonzero(cut[1:]) + 1, len(act)] if cut is not None else [0, len(act)]
        out.extend((obs[a:b], act[a:b]) for a, b in zip(bounds[:-1], bounds[1:]))
    return out


def episode_arrays(d) -> tuple[np.ndarray, np.ndarray]:
    obs, act = np.asarray(d.observations, np.float32), np.asarray(d.actions, np.float32)
    if len(obs) == len(act) + 1:
        obs = obs[:-1]
    if len(obs) != len(act):
        raise BCDataError(f"an episode has {len(obs)} observations for {len(act)} actions")
    return obs, act


def step_flags(demo, key: str, n: int) -> np.ndarray | None:
    """The bool info column ``key`` of a recorded episode, one flag per decision (Minari's
    infos row t+1 describes decision t), or None when the recording has no such column."""
    infos = getattr(demo, "infos", None) or {}
    if key not in infos:
        return None
    v = np.asarray(infos[key], bool)
    v = v[1:] if len(v) == n + 1 else v
    if v.shape != (n,):
        raise BCDataError(f"an episode has {len(v)} {key} flags for {n} actions")
    return v


@dataclass
class TakeoverData:
    """Aggregated demonstrations + takeover corrections (see ``takeover_data``)."""

    observations: np.ndarray  # [N, F]
    actions: np.ndarray  # [N, C] the controls played (the person's, or the bot's in assisted rounds)
    weights: np.ndarray  # [N] 1 demonstration, correction_weight takeover correction, 0 the bot's own
    starts: np.ndarray  # [N] bool, first decision of each episode and of each piece after a discard cut
    summary: dict[str, int]


def is_assisted_round(demo, takeover: np.ndarray) -> bool:
    """A "bot drives me" round in recordings without the per-decision ``infos/assisted``
    column: marked by the session at the round's start (metadata ``extra.assist``), or, in
    recordings made before that mark, any takeover row."""
    meta = getattr(demo, "metadata", None) or {}
    extra = meta.get("extra") if isinstance(meta.get("extra"), dict) else {}
    return bool(extra.get("assist")) or bool(takeover.any())


def takeover_data(demonstrations, correction_weight: float = 3.0, *, keep_bot_rows: bool = False) -> TakeoverData:
    """Rows and weights for DAgger from takeover labels (module doc). Who drove is read per
    decision (``infos/assisted``; older recordings: the whole round, ``is_assisted_round``), so
    switching "bot drives me" mid-round weighs each part right. ``keep_bot_rows``
    counts the bot's own decisions in assisted rounds as labels (weight 1: the person let
    them pass) instead of context only. Raises ``BCDataError`` when no row is a label."""
    if not (correction_weight > 0 and np.isfinite(correction_weight)):
        raise BCDataError(f"correction_weight must be a positive number, got {correction_weight}")
    obs_l, act_l, w_l, st_l = [], [], [], []
    summ = {"episodes": 0, "assisted_episodes": 0, "demonstration_rows": 0, "correction_rows": 0, "bot_rows": 0}
    for d in demonstrations:
        obs, act = episode_arrays(d)
        n = len(act)
        if not n:
            continue
        tk = step_flags(d, "takeover", n)
        tk = np.zeros(n, bool) if tk is None else tk
        assisted = step_flags(d, "assisted", n)
        if assisted is None:
            assisted = np.full(n, is_assisted_round(d, tk))
        assisted = assisted | tk  # a takeover row is always the person correcting a bot
        bot = assisted & ~tk
        summ["episodes"] += 1
        summ["assisted_episodes"] += int(assisted.any())
        summ["correction_rows"] += int(tk.sum())
        summ["bot_rows"] += int(bot.sum())
        summ["demonstration_rows"] += int((~assisted).sum())
        w = np.where(tk, correction_weight, np.where(bot, 1.0 if keep_bot_rows else 0.0, 1.0))
        cut = step_flags(d, "cut", n)
        st = np.zeros(n, bool) if cut is None else cut.copy()  # a cut breaks the action history
        st[0] = True
        obs_l.append(obs)
        act_l.append(act)
        w_l.append(w.astype(np.float32))
        st_l.append(st)
    if not obs_l:
        raise BCDataError("no training data: the recordings hold no decisions")
    weights = np.concatenate(w_l)
    if not (weights > 0).any():
        raise BCDataError(
            f"nothing to learn from: the {summ['assisted_episodes']} recorded rounds are all 'bot drives me' rounds "
            f"without a takeover (hold the takeover key to correct the bot, or record rounds you drive yourself)")
    return TakeoverData(np.concatenate(obs_l), np.concatenate(act_l), weights, np.concatenate(st_l), summ)
