"""``playground tallies`` and ``playground leaderboard`` through ``main``, on real stores in tmp_path."""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import sqlite3

import pytest

from playground.cli import main
from playground.ratings import ladder_table_markdown, leaderboard
from playground.stats import score_of, wilson_interval
from playground.store import Store

_OUTCOME = {"W": "win", "D": "draw", "L": "loss", "A": "abandoned"}
DQN = "static/bots/tank_dqn.safetensors"


def _rounds(store: Store, player: str, opponent: str, outcomes: str, arena: str = "tank") -> None:
    """Rounds a person played in the web UI, outcome from the person's view."""
    for i, ch in enumerate(outcomes):
        store.record_round(player=player, arena=arena, opponent=opponent, outcome=_OUTCOME[ch], seed=i, steps=100)


def _games(store: Store, a: str, b: str, outcomes: str, arena: str = "tank", source: str = "eval") -> None:
    """Headless games of one eval (or tournament) run, outcome from A's view."""
    mid = store.new_match(arena=arena, a=a, b=b, source=source)
    rows = [(_OUTCOME[ch], i % 2, i // 2, 100, "") for i, ch in enumerate(outcomes)]
    store.record_games(arena=arena, a_spec=a, b_spec=b, rows=rows, match_id=mid, source=source)


@pytest.fixture
def db(tmp_path):
    """ada's 10-game matchups in tank (and one she left), bob's in sumo, a person pair, two bot evals."""
    path = tmp_path / "p.sqlite3"
    with Store(path) as store:
        _rounds(store, "ada", "heuristic:3", "WWDLWWWLWWA")
        _rounds(store, "ada", DQN, "LLDWL")
        _rounds(store, "bob", "heuristic:5", "WLWLWWLLWD", arena="sumo")
        mid = store.new_match(arena="tank", a="ada", b="human:cy")  # one round, stored for each of them
        for player, opponent, outcome, seat in (("ada", "human:cy", "win", 0), ("cy", "human:ada", "loss", 1)):
            store.record_round(player=player, arena="tank", opponent=opponent, outcome=outcome, seat=seat,
                               seed=0, steps=100, match_id=mid)
        _games(store, "heuristic:5", "random", "WWWWWWWWWD")
        _games(store, "random", "heuristic:5", "LL")  # the same pair the other way round: one row
    return path


def _json(capsys, *argv) -> dict:
    assert main(["tallies", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _rows(capsys, *argv) -> set[tuple[str, str, str]]:
    return {(t["arena"], t["player"], t["opponent"]) for t in _json(capsys, *argv)["tallies"]}


def test_the_table_has_one_row_per_matchup_counted_as_the_ui_counts(db, capsys):
    assert main(["tallies", "--db", str(db)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"tallies from {db}")
    row = next(line.split() for line in lines if line.split()[1:3] == ["ada", "heuristic:3"])
    # the abandoned round is its own column, outside W-D-L, games and score
    assert row == ["tank", "ada", "heuristic:3", "7-1-2", "10", "75.0%", "44.2%–91.9%", "1"]
    assert any(line.split()[1:3] == ["ada", DQN] and line.endswith("few games") for line in lines)
    assert len(lines) == 2 + 6  # title, header, and the six matchups
    with Store.open_read_only(db) as store:  # the UI's Tallies panel reads Store.tallies: the same numbers
        ui = {t.opponent: t for t in store.tallies("ada", "tank")}
    for t in _json(capsys, "--db", str(db), "--player", "ada")["tallies"]:
        assert t == dataclasses.asdict(ui[t["opponent"]])


@pytest.mark.parametrize("argv,expected", [
    ([], {("tank", "ada", "heuristic:3"), ("tank", "ada", DQN), ("tank", "ada", "human:cy"),
          ("tank", "cy", "human:ada"), ("sumo", "bob", "heuristic:5"), ("tank", "heuristic:5", "random")}),
    (["--arena", "sumo"], {("sumo", "bob", "heuristic:5")}),
    (["--player", "ada"], {("tank", "ada", "heuristic:3"), ("tank", "ada", DQN), ("tank", "ada", "human:cy")}),
    # a bot as the player: its matchups from its side, people's rounds too
    (["--player", "heuristic:5"], {("sumo", "heuristic:5", "bob"), ("tank", "heuristic:5", "random")}),
    (["--opponent", "heuristic:5"], {("sumo", "bob", "heuristic:5"), ("tank", "random", "heuristic:5")}),
    (["--opponent", "./static/bots/tank_dqn.safetensors"], {("tank", "ada", DQN)}),  # a spec as the store names it
    (["--opponent", "human:ada"], {("tank", "cy", "human:ada")}),
    (["--player", "ada", "--opponent", "heuristic:3", "--arena", "tank"], {("tank", "ada", "heuristic:3")}),
    (["--player", "ada", "--arena", "sumo"], set()),
])
def test_each_filter_narrows_the_rows(db, capsys, argv, expected):
    assert _rows(capsys, "--db", str(db), *argv) == expected


@pytest.mark.parametrize("shown", ["Tank DQN (tank_dqn.safetensors)", "tank_dqn.safetensors"])
def test_a_bot_is_found_by_the_name_the_web_ui_shows_it_by(db, capsys, shown):
    assert _rows(capsys, "--db", str(db), "--opponent", shown) == {("tank", "ada", DQN)}


def test_a_pair_stored_both_ways_round_is_one_row_from_its_first_a(db, capsys):
    [t] = _json(capsys, "--db", str(db), "--opponent", "random")["tallies"]
    assert (t["player"], t["wins"], t["draws"], t["losses"]) == ("heuristic:5", 11, 1, 0)


def test_since_counts_only_the_games_from_that_day_on(db, capsys):
    old = dt.datetime(2024, 5, 1, 12).timestamp()  # the evals and bob's rounds were played long ago
    con = sqlite3.connect(db)
    con.execute("UPDATE games SET created_at = ? WHERE source = 'eval' OR a_name = 'bob'", (old,))
    con.execute("UPDATE games SET created_at = ? WHERE a_name = 'ada' AND b_name = 'heuristic:3' AND seed < 4", (old,))
    con.commit()
    con.close()
    data = _json(capsys, "--db", str(db), "--since", dt.date.today().isoformat())
    assert data["filters"]["since"] == dt.date.today().isoformat()
    tallies = {(t["player"], t["opponent"]): t for t in data["tallies"]}
    assert set(tallies) == {("ada", "heuristic:3"), ("ada", DQN), ("ada", "human:cy"), ("cy", "human:ada")}
    assert (tallies["ada", "heuristic:3"]["games"], tallies["ada", "heuristic:3"]["abandoned"]) == (6, 1)  # WWWLWW, A
    assert _rows(capsys, "--db", str(db), "--since", "2024-05-01", "--arena", "sumo") == {("sumo", "bob", "heuristic:5")}
    assert _rows(capsys, "--db", str(db), "--since", "2024-05-02", "--arena", "sumo") == set()


def test_json_scores_and_intervals_are_the_stats_functions_on_the_same_counts(db, capsys):
    tallies = _json(capsys, "--db", str(db))["tallies"]
    assert tallies
    for t in tallies:
        assert t["games"] == t["wins"] + t["draws"] + t["losses"]
        assert t["score"] == pytest.approx(score_of(t["wins"], t["draws"], t["losses"]))
        assert [t["wilson_low"], t["wilson_high"]] == pytest.approx(wilson_interval(t["wins"], t["draws"], t["losses"]))


@pytest.mark.parametrize("since,needle", [
    ("2024-02-30", "argument --since: 2024-02-30 is no date: day is out of range for month"),
    ("2024-13-01", "argument --since: 2024-13-01 is no date: month must be in 1..12"),
    ("01/05/2024", "argument --since: expected a date as YYYY-MM-DD such as 2025-03-01, got '01/05/2024'"),
])
def test_a_bad_since_date_names_the_problem(db, capsys, since, needle):
    with pytest.raises(SystemExit) as exit_:
        main(["tallies", "--db", str(db), "--since", since])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_a_missing_store_is_refused_and_not_created_and_an_empty_one_says_nothing_is_recorded(tmp_path, capsys, monkeypatch):
    missing = tmp_path / "nope.sqlite3"
    for argv in (["tallies"], ["leaderboard", "tank"]):
        assert main([*argv, "--db", str(missing)]) == 2
        err = capsys.readouterr().err
        assert f"nothing recorded yet: no store at {missing}" in err and err.count("\n") == 1
    assert not missing.exists()
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))  # the default store: its folder is not made either
    assert main(["tallies"]) == 2
    assert f"no store at {tmp_path / 'data' / 'arena-playground' / 'playground.sqlite3'}" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()
    # a folder that does not exist: refused as eval and serve refuse it
    assert main(["tallies", "--db", str(tmp_path / "no" / "x.sqlite3")]) == 2
    assert f"the folder {tmp_path / 'no'} does not exist" in capsys.readouterr().err

    empty = tmp_path / "empty.sqlite3"
    Store(empty).close()
    for argv in (["tallies"], ["leaderboard", "tank"]):
        assert main([*argv, "--db", str(empty)]) == 0
        assert capsys.readouterr().out.startswith(f"nothing recorded yet in {empty}")
    assert _json(capsys, "--db", str(empty))["tallies"] == []


def test_no_matching_games_says_what_was_asked_and_suggests_a_near_name(db, capsys):
    assert main(["tallies", "--db", str(db), "--player", "adda"]) == 0
    assert capsys.readouterr().out == f"no games in {db} match --player adda; did you mean 'ada'?\n"


def test_an_unknown_arena_is_a_one_line_error(db, capsys):
    for argv in (["tallies", "--arena", "tnak"], ["leaderboard", "tnak"]):
        assert main([*argv, "--db", str(db)]) == 2
        assert "unknown arena 'tnak'; choose one of: tank" in capsys.readouterr().err


@pytest.mark.parametrize("journal", ["WAL", "DELETE"])  # WAL: what the UI and eval leave; DELETE: an older file
def test_reading_changes_nothing_in_the_file_and_leaves_no_side_files(db, capsys, journal):
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0].upper() == "WAL"  # as the Store wrote it
    con.execute(f"PRAGMA journal_mode = {journal}")
    con.close()
    before = db.read_bytes()
    assert main(["tallies", "--db", str(db)]) == 0
    assert main(["leaderboard", "tank", "--db", str(db)]) == 0
    assert db.read_bytes() == before
    assert sorted(p.name for p in db.parent.iterdir()) == [db.name]  # no -wal / -shm left behind
    db.chmod(0o444)  # a store the reader may not write: read-only, and still no traceback
    try:
        assert main(["tallies", "--db", str(db)]) == 0
    finally:
        db.chmod(0o644)


def test_a_schema_1_store_is_read_under_the_shipped_bots_one_name_without_migrating(tmp_path, capsys):
    path = tmp_path / "old.sqlite3"
    with Store(path) as store:
        _rounds(store, "ada", "/old/checkout/" + DQN, "WW")
        _rounds(store, "ada", "./" + DQN, "L")
    con = sqlite3.connect(path)
    con.execute("PRAGMA user_version = 1")  # as the previous version left it
    con.execute("PRAGMA journal_mode = DELETE")
    con.close()
    before = path.read_bytes()
    [t] = _json(capsys, "--db", str(path), "--opponent", DQN)["tallies"]
    assert (t["opponent"], t["wins"], t["losses"]) == (DQN, 2, 1)
    assert path.read_bytes() == before


def test_leaderboard_prints_the_ratings_ladder(db, capsys):
    with Store.open_read_only(db) as store:
        ratings = leaderboard(store, "tank")
    assert main(["leaderboard", "tank", "--db", str(db), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["arena"] == "tank" and data["db"] == str(db)
    assert [(r["name"], r["kind"], r["games"]) for r in data["ratings"]] == [(r.name, r.kind, r.games) for r in ratings]
    assert [r["ordinal"] for r in data["ratings"]] == pytest.approx([r.ordinal for r in ratings])
    assert {"mu", "sigma"} <= set(data["ratings"][0])

    assert main(["leaderboard", "tank", "--db", str(db), "--markdown"]) == 0
    assert capsys.readouterr().out == ladder_table_markdown(ratings, "tank") + "\n"

    assert main(["leaderboard", "tank", "--db", str(db)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["#", "name", "kind", "ordinal", "mu", "sigma", "games"]
    first = ratings[0]
    assert lines[2].split() == ["1", first.name, first.kind, f"{first.ordinal:.1f}", f"{first.mu:.1f}",
                                f"{first.sigma:.1f}", str(first.games)]
    assert len(lines) == 2 + len(ratings) + 1
    # the DQN and heuristic:3 played only ada: nothing anchors them, and the line says how to
    assert lines[-1].startswith(f"2 bots ({DQN}, heuristic:3) have no games against other bots here")
    assert f"`playground tournament tank {DQN} heuristic:3` anchors them" in lines[-1]
    # the round between two people is one game for each of them, though stored once per person
    assert next(r for r in ratings if r.name == "cy").games == 1

    assert main(["leaderboard", "soccer", "--db", str(db)]) == 0
    assert capsys.readouterr().out == f"no rated games in soccer in {db}: games are stored in sumo, tank\n"


def test_many_matchups_left_out_are_listed_one_a_line(tmp_path, capsys):
    db = tmp_path / "s.sqlite3"
    with Store(db) as store:
        for opponent in ("random", "heuristic:1", "heuristic:2", "heuristic:3"):
            store.record_game(arena="tank", a_spec="heuristic:5", b_spec=opponent, outcome="win", seed=0,
                              conditions="time_limit=10")
    assert main(["tallies", "--db", str(db)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("no games in") and lines[0].endswith("under the arena's own conditions")
    assert "`--conditions time_limit=10` tallies them):" in lines[1]
    assert lines[2:] == [f"  tank: heuristic:5 vs {o}: 1 games" for o in ("heuristic:1", "heuristic:2", "heuristic:3", "random")]
