"""A tab whose game loop is stuck in one tick (a ``py:`` bot's endless loop, say) is told where,
and the bot is stopped.

``StallWatch`` looks at every tab's loop once a second. When one tick has run for
``STALL_SECONDS`` it names the line it is stuck on (the innermost frame of code that is not ours
or installed: the user's), prints the whole stack to the terminal and notifies the tab, once
per stall. When a bot's own code has held the tick for ``STOP_SECONDS`` (and it is not importing
something), the bot's call is stopped (``agents.stoppable_calls``): the session then treats it
as a bot that raised, and a built-in bot plays on. A call blocked in C ends only when that
returns; the tab is told so if the stop has not worked some seconds later. When the tick ends
after all, the tab is told that too.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable

from agents.bot_calls import is_users_code, stuck_at
from playground.periodic_watch import PeriodicWatch

STALL_SECONDS = 3.0
STOP_SECONDS = 10.0  # a decision this long is no game anyway; an import or a first load may take seconds
STOP_GRACE_SECONDS = 5.0  # after a stop, this long before the tab hears it did not work


class StallWatch(PeriodicWatch):
    name = "stall-watch"

    def __init__(self, tabs: Callable[[], list], stall_seconds: float = STALL_SECONDS, period: float = 1.0,
                 stop_seconds: float = STOP_SECONDS):
        super().__init__(period)
        self._tabs = tabs  # () -> the live TabUIs (each has .runner and .notify)
        self.stall_seconds = stall_seconds
        self.stop_seconds = stop_seconds
        self._stuck: dict[int, float] = {}  # id(runner) -> busy_since of the stall already reported
        self._stopped: dict[int, tuple[float, float, bool]] = {}  # id(runner) -> (busy_since, when stopped, told it failed)

    def check(self) -> None:
        now = time.monotonic()
        tabs = self._tabs()
        live = {id(tab.runner) for tab in tabs}
        for key in [k for k in self._stuck if k not in live]:  # a closed tab's (its id may be reused)
            del self._stuck[key]
            self._stopped.pop(key, None)
        for tab in tabs:
            runner = tab.runner
            since = runner.busy_since
            key = id(runner)
            if key in self._stuck and since != self._stuck[key]:  # that tick ended at last
                lasted = now - self._stuck.pop(key)
                stopped = self._stopped.pop(key, None)
                if stopped is None:  # (a stopped bot's own notice, from the session, says what happened)
                    tab.notify("The game runs again", f"A tick took about {lasted:.0f} s.", "blue")
            if since is None or now - since < self.stall_seconds:
                continue
            if self._stuck.get(key) != since:
                self._stuck[key] = since
                self._report(tab, runner, now - since)
            if now - since >= self.stop_seconds:
                self._stop_bot(tab, runner, key, since, now)

    def _report(self, tab, runner, seconds: float) -> None:
        stack = runner.current_stack()
        where = stuck_at(stack)
        print(f"playground: tab {_tab_id(tab)}: the game loop has been stuck for {seconds:.0f} s in {where}; its stack:\n"
              f"{''.join(traceback.format_list(stack)).rstrip()}", flush=True)
        if any(is_users_code(f.filename) for f in stack):  # a bot's own code: it may never return
            then = (f"The bot is stopped if it still runs at {self.stop_seconds:.0f} s" if math.isfinite(self.stop_seconds)
                    else "This server does not stop bots (--stop-stuck-bots 0): fix it and restart playground")
            tab.notify("The game is stuck", f"One tick has run for {seconds:.0f} s, in {where} (a bot's act that "
                       f"does not return?). {then} (the terminal shows the stack).", "red", seconds=20.0)
        else:  # ours or a library's: loading something big, most likely; it should end
            tab.notify("The game is waiting", f"One tick has run for {seconds:.0f} s, in {where}.", "yellow")

    def _stop_bot(self, tab, runner, key: int, since: float, now: float) -> None:
        done = self._stopped.get(key)
        if done is not None and done[0] == since:  # asked already: say once if it did not work
            if not done[2] and now - done[1] >= STOP_GRACE_SECONDS:
                self._stopped[key] = (since, done[1], True)
                where = stuck_at(runner.current_stack())
                tab.notify("The bot does not stop", f"It was stopped {now - done[1]:.0f} s ago and still runs, in {where}: "
                           "a call outside Python (a long sleep, a read) ends only when that returns. Fix the bot "
                           "and restart playground.", "red", seconds=30.0)
            return
        stack = runner.current_stack()
        if not any(is_users_code(f.filename) for f in stack) or any(_importing(f.filename) for f in stack):
            return  # ours or a library's, or an import: not a bot's loop to cut short
        where = stuck_at(stack)
        reason = f"it ran {now - since:.0f} s without returning, in {where}, and was stopped (an endless loop?)"
        session = getattr(runner, "session", None)
        calls = getattr(session, "bot_calls", None)
        if calls is not None and calls.stop(reason):
            self._stopped[key] = (since, now, False)
            print(f"playground: tab {_tab_id(tab)}: stopped a bot stuck for {now - since:.0f} s in {where}", flush=True)


def _tab_id(tab) -> str:
    return str(getattr(getattr(tab, "client", None), "client_id", "?"))


def _importing(filename: str) -> bool:
    """A frame of Python's import machinery: a bot importing a big library is slow, not stuck."""
    return filename.startswith("<frozen importlib")
