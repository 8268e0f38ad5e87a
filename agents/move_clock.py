"""A time limit per decision: a bot whose ``act`` (or ``reset``) takes longer loses the game on time.

Chess engines in a tournament play under a clock, and one that overruns loses the game,
whatever the position. ``playground match / eval / tournament --move-time S`` gives the
headless games such a clock: ``MoveClock.timed`` times each call into a bot, and a call
that took more than ``S`` seconds raises ``OutOfTime``, which ``agents.play`` turns into a
lost game (cause ``"forfeit"``, the message saying how long it took).

A bot that never returns cannot be timed afterwards. In the main thread (a command's own
process and its worker processes, which run games in their main threads) an alarm signal
stops the call at the limit:

- it raises only while the interrupted line is the bot's, not the playground's own code
  around the call (where it would break bookkeeping such as the stdout routing); there it
  tries again a few milliseconds later;
- what it raises is a ``BaseException``, so it gets past a bot's own ``except Exception``;
- an alarm timer armed before (pytest-timeout's, say) keeps its deadline: the clock arms the
  earlier of the two and hands that alarm on when its time comes.

Elsewhere (a thread) the clock can only judge a call once it returns. Code that does not
run Python bytecode (one long numpy call) is stopped when it returns.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from typing import Any

from agents import bot_calls

RETRY_SECONDS = 0.005  # the alarm landed in our own code: try again this much later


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
        self._outer_deadline: float | None = None  # an alarm someone else armed, and its interval
        self._outer_interval = 0.0
        self._in_call = False

    def __enter__(self) -> MoveClock:
        bot_calls.set_clock_limit(self.limit)
        if self._alarm:
            self._old_handler = signal.signal(signal.SIGALRM, self._on_alarm)
            remaining, self._outer_interval = signal.getitimer(signal.ITIMER_REAL)
            self._outer_deadline = time.monotonic() + remaining if remaining > 0 else None
        return self

    def __exit__(self, *exc) -> None:
        bot_calls.set_clock_limit(None)
        if self._alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._old_handler)
            if self._outer_deadline is not None:  # the outer alarm, as it would have come
                left = max(1e-6, self._outer_deadline - time.monotonic())
                signal.setitimer(signal.ITIMER_REAL, left, self._outer_interval)

    def timed(self, call: Callable, *args, what: str = "act"):
        start = time.perf_counter()
        try:
            if self._alarm:
                self._arm(self.limit)
                self._in_call = True
            try:
                out = call(*args)
            finally:
                if self._alarm:
                    self._in_call = False
                    self._arm(None)
        except _Alarm:
            raise OutOfTime(f"{what} was stopped after {self.limit:g} s, the move time limit (--move-time)") from None
        took = time.perf_counter() - start
        if took > self.limit:
            raise OutOfTime(f"{what} took {took:.3g} s, over the move time limit of {self.limit:g} s (--move-time)")
        return out

    def _arm(self, seconds: float | None) -> None:
        """Arm the alarm for ``seconds`` (None: none of ours), or the outer deadline if that comes first."""
        due = [seconds] if seconds is not None else []
        if self._outer_deadline is not None:
            due.append(max(1e-6, self._outer_deadline - time.monotonic()))
        signal.setitimer(signal.ITIMER_REAL, min(due) if due else 0)

    def _on_alarm(self, signum, frame) -> None:
        if self._outer_deadline is not None and time.monotonic() >= self._outer_deadline - 1e-3:
            self._outer_deadline = None  # it fires once (an interval timer re-arms itself in its handler's world)
            _hand_on(self._old_handler, signum, frame)
            return
        if not self._in_call:
            return  # late: the call already returned
        if frame is not None and frame.f_code.co_filename.startswith(bot_calls.OURS):
            self._arm(RETRY_SECONDS)  # our bookkeeping around the bot's code: not here
            return
        raise _Alarm()


def _hand_on(handler, signum, frame) -> None:
    """Deliver an alarm to the handler that was there before the clock."""
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:  # the default action (end the process), as without the clock
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
