"""The CLI end to end through ``main`` (same code path as the console script)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from envs.registry import ARENAS
from playground.cli import main


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in ("match", "bench"):
        assert command in out


def test_match_json_counts_add_up(capsys):
    assert main(["match", "--arena", "tank", "--p0", "heuristic:5", "--p1", "random", "--games", "6", "--seed", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["arena"] == "tank" and result["games"] == 6
    assert result["p0_wins"] + result["p1_wins"] + result["draws"] == 6
    assert result["p0_wins"] >= 5
    # the scoreboard: health left at the end; heuristic:5 keeps more of its own than random does
    assert result["score_name"] == "health left" and result["score_totals"][0] > result["score_totals"][1]
    assert 0 <= result["score_totals"][1] <= 3 * 6


def test_match_is_reproducible(capsys):
    main(["match", "--p0", "heuristic:3", "--p1", "heuristic:2", "--games", "4", "--seed", "11", "--json"])
    first = json.loads(capsys.readouterr().out)
    main(["match", "--p0", "heuristic:3", "--p1", "heuristic:2", "--games", "4", "--seed", "11", "--json"])
    second = json.loads(capsys.readouterr().out)
    for key in ("p0_wins", "p1_wins", "draws", "end_causes", "mean_game_seconds"):
        assert first[key] == second[key]


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["match", "--p0", "heuristc:5"], "heuristic:1..5"),
        (["match", "--p1", "heuristic:7"], "heuristic:1"),
        (["match", "--games", "0"], "--games"),
        (["bench", "--seconds", "0"], "--seconds"),
        (["match", "--time-limit", "inf"], "--time-limit"),
        (["match", "--seed", "-5"], "--seed"),
        (["match", "--seed", str(2**32 - 1), "--games", "4"], "reaches seed 4294967296"),  # pair i plays seed+i
        (["match", "--games", "99999999999999999999999"], "need more seeds than there are"),
        (["tournament", "tank", "random", "heuristic:1", "--games", "99999999999999999999", "--no-db", "--db", "x"],
         "need more seeds than there are"),
        (["tournament", "tank", "random", "heuristic:1", "--games", "2", "--no-db", "--db", "x"],
         "--db and --no-db contradict each other"),
        (["tournament", "tank", "random", "heuristic:1", "--seed", str(2**32 - 2), "--games", "8", "--no-db"],
         "start at --seed 4294967292"),
        # eval's --style games play from --seed + 10,000: refused before the dataset is even looked for
        (["eval", "sumo", "random", "heuristic:1", "--games", "4", "--seed", str(2**32 - 10_005), "--style", "nowhere",
          "--no-db"], "pairs of --style games (from seed 4294967291: --seed + 10,000) reaches seed 4294967300"),
        (["train", "tank", "dqn", "--gamma", "1.5"], "argument --gamma: must be in (0, 1]"),
        (["train", "tank", "dqn", "--hidden", "32,x"], "expected layer widths like 128,128"),
    ],
)
def test_user_errors_are_one_line(argv, needle, capsys):
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse usage errors
        code = exit_.code
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


@pytest.mark.parametrize("argv,needle,help_", [
    (["train", "tank", "dqn", "--steps", "many"], "argument --steps", "playground train --help"),
    (["trian"], "did you mean 'train'?", "playground --help"),
    (["demos", "lst"], "did you mean 'list'?", "playground demos --help"),
    # an option the command does not have: its own help lists the ones it has, not the top level's
    (["tournament", "tank", "random", "heuristic:1", "--quiet"], "unrecognized arguments: --quiet",
     "playground tournament --help"),
    # eval's positional habit in match: how match takes them
    (["match", "tank", "random", "heuristic:3"],
     "match takes its arena and players as options: playground match --arena tank --p0 random --p1 heuristic:3",
     "playground match --help"),
    (["match", "random", "heuristic:3"], "match takes its arena and players as options: --arena ARENA --p0 SPEC --p1 SPEC",
     "playground match --help"),
    # an abbreviation is refused, not read as the option it starts (it would change meaning the
    # day a second option shares the prefix); the option meant is named
    (["eval", "sumo", "random", "random", "--game", "4"], "unrecognized arguments: --game 4; did you mean --games?",
     "playground eval --help"),
    (["demos", "generate", "--arena", "sumo", "--minu", "1"], "did you mean --minutes?", "playground demos generate --help"),
    # a nested command's stray word is said by its own parser
    (["demos", "generate", "sumo"], "demos generate takes the arena as an option: playground demos generate --arena sumo",
     "playground demos generate --help"),
])
def test_usage_errors_are_short_and_point_to_the_help(argv, needle, help_, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and f"`{help_}`" in err, err
    assert "usage:" not in err and len(err.splitlines()) == 2, err  # train's whole usage would bury the line


BOT = "static/bots/sumo_ppo.safetensors"


@pytest.mark.parametrize("argv,line", [
    # the arena as an option where the command takes it as its first argument
    (["eval", "--arena", "sumo", BOT, "heuristic:5"],
     f"playground eval: error: unrecognized arguments: --arena (eval takes the arena as its first argument, not as "
     f"--arena: playground eval sumo {BOT} heuristic:5)"),
    (["eval", "--arena=sumo", "random", "heuristic:5"],  # the missing B is the same slip
     "playground eval: error: the following arguments are required: B (eval takes the arena as its first argument, "
     "not as --arena: playground eval sumo random heuristic:5)"),
    (["tournament", "random", "heuristic:1", "--arena", "sumo"],
     "playground tournament: error: unrecognized arguments: --arena sumo (tournament takes the arena as its first argument, "
     "not as --arena: playground tournament sumo random heuristic:1)"),
    (["leaderboard", "--arena", "sumo"], "playground leaderboard: error: unrecognized arguments: --arena (leaderboard "
     "takes the arena as its first argument, not as --arena: playground leaderboard sumo)"),
    (["train", "--arena", "sumo", "ppo"], "playground train: error: unrecognized arguments: --arena (train takes the "
     "arena as its first argument, not as --arena: playground train sumo ppo)"),
    (["arenas", "--arena", "sumo"], "playground arenas: error: unrecognized arguments: --arena (arenas takes the arena "
     "as its first argument, not as --arena: playground arenas sumo)"),
    # match's --p0 / --p1 where eval takes the bots as its arguments
    (["eval", "sumo", "--p0", "random", "--p1", "heuristic:1", "--games", "4"],
     "playground eval: error: unrecognized arguments: --p0 --p1 (eval takes the two bots as its arguments A B, not as "
     "--p0 / --p1: playground eval sumo random heuristic:1 --games 4)"),
    # the arena as an argument where the command takes it as --arena
    (["tallies", "sumo", "--json"], "playground tallies: error: unrecognized arguments: sumo (tallies takes the arena "
     "as an option: playground tallies --arena sumo --json)"),
    (["bench", "sumo"], "playground bench: error: unrecognized arguments: sumo (bench takes the arena as an option: "
     "playground bench --arena sumo)"),
    (["serve", "sumo"], "playground serve: error: unrecognized arguments: sumo (serve takes the arena as an option: "
     "playground serve --arena sumo)"),
    (["match", "--games", "2", "sumo", "random"], "playground match: error: unrecognized arguments: sumo random (match "
     "takes its arena and players as options: playground match --arena sumo --p0 random --games 2)"),
    # an arena where the command goes: no "did you mean 'train'" for tank, but the line that plays it
    (["sumo"], "playground: error: argument COMMAND: invalid choice: 'sumo' (choose from 'arenas', 'bench', 'blind', "
     "'demos', 'eval', 'games', 'leaderboard', 'match', 'serve', 'tallies', 'tournament', 'train'); 'sumo' is an arena, not a "
     "command: to play it in the browser, playground serve --arena sumo"),
    (["tank", "--port", "9000"], "playground: error: argument COMMAND: invalid choice: 'tank' (choose from 'arenas', "
     "'bench', 'blind', 'demos', 'eval', 'games', 'leaderboard', 'match', 'serve', 'tallies', 'tournament', 'train'); 'tank' is "
     "an arena, not a command: to play it in the browser, playground serve --arena tank --port 9000"),
    (["tank", "dqn", "--steps", "100"], "playground: error: argument COMMAND: invalid choice: 'tank' (choose from "
     "'arenas', 'bench', 'blind', 'demos', 'eval', 'games', 'leaderboard', 'match', 'serve', 'tallies', 'tournament', 'train'); "
     "'tank' is an arena, not a command: to train a bot there, playground train tank dqn --steps 100"),
    (["sumo", "random", "heuristic:1"], "playground: error: argument COMMAND: invalid choice: 'sumo' (choose from "
     "'arenas', 'bench', 'blind', 'demos', 'eval', 'games', 'leaderboard', 'match', 'serve', 'tallies', 'tournament', 'train'); "
     "'sumo' is an arena, not a command: the command comes first (eval, tournament, leaderboard, train and arenas then "
     "take the arena, e.g. playground eval sumo A B; serve, match, tallies and bench take --arena sumo)"),
    # an option before the command: serve, which a line of options alone runs, is not the command meant
    (["--db", "X", "tallies"], "playground tallies: error: --db goes after the command: playground tallies --db X"),
    (["--json", "--db=X", "tallies", "--since", "2024-01-01"], "playground tallies: error: --json and --db go after "
     "the command: playground tallies --since 2024-01-01 --json --db=X"),
    (["--arena", "sumo", "match"], "playground match: error: --arena goes after the command: playground match --arena sumo"),
    (["--db", "X", "blind", "report"],
     "playground blind report: error: --db goes after the command: playground blind report --db X"),
    (["--db", "X", "demos", "generate"],
     "playground demos generate: error: --db goes after the command, and demos generate has no --db"),
])
def test_an_arena_or_option_in_another_commands_place_shows_the_line_that_works(argv, line, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert capsys.readouterr().err.splitlines()[0] == line


def test_a_word_that_is_no_arena_gets_no_arena_hint(capsys):
    with pytest.raises(SystemExit):
        main(["tallies", "ada"])  # (--player ada, perhaps: nothing says it was an arena)
    assert capsys.readouterr().err.splitlines()[0] == "playground tallies: error: unrecognized arguments: ada"


@pytest.mark.parametrize("argv,line", [
    # argparse names no near option for a mistyped one; each gets the option it most likely meant
    (["eval", "tank", "random", "heuristic:1", "--gmes", "10"],
     "playground eval: error: unrecognized arguments: --gmes 10; did you mean --games?"),
    (["serve", "--prot=8081"], "playground serve: error: unrecognized arguments: --prot=8081; did you mean --port?"),
    (["train", "tank", "dqn", "--minuts", "1", "--sed", "3"], "playground train: error: unrecognized arguments: "
     "--minuts 1 --sed 3; did you mean --minutes for --minuts, --seed for --sed?"),
    # the mistyped option's value is its value, not an arena given in the wrong form
    (["tallies", "--arnea", "tank"], "playground tallies: error: unrecognized arguments: --arnea tank; did you mean --arena?"),
    # a value that starts with '-' reads as an option: argparse says only "expected one argument"
    (["eval", "tank", "random", "heuristic:1", "--sprt", "-10,10"], "playground eval: error: argument --sprt: "
     "expected one argument (a value that starts with '-' goes after '=': --sprt=-10,10)"),
    # nothing near: nothing guessed, and with match's options all given, no form hint either
    (["match", "--arena", "tank", "--p0", "random", "--p1", "random", "--xyz", "3"],
     "playground match: error: unrecognized arguments: --xyz 3"),
])
def test_a_mistyped_option_gets_the_nearest_one_the_command_has(argv, line, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert capsys.readouterr().err.splitlines()[0] == line


ONE_OF = "choose one of: " + ", ".join(ARENAS)


@pytest.mark.parametrize("argv,line", [
    # one wording of an unknown arena, whether the command takes it as an argument or an option
    *[(argv, f"playground {argv[0]}: error: unknown arena 'sumos'; {ONE_OF}; did you mean 'sumo'?")
      for argv in (["eval", "sumos", "random", "heuristic:1"], ["tournament", "sumos", "random", "heuristic:1"],
                   ["train", "sumos", "ppo"], ["arenas", "sumos"], ["leaderboard", "sumos"], ["match", "--arena", "sumos"],
                   ["tallies", "--arena", "sumos"], ["bench", "--arena", "tank", "--arena", "sumos"],
                   ["serve", "--arena", "sumos"])],
    # the arguments in the wrong order: the arena comes first
    (["eval", "random", "heuristic:1", "sumo"],
     "playground eval: error: 'random' is not an arena; the arena comes first: playground eval sumo random heuristic:1"),
    (["eval", "--games", "4", "random", "sumo", "heuristic:1"], "playground eval: error: 'random' is not an arena; the "
     "arena comes first: playground eval --games 4 sumo random heuristic:1"),
    (["tournament", "random", "heuristic:1", "sumo"], "playground tournament: error: 'random' is not an arena; the "
     "arena comes first: playground tournament sumo random heuristic:1"),
    (["train", "ppo", "sumo"], "playground train: error: 'ppo' is not an arena; the arena comes first: "
     "playground train sumo ppo"),
])
def test_an_unknown_or_misplaced_arena_is_one_line(argv, line, capsys):
    assert main(argv) == 2
    assert capsys.readouterr().err == line + "\n"


def test_bad_flag_names_valid_choices():
    proc = subprocess.run(
        [sys.executable, "-m", "playground", "match", "--arena", "chess"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "unknown arena 'chess'; choose one of: tank" in proc.stderr


def test_bench_json_has_arenas_and_references(capsys):
    assert main(["bench", "--arena", "tank", "--seconds", "0.05", "--repeats", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    # (rates measured, not bars: a busy machine may run slow, so only that they were measured)
    assert result["arenas"]["tank"] > 0 and result["reference"]["raw_pymunk_two_body"] > 0


def _subcommands(parser, path=()):
    """Every subcommand path of ``parser``, nested ones too, found by walking its subparsers."""
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*path, name)
                yield from _subcommands(sub, (*path, name))


def test_every_subcommand_has_a_working_help(capsys):
    from playground.cli import build_parser

    paths = list(_subcommands(build_parser()))
    assert ("blind", "report") in paths and ("match",) in paths  # the walk finds nested ones
    for path in paths:
        with pytest.raises(SystemExit) as exit_:
            main([*path, "--help"])
        out = capsys.readouterr().out
        assert exit_.value.code == 0, f"playground {' '.join(path)} --help exited {exit_.value.code}"
        assert "usage: playground " + " ".join(path) in out
        assert "%%" not in out, f"playground {' '.join(path)} --help prints a doubled %"  # (descriptions are not %-formatted)


def test_a_command_with_actions_alone_prints_its_help(capsys):
    assert main(["blind"]) == 0
    assert "report" in capsys.readouterr().out


@pytest.mark.parametrize("seed", ["-1", "99999999999", "4294967296"])
def test_train_seed_out_of_range_is_a_usage_error(seed, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "tank", "dqn", "--steps", "10", "--seed", seed, "--out", str(tmp_path / "x.safetensors")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--seed" in err and "0..4294967295" in err and "Traceback" not in err


def test_the_largest_seed_still_plays(capsys):
    assert main(["match", "--games", "2", "--seed", str(2**32 - 1), "--json"]) == 0


@pytest.mark.parametrize("spec, example", [("bc:", "bc:static/bots/soccer_bc.safetensors"),
                                           ("distilled:", "distilled:static/bots/soccer_bc.safetensors"),
                                           ("markov:", "markov:PATH.json")])
def test_a_spec_without_its_path_names_an_example_that_exists(spec, example, capsys):
    from pathlib import Path

    assert main(["match", "--arena", "soccer", "--p0", spec, "--games", "2"]) == 2
    assert example in capsys.readouterr().err
    path = example.partition(":")[2]
    assert path == "PATH.json" or (Path(__file__).resolve().parents[2] / path).is_file()


def test_a_checkpoint_from_an_older_sumo_says_so_in_one_line_each(tmp_path, capsys):
    """A version-2 sumo bot (18 rows) on version 3 (34 rows): a one-line warning, then an error
    naming both versions and what to do; no library source line in between."""
    from agents.checkpoint import checkpoint_metadata, save_checkpoint
    from agents.dqn import QNetwork
    from envs.sumo import SumoArena

    net = QNetwork(len(SumoArena.features), 18, (8,), False)
    meta = checkpoint_metadata("sumo", "dqn", net.config(), training={"steps": 1})
    meta.update(arena_version=2, actions=[f"row{i}" for i in range(18)])
    path = save_checkpoint(tmp_path / "old.safetensors", net.numpy_tensors(), meta)
    assert main(["match", "--arena", "sumo", "--p0", str(path), "--games", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == f"playground match: warning: checkpoint '{path}' was trained on sumo version 2, this is version 3"
    assert err[1].startswith("playground match: error: ") and "(sumo version 2's table; this is version 3: retrain it" in err[1]
    assert len(err) == 2


def test_a_reader_that_leaves_early_is_no_error(tmp_path):
    """`playground demos show ID | head`: the pipe closes under the writer; that is not a bug to report."""
    import fcntl

    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.2", "--time-limit", "0.1", "--root", str(tmp_path),
                 "--player", "many", "--json"]) == 0  # 120 rounds, a line each: ~10 KB, more than the one-page pipe holds
    proc = subprocess.Popen([sys.executable, "-m", "playground", "demos", "show", "playground/tank/many-v0",
                             "--root", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    fcntl.fcntl(proc.stdout.fileno(), 1031, 4096)  # F_SETPIPE_SZ: a one-page pipe, so the writer must wait for us
    proc.stdout.readline()
    proc.stdout.close()  # as `head -1` does after its line
    err = proc.stderr.read()
    assert proc.wait(60) == 0 and "Traceback" not in err and "internal error" not in err, err


def test_a_reader_that_leaves_a_run_that_writes_stops_it_with_141_not_success(tmp_path):
    """`playground train ... | head -1` kills the run (no checkpoint): exiting 0 would call that success."""
    proc = subprocess.Popen([sys.executable, "-m", "playground", "match", "--arena", "tank", "--p0", "random",
                             "--p1", "heuristic:1", "--games", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read()
    assert proc.wait(120) == 141, err
    assert "playground match: stopped: the program reading its output (| head?) closed the pipe" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("command", [["tallies"], ["leaderboard", "tank"], ["blind", "report"],
                                     ["eval", "tank", "random", "heuristic:1", "--games", "2"]])
def test_a_folder_given_as_the_db_is_said_to_be_one(tmp_path, capsys, command):
    assert main([*command, "--db", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"--db {tmp_path} is a folder; give a file in it, e.g. --db {tmp_path / 'playground.sqlite3'}" in err, err


def test_a_reader_of_both_streams_that_leaves_stops_the_run_with_141(tmp_path):
    """`playground eval ... 2>&1 | head -2`: the stop's own message cannot be said either, and
    must not turn the exit into 1 (which eval --sprt uses for "H0 accepted")."""
    proc = subprocess.Popen([sys.executable, "-m", "playground", "eval", "tank", "random", "heuristic:1", "--games",
                             "40", "--no-db"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    first = proc.stdout.readline()  # the first progress line
    proc.stdout.close()
    assert proc.wait(120) == 141, first


def test_eval_of_a_bot_against_itself_plays_but_records_nothing(tmp_path, capsys):
    """The tallies list no side against itself, so such games stored would be there yet never shown."""
    db = tmp_path / "self.sqlite3"
    assert main(["eval", "tank", "heuristic:5", "heuristic:5", "--games", "2", "--db", str(db)]) == 0
    out, err = capsys.readouterr()
    assert "A and B are the same bot (heuristic:5): its games are played and reported, not recorded" in err
    assert "W / D / L" in out and "recorded in" not in out
    assert not db.exists() or sqlite_games(db) == 0


def sqlite_games(db) -> int:
    import sqlite3

    with sqlite3.connect(db) as con:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        return con.execute("SELECT COUNT(*) FROM games").fetchone()[0] if "games" in tables else 0


@pytest.mark.parametrize("arena", list(ARENAS))
def test_arenas_lists_the_features_controls_and_actions_a_bot_works_with(capsys, arena):
    from envs.registry import arena_class

    cls = arena_class(arena)
    assert main(["arenas", arena, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [f["name"] for f in d["features"]] == list(cls.features.names)
    assert [c["name"] for c in d["controls"]] == list(cls.controller.names)
    assert [a["name"] for a in d["actions"]] == list(cls.actions.names)
    assert [a["controls"] for a in d["actions"]] == cls.actions.table.tolist()
    assert d["round_seconds"] == cls.DEFAULT_TIME_LIMIT and d["decisions_per_second"] == 30
    assert main(["arenas", arena]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    for i, name in enumerate(cls.features.names):  # the table's rows in observation order
        assert any(ln.split()[:2] == [str(i), name] for ln in lines), name
    from agents.rewards import parse_reward, reward_names

    assert list(d["reward_sets"]) == reward_names(arena) and "default" in d["reward_sets"]
    for name, weights in d["reward_sets"].items():  # what --reward NAME trains with, listed in the text too
        assert weights == parse_reward(arena, name)
        assert any(ln.split()[:1] == [name] and all(f"{t}=" in ln for t in weights) for ln in lines), name


def test_arenas_without_a_name_lists_them_and_a_bad_name_is_a_usage_error(capsys):
    assert main(["arenas"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {a} " in out for a in ARENAS)
    # a variant is summed up by its own docstring, not its family module's
    assert "  tank-stationary      Stationary tanks (seed 003_… Experiment 1)" in out
    assert main(["arenas", "golf"]) == 2
    assert "playground arenas: error: unknown arena 'golf'; choose one of: tank" in capsys.readouterr().err


def test_a_variant_says_whose_variant_it_is_and_plays_a_match(capsys):
    assert main(["arenas", "soccer-sudden-death"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("soccer-sudden-death (version 1, a variant of soccer): Car soccer with sudden death")
    assert "  overtime_draw    goals level at full time and no goal in overtime: a draw" in out
    assert main(["arenas", "tank-stationary", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["family"] == "tank" and [a["name"] for a in d["actions"]] == ["turret_ccw", "turret_cw", "fire", "idle"]
    assert main(["match", "--arena", "tank-stationary", "--p0", "heuristic:3", "--p1", "random", "--games", "4",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["arena"] == "tank-stationary" and result["games"] == 4
    assert result["p0_wins"] >= 3 and set(result["end_causes"]) <= {"kill", "double_kill", "timeout"}


def test_match_gif_films_the_first_game_to_its_end(capsys, tmp_path):
    from PIL import Image

    gif = tmp_path / "films" / "first.gif"  # its folder is made
    assert main(["match", "--arena", "tank", "--p0", "heuristic:5", "--p1", "random", "--games", "4", "--seed", "2",
                 "--gif", str(gif), "--gif-size", "120", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["gif"] == str(gif)
    main(["match", "--arena", "tank", "--p0", "heuristic:5", "--p1", "random", "--games", "4", "--seed", "2", "--json"])
    unfilmed = json.loads(capsys.readouterr().out)
    assert {k: v for k, v in out.items() if k not in ("gif", "wall_seconds")} == {
        k: v for k, v in unfilmed.items() if k != "wall_seconds"}  # filming changes no game
    from agents.play import play_game

    steps = play_game("tank", "heuristic:5", "random", 2)[2]  # the filmed game: P0 in seat 0 on the first seed
    with Image.open(gif) as im:
        assert max(im.size) == 120 and im.n_frames == steps // 4 + 1 + (steps % 4 != 0)
        im.seek(im.n_frames - 1)
        assert im.info["duration"] == 2000  # the outcome stays up


def test_match_reports_the_games_before_a_bots_error_and_the_error_in_json(capsys, tmp_path):
    bot = tmp_path / "late.py"
    bot.write_text(
        "import numpy as np\n"
        "class Bot:\n"
        "    def __init__(self):\n        self.games = 0\n"
        "    def reset(self, seed=None):\n        self.games += 1\n"
        "    def act(self, obs):\n"
        "        if self.games > 2:\n            raise RuntimeError('tired')\n"
        "        return np.zeros(4, np.float32)\n"
        "def make_bot(arena):\n    return Bot()\n"
    )
    assert main(["match", "--arena", "tank", "--p0", f"py:{bot}", "--p1", "random", "--games", "6", "--json"]) == 2
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["games"] == 2 and "tired" in out["error"]["message"] and out["error"]["seed"] == 1
    assert "stopped the match after 2 games" in captured.err and "tired" in captured.err
    assert out["p0_score_interval"][0] <= out["p0_score"] <= out["p0_score_interval"][1]
    assert main(["match", "--arena", "tank", "--p0", f"py:{bot}", "--p1", "random", "--games", "6", "--seed", "7"]) == 2
    # the header names the seeds played (one pair), not the three pairs asked for
    assert "tank: py:" in (text := capsys.readouterr().out) and "2 games (seeds 7..7, sides swapped)" in text, text


def test_arenas_tank_says_how_the_reward_sets_read_the_paper(capsys):
    """Tables 4 / 10 leave the sign, the shot row's angle and the unit of "Steps" to read: the listing says how."""
    assert main(["arenas", "tank", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["reward_notes"]) == {"table4", "table9", "table10"} <= set(d["reward_sets"])
    assert main(["arenas", "tank"]) == 0
    lines = capsys.readouterr().out.splitlines()
    notes = {ln.split(":")[0].strip(): ln for ln in lines[lines.index("How the sets read their papers:") + 1:]}
    assert "130/180" in notes["table4"] and "x < 90" in notes["table4"] and "share of the time limit" in notes["table4"]
    assert "100/180" in notes["table10"] and "share of the match's time limit" in notes["table9"]


def test_a_data_folder_that_cannot_be_made_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("XDG_DATA_HOME", str(blocker / "below"))  # a folder under a file: never made
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "2", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "cannot make the data folder" in err and "--db PATH" in err and "Traceback" not in err


def test_a_read_only_disk_is_a_one_line_error_that_says_so(disk, capsys):
    mnt = disk.path
    assert main(["demos", "generate", "--arena", "tank", "--minutes", "0.05", "--root", str(mnt)]) == 0
    disk.read_only()
    capsys.readouterr()
    for argv in (["demos", "generate", "--arena", "tank", "--minutes", "0.05", "--root", str(mnt)],
                 ["demos", "repair", "playground/tank/script-heuristic-5-v0", "--root", str(mnt)]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "Read-only file system" in err and "give a writable place" in err and "Traceback" not in err, err


def test_the_reports_read_a_store_on_a_read_only_disk(disk, capsys):
    db = disk.path / "s.sqlite3"
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "4", "--db", str(db), "--no-progress"]) == 0
    disk.read_only()  # (a WAL store's reader needs a -shm file, which cannot be made there)
    capsys.readouterr()
    for argv in (["tallies"], ["leaderboard", "tank"], ["games"]):
        assert main([*argv, "--db", str(db)]) == 0, capsys.readouterr().err
        assert "random" in capsys.readouterr().out


def test_a_store_whose_writer_never_closed_is_read_whole_on_a_read_only_disk(disk, capsys):
    import subprocess
    import sys

    db = disk.path / "s.sqlite3"
    # a writer killed before it closed: its games are in the write-ahead log beside the file only
    code = ("import os\nfrom playground.store import Store\n"
            f"s = Store({str(db)!r})\n"
            "for i in range(6):\n"
            "    s.record_game(arena='tank', a_spec='random', b_spec='heuristic:1', outcome='win', seed=i)\n"
            "os._exit(0)\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    assert (disk.path / "s.sqlite3-wal").stat().st_size > 0
    (disk.path / "s.sqlite3-shm").unlink(missing_ok=True)  # (a copy of the folder without it; with it, ro reads work)
    disk.read_only()
    assert main(["tallies", "--db", str(db), "--json"]) == 0
    assert [t["games"] for t in json.loads(capsys.readouterr().out)["tallies"]] == [6]


@pytest.mark.parametrize("disk", ["200k"], indirect=True)
@pytest.mark.parametrize("rows", [200, 20000])  # (a big batch overflows sqlite's cache: the INSERT fails, not the COMMIT)
def test_a_full_disk_under_a_store_write_is_a_store_error_and_the_store_takes_writes_after(disk, rows):
    from playground.store import Store, StoreError

    with Store(disk.path / "s.sqlite3") as store:
        with pytest.raises(StoreError, match="the disk is full"):
            store.record_games(arena="tank", a_spec="random", b_spec="heuristic:1",
                               rows=[("win", i % 2, i, 100, "x" * 200) for i in range(rows)])
        assert not store._conn.in_transaction and store.games() == []  # nothing half written, nothing held open
        store.record_game(arena="tank", a_spec="random", b_spec="heuristic:1", outcome="draw")  # it still writes
        assert len(store.games()) == 1


@pytest.mark.parametrize("disk", ["200k"], indirect=True)
def test_a_full_disk_under_the_store_is_a_one_line_error(disk, capsys):
    db = disk.path / "s.sqlite3"
    code = main(["eval", "tank", "random", "heuristic:1", "--games", "4000", "--time-limit", "0.2", "--db", str(db),
                 "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "the disk is full" in err and "Traceback" not in err, err


def test_match_with_draws_gives_the_share_of_games_won_beside_the_score(capsys):
    argv = ["match", "--arena", "sumo", "--p0", "static/bots/sumo_ppo.safetensors", "--p1", "heuristic:5", "--games", "10"]
    assert main(argv + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["draws"] > 0 and out["p0_win_rate"] == out["p0_wins"] / out["games"] < out["p0_score"], out
    lo, hi = out["p0_win_rate_interval"]
    assert lo < out["p0_win_rate"] < hi < out["p0_score_interval"][1]
    assert main(argv) == 0
    assert f"won {100 * out['p0_win_rate']:.1f}% [{100 * lo:.1f}%" in capsys.readouterr().out
