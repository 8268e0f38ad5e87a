"""Worker processes that do not outlive the process they work for.

A pool's own shutdown stops its workers on an exception or a Ctrl-C, but when the parent is
killed outright (``kill -9``, the OOM killer) nothing runs to stop them, and they would
sleep on, re-parented to init, holding memory. On Linux the kernel can send them SIGKILL
when their parent dies (``PR_SET_PDEATHSIG``); elsewhere this does nothing.
"""

from __future__ import annotations

import os
import signal
import sys

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent() -> None:
    """Call first thing in a worker process.

    Also gives SIGTERM its default action back: a forked worker inherits the CLI's handler
    (which turns SIGTERM into an interrupt the command then cleans up after), and a worker
    that caught it would keep serving when its pool terminates it."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()  # (not compared with 1: in a container the parent may well be pid 1)
    try:
        import ctypes

        if ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            return  # refused: the pool's shutdown is all there is
    except (OSError, AttributeError):  # no libc to call: likewise
        return
    if os.getppid() != parent:  # the parent died before the request was in place
        os._exit(1)
