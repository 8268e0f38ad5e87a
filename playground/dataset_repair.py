"""Repair a recorded dataset: set unreadable rounds aside, keep every readable one.

One damaged episode file (a truncated copy, a disk error) makes the whole dataset fail to
load, and deleting the dataset would throw away every good round with it. ``repair``
rebuilds a dataset that ``playground.recorder`` wrote (one file per round under
``episodes/``, linked from ``main_data.hdf5``) from its episode files:

1. every ``episodes/episode_<n>.hdf5`` is read in full (its arrays, not just its header);
2. the unreadable ones, the replay logs of rounds whose file is gone, and the old
   ``main_data.hdf5`` and ``metadata.json`` are moved (never deleted) to a folder of their
   own, ``data/broken/<time>/``, which no later repair writes into;
3. the readable rounds are renumbered 0, 1, 2, ... in their recorded order;
4. ``main_data.hdf5`` (the links) and ``metadata.json`` (the counts) are written anew.

A ``metadata.json`` that is unreadable (truncated, overwritten) or gone is written anew too,
from what every round file carries: its arena and arena version, player and input device, and
the decision interval its step column shows. That works while this playground's arena is the
version the rounds were recorded with (the feature and control names come from it); otherwise
it is refused, and the old file stays.

Crash safety: every rename of step 3 is planned first and written to ``data/repair.json``;
each rename is idempotent (done when its source is gone and its target is there), so a
repair killed midway finishes the plan on its next run before looking at anything else,
and reports what the killed run had set aside (the plan lists it).
A renumbered round is moved by ``os.rename``, never copied, so no round is ever in two files.

It runs under the dataset's commit lock, so a recorder of the same dataset waits for it;
but a running ``playground serve`` keeps the old episode numbers in its Replay listing, so
stop it first.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import io
import itertools
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np

from playground.dataset_files import (
    EPISODES_DIR,
    MAIN_DATA,
    METADATA,
    core_file,
    episode_file,
    file_lock,
    lock_path,
    replay_file,
    round_arrays_problem,
)
from playground.recorder import NAMESPACE

BROKEN = "broken"  # under data/: one folder per repair that set something aside
JOURNAL = "repair.json"  # under data/: the renames of a repair under way
_EPISODE = re.compile(r"^episode_(\d{6,})\.hdf5$")
_LOG = re.compile(r"^episode_(\d{6,})\.replay\.npz$")
_ARRAYS = ("observations", "actions", "rewards", "terminations", "truncations")


@dataclasses.dataclass
class RepairResult:
    folder: Path
    kept: int  # readable rounds, now episodes 0..kept-1
    steps: int  # their decisions
    moved: list[tuple[str, str]]  # (file name, why), now in ``aside``
    missing: list[int]  # episode numbers linked before whose file was gone
    adopted: list[int]  # complete round files a killed commit never linked, now kept
    renumbered: int  # kept rounds whose number changed
    relinked: bool  # main_data.hdf5 or metadata.json did not match the readable rounds
    aside: Path | None  # the folder this repair set files aside in (None: nothing set aside)
    resumed: bool = False  # it finished a repair that was killed midway (whose set-asides ``moved`` lists)
    rebuilt_metadata: bool = False  # metadata.json was unreadable or gone, and was written anew from the rounds

    @property
    def changed(self) -> bool:
        return bool(self.moved or self.renumbered or self.relinked or self.resumed or self.rebuilt_metadata)


class RepairError(RuntimeError):
    """The dataset cannot be repaired here (the message says why and what to do)."""


def _read_problem(path: Path, info: dict | None = None) -> tuple[str | None, int]:
    """Why the episode file cannot be read (None: it can), and its decision count; with the
    dataset's ``info``, also why its arrays do not fit the dataset (``round_arrays_problem``)."""

    def read_all(group) -> None:
        def read(_name, obj) -> None:  # returns None: h5py stops visiting at a callback's first other value
            if isinstance(obj, h5py.Dataset):
                obj[()]

        group.visititems(read)

    try:
        with h5py.File(path, "r") as f:
            for key in _ARRAYS:
                if key not in f:
                    return f"no {key!r} in it", 0
                node = f[key]  # read the data itself: a truncated file often has a good header
                if isinstance(node, h5py.Dataset):
                    node[()]
                else:
                    read_all(node)
            if "infos" in f:
                read_all(f["infos"])
            dict(f.attrs)
            misfit = round_arrays_problem(f["observations"][()], f["actions"][()], info) if info else None
            if misfit is not None:
                return misfit, 0
            return None, int(f["rewards"].shape[0])
    except Exception as exc:  # h5py's reason (truncated file, bad signature, ...) is the useful part
        return str(exc) or type(exc).__name__, 0


def _write_atomically(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _set_id(path: Path, n: int) -> None:
    """Give the episode file at ``path`` the ``id`` attribute ``n`` (whole-file rewrite)."""
    buf = io.BytesIO(path.read_bytes())
    with h5py.File(buf, "r+") as f:
        if int(f.attrs.get("id", -1)) == n:
            return
        f.attrs["id"] = n
    _write_atomically(path, buf.getvalue())


def _links_image(count: int) -> bytes:
    with core_file("repair") as f:
        for n in range(count):
            f[f"episode_{n}"] = h5py.ExternalLink(episode_file(n), "/")
        f.flush()
        return f.id.get_file_image()


def _old_links(data: Path) -> tuple[dict[int, str] | None, str | None]:
    """main_data.hdf5's links, episode number -> file; None if it is unreadable. A second
    value names a layout repair must not touch (episodes stored inside the file)."""
    try:
        with h5py.File(data / MAIN_DATA, "r") as f:
            links = {}
            for name in f.keys():
                link = f.get(name, getlink=True)
                if not isinstance(link, h5py.ExternalLink) or not link.filename.startswith(f"{EPISODES_DIR}/"):
                    return None, f"{name} is stored in {MAIN_DATA} itself, not as a link to a round's own file"
                links[int(name.removeprefix("episode_"))] = link.filename
            return links, None
    except (OSError, ValueError):  # missing or unreadable: rebuilt from the round files
        return None, None


def _renames_done(data: Path, renames: list) -> int:
    """How many of the plan's renames a killed repair carried out. They ran in order and
    chain (5 -> 4 runs after 4 -> 3, so a name can be a source and then a target), so
    "source gone, target there" is the test, read from the end: the last rename that passes
    it ran, and so did every one before it. A source is only ever gone once its rename ran."""
    for i in range(len(renames) - 1, -1, -1):
        src, dst = renames[i]
        if not (data / src).exists() and (data / dst).exists():
            return i + 1
    return 0


def _finish_journal(data: Path) -> dict | None:
    """Carry out the renames a killed repair had not yet done; its plan (``kept``: rounds it
    kept; ``aside``, ``moved``: what it set aside where), or None when no repair was under way."""
    path = data / JOURNAL
    if not path.exists():
        return None
    plan = json.loads(path.read_text())
    renames = plan["renames"]
    for src, dst in renames[_renames_done(data, renames):]:
        s, d = data / src, data / dst
        if d.exists() or not s.exists():  # the plan's order rules both out: something else moved files
            why = f"{dst} already exists" if d.exists() else f"{src} is missing"
            raise RepairError(f"{data}: after an interrupted repair, {src} -> {dst} cannot be done ({why}); "
                              f"{JOURNAL} lists every rename it planned, for finishing by hand")
        d.parent.mkdir(parents=True, exist_ok=True)
        os.rename(s, d)
    for name, n in plan["ids"]:
        _set_id(data / name, n)
    return plan


def _metadata_from_rounds(folder: Path, why: str) -> dict:
    """A ``metadata.json`` for the dataset in ``folder`` as the recorder wrote it, from its
    first readable round file (``why``: what was wrong with the old one, for the errors)."""
    from envs.registry import UnknownArenaError, arena_class
    from playground.recorder import DECISION_INTERVAL, new_dataset_storage

    data = folder / "data"
    meta_file = data / METADATA
    rounds = []  # (file, its attributes, the decision gaps of its step column), of each readable round
    for p in sorted((data / EPISODES_DIR).glob("episode_*.hdf5")):
        if _EPISODE.match(p.name) and _read_problem(p)[0] is None:
            with h5py.File(p, "r") as f:
                attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
                steps = f["infos/step"][()] if "infos/step" in f else ()
            rounds.append((p, attrs, [int(d) for d in np.diff(np.asarray(steps, dtype=np.int64)) if d > 0]))
    if not rounds:
        raise RepairError(f"{meta_file}: {why}, and no round file under {data / EPISODES_DIR} reads back whole to "
                          "rebuild it from; restore it from a copy of the dataset")
    arena = str(rounds[-1][1].get("arena", ""))  # the newest round: what the dataset was appended to last
    try:
        cls = arena_class(arena)
    except UnknownArenaError:
        raise RepairError(f"{meta_file}: {why}, and {rounds[-1][0].name} names no arena of this playground ({arena!r}); "
                          "restore it from a copy of the dataset") from None
    current = [r for r in rounds if r[1].get("arena") == arena and int(r[1].get("arena_version", -1)) == int(cls.version)]
    if not current:
        versions = sorted({str(r[1].get("arena_version")) for r in rounds})
        raise RepairError(f"{meta_file}: {why}; its rounds were recorded with {arena} v{', v'.join(versions)}, "
                          f"this playground's is v{cls.version}, so their feature names cannot be taken from it: "
                          "restore metadata.json from a copy of the dataset")
    attrs = current[-1][1]
    gaps = [g for _, _, gs in current for g in gs]
    interval = max(set(gaps), key=gaps.count) if gaps else DECISION_INTERVAL  # the last decision may be shorter
    dataset_id = "/".join(folder.parts[-3:]) if folder.parent.parent.name == NAMESPACE else folder.name
    scratch = Path(tempfile.mkdtemp(prefix="arena-playground-metadata-"))  # outside the dataset: a kill leaves nothing in it
    try:
        new_dataset_storage(scratch / "data", arena, dataset_id, str(attrs.get("player", "anonymous")),
                            input_device=str(attrs.get("input_device", "keyboard")),
                            app_version=str(attrs.get("app_version", "0+unknown")), decision_interval=interval)
        return json.loads((scratch / "data" / METADATA).read_text())
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def repair(folder: Path) -> RepairResult:
    """Repair the dataset in ``folder`` (its id's folder, holding ``data/``) in place."""
    data = folder / "data"
    meta_file = data / METADATA
    with file_lock(lock_path(folder)):
        lost = None  # what is wrong with metadata.json, if it cannot be read
        try:
            meta = json.loads(meta_file.read_text())
        except FileNotFoundError:
            if not any(_EPISODE.match(p.name) for p in (data / EPISODES_DIR).glob("episode_*.hdf5")):
                raise RepairError(f"{meta_file}: missing, and no round files beside it, so this is not a recorded "
                                  "dataset") from None
            lost = "missing"
        except (OSError, ValueError) as exc:
            lost = f"unreadable ({exc})"
        if lost is not None:
            meta = _metadata_from_rounds(folder, lost)
        if not isinstance(meta.get(NAMESPACE), dict):
            raise RepairError(f"{meta_file}: not a dataset the playground recorded (no {NAMESPACE!r} section); "
                              "repair only rebuilds the playground's own layout")
        resumed = _finish_journal(data)
        links, foreign = _old_links(data)
        if resumed is not None:  # the old links predate the killed repair's renumbering: it decided these
            links = {n: episode_file(n) for n in range(int(resumed["kept"]))}
        if foreign:
            raise RepairError(f"{data / MAIN_DATA}: {foreign}; repair only rebuilds datasets whose rounds have their own "
                              f"files under {EPISODES_DIR}/, so it leaves this one alone")
        episodes = data / EPISODES_DIR
        files = {int(m.group(1)): p for p in episodes.glob("episode_*") if (m := _EPISODE.match(p.name))}
        logs = {int(m.group(1)): p for p in episodes.glob("episode_*") if (m := _LOG.match(p.name))}
        counted = int(meta.get("total_episodes", 0))
        if not files and counted:
            raise RepairError(f"{episodes}: no round files, though {METADATA} counts {counted}; nothing to rebuild from")
        linked = set(links) if links is not None else set(range(counted))
        missing = sorted(n for n in linked if n not in files)
        adopted = sorted(n for n in files if n not in linked)

        # a killed repair's set-asides are reported with this run's, and anything more joins its folder
        earlier = [tuple(m) for m in resumed.get("moved", [])] if resumed else []
        aside: Path | None = data / resumed["aside"] if resumed and resumed.get("aside") else None
        moved: list[tuple[str, str]] = []

        def aside_folder() -> Path:
            nonlocal aside
            if aside is None:  # a folder of this repair's own: nothing set aside before is overwritten
                stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S")
                (data / BROKEN).mkdir(exist_ok=True)
                for k in itertools.count(1):
                    try:
                        (candidate := data / BROKEN / (stamp if k == 1 else f"{stamp}-{k}")).mkdir()
                        aside = candidate
                        break
                    except FileExistsError:  # two repairs in one second
                        continue
            return aside

        def set_aside(path: Path, why: str) -> None:
            folder = aside_folder()
            folder.mkdir(parents=True, exist_ok=True)  # (a killed repair's folder may have been removed since)
            target = folder / path.name
            for k in itertools.count(2):  # rename would replace a file of that name: never do that here
                if not target.exists():
                    break
                target = folder / f"{path.stem}.{k}{path.suffix}"
            os.rename(path, target)
            moved.append((target.name, why))

        from playground.replay import ReplayError, check_log_fits, read_log

        good: list[tuple[int, int]] = []  # (old number, decisions)
        for n in sorted(files):
            problem, steps = _read_problem(files[n], meta[NAMESPACE])
            if problem is None:
                good.append((n, steps))
                try:  # a round with a damaged replay log still trains; only its replay is lost
                    if n in logs:
                        log = read_log(logs[n])
                        with h5py.File(files[n], "r") as f:
                            if "infos" in f and "step" in f["infos"]:  # (the replay's own check: it needs them)
                                check_log_fits(log, logs[n], str(meta[NAMESPACE].get("arena", "")), n,
                                               f["observations"].shape[0], f["infos"]["step"][()])
                except ReplayError as exc:
                    set_aside(logs.pop(n), f"the replay log of episode {n} ({exc.reason}); the round stays, "
                                           "without a replay")
            else:
                set_aside(files[n], problem)
                if n in logs:
                    set_aside(logs.pop(n), f"the replay log of episode {n}, set aside with it")
        for n in sorted(set(logs) - set(files)):  # its round is gone: keep the log, out of the renumbering's way
            set_aside(logs.pop(n), f"a replay log whose round file episode_{n:06d}.hdf5 is missing")
        total_steps = sum(s for _, s in good)
        if lost is not None and meta_file.exists():  # kept, not overwritten: the new one is written below
            set_aside(meta_file, f"metadata.json, {lost}; written anew from the round files")

        renames, ids = [], []  # ids: the renumbered rounds' files, whose id attribute follows their number
        for new, (old, _) in enumerate(good):  # in recorded order: a target number is always free by then
            if old != new:
                if old in logs:  # the log first: a round file without its log reads as "no replay log" at worst
                    renames.append((str(logs[old].relative_to(data)), replay_file(new)))
                renames.append((str(files[old].relative_to(data)), episode_file(new)))
                ids.append((episode_file(new), new))
        renumbered = len(ids)
        # a missing or adopted round leaves the links and the files' numbers apart, so this covers them
        relinked = lost is not None or not (links is not None and set(links) == set(range(len(good))) and not renumbered
                        and int(meta.get("total_episodes", -1)) == len(good)
                        and int(meta.get("total_steps", -1)) == total_steps)
        if not (relinked or moved):  # (a killed repair may have got as far as the counts)
            (data / JOURNAL).unlink(missing_ok=True)
            return RepairResult(folder, len(good), total_steps, earlier, [], [], 0, False, aside, resumed is not None)
        for name in (MAIN_DATA, METADATA):  # a copy of the old index too (the first one: a killed repair's stays)
            if (data / name).exists() and not (aside_folder() / name).exists():
                (aside_folder() / name).write_bytes((data / name).read_bytes())
        plan = {"renames": renames, "ids": ids, "kept": len(good), "moved": earlier + moved,
                "aside": str(aside.relative_to(data))}  # set by the index copies above
        _write_atomically(data / JOURNAL, json.dumps(plan).encode())
        _finish_journal(data)
        _write_atomically(data / MAIN_DATA, _links_image(len(good)))
        meta.update(total_episodes=len(good), total_steps=total_steps)
        _write_atomically(meta_file, json.dumps(meta).encode())
        (data / JOURNAL).unlink()
    return RepairResult(folder, len(good), total_steps, earlier + moved, missing, adopted, renumbered, relinked,
                        aside, resumed is not None, lost is not None)
