"""A daemon thread that calls ``check()`` every ``period`` seconds until stopped: the server's
watchers (a stuck tick, new checkpoint files) share it. An error in a look is printed and the
next look goes on: a watcher must never take the server down."""

from __future__ import annotations

import threading

from playground.errors import log


class PeriodicWatch:
    name = "watch"  # the thread's name, and the word its errors are printed with

    def __init__(self, period: float):
        self.period = period
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            try:
                self.check()
            except Exception as exc:  # noqa: BLE001 - see the module's docstring
                log(f"playground: {self.name.replace('-', ' ')} error: {exc!r}", flush=True)

    def check(self):
        raise NotImplementedError
