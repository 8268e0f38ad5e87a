"""Stop a thread's call into a bot from another thread.

A ``py:`` bot stuck in an endless loop would otherwise hold its web-UI tab's game, and a core,
until the server restarts. Python cannot kill a thread, but it can raise an exception in one
(``PyThreadState_SetAsyncExc``). The exception goes off at the thread's next bytecode, so a loop
in the bot's own Python stops at once. A call blocked in C (a long sleep, a read) stops only
when that returns.

``BotStopped`` derives from ``BaseException``, so a bot's own ``except Exception`` does not
swallow it.

Only a call made through ``StoppableCalls.run`` can be stopped, and only while it runs: the
exception must never go off in our own code after the bot returned (in a round being stored,
say). ``run`` marks the call under a lock, and on its way out it withdraws an exception that
was asked for but has not gone off yet.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


class BotStopped(BaseException):
    """Raised inside a bot's call by ``StoppableCalls.stop``; its text says why."""


def _raise_in(thread_id: int, exc: type[BaseException] | None) -> None:
    """Ask for ``exc`` to go off in the thread ``thread_id`` (None withdraws a pending one)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(exc) if exc else None)


class StoppableCalls:
    """The calls one thread makes into bots, which another thread may stop (one at a time)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._thread: int | None = None  # the thread inside a call; None between calls
        self._reason: str | None = None  # why the call under way was stopped

    def run(self, fn: Callable[..., T], *args) -> T:
        """``fn(*args)``; raises ``BotStopped`` if ``stop`` ended it."""
        with self._lock:
            self._thread, self._reason = threading.get_ident(), None
        try:
            try:
                return fn(*args)
            finally:
                self._leave()
        except BotStopped:
            # (the exception may go off inside the first ``_leave``: this one finishes its work)
            reason = self._leave()
            raise BotStopped(reason or "the bot was stopped") from None

    def _leave(self) -> str | None:
        with self._lock:
            if self._thread is not None and self._reason is not None:
                _raise_in(self._thread, None)  # asked for, not gone off yet: it must not in our code
            self._thread = None
            return self._reason

    @property
    def busy(self) -> bool:
        """Whether a call is under way."""
        with self._lock:
            return self._thread is not None

    def stop(self, reason: str) -> bool:
        """Raise ``BotStopped(reason)`` in the call under way. Returns whether there was one."""
        with self._lock:
            if self._thread is None:
                return False
            self._reason = reason
            _raise_in(self._thread, BotStopped)
            return True
