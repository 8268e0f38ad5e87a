"""Which version of a file-backed bot played: a short digest of the file's bytes.

The store names a bot by its spec (``static/bots/tank_dqn.safetensors``, ``/abs/run.safetensors``,
``py:/abs/bot.py``), so retraining into the same file (``train --force``) or editing a ``py:``
bot keeps the name. Each stored game also keeps the digest of the file as it was, so the
tallies and the leaderboard count only the games of the file as it is now, and say how many
they left out. Built-in bots (``random``, ``heuristic:N``) and people have no version.

A game is stamped with the version that played it: the commands and the web UI take the digest
when they load the bot (``eval`` and ``tournament`` before the first game, a UI seat when its bot
is built or reloaded), not when the game is stored. A ``py:`` bot's version is its own file's:
an edit to a helper module it imports reloads it in the UI but is not a new version here.
The digest is read again only when the file's inode, size or times change, so a same-size
rewrite within the file system's timestamp step (a few ms) would go unseen; retraining and
editing take longer than that.
"""

from __future__ import annotations

import hashlib
import os
import threading

DIGEST_CHARS = 12  # 48 bits: two versions of one file colliding is not a worry

_cache: dict[tuple, str] = {}  # (path, inode, size, mtime_ns, ctime_ns) -> digest
_lock = threading.Lock()


def file_version(spec: str) -> str | None:
    """The digest of the file behind ``spec`` now, None if it names no file (cached: see the
    module's note), so asking for every stored row is cheap."""
    from agents.specs import spec_file  # (the spec parser's own reading of which file a spec names)

    path = spec_file(spec)
    if path is None:
        return None
    try:
        st = os.stat(path)
        key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        with _lock:
            if key in _cache:
                return _cache[key]
        with open(path, "rb") as f:  # in chunks: a large model file is not read into memory at once
            digest = hashlib.file_digest(f, "sha256").hexdigest()[:DIGEST_CHARS]
    except OSError:  # gone or unreadable since: no version to compare with
        return None
    with _lock:
        _cache[key] = digest
    return digest
