"""A background worker that runs jobs one at a time, in order.

The match loop hands each finished round's demonstration commit to one (``Session``): the
60 Hz loop never waits for the disk, and the episodes are numbered in round order.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
import traceback


class SerialWorker:
    """One thread that runs jobs in the order they were queued (started with the first).
    ``pending`` counts the jobs queued and not yet finished."""

    def __init__(self, name: str = "serial-worker"):
        self._jobs: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._name = name
        self._thread: threading.Thread | None = None
        self.pending = 0

    def submit(self, job) -> None:
        with self._lock:
            self.pending += 1
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
        self._jobs.put(job)

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            try:
                job()
            except Exception:  # a job reports its own errors; this keeps later commits going
                traceback.print_exc(file=sys.stderr)
            finally:
                with self._lock:
                    self.pending -= 1

    def wait(self, timeout: float) -> bool:
        """Until every queued job has finished (True) or ``timeout`` seconds passed (False)."""
        deadline = time.monotonic() + timeout
        while self.pending and time.monotonic() < deadline:
            time.sleep(0.01)
        return not self.pending
