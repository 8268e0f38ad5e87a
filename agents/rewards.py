"""Reward shaping as named, weighted terms per arena, applied by a Gymnasium wrapper.

A **term** is a small function of one env step (the observation before and after,
the step's events, the outcome) that returns a number; a **reward set** names
terms with weights. ``ShapedReward`` replaces the env's reward by

    r_t = alpha_t * sum(w_i * dense_i) + sum(w_j * outcome_j)

where outcome terms (``win``, ``lose``, ``stalemate``, ...) only fire on the last
step and ``alpha_t`` anneals linearly from 1 to 0 over ``anneal_steps`` (no
annealing when it is None). This is seed 001_...'s Eq. 1 with one change: the seed
weights the outcome by ``(1 - alpha_t)``, which at ``alpha = 1`` (every run without
annealing, the tank tables among them) would drop the outcome altogether, so here it
keeps its full weight throughout. Self-play PPO uses the seed's exact form
(``agents.selfplay_rewards.AnnealedReward``). The sparse outcome the env reported is kept in
``info["sparse_reward"]`` and each term's share of the reward (weighted, annealed: they sum
to it) in ``info["reward_terms"]``: evaluation never looks at shaped rewards. Outcome terms
fire on the match's own end (``arena.done``), never on a truncation by an outer wrapper
such as ``TimeLimit``: a cut-off episode is not a drawn match.

Sets per arena (``REWARD_SETS``), chosen by name with ``--reward NAME``; append
``:term=weight,...`` to override weights (``default:aim=0.01``).

- tank ``table9``: seed 003_... Table 9 (hit +50, hit taken -50, win +10 x health,
  loss -(10 x rival health + 10 x (1 - train_time factor))). The train_time factor is
  read as the share of the match's own time limit used, 0..1 (``StepContext.elapsed``):
  a loss late in the match costs up to 10 less than an early one.
- tank ``table4`` / ``table10``: Tables 4 / 10 (experiments 1 / 2). Hit +-5000; the
  barrel term ``tanh(5 (0.5 - x/180))`` each decision, x the degrees the turret is off
  the rival (``aim``); a fixed amount per own shot (``shot``); win ``100 (10 x own HP -
  Steps)``, loss ``-100 (10 x rival HP - Steps)``. What the code has to read into them:

  * sign: the tables print a leading minus on both angle rows, but their note says the
    term is positive for ``x < 90`` ("to encourage aiming and discourage missing"), so the
    minus is dropped on both: on target is +0.99, opposite -0.99.
  * the shot row prints a number where x would go: 130 in Table 4, 100 in Table 10, so
    every own shot counts ``tanh(5 (0.5 - 130/180)) = -0.80`` (Table 4) or
    ``tanh(5 (0.5 - 100/180)) = -0.27`` (Table 10) whatever its aim, a cost per shot that
    a hit (+5000) repays. Table 10's prose speaks of shots rewarded "proportionally to
    the closeness"; that reading is the ``shot_aim`` term (the alignment when firing):
    ``table10:shot=0,shot_aim=1``. Taking the printed minus at its word instead is
    ``table4:shot=0.80`` (a bonus per shot).
  * "Steps" in the win/loss terms is the share of the match's time limit used, 0..1, the
    same clock as Table 9's train_time factor. Counted in seconds (or physics steps), a win
    after 10 x own HP seconds would score below zero and a loss after 10 x rival HP seconds
    above it; read as a share, a win always pays 900..3000 and a loss always costs
    900..3000, a little less the later it comes (the paper: time wasted is "not
    sufficiently punished").

  Experiment 1's tanks stand still and turn only their turrets (Table 1): that is the
  ``tank-stationary`` arena; on ``tank`` the tanks move too (the eight actions, Table 5).
- tank ``default``: the same ideas at unit scale, with a linear potential-based aiming
  term (``aim_gain``), ``on_target`` (each shot: +1 if its line crosses the rival, else
  -1), ``danger`` (a rival bullet on course to hit me) and ``strafe`` (moving sideways
  to the line of fire); what ``playground train`` uses. Everything but the outcome terms
  counts as dense, hits included, and is annealed when ``anneal_steps`` is set.
- sumo ``eq2``: seed 001_... Eq. 2 (win +1, loss -1, stalemate -1); ``eq1`` adds
  dense exploration terms (stay central, close in, push the rival outward) meant to
  be annealed away (Eq. 1, ``anneal_steps``).
- soccer ``sec4.1``: seed 002_... section 4.1 (near ball 3.0, near goal 0.3, has
  boost 0.1, behind ball 0.2 as state terms x 0.1; forwards 0.6, straight 0.6, save
  boost 0.1 as action terms x 0.2), plus goals for and against and the outcome.

Terms read features by name (``StepContext.feature``), so a reordered arena keeps working.
Terms, sets and notes are written per arena family: a variant (``tank-stationary``,
``soccer-sudden-death``) has its family's, as its features are the family's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np


@dataclass
class StepContext:
    """What a term may look at for one env step, from the learner's seat."""

    seat: int
    prev_obs: np.ndarray
    obs: np.ndarray
    events: list[tuple[str, int]]
    done: bool
    winner: int | None  # seat, or None (draw / not over)
    feature_index: dict[str, int]
    elapsed: float  # fraction of the episode's time limit used, 0..1 (1 through any overtime)
    arena: object = None  # the Arena itself: privileged state for shaping only, never for acting
    action: str = ""  # name of the action-table row taken ("" for continuous actions)
    controls: np.ndarray | None = None  # the controller vector played (a discrete action's table row)

    def control(self, name: str) -> float:
        """One control's value this step (``throttle``, ``boost``...), discrete or continuous."""
        return float(self.controls[self.arena.controller.names.index(name)])

    def feature(self, name: str, prev: bool = False) -> float:
        return float((self.prev_obs if prev else self.obs)[self.feature_index[name]])

    def count(self, kind: str, mine: bool = True) -> int:
        return sum(1 for k, s in self.events if k == kind and (s == self.seat) == mine and s >= 0)

    @property
    def won(self) -> bool:
        return self.done and self.winner == self.seat

    @property
    def lost(self) -> bool:
        return self.done and self.winner is not None and self.winner != self.seat

    @property
    def drawn(self) -> bool:
        return self.done and self.winner is None


Term = Callable[[StepContext], float]


# ---------------------------------------------------------------------- generic outcome terms
def win(ctx: StepContext) -> float:
    return 1.0 if ctx.won else 0.0


def lose(ctx: StepContext) -> float:
    return 1.0 if ctx.lost else 0.0


def stalemate(ctx: StepContext) -> float:
    return 1.0 if ctx.drawn else 0.0


OUTCOME_TERMS = {"win", "lose", "stalemate", "win_health", "lose_health", "win_time", "lose_time"}


# ---------------------------------------------------------------------- tank terms (003_...)
def _alignment_at(x: float) -> float:
    """tanh(5 (0.5 - x/180)) for x degrees off the rival: +0.99 on target, 0 at 90, -0.99 opposite."""
    return math.tanh(5.0 * (0.5 - x / 180.0))


def _alignment(aim_error_feature: float) -> float:
    """The alignment of a turret ``aim_error`` (a share of half a turn, signed) off the rival."""
    return _alignment_at(abs(aim_error_feature) * 180.0)


def tank_hit(ctx: StepContext) -> float:
    return float(ctx.count("hit", mine=True))


def tank_got_hit(ctx: StepContext) -> float:
    return float(ctx.count("hit", mine=False))


def tank_aim(ctx: StepContext) -> float:
    return _alignment(ctx.feature("aim_error"))


def tank_aim_gain(ctx: StepContext) -> float:
    """Potential-based aiming hint: how much closer (in half-turns) the turret now points at the rival.

    Linear in the angle, so the last few degrees count as much as the first (the seed's tanh
    alignment is flat near zero, where hits are decided). Telescopes, so it cannot be farmed.
    """
    if ctx.done:
        return 0.0
    return abs(ctx.feature("aim_error", prev=True)) - abs(ctx.feature("aim_error"))


def tank_on_target(ctx: StepContext) -> float:
    """Per own shot: +1 if the bullet's line passes within hit range of the rival where it stands, else -1."""
    from envs.tank import HIT_RADIUS, MAX_DIST

    shots = ctx.count("shot", mine=True)
    if not shots:
        return 0.0
    err = abs(ctx.feature("aim_error", prev=True)) * math.pi
    dist = ctx.feature("rival_distance", prev=True) * MAX_DIST
    on = err < math.pi / 2 and dist * math.sin(err) < HIT_RADIUS
    return shots * (1.0 if on else -1.0)


def tank_shot_aim(ctx: StepContext) -> float:
    """Alignment at the moment of each own shot (the observation the shot was decided on)."""
    shots = ctx.count("shot", mine=True)
    return shots * _alignment(ctx.feature("aim_error", prev=True)) if shots else 0.0


def tank_shot(ctx: StepContext) -> float:
    """Own shots fired this step (Tables 4 / 10 weigh each by a fixed amount)."""
    return float(ctx.count("shot", mine=True))


def tank_strafe(ctx: StepContext) -> float:
    """Own speed across the line to the rival, 0..1 (1 = full speed sideways): a moving target
    is hard to hit, and sideways motion keeps the range while spoiling the rival's aim."""
    if ctx.done:
        return 0.0
    vx, vy = ctx.feature("self_vx"), ctx.feature("self_vy")
    dx, dy = ctx.feature("rival_dx"), ctx.feature("rival_dy")
    norm = math.hypot(dx, dy)
    return abs(vx * dy - vy * dx) / norm if norm > 1e-6 else 0.0


def tank_danger(ctx: StepContext) -> float:
    """1 while a rival bullet is on course to hit me if I stand still (privileged: bullets' velocities).

    Not in the seed's tables: a dense hint that dodging pays before the hit lands.
    """
    from envs.tank import HIT_RADIUS

    arena = ctx.arena
    if arena is None or ctx.done:
        return 0.0
    px, py = arena.tanks[ctx.seat].body.position
    for bx, by, vx, vy, owner in arena.bullets:
        if owner == ctx.seat:
            continue
        rx, ry = px - bx, py - by
        speed2 = vx * vx + vy * vy
        along = (rx * vx + ry * vy) / speed2  # seconds until closest approach
        if along <= 0.0:
            continue
        cx, cy = rx - along * vx, ry - along * vy
        if cx * cx + cy * cy < (HIT_RADIUS + 0.25) ** 2:
            return 1.0
    return 0.0


def tank_win_health(ctx: StepContext) -> float:
    """Own health left (in HP) when winning."""
    from envs.tank import MAX_HEALTH

    return MAX_HEALTH * ctx.feature("self_health") if ctx.won else 0.0


def tank_lose_health(ctx: StepContext) -> float:
    """Table 9: rival health left (in HP) plus 1 - the share of the time limit used, when losing."""
    from envs.tank import MAX_HEALTH

    return MAX_HEALTH * ctx.feature("rival_health") + (1.0 - ctx.elapsed) if ctx.lost else 0.0


def tank_win_time(ctx: StepContext) -> float:
    """Tables 4 / 10: own HP x 10 minus "Steps" when winning, Steps read as the share of the
    match's time limit used (0..1; see the module docstring): 9..30, more for a quicker win."""
    from envs.tank import MAX_HEALTH

    return 10.0 * MAX_HEALTH * ctx.feature("self_health") - ctx.elapsed if ctx.won else 0.0


def tank_lose_time(ctx: StepContext) -> float:
    """Tables 4 / 10: rival HP x 10 minus Steps (as in ``tank_win_time``) when losing: 9..30,
    weighted negative, so a later loss costs a little less."""
    from envs.tank import MAX_HEALTH

    return 10.0 * MAX_HEALTH * ctx.feature("rival_health") - ctx.elapsed if ctx.lost else 0.0


# ---------------------------------------------------------------------- sumo terms (001_...)
def sumo_centre(ctx: StepContext) -> float:
    """Own distance from the edge, 0 (on it) .. 1 (centre): stay on the platform."""
    return ctx.feature("self_edge_distance")


def sumo_approach(ctx: StepContext) -> float:
    """Rate the gap to the rival shrinks (signed): go and meet it."""
    return ctx.feature("closing_speed")


def sumo_push(ctx: StepContext) -> float:
    """Rival's outward speed while in reach: pushing it towards the edge."""
    return max(0.0, ctx.feature("rival_outward_speed")) * ctx.feature("in_reach")


# ---------------------------------------------------------------------- soccer terms (002_... section 4.1)
def soccer_goal(ctx: StepContext) -> float:
    return float(ctx.count("goal", mine=True))


def soccer_conceded(ctx: StepContext) -> float:
    return float(ctx.count("goal", mine=False))


def soccer_near_ball(ctx: StepContext) -> float:
    return 1.0 - ctx.feature("ball_distance")


def soccer_near_goal(ctx: StepContext) -> float:
    """+1 with the ball at the rival goal line, -1 at our own (ball_y points at the rival goal)."""
    return ctx.feature("ball_y")


def soccer_has_boost(ctx: StepContext) -> float:
    return ctx.feature("self_boost")


def soccer_behind_ball(ctx: StepContext) -> float:
    return ctx.feature("behind_ball")


# The action terms read the controls, not the row's name, so continuous actions (002_'s own
# action space) get them too; on the 18 rows they are the table's 1 / 0.5 / 0 steps.
def soccer_forwards(ctx: StepContext) -> float:
    """Action term: 1 driving forwards, 0.5 coasting, 0 reversing (full throttle either way)."""
    return (ctx.control("throttle") + 1.0) / 2.0


def soccer_straight(ctx: StepContext) -> float:
    """Action term: 1 steering straight, 0 at full lock."""
    return 1.0 - abs(ctx.control("steer"))


def soccer_save_boost(ctx: StepContext) -> float:
    return 0.0 if ctx.control("boost") > 0.5 else 1.0  # the car boosts above half, as the game reads the button


TERMS: dict[str, dict[str, Term]] = {
    "tank": {
        "win": win,
        "lose": lose,
        "hit": tank_hit,
        "got_hit": tank_got_hit,
        "aim": tank_aim,
        "shot_aim": tank_shot_aim,
        "shot": tank_shot,
        "aim_gain": tank_aim_gain,
        "on_target": tank_on_target,
        "danger": tank_danger,
        "strafe": tank_strafe,
        "win_health": tank_win_health,
        "lose_health": tank_lose_health,
        "win_time": tank_win_time,
        "lose_time": tank_lose_time,
    },
    "sumo": {"win": win, "lose": lose, "stalemate": stalemate, "centre": sumo_centre, "approach": sumo_approach, "push": sumo_push},
    "soccer": {
        "win": win, "lose": lose, "goal": soccer_goal, "conceded": soccer_conceded,
        "near_ball": soccer_near_ball, "near_goal": soccer_near_goal, "has_boost": soccer_has_boost,
        "behind_ball": soccer_behind_ball, "forwards": soccer_forwards, "straight": soccer_straight,
        "save_boost": soccer_save_boost,
    },
    "shooter": {"win": win, "lose": lose},
}

REWARD_SETS: dict[str, dict[str, dict[str, float]]] = {
    "tank": {
        "sparse": {"win": 1.0, "lose": -1.0},
        "default": {"win": 1.0, "lose": -1.0, "hit": 0.5, "got_hit": -0.5, "aim_gain": 0.5, "on_target": 0.05, "danger": -0.02, "strafe": 0.01},
        "table9": {"hit": 50.0, "got_hit": -50.0, "win_health": 10.0, "lose_health": -10.0},
        # the shot rows print x = 100 (Table 10) and x = 130 (Table 4): a fixed amount per shot
        "table10": {"hit": 5000.0, "got_hit": -5000.0, "aim": 1.0, "shot": _alignment_at(100.0), "win_time": 100.0, "lose_time": -100.0},
        "table4": {"hit": 5000.0, "got_hit": -5000.0, "aim": 1.0, "shot": _alignment_at(130.0), "win_time": 100.0, "lose_time": -100.0},
    },
    "sumo": {
        "sparse": {"win": 1.0, "lose": -1.0},
        "default": {"win": 1.0, "lose": -1.0},
        "eq2": {"win": 1.0, "lose": -1.0, "stalemate": -1.0},
        # Eq. 1: dense exploration terms (anneal them with anneal_steps) on top of Eq. 2
        "eq1": {"win": 1.0, "lose": -1.0, "stalemate": -1.0, "centre": 0.005, "approach": 0.02, "push": 0.05},
    },
    "soccer": {
        "sparse": {"win": 1.0, "lose": -1.0},
        "default": {"win": 1.0, "lose": -1.0, "goal": 1.0, "conceded": -1.0},
        # section 4.1: state terms x 0.1, action terms x 0.2, plus goals and the outcome
        "sec4.1": {
            "win": 1.0, "lose": -1.0, "goal": 1.0, "conceded": -1.0,
            "near_ball": 3.0 * 0.1, "near_goal": 0.3 * 0.1, "has_boost": 0.1 * 0.1, "behind_ball": 0.2 * 0.1,
            "forwards": 0.6 * 0.2, "straight": 0.6 * 0.2, "save_boost": 0.1 * 0.2,
        },
    },
    "shooter": {"sparse": {"win": 1.0, "lose": -1.0}, "default": {"win": 1.0, "lose": -1.0}},
}

# what a set's terms mean where its source leaves room for reading (``playground arenas`` prints these)
REWARD_NOTES: dict[str, dict[str, str]] = {
    "tank": {
        "table9": "seed 003_ Table 9; its train_time factor = share of the match's time limit used (0..1)",
        "table4": "seed 003_ Table 4 (Experiment 1, stationary tanks: the tank-stationary arena): "
                  "aim = tanh(5(0.5 - x/180)) per decision, x = degrees the turret is off the rival, "
                  "+ for x < 90 as the table's note says (the formula's leading minus dropped); shot = each own shot a "
                  "fixed tanh(5(0.5 - 130/180)) = -0.80, the table printing 130 for x; Steps in win_time / lose_time "
                  "= share of the time limit used (0..1), so a win always pays, a loss always costs",
        "table10": "seed 003_ Table 10: as table4, with 100 for x in the shot row: each own shot "
                   "tanh(5(0.5 - 100/180)) = -0.27 (table10:shot=0,shot_aim=1 scores a shot by its actual aim)",
    },
    "soccer": {
        "sec4.1": "seed 002_ section 4.1: the weights listed are the table's times its mix (state terms x 0.1, action "
                  "terms x 0.2: near_ball 3.0 x 0.1 = 0.3), and an override sets the final weight, so the paper's "
                  "NearBall is sec4.1:near_ball=0.3; win, lose, goal and conceded are ours (the paper lists none)",
    },
}


# terms a variant's rules make meaningless: its named sets leave them out, an override is refused
INERT_TERMS: dict[str, dict[str, str]] = {
    "tank-stationary": {
        "strafe": "its tanks cannot move, so it is always 0",
        "danger": "its tanks cannot move, so no tank can dodge a bullet it warns of",
    },
}


class RewardError(ValueError):
    """An unknown reward set or term, or a malformed weight override."""


def family(arena: str) -> str:
    """The key of ``TERMS`` / ``REWARD_SETS`` / ``REWARD_NOTES`` for an arena: its family."""
    from envs.registry import ARENAS, arena_family

    return arena_family(arena) if arena in ARENAS else arena


def reward_names(arena: str) -> list[str]:
    return list(REWARD_SETS.get(family(arena), {}))


def reward_notes(arena: str) -> dict[str, str]:
    return dict(REWARD_NOTES.get(family(arena), {}))


def reward_sets(arena: str) -> dict[str, dict[str, float]]:
    """The arena's named sets, less the terms its rules make inert (``INERT_TERMS``)."""
    inert = INERT_TERMS.get(arena, {})
    return {k: {t: w for t, w in v.items() if t not in inert} for k, v in REWARD_SETS.get(family(arena), {}).items()}


def parse_reward(arena: str, name: str) -> dict[str, float]:
    """``NAME`` or ``NAME:term=w,term=w`` to the weights of a reward set for ``arena``."""
    base, _, overrides = name.partition(":")
    sets = reward_sets(arena)
    if base not in sets:
        if not sets:
            raise RewardError(f"arena {arena!r} has no reward sets: add its terms and sets to TERMS and REWARD_SETS "
                              "in agents/rewards.py (README: Adding an arena)")
        raise RewardError(f"unknown reward {base!r} for {arena}; choose one of: {', '.join(sets)}")
    weights = dict(sets[base])
    terms = TERMS.get(family(arena), {})
    for item in filter(None, (s.strip() for s in overrides.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise RewardError(f"reward override {item!r}: write term=weight, e.g. {base}:aim=0.01")
        if key not in terms:
            raise RewardError(f"reward override {item!r}: unknown term {key!r}; {arena} has {', '.join(terms)}")
        if key in INERT_TERMS.get(arena, {}):
            raise RewardError(f"reward override {item!r}: {arena} has no use for {key!r}: {INERT_TERMS[arena][key]} "
                              f"({family(arena)} has it)")
        try:
            weights[key] = float(value)
        except ValueError:
            raise RewardError(f"reward override {item!r}: weight {value!r} is not a number") from None
    return weights


Scored = list[tuple[str, Term, float, bool]]  # (name, term, weight, is an outcome term), weight != 0


def weighted_terms(arena: str, weights: dict[str, float]) -> Scored:
    """A reward set's terms with their weights (zero weights left out), for ``score``."""
    terms = TERMS.get(family(arena), {})
    unknown = [k for k in weights if k not in terms]
    if unknown:
        raise RewardError(f"unknown reward terms {unknown} for {arena}")
    return [(k, terms[k], float(w), k in OUTCOME_TERMS) for k, w in weights.items() if w != 0.0]


def step_context(arena, seat: int, prev_obs: np.ndarray, obs: np.ndarray, events: list[tuple[str, int]],
                 action: str = "", controls: np.ndarray | None = None) -> StepContext:
    """The context of one decision just played in the live ``arena`` (its state after the
    decision's physics steps): what ``ShapedReward`` scores online and
    ``playground.recorded_transitions`` scores for a replayed recording."""
    return StepContext(
        seat=seat,
        prev_obs=prev_obs,
        obs=obs,
        events=events,
        # the match's own end: a truncation from outside (a TimeLimit wrapper) is no result
        done=bool(arena.done),
        winner=arena.winner if arena.done else None,
        feature_index=type(arena).features.index,
        elapsed=min(1.0, arena.step_count / max(1, arena.max_steps)),
        arena=arena,
        action=action,
        controls=controls,
    )


def score(terms: Scored, ctx: StepContext, alpha: float = 1.0) -> dict[str, float]:
    """Each term's share of one step's reward (weighted, dense ones times ``alpha``); zero
    shares are left out, so the values sum to the reward."""
    parts = {}
    for name, fn, w, outcome in terms:
        share = w * fn(ctx) * (1.0 if outcome else alpha)
        if share:
            parts[name] = share
    return parts


class ShapedReward(gym.Wrapper):
    """Replace a SingleSeatEnv's sparse reward by a weighted sum of named terms.

    ``anneal_steps``: when set, dense (non-outcome) terms are scaled by
    ``alpha = max(0, 1 - t / anneal_steps)`` where ``t`` counts this wrapper's steps.
    """

    def __init__(self, env: gym.Env, weights: dict[str, float], anneal_steps: int | None = None):
        super().__init__(env)
        base = env.unwrapped
        self.arena_name = base.arena_name
        self.terms = weighted_terms(self.arena_name, weights)
        discrete = getattr(base, "action_mode", "discrete") == "discrete"
        self.action_names = base.arena_cls.actions.names if discrete else None
        self.action_table = base.arena_cls.actions.table if discrete else None
        self.anneal_steps = anneal_steps
        self.t = 0
        self._obs: np.ndarray | None = None

    @property
    def alpha(self) -> float:
        if not self.anneal_steps:
            return 1.0
        return max(0.0, 1.0 - self.t / self.anneal_steps)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, sparse, terminated, truncated, info = self.env.step(action)
        base = self.env.unwrapped
        ctx = step_context(
            base.arena, base.seat, self._obs if self._obs is not None else obs, obs, info.get("events", []),
            action=self.action_names[int(action)] if self.action_names is not None else "",
            controls=self.action_table[int(action)] if self.action_table is not None else np.asarray(action, np.float32),
        )
        parts = score(self.terms, ctx, self.alpha)  # each term's share of this step's reward, annealing applied
        self._obs = obs
        self.t += 1
        info["sparse_reward"] = sparse
        info["reward_terms"] = parts
        return obs, sum(parts.values(), 0.0), terminated, truncated, info
