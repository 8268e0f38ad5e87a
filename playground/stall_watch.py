"""A tab whose game loop is stuck in one tick (a ``py:`` bot's endless loop, say) is told where,
and the bot's call is stopped.

``StallWatch`` looks at every tab's loop once a second. When one tick has run for
``STALL_SECONDS`` it names the line it is stuck on (the innermost frame of code that is not ours
or installed: the user's), prints the whole stack to the terminal and notifies the tab, once
per stall; when the tick ends after all, the tab is told that too.

A call into a bot (``Session.bot_calls``: act, reset, a reload) that has run ``stop_seconds``
is stopped (``agents.stoppable_calls``), asked again every second while it runs on (a bare
``except:`` in the bot catches one): the session then treats it as a bot that raised, and a
built-in bot plays on. A call blocked in C ends only when that returns; the tab is told so if
the stop has not worked some seconds later.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable

from agents.bot_calls import is_users_code, stuck_at
from playground.errors import log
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
        self._stopping: dict[int, list] = {}  # id(runner) -> [call id, first asked, told it did not work]
        self._stopped_in: dict[int, float] = {}  # id(runner) -> busy_since of a tick a stop was asked in

    def check(self) -> None:
        now = time.monotonic()
        tabs = self._tabs()
        live = {id(tab.runner) for tab in tabs}
        for table in (self._stuck, self._stopping, self._stopped_in):
            for key in [k for k in table if k not in live]:  # a closed tab's (its id may be reused)
                del table[key]
        for tab in tabs:
            runner = tab.runner
            since = runner.busy_since
            key = id(runner)
            if key in self._stuck and since != self._stuck[key]:  # that tick ended at last
                stuck_since = self._stuck.pop(key)
                if self._stopped_in.pop(key, None) != stuck_since:  # (a stopped bot's own notice says what happened)
                    tab.notify("The game runs again", f"A tick took about {now - stuck_since:.0f} s.", "blue")
            if since is not None and now - since >= self.stall_seconds and self._stuck.get(key) != since:
                self._stuck[key] = since
                self._report(tab, runner, now - since)
            calls = getattr(getattr(runner, "session", None), "bot_calls", None)
            call = calls.current() if calls is not None else None
            if call is None:
                self._stopping.pop(key, None)
            elif now - call.started >= self.stop_seconds:
                self._stop_call(tab, runner, calls, call, key, since, now)

    def _report(self, tab, runner, seconds: float) -> None:
        stack = runner.current_stack()
        where = stuck_at(stack)
        log(f"playground: tab {_tab_id(tab)}: the game loop has been stuck for {seconds:.0f} s in {where}; its stack:\n"
              f"{''.join(traceback.format_list(stack)).rstrip()}", flush=True)
        shown = _shown_where(runner, where)
        if any(is_users_code(f.filename) for f in stack):  # a bot's own code: it may never return
            then = (f"A bot's call still running at {self.stop_seconds:g} s is stopped" if math.isfinite(self.stop_seconds)
                    else "This server does not stop bots (--stop-stuck-bots 0): fix it and restart playground")
            tab.notify("The game is stuck", f"One tick has run for {seconds:.0f} s, in {shown} (a bot's code that "
                       f"does not return?). {then} (the terminal shows the stack).", "red", seconds=20.0)
        else:  # ours or a library's: loading something big, most likely; it should end
            tab.notify("The game is waiting", f"One tick has run for {seconds:.0f} s, in {shown}.", "yellow")

    def _stop_call(self, tab, runner, calls, call, key: int, since: float | None, now: float) -> None:
        state = self._stopping.get(key)
        if state is None or state[0] != call.id:
            state = self._stopping[key] = [call.id, None, False]
        where = stuck_at(runner.current_stack())
        reason = (f"its {call.label} ran {now - call.started:.0f} s without returning, in {where}, and was stopped "
                  "(an endless loop?)")
        if calls.stop(call, reason):  # (asked again each period while it runs: a bare except: catches one)
            if state[1] is None:
                state[1] = now
                log(f"playground: tab {_tab_id(tab)}: stopping a bot's {call.label} stuck for {now - call.started:.0f} s "
                      f"in {where}", flush=True)
            if since is not None:
                self._stopped_in[key] = since
        # (a call that never got back to the bot's own code is left alone, unsaid: a slow import or
        # first load in a library ends by itself, and one that does not is named by the stall notice)
        if state[1] is not None and not state[2] and now - state[1] >= STOP_GRACE_SECONDS:
            state[2] = True
            tab.notify("The bot does not stop", f"Its {call.label} was stopped {now - state[1]:.0f} s ago and still runs, "
                       f"in {_shown_where(runner, where)}: a call outside Python (a long sleep, a read) ends only when that returns, and a "
                       "bare except: in the bot catches the stop. Fix the bot and restart playground.", "red", seconds=30.0)


def _shown_where(runner, where: str) -> str:
    """Where a tab is told its game is stuck: in a blind session the line would name the hidden bot's
    file, so the tab hears only that it is a bot's code (the terminal, for the organiser, has it all)."""
    hidden = getattr(getattr(runner, "session", None), "blind", None) is not None
    return "the hidden opponent's code" if hidden else where


def _tab_id(tab) -> str:
    return str(getattr(getattr(tab, "client", None), "client_id", "?"))
