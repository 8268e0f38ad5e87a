"""The one-at-a-time background worker behind demo commits and panel refreshes."""

from __future__ import annotations

import threading
import time

from playground.serial_worker import SerialWorker


def test_jobs_run_one_at_a_time_in_the_order_queued():
    w = SerialWorker("t")
    done, running, overlap = [], [0], []

    def job(i):
        def run():
            running[0] += 1
            overlap.append(running[0])
            time.sleep(0.01 * (5 - i))  # earlier jobs are slower: threads per job would reorder
            done.append(i)
            running[0] -= 1
        return run

    for i in range(5):
        w.submit(job(i))
    assert w.pending >= 1
    assert w.wait(10)
    assert done == [0, 1, 2, 3, 4] and max(overlap) == 1 and w.pending == 0
    w.close()


def test_a_failing_job_does_not_stop_the_next(capsys):
    w = SerialWorker("t")
    ran = threading.Event()

    def boom():
        raise RuntimeError("boom")

    w.submit(boom)
    w.submit(ran.set)
    assert ran.wait(10) and w.wait(10)
    assert "RuntimeError: boom" in capsys.readouterr().err
    w.close()


def test_close_runs_what_is_queued_then_ends_the_thread():
    w = SerialWorker("t")
    done = []
    w.submit(lambda: (time.sleep(0.05), done.append(1)))
    w.close()
    w.submit(lambda: done.append(2))  # after close: dropped
    w._thread.join(10)
    assert not w._thread.is_alive() and done == [1] and w.pending == 0
