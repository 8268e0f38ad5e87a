"""The Markov ensemble + rules + bootstrap + distillation pipeline (seed 000_…).

A **Markov ensemble** is a back-off n-gram model of the demonstrated actions:

- actions are rows of an action table: the arena's fixed one, or (``action_table=
  "extracted"``) the control combinations that occur in the demonstrations
  (``agents.demo_actions.extract_table``, stored in the ensemble file); each recorded
  control vector becomes its nearest row;
- a **context** at level ``(bits, h)`` is the state quantised at that resolution (each
  selected, normalised feature cut into ``2 ** bits`` equal bins; flags stay 0/1) plus the
  ``h`` most recent actions of the agent (``h`` decisions, well below a second at 30/s);
- levels go from fine to coarse (neither bits nor history grows from one level to the next;
  ``MarkovEnsemble`` refuses any other order, in which a coarse level would answer for the
  finer ones after it); the ensemble counts, for every level, which actions
  followed each context in the demonstrations;
- inference looks up the **finest** level whose context was seen (at least ``min_count``
  times) and samples one of the actions recorded there, in proportion to their counts;
- the coarsest levels can be trimmed (``trim``); what the trimmed ensemble cannot answer
  goes to the **rules**: turn to and approach the rival, fire when the rival is in the
  fire cone, reload an empty magazine, and never push into a blocked direction (shooter's
  ``blocked_*`` flags; sampled actions that push into a blocked direction are re-drawn
  among the context's other actions, or handed to a coarser level / the rules).

Bins are nested: level ``bits`` is the finest quantisation shifted right, so one
quantisation per decision serves every level.

Entry points: ``fit_markov(arena, episodes, ...)`` -> ``MarkovEnsemble``;
``MarkovPolicy(ensemble)`` (the Policy protocol); ``ensemble.save(path)`` /
``load_markov(path, arena)`` (plain JSON, never pickle); ``bootstrap(arena, policy, ...)``
(the ensemble + rules agent plays to generate more (obs, action) pairs);
``distill(arena, episodes, ...)`` (an MLP trained on demonstrations + bootstrap, exported
as a ``q_mlp`` checkpoint like ``agents.bc.train_bc``). Play the distilled net with
``agents.bc.SamplingPolicy`` (softmax sampling; spec ``distilled:PATH``): it models the
stochastic ensemble, and its argmax freezes in states where the ensemble only pauses.

Measured (issue 6 bars; 5 minutes of ``heuristic:5`` vs ``heuristic:3`` on shooter from
``playground demos generate``, 9,101 decisions; evaluation on 50 seeded pairs vs heuristic:3):
teacher 100 kills / 0 deaths (500/0 over 500 games); Markov ensemble + rules 99/1;
distilled (bootstrap 10x, one hidden layer of 256) sampled 100/0 and 99/1 (two seeds;
497/3 over 500 games), argmax 89/5 and 86/8; about 15 s CPU for fit + bootstrap +
training. Ensemble inference about 20-30 us per decision.

Action table, history and heads (same data; ``playground train shooter distill --demos D
--bootstrap 10 --seed 1 --action-table T --history N --heads H`` then ``playground eval
shooter distilled:PATH heuristic:3 --games 100 --style D``; CPU = user + sys of the whole
train command, evaluation games included; 500-game K/D from ``kill_death`` over 250 pairs,
training seed 0; style = overall Jensen-Shannon divergence, teacher 0.014, DQN 0.498):

=====================  ==============  ===========  =====  =======  ==============
table, heads, history  100 games W/L   s per game   style  CPU s    500 games K/D
=====================  ==============  ===========  =====  =======  ==============
fixed, single, 0       99 / 1          6.3          0.112  17.0     496 / 4
extracted, single, 0   100 / 0         5.0          0.116  17.4     496 / 5
extracted, split, 0    100 / 0         5.9          0.127  19.3     499 / 0
fixed, split, 0        99 / 0          7.4          0.140  20.1     (not run)
extracted, split, 4    99 / 1          5.2          0.138  21.8     497 / 3
extracted, single, 4   97 / 2          6.2          0.119  18.3     (not run)
fixed, split, 4        100 / 0         5.9          0.143  21.5     (not run)
=====================  ==============  ===========  =====  =======  ==============

(teacher: 5.1 s per game.) Every variant meets the bars (K/D at least 60 % of the teacher's
on 50 pairs except extracted/single/4, whose 2 deaths in 100 games put its ratio at 49 %;
CPU far under 2 minutes; style far below the DQN's). The extracted table (22 rows: diagonal
and sprinting moves the fixed table lacks; 18 % of this teacher's decisions are no fixed
row) is the CLI default: the same skill and style, kills at the teacher's pace, and a
person's combinations survive. Split heads and the action history did not improve style
here, so ``single`` and 0 stay the defaults. (Training seed 1, 500 games: extracted/single/0
497 / 3, fixed/single/0 496 / 4.) The CPU column is from the day it was measured: on
2026-12-14 a review measured 51 s of user CPU for the extracted/single/0 command on a
machine of the same kind that ran everything about 2.5 times slower that day.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.bc import BCResult, collect, train_bc
from agents.demo_data import BCDataError, check_data, demo_episodes
from agents.checkpoint import CheckpointError, OtherArenaError, validate_against_arena
from agents.demo_actions import (DEFAULT_AXIS_LEVELS, ActionTableError, label_actions, resolve_table, table_doc,
                                 table_of)
from agents.policy import Policy
from envs.controls import ActionTable
from envs.registry import arena_class

FORMAT = 1
KIND = "markov_ensemble"
# fine -> coarse; the blind levels (1, 0) and (0, 0) exist but are trimmed by default (rules answer instead)
DEFAULT_LEVELS: tuple[tuple[int, int], ...] = ((5, 3), (4, 2), (3, 2), (2, 1), (1, 1))
NO_ACTION = -1  # history slot before the first decision


class MarkovError(CheckpointError):
    """A Markov ensemble file or input that cannot be used; the message says why."""


class MarkovOtherArenaError(MarkovError, OtherArenaError):
    """An ensemble trained on another arena: a Markov error, and the expected kind of refusal."""


# ---------------------------------------------------------------------- feature selection
def _check_feature_names(cls, names: Sequence[str]) -> None:
    unknown = [n for n in names if n not in cls.features.index]
    if unknown:
        raise MarkovError(f"{cls.name} has no features {unknown} (`playground arenas {cls.name}` lists them)")


def binning_low(arena_cls, observations: np.ndarray) -> np.ndarray:
    """Where each feature's bins start: its declared low, or 0 for a squashed feature the
    data never shows below 0. Shooter's distances are squashed into (-1, 1) but are never
    negative; binned from -1, half of every level's bins would stay empty, and a 1-bit level
    would put every distance in one bin."""
    low = arena_cls.features.low.astype(np.float64)
    obs = np.asarray(observations, np.float64)
    if obs.ndim == 2 and len(obs):
        squash = np.asarray([f.kind == "squash" for f in arena_cls.features.features])
        low = np.where(squash & (obs.min(axis=0) >= 0.0), 0.0, low)
    return low


def select_features(
    arena: str,
    observations: np.ndarray,
    labels: np.ndarray,
    count: int = 8,
    bins: int = 8,
    previous: np.ndarray | None = None,
    n_actions: int | None = None,
    low: np.ndarray | None = None,
) -> list[str]:
    """The ``count`` features whose quantisation (``bins`` bins, flags 0/1) carries the most
    information about the action row **beyond the previous action** (conditional mutual
    information I(feature; action | previous action), with ``previous`` the preceding row
    of each sample, -1 at an episode start). The history is in every context anyway, so
    this skips features such as the own velocity that merely echo the last action.
    Features that carry nothing are never chosen. ``n_actions``: rows of the table the
    labels index (default the arena's fixed table). ``low``: where each feature's bins start
    (default ``binning_low`` of the observations)."""
    cls = arena_class(arena)
    obs = np.asarray(observations, np.float32)
    labels = np.asarray(labels, np.int64)
    n_a = len(cls.actions) if n_actions is None else int(n_actions)
    prev = np.zeros(len(labels), np.int64) if previous is None else np.asarray(previous, np.int64) + 1
    n_p = n_a + 1
    lo, hi = binning_low(cls, obs) if low is None else np.asarray(low, np.float64), cls.features.high
    n = len(labels)

    def cond_entropy(group: np.ndarray, n_groups: int) -> float:
        joint = np.bincount(group * n_a + labels, minlength=n_groups * n_a).reshape(n_groups, n_a) / n
        p_g = joint.sum(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(joint > 0, joint / p_g, 1.0)
        return float(-np.sum(joint * np.log(ratio)))

    h_given_prev = cond_entropy(prev, n_p)
    scores = []
    for j, f in enumerate(cls.features.features):
        if f.kind == "flag":
            q, nb = (obs[:, j] > 0.5).astype(np.int64), 2
        else:
            u = (obs[:, j] - lo[j]) / (hi[j] - lo[j])
            q, nb = np.clip((u * bins).astype(np.int64), 0, bins - 1), bins
        if len(np.unique(q)) < 2:
            scores.append(-1.0)
            continue
        scores.append(h_given_prev - cond_entropy(prev * nb + q, n_p * nb))
    order = np.argsort(-np.asarray(scores), kind="stable")
    return [cls.features.names[j] for j in order[:count] if scores[j] > 1e-9]


# ---------------------------------------------------------------------- the ensemble
def _out_of_order(levels: Sequence[tuple[int, int]]) -> tuple[tuple[int, int], tuple[int, int], str] | None:
    """The first neighbouring pair that is not fine to coarse, and why; None when in order."""
    for (b0, h0), (b1, h1) in zip(levels, levels[1:]):
        grown = [what for what, a, b in (("bits", b0, b1), ("history", h0, h1)) if b > a]
        if grown or (b0, h0) == (b1, h1):
            return (b0, h0), (b1, h1), (f"has more {' and more '.join(grown)}: the first level that has seen a context "
                                         "answers, so a finer level after a coarser one hardly ever would" if grown
                                         else "repeats it: the second one could never answer")
    return None


def _check_fine_to_coarse(levels: Sequence[tuple[int, int]]) -> None:
    """Refuse levels out of order: lookup answers from the first level that has seen the
    context, so a coarse level before a finer one answers nearly everything the finer one
    would (``1:1,5:3`` left 5:3 without a single hit). Neither bits nor history may grow
    from one level to the next, and no level may repeat."""
    bad = _out_of_order(levels)
    if bad is None:
        return
    (b0, h0), (b1, h1), why = bad
    ordered = sorted(set(levels), key=lambda lv: (-lv[0], -lv[1]))
    hint = f", e.g. {','.join(f'{b}:{h}' for b, h in ordered)}" if _out_of_order(ordered) is None else ""
    raise MarkovError(f"levels go from fine to coarse, and {b1}:{h1} after {b0}:{h0} {why}; order them with bits and "
                      f"history never increasing and no level twice{hint}")


class MarkovEnsemble:
    """Counts of actions per context, for each level (fine -> coarse). See the module doc."""

    def __init__(
        self,
        arena: str,
        selected: Sequence[str],
        levels: Sequence[tuple[int, int]] = DEFAULT_LEVELS,
        min_count: int = 1,
        tables: list[dict[tuple, dict[int, int]]] | None = None,
        prior: dict[int, int] | None = None,
        info: dict[str, Any] | None = None,
        table: ActionTable | None = None,
        table_source: str = "fixed",
        low: Sequence[float] | None = None,
    ):
        cls = arena_class(arena)
        self.arena = cls.name
        self.cls = cls
        self.table = table or cls.actions  # the rows the action indices name
        self.table_source = table_source if table is not None and table is not cls.actions else "fixed"
        _check_feature_names(cls, selected)
        if not levels:
            raise MarkovError("a Markov ensemble needs at least one level")
        self.selected = list(selected)
        self.levels = [(int(b), int(h)) for b, h in levels]
        for b, h in self.levels:
            if not (0 <= b <= 8 and 0 <= h <= 60):
                raise MarkovError(f"bad level (bits={b}, history={h}): bits 0..8, history 0..60 decisions")
        if tables is None:  # a new ensemble; a saved one loads as it was fitted (files from before the check too)
            _check_fine_to_coarse(self.levels)
        self.min_count = int(min_count)
        self.max_bits = max(b for b, _ in self.levels)
        self.history = max(h for _, h in self.levels)
        idx = [cls.features.index[n] for n in self.selected]
        self.idx = np.asarray(idx, np.int64)
        self.flag = np.asarray([cls.features.features[i].kind == "flag" for i in idx], bool)
        # where the selected features' bins start (binning_low); the declared lows by default
        self.lo = cls.features.low[self.idx].astype(np.float64) if low is None else np.asarray(low, np.float64)
        if self.lo.shape != (len(idx),) or not np.all(self.lo < cls.features.high[self.idx]):
            raise MarkovError(f"bin lows {self.lo.tolist()} do not fit the {len(idx)} selected features' ranges")
        self.span = cls.features.high[self.idx].astype(np.float64) - self.lo
        self.tables: list[dict[tuple, dict[int, int]]] = tables if tables is not None else [{} for _ in self.levels]
        if len(self.tables) != len(self.levels):
            raise MarkovError(f"{len(self.tables)} tables for {len(self.levels)} levels")
        self.prior: dict[int, int] = dict(prior or {})  # all demonstrated actions (blind sampling)
        self.info = dict(info or {})
        self._compiled = None

    # -------------------------------------------------------------- contexts
    def quantise(self, obs: np.ndarray) -> np.ndarray:
        """Bins at the finest level (``max_bits``) of the selected features; flags are 0 or max."""
        top = (1 << self.max_bits) - 1
        x = np.asarray(obs, np.float64)[..., self.idx]
        u = (x - self.lo) / self.span
        q = np.clip(np.floor(u * (top + 1)), 0, top).astype(np.int64)
        return np.where(self.flag, np.where(x > 0.5, top, 0), q)

    def context(self, level: int, q: Sequence[int], history: Sequence[int]) -> tuple:
        bits, h = self.levels[level]
        shift = self.max_bits - bits
        state = tuple(int(v) >> shift for v in q) if bits > 0 else ()
        hist = tuple(history[len(history) - h:]) if h > 0 else ()
        return state + (None,) + hist if hist else state

    # -------------------------------------------------------------- building
    def add_episode(self, observations: np.ndarray, labels: np.ndarray) -> None:
        """Count one episode: ``labels`` are action-row indices, one per observation."""
        q_all = self.quantise(np.asarray(observations, np.float32))
        hist = [NO_ACTION] * self.history
        for q, a in zip(q_all.tolist(), np.asarray(labels, np.int64).tolist()):
            for level, table in enumerate(self.tables):
                counts = table.setdefault(self.context(level, q, hist), {})
                counts[a] = counts.get(a, 0) + 1
            self.prior[a] = self.prior.get(a, 0) + 1
            if self.history:
                hist.append(a)
                del hist[0]
        self._compiled = None  # rebuilt on the next lookup

    def trim(self, keep: int) -> MarkovEnsemble:
        """A copy with only the ``keep`` finest levels (the rules answer the rest)."""
        if not 1 <= keep <= len(self.levels):
            raise MarkovError(f"keep must be 1..{len(self.levels)}, got {keep}")
        return MarkovEnsemble(self.arena, self.selected, self.levels[:keep], self.min_count,
                              [dict(t) for t in self.tables[:keep]], self.prior, self.info, self.table, self.table_source,
                              self.lo)

    @property
    def compiled(self) -> list[dict[tuple, tuple[list[int], list[int]]]]:
        """Per level and context: (actions, cumulative counts) for fast sampling."""
        if self._compiled is None:
            self._compile()
        return self._compiled

    def _compile(self) -> None:
        self._compiled = []
        for table in self.tables:
            comp = {}
            for ctx, counts in table.items():
                acts = sorted(counts)
                cum = list(np.cumsum([counts[a] for a in acts]).tolist())
                if cum[-1] >= self.min_count:
                    comp[ctx] = (acts, cum)
            self._compiled.append(comp)

    def size(self) -> list[int]:
        """Number of contexts per level."""
        return [len(t) for t in self.tables]

    # -------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        def key(ctx: tuple) -> str:
            if None in ctx:
                i = ctx.index(None)
                state, hist = ctx[:i], ctx[i + 1:]
            else:
                state, hist = ctx, ()
            return ",".join(map(str, state)) + "|" + ",".join(map(str, hist))

        return {
            "format": FORMAT,
            "kind": KIND,
            "arena": self.arena,
            "arena_version": self.cls.version,
            "features": list(self.cls.features.names),
            "actions": list(self.table.names),
            **({"action_table": table_doc(self.table, self.table_source)} if self.table_source != "fixed" else {}),
            "selected": self.selected,
            "low": self.lo.tolist(),
            "levels": [list(lv) for lv in self.levels],
            "min_count": self.min_count,
            "prior": {str(a): c for a, c in sorted(self.prior.items())},
            "tables": [{key(c): {str(a): n for a, n in sorted(v.items())} for c, v in t.items()} for t in self.tables],
            "info": self.info,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write the ensemble as JSON, atomically (temp file + rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), separators=(",", ":")))
        os.replace(tmp, path)
        return path


def _parse_ints(s: str, where: str) -> tuple[int, ...]:
    if not s:
        return ()
    try:
        return tuple(int(x) for x in s.split(","))
    except ValueError:
        raise MarkovError(f"{where}: malformed context {s!r}") from None


def from_dict(doc: Any, arena: str | None = None, where: str = "Markov ensemble") -> MarkovEnsemble:
    """Rebuild an ensemble from ``to_dict`` output, checking it against ``arena``."""
    if not isinstance(doc, dict) or doc.get("kind") != KIND:
        raise MarkovError(f"{where} is not a Markov ensemble (no \"kind\": \"{KIND}\")")
    if doc.get("format") != FORMAT:
        raise MarkovError(f"{where}: format {doc.get('format')!r}, expected {FORMAT}")
    missing = [k for k in ("arena", "features", "actions", "selected", "levels", "tables") if k not in doc]
    if missing:
        raise MarkovError(f"{where} lacks {', '.join(missing)}")
    try:
        validate_against_arena(doc, arena or doc["arena"], where)
        actions = table_of(doc["arena"], doc, where)
    except OtherArenaError as exc:  # a sound ensemble of another arena: the UI says so in a notice, not as a fault
        raise MarkovOtherArenaError(str(exc), exc.trained_on) from None
    except (CheckpointError, ActionTableError) as exc:
        raise MarkovError(str(exc)) from None
    n_a = len(doc["actions"])
    try:
        levels = [(int(b), int(h)) for b, h in doc["levels"]]
        if len(doc["tables"]) != len(levels):
            raise ValueError("one table per level expected")
        tables = []
        for t in doc["tables"]:
            table = {}
            for k, counts in t.items():
                state_s, sep, hist_s = k.partition("|")
                if not sep:
                    raise ValueError(f"context {k!r} has no '|'")
                state, hist = _parse_ints(state_s, where), _parse_ints(hist_s, where)
                ctx = state + (None,) + hist if hist else state
                c = {int(a): int(n) for a, n in counts.items()}
                if not c:  # (sampling from it would fail at the first decision it is met)
                    raise ValueError(f"context {k!r} has no action counts")
                if any(not (0 <= a < n_a) or n < 1 for a, n in c.items()):
                    raise ValueError(f"context {k!r} has an action or count out of range")
                table[ctx] = c
            tables.append(table)
        prior = {int(a): int(n) for a, n in (doc.get("prior") or {}).items()}
        low = None if doc.get("low") is None else [float(v) for v in doc["low"]]  # (files from before: declared lows)
        min_count = doc.get("min_count", 1)
        if isinstance(min_count, float) and min_count.is_integer():  # (2.0: what older files may hold)
            min_count = int(min_count)
        if isinstance(min_count, bool) or not isinstance(min_count, int) or min_count < 1:
            raise ValueError(f"min_count must be a whole number of at least 1, got {min_count!r}")
        if not isinstance(doc.get("info") or {}, dict):
            raise ValueError(f"info must be an object, got {type(doc['info']).__name__}")
        if not isinstance(doc["selected"], list) or not all(isinstance(n, str) for n in doc["selected"]):
            raise ValueError(f"selected must be a list of feature names, got {doc['selected']!r}")
    except (TypeError, ValueError, AttributeError) as exc:
        raise MarkovError(f"{where} is malformed ({exc})") from None
    source = (doc.get("action_table") or {}).get("source", "fixed")
    try:
        return MarkovEnsemble(doc["arena"], doc["selected"], levels, min_count, tables, prior,
                              doc.get("info") or {}, actions if "action_table" in doc else None, source, low)
    except MarkovError as exc:
        raise MarkovError(f"{where}: {exc}") from None


def load_markov(path: str | os.PathLike, arena: str | None = None) -> MarkovEnsemble:
    """Read a Markov ensemble JSON file (checked against ``arena`` when given)."""
    path = Path(path)
    where = f"Markov ensemble {str(path)!r}"
    if not path.is_file():
        raise MarkovError(f"{where} does not exist or is not a file")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        if path.suffix.lower() == ".safetensors":  # what `train ... distill` writes: the distilled net
            raise MarkovError(f"{where} is a checkpoint, not an ensemble's JSON: play it as distilled:{path} "
                              f"(or just {path}); markov: reads what MarkovEnsemble.save writes") from None
        if path.suffix.lower() == ".zip":
            from agents.specs import sb3_hint

            raise MarkovError(f"{where} is a zip archive, not an ensemble's JSON; {sb3_hint(str(path))}") from None
        raise MarkovError(f"{where} is not valid JSON ({exc})") from None
    return from_dict(doc, arena, where)


def _as_episodes(episodes) -> list[tuple[np.ndarray, np.ndarray]]:
    """(obs, actions) pairs as given, or recorded episodes (``.observations``/``.actions``)."""
    out = []
    for e in episodes:
        if hasattr(e, "actions") and hasattr(e, "observations"):
            out.extend(demo_episodes([e]))
        else:
            obs, act = e
            out.append((obs, act))
    return out


def fit_markov(
    arena: str,
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    features: Sequence[str] | int = 8,
    levels: Sequence[tuple[int, int]] = DEFAULT_LEVELS,
    min_count: int = 1,
    action_table: str | ActionTable = "fixed",
    axis_levels: int = DEFAULT_AXIS_LEVELS,
    max_unexpressed: float = 1.0,
) -> MarkovEnsemble:
    """Build an ensemble from demonstration episodes ``[(observations[N, F], actions[N, C]), ...]``
    (controller values; each becomes its nearest action-table row), or recorded episodes
    such as ``playground.demos.Demonstration`` (anything with ``observations``/``actions``). ``features`` is a list
    of feature names, or how many of the most informative ones to pick (``select_features``).
    ``action_table``: ``"fixed"`` (the arena's), ``"extracted"`` (the demonstrations' own
    combinations, ``agents.demo_actions.resolve_table`` with ``axis_levels`` /
    ``max_unexpressed``) or a given ``ActionTable``; the ensemble file stores it.
    Raises ``BCDataError`` for empty or mismatched data, ``ActionTableError`` for actions a
    requested fixed table cannot express."""
    cls = arena_class(arena)
    raw = []
    for obs, act in _as_episodes(episodes):
        obs = np.asarray(obs, np.float32)
        act = np.asarray(act, np.float32)
        if obs.ndim != 2 or obs.shape[1] != len(cls.features):
            raise BCDataError(f"observations have shape {obs.shape}, {cls.name} needs (N, {len(cls.features)}) (data of another arena?)")
        if len(obs) or len(act):
            raw.append(check_data(arena, obs, act))
    if not raw:
        raise BCDataError("no training data: no episode has any step")
    table, source = resolve_table(arena, np.concatenate([a for _, a in raw]), action_table, axis_levels=axis_levels,
                                  max_unexpressed=max_unexpressed)
    eps = [(obs, label_actions(table, act)[0]) for obs, act in raw]
    low = binning_low(cls, np.concatenate([o for o, _ in eps]))
    if isinstance(features, int):
        prev = np.concatenate([np.concatenate([[NO_ACTION], a[:-1]]) for _, a in eps])
        selected = select_features(arena, np.concatenate([o for o, _ in eps]), np.concatenate([a for _, a in eps]),
                                   features, previous=prev, n_actions=len(table), low=low)
    else:
        selected = list(features)
        _check_feature_names(cls, selected)
    ens = MarkovEnsemble(arena, selected, levels, min_count,
                         info={"episodes": len(eps), "samples": int(sum(len(a) for _, a in eps))},
                         table=table if source != "fixed" else None, table_source=source,
                         low=low[[cls.features.index[n] for n in selected]])
    for obs, lab in eps:
        ens.add_episode(obs, lab)
    return ens


# ---------------------------------------------------------------------- rules
class Rules:
    """The fallback when no level matches: plain goals a player would follow.

    Works from feature names, so it serves every arena that has them: turn the aim toward
    the rival (``aim_error``, axis ``turn``/``turret``), fire when the rival is in the fire
    cone, reload an empty magazine, otherwise approach the rival (``rival_dx/dy``) along the
    least blocked direction. Actions that push into a blocked direction (``blocked_*`` flags)
    are never chosen. Arenas without these features get the most frequent demonstrated action.
    """

    AIM_DEADBAND = 0.04  # aim_error units (x pi rad): closer than this counts as aimed

    def __init__(self, arena_cls, prior: dict[int, int] | None = None, table: np.ndarray | None = None):
        self.cls = arena_cls
        f = arena_cls.features.index
        c = arena_cls.controller.names
        self.table = arena_cls.actions.table if table is None else np.asarray(table, np.float32)
        self.f = f
        self.c = {n: i for i, n in enumerate(c)}
        self.turn_axis = next((n for n in ("turn", "turret") if n in self.c), None)
        self.can_aim = "aim_error" in f and self.turn_axis is not None
        self.can_move = {"rival_dx", "rival_dy"} <= set(f) and {"move_x", "move_y"} <= set(self.c)
        self.default = max(prior, key=prior.get) if prior else 0
        # which rows push into which blocked direction (up, down, left, right)
        self.block_idx = [f.get(n) for n in ("blocked_up", "blocked_down", "blocked_left", "blocked_right")]
        if all(i is not None for i in self.block_idx) and {"move_x", "move_y"} <= set(self.c):
            mx, my = self.table[:, self.c["move_x"]], self.table[:, self.c["move_y"]]
            self.pushes = np.stack([my > 0, my < 0, mx < 0, mx > 0], axis=1)
        else:
            self.pushes = None
        def nearest(**values) -> int | None:
            """The row closest to ``values`` among those that do what they ask (the same
            button pressed, the same axis sign); None when the table has no such row (an
            extracted table holds only the combinations that were demonstrated)."""
            want = np.zeros(len(self.c), np.float32)
            for k, v in values.items():
                want[self.c[k]] = v
            does = np.all([np.sign(self.table[:, self.c[k]]) == np.sign(v) for k, v in values.items()], axis=0)
            if not does.any():
                return None
            return int(np.argmin(np.where(does, np.abs(self.table - want).sum(axis=1), np.inf)))

        self.reload_row = nearest(reload=1.0) if "reload" in self.c else None
        turns = (nearest(**{self.turn_axis: 1.0}), nearest(**{self.turn_axis: -1.0})) if self.can_aim else (None, None)
        self.turn_rows = turns if None not in turns else None
        # plain moves (only move_x / move_y set): the approach rule picks among them
        self.movers = np.zeros(0, np.int64)
        if self.can_move:
            ix, iy = self.c["move_x"], self.c["move_y"]
            others = np.delete(self.table, [ix, iy], axis=1)
            moving = (np.abs(self.table[:, ix]) + np.abs(self.table[:, iy]) > 0) & ~np.any(others != 0, axis=1)
            self.movers = np.flatnonzero(moving)
            self.move_dirs = self.table[self.movers][:, [ix, iy]].astype(np.float64)
            names = {(0, 1): "clear_up", (0, -1): "clear_down", (-1, 0): "clear_left", (1, 0): "clear_right"}
            self.move_clear = [names.get((int(np.sign(x)), int(np.sign(y))), "") for x, y in self.move_dirs]

    def allowed(self, obs: np.ndarray) -> np.ndarray | None:
        """Boolean mask of rows that do not push into a blocked direction (None: no flags)."""
        if self.pushes is None:
            return None
        blocked = np.asarray([obs[i] > 0.5 for i in self.block_idx])
        if not blocked.any():
            return None
        return ~(self.pushes & blocked[None, :]).any(axis=1)

    AIM_OVERRIDE = 0.08  # aim_error units: further off than this (14 degrees) with the rival in sight -> turn

    def override(self, obs: np.ndarray, action: int) -> int | None:
        """A rule that overrules the ensemble's ``action``, or None.

        For what recorded table rows cannot show: a teacher who turns while moving (the turn
        is lost when the controls snap to the nearest row) or reloads while moving. Turn toward
        a visible rival more than ``AIM_OVERRIDE`` off the aim unless the action already turns
        that way; reload an empty magazine when there is reserve and no reload is running.
        """
        g = lambda n: float(obs[self.f[n]]) if n in self.f else 0.0  # noqa: E731
        row = self.table[action]
        if self.reload_row is not None and "magazine_empty" in self.f and g("magazine_empty") > 0.5 \
                and g("reserve_empty") < 0.5 and g("reloading") < 0.5 and row[self.c["reload"]] < 0.5:
            return self.reload_row
        if self.turn_rows is not None:
            aim = g("aim_error")
            in_sight = g("rival_in_sight") > 0.5 if "rival_in_sight" in self.f else True
            if in_sight and abs(aim) > self.AIM_OVERRIDE and row[self.c[self.turn_axis]] * aim <= 0:
                return self.turn_rows[0 if aim > 0 else 1]
        return None

    def act_index(self, obs: np.ndarray) -> int:
        if not (self.can_aim or self.can_move):
            return self.default
        want = np.zeros(len(self.c), np.float32)
        g = lambda n: float(obs[self.f[n]]) if n in self.f else 0.0  # noqa: E731
        aim = g("aim_error") if self.can_aim else 0.0
        if self.can_aim and abs(aim) > self.AIM_DEADBAND:
            want[self.c[self.turn_axis]] = 1.0 if aim > 0 else -1.0
        elif "fire" in self.c:
            in_cone = g("rival_in_fire_cone") > 0.5 if "rival_in_fire_cone" in self.f else True
            ready = g("can_fire") > 0.5 if "can_fire" in self.f else True
            if in_cone and ready:
                want[self.c["fire"]] = 1.0
        if "reload" in self.c and g("magazine_empty") > 0.5 and g("reserve_empty") < 0.5 and g("reloading") < 0.5:
            want[:] = 0.0
            want[self.c["reload"]] = 1.0
        ok = self.allowed(obs)
        if self.can_move and not want.any() and len(self.movers):
            # approach: the plain move closest to the rival's direction that is not blocked;
            # sideways (around cover) beats backwards, the side with more room wins a tie
            dx, dy = g("rival_dx"), g("rival_dy")
            n = math.hypot(dx, dy) or 1.0
            score = self.move_dirs @ np.array([dx / n, dy / n]) + 0.1 * np.array([g(c) for c in self.move_clear])
            if ok is not None:
                score = np.where(ok[self.movers], score, -np.inf)
            if np.isfinite(score).any():
                return int(self.movers[int(np.argmax(score))])
        d = np.abs(self.table - want).sum(axis=1)
        if ok is not None:
            d = np.where(ok, d, np.inf)
        return int(np.argmin(d))


# ---------------------------------------------------------------------- the policy
class MarkovPolicy:
    """The ensemble (finest matching level, sampled) + rules, as a ``Policy``.

    ``rules``: answer unseen contexts with ``Rules.act_index`` (else blind sampling of all
    demonstrated actions) and bar the recorded actions that push into a blocked direction
    (``Rules.allowed``, 000_'s own example rule), so ``:norules`` is the ensemble alone, unfiltered.
    ``overrides``: let ``Rules.override`` (aim at a visible rival, reload an empty magazine)
    overrule the ensemble. ``hits`` counts the decisions answered
    by each level, then by the fallback rules, then by overrides (last two slots).
    """

    def __init__(self, ensemble: MarkovEnsemble, spec: str | None = None, rules: bool = True, seed: int | None = None,
                 overrides: bool = True):
        self.ens = ensemble
        self.spec = spec or "markov"
        self.table = ensemble.table.table
        self.rules = Rules(ensemble.cls, ensemble.prior, self.table)
        self.use_rules = rules
        self.use_overrides = overrides
        self.rng = np.random.default_rng(seed)
        self.hits = np.zeros(len(ensemble.levels) + 2, np.int64)
        self.history = [NO_ACTION] * ensemble.history

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)
        self.history = [NO_ACTION] * self.ens.history

    def choose(self, obs: np.ndarray) -> tuple[int, int]:
        """(action row, who answered: a level index, ``len(levels)`` = the fallback rules,
        ``len(levels) + 1`` = an override rule)."""
        a, level = self._lookup(obs)
        if self.use_overrides:
            o = self.rules.override(obs, a)
            if o is not None:
                return o, len(self.ens.levels) + 1
        return a, level

    def _lookup(self, obs: np.ndarray) -> tuple[int, int]:
        ens = self.ens
        q = ens.quantise(obs).tolist()
        ok = self.rules.allowed(obs) if self.use_rules else None  # (a rule: the ensemble alone plays it all)
        for level, comp in enumerate(ens.compiled):
            hit = comp.get(ens.context(level, q, self.history))
            if hit is None:
                continue
            acts, cum = hit
            if ok is not None:
                pairs = [(a, c - (cum[i - 1] if i else 0)) for i, (a, c) in enumerate(zip(acts, cum)) if ok[a]]
                if not pairs:
                    continue  # every recorded action pushes into a wall: ask a coarser level
                acts = [a for a, _ in pairs]
                cum = list(np.cumsum([n for _, n in pairs]))
            if len(acts) == 1:
                return acts[0], level
            r = self.rng.random() * cum[-1]
            return acts[bisect.bisect_right(cum, r)], level
        if self.use_rules:
            return self.rules.act_index(obs), len(ens.levels)
        prior = ens.prior or {0: 1}
        acts = sorted(prior)
        cum = np.cumsum([prior[a] for a in acts])
        return acts[int(np.searchsorted(cum, self.rng.random() * cum[-1], side="right"))], len(ens.levels)

    def act(self, observation: np.ndarray) -> np.ndarray:
        a, level = self.choose(observation)
        self.hits[level] += 1
        self._push(a)
        return self.table[a]

    def observe_executed(self, observation: np.ndarray, controls: np.ndarray) -> None:
        """A decision someone else drove (a person taking over from "bot drives me"): its
        nearest row joins the context history, as the recorded rows do in training."""
        self._push(int(np.argmin(np.abs(self.table - np.asarray(controls, np.float32)).sum(axis=1))))

    def _push(self, a: int) -> None:
        if self.history:
            self.history.append(a)
            del self.history[0]


# ``markov:PATH.json:OPTION``: 000_'s ablations of the agent (the ensemble with less of its rules)
MARKOV_OPTIONS = {
    "norules": {"rules": False, "overrides": False},  # the ensemble alone: unseen contexts sample all actions, no filter
    "nooverrides": {"rules": True, "overrides": False},  # rules answer unseen contexts and bar walls, never overrule
}


def markov_policy_from_spec(arena: str, arg: str | None, spec: str) -> MarkovPolicy:
    """``SPEC_KINDS`` factory for ``markov:PATH.json`` (ensemble + rules + overrides) and its
    ablations ``markov:PATH.json:norules`` / ``:nooverrides`` (``MARKOV_OPTIONS``)."""
    if not arg:
        raise MarkovError(f"{spec!r}: give an ensemble file, markov:PATH.json")  # none is shipped to name
    path, _, option = arg.rpartition(":")
    if path and option in MARKOV_OPTIONS:
        return MarkovPolicy(load_markov(path, arena), spec=spec, **MARKOV_OPTIONS[option])
    if path and Path(path).expanduser().is_file() and not Path(arg).expanduser().exists():  # a mistyped option
        raise MarkovError(f"{spec!r}: unknown option {option!r}; markov:PATH.json takes "
                          f"{' or '.join(':' + o for o in MARKOV_OPTIONS)} (000_'s ablations), or none")
    return MarkovPolicy(load_markov(arg, arena), spec=spec)


class RulesPolicy:
    """The rules alone, with no ensemble (spec ``rules``): 000_'s agent with nothing learned,
    the baseline an ablation measures the ensemble against. It plays ``Rules.act_index`` on
    every decision, so it is deterministic."""

    def __init__(self, arena_cls, spec: str = "rules"):
        self.spec = spec
        self.rules = Rules(arena_cls)
        self.table = self.rules.table

    def reset(self, seed: int | None = None) -> None:
        pass  # no state and no randomness

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.table[self.rules.act_index(observation)]


def rules_arenas() -> list[str]:
    """The arenas with the features the rules read (an aim error or the rival's offset)."""
    from envs.registry import ARENAS

    return [a for a in ARENAS if (lambda r: r.can_aim or r.can_move)(Rules(arena_class(a)))]


def rules_policy_from_spec(arena: str, arg: str | None, spec: str) -> RulesPolicy:
    """``SPEC_KINDS`` factory for ``rules``."""
    from agents.specs import PolicySpecError  # (specs loads this module lazily)

    if arg is not None:
        raise PolicySpecError(f"'rules' takes no argument, got {spec!r}")
    if arena not in rules_arenas():
        *most, last = rules_arenas()
        raise PolicySpecError(f"'rules' plays {', '.join(most)} and {last}: {arena} has none of the features "
                              "the rules read (aim_error, rival_dx / rival_dy)")
    return RulesPolicy(arena_class(arena))


# ---------------------------------------------------------------------- bootstrap + distillation
def bootstrap(
    arena: str,
    policy: Policy,
    *,
    samples: int,
    opponent: str | Policy = "heuristic:3",
    seed: int = 0,
    max_games: int = 10_000,
    only_wins: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict[str, int]]:
    """Let ``policy`` (the ensemble + rules agent) play ``opponent`` until ``samples`` decisions
    are gathered; return its episodes ``[(observations, controls), ...]`` and a tally
    (games, kills, deaths, kept). With ``only_wins`` only games it won are kept.
    ``progress(gathered, samples)`` is called after every game (for a progress bar)."""
    from agents.specs import make_policy

    opp = make_policy(opponent, arena) if isinstance(opponent, str) else opponent
    episodes: list[tuple[np.ndarray, np.ndarray]] = []
    total = games = kills = deaths = 0
    while total < samples and games < max_games:
        o, a, t = collect(arena, policy, opp, 1, seed=seed + games)
        games += 1
        kills += t["kills"]
        deaths += t["deaths"]
        if only_wins and not (t["kills"] > 0 and t["deaths"] == 0):
            continue
        episodes.append((o, a))
        total += len(o)
        if progress is not None:
            progress(min(total, samples), samples)
    return episodes, {"games": games, "kills": kills, "deaths": deaths, "kept": len(episodes), "samples": total}


def distill(
    arena: str,
    episodes: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    bootstrap_factor: float = 10.0,
    opponent: str = "heuristic:3",
    ensemble: MarkovEnsemble | None = None,
    markov_kwargs: dict[str, Any] | None = None,
    only_wins: bool = False,
    hidden: tuple[int, ...] = (256,),
    epochs: int = 15,
    seed: int = 0,
    path: str | Path | None = None,
    name: str | None = None,
    class_balance: float = 0.5,
    dagger_rounds: int = 0,
    dagger_games: int = 60,
    history: int = 0,
    heads: str = "single",
    discrete_hidden: tuple[int, ...] = (32, 32),
    bootstrap_progress: Callable[[int, int], None] | None = None,
    train_progress: Callable[[int, int, float], None] | None = None,
) -> tuple[BCResult, dict[str, Any]]:
    """The whole 000_… pipeline: fit a Markov ensemble on the demonstration ``episodes``
    (unless one is given; ``markov_kwargs`` go to ``fit_markov``, e.g.
    ``{"action_table": "extracted"}`` for the demonstrations' own action table), let ensemble + rules play ``opponent`` for ``bootstrap_factor``
    times the demonstrated decisions, and train a net (``train_bc`` over the ensemble's
    table; default one wide hidden layer; ``heads="split"``: the wide layer for the axes,
    a small MLP of ``discrete_hidden`` for the buttons; ``history``: the last n actions as
    input) on demonstrations + bootstrap. With ``dagger_rounds`` > 0, the net then
    plays ``dagger_games`` games per round while the ensemble + rules agent labels the
    states it visits (DAgger with the Markov agent as the expert), and is retrained on the
    aggregate each round. Returns the ``BCResult`` (algorithm "distilled", a checkpoint at
    ``path`` if given) and a report with the ensemble, bootstrap tally and
    timings. Play the result with ``res.sampling_policy()`` (spec ``distilled:PATH``): the
    net models the stochastic ensemble, and its argmax (``res.policy``) is weaker.
    ``bootstrap_progress`` goes to ``bootstrap`` as its ``progress``, ``train_progress`` to
    every ``train_bc`` (progress bars; nothing is printed here)."""
    t0 = time.perf_counter()
    episodes = _as_episodes(episodes)
    ens = ensemble or fit_markov(arena, episodes, **(markov_kwargs or {}))
    t_fit = time.perf_counter() - t0
    parts = [(np.asarray(o, np.float32), np.asarray(a, np.float32)) for o, a in episodes if len(o)]
    n_demo = sum(len(o) for o, _ in parts)
    policy = MarkovPolicy(ens, seed=seed)
    t1 = time.perf_counter()
    boot, tally = bootstrap(arena, policy, samples=int(math.ceil(bootstrap_factor * n_demo)), opponent=opponent,
                            seed=seed + 500_000, only_wins=only_wins, progress=bootstrap_progress) if bootstrap_factor > 0 else ([], {"games": 0})
    t_boot = time.perf_counter() - t1
    parts += boot
    obs = np.concatenate([o for o, _ in parts])
    act = np.concatenate([a for _, a in parts])
    starts = _episode_starts([len(o) for o, _ in parts])
    executed = act
    report = {"demo_samples": n_demo, "bootstrap": tally, "levels": ens.levels, "contexts": ens.size(),
              "selected": ens.selected, "rule_share": float(policy.hits[-2] / max(1, policy.hits.sum())),
              "override_share": float(policy.hits[-1] / max(1, policy.hits.sum())),
              "level_hits": policy.hits.tolist(),  # per level, then the fallback rules, then overrides:
              "level_names": [f"{b}:{h}" for b, h in ens.levels] + ["rules", "overrides"],  # (what each count is)
              "markov_seconds": round(t_fit, 2), "bootstrap_seconds": round(t_boot, 2),
              "actions": len(ens.table), "action_table": ens.table_source}
    common = dict(hidden=hidden, epochs=epochs, algorithm="distilled", class_balance=class_balance,
                  table=None if ens.table_source == "fixed" else ens.table, table_source=ens.table_source,
                  history=history, heads=heads, discrete_hidden=discrete_hidden, progress=train_progress)
    res = train_bc(arena, obs, act, seed=seed, path=path if dagger_rounds <= 0 else None, name=name,
                   starts=starts, training_info={"distill": {k: v for k, v in report.items() if k != "levels"}}, **common)
    train_s = res.stats["seconds"]
    rounds = []
    if dagger_rounds > 0:
        from agents.specs import make_policy

        opp = make_policy(opponent, arena)
        for r in range(1, dagger_rounds + 1):
            trace: dict[str, np.ndarray] = {}
            o, a, t = collect(arena, res.sampling_policy(), opp, dagger_games, labeller=MarkovPolicy(ens, seed=seed + r),
                              seed=seed + 700_000 + 1000 * r, trace=trace)
            obs, act = np.concatenate([obs, o]), np.concatenate([act, a])
            executed = np.concatenate([executed, trace["executed"]])  # the history is what the net played
            starts = np.concatenate([starts, trace["starts"]])
            rounds.append({**t, "samples": int(len(obs))})
            report["dagger"] = rounds
            last = r == dagger_rounds
            res = train_bc(arena, obs, act, seed=seed + r, path=path if last else None, name=name, starts=starts,
                           executed=executed if history else None,
                           training_info={"distill": {k: v for k, v in report.items() if k != "levels"}}, **common)
            train_s += res.stats["seconds"]
    report["train_seconds"] = round(train_s, 2)
    report["total_seconds"] = round(time.perf_counter() - t0, 2)
    report["samples"] = int(len(obs))  # demonstrated + bootstrap (+ DAgger) decisions the net learnt from
    report["ensemble"] = ens  # (not in the checkpoint's metadata: MarkovEnsemble.save writes it)
    return res, report


def _episode_starts(lengths: Sequence[int]) -> np.ndarray:
    """Bool ``[sum(lengths)]``: True at the first decision of each episode."""
    starts = np.zeros(int(sum(lengths)), bool)
    starts[np.cumsum([0] + list(lengths[:-1])).astype(np.int64)[np.asarray(lengths) > 0]] = True
    return starts
