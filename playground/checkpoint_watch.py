"""New checkpoint files reach the open tabs' Opponent lists without a reload.

A bot trained from the command line (``playground train ... --out`` into the models folder)
used to appear only in tabs opened after it was written. ``CheckpointWatch`` looks at the
listed folders every ``period`` seconds (a directory walk of a few files: cheap) and calls
back with the files added, changed or removed since it last looked. A file still being
written changes between looks, so it is reported once its size and time hold still.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from playground.opponents import checkpoint_files
from playground.periodic_watch import PeriodicWatch

WATCH_SECONDS = 2.0

Signature = dict[Path, tuple[int, int]]  # file -> (size, mtime in ns)


def signature(folders: list[Path] | None = None) -> Signature:
    out: Signature = {}
    for path in checkpoint_files(folders):
        try:
            st = path.stat()
        except OSError:  # gone between the walk and the look
            continue
        out[path] = (st.st_size, st.st_mtime_ns)
    return out


class CheckpointWatch(PeriodicWatch):
    name = "checkpoint-watch"

    def __init__(self, on_change: Callable[[list[Path]], None], folders: list[Path] | None = None,
                 period: float = WATCH_SECONDS):
        super().__init__(period)
        self._on_change = on_change  # (files added since the last call) -> None; called for removals too, with []
        self._folders = folders
        self._seen = signature(folders)
        self._moving: Signature | None = None  # the last look, while it differs from what was reported

    def check(self) -> list[Path] | None:
        """Look once; the files added when the folders changed and have held still since the
        last look (None: nothing to report)."""
        now = signature(self._folders)
        if now == self._seen:
            self._moving = None
            return None
        if now != self._moving:  # still changing (a checkpoint being written): look again next time
            self._moving = now
            return None
        added = sorted(p for p in now if p not in self._seen)
        self._seen, self._moving = now, None
        self._on_change(added)
        return added
