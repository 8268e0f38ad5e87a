"""Skill and style metrics: how well, and how alike, a bot plays compared with its teacher.

Plain functions (numpy in, small dataclasses out); agents never import playground, so
recorded datasets come in duck-typed (anything with ``observations`` and ``actions``, see
``agents.demo_data.demo_episodes``) or as ``(obs[N, F], action_idx[N])`` pairs.

- ``action_indices(arena, actions)``: nearest action-table row of each controller vector
  (``agents.demo_data.action_indices`` without the distances).
- ``rollout_episodes(arena, policy, opponent, games, seed)``: play seeded, side-swapped games
  with the decision loop of ``agents.play`` and return the policy's own
  ``(obs[N, F], action_idx[N])`` per game.
- ``episodes_from_demonstrations(arena, demos)``: the same pairs from recorded episodes.
- ``style_distance(arena, reference, candidate, ...)`` -> ``StyleReport``: three
  Jensen-Shannon divergences (base 2, each in [0, 1]; 0 = the same style):
    1. **state_action**: action distributions within coarse state bins, weighted by the
       reference's visit share of each bin;
    2. **ngram**: distributions of action n-grams (consecutive decisions);
    3. **run_length**: distributions of how many decisions in a row an action is repeated
       (log-spaced length buckets);
  plus ``overall``, their mean. The marginal action distribution's JS is reported too.
- ``policy_style(arena, reference, candidate, opponent, games, seed)``: roll the candidate
  out, then ``style_distance`` (what ``playground eval ... --style DATASET`` needs).
- ``skill_relative(arena, candidate, teacher, opponent, games, seed)`` -> ``SkillReport``:
  K/D (kills / max(deaths, 1) from ``kill`` events) and win rate of the candidate and the
  teacher against the same opponent on the same seeds, and their ratios.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.bc import kill_death
from agents.demo_data import action_indices as _bc_action_indices
from agents.demo_data import demo_episodes
from agents.play import policy_seeds
from agents.policy import Policy
from envs.arena import DECISION_INTERVAL
from envs.registry import arena_class

# informative, coarse features per arena family for the state bins (names from each arena's FeatureSpec)
DEFAULT_STYLE_FEATURES: dict[str, tuple[str, ...]] = {
    "shooter": ("rival_distance", "aim_error", "rival_in_sight"),
    "sumo": ("rival_distance", "self_edge_distance", "push_alignment"),
    "soccer": ("ball_distance", "ball_bearing", "behind_ball"),
    "tank": ("rival_distance", "aim_error", "bullet_incoming"),
}
DEFAULT_K = 3  # features used when an arena has no default list
# run-length buckets (in decisions, 30 per second): [1], [2], [3,4], [5,8], ... [65, inf)
RUN_EDGES = (1, 2, 3, 5, 9, 17, 33, 65)

Episode = tuple[np.ndarray, np.ndarray]  # (obs[N, F] float32, action_idx[N] int64)


def action_indices(arena: str, actions: np.ndarray) -> np.ndarray:
    """Nearest action-table row (``ActionTable.nearest``) of each controller vector ``[N, C]``;
    int64 ``[N]`` (``agents.demo_data.action_indices`` without the distances)."""
    return _bc_action_indices(arena, actions)[0]


# ---------------------------------------------------------------------- data
def episodes_from_demonstrations(arena: str, demonstrations) -> list[Episode]:
    """``(obs[N, F], action_idx[N])`` per recorded episode (``playground.demos.Demonstration``
    or anything with ``observations``/``actions``); the final observation is dropped."""
    return [(o, action_indices(arena, a)) for o, a in demo_episodes(demonstrations) if len(a)]


def _resolve(policy: Policy | str, arena: str) -> Policy:
    if isinstance(policy, str):
        from agents.specs import make_policy

        return make_policy(policy, arena)
    return policy


def rollout_episodes(
    arena: str,
    policy: Policy | str,
    opponent: Policy | str,
    games: int,
    seed: int = 0,
    *,
    time_limit: float | None = None,
) -> list[Episode]:
    """Play ``games`` games of ``policy`` against ``opponent`` and return, per game, the
    policy's own observations and chosen action-table rows ``(obs[N, F], action_idx[N])``.

    Games come in side-swapped pairs as in ``agents.play.play_pair``: game ``i`` uses arena
    seed ``seed + i // 2`` with the policy in seat ``i % 2``; both policies are reseeded per
    game exactly as ``agents.play.play_game`` does, and decide every ``DECISION_INTERVAL``
    physics steps. Controls that are not a table row are mapped to the nearest row.
    """
    if games < 1:
        raise ValueError(f"games must be at least 1, got {games}")
    cls = arena_class(arena)
    me, opp = _resolve(policy, arena), _resolve(opponent, arena)
    a = cls(time_limit=time_limit)
    table = cls.actions.table
    out: list[Episode] = []
    for g in range(games):
        game_seed, seat = seed + g // 2, g % 2
        a.reset(game_seed)
        s0, s1 = policy_seeds(game_seed)  # as in headless matches
        p0, p1 = (me, opp) if seat == 0 else (opp, me)
        p0.reset(s0)
        p1.reset(s1)
        obs_rows: list[np.ndarray] = []
        act_rows: list[np.ndarray] = []
        c0 = c1 = None
        while not a.done:
            if a.step_count % DECISION_INTERVAL == 0 or c0 is None:
                o0, o1 = a.observe(0), a.observe(1)
                c0 = cls.controller.validate(p0.act(o0), f"{p0.spec} controls")
                c1 = cls.controller.validate(p1.act(o1), f"{p1.spec} controls")
                obs_rows.append(o0 if seat == 0 else o1)
                act_rows.append(c0 if seat == 0 else c1)
            a.step_trusted(c0, c1)
        obs = np.asarray(obs_rows, np.float32).reshape(-1, len(cls.features))
        acts = np.asarray(act_rows, np.float32).reshape(-1, cls.controller.size)
        d = np.abs(acts[:, None, :] - table[None, :, :]).sum(axis=2)
        out.append((obs, np.argmin(d, axis=1).astype(np.int64)))
    return out


# ---------------------------------------------------------------------- divergences
def js_divergence(p, q, *, alpha: float = 0.0) -> float:
    """Jensen-Shannon divergence, base 2, of two count or probability vectors (in [0, 1]).

    ``alpha`` is added to every entry first (additive smoothing). Raises ``ValueError`` for
    mismatched shapes, negative entries or an all-zero vector.
    """
    p = np.asarray(p, np.float64) + alpha
    q = np.asarray(q, np.float64) + alpha
    if p.shape != q.shape or p.ndim != 1:
        raise ValueError(f"js_divergence needs two vectors of the same length, got {p.shape} and {q.shape}")
    if np.any(p < 0) or np.any(q < 0) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise ValueError("js_divergence needs finite, non-negative entries")
    if p.sum() <= 0 or q.sum() <= 0:
        raise ValueError("js_divergence of an empty distribution")
    p, q = p / p.sum(), q / q.sum()
    m = 0.5 * (p + q)

    def kl(x):
        nz = x > 0
        return float(np.sum(x[nz] * np.log2(x[nz] / m[nz])))

    return float(min(1.0, max(0.0, 0.5 * kl(p) + 0.5 * kl(q))))


def _counter_js(a: Counter, b: Counter, mass: float) -> float:
    """JS of two sparse count tables; ``mass`` pseudo-counts in total are spread over the
    keys either side has (so sparse n-grams are not flattened by per-key smoothing)."""
    keys = sorted(set(a) | set(b))
    return js_divergence([a.get(k, 0) for k in keys], [b.get(k, 0) for k in keys], alpha=mass / len(keys))


def style_features(arena: str, features: list[str] | tuple[str, ...] | None = None) -> tuple[str, ...]:
    """The feature names the state bins use: ``features`` if given (checked against the
    arena), else the arena's default list, else its first ``DEFAULT_K`` features."""
    cls = arena_class(arena)
    names = cls.features.names
    chosen = tuple(features) if features is not None else tuple(
        f for f in DEFAULT_STYLE_FEATURES.get(cls.family, ()) if f in cls.features.index
    ) or names[:DEFAULT_K]
    if not chosen:
        raise ValueError("style_distance needs at least one state feature")
    unknown = [f for f in chosen if f not in cls.features.index]
    if unknown:
        raise ValueError(f"unknown {cls.name} features {unknown}; known: {list(names)}")
    return chosen


def _bin_edges(arena: str, obs: np.ndarray, names: tuple[str, ...], bins: int) -> list[np.ndarray | None]:
    """Inner bin edges per feature: the reference's quantiles (``bins`` equally visited bins,
    duplicates merged), or ``None`` for a flag (two bins: 0 and 1)."""
    cls = arena_class(arena)
    out: list[np.ndarray | None] = []
    for n in names:
        i = cls.features.index[n]
        if cls.features.features[i].kind == "flag":
            out.append(None)
            continue
        q = np.quantile(obs[:, i].astype(np.float64), np.linspace(0, 1, bins + 1)[1:-1]) if bins > 1 else np.zeros(0)
        out.append(np.unique(q))
    return out


def _bin_keys(arena: str, obs: np.ndarray, names: tuple[str, ...], edges: list[np.ndarray | None]) -> np.ndarray:
    """Integer bin code per row, the features' bin numbers combined mixed-radix."""
    cls = arena_class(arena)
    code = np.zeros(len(obs), np.int64)
    for n, e in zip(names, edges):
        x = obs[:, cls.features.index[n]].astype(np.float64)
        if e is None:
            b, k = (x > 0.5).astype(np.int64), 2
        else:
            b, k = np.searchsorted(e, x, side="right").astype(np.int64), len(e) + 1
        code = code * k + b
    return code


def _run_lengths(idx: np.ndarray) -> np.ndarray:
    if len(idx) == 0:
        return np.zeros(0, np.int64)
    change = np.flatnonzero(np.diff(idx) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(idx)]])
    return ends - starts


def _check_episodes(arena: str, episodes, what: str) -> list[Episode]:
    cls = arena_class(arena)
    eps: list[Episode] = []
    for e in episodes or []:
        if hasattr(e, "observations") and hasattr(e, "actions"):  # a recorded Demonstration
            eps.extend(episodes_from_demonstrations(arena, [e]))
            continue
        obs, idx = e
        obs = np.asarray(obs, np.float32)
        idx = np.asarray(idx)
        if idx.ndim == 2:  # controller values, not indices
            idx = action_indices(arena, idx)
        idx = idx.astype(np.int64)
        if obs.ndim != 2 or obs.shape[1] != len(cls.features):
            raise ValueError(
                f"{what}: observations have shape {obs.shape}, {cls.name} has {len(cls.features)} features "
                f"(episodes of another arena?)"
            )
        if len(obs) == len(idx) + 1:
            obs = obs[:-1]
        if len(obs) != len(idx):
            raise ValueError(f"{what}: an episode has {len(obs)} observations for {len(idx)} actions")
        if len(idx) and (idx.min() < 0 or idx.max() >= len(cls.actions)):
            raise ValueError(f"{what}: action indices outside 0..{len(cls.actions) - 1}")
        if len(idx):
            eps.append((obs, idx))
    if not eps:
        raise ValueError(f"style_distance: no {what} episodes (or only empty ones) to compare")
    return eps


@dataclass
class StyleReport:
    """Style distances (JS divergences, base 2, in [0, 1]; 0 = indistinguishable)."""

    state_action: float  # action distributions within state bins, reference-visit weighted
    ngram: float  # action n-gram distributions
    run_length: float  # action-repeat run-length distributions
    overall: float  # mean of the three
    action: float  # marginal action distributions (context, not in ``overall``)
    ngram_n: int
    features: tuple[str, ...]
    bins: int
    bins_used: int  # state bins compared (visited often enough by both sides)
    coverage: float  # reference visit share of the compared bins
    reference_steps: int
    candidate_steps: int
    reference_mean_run: float  # mean decisions an action is held
    candidate_mean_run: float
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "state_action": round(self.state_action, 4), "ngram": round(self.ngram, 4),
            "run_length": round(self.run_length, 4), "overall": round(self.overall, 4),
            "action": round(self.action, 4), "ngram_n": self.ngram_n, "features": list(self.features),
            "bins": self.bins, "bins_used": self.bins_used, "coverage": round(self.coverage, 4),
            "reference_steps": self.reference_steps, "candidate_steps": self.candidate_steps,
            "reference_mean_run": round(self.reference_mean_run, 3),
            "candidate_mean_run": round(self.candidate_mean_run, 3), **self.extra,
        }

    def __str__(self) -> str:
        def row(name: str, value: float, note: str = "") -> str:  # the values in one column
            return f"  {name:<26}{value:.3f}" + (f"  {note}" if note else "") + "\n"

        return (
            f"style distance {self.overall:.3f} (JS, 0 = same style, 1 = disjoint)\n"
            + row("actions within state bins", self.state_action,
                  f"({self.bins_used} bins of {', '.join(self.features)} x{self.bins}, {self.coverage:.0%} of reference visits)")
            + row(f"action {self.ngram_n}-grams", self.ngram)
            + row("action-repeat lengths", self.run_length,
                  f"(mean run {self.reference_mean_run:.2f} vs {self.candidate_mean_run:.2f} decisions)")
            + row("marginal actions", self.action)
            + f"  decisions: reference {self.reference_steps}, candidate {self.candidate_steps}"
        )


def style_distance(
    arena: str,
    reference_episodes,
    candidate_episodes,
    *,
    bins: int = 4,
    features: list[str] | tuple[str, ...] | None = None,
    ngram: int = 2,
    min_visits: int = 30,
    alpha: float = 0.5,
) -> StyleReport:
    """How far the candidate's style is from the reference's (usually the teacher's demos).

    Episodes are ``(obs[N, F], action_idx[N])`` pairs (``rollout_episodes``; controller values
    ``[N, C]`` instead of indices are mapped with ``action_indices``; ``obs`` may carry the
    extra final row) or recorded demonstrations with ``observations``/``actions``.

    - **state_action**: each of ``features`` (default ``style_features(arena)``) is cut into
      ``bins`` bins at the reference's quantiles (flags into 2); in every bin that
      both sides visit at least ``min_visits`` times the JS divergence of the two action
      distributions (``alpha`` added to each action's count) is taken, and the bins are
      averaged weighted by the reference's visit share. ``coverage`` is the reference share
      of the bins compared (low coverage: the candidate goes elsewhere, see also ``ngram``);
      with no bin comparable the value is 1.
    - **ngram**: JS of the distributions of ``ngram`` consecutive decisions (within
      episodes); ``alpha`` times the number of actions in pseudo-counts is spread evenly
      over the n-grams either side produced.
    - **run_length**: JS of the distributions of action-repeat run lengths bucketed at
      ``RUN_EDGES`` (1, 2, 3-4, 5-8, ..., 65+ decisions), smoothed by ``alpha``.

    Raises ``ValueError`` for empty input, episodes of another arena or bad parameters.
    """
    if bins < 1:
        raise ValueError(f"bins must be at least 1, got {bins}")
    if ngram < 1:
        raise ValueError(f"ngram must be at least 1, got {ngram}")
    if alpha <= 0:
        raise ValueError(f"alpha (additive smoothing) must be positive, got {alpha}")
    names = style_features(arena, features)
    ref = _check_episodes(arena, reference_episodes, "reference")
    cand = _check_episodes(arena, candidate_episodes, "candidate")
    n_act = len(arena_class(arena).actions)

    def flat(eps):
        return np.concatenate([o for o, _ in eps]), np.concatenate([i for _, i in eps])

    r_obs, r_idx = flat(ref)
    c_obs, c_idx = flat(cand)

    # (1) actions within state bins
    edges = _bin_edges(arena, r_obs, names, bins)
    r_key, c_key = _bin_keys(arena, r_obs, names, edges), _bin_keys(arena, c_obs, names, edges)
    keys, r_inv = np.unique(r_key, return_inverse=True)
    r_tab = np.zeros((len(keys), n_act))
    np.add.at(r_tab, (r_inv, r_idx), 1)
    c_tab = np.zeros((len(keys), n_act))
    pos = np.searchsorted(keys, c_key)
    ok = (pos < len(keys)) & (keys[np.minimum(pos, len(keys) - 1)] == c_key)
    np.add.at(c_tab, (pos[ok], c_idx[ok]), 1)
    r_n, c_n = r_tab.sum(axis=1), c_tab.sum(axis=1)
    used = (r_n >= min_visits) & (c_n >= min_visits)
    if used.any():
        w = r_n[used] / r_n[used].sum()
        js = np.array([js_divergence(r_tab[k], c_tab[k], alpha=alpha) for k in np.flatnonzero(used)])
        state_action = float(np.dot(w, js))
    else:
        state_action = 1.0
    coverage = float(r_n[used].sum() / r_n.sum())

    # (2) n-grams within episodes
    def grams(eps):
        c: Counter = Counter()
        for _, i in eps:
            if len(i) >= ngram:
                c.update(zip(*(i[k:len(i) - ngram + 1 + k].tolist() for k in range(ngram))))
        return c

    g_r, g_c = grams(ref), grams(cand)
    ngram_js = _counter_js(g_r, g_c, alpha * n_act) if g_r and g_c else 1.0

    # (3) run lengths
    def runs(eps):
        return np.concatenate([_run_lengths(i) for _, i in eps])

    ru_r, ru_c = runs(ref), runs(cand)
    edges = np.array(RUN_EDGES + (np.iinfo(np.int64).max,))
    h_r = np.histogram(ru_r, bins=edges)[0]
    h_c = np.histogram(ru_c, bins=edges)[0]
    run_js = js_divergence(h_r, h_c, alpha=alpha)

    action_js = js_divergence(np.bincount(r_idx, minlength=n_act), np.bincount(c_idx, minlength=n_act), alpha=alpha)
    overall = (state_action + ngram_js + run_js) / 3.0
    return StyleReport(
        state_action=state_action, ngram=ngram_js, run_length=run_js, overall=overall, action=action_js,
        ngram_n=ngram, features=names, bins=bins, bins_used=int(used.sum()), coverage=coverage,
        reference_steps=int(len(r_idx)), candidate_steps=int(len(c_idx)),
        reference_mean_run=float(ru_r.mean()), candidate_mean_run=float(ru_c.mean()),
    )


def policy_style(
    arena: str,
    reference_episodes,
    candidate: Policy | str,
    opponent: Policy | str = "heuristic:3",
    games: int = 20,
    seed: int = 10_000,
    **kwargs: Any,
) -> StyleReport:
    """``style_distance`` of a policy (object or spec) to reference episodes (a recorded
    dataset's ``Demonstration`` list, or ``rollout_episodes`` output): the policy plays
    ``games`` seeded side-swapped games against ``opponent`` first. ``kwargs`` go to
    ``style_distance`` (``bins``, ``features``, ``ngram``, ...)."""
    ref = _check_episodes(arena, reference_episodes, "reference")
    eps = rollout_episodes(arena, candidate, opponent, games, seed)
    report = style_distance(arena, ref, eps, **kwargs)
    report.extra.update({"candidate": candidate if isinstance(candidate, str) else getattr(candidate, "spec", "?"),
                         "opponent": opponent if isinstance(opponent, str) else getattr(opponent, "spec", "?"),
                         "games": games, "seed": seed})
    return report


# ---------------------------------------------------------------------- skill
@dataclass
class SkillReport:
    """Candidate and teacher against the same opponent on the same seeds."""

    opponent: str
    games: int
    candidate: dict[str, Any]  # kill_death() tallies plus "win_rate"
    teacher: dict[str, Any]
    kd_relative: float  # candidate K/D / teacher K/D (nan when the teacher's K/D is 0)
    win_rate_relative: float  # candidate win rate / teacher win rate (nan when the teacher never wins)
    metric: str  # "kd" when kills happened, else "win_rate"
    relative: float  # the ratio of ``metric``

    def as_dict(self) -> dict[str, Any]:
        def r(x):
            return None if math.isnan(x) else round(x, 4)

        return {"opponent": self.opponent, "games": self.games, "candidate": self.candidate,
                "teacher": self.teacher, "kd_relative": r(self.kd_relative),
                "win_rate_relative": r(self.win_rate_relative), "metric": self.metric,
                "relative": r(self.relative)}

    def __str__(self) -> str:
        c, t = self.candidate, self.teacher
        return (
            f"skill vs {self.opponent} over {self.games} games: {self.metric} {self.relative:.0%} of the teacher's\n"
            f"  candidate K/D {c['kd']:.2f} ({c['kills']}:{c['deaths']}), win rate {c['win_rate']:.0%}\n"
            f"  teacher   K/D {t['kd']:.2f} ({t['kills']}:{t['deaths']}), win rate {t['win_rate']:.0%}"
        )


def skill_relative(
    arena: str,
    candidate: Policy | str,
    teacher: Policy | str,
    opponent: Policy | str,
    games: int,
    seed: int = 1_000_000,
) -> SkillReport:
    """Skill of ``candidate`` relative to ``teacher``: both play ``games`` games (rounded up
    to whole side-swapped pairs, ``agents.bc.kill_death``) against ``opponent`` on the same
    seeds. K/D is kills / max(deaths, 1) from ``kill`` events; the win rate counts draws as
    not won. ``metric`` is ``"kd"`` when the teacher's games had any kills (shooter, tank),
    else ``"win_rate"`` (sumo ring-outs, soccer goals)."""
    if games < 1:
        raise ValueError(f"games must be at least 1, got {games}")
    pairs = (games + 1) // 2
    opp = _resolve(opponent, arena)
    cand, teach = _resolve(candidate, arena), _resolve(teacher, arena)
    c = kill_death(arena, cand, opp, pairs, seed=seed)
    t = kill_death(arena, teach, opp, pairs, seed=seed)
    for d in (c, t):
        d["win_rate"] = d["wins"] / d["games"]
    kd_rel = c["kd"] / t["kd"] if t["kd"] > 0 else math.nan
    wr_rel = c["win_rate"] / t["win_rate"] if t["win_rate"] > 0 else math.nan
    metric = "kd" if (t["kills"] + t["deaths"]) > 0 else "win_rate"
    return SkillReport(getattr(opp, "spec", str(opponent)), 2 * pairs, c, t, kd_rel, wr_rel, metric,
                       kd_rel if metric == "kd" else wr_rel)
