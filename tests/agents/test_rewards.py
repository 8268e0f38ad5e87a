"""ShapedReward: outcome terms fire on the match's own end, and the reported terms add up."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

from agents.gym_env import SingleSeatEnv
from agents.rewards import OUTCOME_TERMS, ShapedReward, parse_reward
from envs.registry import arena_class

IDLE = arena_class("sumo").actions.names.index("idle")


class IdleBot:
    """Sits still: a sumo match against it is drawn on time."""

    spec = "idle"

    def reset(self, seed=None):
        pass

    def act(self, observation):
        return np.zeros(arena_class("sumo").controller.size, np.float32)


def _run(env) -> tuple[float, bool, bool, dict]:
    env.reset(seed=0)
    while True:
        _, r, term, trunc, info = env.step(IDLE)
        if term or trunc:
            return r, term, trunc, info


def test_a_time_limit_truncation_is_no_stalemate_but_a_draw_on_the_clock_is():
    eq2 = parse_reward("sumo", "eq2")  # stalemate -1
    cut = ShapedReward(TimeLimit(SingleSeatEnv("sumo", opponent=IdleBot()), max_episode_steps=20), eq2)
    r, term, trunc, info = _run(cut)
    assert (term, trunc) == (False, True) and not cut.unwrapped.arena.done
    assert r == 0.0 and "stalemate" not in info["reward_terms"]

    drawn = ShapedReward(SingleSeatEnv("sumo", opponent=IdleBot(), time_limit=0.5), eq2)
    r, term, trunc, info = _run(drawn)
    assert term and info["end_cause"] == "stalemate" and info["winner"] is None  # sumo's draw on time
    assert r == -1.0 and info["reward_terms"] == {"stalemate": -1.0}


def test_reward_terms_are_the_annealed_shares_that_sum_to_the_reward():
    env = ShapedReward(SingleSeatEnv("sumo", opponent="heuristic:1"), parse_reward("sumo", "eq1"), anneal_steps=10)
    env.reset(seed=0)
    dense_seen = False
    for t in range(30):
        alpha = env.alpha
        _, r, term, trunc, info = env.step(IDLE)
        terms = info["reward_terms"]
        assert sum(terms.values()) == pytest.approx(r, abs=1e-12)
        dense = {k: v for k, v in terms.items() if k not in OUTCOME_TERMS}
        if alpha == 0.0:
            assert dense == {}  # annealed away: nothing left to report
        dense_seen |= bool(dense)
        if term or trunc:
            break
    assert dense_seen and env.alpha == 0.0


def test_self_plays_eq1_reward_gives_no_stalemate_for_a_truncation_either():
    from agents.selfplay import AnnealedReward

    cut = AnnealedReward(TimeLimit(SingleSeatEnv("sumo", opponent=IdleBot()), max_episode_steps=20), None, lambda: 0.0)
    r, term, trunc, info = _run(cut)
    assert (term, trunc) == (False, True) and r == 0.0 and info["sparse_reward"] == 0.0
    drawn = AnnealedReward(SingleSeatEnv("sumo", opponent=IdleBot(), time_limit=0.5), None, lambda: 0.0)
    r, term, trunc, info = _run(drawn)
    assert term and info["winner"] is None and r == -1.0  # Eq. 2's stalemate on the match's own draw


def test_soccer_action_terms_read_the_controls_so_continuous_actions_get_them_too():
    """002_'s own action space is continuous; the terms used to read the table row's name and
    gave a continuous learner no forwards / straight and a save_boost every step."""
    soccer = arena_class("soccer")
    row = soccer.actions.names.index("fwd_straight_boost")
    w = parse_reward("soccer", "sec4.1")

    def first_step_terms(mode, action):
        env = ShapedReward(SingleSeatEnv("soccer", opponent="random", action_mode=mode), w)
        env.reset(seed=0)
        return env.step(action)[4]["reward_terms"]

    discrete = first_step_terms("discrete", row)
    continuous = first_step_terms("continuous", soccer.actions.table[row])
    for terms in (discrete, continuous):
        assert terms["forwards"] == pytest.approx(w["forwards"]) and terms["straight"] == pytest.approx(w["straight"])
        assert "save_boost" not in terms  # boosting: nothing saved
    between = first_step_terms("continuous", np.array([0.0, 0.5, 0.0], np.float32))  # coasting, half lock, no boost
    assert between["forwards"] == pytest.approx(0.5 * w["forwards"]) and between["straight"] == pytest.approx(0.5 * w["straight"])
    assert between["save_boost"] == pytest.approx(w["save_boost"])
    for boost, saved in ((0.4, True), (0.6, False)):  # the car boosts above half a press, as the game reads it
        terms = first_step_terms("continuous", np.array([1.0, 0.0, boost], np.float32))
        assert ("save_boost" in terms) == saved, boost
