"""The move clock (``--move-time``): a bot over the limit loses that game on time, a hung one is stopped."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from agents.move_clock import MoveClock, OutOfTime
from agents.play import play_game
from playground.cli import main


class Sleepy:
    """Idles; from its ``after``-th decision on, each one takes ``seconds``."""

    spec = "sleepy"

    def __init__(self, seconds: float, after: int = 0):
        self.seconds, self.after, self.n = seconds, after, 0

    def reset(self, seed=None):
        self.n = 0

    def act(self, obs):
        self.n += 1
        if self.n > self.after:
            time.sleep(self.seconds)
        return np.zeros(4, np.float32)


class Stubborn:
    """Never returns, and swallows every Exception on the way."""

    spec = "stubborn"

    def reset(self, seed=None):
        pass

    def act(self, obs):
        while True:
            try:
                time.sleep(0.001)
            except Exception:  # noqa: BLE001 - what a careless bot does
                pass


@pytest.mark.parametrize("forfeit", [False, True])
def test_a_slow_decision_loses_the_game_on_time_with_or_without_forfeits(forfeit):
    # (limits far above what the well-behaved side takes, even on a loaded machine)
    winner, cause, steps, _, events = play_game("tank", Sleepy(5.0, after=5), "random", 0, move_time=0.4,
                                                forfeit=forfeit)
    assert (winner, cause) == (1, "forfeit") and steps == 10  # the 6th decision, 2 physics steps each
    # (the alarm stops the sleep at the limit, so it says "stopped"; a call that returns late says "took")
    assert events[-1].seat == 0 and "sleepy: act was stopped after 0.4 s" in events[-1].detail


def test_a_bot_that_never_returns_is_stopped_at_the_limit():
    start = time.perf_counter()
    winner, cause, _, _, events = play_game("tank", "random", Stubborn(), 3, move_time=0.3)
    assert (winner, cause) == (0, "forfeit") and "stubborn: act was stopped after 0.3 s" in events[-1].detail
    assert time.perf_counter() - start < 5


def test_within_the_limit_the_game_is_the_same_as_without_a_clock():
    free = play_game("tank", "heuristic:3", "random", 4)
    timed = play_game("tank", "heuristic:3", "random", 4, move_time=1.0)
    assert free[:4] == timed[:4]


def test_off_the_main_thread_a_slow_call_is_judged_when_it_returns():
    out = {}

    def run():
        with MoveClock(0.01) as clock:
            try:
                clock.timed(time.sleep, 0.05)
            except OutOfTime as exc:
                out["error"] = str(exc)

    t = threading.Thread(target=run)
    t.start()
    t.join(5)
    assert "took" in out["error"] and "over the move time limit of 0.01 s" in out["error"]
    with pytest.raises(ValueError, match="positive number of seconds"):
        MoveClock(0)


def test_match_and_tournament_count_time_losses_and_a_hung_bot_does_not_stall_the_workers(capsys, tmp_path):
    slow = tmp_path / "slow.py"
    slow.write_text("import time\nimport numpy as np\n"
                    "def act(obs):\n    time.sleep(5)\n    return np.zeros(3, np.float32)\n")
    hung = tmp_path / "hung.py"
    hung.write_text("def act(obs):\n    while True:\n        pass\n")
    assert main(["match", "--arena", "sumo", "--p0", f"py:{slow}", "--p1", "random", "--games", "4",
                 "--move-time", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["p1_wins"] == 4 and out["end_causes"] == {"forfeit": 4}
    [f] = out["forfeits"]  # the end cause says a bot lost; this says which, and why
    assert (f["spec"], f["games"], f["first_seed"]) == (f"py:{slow}", 4, 0) and "stopped after 0.3 s" in f["error"]
    assert main(["tournament", "sumo", f"py:{hung}", "random", "heuristic:1", "--games", "2", "--workers", "2",
                 "--move-time", "0.3", "--no-db", "--out", str(tmp_path / "t"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["games"] == 6 and rep["move_time"] == 0.3
    [f] = rep["forfeits"]
    assert f["spec"] == f"py:{hung}" and f["games"] == 4 and "stopped after 0.3 s" in f["error"]
    with pytest.raises(SystemExit):
        main(["eval", "sumo", "random", "heuristic:1", "--move-time", "0"])
    assert "--move-time: must be a finite number of seconds > 0" in capsys.readouterr().err


def test_a_bot_that_hangs_in_reset_is_stopped_too(tmp_path):
    bot = tmp_path / "lazy.py"
    bot.write_text("import numpy as np\nclass B:\n    def reset(self, seed=None):\n        while True:\n            pass\n"
                   "    def act(self, obs):\n        return np.zeros(3, np.float32)\n"
                   "def make_bot(arena):\n    return B()\n")
    winner, cause, _, _, events = play_game("sumo", f"py:{bot}", "random", 0, move_time=0.3)
    assert (winner, cause) == (1, "forfeit") and "reset was stopped after 0.3 s" in events[-1].detail


def test_an_alarm_armed_before_the_clock_keeps_its_deadline():
    import signal

    fired = []
    old = signal.signal(signal.SIGALRM, lambda *a: fired.append(time.monotonic()))
    try:
        start = time.monotonic()
        signal.setitimer(signal.ITIMER_REAL, 0.5)  # a watchdog, as pytest-timeout arms one
        with MoveClock(5.0) as clock:
            clock.timed(time.sleep, 0.05)
            assert 0.3 < signal.getitimer(signal.ITIMER_REAL)[0] <= 0.45  # (armed for the outer deadline)
        assert 0.3 < signal.getitimer(signal.ITIMER_REAL)[0] <= 0.45  # handed back, not cleared
        while not fired and time.monotonic() - start < 3:
            time.sleep(0.01)
        assert fired and 0.45 < fired[0] - start < 1.5
        fired.clear()  # the outer deadline passing during a timed call reaches the outer handler
        signal.setitimer(signal.ITIMER_REAL, 0.1)
        with MoveClock(5.0) as clock:
            clock.timed(time.sleep, 0.3)  # (the sleep resumes after the handler: the call still returns)
        assert fired
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_tiny_limits_never_break_the_bookkeeping_around_a_py_bot(tmp_path, capsys):
    import sys

    from agents import bot_calls
    from agents.specs import make_policy

    bot = tmp_path / "fast.py"
    bot.write_text("import numpy as np\ndef act(obs):\n    return np.zeros(3, np.float32)\n")
    p = make_policy(f"py:{bot}", "sumo")
    obs = np.zeros(23, np.float32)
    stopped = 0
    with MoveClock(5e-6) as clock:  # alarms land everywhere, our own code around the bot's included
        for _ in range(3000):
            try:
                clock.timed(p.act, obs)
            except OutOfTime:
                stopped += 1
    assert stopped > 0
    assert getattr(bot_calls._IN_BOT, "depth", 0) == 0 and bot_calls._routed == 0 and not bot_calls._BUSY
    assert not isinstance(sys.stdout, bot_calls._StdoutRouter)


def test_match_and_eval_say_why_a_bot_forfeited_not_only_that_it_did(capsys, tmp_path):
    slow = tmp_path / "slow.py"
    slow.write_text("import time\ndef act(obs):\n    time.sleep(0.05)\n    return [1.0, 0.0, 0.0]\n")
    assert main(["match", "--arena", "soccer", "--p0", f"py:{slow}", "--p1", "heuristic:1", "--games", "2",
                 "--move-time", "0.02"]) == 0
    text = capsys.readouterr().out
    assert f"forfeit: py:{slow} lost 2 games by forfeit; the first, on seed 0: act was stopped after 0.02 s" in text
    assert main(["eval", "soccer", "heuristic:1", f"py:{slow}", "--games", "2", "--move-time", "0.02", "--no-db",
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert f"forfeit      py:{slow} lost 2 games by forfeit; the first, on seed 0: act was stopped" in text
    assert main(["eval", "soccer", "heuristic:1", "random", "--games", "2", "--move-time", "5", "--no-db",
                 "--no-progress", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["forfeits"] == []  # nobody over the limit
