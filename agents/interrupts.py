"""A Ctrl-C (or SIGTERM) that lands in a finalizer is delivered again instead of lost.

Python raises a signal's KeyboardInterrupt wherever the main thread happens to be. When
that is inside a callback which may not raise, the interpreter prints "Exception ignored
..." and carries on as if nothing had been pressed. pymunk frees its shapes and bodies in
cffi ``ffi.gc`` callbacks, which run in the middle of the game loop: between one in 40 and
one in 200 Ctrl-Cs of a headless tank eval were swallowed that way, and the eval played on.

``redelivered_interrupts`` hooks ``sys.unraisablehook``: such a swallowed interrupt is sent
to the main thread again from a short-lived thread, so it arrives after the callback has
returned. (Sent from inside the hook it would be raised, and swallowed, in the hook itself.)
Once the block is left, nothing more is sent: the command it was meant for is over.
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Iterator

REDELIVER_AFTER_SECONDS = 0.01  # long enough for the callback (and the hook) to have returned


def _signal_of(exc: BaseException, sigterm_type: type[BaseException] | None) -> int | None:
    """The signal whose interrupt ``exc`` is, or None for any other exception."""
    if sigterm_type is not None and isinstance(exc, sigterm_type):
        return signal.SIGTERM
    if isinstance(exc, KeyboardInterrupt):
        return signal.SIGINT
    return None


@contextlib.contextmanager
def redelivered_interrupts(sigterm_type: type[BaseException] | None = None) -> Iterator[None]:
    """While inside, a KeyboardInterrupt (or ``sigterm_type``, the exception a SIGTERM handler
    raises) swallowed by a callback in the main thread is raised again a moment later: as
    SIGINT or SIGTERM, so the handler in force decides what it becomes. Other unraisable
    exceptions go to the hook that was there before."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only; and the hook is the process's, not this caller's
        return
    previous = sys.unraisablehook
    main_ident = threading.get_ident()
    lock = threading.Lock()
    active = [True]  # once the block is left, an interrupt not yet sent is dropped with it

    def send_later(signum: int) -> None:
        time.sleep(REDELIVER_AFTER_SECONDS)
        with lock:
            if not active[0]:
                return
            if callable(signal.getsignal(signum)):
                # a real signal, so a main thread blocked in a wait (a lock, a future) wakes for it
                signal.pthread_kill(main_ident, signum)
            else:  # SIG_DFL or SIG_IGN: sent, it could kill the process; this does what Python would
                _thread.interrupt_main(signum)

    def hook(unraisable) -> None:
        signum = _signal_of(unraisable.exc_value, sigterm_type) if unraisable.exc_value is not None else None
        if signum is None or threading.get_ident() != main_ident:
            previous(unraisable)
            return
        # a bare thread: threading.Thread.start takes a lock the interrupted code may hold
        _thread.start_new_thread(send_later, (signum,))

    sys.unraisablehook = hook
    try:
        yield
    finally:
        try:
            with lock:
                active[0] = False
        finally:
            sys.unraisablehook = previous


_STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Ctrl-C, SIGTERM and SIGHUP arriving inside wait until the block is done, then act as
    they would have. For a write and its bookkeeping that must happen together: games stored,
    and the count of what is stored (a stop between the two stored them a second time).
    Signals with no Python handler (the default: the process dies) are left as they are."""
    if threading.current_thread() is not threading.main_thread():
        yield  # (handlers can be set, and signals are handled, in the main thread only)
        return
    arrived: list[tuple[int, object]] = []
    previous = {s: signal.getsignal(s) for s in _STOP_SIGNALS}

    def note(signum, frame) -> None:
        arrived.append((signum, frame))

    # each handler's way back is registered before it is replaced, so a signal that lands while
    # they are being swapped (a second Ctrl-C) still leaves every handler as it was
    try:
        with contextlib.ExitStack() as restore:
            for s, handler in previous.items():
                if callable(handler):
                    restore.callback(signal.signal, s, handler)
                    signal.signal(s, note)
            yield
    finally:
        if arrived:  # the first one decides, as it would have (a KeyboardInterrupt, a Terminated)
            signum, frame = arrived[0]
            previous[signum](signum, frame)
