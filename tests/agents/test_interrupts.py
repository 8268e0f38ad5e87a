"""A Ctrl-C raised inside a finalizer (pymunk frees its shapes in cffi ``ffi.gc`` callbacks)
is swallowed by Python; ``redelivered_interrupts`` delivers it again."""

from __future__ import annotations

import signal
import sys
import time

import cffi
import pytest

from agents.interrupts import _signal_of, redelivered_interrupts

_FFI = cffi.FFI()


def raise_in_a_gc_callback(exc: BaseException) -> None:
    """Free a cdata whose ``ffi.gc`` callback raises ``exc``: as a signal landing in pymunk's
    shape finalizer does, the interpreter reports it as unraisable and goes on."""

    def callback(_cdata):
        raise exc

    doomed = _FFI.gc(_FFI.new("int *"), callback)
    del doomed


def _raised_within(seconds: float) -> BaseException | None:
    """Run Python code for up to ``seconds``; return the exception that stopped it, if any."""
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline:
            time.sleep(0.001)
    except BaseException as exc:  # noqa: BLE001 (the interrupt is what is tested)
        return exc
    return None


def test_a_ctrl_c_swallowed_by_a_gc_callback_is_raised_again():
    reported = []
    before, sys.unraisablehook = sys.unraisablehook, reported.append
    try:
        with redelivered_interrupts():
            raise_in_a_gc_callback(KeyboardInterrupt())
            got = _raised_within(2.0)
    finally:
        sys.unraisablehook = before
    assert type(got) is KeyboardInterrupt
    assert reported == []  # not passed on as an error ("Exception ignored ...")


def test_the_ctrl_c_raised_again_wakes_a_main_thread_blocked_in_a_wait():
    # as eval's main thread waits on a worker's result: a real Ctrl-C cuts such a wait short
    import threading

    held = threading.Lock()
    held.acquire()
    releaser = threading.Timer(5.0, held.release)  # bounded: the wait ends by itself after 5 s
    releaser.start()
    start = time.monotonic()
    try:
        with redelivered_interrupts():
            raise_in_a_gc_callback(KeyboardInterrupt())
            with pytest.raises(KeyboardInterrupt):
                held.acquire()
    finally:
        releaser.cancel()
    assert time.monotonic() - start < 2.0


def test_without_it_python_loses_the_ctrl_c():
    # the control: what the interpreter does on its own, and so what the hook is for
    seen = []
    before, sys.unraisablehook = sys.unraisablehook, seen.append
    try:
        raise_in_a_gc_callback(KeyboardInterrupt())
        assert _raised_within(0.3) is None
    finally:
        sys.unraisablehook = before
    assert [type(u.exc_value) for u in seen] == [KeyboardInterrupt]


def test_a_swallowed_sigterm_goes_back_to_the_sigterm_handler():
    class Stopped(KeyboardInterrupt):
        pass

    calls = []

    def on_sigterm(signum, _frame):
        calls.append(signum)
        raise Stopped()

    before = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        with redelivered_interrupts(Stopped):
            raise_in_a_gc_callback(Stopped())
            got = _raised_within(2.0)
    finally:
        signal.signal(signal.SIGTERM, before)
    assert type(got) is Stopped and calls == [signal.SIGTERM]


def test_other_unraisable_errors_go_to_the_hook_before_and_the_hook_is_put_back():
    seen = []
    before, sys.unraisablehook = sys.unraisablehook, seen.append
    try:
        with redelivered_interrupts():
            raise_in_a_gc_callback(ValueError("a finalizer's own bug"))
            assert _raised_within(0.1) is None
        assert sys.unraisablehook == seen.append
    finally:
        sys.unraisablehook = before
    assert [str(u.exc_value) for u in seen] == ["a finalizer's own bug"]


def test_an_interrupt_swallowed_as_the_block_ends_is_not_sent_after_it():
    # the command it was meant for has finished: a Ctrl-C raised later would land in its caller
    with redelivered_interrupts():
        raise_in_a_gc_callback(KeyboardInterrupt())
    assert _raised_within(0.3) is None


def test_off_the_main_thread_it_leaves_the_process_hook_alone():
    import threading

    seen = []

    def call() -> None:
        with redelivered_interrupts():
            seen.append(sys.unraisablehook)

    t = threading.Thread(target=call)
    t.start()
    t.join(5)
    assert seen == [sys.unraisablehook]


def test_a_swallowed_exception_is_told_apart_by_its_kind():
    class Stopped(KeyboardInterrupt):
        pass

    assert _signal_of(Stopped(), Stopped) == signal.SIGTERM
    assert _signal_of(KeyboardInterrupt(), Stopped) == signal.SIGINT
    assert _signal_of(KeyboardInterrupt(), None) == signal.SIGINT
    assert _signal_of(ValueError(), Stopped) is None


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))


def test_a_ctrl_c_inside_a_deferred_block_arrives_as_it_ends_and_the_handlers_are_put_back():
    import os

    from agents.interrupts import deferred_interrupts

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    done = []
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            assert _raised_within(0.2) is None  # it does not land inside
            done.append("the rest of the block")
    assert done == ["the rest of the block"]
    assert {s: signal.getsignal(s) for s in before} == before
    with deferred_interrupts():  # and a block no signal reached ends as any block does
        done.append("quiet")
    assert done[-1] == "quiet"


def test_a_sigterm_inside_a_deferred_block_goes_to_the_sigterm_handler_after_it():
    import os

    from agents.interrupts import deferred_interrupts

    class Terminated(Exception):
        pass

    def on_term(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        with pytest.raises(Terminated):
            with deferred_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
                assert _raised_within(0.2) is None
        assert signal.getsignal(signal.SIGTERM) is on_term
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_deferred_block_that_fails_puts_the_handlers_back_and_still_delivers_the_ctrl_c():
    import os

    from agents.interrupts import deferred_interrupts

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            _raised_within(0.1)
            raise OSError("the disk is full")  # the write failed, and the person asked to stop: the stop wins
    assert signal.getsignal(signal.SIGINT) is before
