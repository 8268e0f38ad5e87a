"""StoppableCalls: another thread stops a bot's call that does not return, and a stop never
goes off in our own code once the call is over."""

from __future__ import annotations

import threading
import time

from agents.stoppable_calls import BotStopped, StoppableCalls


def _in_thread(fn):
    """Run ``fn`` in a thread; returns (thread, what it returned or raised)."""
    out: dict = {}

    def body():
        try:
            out["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 - the test reads it
            out["raised"] = exc

    t = threading.Thread(target=body, daemon=True)
    t.start()
    return t, out


def test_an_endless_loop_that_swallows_exceptions_is_stopped_with_the_reason_and_the_thread_goes_on():
    calls = StoppableCalls()
    entered = threading.Event()

    def endless():
        entered.set()
        while True:
            try:
                sum(range(10))
            except Exception:  # a bot's own broad except must not keep it alive
                pass

    def loop_thread():
        try:
            calls.run(endless)
        except BotStopped as exc:
            return ("stopped", str(exc), calls.run(lambda x: x * 2, 21))

    t, out = _in_thread(loop_thread)
    assert entered.wait(5)
    assert calls.busy
    assert calls.stop("it ran too long")
    t.join(5)
    assert not t.is_alive()
    assert out == {"value": ("stopped", "it ran too long", 42)}
    assert not calls.busy and not calls.stop("again"), "nothing left to stop"


def test_stop_between_calls_does_nothing():
    calls = StoppableCalls()
    assert calls.run(lambda: 7) == 7
    assert not calls.stop("late")
    assert calls.run(lambda: 8) == 8


def test_a_stop_racing_the_end_of_a_call_never_goes_off_after_it_returned():
    """Hammer ``stop`` while the loop thread makes short calls: a stop either ends a call (inside
    ``run``) or does nothing, never raising in the code between the calls."""
    calls = StoppableCalls()
    halt = threading.Event()
    counts = {"calls": 0, "stopped": 0}

    def short():
        x = 0
        for i in range(200):
            x += i
        return x

    def loop_thread():
        while not halt.is_set():
            try:
                calls.run(short)
            except BotStopped:
                counts["stopped"] += 1
            counts["calls"] += 1
            for _ in range(50):  # our own code between calls: a stop going off here escapes
                pass
        return "clean"

    t, out = _in_thread(loop_thread)
    deadline = time.monotonic() + 2.0
    asked = 0
    while time.monotonic() < deadline and t.is_alive():
        asked += calls.stop("race")
    halt.set()
    t.join(5)
    assert out.get("value") == "clean", f"a stop escaped the call: {out.get('raised')!r}"
    assert counts["calls"] > 100 and asked > 0, (counts, asked)


def test_a_stopped_call_raises_bot_stopped_which_except_exception_does_not_catch():
    calls = StoppableCalls()
    started = threading.Event()

    def stuck():
        started.set()
        while True:
            pass

    def loop_thread():
        try:
            calls.run(stuck)
        except Exception:  # noqa: BLE001 - what the test rules out
            return "caught as Exception"

    t, out = _in_thread(loop_thread)
    assert started.wait(5)
    calls.stop("stuck")
    t.join(5)
    assert isinstance(out.get("raised"), BotStopped) and str(out["raised"]) == "stuck"
