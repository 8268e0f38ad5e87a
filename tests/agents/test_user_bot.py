"""``py:`` bots: a user's Python file played like any policy, with errors that point at their line."""

from __future__ import annotations

import os
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from agents.play import play_pair
from agents.specs import PolicySpecError, make_policy
from agents.user_bot import UserBotError
from envs.registry import arena_class

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "docs" / "examples" / "sumo_bot.py"


@pytest.fixture(autouse=True)
def _leave_the_import_system_as_found(tmp_path):
    """Loading a bot puts its folder on sys.path and its modules in sys.modules: undo both
    (only the test's own: a library imported meanwhile stays, or later tests would re-import it)."""
    from agents import user_bot

    path, helpers = list(sys.path), dict(user_bot._HELPERS)
    yield
    sys.path[:] = path
    for name, module in list(sys.modules.items()):
        file = getattr(module, "__file__", None) or ""
        if name.startswith("playground_user_bot_") or file.startswith(str(tmp_path)):
            del sys.modules[name]
    user_bot._HELPERS.clear()
    user_bot._HELPERS.update(helpers)


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def test_the_example_bot_beats_random_from_both_seats():
    bot = make_policy(f"py:{EXAMPLE}", "sumo")
    rival = make_policy("random", "sumo")
    results = [r for seed in range(5) for r in play_pair("sumo", bot, rival, seed)]
    assert [r.winner for r in results] == ["A"] * 10


def test_named_class_and_default_make_bot_are_the_same_bot():
    a = make_policy(f"py:{EXAMPLE}", "sumo")
    b = make_policy(f"py:{EXAMPLE}:Charger", "sumo")
    obs = np.zeros(len(arena_class("sumo").features), np.float32)
    obs[arena_class("sumo").features.index["rival_dx"]] = 0.5
    assert np.array_equal(a.act(obs), b.act(obs))
    assert b.spec == f"py:{EXAMPLE}:Charger"


def test_an_int_is_a_row_of_the_action_table_and_reset_may_take_no_seed(tmp_path):
    write(tmp_path, "rows.py", """
        class Bot:
            def __init__(self, arena):
                self.resets = 0
            def reset(self):
                self.resets += 1
            def act(self, obs):
                return 4
        make_bot = Bot
    """)
    bot = make_policy(f"py:{tmp_path / 'rows.py'}", "tank")
    bot.reset(7)
    assert bot.bot.resets == 1
    table = arena_class("tank").actions.table
    assert np.array_equal(bot.act(np.zeros(25, np.float32)), table[4])


@pytest.mark.parametrize("text, expected", [
    ("def make_bot(arena)\n    pass\n", "bad.py line 1"),
    ("class ChargeBot:\n    pass\ndef helper():\n    pass\n", "name one of its callables that takes the arena's name (py:"),
    ("def helper(obs):\n    return 0\n", "or a top-level `def act(observation): ...`"),
    ("import no_such_module_here\n", "ModuleNotFoundError"),
    ("def make_bot(arena):\n    return 3\n", "no act(observation) method"),
    ("def make_bot(arena):\n    raise ValueError('sumo only')\n", "sumo only (bad.py line 2)"),
    ("make_bot = 5\n", "non-callable 'make_bot'"),
])
def test_a_file_that_does_not_give_a_bot_is_refused_saying_why(tmp_path, text, expected):
    path = write(tmp_path, "bad.py", text)
    with pytest.raises(UserBotError) as info:
        make_policy(f"py:{path}", "sumo")
    assert expected in str(info.value)
    assert isinstance(info.value, PolicySpecError)  # reported in a line wherever a bad spec is


def test_a_missing_file_or_module_is_named(tmp_path):
    with pytest.raises(UserBotError, match="no such file"):
        make_policy(f"py:{tmp_path / 'nope.py'}", "sumo")
    with pytest.raises(UserBotError, match=r"no module named 'nosuchmod' \(a file needs its \.py suffix"):
        make_policy("py:nosuchmod:Bot", "sumo")
    with pytest.raises(PolicySpecError, match="name a Python file"):
        make_policy("py:", "sumo")


def test_an_error_while_playing_points_at_the_users_line_and_not_at_ours(tmp_path):
    write(tmp_path, "boom.py", """
        def helper(x):
            return 1 / x

        class Bot:
            def __init__(self, arena):
                self.n = 0
            def act(self, obs):
                self.n += 1
                return [0, 0, helper(3 - self.n)]
        make_bot = Bot
    """)
    bot = make_policy(f"py:{tmp_path / 'boom.py'}", "sumo")
    with pytest.raises(UserBotError) as info:
        play_pair("sumo", bot, make_policy("random", "sumo"), 0)
    message = str(info.value)
    assert "act raised ZeroDivisionError: division by zero (boom.py line 3)" in message
    assert 'boom.py", line 10, in act' in message  # the user's frames, innermost last
    assert "agents/" not in message and "user_bot.py" not in message


@pytest.mark.parametrize("returned, expected", [
    ("[0.0, 2.0]", "expected shape (3,)"),
    ("[0.0, 2.0, 0.0]", "force_y=2 is out of range"),
    ("34", "action row 34, but sumo's action table has rows 0..33"),
    ("'left'", "act returned str 'left'"),
    ("None", "act returned NoneType None; return 3 numbers (force_x, force_y, shove)"),
    ("True", "act returned bool True"),
    ("3.0", "act returned float 3.0; an action row must be an int"),
])
def test_controls_of_the_wrong_shape_or_range_are_refused_naming_the_bot(tmp_path, returned, expected):
    path = write(tmp_path, "shape.py", f"""
        class Bot:
            def __init__(self, arena):
                pass
            def act(self, obs):
                return {returned}
        make_bot = Bot
    """)
    bot = make_policy(f"py:{path}", "sumo")
    with pytest.raises(UserBotError) as info:
        bot.act(np.zeros(23, np.float32))
    assert expected in str(info.value) and f"py:{path}" in str(info.value)


def _touch_newer(path: Path, text: str) -> None:
    before = path.stat().st_mtime_ns
    path.write_text(textwrap.dedent(text))
    # two seconds on: Python's bytecode cache trusts a .pyc while the source's mtime in whole seconds
    # and its size match, and these edits keep the size, so a same-second edit would run the old code
    os.utime(path, ns=(time.time_ns(), before + 2_000_000_000))


def test_reload_plays_the_new_version_and_keeps_the_old_one_when_the_new_one_breaks(tmp_path):
    path = write(tmp_path, "live.py", """
        def make_bot(arena):
            class B:
                def act(self, obs):
                    return 0
            return B()
    """)
    bot = make_policy(f"py:{path}", "sumo")
    table = arena_class("sumo").actions.table
    obs = np.zeros(23, np.float32)
    assert bot.reload_if_changed() is None  # unchanged: nothing happens
    _touch_newer(path, """
        def make_bot(arena):
            class B:
                def act(self, obs):
                    return 4
            return B()
    """)
    reloaded, message = bot.reload_if_changed()
    assert reloaded and "reloaded" in message
    assert np.array_equal(bot.act(obs), table[4])
    _touch_newer(path, "def make_bot(arena)\n    oops\n")
    reloaded, message = bot.reload_if_changed()
    assert not reloaded and "previous version plays on" in message and "line 1" in message
    assert np.array_equal(bot.act(obs), table[4])


def test_a_module_on_the_path_works_as_a_bot(tmp_path, monkeypatch):
    write(tmp_path, "my_team_bots.py", """
        class Idle:
            def __init__(self, arena):
                self.arena = arena
            def act(self, obs):
                return [0.0, 0.0, 0.0]
    """)
    monkeypatch.syspath_prepend(str(tmp_path))
    bot = make_policy("py:my_team_bots:Idle", "sumo")
    assert bot.bot.arena == "sumo"
    assert bot.act(np.zeros(23, np.float32)).tolist() == [0.0, 0.0, 0.0]
    assert bot.reload_if_changed() is None  # nothing changed
    # its games are kept by the module's own file, as a file bot's are: an edit counts afresh
    from agents.specs import spec_file
    from playground.bot_versions import file_version

    assert spec_file("py:my_team_bots:Idle") == tmp_path / "my_team_bots.py"
    before = file_version("py:my_team_bots:Idle")
    (tmp_path / "my_team_bots.py").write_text((tmp_path / "my_team_bots.py").read_text() + "# tuned\n")
    assert before is not None and file_version("py:my_team_bots:Idle") not in (None, before)
    assert spec_file("py:no_such_module_anywhere:Bot") is None
    from agents.specs import canonical_spec

    assert canonical_spec("py:my_team_bots:Idle") == "py:my_team_bots:Idle"  # the name its games are stored under
    # a module in a package is found without running the package (whose __init__ here would fail and print)
    pkg = tmp_path / "team_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("print('imported!')\nraise RuntimeError('never run me')\n")
    (pkg / "bot.py").write_text("def act(obs):\n    return 0\n")
    assert spec_file("py:team_pkg.bot") == pkg / "bot.py" and "team_pkg" not in sys.modules
    assert canonical_spec("py:team_pkg.bot") == "py:team_pkg.bot"


def test_the_tank_example_is_seeded_so_headless_games_repeat_and_it_beats_heuristic_1():
    spec = f"py:{REPO / 'docs' / 'examples' / 'tank_bot.py'}"
    runs = []
    for _ in range(2):
        bot, rival = make_policy(spec, "tank"), make_policy("heuristic:1", "tank")
        runs.append([(r.winner, r.steps) for seed in range(3) for r in play_pair("tank", bot, rival, seed)])
    assert runs[0] == runs[1]
    assert [w for w, _ in runs[0]].count("A") >= 5


def test_a_0d_integer_array_is_a_row_and_a_function_of_the_observation_is_a_bot(tmp_path):
    path = write(tmp_path, "fn.py", """
        import numpy as np
        def make_bot(arena):
            return lambda obs: np.argmax([0, 0, 5])
    """)
    bot = make_policy(f"py:{path}", "tank")
    assert np.array_equal(bot.act(np.zeros(25, np.float32)), arena_class("tank").actions.table[2])
    bot.reset(3)  # a function keeps no state: reset is a no-op


def test_two_bot_folders_with_a_helper_of_the_same_name_each_get_their_own(tmp_path):
    for folder, row in (("v1", 6), ("v2", 0)):
        (tmp_path / folder).mkdir()
        write(tmp_path / folder, "helpers.py", f"def pick():\n    return {row}\n")
        write(tmp_path / folder, "bot.py", """
            from helpers import pick
            def make_bot(arena):
                class B:
                    def act(self, obs):
                        return pick()
                return B()
        """)
    obs = np.zeros(25, np.float32)
    table = arena_class("tank").actions.table
    v1 = make_policy(f"py:{tmp_path / 'v1' / 'bot.py'}", "tank")
    v2 = make_policy(f"py:{tmp_path / 'v2' / 'bot.py'}", "tank")
    assert np.array_equal(v1.act(obs), table[6]) and np.array_equal(v2.act(obs), table[0])
    assert v1.spec != v2.spec
    # loaded again after the other (a tournament builds each bot per game; the UI per arena): still its own
    for _ in range(2):
        again1 = make_policy(f"py:{tmp_path / 'v1' / 'bot.py'}", "tank")
        again2 = make_policy(f"py:{tmp_path / 'v2' / 'bot.py'}", "tank")
        assert np.array_equal(again1.act(obs), table[6]) and np.array_equal(again2.act(obs), table[0])
    _touch_newer(tmp_path / "v2" / "helpers.py", "def pick():\n    return 1\n")  # v2's own helper, edited
    reloaded, message = again2.reload_if_changed()
    assert reloaded and message.startswith("helpers.py changed") and np.array_equal(again2.act(obs), table[1])
    assert again1.reload_if_changed() is None and np.array_equal(again1.act(obs), table[6])


def test_an_edit_to_a_helper_reloads_the_bot_and_says_which_file(tmp_path):
    write(tmp_path, "helpers2.py", "ROW = 1\n")
    path = write(tmp_path, "uses_helper.py", """
        import helpers2
        def make_bot(arena):
            class B:
                def act(self, obs):
                    return helpers2.ROW
            return B()
    """)
    bot = make_policy(f"py:{path}", "tank")
    obs = np.zeros(25, np.float32)
    table = arena_class("tank").actions.table
    assert np.array_equal(bot.act(obs), table[1])
    _touch_newer(tmp_path / "helpers2.py", "ROW = 5\n")
    reloaded, message = bot.reload_if_changed()
    assert reloaded and message.startswith("helpers2.py changed")
    assert np.array_equal(bot.act(obs), table[5])


def test_a_module_bot_reloads_when_its_file_changes(tmp_path, monkeypatch):
    path = write(tmp_path, "team_bot_live.py", "class Bot:\n    def __init__(self, arena):\n        pass\n"
                                               "    def act(self, obs):\n        return 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    bot = make_policy("py:team_bot_live:Bot", "tank")
    table = arena_class("tank").actions.table
    obs = np.zeros(25, np.float32)
    assert np.array_equal(bot.act(obs), table[2]) and bot.reload_if_changed() is None
    _touch_newer(path, "class Bot:\n    def __init__(self, arena):\n        pass\n    def act(self, obs):\n        return 3\n")
    reloaded, _ = bot.reload_if_changed()
    assert reloaded and np.array_equal(bot.act(obs), table[3])


def test_a_file_named_relatively_is_recorded_under_its_absolute_path(tmp_path, monkeypatch):
    write(tmp_path, "rel_bot.py", "def make_bot(arena):\n    return lambda obs: 0\n")
    monkeypatch.chdir(tmp_path)
    assert make_policy("py:rel_bot.py", "tank").spec == f"py:{tmp_path / 'rel_bot.py'}"
    assert make_policy("py:./rel_bot.py:make_bot", "tank").spec == f"py:{tmp_path / 'rel_bot.py'}:make_bot"


def test_a_bot_failing_in_a_headless_game_says_which_game(tmp_path):
    path = write(tmp_path, "late.py", """
        class Bot:
            def __init__(self, arena):
                self.n = 0
            def reset(self, seed=None):
                self.n = 0
            def act(self, obs):
                self.n += 1
                return 0 if self.n < 15 else [9, 9, 9, 9]
        make_bot = Bot
    """)
    with pytest.raises(UserBotError, match=r"move_x=9 is out of range.*\(in the game on seed 4, seat 1, 0\.47 s in\)"):
        play_pair("tank", make_policy("random", "tank"), make_policy(f"py:{path}", "tank"), 4)


@pytest.mark.parametrize("spec", ["py:shutil:rmtree", "py:os:getcwd", "py:json", "py:agents.policy:RandomPolicy"])
def test_pythons_own_installed_and_our_modules_are_no_bots_and_nothing_of_theirs_is_called(spec, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tank").mkdir()  # what py:shutil:rmtree would have removed
    with pytest.raises(UserBotError, match="part of Python, an installed package or the playground"):
        make_policy(spec, "tank")
    assert (tmp_path / "tank").is_dir()


def test_a_module_bot_must_be_defined_in_that_module(tmp_path, monkeypatch):
    write(tmp_path, "real_bots.py", "class Bot:\n    def __init__(self, arena):\n        pass\n"
                                    "    def act(self, obs):\n        return 0\n")
    write(tmp_path, "reexports.py", "from real_bots import Bot\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UserBotError, match="Bot is not defined in reexports \\(it comes from real_bots\\)"):
        make_policy("py:reexports:Bot", "tank")
    assert make_policy("py:real_bots:Bot", "tank").act(np.zeros(25, np.float32)) is not None


@pytest.mark.parametrize("where, text", [
    ("act", "import sys\ndef make_bot(arena):\n    return lambda obs: sys.exit(3)\n"),
    ("top", "import argparse\nargparse.ArgumentParser().parse_args(['--nope'])\n"),
])
def test_a_sys_exit_in_a_bot_is_its_error_not_the_end_of_the_program(tmp_path, where, text, capsys):
    path = write(tmp_path, "exits.py", text)
    with pytest.raises(UserBotError, match="SystemExit"):
        bot = make_policy(f"py:{path}", "tank")
        bot.act(np.zeros(25, np.float32))


def test_a_module_the_host_imported_itself_is_not_replaced_by_loading_a_bot_beside_it(tmp_path, monkeypatch):
    write(tmp_path, "hostlib.py", "class Features:\n    pass\n")
    write(tmp_path, "beside.py", "import hostlib\ndef make_bot(arena):\n    return lambda obs: 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import hostlib  # the host program's own import, before any bot

    make_policy(f"py:{tmp_path / 'beside.py'}", "tank")
    make_policy(f"py:{tmp_path / 'beside.py'}", "sumo")  # a second load purges helpers: not this one
    assert sys.modules["hostlib"] is hostlib


def test_a_file_with_a_top_level_act_is_a_bot_and_its_reset_is_called(tmp_path):
    path = write(tmp_path, "plain.py", """
        calls = []
        def act(observation):
            return 4
        def reset(seed):
            calls.append(seed)
        def helper():  # not offered as a factory, and not called
            raise AssertionError
    """)
    bot = make_policy(f"py:{path}", "tank")
    bot.reset(9)
    assert np.array_equal(bot.act(np.zeros(25, np.float32)), arena_class("tank").actions.table[4])
    assert sys.modules[next(n for n in sys.modules if n.startswith("playground_user_bot_") and n.endswith("plain"))].calls == [9]


def test_what_a_bot_prints_goes_to_stderr_so_json_output_stays_json(tmp_path, capsys):
    import json

    from playground.cli import main

    path = write(tmp_path, "chatty.py", """
        import sys
        print("loading chatty")
        def make_bot(arena):
            print("building for", arena)
            def act(observation):
                print("acting on", observation[:2])
                sys.stdout.writelines(["and writelines too\\n"])
                return 0
            return act
    """)
    before = sys.stdout
    assert main(["match", "--arena", "tank", "--p0", f"py:{path}", "--p1", "random", "--games", "2", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["games"] == 2  # stdout is the JSON alone
    assert "loading chatty" in err and "building for tank" in err and "acting on" in err and "writelines" in err
    assert sys.stdout is before  # the bot's calls are over: stdout is what it was


def test_prints_of_code_beside_a_bot_in_another_thread_stay_on_stdout(capsys):
    import threading

    from agents.bot_calls import prints_to_stderr

    inside, outside = threading.Event(), threading.Event()

    def bot_call():
        with prints_to_stderr():
            print("from the bot")
            inside.set()
            outside.wait(5)

    t = threading.Thread(target=bot_call)
    t.start()
    inside.wait(5)
    print("from the host")  # while the bot's call is under way in its thread
    outside.set()
    t.join(5)
    out, err = capsys.readouterr()
    assert out == "from the host\n" and err == "from the bot\n"


@pytest.mark.parametrize("text", [
    "def act(obs):\n    return [float(obs[0]), 0.0, 0.0]\n",  # raises on the arena's name
    "def act(observation):\n    return [0.0, 0.0, 0.0]\n",  # returns a list, no bot
])
def test_an_act_function_named_as_the_bot_is_refused_saying_how_to_name_it(tmp_path, text):
    path = write(tmp_path, "chaser.py", text)
    with pytest.raises(UserBotError) as info:
        make_policy(f"py:{path}:act", "sumo")
    assert "act looks like an act(observation) function" in str(info.value)
    assert f"plays as py:{path};" in str(info.value)
    assert make_policy(f"py:{path}", "sumo") is not None  # the way the hint names


def test_a_factory_that_fails_gets_no_act_hint(tmp_path):
    path = write(tmp_path, "bot.py", "def build(arena):\n    raise ValueError('tank only')\n")
    with pytest.raises(UserBotError) as info:
        make_policy(f"py:{path}:build", "sumo")
    assert "tank only" in str(info.value) and "looks like an act" not in str(info.value)


def test_a_make_bot_that_takes_an_observation_is_told_to_take_the_arenas_name(tmp_path):
    path = write(tmp_path, "bot.py", "def make_bot(obs):\n    return obs[0] + 1\n")
    with pytest.raises(UserBotError) as info:
        make_policy(f"py:{path}", "sumo")
    says = str(info.value)
    assert "make_bot is called once with the arena's name" in says and "rename it act" in says
    assert "plays as" not in says  # (no file name cut from the spec)


def test_printing_beside_bot_calls_that_start_and_end_never_crashes():
    """CPython 3.11's print() writes through sys.stdout without holding a reference to it: the
    stdout router swapped out as a bot's call ended was freed under another thread's print, a
    segfault (every run of this within 3 s, before routers were kept). A subprocess, so a crash
    fails this test rather than the whole run."""
    import subprocess

    script = textwrap.dedent("""
        import io, sys, threading, time
        from agents.bot_calls import prints_to_stderr
        sys.stdout = io.TextIOWrapper(io.BytesIO(), write_through=True)
        stop = time.monotonic() + 2.0
        def bot_calls():
            while time.monotonic() < stop:
                with prints_to_stderr():
                    pass
        def host():
            while time.monotonic() < stop:
                print("the host says something")
        threads = [threading.Thread(target=bot_calls), threading.Thread(target=host)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        sys.__stdout__.write("clean")
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0 and done.stdout == "clean", (done.returncode, done.stderr[-2000:])


def test_a_bot_whose_load_fails_after_importing_a_helper_does_not_lend_it_to_another_bot(tmp_path):
    for name, tail in (("a", "raise ValueError('broken after its import')"), ("b", "")):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "helpers2.py").write_text(f"OWNER = {name!r}\n")
        (folder / "bot.py").write_text(
            "import helpers2\n" + tail + "\n"
            "def make_bot(arena):\n"
            "    assert helpers2.OWNER == 'b', f'got the helpers of {helpers2.OWNER}'\n"
            "    return lambda obs: 0\n")
    with pytest.raises(PolicySpecError, match="broken after its import"):
        make_policy(f"py:{tmp_path / 'a' / 'bot.py'}", "tank")
    make_policy(f"py:{tmp_path / 'b' / 'bot.py'}", "tank")  # its own helpers2, not a's left behind
