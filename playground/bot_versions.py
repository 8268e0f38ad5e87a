"""Which version of a file-backed bot played: a short digest of the file's bytes.

The store names a bot by its spec (``static/bots/tank_dqn.safetensors``, ``/abs/run.safetensors``,
``py:/abs/bot.py``), so retraining into the same file (``train --force``) or editing a ``py:``
bot keeps the name. Each stored game also keeps the digest of the file as it was, so the
tallies and the leaderboard count only the games of the file as it is now, and say how many
they left out. Built-in bots (``random``, ``heuristic:N``) and people have no version.

A game is stamped with the version that played it: the commands and the web UI take the digest
when they load the bot (``eval`` and ``tournament`` before the first game, a UI seat when its bot
is built or reloaded), not when the game is stored. A ``py:`` bot's version is its own file's,
and, when it imports modules kept beside it (``import helpers``, ``from .tactics import x``,
found by reading its imports, never by running it), theirs with it: an edit to such a helper is
a new version too.
The digest is read again only when the file's inode, size or times change, so a same-size
rewrite within the file system's timestamp step (a few ms) would go unseen; retraining and
editing take longer than that.
"""

from __future__ import annotations

import hashlib
import os
import threading
from pathlib import Path

DIGEST_CHARS = 12  # 48 bits: two versions of one file colliding is not a worry

_cache: dict[tuple, str] = {}  # (path, inode, size, mtime_ns, ctime_ns) -> digest
_lock = threading.Lock()


def file_version(spec: str) -> str | None:
    """The digest of the file behind ``spec`` now (a ``py:`` bot's with its local helper modules),
    None if it names no file (cached: see the module's note), so asking for every stored row is cheap."""
    from agents.specs import spec_file  # (the spec parser's own reading of which file a spec names)

    path = spec_file(spec)
    if path is None:
        return None
    own = _digest(path)
    if own is None or not (spec.strip().startswith("py:") and path.suffix == ".py"):
        return own
    helpers = local_helpers(path)
    if not helpers:
        return own  # (the same digest as before helpers were read: stored versions stay valid)
    parts = [own] + [f"{f.name}:{_digest(f)}" for f in helpers]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:DIGEST_CHARS]


def _stat_key(path) -> tuple | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (str(path), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def _digest(path) -> str | None:
    key = _stat_key(path)
    if key is None:
        return None
    with _lock:
        if key in _cache:
            return _cache[key]
    try:
        with open(path, "rb") as f:  # in chunks: a large model file is not read into memory at once
            digest = hashlib.file_digest(f, "sha256").hexdigest()[:DIGEST_CHARS]
    except OSError:  # gone or unreadable since: no version to compare with
        return None
    with _lock:
        _cache[key] = digest
    return digest


MAX_HELPERS = 64  # a bot folder's modules read for imports, at most


def local_helpers(bot: Path) -> list[Path]:
    """The ``.py`` files beside ``bot`` (in its folder or below) that it imports, and those they
    import in turn, read from their ``import`` lines; sorted. Nothing is run."""
    folder = bot.resolve().parent
    seen: set[Path] = set()
    todo = [bot.resolve()]
    while todo and len(seen) < MAX_HELPERS:
        for found in _imports_beside(todo.pop(), folder):
            if found not in seen and found != bot.resolve():
                seen.add(found)
                todo.append(found)
    return sorted(seen)


_scans: dict[tuple, list[Path]] = {}  # a file's stat key -> the local files its import lines name


def _imports_beside(file: Path, folder: Path) -> list[Path]:
    key = _stat_key(file)
    if key is None:
        return []
    with _lock:
        if key in _scans:
            return _scans[key]
    import ast

    from agents.bot_calls import installed_or_ours  # (the playground's own modules are no bot's helpers)

    try:
        tree = ast.parse(file.read_text(encoding="utf-8", errors="replace"))
    except (SyntaxError, ValueError, OSError):  # (the bot itself will say what is wrong with it)
        tree = None
    names: list[tuple[Path, list[str]]] = []  # (where to look, dotted parts)
    for node in ast.walk(tree) if tree is not None else ():
        if isinstance(node, ast.Import):
            names += [(folder, a.name.split(".")) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = file.parent if node.level else folder
            for _ in range(max(0, node.level - 1)):
                base = base.parent
            head = node.module.split(".") if node.module else []
            names += [(base, head + [a.name]) for a in node.names] + ([(base, head)] if head else [])
    out = []
    for base, parts in names:
        for k in range(len(parts), 0, -1):  # the longest prefix that is a file: pkg/mod.py, or pkg/__init__.py
            stem = base.joinpath(*parts[:k])
            hit = next((c for c in (stem.with_suffix(".py"), stem / "__init__.py") if c.is_file()), None)
            if hit is not None and hit.resolve().is_relative_to(folder) and not installed_or_ours(hit.resolve()):
                out.append(hit.resolve())
                # the packages on the way run too (import tactics.aim runs tactics/__init__.py first)
                out += [i.resolve() for j in range(1, k) if (i := base.joinpath(*parts[:j], "__init__.py")).is_file()]
                break
    with _lock:
        _scans[key] = out
    return out
