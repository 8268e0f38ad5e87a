"""Demonstration datasets: find, check, summarise, export, delete, load for training, generate.

Everything here reads the layout ``playground.recorder`` writes (one Minari HDF5 dataset
per arena and player under the datasets root). A dataset that fails to load is reported
with its path and the reason; the others are unaffected.

- ``scan(root)`` -> ``list[DatasetSummary]``: every dataset (and stray HDF5 file) under the
  root, each either loaded (episodes, minutes, per-opponent breakdown) or with ``error``.
- ``load_demonstrations(paths_or_ids, arena, root)`` -> ``list[Demonstration]``: episodes
  for a trainer; raises ``DatasetError`` naming the file if a dataset is unreadable, foreign,
  or of another arena (or of an incompatible arena version).
- ``export(dataset_id, fmt, out, root)``: ``npz`` (flat step arrays) or ``csv``.
- ``delete(dataset_id, root)``.
- ``generate(...)``: a scripted teacher plays headless through the same ``Recorder``.
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import json
import os
import shutil
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from envs.arena import DECISION_INTERVAL, EVENT_KINDS, PHYSICS_DT
from envs.registry import arena_class
from playground.dataset_files import (EPISODES_DIR, MAIN_DATA, METADATA, file_lock, lock_path,
                                     round_arrays_problem, sole_generator)
from playground.errors import did_you_mean
from playground.recorder import (
    EVENT_ROWS,
    NAMESPACE,
    Recorder,
    compatibility_problem,
    dart_perturb,
    outcome_reward,
    resolve_root,
)


def repair_command(dataset_id: str, data: Path) -> str:
    """The repair of the dataset in ``data``: by its id when it lies under the default root,
    else by its folder (an id alone would look in the default root, at another dataset)."""
    try:
        default = (resolve_root(None) / dataset_id / "data").resolve() == data.resolve()
    except (OSError, ValueError):
        default = False
    return f"`playground demos repair {dataset_id if default else data.parent}`"


def repair_hint(dataset_id: str, data: Path) -> str:
    return f"{repair_command(dataset_id, data)} sets unreadable or damaged rounds aside and keeps the rest"


class DatasetError(RuntimeError):
    """A dataset that cannot be used; the message starts with the file it is about."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


@dataclasses.dataclass
class DatasetSummary:
    dataset_id: str
    path: Path  # the dataset's data folder (or the stray file)
    error: str | None = None  # "<file>: <reason>" when it failed to load
    error_path: Path | None = None
    error_reason: str = ""
    arena: str = ""
    player: str = ""
    episodes: int = 0
    steps: int = 0
    seconds: float = 0.0
    opponents: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    episode_meta: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    info: dict[str, Any] = dataclasses.field(default_factory=dict)
    # a dataset refused because some rounds cannot be read: the others, by episode number, for
    # `demos list` / `show` to name (nothing trains on it until it is repaired)
    readable: dict[int, dict[str, Any]] = dataclasses.field(default_factory=dict)
    unreadable: list[int] = dataclasses.field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.error is None

    def as_dict(self) -> dict[str, Any]:
        d = {
            "dataset_id": self.dataset_id,
            "path": str(self.path),
            "error": self.error,
            "arena": self.arena,
            "player": self.player,
            "episodes": self.episodes,
            "steps": self.steps,
            "minutes": self.seconds / 60.0,
            "opponents": self.opponents,
            # rounds "bot drives me" drove any part of (the bot's own decisions train nothing by default)
            "bot_drove": sum(1 for m in self.episode_meta if m.get("assisted_steps", 0) or (m.get("extra") or {}).get("assist")),
        }
        return d


@dataclasses.dataclass(frozen=True)
class Demonstration:
    """One recorded round. ``infos`` rows pair with ``observations`` (Minari's convention);
    ``step_infos`` are the rows that describe each action (``infos[k][1:]``)."""

    dataset_id: str
    episode_id: int
    observations: np.ndarray  # (N+1, F)
    actions: np.ndarray  # (N, C) clean controller values
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    infos: dict[str, np.ndarray]
    metadata: dict[str, Any]

    @property
    def step_infos(self) -> dict[str, np.ndarray]:
        return {k: v[1:] for k, v in self.infos.items()}

    def __len__(self) -> int:
        return len(self.actions)


# --------------------------------------------------------------------------- reading
def _decode_attrs(attrs) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in attrs.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    # "extra/teacher" -> {"extra": {"teacher": ...}}, as Minari's get_episode_metadata does
    for key in [k for k in out if "/" in k]:
        head, tail = key.split("/", 1)
        out.setdefault(head, {})[tail] = out.pop(key)
    try:
        out["tags"] = json.loads(out.get("tags", "[]"))
    except (TypeError, ValueError):
        out["tags"] = []
    return out


def _episode_meta(f: h5py.File, i: int, data: Path, h5: Path, dataset_id: str) -> dict[str, Any]:
    """Round ``i``'s attributes, read through ``main_data.hdf5``'s link; DatasetError naming
    its file if it cannot be read."""
    name = f"episode_{i}"
    link = f.get(name, getlink=True)
    where = data / link.filename if isinstance(link, h5py.ExternalLink) else h5
    try:
        g = f[name]
        m = _decode_attrs(g.attrs)
    except Exception as exc:
        raise DatasetError(where, f"{name} cannot be read ({exc}); {repair_hint(dataset_id, data)}") from None
    for key in ("observations", "actions", "rewards"):
        if key not in g:
            raise DatasetError(where, f"{name} has no {key!r}; {repair_hint(dataset_id, data)}")
    for key in ("total_steps", "duration_s"):  # summed for every listing
        try:
            float(m.get(key, 0))
        except (TypeError, ValueError):
            raise DatasetError(where, f"{name}'s {key} is {m.get(key)!r}, not a number "
                                      "(the file was edited or damaged)") from None
    return m


def _check(data: Path, dataset_id: str) -> DatasetSummary:
    """Load one dataset's metadata and episode attributes; never raises."""
    s = DatasetSummary(dataset_id, data)
    h5 = data / MAIN_DATA
    meta_file = data / METADATA
    try:
        def rebuild() -> str:  # (only on these errors: a healthy dataset's folder is not listed)
            if any((data / EPISODES_DIR).glob("episode_*.hdf5")):
                return f"; its round files are still there, and {repair_command(dataset_id, data)} writes it anew from them"
            return ""

        if not meta_file.exists():
            hint = rebuild()
            raise DatasetError(meta_file, f"missing{hint}" if hint else "missing (not a Minari dataset)")
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, ValueError) as exc:
            raise DatasetError(meta_file, f"unreadable ({exc}){rebuild()}") from None
        if meta.get("data_format") != "hdf5":
            raise DatasetError(meta_file, f"data format {meta.get('data_format')!r}, expected 'hdf5'")
        info = meta.get(NAMESPACE)
        if not isinstance(info, dict) or "arena" not in info:
            raise DatasetError(meta_file, "not an Arena Playground dataset (no 'playground' metadata)")
        for key in ("feature_names", "controls"):  # what every reader checks the arena against
            value = info.get(key)
            if not (isinstance(value, list) and all(isinstance(v, str) for v in value)):
                raise DatasetError(meta_file, f"its playground.{key} is {str(value)[:40]!r}, not a list of names "
                                              "(the file was edited or damaged; restore it from a copy)")
        s.info, s.arena, s.player = info, str(info["arena"]), ""
        try:
            total = int(meta.get("total_episodes", -1))
        except (TypeError, ValueError):
            raise DatasetError(meta_file, f"total_episodes is {meta.get('total_episodes')!r}, not a number") from None
        if not h5.exists():
            raise DatasetError(h5, f"missing{rebuild()}")
        try:
            with h5py.File(h5, "r") as f:
                groups = [k for k in f.keys() if k.startswith("episode_")]
                if len(groups) < total:
                    raise DatasetError(h5, f"holds {len(groups)} episodes but metadata.json counts {total}; "
                                           + repair_hint(dataset_id, data))
                first_error: DatasetError | None = None  # the first unreadable round names the file
                for i in range(total):
                    try:
                        s.readable[i] = _episode_meta(f, i, data, h5, dataset_id)
                    except Exception as exc:  # noqa: BLE001 - any damage to one round is that round's
                        if not isinstance(exc, DatasetError):
                            exc = DatasetError(h5, f"episode_{i} cannot be read ({exc}); {repair_hint(dataset_id, data)}")
                        s.unreadable.append(i)
                        first_error = first_error or exc
                if first_error is not None:
                    more = len(s.unreadable) - 1
                    raise DatasetError(first_error.path, first_error.reason + (
                        f" (and {more} more of its {total} rounds cannot be read)" if more else ""))
                s.episode_meta = list(s.readable.values())
                s.readable = {}
        except DatasetError:
            raise
        except Exception as exc:  # truncated or foreign file: h5py's reason is the useful part
            raise DatasetError(h5, f"cannot read HDF5 ({exc}); {repair_hint(dataset_id, data)}") from None
        try:
            from minari import MinariDataset

            MinariDataset(data)
        except Exception as exc:
            raise DatasetError(data, f"Minari cannot load it ({type(exc).__name__}: {exc})") from None
    except DatasetError as exc:
        s.error, s.error_path, s.error_reason = str(exc), exc.path, exc.reason
        s.episode_meta = []
        if not s.unreadable:  # (only a dataset refused for its unreadable rounds lists the others)
            s.readable = {}
        return s
    s.episodes, s.steps, s.seconds, s.player, s.opponents = round_totals(s.episode_meta)
    return s


def round_totals(metas: Iterable[dict[str, Any]]) -> tuple[int, int, float, str, dict[str, dict[str, float]]]:
    """(rounds, decisions, seconds, player, per-opponent rounds, minutes and W / D / L) of
    rounds' attributes: a dataset's, or the readable rounds of a damaged one."""
    metas = list(metas)
    player = next((str(m["player"]) for m in metas if m.get("player")), "")
    steps = sum(int(m.get("total_steps", 0)) for m in metas)
    seconds = sum(float(m.get("duration_s", 0.0)) for m in metas)
    return len(metas), steps, seconds, player, _opponent_breakdown(metas)


def _opponent_breakdown(metas: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for m in metas:
        o = out.setdefault(str(m.get("opponent", "?")), {"episodes": 0, "minutes": 0.0, "win": 0, "loss": 0, "draw": 0})
        o["episodes"] += 1
        o["minutes"] += float(m.get("duration_s", 0.0)) / 60.0
        outcome = m.get("outcome")
        if outcome in ("win", "loss", "draw"):
            o[outcome] += 1
    return out


def scan(root: Path | str | None = None) -> list[DatasetSummary]:
    """Every dataset under the root, loaded or with the reason it failed; stray HDF5 files too."""
    base = resolve_root(root)
    out: list[DatasetSummary] = []
    if not base.is_dir():
        return out

    seen: set[Path] = set()  # real folders walked: a link back up the tree is walked once

    def walk(d: Path) -> None:
        try:
            real = d.resolve()
            if real in seen:
                return
            seen.add(real)
            if (d / "data").is_dir():
                out.append(_check(d / "data", d.relative_to(base).as_posix()))
                return
            children = sorted(d.iterdir())
        except OSError:  # a folder we may not read (or that vanished): nothing of ours is in it
            return
        for child in children:
            if child.name.startswith("."):
                continue
            try:
                is_dir = child.is_dir()
            except OSError:
                continue
            if is_dir:
                walk(child)
            elif child.suffix in (".hdf5", ".h5"):
                reason = f"not inside a dataset folder (<id>/data/{MAIN_DATA}); not loaded"
                out.append(
                    DatasetSummary(child.relative_to(base).as_posix(), child, f"{child}: {reason}", child, reason)
                )

    walk(base)
    return out


ROOT_HINT = "if `serve --demos-root DIR` recorded it elsewhere, --demos-root DIR picks that folder"
MISSING_ROOT_HINT = "give --demos-root with the folder `serve --demos-root` recorded into"


def _ids_under(base: Path) -> list[str]:
    """The dataset ids under a root (``<namespace>/<arena>/<name>``), cheaply: no file is opened."""
    try:
        return sorted(d.parent.relative_to(base).as_posix() for d in base.glob("*/*/*/data") if d.is_dir())
    except OSError:
        return []


def _listing(ids: list[str], item: str = "", limit: int = 4) -> str:
    """A few ids, those of the item's arena first (``playground/soccer/...``), then how many more."""
    prefix = item.rsplit("/", 1)[0] + "/" if "/" in item else None
    ids = sorted(ids, key=lambda i: not (prefix and i.startswith(prefix)))
    more = f" and {len(ids) - limit} more" if len(ids) > limit else ""
    return ", ".join(ids[:limit]) + more


def _near_id(item: str, known: list[str]) -> str:
    """``did you mean`` for a near id whose own name is near too: ``playground/soccer/bob-v0`` is
    not a typo of ``playground/soccer/alice-v0`` although the two ids share most letters."""
    for cand in difflib.get_close_matches(item, known, n=3):
        if difflib.SequenceMatcher(None, item.rsplit("/", 1)[-1], cand.rsplit("/", 1)[-1]).ratio() >= 0.6:
            return did_you_mean(cand, [cand])
    return ""


def _not_found(item: str | Path, p: Path, base: Path, root: Path | str | None) -> DatasetError:
    """Why ``item`` names no dataset, and how to name one: an existing folder that holds none, a
    datasets root that does not exist or is empty, or an id the root lacks (with what it holds)."""
    if p.is_dir():  # a folder, just not a dataset's
        ids = _ids_under(p)
        if ids:
            return DatasetError(p, f"a datasets root, not one dataset: give an id under it with --demos-root {p} "
                                   f"(it holds {_listing(ids)})")
        inner = sorted(d.parent for pattern in ("*/data", "*/*/data") for d in p.glob(pattern) if d.is_dir())
        if inner:
            more = f" and {len(inner) - 3} more" if len(inner) > 3 else ""
            return DatasetError(p, f"a folder of datasets, not one dataset: give one of {', '.join(map(str, inner[:3]))}{more}")
        return DatasetError(p, f"holds no dataset (a recorded dataset is a folder with data/{METADATA} in it)")
    text = str(item)
    if isinstance(item, Path) or p.is_absolute() or text.startswith((".", "~")) or p.suffix in (".hdf5", ".h5"):
        # a path, not an id: say so, with a near dataset folder beside it
        parent = p.parent
        try:
            siblings = [str(c) for c in parent.iterdir() if (c / "data").is_dir()] if parent.is_dir() else []
        except OSError:
            siblings = []
        near = did_you_mean(str(p), siblings)
        return DatasetError(p, f"no such dataset: no such file or folder{near}" if parent.is_dir()
                               else f"no such dataset: the folder {parent} does not exist")
    default = resolve_root(None)
    try:
        given = root is not None and base.resolve() != default.resolve()
    except (OSError, RuntimeError):
        given = root is not None
    elsewhere = ""  # the id where it is: the default root when another was given, or a folder above the root
    if given and (default / text / "data").is_dir():
        elsewhere = f"; {text} is under the default root {default} (leave out --demos-root)"
    else:
        above = next((a for a in list(base.parents)[:3] if (a / text / "data").is_dir()), None)
        if above is not None:
            elsewhere = f"; {text} is under {above} (give --demos-root {above})"
    if not base.exists():
        which = "the datasets root" if given else "the default datasets root"
        return DatasetError(p, f"no such dataset: {which} {base} does not exist" + (
            elsewhere or f" ({MISSING_ROOT_HINT})"))
    if not base.is_dir():
        return DatasetError(p, f"no such dataset: the datasets root {base} is a file, not a folder ({MISSING_ROOT_HINT})")
    known = _ids_under(base)
    if not known:
        return DatasetError(p, f"no such dataset: the datasets root {base} holds no datasets" + (elsewhere or f"; {ROOT_HINT}"))
    near = _near_id(text, known)
    return DatasetError(p, f"no such dataset (looked for an id under {base}, which holds {_listing(known, text)})"
                           + (elsewhere or near or f"; {ROOT_HINT}"))


def resolve(item: str | Path, root: Path | str | None = None) -> tuple[str, Path]:
    """A dataset id under the root, a dataset folder, its data folder or its HDF5 file ->
    (dataset id, data folder). Raises DatasetError when nothing is there."""
    base = resolve_root(root)
    if isinstance(item, str) and (base / item / "data").is_dir():
        return item, base / item / "data"
    p = Path(item).expanduser()
    if p.is_file():
        if not (p.parent / METADATA).exists():
            raise DatasetError(p, f"not a Minari dataset (no {METADATA} beside it)")
        data = p.parent
    elif (p / "data").is_dir():
        data = p / "data"
    elif (p / METADATA).exists():
        data = p
    else:
        raise _not_found(item, p, base, root)
    try:
        dataset_id = json.loads((data / METADATA).read_text()).get("dataset_id") or data.parent.name
    except (OSError, ValueError):
        dataset_id = data.parent.name
    return str(dataset_id), data


def summary(dataset_id: str, root: Path | str | None = None) -> DatasetSummary:
    """One dataset's summary; raises DatasetError if it cannot be loaded."""
    s = checked(dataset_id, root)
    if s.error:
        raise DatasetError(s.error_path or s.path, s.error_reason)
    return s


def checked(dataset_id: str, root: Path | str | None = None) -> DatasetSummary:
    """One dataset's summary, its ``error`` set rather than raised (an unknown id still raises):
    for the listings, which show what a damaged dataset still holds."""
    did, data = resolve(dataset_id, root)
    return _check(data, did)


class _Misfit(Exception):
    """A round that reads back whole but does not fit its dataset (``round_arrays_problem``)."""


def load_demonstrations(
    paths_or_ids: Iterable[str | Path] | str | Path, arena: str, root: Path | str | None = None,
    purpose: str = "to train for",
) -> list[Demonstration]:
    """All episodes of the given datasets, checked against ``arena`` (name, features, controls).

    Raises DatasetError naming the file for a dataset that is unreadable, foreign, or of another
    arena; nothing is returned in that case, so a trainer never mixes in bad data silently.
    """
    from minari import MinariDataset

    arena_cls = arena_class(arena)
    items = [paths_or_ids] if isinstance(paths_or_ids, (str, Path)) else list(paths_or_ids)
    out: list[Demonstration] = []
    for item in items:
        if str(item).lower().endswith(".csv"):
            raise DatasetError(Path(item), "is a csv; training reads Minari datasets and npz files (export the "
                                           "dataset with `playground demos export ID --format npz`)")
        if str(item).lower().endswith(".npz"):  # what `demos export --format npz` wrote (perhaps filtered since)
            from playground.demos_npz import read_npz_export

            out.extend(read_npz_export(item, arena_cls, purpose))
            continue
        did, data = resolve(item, root)
        s = _check(data, did)
        if s.error:
            raise DatasetError(s.error_path or data, s.error_reason)
        problem = compatibility_problem(s.info, arena_cls)
        if problem:
            raise DatasetError(data / MAIN_DATA, f"{problem}; it cannot be used {purpose} {arena}")
        first = len(out)  # the episode that fails is the one after those read
        try:
            ds = MinariDataset(data)
            for ep, meta in zip(ds.iterate_episodes(), s.episode_meta):
                out.append(
                    Demonstration(
                        did, int(ep.id), np.asarray(ep.observations), np.asarray(ep.actions),
                        np.asarray(ep.rewards), np.asarray(ep.terminations), np.asarray(ep.truncations),
                        {k: np.asarray(v) for k, v in (ep.infos or {}).items()}, meta,
                    )
                )
                misfit = round_arrays_problem(out[-1].observations, out[-1].actions, s.info)
                if misfit is not None:
                    raise _Misfit(f"episode {out[-1].episode_id}: {misfit}")
        except _Misfit as exc:
            raise DatasetError(data / MAIN_DATA, f"{exc}; {repair_hint(did, data)}") from None
        except Exception as exc:
            raise DatasetError(data / MAIN_DATA, f"episode {len(out) - first} cannot be read ({exc}); "
                               f"{repair_hint(did, data)}") from None
    return out


# --------------------------------------------------------------------------- export / delete
def export(dataset_id: str, fmt: str, out: Path | str, root: Path | str | None = None,
           force: bool = False) -> tuple[Path, int]:
    """Write the dataset as ``npz`` (flat arrays, one row per decision) or ``csv``; return
    (path, rows). An existing file is replaced only with ``force``, and never one that is not a
    regular file (a device, a link's target is not written through)."""
    if fmt not in ("npz", "csv"):
        raise ValueError(f"unknown export format {fmt!r}; use npz or csv")
    out = Path(out)
    path = out if fmt == "csv" or out.suffix == ".npz" else out.with_name(out.name + ".npz")
    if out.is_dir() or path.is_dir():
        raise DatasetError(out if out.is_dir() else path, "is a folder; give --out a file name")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise DatasetError(path, "is not a regular file (a link or a device); give --out a new file name")
    if path.exists() and not force:
        raise DatasetError(path, "already exists; give --force to replace it, or another --out")
    s = summary(dataset_id, root)
    demos = load_demonstrations([s.path.parent], s.arena)
    info = s.info
    if not demos:
        raise DatasetError(s.path, "has no episodes to export")
    from playground.output_paths import writable_folder

    writable_folder(path.parent, f"--out {out}")  # (made only now: a refused export leaves no folder behind)
    ep_index = np.concatenate([np.full(len(d), i, np.int32) for i, d in enumerate(demos)])
    # the columns every episode has (a dataset may mix rounds recorded before a column was added)
    step_infos = {k: np.concatenate([d.step_infos[k] for d in demos]) for k in demos[0].infos
                  if all(k in d.infos for d in demos)}
    obs = np.concatenate([d.observations[:-1] for d in demos])
    next_obs = np.concatenate([d.observations[1:] for d in demos])
    actions = np.concatenate([d.actions for d in demos])
    rewards = np.concatenate([d.rewards for d in demos])
    terms = np.concatenate([d.terminations for d in demos])
    truncs = np.concatenate([d.truncations for d in demos])

    def _write_npz(f) -> None:
        np.savez_compressed(
            f,
            observations=obs, next_observations=next_obs, actions=actions, rewards=rewards,
            terminations=terms, truncations=truncs, episode=ep_index,
            **{f"info_{k}": v for k, v in step_infos.items()},
            feature_names=np.array(info["feature_names"]), control_names=np.array(info["controls"]),
            action_names=np.array(info["action_names"]), event_kinds=np.array(info["event_kinds"]),
            episode_id=np.array([d.episode_id for d in demos]),
            episode_seat=np.array([d.metadata.get("seat", -1) for d in demos]),
            episode_seed=np.array([d.metadata.get("seed", -1) for d in demos]),
            episode_opponent=np.array([str(d.metadata.get("opponent", "")) for d in demos]),
            episode_outcome=np.array([str(d.metadata.get("outcome", "")) for d in demos]),
            episode_tags=np.array([json.dumps(d.metadata.get("tags", [])) for d in demos]),
            dataset_id=np.array(s.dataset_id),
        )

    def _write_csv(f) -> None:
        kinds = list(info.get("event_kinds", EVENT_KINDS))
        # rounds recorded before these columns existed lack them: then so does the file
        assisted = step_infos.get("assisted")
        dart = step_infos.get("dart_noise")
        header = (
            ["episode", "seat", "opponent", "step", "time"] + list(info["feature_names"])
            + list(info["controls"])
            + ["action_index", "reward", "terminated", "truncated", "takeover", "input_latency_ms", "cut"]
            + ["assisted"] * (assisted is not None)
            + [f"dart_noise_{c}" for c in info["controls"] if dart is not None]  # executed minus recorded
            + [f"{row}_{k}" for row in EVENT_ROWS[:2] for k in kinds]
        )
        w = csv.writer(f)
        w.writerow(header)
        for i in range(len(actions)):
            d = demos[ep_index[i]]
            ev = step_infos["events"][i]
            w.writerow(
                [d.episode_id, d.metadata.get("seat", ""), d.metadata.get("opponent", ""),
                 int(step_infos["step"][i]), f"{step_infos['time'][i]:.4f}"]
                + [f"{v:.6g}" for v in obs[i]] + [f"{v:.6g}" for v in actions[i]]
                + [int(step_infos["action_index"][i]), f"{rewards[i]:g}", int(terms[i]), int(truncs[i]),
                   int(step_infos["takeover"][i]), f"{step_infos['input_latency_ms'][i]:g}", int(step_infos["cut"][i])]
                + ([int(assisted[i])] if assisted is not None else [])
                + ([f"{v:.6g}" for v in dart[i]] if dart is not None else [])
                + [int(x) for x in ev[:2].ravel()]
            )

    # into a temporary file beside the output, renamed at the end: a failure leaves nothing half-written
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "npz":
            with open(tmp, "wb") as f:
                _write_npz(f)
        else:
            with open(tmp, "w", newline="") as f:
                _write_csv(f)
        os.replace(tmp, path)
    except OSError as exc:
        raise DatasetError(path, f"cannot write the export ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():  # only after a failure: a good write renamed it
            tmp.unlink()
    return path, len(actions)


def _is_dataset(folder: Path) -> bool:
    return (folder / "data" / METADATA).is_file() or (folder / "data" / MAIN_DATA).is_file()


def delete(dataset_id: str, root: Path | str | None = None) -> Path:
    """Remove a dataset folder (broken ones too); return the folder removed. Only a dataset
    folder inside the root: an absolute path or ``..`` in the id could name any file."""
    base = resolve_root(root).resolve()
    folder = (base / dataset_id).resolve()
    if folder == base or not folder.is_relative_to(base):
        raise DatasetError(folder, f"not inside the datasets root {base}; give a dataset id (see `playground demos list`)")
    if not folder.exists():
        raise DatasetError(folder, "no such dataset")
    if not _is_dataset(folder):
        owner = next((d for d in folder.parents if d.is_relative_to(base) and d != base and _is_dataset(d)), None)
        where = f"inside dataset {owner.relative_to(base).as_posix()}; " if owner else "not a dataset folder; "
        raise DatasetError(folder, where + "give the dataset id (see `playground demos list`)")
    with file_lock(lock_path(folder)):
        shutil.rmtree(folder)
    lock_path(folder).unlink(missing_ok=True)
    return folder


# --------------------------------------------------------------------------- scripted demonstrator
@dataclasses.dataclass(frozen=True)
class GenerateResult:
    dataset_id: str
    path: Path
    rounds: int
    steps: int
    seconds: float  # game seconds recorded
    wall_seconds: float
    wins: int
    losses: int
    draws: int
    first_seed: int = 0  # round i played arena seed first_seed + i
    rounds_before: int = 0  # rounds the dataset held already (the new ones were appended to them)
    stopped_at_copy: int | None = None  # the seed whose round the dataset already held, where it stopped early
    time_limit: float = 0.0  # the new rounds' time limit (s)
    other_time_limits: tuple[float, ...] = ()  # time limits (s) of held rounds other than the new ones'


def _same_play(meta: dict, teacher: str, opponent: str, dart: float, dart_switch: float,
               time_limit: float, version: int) -> bool:
    """A held round a scripted teacher would play again bit for bit at its seed: seated by that
    seed, with this teacher, opponent, noise, time limit and arena version. A round that does
    not record its time limit (one generated before it was kept) is never taken for a copy."""
    extra = meta.get("extra") or {}
    return (isinstance(meta.get("seed"), (int, np.integer)) and meta.get("seat") == int(meta["seed"]) % 2
            and extra.get("teacher") == teacher and meta.get("opponent") == opponent
            and float(meta.get("dart_level") or 0.0) == float(dart) and float(extra.get("dart_switch") or 0.0) == float(dart_switch)
            and extra.get("time_limit_s") is not None and float(extra["time_limit_s"]) == float(time_limit)
            and meta.get("arena_version") == version)


# a random spell's rows are held this long: a fresh row every decision (30 a second) only
# dithers the car in place, which reaches no unusual state to recover from
RANDOM_HOLD_SECONDS = 0.5
NOISE_STREAM = 1  # (the second word of each round's noise seed: apart from the policies' seeds)


def generate(
    arena: str,
    teacher: str,
    opponent: str,
    minutes: float,
    *,
    root: Path | str | None = None,
    player: str | None = None,
    dart: float = 0.0,
    dart_switch: float = 0.0,
    seed: int | None = None,
    time_limit: float | None = None,
    progress: bool | None = None,
) -> GenerateResult:
    """Play ``teacher`` against ``opponent`` headless until ``minutes`` of game time are
    recorded (whole rounds), the teacher in seat ``round seed % 2``; record through ``Recorder``.

    With ``dart`` > 0 the teacher's controls are perturbed by ``dart_perturb`` before they
    are executed, and the clean controls are recorded. With ``dart_switch`` > 0 (seed 002_'s
    variant) control swaps every ``dart_switch`` seconds between the teacher and random
    action-table rows, each held for ``RANDOM_HOLD_SECONDS``, starting with the teacher: the
    random spells put it in unusual states,
    and its recoveries after them are the examples; the teacher's clean controls are recorded
    throughout (what it would have done), and the executed ones in the replay log. Round ``i`` uses arena seed ``seed + i``,
    and its noise follows from that seed alone (a round can be generated again by itself);
    ``seed`` None starts after the highest seed the dataset already holds, so a second run into
    the same dataset records new rounds, not copies of the first run's.
    """
    from tqdm import tqdm

    from agents.specs import make_policy

    if not minutes > 0:
        raise ValueError(f"minutes must be positive, got {minutes}")
    if not dart_switch >= 0:
        raise ValueError(f"dart_switch must be 0 (off) or a positive number of seconds, got {dart_switch}")
    t_pol = make_policy(teacher, arena)
    o_pol = make_policy(opponent, arena)
    # scripted data can be regenerated: no fsync per round (a kill still loses at most one)
    rec = Recorder(root, arena, player or f"script-{teacher}", input_device="script", dart_level=dart, durable=False)
    with sole_generator(rec.path):  # (two runs at once would both start after the seeds held: copies)
        try:
            held = rec.summary()
        except DatasetError as exc:
            if seed is None:  # its seeds are unknown: counting from 0 would record copies of rounds it holds
                raise DatasetError(exc.path, f"{exc.reason.split('; `playground demos repair', 1)[0]}; its rounds' seeds "
                                   f"cannot be read, so new rounds could copy old ones: run `playground demos repair "
                                   f"{rec.dataset_id}` first (it keeps every readable round), or give --seed for where "
                                   f"the new rounds start") from None
            held = None  # (the seed was given: the new rounds still go in)
        before = list(held.episode_meta) if held is not None else []
        seeds = [int(m["seed"]) for m in before if isinstance(m.get("seed"), (int, np.integer))]
        a = arena_class(arena)(time_limit=time_limit)

        # seed -> the held episode a round on that seed would repeat exactly
        copies = {int(m["seed"]): m.get("id", k) for k, m in reversed(list(enumerate(before)))
                  if _same_play(m, t_pol.spec, o_pol.spec, dart, dart_switch, a.time_limit, a.version)}
        if seed is None:
            seed = max(seeds, default=-1) + 1
        elif (held_ep := copies.get(seed)) is not None:  # a rerun with the same --seed: every round would be a copy
            raise DatasetError(rec.path, f"seed {seed} is already recorded with this teacher, opponent, noise and time "
                               f"limit (episode {held_ep}), so its round would be a copy: leave --seed out to start after "
                               f"the highest seed held ({max(seeds)}), or give --player NAME for a dataset of its own")
        target = minutes * 60.0
        done_s = 0.0
        rounds = steps = wins = losses = draws = 0
        stopped_at = None
        start = time.perf_counter()
        bar = tqdm(total=round(target), unit="s", desc=f"{arena} {teacher} vs {opponent}", disable=progress is False if progress is not None else None, leave=False)
        try:
            while done_s < target:
                round_seed = seed + rounds
                if round_seed in copies:  # the rounds from here on are held already
                    stopped_at = round_seed
                    break
                seat = round_seed % 2  # (by the seed, not the run's count: short runs appended in turn use both seats)
                a.reset(round_seed)
                ss = np.random.SeedSequence(round_seed)
                s_t, s_o = (int(x.generate_state(1)[0]) for x in ss.spawn(2))
                rng = np.random.default_rng([round_seed, NOISE_STREAM])  # this round's DART noise and random spells
                held_row, held_until, held_spell = None, -1, -1
                t_pol.reset(s_t)
                o_pol.reset(s_o)
                rec.begin_round(seed=round_seed, seat=seat, opponent=o_pol.spec, teacher=t_pol.spec, time_limit=a.time_limit,
                                time_limit_s=float(a.time_limit),  # (in the metadata too: a rerun's copies are told by it)
                                **({"dart_switch": float(dart_switch)} if dart_switch else {}))
                while not a.done:
                    tick = time.perf_counter()
                    obs = a.observe(seat)
                    clean = np.asarray(t_pol.act(obs), np.float32)
                    executed = dart_perturb(clean, dart, rng, a.controller) if dart > 0 else clean
                    spell = int(a.step_count * PHYSICS_DT / dart_switch) if dart_switch else 0
                    if spell % 2 == 1:  # a random spell
                        if a.step_count >= held_until or spell != held_spell:  # (each spell draws its own first row)
                            held_spell = spell
                            held_row = a.actions.table[int(rng.integers(len(a.actions.table)))]
                            held_until = a.step_count + round(RANDOM_HOLD_SECONDS / PHYSICS_DT)
                        executed = held_row
                    theirs = np.asarray(o_pol.act(a.observe(1 - seat)), np.float32)
                    c0, c1 = (executed, theirs) if seat == 0 else (theirs, executed)
                    events = []
                    c0, c1 = a.controller.validate(c0), a.controller.validate(c1)
                    for _ in range(DECISION_INTERVAL):
                        rec.log_step(c0, c1)  # replay log: executed controls of both seats
                        events.extend(a.step_trusted(c0, c1))
                        if a.done:
                            break
                    rec.record(  # every end terminates, a draw on time too (time_left is observed)
                        obs, clean, reward=outcome_reward(a, seat), terminated=a.done, truncated=False,
                        info={"events": events, "step": a.step_count, "executed": executed,
                              "frame_time": time.perf_counter() - tick},
                    )
                saved = rec.end_round(a.observe(seat), winner=a.winner, end_cause=a.end_cause, score=a.score())
                rounds += 1
                if saved is not None:
                    steps += saved.steps
                    done_s += saved.seconds
                    bar.update(min(round(target), round(done_s)) - bar.n)
                if a.winner is None:
                    draws += 1
                elif a.winner == seat:
                    wins += 1
                else:
                    losses += 1
        finally:
            bar.close()
        return GenerateResult(rec.dataset_id, rec.path, rounds, steps, done_s, time.perf_counter() - start, wins, losses, draws,
                              first_seed=seed, rounds_before=len(before), stopped_at_copy=stopped_at, time_limit=a.time_limit,
                          other_time_limits=tuple(sorted({float(t) for m in before if (t := (m.get("extra") or {})
                                                          .get("time_limit_s")) is not None} - {float(a.time_limit)})))
