"""The conditions a game was played under (``playground.conditions``), kept per game and tallied apart."""

from __future__ import annotations

import pytest

from playground.conditions import ConditionsError, conditions_text, describe, parse_conditions
from playground.hud import tallies_markdown
from playground.session import Session
from playground.store import Store


def test_the_arenas_own_conditions_are_empty_and_others_have_one_spelling():
    assert conditions_text("tank") == conditions_text("tank", time_limit=60) == ""
    assert conditions_text("tank", time_limit=15.0, move_time=0.05) == "move_time=0.05,time_limit=15"
    assert parse_conditions(" time_limit=15 , move_time=0.050 ") == "move_time=0.05,time_limit=15"
    assert parse_conditions("time_limit=60", "tank") == "" and parse_conditions("own") == ""
    assert conditions_text("tank", time_limit=1234567) != conditions_text("tank", time_limit=1234568)  # never merged
    assert describe("move_time=0.05,time_limit=15") == "rounds of 15 s, a 0.05 s move clock"
    for bad, said in (("speed=2", "KEY=VALUE with KEY one of"), ("time_limit=-1", "positive number"),
                      ("time_limit", "KEY=VALUE"), ("move_time=nan", "positive number"),
                      ("time_limit=15,time_limit=20", "given twice")):
        with pytest.raises(ConditionsError, match=said):
            parse_conditions(bad)


def test_a_server_with_shorter_rounds_tallies_them_apart_from_the_arenas_own(tmp_path):
    with Store(tmp_path / "s.sqlite3") as store:
        short = Session("tank", pilot=None, store=store, seed=0, opponent="random", round_seconds=2.0, countdown=0.0,
                        result_seconds=0.0, wait_for_pilot=False)
        assert short.conditions == "time_limit=2"
        store.record_round(player="ada", arena="tank", opponent="random", outcome="win")  # a full-length round
        store.record_round(player="ada", arena="tank", opponent="random", outcome="loss", conditions=short.conditions)
        own, apart = store.tally("ada", "tank", "random"), store.tally("ada", "tank", "random", conditions="time_limit=2")
        assert (own.wins, own.losses, own.other_conditions) == (1, 0, 1)
        assert (apart.wins, apart.losses, apart.other_conditions) == (0, 1, 1)
        md = tallies_markdown("ada", "tank", store.tallies("ada", "tank", conditions=short.conditions),
                              conditions=short.conditions)
        assert "**ada** in tank (tallied apart: rounds of 2 s)" in md and "| 0‑0‑1 |" in md
        from playground.ratings import ladder_markdown, leaderboard

        ladder = ladder_markdown(leaderboard(store, "tank", conditions=short.conditions), "tank", "ada", "random", "bot",
                                 conditions=short.conditions)
        assert "Ladder of tank (openskill ordinal = μ − 3σ, games under rounds of 2 s only)" in ladder
        assert [r.games for r in leaderboard(store, "tank", conditions=short.conditions) if r.name == "ada"] == [1]
