"""The people-and-bots ladder on a real SQLite store in tmp_path."""

from __future__ import annotations

import pytest

from playground.ratings import Rating, default_rating, find, leaderboard, win_probability
from playground.store import Store


def _tournament(store: Store, arena: str = "tank") -> None:
    """heuristic:5 beats random 9 of 10 (one draw); both beat a weaker 'noop' spec."""
    for a, b, results in (
        ("heuristic:5", "random", "WWWWDWWWWW"),
        ("heuristic:5", "noop", "WWWWWWWWWW"),
        ("random", "noop", "WWWWWLWWWW"),
    ):
        mid = store.new_match(arena=arena, a=a, b=b, source="tournament")
        rows = [({"W": "win", "D": "draw", "L": "loss"}[c], i % 2, i // 2, 100, "") for i, c in enumerate(results)]
        store.record_games(arena=arena, a_spec=a, b_spec=b, rows=rows, match_id=mid, source="tournament")


def test_empty_store_gives_empty_ladder(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        assert leaderboard(store, "tank") == []
        store.record_round(player="ada", arena="tank", opponent="random", outcome="abandoned")
        assert leaderboard(store, "tank") == []


def test_tournament_winner_ranks_above(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        _tournament(store)
        store.record_game(arena="sumo", a_spec="random", b_spec="heuristic:5", outcome="win", source="eval")
        ladder = leaderboard(store, "tank")
        assert [r.name for r in ladder] == ["heuristic:5", "random", "noop"]
        assert all(isinstance(r, Rating) and r.kind == "bot" for r in ladder)
        h = find(ladder, "heuristic:5", "bot")
        assert h.games == 20
        assert h.ordinal == pytest.approx(h.mu - 3 * h.sigma)
        r = find(ladder, "random", "bot")
        assert win_probability(h, r) > 0.5
        from statistics import NormalDist

        z = (h.mu - r.mu) / (2 * (25 / 6) ** 2 + h.sigma**2 + r.sigma**2) ** 0.5
        assert win_probability(h, r) == pytest.approx(NormalDist().cdf(z))


def test_human_games_do_not_move_anchored_bots(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        _tournament(store)
        before = find(leaderboard(store, "tank"), "heuristic:5", "bot")
        for i in range(3):
            store.record_round(player="ada", arena="tank", opponent="heuristic:5", outcome="win", seed=i)
        ladder = leaderboard(store, "tank")
        after = find(ladder, "heuristic:5", "bot")
        assert after.mu == before.mu and after.sigma == before.sigma
        assert after.games == before.games + 3
        ada = find(ladder, "ada", "human")
        assert ada is not None and ada.games == 3
        assert ada.mu > default_rating("ada", "human").mu
        chance = win_probability(ada, after)
        assert win_probability(default_rating("ada", "human"), after) < chance
        assert win_probability(after, ada) == pytest.approx(1 - chance)
        # 3 wins from the newcomer prior do not yet lift ada past a bot anchored by 20 games
        # (measured: 0.36); two more wins do
        for i in range(2):
            store.record_round(player="ada", arena="tank", opponent="heuristic:5", outcome="win", seed=3 + i)
        ladder = leaderboard(store, "tank")
        assert find(ladder, "heuristic:5", "bot").mu == before.mu
        assert win_probability(find(ladder, "ada", "human"), before) > 0.5
        # without anchoring the same human wins do pull the bot down
        free = find(leaderboard(store, "tank", anchor_bots=False), "heuristic:5", "bot")
        assert free.mu < before.mu


def test_a_bot_without_bot_games_is_named_as_not_anchored_with_the_command_that_anchors_it(tmp_path):
    from playground.ratings import ladder_table_markdown

    with Store(tmp_path / "p.sqlite3") as store:
        _tournament(store)
        for i in range(3):
            store.record_round(player="ada", arena="tank", opponent="heuristic:2", outcome="win", seed=i)
        ladder = leaderboard(store, "tank")
    assert {r.name: r.anchored for r in ladder} == {"heuristic:5": True, "random": True, "noop": True,
                                                    "heuristic:2": False, "ada": False}
    md = ladder_table_markdown(ladder, "tank")
    assert "heuristic:2 has no games against other bots here" in md and "`playground eval tank heuristic:2 random`" in md
    anchored_only = [r for r in ladder if r.name != "heuristic:2"]
    assert "no games against other bots" not in ladder_table_markdown(anchored_only, "tank")
    from playground.ratings import anchoring_note

    assert "`playground eval tank random heuristic:1`" in anchoring_note(["random"], "tank")  # never random vs random
    # a ladder of 10-second rounds is anchored by games under them, not by the arena's own 60 s
    assert "`playground tournament tank a.py b.py --move-time 0.5 --time-limit 10` anchors them" in anchoring_note(
        ["a.py", "b.py"], "tank", conditions="move_time=0.5,time_limit=10")


def test_chance_against_a_beaten_weak_bot(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        _tournament(store)
        for i in range(3):
            store.record_round(player="ada", arena="tank", opponent="noop", outcome="win", seed=i)
        ladder = leaderboard(store, "tank")
        assert win_probability(find(ladder, "ada", "human"), find(ladder, "noop", "bot")) > 0.5


def test_people_apart_from_bots_and_human_opponents(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        store.record_round(player="ada", arena="tank", opponent="human:bob", outcome="win")
        store.record_round(player="bob", arena="tank", opponent="human:ada", outcome="loss")
        store.record_round(player="random", arena="tank", opponent="random", outcome="draw")
        ladder = leaderboard(store, "tank")
        assert {(r.name, r.kind) for r in ladder} == {("ada", "human"), ("bob", "human"), ("random", "human"), ("random", "bot")}
        assert ladder[0].name == "ada" and ladder[0].games == 2
        # a person-vs-person game moves both people
        assert find(ladder, "bob", "human").mu < default_rating("bob", "human").mu


def test_ladder_markdown(tmp_path):
    from playground.ratings import ladder_markdown

    with Store(tmp_path / "p.sqlite3") as store:
        assert "no rated games yet in tank" in ladder_markdown(leaderboard(store, "tank"), "tank", "ada", "random", "bot")
        _tournament(store)
        for i in range(3):
            store.record_round(player="ada", arena="tank", opponent="noop", outcome="win", seed=i)
        ladder = leaderboard(store, "tank")
        md = ladder_markdown(ladder, "tank", "ada", "noop", "bot", top=2)
        chance = win_probability(find(ladder, "ada", "human"), find(ladder, "noop", "bot"))
        assert f"vs **noop**: **{100 * chance:.0f}%**" in md
        assert "| 1 | heuristic:5 | bot |" in md and "2 more not shown" in md
        assert "newcomer" not in md and "from both ratings, over all your games and theirs" in md
        top = ladder[0]  # its uncertainty beside the ordinal, and why the order can still move
        assert f"| {top.ordinal:.1f} | {top.games} | {top.mu:.1f} ± {top.sigma:.1f} |" in md and "σ narrows" in md
        md = ladder_markdown(ladder, "tank", "zoe", "noop", "bot")
        assert "no games yet for zoe" in md and "| ada (you)" not in md and "from both ratings" not in md


def test_a_round_between_two_people_is_rated_once(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        mid = store.new_match(arena="tank", a="ada", b="human:bob", source="ui")
        for seed in (11, 12):  # two rounds, each stored from both seats as the UI does
            store.record_round(player="ada", arena="tank", opponent="human:bob", outcome="win", seat=0,
                               seed=seed, steps=300, match_id=mid, source="ui")
            store.record_round(player="bob", arena="tank", opponent="human:ada", outcome="loss", seat=1,
                               seed=seed, steps=300, match_id=mid, source="ui")
        ladder = leaderboard(store, "tank")
        assert find(ladder, "ada", "human").games == 2 and find(ladder, "bob", "human").games == 2
        # rated once each: the same as two single rows
    with Store(tmp_path / "q.sqlite3") as once:
        for seed in (11, 12):
            once.record_round(player="ada", arena="tank", opponent="human:bob", outcome="win", seed=seed)
        assert find(leaderboard(once, "tank"), "ada", "human").mu == pytest.approx(find(ladder, "ada", "human").mu)


def test_a_bot_with_no_bot_games_is_rated_by_the_people_it_beats(tmp_path):
    with Store(tmp_path / "p.sqlite3") as store:
        # a mirror game (the bot against itself) rates nobody, so it does not anchor the bot either
        store.record_games(arena="tank", a_spec="heuristic:3", b_spec="heuristic:3", rows=[("draw", 0, 1, 100, "timeout")])
        for i in range(6):
            store.record_round(player="ada", arena="tank", opponent="heuristic:3", outcome="loss", seed=i)
        store.record_round(player="ada", arena="tank", opponent="heuristic:3", outcome="win", seed=6)
        ladder = leaderboard(store, "tank")
        bot, ada = find(ladder, "heuristic:3", "bot"), find(ladder, "ada", "human")
        assert bot.mu > default_rating("heuristic:3", "bot").mu  # it moved: nothing anchors it
        assert [r.name for r in ladder] == ["heuristic:3", "ada"] and win_probability(ada, bot) < 0.5

