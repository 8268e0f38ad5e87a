"""A time limit per decision: a bot whose ``act`` takes longer loses the game on time.

Chess engines in a tournament play under a clock, and one that overruns loses the game,
whatever the position. ``playground match / eval / tournament --move-time S`` gives the
headless games such a clock: ``MoveClock.timed`` times each ``act`` call, and a call that
took more than ``S`` seconds raises ``OutOfTime``, which ``agents.play`` turns into a lost
game (cause ``"forfeit"``, the message saying how long it took).

A bot that never returns cannot be timed afterwards. In the main thread (a command's own
process and its worker processes, which run games in their main threads) an alarm signal
stops the call at the limit: the ``BaseException`` it raises gets past a bot's own
``except Exception``. Elsewhere (a thread) the clock can only judge a call once it returns.
Code that does not run Python bytecode (one long numpy call) is stopped when it returns.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from typing import Any


class OutOfTime(Exception):
    """A bot's decision ran past the move time limit; it loses the game."""


class _Alarm(BaseException):
    """Raised inside the bot's call by the alarm: not an Exception, so a bot cannot swallow it."""


class MoveClock:
    """Use as a context manager around a game; call ``timed(policy.act, observation)``."""

    def __init__(self, limit: float):
        if not (isinstance(limit, (int, float)) and limit > 0):
            raise ValueError(f"a move time limit must be a positive number of seconds, got {limit!r}")
        self.limit = float(limit)
        self._alarm = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
        self._old_handler: Any = None

    def __enter__(self) -> MoveClock:
        if self._alarm:
            self._old_handler = signal.signal(signal.SIGALRM, _raise_alarm)
        return self

    def __exit__(self, *exc) -> None:
        if self._alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._old_handler)

    def timed(self, call: Callable, *args):
        start = time.perf_counter()
        try:
            if self._alarm:
                signal.setitimer(signal.ITIMER_REAL, self.limit)
            try:
                out = call(*args)
            finally:
                if self._alarm:
                    signal.setitimer(signal.ITIMER_REAL, 0)
        except _Alarm:
            raise OutOfTime(f"act was stopped after {self.limit:g} s, the move time limit (--move-time)") from None
        took = time.perf_counter() - start
        if took > self.limit:
            raise OutOfTime(f"act took {took:.3g} s, over the move time limit of {self.limit:g} s (--move-time)")
        return out


def _raise_alarm(signum, frame) -> None:
    raise _Alarm()
