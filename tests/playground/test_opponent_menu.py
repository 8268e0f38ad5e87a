"""The label <-> spec map behind a tab's bot dropdowns (``playground.opponent_menu``)."""

from __future__ import annotations

import threading

from playground.opponent_menu import OpponentMenu


def test_an_unlisted_bot_gets_a_label_of_its_own_and_a_listed_one_keeps_its_label():
    menu = OpponentMenu()
    assert menu.relist(["random", "py:/bots/v1/bot.py"]) == ["random", "bot.py"]
    # a second file of that name: the browser blanks a dropdown with two equal options
    assert menu.add_unlisted("py:/bots/v2/bot.py") == "v2/bot.py"
    assert menu.add_unlisted("py:/bots/v1/bot.py") == "bot.py"  # already listed: not added again
    assert menu.snapshot() == {"random": "random", "bot.py": "py:/bots/v1/bot.py", "v2/bot.py": "py:/bots/v2/bot.py"}
    assert menu.spec("v2/bot.py") == "py:/bots/v2/bot.py" and menu.label("py:/bots/v2/bot.py") == "v2/bot.py"
    assert menu.offers("random") and not menu.offers("heuristic:9") and menu.spec("heuristic:9") is None


def test_two_listed_files_of_one_name_are_both_listed_by_their_folder_and_a_shipped_bot_keeps_its_name(tmp_path):
    import shutil
    from pathlib import Path

    menu = OpponentMenu()
    assert menu.relist(["random", "py:/class/alice/bot.py", "py:/class/bob/bot.py"]) == [
        "random", "alice/bot.py", "bob/bot.py"]  # not "bot.py" for whichever came first
    models = tmp_path / "models"
    models.mkdir()
    copy = shutil.copy(Path(__file__).resolve().parents[2] / "static/bots/tank_dqn.safetensors", models)
    assert menu.relist(["static/bots/tank_dqn.safetensors", str(copy)]) == [
        "Tank DQN (tank_dqn.safetensors)", "models/tank_dqn.safetensors"]  # (the copy has the same friendly name)


def test_a_relist_replaces_the_whole_list():
    menu = OpponentMenu()
    menu.relist(["random", "heuristic:1"])
    menu.add_unlisted("heuristic:4")
    assert menu.relist(["heuristic:2"]) == ["heuristic:2"]
    assert menu.labels() == ["heuristic:2"] and menu.label("heuristic:4") is None


def test_a_reader_never_sees_a_half_built_list_while_another_thread_relists():
    menu = OpponentMenu()
    specs = [f"heuristic:{i}" for i in range(1, 6)] + ["random"]
    menu.relist(specs)
    stop, seen = threading.Event(), set()

    def relist() -> None:
        while not stop.is_set():
            menu.relist(specs)

    t = threading.Thread(target=relist, daemon=True)
    t.start()
    try:
        for _ in range(20000):
            seen.add(len(menu.snapshot()))
    finally:
        stop.set()
        t.join(5)
    assert seen == {len(specs)}
