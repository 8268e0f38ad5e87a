"""StoppableCalls: another thread stops a bot's call that does not return, only that call, and a
stop never goes off in our own code."""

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


def _wait_for_call(calls: StoppableCalls, seconds: float = 5.0):
    deadline = time.monotonic() + seconds
    while (call := calls.current()) is None:
        assert time.monotonic() < deadline, "the call never began"
        time.sleep(0.005)
    return call


def test_an_endless_loop_that_swallows_exceptions_is_stopped_with_the_reason_and_the_thread_goes_on():
    calls = StoppableCalls()

    def endless():
        while True:
            try:
                sum(range(10))
            except Exception:  # a bot's own broad except must not keep it alive
                pass

    def loop_thread():
        try:
            calls.run(endless, label="act")
        except BotStopped as exc:
            return ("stopped", str(exc), calls.run(lambda x: x * 2, 21))

    t, out = _in_thread(loop_thread)
    call = _wait_for_call(calls)
    assert call.label == "act" and call.thread == t.ident
    deadline = time.monotonic() + 5
    while not calls.stop(call, "it ran too long"):  # (refused while the frame is sum's: asked again)
        assert time.monotonic() < deadline
    t.join(5)
    assert not t.is_alive()
    assert out == {"value": ("stopped", "it ran too long", 42)}
    assert calls.current() is None and not calls.stop(call, "again"), "nothing left to stop"


def test_a_stop_names_its_call_so_it_never_lands_in_the_next_one():
    calls = StoppableCalls()
    release = threading.Event()
    seen = []

    def first():
        seen.append(calls.current())
        return 1

    def second():
        while not release.is_set():
            pass
        return 2

    def loop_thread():
        return calls.run(first), calls.run(second)

    t, out = _in_thread(loop_thread)
    running = _wait_for_call(calls)
    while running.id == seen[0].id:  # wait for the second call
        running = _wait_for_call(calls)
    assert not calls.stop(seen[0], "meant for the first call")  # it is over: nothing is raised
    release.set()
    t.join(5)
    assert out == {"value": (1, 2)}


def test_a_call_waiting_in_library_code_is_not_stopped_there():
    calls = StoppableCalls()
    event = threading.Event()
    t, out = _in_thread(lambda: calls.run(event.wait, 10.0))
    call = _wait_for_call(calls)
    time.sleep(0.05)  # (inside threading.py's wait now)
    assert not calls.stop(call, "not in the bot's code"), "a stop must not raise in a library's frame"
    event.set()
    t.join(5)
    assert out == {"value": True}


def test_a_bare_except_swallows_one_stop_and_the_next_one_ends_it():
    calls = StoppableCalls()
    swallowed = []

    def stubborn():
        while True:
            try:
                while True:
                    pass
            except:  # noqa: E722 - a beginner's retry loop
                swallowed.append(1)
                if len(swallowed) > 1:
                    raise

    t, out = _in_thread(lambda: calls.run(stubborn))
    call = _wait_for_call(calls)
    deadline = time.monotonic() + 10
    while t.is_alive():
        calls.stop(call, "stuck")
        t.join(0.05)
        assert time.monotonic() < deadline, "asking again never ended it"
    assert isinstance(out.get("raised"), BotStopped) and str(out["raised"]) == "stuck" and len(swallowed) == 2


def test_a_call_inside_a_call_is_part_of_it():
    calls = StoppableCalls()
    outer = []

    def inner():
        return calls.current()

    def body():
        outer.append(calls.current())
        return calls.run(inner, label="reset")

    assert calls.run(body, label="reload") is outer[0] and outer[0].label == "reload"
    assert calls.current() is None


def test_stops_racing_short_calls_end_a_call_inside_run_or_do_nothing():
    """Hammer ``stop`` on whatever call is under way while the loop thread makes short ones: a
    stop ends one call (raised from ``run``, with its reason) or does nothing; none goes off
    in the code between the calls, and none leaves a call marked as under way."""
    calls = StoppableCalls()
    halt = threading.Event()
    counts = {"calls": 0, "stopped": 0, "bare": 0}

    def short():  # (long enough that most stops find it running, short enough for hundreds of calls)
        x = 0
        for i in range(5000):
            x += i
        return x

    def loop_thread():
        while not halt.is_set():
            try:
                calls.run(short)
            except BotStopped as exc:
                counts["stopped"] += 1
                counts["bare"] += str(exc) != "race"
            counts["calls"] += 1
            for _ in range(50):  # our own code between calls: a stop going off here escapes
                pass
        return "clean"

    t, out = _in_thread(loop_thread)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline and t.is_alive():
        call = calls.current()
        if call is not None:
            calls.stop(call, "race")
        time.sleep(0.0002)  # (a breath: the loop thread gets the GIL for whole calls too)
    halt.set()
    t.join(5)
    assert out.get("value") == "clean", f"a stop escaped the call: {out.get('raised')!r}"
    assert counts["calls"] > 50 and counts["stopped"] > 0 and counts["bare"] == 0, counts
    assert calls.current() is None


def test_a_stop_going_off_in_the_print_routing_around_a_bot_leaves_it_as_it_was():
    """The bot returned just as a stop was raised: it went off in ``prints_to_stderr``'s exit, before
    the thread's routing was undone. ``run`` puts it back, so this thread's own prints are not sent
    to stderr (or dropped, muted) for good."""
    import sys

    from agents import bot_calls

    calls = StoppableCalls()

    def bot_returning_into_a_stop():
        bot_calls.prints_to_stderr().__enter__()  # its exit never ran
        bot_calls._BUSY[threading.get_ident()] = ("py:bot.py", "act", time.monotonic())
        raise BotStopped()

    try:
        calls.run(bot_returning_into_a_stop)
    except BotStopped:
        pass
    assert bot_calls.print_depth() == 0 and bot_calls._routed == 0 and threading.get_ident() not in bot_calls._BUSY
    assert not isinstance(sys.stdout, bot_calls._StdoutRouter)
