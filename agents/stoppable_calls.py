"""Stop a thread's call into a bot from another thread.

A ``py:`` bot stuck in an endless loop would otherwise hold its web-UI tab's game, and a core,
until the server restarts. Python cannot kill a thread, but it can raise an exception in one
(``PyThreadState_SetAsyncExc``). The exception goes off at the thread's next check point
(a function call, a backward jump), so a loop in the bot's own Python stops at once. A call
blocked in C (a long sleep, a read) stops only when that returns, and a bare ``except:`` in the
bot catches it: ``stop`` may be asked again.

``BotStopped`` derives from ``BaseException``, so a bot's own ``except Exception`` does not
swallow it.

The exception must not go off in our own code (in a round being stored, in the stdout routing
around the bot), so:

- only a call made through ``StoppableCalls.run`` can be stopped, and only that call: ``stop``
  names it (``current()``), so a stop meant for one bot never lands in the next one's call;
- ``stop`` raises only while the thread's innermost frame is the user's code (it returns False
  otherwise, to be asked again a moment later);
- on its way out, ``run`` withdraws an exception asked for that has not gone off yet, and one
  that goes off while it is leaving is absorbed there.

The check and the raise cannot be one step from Python: a bot returning in the microseconds between
them takes the exception into the wrappers around its call (``prints_to_stderr``, ``watched``),
whose state ``run`` then repairs (``bot_calls.repair_after_stop``).
"""

from __future__ import annotations

import ctypes
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from agents import bot_calls
from agents.bot_calls import is_users_code

T = TypeVar("T")


class BotStopped(BaseException):
    """Raised inside a bot's call by ``StoppableCalls.stop``; its text says why."""


@dataclass(frozen=True)
class Call:
    """One call into a bot under way."""

    id: int
    label: str  # what was called: "act", "reset", "reload"...
    started: float  # time.monotonic() when it began
    thread: int


def _raise_in(thread_id: int, exc: type[BaseException] | None) -> None:
    """Ask for ``exc`` to go off in the thread ``thread_id`` (None withdraws a pending one)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(exc) if exc else None)


class StoppableCalls:
    """The calls one thread makes into bots, which another thread may stop (one at a time)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._current: Call | None = None
        self._ids = 0
        self._reason: str | None = None  # why the last call was stopped

    def run(self, fn: Callable[..., T], *args, label: str = "call") -> T:
        """``fn(*args)``; raises ``BotStopped`` if ``stop`` ended it. A call made inside another
        one (a reload building the bot) is part of it."""
        me = threading.get_ident()
        with self._lock:
            if self._current is not None and self._current.thread == me:
                nested = True
            else:
                nested = False
                self._ids += 1
                self._current, self._reason = Call(self._ids, label, time.monotonic(), me), None
        if nested:
            return fn(*args)
        depth = bot_calls.print_depth()
        try:
            try:
                return fn(*args)
            finally:
                self._leave()
        except BotStopped:
            reason = self._leave_surely()
            bot_calls.repair_after_stop(depth)  # (it may have gone off in the wrappers around the bot's call)
            raise BotStopped(reason or "the bot was stopped") from None

    def _leave(self) -> str | None:
        with self._lock:
            if self._current is not None and self._reason is not None:
                _raise_in(self._current.thread, None)  # asked for, not gone off yet: it must not in our code
            self._current = None
            return self._reason

    def _leave_surely(self) -> str | None:
        while True:
            try:
                return self._leave()
            except BotStopped:  # the one asked for went off while leaving: leave again
                continue

    def current(self) -> Call | None:
        """The call under way, if any."""
        with self._lock:
            return self._current

    def stop(self, call: Call, reason: str) -> bool:
        """Raise ``BotStopped(reason)`` in ``call`` if it is still under way and the user's code is
        what runs in it right now. Returns whether it was asked for (ask again if not)."""
        with self._lock:
            if self._current is None or self._current.id != call.id:
                return False
            frame = sys._current_frames().get(call.thread)
            filename = frame.f_code.co_filename if frame is not None else None
            del frame
            if filename is None or not is_users_code(filename):
                return False  # ours, a library's or an import's frame: not a place to raise in
            self._reason = reason
            _raise_in(call.thread, BotStopped)
            return True
