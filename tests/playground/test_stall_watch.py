"""StallWatch: a tab's game loop stuck in one tick is named, once, where the user's code is."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

from playground.pilot import KeyMap, PilotInput
from playground.session import Session
from playground.session_runner import SessionRunner
from agents.bot_calls import stuck_at
from playground.stall_watch import StallWatch
from envs.registry import arena_class


class Tab:
    """What StallWatch reads of a TabUI: its runner, and notify."""

    def __init__(self, runner):
        self.runner = runner
        self.notes: list[tuple[str, str]] = []

    def notify(self, title, body, color=None, seconds=4.0):
        self.notes.append((title, body))


# a bot whose 5th act spins for 2.5 s, then returns (lines 9-10: the loop)
SPINNER = ("import time\nclass Bot:\n    def __init__(self, arena):\n        self.n = 0\n"
           "    def act(self, obs):\n        self.n += 1\n        if self.n == 5:\n"
           "            deadline = time.monotonic() + 2.5\n            while time.monotonic() < deadline:\n"
           "                pass\n        return 0\nmake_bot = Bot\n")


def tank_session(opponent: str, **kw) -> Session:
    return Session("tank", pilot=PilotInput(KeyMap("tank", arena_class("tank").controller)), opponent=opponent,
                   countdown=0.0, seed=0, **kw)


@contextmanager
def watched(session: Session, **watch_options):
    """The session's paced loop and a StallWatch over it, as a server runs them; yields the tab.
    On the way out both stop, and the session closes if its loop ended."""
    runner = SessionRunner(session, name="stall-test")
    tab = Tab(runner)
    watch = StallWatch(lambda: [tab], period=0.2, **watch_options)
    runner.start()
    watch.start()
    try:
        yield tab
    finally:
        watch.stop()
        runner.stop()
        if not runner.alive:
            session.close()


def test_a_bot_stuck_in_act_is_named_by_its_line_once_and_the_recovery_is_said(tmp_path, capsys):
    bot = tmp_path / "spinner.py"
    bot.write_text(SPINNER)
    session = tank_session(f"py:{bot}")
    with watched(session, stall_seconds=1.0, stop_seconds=math.inf) as tab:  # (serve --stop-stuck-bots 0)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and len(tab.notes) < 2:
            time.sleep(0.1)
    titles = [t for t, _ in tab.notes]
    assert titles == ["The game is stuck", "The game runs again"], tab.notes
    assert "spinner.py line 10 (act)" in tab.notes[0][1] or "spinner.py line 9 (act)" in tab.notes[0][1]
    assert "does not stop bots (--stop-stuck-bots 0)" in tab.notes[0][1], tab.notes
    assert "spinner.py" in capsys.readouterr().out  # the whole stack in the terminal


def test_stuck_at_prefers_the_users_frame_and_copes_with_an_empty_stack():
    import traceback

    frames = [traceback.FrameSummary("/usr/lib/python3.11/threading.py", 1, "run"),
              traceback.FrameSummary("/home/me/bots/mine.py", 12, "act"),
              traceback.FrameSummary("/usr/lib/python3.11/random.py", 3, "random")]
    assert stuck_at(frames) == "mine.py line 12 (act)"
    assert stuck_at([]) == "an unknown place"


def test_a_bot_in_an_endless_loop_is_stopped_and_a_built_in_bot_plays_on(tmp_path, capsys):
    bot = tmp_path / "forever.py"
    bot.write_text("class Bot:\n    def __init__(self, arena):\n        self.n = 0\n"
                   "    def act(self, obs):\n        self.n += 1\n        while self.n > 3:\n"
                   "            try:\n                self.n += 1\n            except Exception:\n"
                   "                pass\n        return 0\nmake_bot = Bot\n")
    session = tank_session(f"py:{bot}")
    events = []

    class Viewer:
        def on_frame(self, session, state):
            pass

        def on_event(self, session, kind, data):
            events.append((kind, data))

    session.viewers.append(Viewer())
    with watched(session, stall_seconds=0.5, stop_seconds=1.5) as tab:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and session.seats[1].name == f"py:{bot}":
            time.sleep(0.1)
        frames = tab.runner.frames
        time.sleep(0.5)
        ticking_on = tab.runner.frames - frames
    assert session.seats[1].name == "heuristic:3", session.seats[1].name
    assert ticking_on > 10, "the game loop runs again"
    failed = [d for k, d in events if k == "bot_failed"]
    assert len(failed) == 1 and failed[0]["replaced_by"] == "heuristic:3", failed
    assert "forever.py line" in failed[0]["message"] and "was stopped" in failed[0]["message"], failed[0]["message"]
    titles = [t for t, _ in tab.notes]
    assert titles == ["The game is stuck"], tab.notes  # the session's "Bot ... failed" notice says the rest
    assert "A bot's call still running at 1.5 s is stopped" in tab.notes[0][1], tab.notes
    assert "stopping a bot's act stuck" in capsys.readouterr().out


def test_a_bot_edited_into_a_make_bot_that_never_returns_is_stopped_at_its_reload(tmp_path):
    bot = tmp_path / "edited.py"
    bot.write_text("def make_bot(arena):\n    return lambda obs: 7\n")
    session = tank_session(f"py:{bot}", result_seconds=0.1, round_seconds=0.5, wait_for_pilot=False)
    with watched(session, stall_seconds=0.5, stop_seconds=1.5) as tab:
        deadline = time.monotonic() + 20
        while session.snapshot()["step"] < 10:
            assert time.monotonic() < deadline, "the first round never ran"
            time.sleep(0.05)
        bot.write_text("def make_bot(arena):\n    while True:\n        pass\n")  # edited while it plays
        while session.seats[1].name == f"py:{bot}":
            assert time.monotonic() < deadline, f"never stopped: {tab.notes}"
            time.sleep(0.1)
    runner = tab.runner
    assert session.seats[1].name == "heuristic:3" and runner.alive is False


def test_a_blind_sessions_stall_notice_does_not_name_the_hidden_bots_file(tmp_path, capsys):
    from playground.blind import BlindRun
    from playground.store import Store

    bot = tmp_path / "secretbot.py"
    bot.write_text(SPINNER)
    store = Store(tmp_path / "t.sqlite3")
    session = tank_session("random", store=store, wait_for_pilot=False)
    session.start_blind(BlindRun([f"py:{bot}", "random"], 1, arena="tank", player="ann", store=store, seed=0, ask=False))
    try:
        with watched(session, stall_seconds=1.0, stop_seconds=math.inf) as tab:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not tab.notes:
                time.sleep(0.1)
    finally:
        store.close()
    assert tab.notes and tab.notes[0][0] == "The game is stuck", tab.notes
    assert "secretbot" not in tab.notes[0][1] and "the hidden opponent's code" in tab.notes[0][1], tab.notes
    assert "secretbot.py" in capsys.readouterr().out  # the organiser's terminal has the line
