"""The SQLite store on real files in tmp_path: round trips, restarts, threads, bad files."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from agents.play import GameResult
from playground.stats import wilson_interval
from playground.store import Store, StoreError, Tally, default_db_path


def _play(store: Store, outcomes: str, player="ada", opponent="heuristic:3", arena="tank") -> None:
    names = {"W": "win", "D": "draw", "L": "loss", "A": "abandoned"}
    for i, ch in enumerate(outcomes):
        store.record_round(player=player, arena=arena, opponent=opponent, outcome=names[ch], seed=i, steps=100 + i)


def test_round_trip_tally(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    _play(store, "WWDLWWWLWW")
    t = store.tally("ada", "tank", "heuristic:3")
    assert isinstance(t, Tally)
    assert (t.wins, t.draws, t.losses, t.abandoned, t.games) == (7, 1, 2, 0, 10)
    assert t.score == pytest.approx(7.5 / 10)
    assert (t.wilson_low, t.wilson_high) == pytest.approx(wilson_interval(7, 1, 2))
    assert t.last10 == "WWDLWWWLWW"
    assert t.few_games is False
    assert store.running_score("ada", "tank", "heuristic:3")[:4] == pytest.approx([100.0, 100.0, 250 / 3, 62.5])
    store.close()


def test_abandoned_rounds_are_not_played_games(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    _play(store, "WAALA")
    t = store.tally("ada", "tank", "heuristic:3")
    assert (t.wins, t.losses, t.abandoned, t.games) == (1, 1, 3, 2)
    assert t.score == 0.5 and t.last10 == "WL" and t.few_games
    assert store.running_score("ada", "tank", "heuristic:3") == [100.0, 50.0]
    empty = store.tally("ada", "tank", "random")
    assert (empty.games, empty.score, empty.last10, empty.few_games) == (0, 0.0, "", True)
    assert (empty.wilson_low, empty.wilson_high) == (0.0, 1.0)


def test_last10_keeps_only_the_newest_ten(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    _play(store, "LLLLL" + "WWWWWDDDDD")
    assert store.tally("ada", "tank", "heuristic:3").last10 == "WWWWWDDDDD"


def test_bad_outcome_is_rejected_and_nothing_written(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    with pytest.raises(ValueError, match="outcome"):
        store.record_round(player="ada", arena="tank", opponent="random", outcome="victory")
    with pytest.raises(ValueError, match="seat"):
        store.record_round(player="ada", arena="tank", opponent="random", outcome="win", seat=2)
    with pytest.raises(ValueError, match="outcome"):
        store.record_games(arena="tank", a_spec="x", b_spec="y", rows=[("win", 0, 1, 1, ""), ("tie", 0, 1, 1, "")])
    assert store.games() == []


def test_survives_a_restart(tmp_path):
    path = tmp_path / "p.sqlite3"
    store = Store(path)
    _play(store, "WDLWA")
    before = store.tally("ada", "tank", "heuristic:3")
    store.close()
    again = Store(path)
    assert again.tally("ada", "tank", "heuristic:3") == before
    _play(again, "W")
    assert again.tally("ada", "tank", "heuristic:3").wins == before.wins + 1
    again.close()


def test_tallies_one_per_opponent_most_games_first(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    _play(store, "WL", opponent="random")
    _play(store, "WWDLL", opponent="heuristic:5")
    _play(store, "A", opponent="heuristic:1")
    _play(store, "WWW", opponent="heuristic:5", arena="sumo")  # another arena: not counted
    ts = store.tallies("ada", "tank")
    assert [t.opponent for t in ts] == ["heuristic:5", "random", "heuristic:1"]
    assert [t.games for t in ts] == [5, 2, 0]


def test_headless_games_share_the_store_and_read_from_either_side(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    mid = store.new_match(arena="tank", a="heuristic:5", b="random", source="eval")
    results = [
        GameResult(seed=0, a_seat=0, winner="A", end_cause="kill", steps=120, score=(1, 0)),
        GameResult(seed=0, a_seat=1, winner=None, end_cause="timeout", steps=900, score=(0, 0)),
        GameResult(seed=1, a_seat=0, winner="B", end_cause="kill", steps=300, score=(0, 1)),
    ]
    ids = store.record_games(arena="tank", a_spec="heuristic:5", b_spec="random", results=results, match_id=mid)
    assert len(ids) == 3
    store.record_game(arena="tank", a_spec="random", b_spec="heuristic:5", outcome="loss", seed=7, source="tournament")
    a = store.tally("heuristic:5", "tank", "random")
    assert (a.wins, a.draws, a.losses) == (2, 1, 1)
    b = store.tally("random", "tank", "heuristic:5")
    assert (b.wins, b.draws, b.losses) == (1, 1, 2)
    rows = store.games(match_id=mid)
    assert [r["outcome"] for r in rows] == ["win", "draw", "loss"]
    assert [r["a_seat"] for r in rows] == [0, 1, 0]
    assert rows[1]["end_cause"] == "timeout" and rows[0]["source"] == "eval"
    assert store.policies() == ["heuristic:5", "random"]


def test_two_threads_write_and_read_at_once(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    errors = []

    def worker(name: str) -> None:
        try:
            for i in range(100):
                store.record_round(player=name, arena="tank", opponent="random", outcome="win" if i % 2 else "loss")
                store.tally(name, "tank", "random")
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(n,)) for n in ("ada", "bob")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    for name in ("ada", "bob"):
        t = store.tally(name, "tank", "random")
        assert (t.wins, t.losses) == (50, 50)
    assert store.players() == ["ada", "bob"]


def test_two_stores_on_one_file(tmp_path):
    """The web UI and a CLI eval may hold the file open at the same time."""
    path = tmp_path / "p.sqlite3"
    ui, cli = Store(path), Store(path)
    _play(ui, "WW", opponent="random")
    cli.record_game(arena="tank", a_spec="random", b_spec="ada", outcome="win")
    assert ui.tally("ada", "tank", "random").losses == 1
    assert cli.tally("ada", "tank", "random").wins == 2
    assert sqlite3.connect(path).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_corrupt_file_gives_an_error_naming_the_path(tmp_path):
    bad = tmp_path / "notes.sqlite3"
    bad.write_bytes(b"this is not a database, just some text " * 50)
    with pytest.raises(StoreError) as info:
        Store(bad)
    assert str(bad) in str(info.value) and "not a playground SQLite database" in str(info.value)


def test_a_directory_is_not_a_store(tmp_path):
    with pytest.raises(StoreError) as info:
        Store(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_default_path_honours_xdg_data_home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    path = default_db_path()
    assert path == tmp_path / "data" / "arena-playground" / "playground.sqlite3"
    assert path.parent.is_dir()


def test_a_human_opponent_is_a_player_not_a_policy(tmp_path):
    store = Store(tmp_path / "p.sqlite3")
    store.record_round(player="ada", arena="tank", opponent="human:bob", outcome="win")
    store.record_round(player="bob", arena="tank", opponent="human:ada", outcome="loss", seat=1)
    assert store.players() == ["ada", "bob"] and store.policies() == []
    assert store.tally("ada", "tank", "human:bob").wins == 1
    assert store.games()[0]["b_kind"] == "player"


def test_a_schema_1_store_renames_the_shipped_bots_to_one_name_and_keeps_every_game(tmp_path, monkeypatch):
    """Before schema 2 the UI stored a shipped bot by its absolute path (which a moved checkout
    changes) and the CLI as typed: one bot under several names in tallies and the ladder."""
    path = tmp_path / "old.sqlite3"
    spellings = ["/old/checkout/static/bots/tank_dqn.safetensors", "/tmp/x/static/bots/tank_dqn.safetensors",
                 "./static/bots/tank_dqn.safetensors", "static/bots/tank_dqn.safetensors"]
    mine = "/home/u/static/bots/mine.safetensors"  # no shipped bot of that name: the user's own, kept
    from agents.specs import SHIPPED_BOTS

    other = tmp_path / "project" / "static" / "bots" / "tank_dqn.safetensors"  # a file of that name, not ours
    other.parent.mkdir(parents=True)
    other.write_bytes(b"another bot")
    clone = tmp_path / "clone" / "static" / "bots" / "tank_dqn.safetensors"  # another checkout's copy of ours
    clone.parent.mkdir(parents=True)
    clone.write_bytes((SHIPPED_BOTS / "tank_dqn.safetensors").read_bytes())
    spellings.append(str(clone))
    with Store(path) as store:
        _play(store, "D", opponent=str(other))
        for k, name in enumerate(spellings):
            _play(store, "WL"[k % 2] * (k + 1), opponent=name)
        _play(store, "WW", opponent=mine)
        mid = store.new_match(arena="tank", a="dqn:/tmp/x/static/bots/tank_dqn.safetensors", b="random", source="eval")
        store.record_games(arena="tank", a_spec="dqn:/tmp/x/static/bots/tank_dqn.safetensors", b_spec="random",
                           rows=[("win", 0, 1, 10, "")], match_id=mid)
        store.new_blind_session(blind_id="b1", player="ada", arena="tank", seed=0, rounds_per_opponent=1,
                                labels={spellings[0]: "A", "__person__": "B"}, plan=["A", "B"])
        store.record_blind_round(blind_id="b1", round=0, player="ada", label="A", truth_kind="bot",
                                 truth_name=spellings[0], game_id=None, outcome="win")
        greedy = tmp_path / "runs" / "greedy.safetensors"  # a user's DQN, stored by the old CLI as dqn:PATH
        greedy.parent.mkdir()
        greedy.write_bytes((SHIPPED_BOTS / "tank_dqn.safetensors").read_bytes())
        _play(store, "L", opponent=f"dqn:{greedy}")
        _play(store, "W", opponent="../elsewhere/static/bots/tank_dqn.safetensors")  # relative to an unknown folder
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA user_version = 1")  # as the previous version left it
    conn.close()
    monkeypatch.chdir(other.parent.parent.parent)  # a folder with its own static/bots: the names do not depend on it

    with Store(path) as store:
        name = "static/bots/tank_dqn.safetensors"
        assert store.tally("ada", "tank", str(greedy)).losses == 1  # dqn: on a greedy net is the bare file
        assert store.tally("ada", "tank", "../elsewhere/static/bots/tank_dqn.safetensors").wins == 1
        t = store.tally("ada", "tank", name)
        assert t.games == 1 + 2 + 3 + 4 + 5 and (t.wins, t.losses) == (1 + 3 + 5, 2 + 4)  # every game, under one name
        assert store.tally("ada", "tank", mine).games == 2
        assert store.tally("ada", "tank", str(other)).draws == 1  # another bot that shares the name keeps its own
        assert sorted(store.policies()) == sorted([name, mine, str(other), "random", str(greedy),
                                                   "../elsewhere/static/bots/tank_dqn.safetensors"])
        assert [g["a_name"] for g in store.games(source="eval")] == [name]
        assert store.blind_rounds("b1")[0]["truth_name"] == name
        assert store.blind_sessions()[0]["reveal"] == {"A": name, "B": "__person__"}
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA user_version").fetchone()[0] == 2
    conn.close()


def test_a_read_only_open_of_a_schema_1_store_reads_the_shipped_bots_new_names_and_changes_nothing(tmp_path):
    path = tmp_path / "old.sqlite3"
    old = "/old/checkout/static/bots/tank_dqn.safetensors"
    with Store(path) as store:
        store.new_blind_session(blind_id="b1", player="ada", arena="tank", seed=0, rounds_per_opponent=1,
                                labels={old: "A"}, plan=["A"])
        store.record_blind_round(blind_id="b1", round=0, player="ada", label="A", truth_kind="bot",
                                 truth_name=old, game_id=None, outcome="win")
        _play(store, "W", opponent=old)
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA user_version = 1")
    conn.close()
    before = path.read_bytes()
    name = "static/bots/tank_dqn.safetensors"
    with Store.open_read_only(path, tables=("blind_sessions", "blind_rounds")) as store:
        assert store.blind_rounds("b1")[0]["truth_name"] == name
        assert store.blind_sessions()[0]["reveal"] == {"A": name}
        assert [g["b_name"] for g in store.games()] == [name]
    assert path.read_bytes() == before
