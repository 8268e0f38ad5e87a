"""Skill and style metrics: zero for the same play, small for the same bot on new seeds,
large for another bot, ordered by how much of the teacher's rules a bot keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.play import play_game
from agents.specs import make_policy
from agents.style import (
    StyleReport,
    action_indices,
    episodes_from_demonstrations,
    js_divergence,
    policy_style,
    rollout_episodes,
    skill_relative,
    style_distance,
    style_features,
)
from envs.arena import DECISION_INTERVAL
from envs.registry import ARENAS, arena_class
from envs.shooter import ShooterArena

ARENA = "shooter"
OPP = "heuristic:3"
GAMES = 6  # three side-swapped pairs


@pytest.fixture(scope="module")
def rollouts():
    """heuristic:5 (the teacher) on two seed sets, and three other bots on the second."""
    out = {"teacher": rollout_episodes(ARENA, "heuristic:5", OPP, GAMES, seed=0)}
    for spec in ("heuristic:5", "heuristic:4", "heuristic:1", "random"):
        out[spec] = rollout_episodes(ARENA, spec, OPP, GAMES, seed=1000)
    return out


def test_rollout_records_the_policys_own_seat_with_the_play_loop():
    eps = rollout_episodes(ARENA, "heuristic:5", OPP, 2, seed=3)
    assert len(eps) == 2
    for seat, (obs, idx) in enumerate(eps):
        assert obs.shape == (len(idx), len(ShooterArena.features)) and idx.dtype == np.int64
        p, o = make_policy("heuristic:5", ARENA), make_policy(OPP, ARENA)
        _, _, steps, _, _ = play_game(ARENA, *((p, o) if seat == 0 else (o, p)), 3)
        assert len(idx) == math.ceil(steps / DECISION_INTERVAL)  # same game, one row per decision
    # seat 1 is the same seed with the seats swapped: another game, so other observations
    assert not np.array_equal(eps[0][0][:5], eps[1][0][:5])
    # deterministic given the seed
    again = rollout_episodes(ARENA, "heuristic:5", OPP, 2, seed=3)
    assert all(np.array_equal(a[1], b[1]) and np.array_equal(a[0], b[0]) for a, b in zip(eps, again))


def test_identical_episodes_have_zero_distance(rollouts):
    r = style_distance(ARENA, rollouts["teacher"], rollouts["teacher"], ngram=3)
    assert isinstance(r, StyleReport)
    assert r.overall == pytest.approx(0.0, abs=1e-9)
    assert r.state_action == pytest.approx(0.0, abs=1e-9) and r.ngram == pytest.approx(0.0, abs=1e-9)
    assert r.run_length == pytest.approx(0.0, abs=1e-9) and r.bins_used >= 5
    assert set(r.as_dict()) >= {"state_action", "ngram", "run_length", "overall", "coverage"}
    assert "style distance 0.000" in str(r)


def test_the_same_bot_on_new_seeds_is_much_closer_than_random(rollouts):
    same = style_distance(ARENA, rollouts["teacher"], rollouts["heuristic:5"])
    rand = style_distance(ARENA, rollouts["teacher"], rollouts["random"])
    # measured: same ~0.03-0.06 overall, random ~0.55 (seed sets 0/7/50/300)
    assert same.overall < 0.15, str(same)
    assert rand.overall > 0.35, str(rand)
    assert same.overall < 0.3 * rand.overall
    for m in ("state_action", "ngram", "run_length"):
        assert getattr(same, m) < getattr(rand, m), m
    assert rand.candidate_mean_run < 2 < same.candidate_mean_run  # random changes its mind every decision


def test_fewer_rules_is_farther_from_the_teacher(rollouts):
    """heuristic:L plays the rules once every {100, 30, 10, 3} decisions for L = 1..4 and random
    rows otherwise: level 4 keeps more of level 5's state -> action mapping than level 1.
    (Measured state-bin JS: 0.31-0.33 for level 4, 0.40-0.42 for level 1.)"""
    ref = rollouts["teacher"]
    d4 = style_distance(ARENA, ref, rollouts["heuristic:4"])
    d1 = style_distance(ARENA, ref, rollouts["heuristic:1"])
    d5 = style_distance(ARENA, ref, rollouts["heuristic:5"])
    assert d5.state_action < d4.state_action - 0.1
    assert d4.state_action < d1.state_action - 0.04, (d4.state_action, d1.state_action)
    assert d4.overall < d1.overall


def test_js_is_symmetric_and_bounded():
    rng = np.random.default_rng(0)
    for _ in range(200):
        p, q = rng.random(7) * (rng.random(7) < 0.7), rng.random(7)
        p[0] += 1e-3
        a, b = js_divergence(p, q), js_divergence(q, p)
        assert a == pytest.approx(b, abs=1e-12) and 0.0 <= a <= 1.0
    assert js_divergence([1, 0, 0], [0, 0, 5]) == pytest.approx(1.0)  # disjoint: the maximum
    assert js_divergence([2, 2, 0], [1, 1, 0]) == pytest.approx(0.0)  # same shape: zero
    assert js_divergence([1, 0], [0, 1], alpha=1.0) < 1.0  # smoothing pulls disjoint apart less
    with pytest.raises(ValueError, match="same length"):
        js_divergence([1, 2], [1, 2, 3])
    with pytest.raises(ValueError, match="empty"):
        js_divergence([0, 0], [1, 1])


def test_empty_and_foreign_input_raise_clear_errors(rollouts):
    ref = rollouts["teacher"]
    with pytest.raises(ValueError, match="no reference episodes"):
        style_distance(ARENA, [], ref)
    with pytest.raises(ValueError, match="no candidate episodes"):
        style_distance(ARENA, ref, [(np.zeros((0, len(ShooterArena.features)), np.float32), np.zeros(0, np.int64))])
    with pytest.raises(ValueError, match="another arena"):
        style_distance(ARENA, ref, [(np.zeros((5, 3), np.float32), np.zeros(5, np.int64))])
    with pytest.raises(ValueError, match="unknown shooter features"):
        style_distance(ARENA, ref, ref, features=["ball_distance"])
    with pytest.raises(ValueError, match="games"):
        rollout_episodes(ARENA, "random", OPP, 0)


def test_recorded_demonstrations_compare_like_rollouts(tmp_path):
    from playground.demos import generate, load_demonstrations

    res = generate(ARENA, "heuristic:5", OPP, 0.5, root=tmp_path, player="style-test", progress=False)
    demos = load_demonstrations([res.dataset_id], ARENA, root=tmp_path)
    eps = episodes_from_demonstrations(ARENA, demos)
    assert [len(i) for _, i in eps] == [len(d.actions) for d in demos]
    assert np.array_equal(eps[0][1], action_indices(ARENA, demos[0].actions))
    # demos go in directly too, and the same teacher on other seeds is close
    cand = rollout_episodes(ARENA, "heuristic:5", OPP, 4, seed=500)
    assert style_distance(ARENA, demos, cand).as_dict() == style_distance(ARENA, eps, cand).as_dict()
    assert style_distance(ARENA, demos, cand).overall < 0.2
    assert style_distance(ARENA, demos, rollout_episodes(ARENA, "random", OPP, 4, seed=500)).overall > 0.35
    # the one call the CLI makes: roll a policy out, then compare
    rep = policy_style(ARENA, demos, "heuristic:5", OPP, games=4, seed=500)
    assert rep.as_dict()["overall"] == round(style_distance(ARENA, demos, cand).overall, 4)
    assert rep.as_dict()["candidate"] == "heuristic:5" and rep.as_dict()["games"] == 4


def test_skill_relative_to_the_teacher():
    same = skill_relative(ARENA, "heuristic:5", "heuristic:5", OPP, 4, seed=10)
    assert same.metric == "kd" and same.relative == pytest.approx(1.0)  # same bot, same seeds
    worse = skill_relative(ARENA, "random", "heuristic:5", OPP, 4, seed=10)
    assert worse.teacher == same.teacher
    assert worse.candidate["kd"] < worse.teacher["kd"] and worse.relative < 0.5, str(worse)
    assert worse.as_dict()["games"] == 4 and "of the teacher's" in str(worse)


@pytest.mark.parametrize("arena", sorted(ARENAS))
def test_every_arena_has_valid_default_style_features(arena):
    names = style_features(arena)
    assert len(names) == 3 and set(names) <= set(arena_class(arena).features.names)
    assert style_features(arena, ["time_left"]) == ("time_left",)


def test_arenas_without_kills_compare_win_rates():
    rep = skill_relative("sumo", "random", "heuristic:5", OPP, 2, seed=5)
    assert rep.metric == "win_rate" and rep.teacher["kills"] == 0
    assert rep.teacher["win_rate"] > rep.candidate["win_rate"] and rep.relative < 1.0, str(rep)
