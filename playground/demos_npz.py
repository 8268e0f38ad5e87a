"""Reading back what ``playground demos export --format npz`` writes, as recorded rounds.

The npz holds flat arrays, one row per decision, and an ``episode`` column; a researcher can
filter or relabel it with numpy and train on the result (``train ARENA bc --demos FILE.npz``).
It is read with ``allow_pickle=False``: a file that needs pickle is refused, not run.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from envs.arena import Arena
from playground.demos import DatasetError, Demonstration

REQUIRED = ("observations", "next_observations", "actions", "episode", "feature_names", "control_names")


def _column(data, name: str, path: Path, rows: int | None = None) -> np.ndarray:
    v = np.asarray(data[name])
    if rows is not None and len(v) != rows:
        raise DatasetError(path, f"column {name!r} has {len(v)} rows, the actions {rows}; the file was cut or edited "
                                 "unevenly (every per-decision column needs the same rows)")
    return v


def _episode_slots(arrays: dict, episodes: np.ndarray, path: Path):
    """Which entry of the per-episode columns (``episode_id``, ``episode_seat``...) belongs to
    the k-th episode left in the file, whose ``episode`` value is e: the k-th entry when those
    columns were filtered along with the rows (one entry per episode left), entry e when they
    were left whole (export numbers episodes 0, 1, ...). Anything else is refused: matched up
    wrongly, the rounds would train with another round's seat and outcome."""
    lengths = {len(v) for k, v in arrays.items() if k.startswith("episode_") and np.ndim(v)}
    if not lengths:
        return lambda k, e: k
    if len(lengths) > 1:
        raise DatasetError(path, f"the per-episode columns (episode_*) have different lengths {sorted(lengths)}; "
                                 "filter them all alike")
    (size,) = lengths
    if size == len(episodes):
        return lambda k, e: k
    if np.array_equal(episodes, np.arange(len(episodes))):  # the first episodes kept, or all renumbered?
        raise DatasetError(path, f"its {len(episodes)} episodes are numbered 0..{len(episodes) - 1} but the "
                                 f"per-episode columns (episode_*) have {size} entries, so which entry is whose is "
                                 "unclear; filter the episode_* columns alike (one entry per episode kept)")
    if 0 <= episodes.min() and episodes.max() < size:
        return lambda k, e: e
    raise DatasetError(path, f"the per-episode columns (episode_*) have {size} entries for {len(episodes)} episodes "
                             f"numbered {int(episodes.min())}..{int(episodes.max())}; keep them whole, or keep one entry "
                             "per episode left, in the rows' order")


def read_npz_export(path: str | Path, arena_cls: type[Arena], purpose: str = "to train for") -> list[Demonstration]:
    """The rounds of an exported npz, checked against ``arena_cls`` (features and controls).
    Raises DatasetError naming the file and what is wrong."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise DatasetError(path, "no such npz file")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in REQUIRED if k not in data.files]
            if missing:
                raise DatasetError(path, f"lacks {', '.join(missing)}: not what `playground demos export --format npz` writes")
            arrays = {k: np.asarray(data[k]) for k in data.files}
    except DatasetError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise DatasetError(path, f"is not a readable npz ({exc}); export it again with `playground demos export`") from None
    features = [str(n) for n in arrays["feature_names"]]
    controls = [str(n) for n in arrays["control_names"]]
    if features != list(arena_cls.features.names):
        # the dataset id (playground/ARENA/NAME-v0) says which arena it was recorded in
        parts = str(arrays["dataset_id"]).split("/") if "dataset_id" in arrays else []
        recorded = f" (recorded in {parts[1]})" if len(parts) == 3 and parts[1] != arena_cls.name else ""
        raise DatasetError(path, f"observation features differ from {arena_cls.name} v{arena_cls.version}'s{recorded}; "
                                 f"it cannot be used {purpose} {arena_cls.name}")
    if controls != list(arena_cls.controller.names):
        raise DatasetError(path, f"controls {controls} differ from {list(arena_cls.controller.names)}; "
                                 f"it cannot be used {purpose} {arena_cls.name}")
    actions = arrays["actions"]
    n = len(actions)
    if n == 0:
        raise DatasetError(path, "holds no rows (every decision filtered out?)")
    obs, next_obs, episode = (_column(arrays, k, path, n) for k in ("observations", "next_observations", "episode"))
    if obs.ndim != 2 or obs.shape[1] != len(features) or actions.ndim != 2 or actions.shape[1] != len(controls):
        raise DatasetError(path, f"observations {obs.shape} / actions {actions.shape} do not have "
                                 f"{len(features)} features / {len(controls)} controls per row")
    # rewards and end flags: zeros where a file dropped them (behavioural cloning needs neither)
    per_step = {k: _column(arrays, k, path, n) if k in arrays else np.zeros(n, np.float32)
                for k in ("rewards", "terminations", "truncations")}
    infos = {k[len("info_"):]: _column(arrays, k, path, n) for k in arrays if k.startswith("info_")}
    if not np.issubdtype(episode.dtype, np.integer):
        raise DatasetError(path, f"column 'episode' holds {episode.dtype} values, not integers (numpy turned it to "
                                 "floats? write it back with .astype(int))")
    if n and np.any(np.diff(episode) < 0):
        raise DatasetError(path, "its rows are not grouped by episode (the 'episode' column goes back); "
                                 "keep each episode's rows together and in order")
    source = f"{path} (npz)"
    episodes = np.unique(episode)
    slot = _episode_slots(arrays, episodes, path)
    ids = arrays.get("episode_id")
    out = []
    for k, e in enumerate(episodes):
        rows = np.flatnonzero(episode == e)
        a, b = int(rows[0]), int(rows[-1]) + 1
        if len(rows) != b - a:
            raise DatasetError(path, f"episode {int(e)}'s rows are not contiguous")
        i = slot(k, int(e))
        meta = {}
        for key in ("seat", "seed", "opponent", "outcome"):
            col = arrays.get(f"episode_{key}")
            if col is not None:
                meta[key] = col[i].item()
        eid = int(ids[i]) if ids is not None else int(e)
        out.append(Demonstration(
            source, eid, np.concatenate([obs[a:b], next_obs[b - 1:b]]), actions[a:b],
            per_step["rewards"][a:b], per_step["terminations"][a:b], per_step["truncations"][a:b],
            # Minari's infos have a row for the reset before the first decision: an empty one here
            {k: np.concatenate([np.zeros_like(v[:1]), v[a:b]]) for k, v in infos.items()},
            meta,
        ))
    return out
