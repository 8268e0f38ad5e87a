"""ShapedReward: outcome terms fire on the match's own end, and the reported terms add up."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit

from agents.gym_env import SingleSeatEnv
from agents.rewards import OUTCOME_TERMS, TERMS, ShapedReward, StepContext, parse_reward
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
    from agents.selfplay_rewards import AnnealedReward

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


def _tank_ctx(events=(), aim_error=0.0, won=False, lost=False, elapsed=0.5, self_hp=3, rival_hp=3):
    """One tank step from seat 0's side, with the features the tank tables read."""
    tank = arena_class("tank")
    obs = np.zeros(len(tank.features), np.float32)
    f = tank.features.index
    obs[f["aim_error"]], obs[f["self_health"]], obs[f["rival_health"]] = aim_error, self_hp / 3, rival_hp / 3
    winner = 0 if won else 1 if lost else None
    return StepContext(0, obs, obs, list(events), won or lost, winner, f, elapsed)


def _shares(reward: str, ctx: StepContext) -> dict[str, float]:
    return {k: w * TERMS["tank"][k](ctx) for k, w in parse_reward("tank", reward).items()}


def test_tables_4_and_10_score_each_shot_by_the_angle_their_shot_rows_print():
    """Table 4's shot row prints x = 130, Table 10's x = 100: a fixed amount per shot whatever
    the aim, signed as the tables' note reads the barrel term (+ for x < 90)."""
    assert parse_reward("tank", "table4") != parse_reward("tank", "table10")
    for reward, x in (("table4", 130), ("table10", 100)):
        fixed = math.tanh(5 * (0.5 - x / 180))
        for aim_error in (0.0, 0.3, -0.9):  # on target, 54 degrees off, 162 degrees off
            shot = _shares(reward, _tank_ctx(events=[("shot", 0)], aim_error=aim_error))
            assert shot["shot"] == pytest.approx(fixed)
            assert shot["aim"] == pytest.approx(math.tanh(5 * (0.5 - abs(aim_error))))  # the barrel term does follow x
        assert _shares(reward, _tank_ctx(events=[("shot", 1)]))["shot"] == 0.0  # the rival's shot is not mine
    assert (round(parse_reward("tank", "table4")["shot"], 2), round(parse_reward("tank", "table10")["shot"], 2)) == (-0.80, -0.27)


@pytest.mark.parametrize("reward", ["table4", "table10"])
def test_time_scaled_outcomes_count_the_share_of_the_time_limit_so_a_win_pays_and_a_loss_costs(reward):
    """100 (10 x HP - Steps), Steps = the share of the match's time limit used (0..1): never
    seconds of a 60 s round, which made a late loss pay and a late win cost."""
    for elapsed in (0.0, 0.3, 0.72, 1.0):
        for hp in (1, 2, 3):
            win = _shares(reward, _tank_ctx(won=True, elapsed=elapsed, self_hp=hp, rival_hp=0))["win_time"]
            loss = _shares(reward, _tank_ctx(lost=True, elapsed=elapsed, self_hp=0, rival_hp=hp))["lose_time"]
            assert win == pytest.approx(100 * (10 * hp - elapsed)) and win > 0
            assert loss == pytest.approx(-100 * (10 * hp - elapsed)) and loss < 0
    # a real loss in a 20 s match, which is where "60 s" was wrong: the term reads that match's own clock
    env = ShapedReward(SingleSeatEnv("tank", opponent="heuristic:5", time_limit=20.0), parse_reward("tank", reward))
    env.reset(seed=0)
    while True:
        obs, _, term, trunc, info = env.step(arena_class("tank").actions.names.index("idle"))
        if term or trunc:
            break
    arena = env.unwrapped.arena
    assert info["winner"] == 1 and info["reward_terms"]["got_hit"] == -5000
    rival_hp = 3 * obs[arena.features.index["rival_health"]]
    share = arena.step_count / arena.max_steps
    assert info["reward_terms"]["lose_time"] == pytest.approx(-100 * (10 * rival_hp - share))
    assert info["reward_terms"]["lose_time"] < 0


def test_table9_loss_counts_the_unused_share_of_the_time_limit():
    """-(10 x rival HP + 10 x (1 - train_time factor)), the factor being the share of the time limit used."""
    for elapsed in (0.1, 0.9):
        loss = _shares("table9", _tank_ctx(lost=True, elapsed=elapsed, self_hp=0, rival_hp=2))
        assert loss["lose_health"] == pytest.approx(-(10 * 2 + 10 * (1 - elapsed)))
    assert _shares("table9", _tank_ctx(won=True, self_hp=2, rival_hp=0))["win_health"] == pytest.approx(20)


def test_a_variant_has_its_familys_reward_sets_and_table4_scores_on_stationary_tanks():
    """Table 4 was Experiment 1's (stationary tanks): it trains on tank-stationary as on tank."""
    from agents.rewards import reward_names

    assert reward_names("tank-stationary") == reward_names("tank") and "table4" in reward_names("tank-stationary")
    assert reward_names("soccer-sudden-death") == reward_names("soccer")
    assert parse_reward("tank-stationary", "table4:shot=0") == {**parse_reward("tank", "table4"), "shot": 0.0}
    env = ShapedReward(SingleSeatEnv("tank-stationary", opponent="random"), parse_reward("tank-stationary", "table4"))
    env.reset(seed=0)
    fire = arena_class("tank-stationary").actions.names.index("fire")
    _, reward, *_, info = env.step(fire)
    assert "shot" in info["reward_terms"] and "aim" in info["reward_terms"]
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


def test_the_share_of_time_used_stays_1_through_sudden_deaths_overtime():
    from agents.rewards import step_context

    a = arena_class("soccer-sudden-death")(time_limit=0.5)
    a.reset(0)
    idle = a.controller.neutral()
    for _ in range(a.max_steps + 5):  # level at full time: 5 steps into overtime
        a.step(idle, idle)
    assert a.overtime_left is not None
    obs = a.observe(0)
    assert step_context(a, 0, obs, obs, []).elapsed == 1.0


def test_stationary_tanks_leave_out_the_terms_that_need_moving(capsys):
    from agents.rewards import RewardError, reward_sets

    default = parse_reward("tank-stationary", "default")
    assert {"strafe", "danger"} & set(default) == set() and {"strafe", "danger"} <= set(parse_reward("tank", "default"))
    assert default == {k: w for k, w in parse_reward("tank", "default").items() if k not in ("strafe", "danger")}
    assert all("strafe" not in w and "danger" not in w for w in reward_sets("tank-stationary").values())
    with pytest.raises(RewardError, match="tank-stationary has no use for 'strafe': its tanks cannot move"):
        parse_reward("tank-stationary", "default:strafe=0.1")
    assert parse_reward("tank", "default:strafe=0.1")["strafe"] == 0.1  # the moving tanks keep it
    # the claim itself: whatever the stationary tank does (turret, fire, idle), strafe never scores
    env = ShapedReward(SingleSeatEnv("tank-stationary", opponent="heuristic:5"), {"strafe": 1.0})
    env.reset(seed=3)
    scored = []
    for k in range(200):
        _, _, terminated, truncated, info = env.step(k % env.action_space.n)
        scored.append(info["reward_terms"].get("strafe", 0.0))
        if terminated or truncated:
            env.reset(seed=4 + k)
    assert len(scored) == 200 and max(abs(v) for v in scored) == 0.0
    moving = ShapedReward(SingleSeatEnv("tank", opponent="heuristic:5"), {"strafe": 1.0})
    moving.reset(seed=3)
    rows = [arena_class("tank").actions.names.index(n) for n in ("up", "left")]
    assert any(moving.step(rows[k % 2])[4]["reward_terms"].get("strafe", 0.0) > 0 for k in range(60))  # a control
    from playground.cli import main

    assert main(["arenas", "tank-stationary"]) == 0
    assert "(tank's strafe is left out: its tanks cannot move, so it is always 0)" in capsys.readouterr().out
