"""A tab whose game loop is stuck in one tick (a ``py:`` bot's endless loop, say) is told where.

Python cannot stop a thread from outside, so a bot that never returns from ``act`` freezes its
tab's game for good, silently. ``StallWatch`` looks at every tab's loop once a second; when one
tick has run for ``STALL_SECONDS`` it names the line it is stuck on (the innermost frame of
code that is not ours or installed: the user's), prints the whole stack to the terminal and
notifies the tab, once per stall. When the tick ends after all, the tab is told that too.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable

from agents.bot_calls import is_users_code, stuck_at
from playground.periodic_watch import PeriodicWatch

STALL_SECONDS = 3.0


class StallWatch(PeriodicWatch):
    name = "stall-watch"

    def __init__(self, tabs: Callable[[], list], stall_seconds: float = STALL_SECONDS, period: float = 1.0):
        super().__init__(period)
        self._tabs = tabs  # () -> the live TabUIs (each has .runner and .notify)
        self.stall_seconds = stall_seconds
        self._stuck: dict[int, float] = {}  # id(runner) -> busy_since of the stall already reported

    def check(self) -> None:
        now = time.monotonic()
        tabs = self._tabs()
        live = {id(tab.runner) for tab in tabs}
        for key in [k for k in self._stuck if k not in live]:  # a closed tab's (its id may be reused)
            del self._stuck[key]
        for tab in tabs:
            runner = tab.runner
            since = runner.busy_since
            key = id(runner)
            if key in self._stuck and since != self._stuck[key]:  # that tick ended at last
                lasted = now - self._stuck.pop(key)
                tab.notify("The game runs again", f"A tick took about {lasted:.0f} s.", "blue")
            if since is None or now - since < self.stall_seconds or self._stuck.get(key) == since:
                continue
            self._stuck[key] = since
            stack = runner.current_stack()
            where = stuck_at(stack)
            print(f"playground: tab {getattr(getattr(tab, 'client', None), 'client_id', '?')}: the game loop has been stuck for "
                  f"{now - since:.0f} s in {where}; its stack:\n{''.join(traceback.format_list(stack)).rstrip()}",
                  flush=True)
            if any(is_users_code(f.filename) for f in stack):  # a bot's own code: it may never return
                tab.notify("The game is stuck", f"One tick has run for {now - since:.0f} s, in {where} (a bot's act "
                           "that does not return?). Python cannot stop it from outside: fix it and restart "
                           "playground (the terminal shows the stack).", "red", seconds=20.0)
            else:  # ours or a library's: loading something big, most likely; it should end
                tab.notify("The game is waiting", f"One tick has run for {now - since:.0f} s, in {where}.", "yellow")
