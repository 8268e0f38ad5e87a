"""Which version of a file-backed bot played: a short digest of the file's bytes.

The store names a bot by its spec (``static/bots/tank_dqn.safetensors``, ``/abs/run.safetensors``,
``py:/abs/bot.py``), so retraining into the same file (``train --force``) or editing a ``py:``
bot keeps the name. Each stored game also keeps the digest of the file as it was, so the
tallies and the leaderboard count only the games of the file as it is now, and say how many
they left out. Built-in bots (``random``, ``heuristic:N``) and people have no version.
"""

from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

DIGEST_CHARS = 12  # 48 bits: two versions of one file colliding is not a worry

_cache: dict[tuple, str] = {}  # (path, inode, size, mtime_ns, ctime_ns) -> digest
_lock = threading.Lock()


def spec_file(spec: str) -> Path | None:
    """The file a bot spec plays from, None for a built-in bot or a file that is not there."""
    from agents.specs import CHECKPOINT_SUFFIX, FILE_KINDS, PolicySpecError, locate_file

    kind, sep, rest = spec.strip().partition(":")
    if kind == "py" and sep:
        from agents.user_bot import parse_spec

        try:
            target, _, _ = parse_spec(rest, spec)
        except PolicySpecError:
            return None
        path = Path(target).expanduser()
        return path if target.endswith(".py") and path.is_file() else None  # a module by name has no one file
    if sep and kind in FILE_KINDS:
        return locate_file(rest)
    if not sep and spec.endswith(CHECKPOINT_SUFFIX):
        return locate_file(spec)
    return None


def file_version(spec: str) -> str | None:
    """The digest of the file behind ``spec`` now, None if it names no file. Read again only
    when the file's inode, size or times change (a retrained checkpoint is written anew), so
    asking for every stored row is cheap."""
    path = spec_file(spec)
    if path is None:
        return None
    try:
        st = os.stat(path)
        key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        with _lock:
            if key in _cache:
                return _cache[key]
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:DIGEST_CHARS]
    except OSError:  # gone or unreadable since: no version to compare with
        return None
    with _lock:
        _cache[key] = digest
    return digest
