"""The paced loop a browser tab runs its ``Session`` in.

A thread calls ``session.tick()`` at 60 Hz on a drift-free schedule (the next deadline is the
previous one plus 1/60 s, so short stalls are caught up; after a stall of more than
``MAX_BEHIND`` ticks it starts afresh from now rather than race through the backlog) and hands
every frame to the viewers. Tests drive a ``Session`` by calling ``tick()`` themselves instead.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections import deque

import numpy as np

from agents.stoppable_calls import BotStopped
from playground.errors import log
from playground.session import TICK_HZ, Session


class SessionRunner:
    """The paced loop of one tab: ``session.tick()`` at 60 Hz, then every viewer gets the frame.

    Drift-free: deadline ``k`` is ``start + k / 60``; after a long stall (more than
    ``MAX_BEHIND`` periods late) the schedule restarts from now instead of bursting.
    Keeps tick-interval and CPU-per-tick samples for the benchmark.
    """

    MAX_BEHIND = 5

    def __init__(self, session: Session, hz: float = TICK_HZ, name: str = "session"):
        self.session = session
        self.period = 1.0 / hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.intervals: deque[float] = deque(maxlen=4000)  # seconds between tick starts
        self.cpu: deque[float] = deque(maxlen=4000)  # thread CPU seconds per paced tick
        self.work: deque[float] = deque(maxlen=4000)  # wall seconds of tick + frame
        self.wake_late: deque[float] = deque(maxlen=4000)  # seconds a tick started after its deadline
        self.resyncs = 0
        self.frames = 0
        self.busy_since: float | None = None  # time.monotonic() the tick under way began (None: between ticks)
        self._started, self._done, self._when_done, self._done_lock = False, False, [], threading.Lock()  # see ``when_done``

    def start(self) -> None:
        self._started = True
        self._thread.start()

    def current_stack(self) -> list:
        """Where the loop thread is right now (``traceback.FrameSummary`` list, innermost last):
        for telling what a tick that does not end is stuck in."""
        frame = sys._current_frames().get(self._thread.ident)
        return traceback.extract_stack(frame) if frame is not None else []

    def stop(self, join: bool = True) -> None:
        self._stop.set()
        if join and self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    def when_done(self, fn) -> None:
        """Call ``fn`` once the loop has ended: now if it has, else from the loop thread as it ends
        (a tab closed while a bot's call held the loop closes its session when the call returns)."""
        with self._done_lock:
            if self._started and not self._done:
                self._when_done.append(fn)
                return
        fn()

    def join(self, timeout: float) -> None:
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        try:
            self._loop()
        finally:
            with self._done_lock:
                self._done, then = True, self._when_done
                self._when_done = []
            for fn in then:
                try:
                    fn()
                except Exception as exc:  # (a session's close that fails: said, the thread still ends)
                    log(f"playground: closing the session after its loop failed: {exc!r}")

    def _loop(self) -> None:
        session = self.session
        deadline = time.perf_counter()
        last_start = None
        while not self._stop.is_set():
            start = time.perf_counter()
            self.wake_late.append(max(0.0, start - deadline))
            cpu0 = time.thread_time()
            if last_start is not None:
                self.intervals.append(start - last_start)
            last_start = start
            self.busy_since = time.monotonic()
            try:
                for _ in range(session.speed if session.spectating else 1):
                    session.tick()
                if session.viewers:
                    state = session.render_state()
                    for v in list(session.viewers):
                        v.on_frame(session, state)
            except (Exception, BotStopped) as exc:  # keep the tab alive; say what broke (a stop that went off late too)
                log(f"playground: session loop error: {exc!r}")
                session.loop_failed(exc)
                time.sleep(0.5)
            self.busy_since = None
            self.cpu.append(time.thread_time() - cpu0)
            self.work.append(time.perf_counter() - start)
            self.frames += 1
            deadline += self.period
            delay = deadline - time.perf_counter()
            if delay < -self.MAX_BEHIND * self.period:
                deadline = time.perf_counter()
                self.resyncs += 1
            elif delay > 0:
                self._stop.wait(delay)

    def stats(self) -> dict[str, float]:
        iv = np.array(self.intervals, float)
        cpu = np.array(self.cpu, float)
        if iv.size == 0:
            return {"ticks": 0}
        return {
            "ticks": int(iv.size),
            "interval_mean_ms": 1000 * float(iv.mean()),
            "interval_std_ms": 1000 * float(iv.std()),
            "interval_p99_ms": 1000 * float(np.percentile(iv, 99)),
            "late_share": float((iv > 1.5 * self.period).mean()),
            "cpu_mean_ms": 1000 * float(cpu.mean()) if cpu.size else 0.0,
            "work_p99_ms": 1000 * float(np.percentile(np.array(self.work, float), 99)) if self.work else 0.0,
            "wake_late_p99_ms": 1000 * float(np.percentile(np.array(self.wake_late, float), 99)) if self.wake_late else 0.0,
            "resyncs": self.resyncs,
        }

    def reset_stats(self) -> None:
        self.intervals.clear()
        self.cpu.clear()
        self.work.clear()
        self.wake_late.clear()
