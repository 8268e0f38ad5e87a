"""A background worker that runs jobs one at a time, in order.

The match loop hands each finished round's demonstration commit to one (``Session``): the
60 Hz loop never waits for the disk, and the episodes are numbered in round order. A tab
refreshes its panels through one (``TabUI``): refreshes read the store off the loop and
GUI threads, and the last one asked for is the last one drawn (threads started per event
could finish out of order and leave a panel showing an older opponent).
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
        self._closed = False
        self.pending = 0

    def submit(self, job) -> None:
        with self._lock:
            if self._closed:
                return
            self.pending += 1
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name=self._name, daemon=True)
                self._thread.start()
        self._jobs.put(job)

    def _run(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:  # close(): the jobs queued before it have run
                return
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

    def close(self) -> None:
        """Run what is queued, then let the thread end; later submits are dropped."""
        with self._lock:
            self._closed = True
            if self._thread is not None:
                self._jobs.put(None)
