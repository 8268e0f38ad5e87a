"""Where a recorded dataset keeps its files, and the lock its writers share.

A dataset's folder holds ``data/``: ``main_data.hdf5`` (one external link per round),
``metadata.json`` (Minari's counts and our ``playground`` section) and ``episodes/``, one
HDF5 file per round with its replay log beside it. The recorder writes this layout; the
dataset listing, the replay reader and ``demos repair`` read it, all under the folder's
commit lock (a file beside the folder, so it outlives a replaced folder).
"""

from __future__ import annotations

import contextlib
import fcntl
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

MAIN_DATA = "main_data.hdf5"
METADATA = "metadata.json"
EPISODES_DIR = "episodes"  # one HDF5 file per episode, linked from main_data.hdf5


def episode_file(n: int) -> str:
    """Episode ``n``'s file, relative to ``data/``."""
    return f"{EPISODES_DIR}/episode_{n:06d}.hdf5"


def replay_file(n: int) -> str:
    """The replay log beside episode ``n`` (``playground.replay``); Minari never reads it."""
    return f"{EPISODES_DIR}/episode_{n:06d}.replay.npz"


_CORE_NAMES = itertools.count()


def core_file(tag: str) -> h5py.File:
    """A new HDF5 file held in memory (core driver, no backing store), written to disk as
    one image by the caller.

    Each gets its own name: HDF5 treats two in-memory files of one name as one file, so two
    tabs' commits building images at once would collide."""
    name = f"playground-{tag}-{os.getpid()}-{next(_CORE_NAMES)}.hdf5"
    return h5py.File(name, "w", driver="core", backing_store=False, track_order=True)


def lock_path(folder: Path) -> Path:
    """The commit lock of the dataset in ``folder``: beside it, not in it."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    return folder.parent / f".{folder.name}.lock"


@contextlib.contextmanager
def file_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``path`` (created if need be) for the block."""
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class DatasetBusy(RuntimeError):
    """Another process is generating rounds into the dataset: a second writer would record
    the same seeds again (both read the dataset's seeds before either wrote)."""


@contextlib.contextmanager
def sole_generator(folder: Path) -> Iterator[None]:
    """Hold the dataset's generate lock (``.NAME.generating`` beside ``folder``) for the block, or
    raise ``DatasetBusy`` at once while another process holds it. The system drops the lock
    with its process, so a killed run leaves nothing to clear."""
    path = folder.parent / f".{folder.name}.generating"
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip()
            raise DatasetBusy(f"another `playground demos generate` (pid {holder or '?'}) is recording into "
                              f"{folder} now; wait for it to finish, or give --player NAME for a dataset of "
                              f"its own") from None
        try:
            f.seek(0)
            f.truncate()
            f.write(str(os.getpid()))
            f.flush()
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def round_arrays_problem(observations, actions, info: dict) -> str | None:
    """Why a recorded round's arrays do not fit its dataset (``info``: its ``playground``
    section), or None. The file reads back whole, but a trainer would refuse or crash on it: a
    row of another width, one more action than observations, a NaN, a control out of range."""
    obs, act = np.asarray(observations), np.asarray(actions)
    features, controls = list(info.get("feature_names", [])), list(info.get("controls", []))
    if obs.ndim != 2 or obs.shape[1] != len(features):
        return f"its observations have shape {obs.shape}, the dataset's {len(features)} features need (N, {len(features)})"
    if act.ndim != 2 or act.shape[1] != len(controls):
        return f"its actions have shape {act.shape}, the dataset's {len(controls)} controls need (N, {len(controls)})"
    if len(obs) not in (len(act), len(act) + 1):
        return f"it has {len(obs)} observations for {len(act)} actions (a round has one more observation than actions)"
    bad = ~np.isfinite(obs)
    if bad.any():
        step, col = (int(v[0]) for v in np.nonzero(bad))
        return f"observation {step} has {features[col]}={obs[step, col]:g}"
    low, high = _control_bounds(info, len(controls))
    bad = ~np.isfinite(act) | (act < low - 1e-4) | (act > high + 1e-4)
    if bad.any():
        step, col = (int(v[0]) for v in np.nonzero(bad))
        return f"action {step} has {controls[col]}={act[step, col]:g}, outside [{low[col]:g}, {high[col]:g}]"
    return None


def _control_bounds(info: dict, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The arena's control ranges when the dataset's controls are its own, else no bound."""
    from envs.registry import UnknownArenaError, arena_class

    try:
        controller = arena_class(str(info.get("arena", ""))).controller
    except UnknownArenaError:
        controller = None
    if controller is None or list(controller.names) != list(info.get("controls", [])):
        return np.full(n, -np.inf), np.full(n, np.inf)
    return controller.low.astype(np.float64), controller.high.astype(np.float64)
