"""A file bot retrained (or edited) under the same name is another bot: the store keeps each
game's file version, and tallies, the leaderboard and eval's repeated-seed check count only the
games of the file as it is now, saying how many they left out."""

from __future__ import annotations

import os
import sqlite3

from agents.specs import spec_file
from playground.bot_versions import file_version
from playground.cli import main
from playground.hud import tallies_markdown
from playground.ratings import leaderboard
from playground.store import Store


def _eval(store: Store, a: str, b: str, outcomes: list[str], first_seed: int = 0) -> None:
    rows = [(o, i % 2, first_seed + i // 2, 100, "") for i, o in enumerate(outcomes)]
    store.record_games(arena="tank", a_spec=a, b_spec=b, rows=rows, match_id=store.new_match(arena="tank", a=a, b=b))


def test_versions_are_file_digests_and_built_ins_have_none(tmp_path):
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"first weights")
    bot = tmp_path / "bot.py"
    bot.write_text("def act(obs):\n    return 0\n")
    first = file_version(str(net))
    assert first and len(first) == 12 and file_version(f"dqn:{net}") == first
    assert spec_file(f"py:{bot}:act") == bot and file_version(f"py:{bot}")
    for spec in ("random", "heuristic:3", "alice", f"{tmp_path}/missing.safetensors", "py:some_module"):
        assert file_version(spec) is None, spec
    net.write_bytes(b"second, longer weights")
    assert file_version(str(net)) not in (None, first)


def test_a_retrained_file_starts_a_new_tally_and_lists_the_old_games(tmp_path):
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    spec = str(net)
    with Store(tmp_path / "s.sqlite3") as store:
        _eval(store, spec, "random", ["win"] * 6)
        store.record_round(player="ada", arena="tank", opponent=spec, outcome="loss")
        before = store.tally(spec, "tank", "random")
        assert (before.wins, before.games, before.earlier_versions) == (6, 6, 0)

        net.write_bytes(b"v2, retrained")  # train --force into the same file
        after = store.tally(spec, "tank", "random")
        assert (after.games, after.earlier_versions, after.last10) == (0, 6, "")
        _eval(store, spec, "random", ["loss", "draw"], first_seed=100)
        now = store.tally(spec, "tank", "random")
        assert (now.wins, now.draws, now.losses, now.earlier_versions) == (0, 1, 1, 6)
        assert store.running_score(spec, "tank", "random") == [0.0, 25.0]
        # a person's rounds against it too, and from either side
        ada = store.tally("ada", "tank", spec)
        assert (ada.games, ada.earlier_versions) == (0, 1)
        assert store.tally("random", "tank", spec).earlier_versions == 6

        # the leaderboard rates the new file only: its one loss and draw, not the six old wins
        rated = {r.name: r for r in leaderboard(store, "tank")}
        assert rated[spec].games == 2 and "ada" not in rated
        # eval's repeated-seed check: the old version's seeds 0..2 are not games to repeat
        assert store.stored_seeds("tank", spec, "random", 0, 2) == (0, 100)
        assert store.stored_seeds("tank", spec, "random", 100, 100) == (2, 100)

        md = tallies_markdown("ada", "tank", store.tallies("ada", "tank"), label=lambda s: "net")
        assert "earlier version of the file (not counted): net 1" in md


def test_rows_from_before_versions_and_a_deleted_file_still_count(tmp_path):
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    path = tmp_path / "s.sqlite3"
    with Store(path) as store:
        _eval(store, str(net), "random", ["win", "loss"])
    conn = sqlite3.connect(path)
    conn.execute("UPDATE games SET a_version = NULL")  # as an older store's rows are
    conn.commit()
    conn.close()
    net.write_bytes(b"v2, another net")
    with Store(path) as store:
        t = store.tally(str(net), "tank", "random")
        assert (t.games, t.earlier_versions) == (2, 0)  # no version kept: nothing to tell them apart by
        _eval(store, str(net), "random", ["win"])
        net.unlink()
        assert store.tally(str(net), "tank", "random").games == 3  # gone: no version to compare with


def test_a_store_without_version_columns_reads_and_gains_them_on_open(tmp_path):
    path = tmp_path / "old.sqlite3"
    with Store(path) as store:
        _eval(store, "heuristic:3", "random", ["win", "draw"])
    conn = sqlite3.connect(path)
    conn.execute("ALTER TABLE games DROP COLUMN a_version")
    conn.execute("ALTER TABLE games DROP COLUMN b_version")
    conn.commit()
    conn.close()
    reader = Store.open_read_only(path, tables=("games",))
    try:
        assert reader.tally("heuristic:3", "tank", "random").games == 2
        assert reader.stored_seeds("tank", "heuristic:3", "random", 0, 5) == (2, 0)
        assert len(reader.games(arena="tank", current_versions=True)) == 2
    finally:
        reader.close()
    with Store(path) as store:  # a writable open adds them, and old rows read as unversioned
        cols = {r[1] for r in store._conn.execute("PRAGMA table_info(games)")}
        assert {"a_version", "b_version"} <= cols
        assert store.tally("heuristic:3", "tank", "random").games == 2


def test_tallies_cli_says_which_games_an_earlier_version_played(tmp_path, capsys):
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    db = tmp_path / "s.sqlite3"
    with Store(db) as store:
        _eval(store, str(net), "random", ["win"] * 4)
        net.write_bytes(b"v2, retrained")
        _eval(store, str(net), "random", ["loss"], first_seed=50)
    assert main(["tallies", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "0-0-1" in out and "4 games" in out and "earlier version" not in out.split("\n")[0]
    assert "the bot's file has changed since they were played" in out
    assert main(["tallies", "--db", str(db), "--json"]) == 0
    import json

    (row,) = json.loads(capsys.readouterr().out)["tallies"]
    assert (row["games"], row["earlier_versions"]) == (1, 4)
    net.write_bytes(b"v3, retrained again: no game of this one yet")
    assert main(["tallies", "--db", str(db)]) == 0
    head, line = capsys.readouterr().out.splitlines()[1:3]
    assert head.split()[-1] == "note" and "0-0-0" in line and line.endswith("none by the file as it is now (see below)")


def test_leaderboard_says_the_bots_file_changed_when_that_left_nothing_to_rate(tmp_path, capsys):
    """Not "its rounds there were all abandoned": none were; the bot was retrained into its file."""
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    db = tmp_path / "s.sqlite3"
    with Store(db) as store:
        _eval(store, str(net), "random", ["win"] * 4)
    net.write_bytes(b"v2, retrained")
    assert main(["leaderboard", "tank", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "the bots' files have changed since their 4 games there were played" in out and "abandoned" not in out, out


def test_the_ladder_says_which_games_it_leaves_out_because_a_bots_file_changed(tmp_path, capsys):
    # the edited bot drops off the ladder (and the bot only it played): said, not silent
    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    db = tmp_path / "s.sqlite3"
    with Store(db) as store:
        _eval(store, str(net), "heuristic:5", ["win"] * 3)
        _eval(store, "random", "heuristic:1", ["loss"] * 2, first_seed=100)
    net.write_bytes(b"v1 # a comment")
    assert main(["leaderboard", "tank", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "ladder of tank" in out and "net.safetensors" not in out.split("not rated")[0], out
    assert f"not rated, as the bot's file has changed since they were played" in out
    assert f"{net} vs heuristic:5: 3 games" in out


def test_eval_stamps_the_version_that_played_not_the_file_at_the_end(tmp_path, capsys, monkeypatch):
    """A bot whose file changes mid-run (here it rewrites itself, as a retrain would) has its games
    stored as the version it started with: they are not the new file's."""
    monkeypatch.chdir(tmp_path)
    bot = tmp_path / "selfedit.py"
    bot.write_text(
        "from pathlib import Path\n"
        "def act(observation):\n"
        "    p = Path(__file__)\n"
        "    mark = '#' + ' edited'  # (spelt apart: the file's own text holds it only once it is added)\n"
        "    if mark not in p.read_text():\n"
        "        p.write_text(p.read_text() + mark + '\\n')\n"
        "    return [0.0, 0.0, 0.0, 0.0]\n"
    )
    spec, db = f"py:{bot}", tmp_path / "s.sqlite3"
    first = file_version(spec)
    assert main(["eval", "tank", spec, "random", "--games", "2", "--workers", "1", "--db", str(db),
                 "--time-limit", "1", "--json"]) == 0
    assert "changed while its games were played" in capsys.readouterr().err
    assert file_version(spec) != first
    with Store(db) as store:
        assert {g["a_version"] for g in store.games()} == {first}
        t = store.tally(spec, "tank", "random", conditions="time_limit=1")  # (the games ran under --time-limit 1)
        assert (t.games, t.earlier_versions) == (0, 2)


def test_a_ui_seat_keeps_the_version_it_loaded(tmp_path):
    from playground.session import Seat

    net = tmp_path / "net.safetensors"
    net.write_bytes(b"v1")
    seat = Seat("bot", str(net))
    loaded = seat.version
    assert loaded == file_version(str(net)) and Seat("pilot", "ada").version is None
    net.write_bytes(b"v2, retrained while the tab plays on")
    with Store(tmp_path / "s.sqlite3") as store:
        store.record_round(player="ada", arena="tank", opponent=str(net), outcome="win", opponent_version=seat.version)
        assert store.games()[0]["b_version"] == loaded
        assert store.tally("ada", "tank", str(net)).earlier_versions == 1
        # an abandoned round of the old version is just abandoned: it was never going to count
        store.record_round(player="ada", arena="tank", opponent=str(net), outcome="abandoned", opponent_version=loaded)
        t = store.tally("ada", "tank", str(net))
        assert (t.earlier_versions, t.abandoned) == (1, 1)


def test_a_py_bots_version_covers_the_helper_modules_it_imports_from_its_folder(tmp_path):
    from playground.bot_versions import file_version, local_helpers

    bot = tmp_path / "hbot.py"
    (tmp_path / "helpers.py").write_text("from tactics.aim import lead\nDIRECTION = 1\n")
    (tmp_path / "tactics").mkdir()
    (tmp_path / "tactics" / "__init__.py").write_text("")
    (tmp_path / "tactics" / "aim.py").write_text("def lead():\n    return 0\n")
    (tmp_path / "unused.py").write_text("X = 1\n")
    bot.write_text("import math, numpy\nfrom helpers import DIRECTION\ndef act(obs):\n    return DIRECTION\n")
    assert local_helpers(bot) == sorted([tmp_path / "helpers.py", tmp_path / "tactics" / "__init__.py",
                                         tmp_path / "tactics" / "aim.py"])  # not unused.py, nor math or numpy
    first = file_version(f"py:{bot}")
    (tmp_path / "tactics" / "aim.py").write_text("def lead():\n    return 1\n")  # two imports away
    second = file_version(f"py:{bot}")
    (tmp_path / "unused.py").write_text("X = 2\n")
    assert first != second == file_version(f"py:{bot}")  # a helper's edit is a new version; another file's is not
    from pathlib import Path

    repo = Path(__file__).resolve().parents[2]  # a bot at the repository's root, importing the playground's modules
    beside = repo / f"_version_probe_bot_{os.getpid()}.py"
    try:
        beside.write_text("from envs.registry import arena_class\nimport agents.policy\ndef act(obs):\n    return 0\n")
        assert local_helpers(beside) == []  # they sit in its folder, but they are ours, never a bot's helpers
    finally:
        beside.unlink()
    alone = tmp_path / "alone.py"  # a bot with no helpers keeps its file's own digest, as stored before
    alone.write_text("def act(obs):\n    return 0\n")
    import hashlib

    assert file_version(f"py:{alone}") == hashlib.sha256(alone.read_bytes()).hexdigest()[:12]
