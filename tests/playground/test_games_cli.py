"""``playground games``: the stored games (or matches) one row each, through ``main`` on real stores."""

from __future__ import annotations

import csv
import io
import json

import pytest

from envs.arena import PHYSICS_DT
from playground.cli import main
from playground.commands.games import GAME_COLUMNS, MATCH_COLUMNS
from playground.stats import wilson_interval
from playground.store import Store

DQN = "static/bots/tank_dqn.safetensors"
_OUTCOME = {"W": "win", "D": "draw", "L": "loss", "A": "abandoned"}


def _series(store: Store, player: str, opponent: str, outcomes: str, best_of: int | None = None,
            play_all: bool = False) -> str:
    """One best-of-N match a person played in the web UI (outcomes from the person's side), seats swapped each
    round; with ``best_of``, stored as the web UI does, its plan with its first round."""
    mid = store.new_match(arena="tank", a=player, b=opponent) if best_of is None else f"series-{len(outcomes)}-{best_of}"
    for i, ch in enumerate(outcomes):
        store.record_round(player=player, arena="tank", opponent=opponent, outcome=_OUTCOME[ch], seed=100 + i,
                           steps=60 * (i + 1), end_cause="kill", match_id=mid, seat=i % 2, best_of=best_of,
                           play_all=play_all)
    return mid


@pytest.fixture
def db(tmp_path):
    """ada: a blind match vs heuristic:1, then a 10-game series vs heuristic:1 and one vs the DQN;
    an eval of heuristic:5 vs ada's opponent heuristic:1 (in the store the other way round)."""
    path = tmp_path / "p.sqlite3"
    with Store(path) as store:
        blind = _series(store, "ada", "heuristic:1", "WDL")
        store.new_blind_session(blind_id="b1", player="ada", arena="tank", seed=0, rounds_per_opponent=3,
                                labels={"heuristic:1": "A"}, plan=["heuristic:1"] * 3)
        store.link_blind_games("b1", [g["id"] for g in store.games(match_id=blind)])
        _series(store, "ada", "heuristic:1", "WWWDLWWWLA", best_of=10, play_all=True)  # a study's 10-game matchup
        _series(store, "ada", DQN, "LLD", best_of=5)
        mid = store.new_match(arena="tank", a="heuristic:1", b="heuristic:5", source="eval")
        store.record_games(arena="tank", a_spec="heuristic:1", b_spec="heuristic:5", match_id=mid, source="eval",
                           rows=[("loss", 0, 7, 300, "kill"), ("draw", 1, 7, 3600, "timeout")])
    return path


def _json(capsys, *argv) -> list[dict]:
    assert main(["games", *argv, "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)["rows"]


def test_each_game_is_a_row_from_the_asked_for_players_side(db, capsys):
    rows = _json(capsys, "--db", str(db), "--opponent", "heuristic:1")
    assert [r["player"] for r in rows] == ["ada"] * 13 + ["heuristic:5"] * 2
    evals = rows[-2:]  # stored as heuristic:1's games: turned round, seat and outcome too
    assert [(r["outcome"], r["player_seat"], r["opponent"]) for r in evals] == [("win", 1, "heuristic:1"),
                                                                              ("draw", 0, "heuristic:1")]
    assert [r["seconds"] for r in evals] == [round(300 * PHYSICS_DT, 2), round(3600 * PHYSICS_DT, 2)]
    assert {r["source"] for r in evals} == {"eval"} and evals[0]["match"] == evals[1]["match"]
    mine = _json(capsys, "--db", str(db), "--player", "ada")
    assert "".join(r["outcome"][0].upper() for r in mine) == "WDLWWWDLWWWLALLD"
    assert [r["counted"] for r in mine].count(False) == 1  # the abandoned round
    assert [r["blind"] for r in mine] == ["b1"] * 3 + [""] * 13
    assert set(rows[0]) == set(GAME_COLUMNS)


def test_per_match_rows_say_won_x_of_n_as_the_tallies_count(db, capsys):
    rows = _json(capsys, "--db", str(db), "--player", "ada", "--per-match")
    assert [(r["wins"], r["draws"], r["losses"], r["abandoned"]) for r in rows] == [(1, 1, 1, 0), (6, 1, 2, 1),
                                                                                    (0, 1, 2, 0)]
    series = rows[1]
    assert series["games"] == 9 and series["score"] == round(6.5 / 9, 4)
    low, high = wilson_interval(6, 1, 2)
    assert (series["wilson_low"], series["wilson_high"]) == (round(low, 4), round(high, 4))
    assert set(series) == set(MATCH_COLUMNS) and rows[0]["blind"] == "b1" and series["blind"] == ""
    # each series' seat balance, counted games only (the abandoned 10th round sat in seat 1)
    assert [(r["seat0_games"], r["seat1_games"]) for r in rows] == [(2, 1), (5, 4), (2, 1)]
    assert main(["games", "--db", str(db), "--player", "ada", "--per-match"]) == 0
    table = capsys.readouterr().out
    assert "seats 0/1" in table and " 5/4 " in table, table
    # each series beside its planned length: the blind one and the eval have none
    assert [(r["best_of"], r["play_all"]) for r in rows] == [(None, None), (10, True), (5, False)]
    assert " 9 of 10 " in table and " 3, best of 5 " in table, table


def test_a_match_between_two_people_is_a_row_for_each_of_them(tmp_path, capsys):
    path = tmp_path / "hh.sqlite3"
    with Store(path) as store:
        mid = store.new_match(arena="tank", a="alice", b="human:bob")
        for i, (alice, bob) in enumerate((("win", "loss"), ("win", "loss"), ("loss", "win"))):
            store.record_round(player="alice", arena="tank", opponent="human:bob", outcome=alice, seat=0, seed=i, match_id=mid)
            store.record_round(player="bob", arena="tank", opponent="human:alice", outcome=bob, seat=1, seed=i, match_id=mid)
    rows = _json(capsys, "--db", str(path), "--per-match")
    assert [(r["player"], r["opponent"], r["wins"], r["losses"]) for r in rows] == [("alice", "human:bob", 2, 1),
                                                                                    ("bob", "human:alice", 1, 2)]
    # asked for one of them, each round once, from their side (bob's own row is not turned round into a second)
    for asked in (["--player", "alice"], ["--player", "human:alice"], ["--opponent", "human:bob"]):
        [one] = _json(capsys, "--db", str(path), "--per-match", *asked)
        assert (one["player"], one["wins"], one["losses"], one["games"]) == ("alice", 2, 1, 3), asked
        assert len(_json(capsys, "--db", str(path), *asked)) == 3


def test_blind_games_can_be_kept_apart(db, capsys):
    assert len(_json(capsys, "--db", str(db), "--player", "ada", "--blind", "only")) == 3
    apart = _json(capsys, "--db", str(db), "--player", "ada", "--blind", "exclude", "--opponent", "heuristic:1")
    assert len(apart) == 10 and not any(r["blind"] for r in apart)


def test_a_match_by_a_shortened_id_and_a_bot_by_the_name_the_ui_shows(db, capsys):
    with Store(db) as store:
        dqn_match = next(g["match_id"] for g in store.games() if g["b_name"] == DQN)
    rows = _json(capsys, "--db", str(db), "--match", dqn_match[:8])
    assert [r["outcome"] for r in rows] == ["loss", "loss", "draw"]
    named = _json(capsys, "--db", str(db), "--opponent", "Tank DQN (tank_dqn.safetensors)")
    assert [r["game"] for r in named] == [r["game"] for r in rows]
    assert main(["games", "--db", str(db), "--match", dqn_match[:5]]) == 2
    assert "at least its first 8 characters" in capsys.readouterr().err


def test_csv_to_a_file_is_not_written_over_without_force(db, tmp_path, capsys):
    out = tmp_path / "ada.csv"
    assert main(["games", "--db", str(db), "--player", "ada", "--format", "csv", "--out", str(out)]) == 0
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert len(rows) == 16 and tuple(rows[0]) == GAME_COLUMNS and rows[0]["counted"] == "True"
    out.write_text("notes")
    assert main(["games", "--db", str(db), "--format", "csv", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_text() == "notes"
    assert main(["games", "--db", str(db), "--format", "csv", "--out", str(out), "--force"]) == 0
    assert len(out.read_text().splitlines()) == 1 + 18


def test_out_makes_missing_folders_and_names_a_file_in_the_way(db, tmp_path, capsys):
    out = tmp_path / "study" / "day1" / "games.json"
    assert main(["games", "--db", str(db), "--format", "json", "--out", str(out)]) == 0
    assert len(json.loads(out.read_text())["rows"]) == 18
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep")
    assert main(["games", "--db", str(db), "--out", str(blocker / "games.txt")]) == 2
    err = capsys.readouterr().err
    assert f"{blocker} is a file, not a folder" in err and "Traceback" not in err and blocker.read_text() == "keep"
    assert main(["games", "--db", str(db), "--out", str(tmp_path / "study")]) == 2
    assert "is a folder; give a file name" in capsys.readouterr().err


def test_the_table_names_bots_by_their_files_and_marks_blind_and_uncounted_rounds(db, capsys):
    assert main(["games", "--db", str(db), "--player", "ada"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("16 games from") and "tank_dqn.safetensors" in text and DQN not in text
    assert sum(" blind" in line for line in text.splitlines()) == 3
    assert main(["games", "--db", str(db), "--player", "adda"]) == 0
    assert "did you mean 'ada'?" in capsys.readouterr().out


def test_a_game_of_an_earlier_version_of_a_bots_file_is_listed_not_counted(tmp_path, capsys):
    bot = tmp_path / "bot.py"
    bot.write_text("def act(observation):\n    return [0.0] * 6\n")
    spec = f"py:{bot}"
    path = tmp_path / "v.sqlite3"
    with Store(path) as store:
        _series(store, "ada", spec, "WW")
    bot.write_text("def act(observation):\n    return [1.0] * 6\n")  # edited: a new version
    with Store(path) as store:
        _series(store, "ada", spec, "L")
    rows = _json(capsys, "--db", str(path), "--player", "ada")
    assert [r["counted"] for r in rows] == [False, False, True]
    assert rows[0]["opponent_version"] != rows[2]["opponent_version"] != ""
    per_match = _json(capsys, "--db", str(path), "--player", "ada", "--per-match")
    assert [(m["games"], m["not_counted"]) for m in per_match] == [(0, 2), (1, 0)]


def test_a_store_from_before_blind_sessions_is_listed_too(db, capsys):
    import sqlite3

    conn = sqlite3.connect(db)
    conn.executescript("DROP TABLE blind_games; DROP TABLE blind_rounds; DROP TABLE blind_sessions;")
    conn.close()
    rows = _json(capsys, "--db", str(db), "--player", "ada")
    assert len(rows) == 16 and not any(r["blind"] for r in rows)


def test_the_table_has_a_conditions_column_once_a_game_was_played_under_others(db, capsys):
    with Store(db) as store:
        store.record_game(arena="tank", a_spec="heuristic:1", b_spec="heuristic:5", outcome="draw", seed=99,
                          source="eval", conditions="time_limit=2")
    assert main(["games", "--db", str(db), "--opponent", "heuristic:5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:5] == ["game", "time", "arena", "conditions", "match"]
    assert [line.split()[4] for line in lines[2:]] == ["own", "own", "time_limit=2"]
    assert main(["games", "--db", str(db), "--player", "ada"]) == 0  # none of ada's: no such column
    assert "conditions" not in capsys.readouterr().out.splitlines()[1]


def test_two_bots_whose_files_share_a_name_are_told_apart_and_that_name_alone_is_refused(tmp_path, capsys):
    db = tmp_path / "p.sqlite3"
    with Store(db) as store:
        for folder, seed in (("mine", 3), ("theirs", 4)):
            store.record_game(arena="tank", a_spec=str(tmp_path / folder / "net.safetensors"), b_spec="random",
                              outcome="win", seed=seed, steps=600, end_cause="kill")
    assert main(["games", "--db", str(db)]) == 0
    table = capsys.readouterr().out
    assert "mine/net.safetensors" in table and "theirs/net.safetensors" in table
    head = table.splitlines()[1]
    assert head.split()[:9] == ["game", "time", "arena", "match", "player", "opponent", "seat", "outcome", "seed"]
    at = head.index("seed")  # (right-aligned under its header)
    assert [line[at - 2:at + 4].strip() for line in table.splitlines()[2:4]] == ["3", "4"]
    for command in (["games"], ["tallies"]):
        assert main([*command, "--db", str(db), "--player", "net.safetensors"]) == 2
        err = capsys.readouterr().err
        assert "--player net.safetensors: 2 stored bots go by that name" in err and "give the one meant by its path" in err
    assert main(["tallies", "--db", str(db), "--player", str(tmp_path / "mine" / "net.safetensors"), "--json"]) == 0
    assert [t["games"] for t in json.loads(capsys.readouterr().out)["tallies"]] == [1]


def test_film_plays_a_stored_bot_game_again_and_says_whether_it_is_the_stored_one(tmp_path, capsys):
    from PIL import Image

    db = str(tmp_path / "e.sqlite3")
    bot = tmp_path / "sitter.py"
    bot.write_text("def act(observation):\n    return 7\n")  # idle: heuristic:1 shoots it where it sits
    assert main(["eval", "tank", f"py:{bot}", "heuristic:1", "--games", "2", "--seed", "5", "--db", db,
                 "--no-progress"]) == 0
    with Store(db) as store:
        second = store.games()[1]  # the bot in seat 1
        store.record_round(player="ada", arena="tank", opponent="random", outcome="win", seed=1)
    capsys.readouterr()
    gif = tmp_path / "films" / "second.gif"
    assert main(["games", "--db", db, "--film", str(second["id"]), "--gif", str(gif), "--format", "json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["same"] and r["a_seat"] == 1 and r["seed"] == 5 and r["changed_files"] == []
    assert r["replayed"] == {"outcome": second["outcome"], "end_cause": second["end_cause"], "physics_steps": second["steps"]}
    with Image.open(gif) as im:
        assert 10 < im.n_frames <= r["pictures"]  # (the GIF writer merges pictures that did not change)
    bot.write_text("def act(observation):\n    return 0\n")  # edited since: it drives up now
    assert main(["games", "--db", db, "--film", str(second["id"]), "--gif", str(gif)]) == 0
    said = capsys.readouterr().out
    assert f"game {second['id']} (tank: sitter.py in seat 1 vs heuristic:1, seed 5)" in said
    assert "another game than the stored one, as sitter.py changed since it was played" in said  # (41.6 s, not 24.6)
    for argv, needle in ((["--film", "3", "--gif", str(gif)], "a round a person played cannot be played again"),
                         (["--film", "99", "--gif", str(gif)], "--film 99: no game of that id"),
                         (["--film", "1"], "--film GAME and --gif FILE.gif go together")):
        assert main(["games", "--db", db, *argv]) == 2
        assert needle in capsys.readouterr().err
