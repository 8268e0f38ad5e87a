"""Where the commands write what a user asked for (``--out``, ``--gif``, ``--log-dir``).

One rule for every output: a missing folder is made, as ``mkdir -p`` would, and checked for
writing before any work starts, so a bad path fails in a second, not after a long run. A
store (``--db``) is the exception, kept in ``eval.db_path``: a mistyped folder there would
split a person's records in two, so it is refused instead.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from playground.errors import CliError
from playground.processes import alive


def writable_folder(folder: Path, flag: str) -> None:
    """Create ``folder`` and a scratch file in it now, or raise a ``CliError`` naming ``flag``."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-test-"):
            pass
    except OSError as exc:
        # a file where a folder should be (or above it) fails with "File exists" or "Not a directory"
        blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            where = "" if blocker == folder else f", so there can be no folder {folder}"
            raise CliError(f"{flag}: {blocker} is a file, not a folder{where}; give a path in a folder") from None
        raise CliError(f"{flag}: cannot write in {folder} ({exc.strerror or exc})") from None


def output_file(path: Path, flag: str, force: bool | None = None) -> None:
    """Check ``flag``'s file ``path`` before the work that fills it: not a folder, not an
    existing file unless ``force`` (``None``: the flag replaces files freely), and a folder
    it can be written in (made when missing)."""
    if path.is_dir():
        raise CliError(f"{flag} {path} is a folder; give a file name")
    if force is False and path.exists():
        raise CliError(f"{flag} {path} already exists; give --force to replace it, or another {flag}")
    writable_folder(path.parent, f"{flag} {path}")


CLAIM_SUFFIX = ".writing"  # the mark beside an output a run is writing: PATH.writing, holding its pid


def _mark(path: Path) -> Path:
    return path.with_name(path.name + CLAIM_SUFFIX)


def try_claim(path: Path) -> bool:
    """Mark ``path`` as this process's to write (``PATH.writing`` with the pid), atomically: False
    when a live run holds it. A mark a dead run left behind is taken over."""
    mark = _mark(path)
    for _ in range(2):
        try:
            fd = os.open(mark, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(mark.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and alive(pid):
                return False
            with contextlib.suppress(OSError):
                mark.unlink()  # (stale: its run died without its finally)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return True
    return False


def claim_holder(path: Path) -> str:
    """Who holds ``path``'s mark, for an error message."""
    try:
        return f"pid {int(_mark(path).read_text().strip())}"
    except (OSError, ValueError):
        return "another run"


@contextlib.contextmanager
def claimed(path: Path) -> Iterator[Path]:
    """Hold ``path``'s mark (taken by ``try_claim``) until the block ends, however it ends."""
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            if _mark(path).read_text().strip() == str(os.getpid()):
                _mark(path).unlink()
