"""Whether a process of this machine is still running: what the marks of runs in progress
(a checkpoint being written, seeds an eval has claimed) are checked against."""

from __future__ import annotations

import os


def alive(pid: int) -> bool:
    """True while a process with this pid runs here (someone else's counts: it may not be signalled)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):
        return False
    return True
