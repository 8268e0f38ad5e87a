"""The clairvoyant-planner probe compares like with like: its "bot alone" games are the match
runner's games, and its copies of a game replay it exactly."""

from __future__ import annotations

import argparse
import copy

import pytest
from probe_sumo_oracle import FOLLOW, SumoArena, play, play_for, seed_list  # this folder

from agents.play import play_game, policy_seeds
from agents.specs import make_policy

BOT = "static/bots/sumo_ppo.safetensors"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bot_alone_is_the_match_runners_game(seed):
    winner, _ = play(seed, BOT, "heuristic:5", horizon=0.0, segment=4)
    runner_winner, *_ = play_game("sumo", make_policy(BOT, "sumo"), make_policy("heuristic:5", "sumo"), seed)
    assert winner == runner_winner


def test_a_copied_game_plays_out_like_the_original():
    game = SumoArena()
    game.reset(7)
    bot, rival = make_policy(BOT, "sumo"), make_policy("heuristic:5:reflex=0.6-0.8", "sumo")
    s0, s1 = policy_seeds(7)
    bot.reset(s0)
    rival.reset(s1)
    play_for(game, bot, rival, FOLLOW, 60)  # two seconds in: contact and shoves have happened
    twin = copy.deepcopy((game, bot, rival))
    play_for(game, bot, rival, FOLLOW, 150)
    play_for(*twin, FOLLOW, 150)
    assert game.step_count > 120
    assert (game.step_count, game.winner) == (twin[0].step_count, twin[0].winner)
    assert [tuple(b.body.position) for b in game.balls] == [tuple(b.body.position) for b in twin[0].balls]


@pytest.mark.parametrize("text", ["9-3", "a-b", ""])
def test_bad_seed_ranges_are_named(text):
    with pytest.raises(argparse.ArgumentTypeError, match="--seeds"):
        seed_list(text)
