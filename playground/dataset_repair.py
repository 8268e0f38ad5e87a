"""Repair a recorded dataset: set unreadable rounds aside, keep every readable one.

One damaged episode file (a truncated copy, a disk error) makes the whole dataset fail to
load, and deleting the dataset would throw away every good round with it. ``repair``
rebuilds the dataset from its episode files, which are the ground truth of the layout
``playground.recorder`` writes:

1. every ``episodes/episode_<n>.hdf5`` is read in full (its arrays, not just its header);
2. the unreadable ones, with their replay logs, are moved (never deleted) to ``data/broken/``;
3. the readable ones are renumbered 0, 1, 2, ... in their recorded order (an episode's
   file carries its number, so a moved one is rewritten whole, then the old file removed);
4. ``main_data.hdf5`` (the links) and ``metadata.json`` (the counts) are written anew,
   each under a temporary name and renamed into place.

It runs under the dataset's commit lock, so a recorder of the same dataset waits for it.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import re
from pathlib import Path

import h5py

from playground.recorder import (
    _EPISODES,
    _H5,
    _META,
    _core_file,
    _episode_file,
    _file_lock,
    _lock_path,
    _replay_file,
)

BROKEN = "broken"  # under data/: where unreadable rounds are moved to
_EPISODE_NAME = re.compile(r"episode_(\d{6})\.hdf5$")
_ARRAYS = ("observations", "actions", "rewards", "terminations", "truncations")


@dataclasses.dataclass
class RepairResult:
    folder: Path
    kept: int  # readable rounds, now episodes 0..kept-1
    steps: int  # their decisions
    moved: list[tuple[str, str]]  # (file name, why it could not be read), now in data/broken/
    renumbered: int  # kept rounds whose number changed
    relinked: bool  # main_data.hdf5 or metadata.json did not match the readable rounds

    @property
    def changed(self) -> bool:
        return bool(self.moved or self.renumbered or self.relinked)


class RepairError(RuntimeError):
    """The dataset cannot be repaired here (the message says why and what to do)."""


def _read_problem(path: Path) -> tuple[str | None, int]:
    """Why the episode file cannot be read (None: it can), and its decision count."""
    try:
        with h5py.File(path, "r") as f:
            for key in _ARRAYS:
                if key not in f:
                    return f"no {key!r} in it", 0
                node = f[key]
                if isinstance(node, h5py.Dataset):
                    node[()]  # read the data itself: a truncated file often has a good header
                else:
                    node.visititems(lambda _name, obj: obj[()] if isinstance(obj, h5py.Dataset) else None)
            if "infos" in f:
                f["infos"].visititems(lambda _name, obj: obj[()] if isinstance(obj, h5py.Dataset) else None)
            dict(f.attrs)
            return None, int(f["rewards"].shape[0])
    except Exception as exc:  # h5py's reason (truncated file, bad signature, ...) is the useful part
        return str(exc) or type(exc).__name__, 0


def _replace(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _renumbered_image(path: Path, n: int) -> bytes:
    """The episode file's bytes with its ``id`` attribute set to ``n`` (edited in memory)."""
    buf = io.BytesIO(path.read_bytes())
    with h5py.File(buf, "r+") as f:
        f.attrs["id"] = n
    return buf.getvalue()


def _links_image(count: int) -> bytes:
    with _core_file("repair") as f:
        for n in range(count):
            f[f"episode_{n}"] = h5py.ExternalLink(_episode_file(n), "/")
        f.flush()
        return f.id.get_file_image()


def _links_match(data: Path, count: int, meta: dict, steps: int) -> bool:
    if int(meta.get("total_episodes", -1)) != count or int(meta.get("total_steps", -1)) != steps:
        return False
    try:
        with h5py.File(data / _H5, "r") as f:
            names = set(f.keys())
            links = [f.get(f"episode_{n}", getlink=True) for n in range(count)]
    except Exception:
        return False
    return names == {f"episode_{n}" for n in range(count)} and all(
        isinstance(link, h5py.ExternalLink) and link.filename == _episode_file(n) for n, link in enumerate(links))


def repair(folder: Path) -> RepairResult:
    """Repair the dataset in ``folder`` (its id's folder, holding ``data/``) in place."""
    data = folder / "data"
    meta_file = data / _META
    try:
        meta = json.loads(meta_file.read_text())
    except FileNotFoundError:
        raise RepairError(f"{meta_file}: missing, so this is not a recorded dataset") from None
    except (OSError, ValueError) as exc:
        raise RepairError(f"{meta_file}: unreadable ({exc}); it holds the arena and feature names, which "
                          "repair cannot guess: restore it from a copy of the dataset") from None
    episodes = data / _EPISODES
    with _file_lock(_lock_path(folder)):
        files = sorted((p for p in episodes.glob("episode_*.hdf5") if _EPISODE_NAME.search(p.name)),
                       key=lambda p: int(_EPISODE_NAME.search(p.name).group(1)))
        good: list[tuple[Path, int]] = []
        moved: list[tuple[str, str]] = []
        for path in files:
            problem, steps = _read_problem(path)
            if problem is None:
                good.append((path, steps))
                continue
            (data / BROKEN).mkdir(exist_ok=True)
            for p in (path, path.with_name(path.name.replace(".hdf5", ".replay.npz"))):
                if p.exists():
                    os.replace(p, data / BROKEN / p.name)
            moved.append((path.name, problem))
        total_steps = sum(s for _, s in good)
        renumbered = 0
        for n, (path, _) in enumerate(good):  # in recorded order: a target number is always free
            target = data / _episode_file(n)
            if path == target:
                continue
            _replace(target, _renumbered_image(path, n))
            log = path.with_name(path.name.replace(".hdf5", ".replay.npz"))
            new_log = data / _replay_file(n)
            if log.exists():
                os.replace(log, new_log)
            else:
                new_log.unlink(missing_ok=True)
            path.unlink()
            renumbered += 1
        relinked = not _links_match(data, len(good), meta, total_steps)
        if relinked or moved or renumbered:
            _replace(data / _H5, _links_image(len(good)))
            meta.update(total_episodes=len(good), total_steps=total_steps)
            _replace(meta_file, json.dumps(meta).encode())
    return RepairResult(folder, len(good), total_steps, moved, renumbered, relinked)
