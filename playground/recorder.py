"""Record rounds as Minari datasets (HDF5), one episode per finished round, crash-safe.

One dataset per arena and player, id ``playground/<arena>/<player>-v<N>``, stored under
the datasets root (default ``$XDG_DATA_HOME/arena-playground/datasets``, i.e.
``~/.local/share/arena-playground/datasets``) in Minari's HDF5 layout::

    <root>/playground/tank/alice-v0/data/metadata.json
    <root>/playground/tank/alice-v0/data/main_data.hdf5      episode_<i> -> external link
    <root>/playground/tank/alice-v0/data/episodes/episode_000000.hdf5   (one file per round)

``main_data.hdf5`` holds one HDF5 external link per episode (h5py and Minari follow them
transparently; links are relative, so the dataset folder can be moved or copied whole), and
each episode file's root group is exactly the group Minari's ``HDF5Storage`` would write.
That keeps a commit O(one round) however large the dataset grows, and a finished episode's
file is never written again (except by ``retag``, which replaces it whole).

``MINARI_DATASETS_PATH=<root>`` makes ``minari.load_dataset("playground/tank/alice-v0")``
find it (``load_dataset(id, root)`` below does that for you), and
``recover_environment()`` gives ``playground/Tank-v0`` with ``action_mode="continuous"``
(pass ``opponent=...`` to choose the bot; the arenas register on ``import envs``).

Using it from a match loop (the UI calls exactly this; so does ``demos generate``)::

    rec = Recorder(None, "tank", "alice", input_device="keyboard")
    rec.begin_round(seed=7, seat=0, opponent="heuristic:3", tags=["warmup"], time_limit=arena.time_limit)
    while not arena.done:                      # once per decision (DECISION_INTERVAL steps)
        obs = arena.observe(seat)              # what the pilot saw
        clean = pilot_controls()               # what the pilot asked for: this is recorded
        executed = dart_perturb(clean, 0.2, rng, arena.controller)   # optional DART noise
        events = []
        for _ in range(DECISION_INTERVAL):     # once per physics step: the replay log
            rec.log_step(executed, bot)        # both seats' executed controls, seat order
            events += arena.step(executed, bot)
        rec.record(obs, clean, reward=r, terminated=..., truncated=...,
                   info={"events": events, "step": arena.step_count, "executed": executed,
                         "frame_time": dt, "input_latency_ms": lat, "takeover": False})
        # curation, any time during the round:
        #   rec.discard_last(3.0)   drops the last 3 s of game time from this round
        #   rec.tag("comeback")     adds a tag to this round
    saved = rec.end_round(arena.observe(seat), winner=arena.winner,
                          end_cause=arena.end_cause, score=arena.score())
    # or rec.abort_round() to throw the round away

``end_round`` commits the episode to disk before it returns (``saved.episode_id``,
``saved.path``); a round in progress lives only in memory, so killing the process loses
at most that round. Afterwards ``rec.retag(saved.episode_id, ["keeper"])`` replaces a
committed round's tags, and ``rec.summary()`` gives the numbers for a demonstrations panel
(episodes, minutes, per-opponent breakdown; see ``playground.demos``). ``rec.recording``,
``rec.round_seconds`` and ``rec.dataset_id`` feed a REC indicator.

What an episode holds (``N`` decisions; Minari's convention: ``infos`` rows pair with
``observations`` rows, row 0 belongs to the start, row ``t+1`` describes decision ``t``):

================  ==============  ==========================================================
observations      (N+1, F) f32    the seat's named features (names in dataset metadata)
actions           (N, C) f32      the pilot's clean controller values (before DART noise)
rewards           (N,) f64        sparse outcome: +1 win, -1 loss on the last decision
terminations      (N,) bool       the match ended: decided (kill, ring-out, goals) or drawn on time
                                  (the clock is observed as time_left, as in the Gym env)
truncations       (N,) bool       the round was cut short (left, or cut) before the match ended
infos/action_index (N+1,) i16     nearest action-table row within ``action_tolerance``, -1 if none
infos/events      (N+1, 3, K) i16  event counts per kind (``EVENT_KINDS``); rows: caused by
                                  me, by the rival, by nobody
infos/step        (N+1,) i32      physics step count after the decision
infos/time        (N+1,) f32      game seconds after the decision
infos/frame_time  (N+1,) f32      wall seconds of this decision tick (0 when unknown)
infos/input_latency_ms (N+1,) f32 pilot input latency, NaN when unknown
infos/takeover    (N+1,) bool     a human took over from the bot: corrective label
infos/assisted    (N+1,) bool     "bot drives me" was on at this decision (the bot drove
                                  unless ``takeover``; default: the round's ``extra/assist``
                                  mark); older datasets lack the column (readers then take
                                  the round's mark for all its decisions)
infos/dart_noise  (N+1, C) f32    executed minus clean controls
infos/cut         (N+1,) bool     the step after a ``discard_last`` cut (transition broken)
================  ==============  ==========================================================

Replay log: beside each episode file, ``episodes/episode_<n>.replay.npz`` holds the seed,
seat, time limit and, per physics step, both seats' executed controls (``log_step``; cut
decisions included), so ``playground.replay`` can re-simulate and draw the round. Minari
never reads it. A round whose caller never called ``log_step`` gets no log.

Episode metadata (HDF5 attributes, read with ``dataset.storage.get_episode_metadata``):
arena, arena_version, player, seat, opponent, seed, app_version, input_device, dart_level,
tags (JSON list), outcome (win/loss/draw/unfinished), winner (-1: none), end_cause, score
(own, rival), duration_s, started_at (UTC ISO), discarded_s, takeover_steps, assisted_steps
(decisions a bot drove), and any
``extra/<key>`` given to ``begin_round``. Dataset metadata (``metadata.json``) holds
``playground``: arena, arena_version, player, feature_names, controls, action_names,
event_kinds, event_rows, decision_interval, format.

Crash safety: a commit never modifies a live file in place. It builds the episode file in
memory (HDF5 core driver, written by Minari's own ``_add_episode_to_group``), writes it (its
replay log first) under a temporary name and renames it into ``episodes/``; then writes a new ``main_data.hdf5``
(with one more link) and ``metadata.json`` (counts) into a staging folder and
``os.replace``-s them into place, HDF5 first. A kill at any moment leaves a dataset that
loads: an episode file not yet linked is invisible and overwritten by the next commit; a
kill between the two final renames leaves one more linked episode than ``metadata.json``
counts, so readers see the old count and the next commit adopts the complete extra
episode. The first round creates the dataset in a hidden staging folder renamed into place.
With ``durable=True`` (default) each file is fsynced before it is renamed into place, so a
power cut leaves the old or the new dataset, never a renamed but empty file; under heavy
disk contention those fsyncs dominate the commit time (see the benchmark), and
``durable=False`` keeps only the SIGKILL guarantee.
Commits to one dataset are serialised with a file lock, so two recorders (two browser tabs)
of one player can share a dataset. A failed write (full disk) raises ``RecorderError``
naming the file; the live files are untouched and the round stays in memory, so
``end_round`` may be called again (or ``abort_round``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import errno
import io
import json
import math
import os
import re
import shutil
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import h5py
import numpy as np

from agents.interrupts import deferred_interrupts
import envs  # noqa: F401  (registers the playground/<Arena>-v0 gym ids)
from envs import GYM_IDS
from envs.arena import DECISION_INTERVAL, EVENT_KINDS, PHYSICS_DT, Arena, Event
from envs.controls import Controller
from envs.parallel import action_space_for, observation_space_for
from envs.registry import arena_class
from playground.dataset_files import (
    EPISODES_DIR,
    MAIN_DATA,
    METADATA,
    core_file,
    episode_file,
    file_lock,
    fsync_file,
    lock_path,
    replay_file,
)

NAMESPACE = "playground"
FORMAT = 1  # bump when the episode layout changes
EVENT_ROWS = ("self", "rival", "none")
_EVENT_INDEX = {k: i for i, k in enumerate(EVENT_KINDS)}
_GYM_PASSTHROUGH = {"winner", "end_cause"}  # keys of the gym face's info that we ignore
DEFAULT_ACTION_TOLERANCE = 0.05  # per control: how near a row the clean controls must be to be marked as it
_INFO_KEYS = {"events", "step", "frame_time", "input_latency_ms", "takeover", "assisted", "executed", "dart_noise"}


# rounds this process committed per (arena, player): every tab of that player re-reads its
# Demonstrations counts when it changes, not only the tab that played the round
_saved_rounds: dict[tuple[str, str], int] = {}
_saved_rounds_lock = threading.Lock()


def rounds_saved_here(arena: str, player: str) -> int:
    """How many rounds of ``player`` in ``arena`` any recorder of this process has committed."""
    return _saved_rounds.get((arena, str(player)), 0)


class RecorderError(RuntimeError):
    """Recording or storage failed; the message names the file and the reason."""


# --------------------------------------------------------------------------- where datasets live
def default_root() -> Path:
    """``$XDG_DATA_HOME/arena-playground/datasets`` (``~/.local/share/...`` by default)."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "arena-playground" / "datasets"


def resolve_root(root: Path | str | None) -> Path:
    return default_root() if root is None else Path(root).expanduser()


def sanitize_player(name: str) -> str:
    """A player name as a dataset name: lower case ``[a-z0-9_]`` words joined by ``-``."""
    s = re.sub(r"[^a-z0-9_]+", "-", str(name).strip().lower()).strip("-_")
    s = re.sub(r"-v\d+$", "", s)  # a trailing -v3 would read as a dataset version
    return s[:64] or "anonymous"


def dataset_id_for(arena: str, player: str, version: int = 0) -> str:
    return f"{NAMESPACE}/{arena}/{sanitize_player(player)}-v{int(version)}"


def dataset_path(root: Path | str | None, dataset_id: str) -> Path:
    """The dataset's folder (holding ``data/``) for an id under the root."""
    return resolve_root(root) / dataset_id


def playground_version() -> str:
    try:
        from importlib.metadata import version

        return version("arena-playground")
    except Exception:  # not installed (running from a checkout)
        return "0+unknown"


@contextlib.contextmanager
def minari_root(root: Path | str | None) -> Iterator[Path]:
    """Point ``MINARI_DATASETS_PATH`` at the root for the duration (for ``minari.*`` calls)."""
    path = resolve_root(root)
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield path
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def load_dataset(dataset_id: str, root: Path | str | None = None):
    """``minari.load_dataset`` with the playground's datasets root."""
    import minari

    with minari_root(root):
        return minari.load_dataset(dataset_id)


def arena_info(arena_cls: type[Arena], decision_interval: int = DECISION_INTERVAL) -> dict[str, Any]:
    """What a dataset must agree on with the arena to be used for it."""
    return {
        "arena": arena_cls.name,
        "arena_version": int(arena_cls.version),
        "feature_names": list(arena_cls.features.names),
        "controls": list(arena_cls.controller.names),
        "action_names": list(arena_cls.actions.names),
        "event_kinds": list(EVENT_KINDS),
        "event_rows": list(EVENT_ROWS),
        "decision_interval": int(decision_interval),
        "format": FORMAT,
    }


def new_dataset_storage(data: Path, arena: str, dataset_id: str, player: str, *, input_device: str,
                        app_version: str, decision_interval: int):
    """Minari's storage of a new, empty dataset in ``data``: its ``metadata.json`` says what the
    recorder records (spaces, env spec, our ``playground`` section). ``playground.dataset_repair``
    writes a lost one anew with it."""
    from minari.dataset.minari_storage import MinariStorage

    arena_cls = arena_class(arena)
    spec = gym.spec(GYM_IDS[arena])
    spec = dataclasses.replace(spec, kwargs={**spec.kwargs, "arena": arena, "action_mode": "continuous"})
    storage = MinariStorage.new(data, observation_space_for(arena_cls), action_space_for(arena_cls, "continuous"),
                                env_spec=spec, data_format="hdf5", jpeg_encoding=False)
    storage.update_metadata(
        {
            "dataset_id": dataset_id,
            "minari_version": _minari_version(),
            "author": {player},
            "algorithm_name": "human demonstrations" if input_device != "script" else "scripted demonstrator",
            "description": (
                f"Arena Playground demonstrations: {player} playing {arena}, one episode per round. "
                "Observations are the arena's named features (playground.feature_names); actions are the "
                "pilot's clean controller values (playground.controls)."
            ),
            "requirements": [f"arena-playground>={app_version}"] if "unknown" not in app_version else [],
            NAMESPACE: arena_info(arena_cls, decision_interval),
        }
    )
    return storage


def compatibility_problem(info: dict[str, Any] | None, arena_cls: type[Arena]) -> str | None:
    """Why a dataset's ``playground`` metadata does not fit the arena, or None if it does."""
    if not isinstance(info, dict):
        return "not an Arena Playground dataset (no 'playground' metadata)"
    if info.get("arena") != arena_cls.name:
        return f"dataset of arena {info.get('arena')!r}, not {arena_cls.name!r}"
    if list(info.get("feature_names", [])) != list(arena_cls.features.names):
        return f"observation features differ from {arena_cls.name} v{arena_cls.version}'s (recorded with v{info.get('arena_version')})"
    if list(info.get("controls", [])) != list(arena_cls.controller.names):
        return f"controls {info.get('controls')} differ from {list(arena_cls.controller.names)}"
    if info.get("format") != FORMAT:
        return f"episode format {info.get('format')} is not {FORMAT}"
    return None


# --------------------------------------------------------------------------- DART
def dart_perturb(controls, level: float, rng: np.random.Generator, controller: Controller) -> np.ndarray:
    """Controls with DART noise (Laskey et al. 2017) at ``level``: what gets executed.

    Axes get Gaussian noise of standard deviation ``level`` (the axis range is 2 wide) and are
    clipped to [-1, 1]; each button flips with probability ``level / 4`` (capped at 0.5).
    The clean controls are what a recorder should record. ``level`` 0 returns a copy.
    """
    c = np.array(controls, dtype=np.float32, copy=True)
    if not level > 0:
        return c
    n_axes = len(controller.axes)
    if n_axes:
        c[:n_axes] += rng.normal(0.0, float(level), n_axes).astype(np.float32)
    if len(controller.buttons):
        flip = rng.random(len(controller.buttons)) < min(0.5, float(level) / 4.0)
        c[n_axes:] = np.where(flip, 1.0 - np.round(c[n_axes:]), c[n_axes:])
    return np.clip(c, controller.low, controller.high)


# --------------------------------------------------------------------------- the recorder
@dataclasses.dataclass(frozen=True)
class SavedEpisode:
    """What ``end_round`` committed."""

    dataset_id: str
    episode_id: int
    steps: int  # decisions
    seconds: float  # game seconds kept
    path: Path  # the dataset's main_data.hdf5


class _Columns:
    """Growable per-decision columns (numpy arrays doubled when full): O(1) record, no
    stacking at commit."""

    def __init__(self, dtypes: dict[str, tuple[tuple[int, ...], Any]], capacity: int = 512):
        self.n = 0
        self._dtypes = dtypes
        self.cols = {k: np.zeros((capacity, *shape), dt) for k, (shape, dt) in dtypes.items()}

    def next_row(self) -> int:
        i = self.n
        if i == len(self.cols["actions"]):
            for k, a in self.cols.items():
                grown = np.zeros((2 * len(a), *a.shape[1:]), a.dtype)
                grown[: len(a)] = a
                self.cols[k] = grown
        self.n = i + 1
        return i

    def __getitem__(self, key: str) -> np.ndarray:
        return self.cols[key][: self.n]


class _StepLog:
    """Growable (steps, 2, C) float32 array of the controls both seats executed, one row per
    physics step. ``discard_last`` never shortens it: a cut removes decisions from the
    training data, not from what happened in the match."""

    def __init__(self, n_controls: int, capacity: int = 1024):
        self.n = 0
        self.a = np.zeros((capacity, 2, n_controls), np.float32)

    def append(self, c0, c1) -> None:
        if self.n == len(self.a):
            grown = np.zeros((2 * len(self.a), *self.a.shape[1:]), np.float32)
            grown[: self.n] = self.a
            self.a = grown
        self.a[self.n, 0] = c0
        self.a[self.n, 1] = c1
        self.n += 1

    def array(self) -> np.ndarray:
        return self.a[: self.n]


@dataclasses.dataclass
class _Round:
    seed: int | None
    seat: int
    opponent: str
    tags: list[str]
    input_device: str
    dart_level: float
    extra: dict[str, Any]
    started_at: str
    cols: _Columns
    log: _StepLog  # both seats' executed controls per physics step: the replay log
    time_limit: float | None = None  # the arena's time limit in seconds (None: its default)
    clock: float = 0.0  # game seconds after the last decision
    discarded_s: float = 0.0
    cut_pending: bool = False


class Recorder:
    """Turns rounds into episodes of the player's dataset for one arena. See the module doc.

    Thread-safe: the UI may call ``discard_last``/``tag`` from a callback while the match
    loop calls ``record``.
    """

    def __init__(
        self,
        root: Path | str | None,
        arena: str,
        player: str,
        *,
        input_device: str = "keyboard",
        app_version: str | None = None,
        dart_level: float = 0.0,
        decision_interval: int = DECISION_INTERVAL,
        action_tolerance: float = DEFAULT_ACTION_TOLERANCE,
        durable: bool = True,
    ):
        self.arena_cls = arena_class(arena)
        self.arena = arena
        self.root = resolve_root(root)
        self.player = str(player)
        self.input_device = input_device
        self.app_version = app_version or playground_version()
        self.dart_level = float(dart_level)
        self.decision_interval = int(decision_interval)
        self.action_tolerance = float(action_tolerance)
        self.durable = durable
        self.info = arena_info(self.arena_cls, self.decision_interval)
        self.dataset_id = self._choose_dataset_id()
        # import Minari now (a few hundred ms the first time), not in the first end_round
        import minari.dataset._storages.hdf5_storage  # noqa: F401
        import minari.dataset.minari_storage  # noqa: F401
        self._lock = threading.RLock()
        self._round: _Round | None = None
        c = self.arena_cls.controller
        self._n_controls = c.size
        self._table = self.arena_cls.actions.table
        n_events = (len(EVENT_ROWS), len(EVENT_KINDS))
        self._column_types: dict[str, tuple[tuple[int, ...], Any]] = {
            "observations": ((len(self.info["feature_names"]),), np.float32),
            "actions": ((c.size,), np.float32),
            "rewards": ((), np.float64),
            "terminations": ((), np.bool_),
            "truncations": ((), np.bool_),
            # infos
            "action_index": ((), np.int16),
            "events": (n_events, np.int16),
            "step": ((), np.int32),
            "time": ((), np.float32),
            "frame_time": ((), np.float32),
            "input_latency_ms": ((), np.float32),
            "takeover": ((), np.bool_),
            "assisted": ((), np.bool_),
            "dart_noise": ((c.size,), np.float32),
            "cut": ((), np.bool_),
        }
        # infos row 0 belongs to the start of the round (Minari pairs infos with observations)
        self._start_info = {
            k: np.full((1, *shape), math.nan if k == "input_latency_ms" else -1 if k == "action_index" else 0, dt)
            for k, (shape, dt) in self._column_types.items()
            if k not in ("observations", "actions", "rewards", "terminations", "truncations")
        }

    # ------------------------------------------------------------------ where
    @property
    def path(self) -> Path:
        """The dataset folder (it holds ``data/``); created by the first commit."""
        return self.root / self.dataset_id

    @property
    def h5_path(self) -> Path:
        return self.path / "data" / MAIN_DATA

    @property
    def recording(self) -> bool:
        """A round is in progress."""
        return self._round is not None

    @property
    def round_steps(self) -> int:
        r = self._round
        return 0 if r is None else r.cols.n

    @property
    def round_seconds(self) -> float:
        return self.round_steps * self.decision_interval * PHYSICS_DT

    def _choose_dataset_id(self) -> str:
        """The newest version of the player's dataset, or a new version if it does not fit."""
        name = sanitize_player(self.player)
        folder = self.root / NAMESPACE / self.arena
        versions = []
        if folder.is_dir():
            for d in folder.iterdir():
                m = re.fullmatch(re.escape(name) + r"-v(\d+)", d.name)
                if m and d.is_dir():
                    versions.append(int(m.group(1)))
        if not versions:
            return dataset_id_for(self.arena, name, 0)
        latest = max(versions)
        meta_file = folder / f"{name}-v{latest}" / "data" / METADATA
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, ValueError) as exc:
            raise RecorderError(
                f"{meta_file}: cannot append to this dataset ({exc}). Its rounds are still on disk, one file each "
                f"under {folder / f'{name}-v{latest}' / 'data'}/: `playground demos repair "
                f"{folder / f'{name}-v{latest}'}` writes metadata.json anew from them; or move that dataset's "
                f"folder away (a new one is then started), or record under another player name"
            ) from None
        if compatibility_problem(meta.get("playground"), self.arena_cls) is None:
            return dataset_id_for(self.arena, name, latest)
        return dataset_id_for(self.arena, name, latest + 1)

    # ------------------------------------------------------------------ a round
    def begin_round(
        self,
        seed: int | None,
        seat: int,
        opponent: str,
        *,
        tags: Iterable[str] = (),
        input_device: str | None = None,
        dart_level: float | None = None,
        time_limit: float | None = None,
        **extra: str | int | float | bool,
    ) -> None:
        """Start recording a round; an unfinished previous round is dropped.

        ``time_limit`` is the arena's (None: the arena's default); the replay log needs it to
        rebuild the same arena. Call ``log_step`` once per physics step for a replayable round.
        """
        if seat not in (0, 1):
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        for k, v in extra.items():
            if not isinstance(v, (str, int, float, bool, np.integer, np.floating)):
                raise ValueError(f"extra metadata {k}={v!r}: use str, int, float or bool")
        with self._lock:
            self._round = _Round(
                seed=None if seed is None else int(seed),
                seat=int(seat),
                opponent=str(opponent),
                tags=[str(t) for t in tags],
                input_device=input_device or self.input_device,
                dart_level=self.dart_level if dart_level is None else float(dart_level),
                extra=dict(extra),
                started_at=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                cols=_Columns(self._column_types),
                log=_StepLog(self._n_controls),
                time_limit=None if time_limit is None else float(time_limit),
            )

    def log_step(self, controls_0, controls_1) -> None:
        """The replay log: the controls both seats executed in one physics step (after DART
        noise, the rival's too), in seat order. Call it for every step of the round, exactly
        what went into ``Arena.step``; ``playground.replay`` re-simulates the round from it."""
        r = self._round
        if r is not None:
            r.log.append(controls_0, controls_1)

    def record(
        self,
        obs,
        controls,
        action_index: int | None = None,
        reward: float = 0.0,
        terminated: bool = False,
        truncated: bool = False,
        info: dict[str, Any] | None = None,
    ) -> None:
        """Record one decision: the observation the pilot saw, the clean controls chosen,
        and the result of executing them (reward, flags, ``info`` of that decision).

        ``info`` keys (all optional): ``events`` (Event objects or ``(kind, seat)`` pairs),
        ``step`` (physics step count afterwards), ``frame_time`` (s), ``input_latency_ms``,
        ``takeover`` (bool), ``assisted`` (bool: a bot drove the seat unless ``takeover``;
        default: whether ``begin_round`` got an ``assist`` mark),
        ``executed`` (the controls actually executed) or ``dart_noise``.
        ``action_index`` defaults to the nearest action-table row within the tolerance.
        """
        r = self._round
        if r is None:
            raise RecorderError("record() outside a round: call begin_round() first")
        o = np.asarray(obs, np.float32)
        c = np.asarray(controls, np.float32)
        if c.shape != (self._n_controls,):
            raise ValueError(f"controls: expected shape ({self._n_controls},), got {c.shape}")
        if o.shape != (len(self.info["feature_names"]),):
            raise ValueError(f"obs: expected shape ({len(self.info['feature_names'])},), got {o.shape}")
        info = info or {}
        unknown = info.keys() - _INFO_KEYS - _GYM_PASSTHROUGH
        if unknown:
            raise ValueError(f"unknown info keys {sorted(unknown)}; known: {sorted(_INFO_KEYS)}")
        if action_index is None:
            i = self.arena_cls.actions.nearest(c)
            action_index = i if float(np.abs(self._table[i] - c).max()) <= self.action_tolerance else -1
        seat = r.seat
        with self._lock:
            if self._round is not r:
                return  # the round was aborted meanwhile
            cols = r.cols
            i = cols.next_row()
            col = cols.cols
            col["observations"][i] = o
            col["actions"][i] = c
            col["rewards"][i] = reward
            col["terminations"][i] = terminated
            col["truncations"][i] = truncated
            col["action_index"][i] = action_index
            ev = col["events"][i]
            ev[:] = 0
            for e in info.get("events", ()):
                kind, who = (e.kind, e.seat) if isinstance(e, Event) else e
                k = _EVENT_INDEX.get(kind)
                if k is not None:
                    ev[0 if who == seat else 2 if who < 0 else 1, k] += 1
            if "step" in info:
                r.clock = int(info["step"]) * PHYSICS_DT
            else:
                r.clock += self.decision_interval * PHYSICS_DT
            col["step"][i] = int(round(r.clock / PHYSICS_DT))
            col["time"][i] = r.clock
            col["frame_time"][i] = info.get("frame_time", 0.0)
            col["input_latency_ms"][i] = info.get("input_latency_ms", math.nan)
            col["takeover"][i] = bool(info.get("takeover", False))
            # a caller that does not say per decision: the round's own mark (begin_round(assist=...))
            col["assisted"][i] = bool(info.get("assisted", bool(r.extra.get("assist"))))
            if "executed" in info:
                col["dart_noise"][i] = np.asarray(info["executed"], np.float32) - c
            elif "dart_noise" in info:
                col["dart_noise"][i] = info["dart_noise"]
            else:
                col["dart_noise"][i] = 0.0
            col["cut"][i] = r.cut_pending
            r.cut_pending = False

    def discard_last(self, seconds: float) -> int:
        """Drop the decisions of the last ``seconds`` of game time; return how many."""
        with self._lock:
            r = self._round
            if r is None or r.cols.n == 0 or not seconds > 0:
                return 0
            # keep decisions whose outcome came at least `seconds` before the latest one
            cutoff = float(r.cols["time"][-1]) - float(seconds)
            keep = int(np.searchsorted(r.cols["time"], cutoff + 1e-6, side="right"))
            n = r.cols.n - keep
            r.cols.n = keep
            r.discarded_s += n * self.decision_interval * PHYSICS_DT
            r.cut_pending = n > 0 or r.cut_pending
            return n

    def tag(self, *tags: str) -> None:
        """Add tags to the round in progress."""
        with self._lock:
            if self._round is None:
                raise RecorderError("tag() outside a round")
            self._round.tags.extend(str(t) for t in tags if str(t) not in self._round.tags)

    def abort_round(self) -> list[str]:
        """Forget the round in progress; nothing is written. Returns its tags (none if no round)."""
        with self._lock:
            tags = list(self._round.tags) if self._round is not None else []
            self._round = None
            return tags

    def end_round(
        self,
        final_obs,
        *,
        winner: int | None,
        end_cause: str | None,
        score: tuple[float, float] | None = None,
        tags: Iterable[str] = (),
    ) -> SavedEpisode | None:
        """Commit the round as one episode and return what was saved (None if it was empty).

        ``final_obs`` is the seat's observation after the last decision; ``winner`` the
        winning seat (None for a draw or an unfinished round); ``score`` in seat order.
        On a storage error the round is kept (unless a new one has begun meanwhile): fix the
        cause and call again, or abort.

        A match loop that must not wait for the disk calls ``detach_round`` at the round's
        end and ``commit_round`` from a worker thread instead.
        """
        r = self.detach_round(tags)
        if r is None:
            raise RecorderError("end_round() outside a round: call begin_round() first")
        try:
            return self.commit_round(r, final_obs, winner=winner, end_cause=end_cause, score=score)
        except Exception:
            with self._lock:
                if self._round is None:
                    self._round = r
            raise

    def detach_round(self, tags: Iterable[str] = ()) -> _Round | None:
        """Take the round in progress off the recorder (None if there is none), for
        ``commit_round``. Called where the round ends (the match loop), so the round that is
        committed is the one that ended, whenever the commit runs and whatever begins next."""
        with self._lock:
            r, self._round = self._round, None
            if r is not None:
                r.tags.extend(str(t) for t in tags if str(t) not in r.tags)
            return r

    def commit_round(
        self,
        r: _Round,
        final_obs,
        *,
        winner: int | None,
        end_cause: str | None,
        score: tuple[float, float] | None = None,
    ) -> SavedEpisode | None:
        """Write a detached round as one episode (None if it holds no decision). Any thread:
        commits to one dataset are serialised by its file lock, and the recorder may record
        the next round meanwhile."""
        n = r.cols.n
        if n == 0:
            return None
        buffer, meta = self._episode(r, final_obs, winner, end_cause, score)
        episode_id = self._commit(buffer, meta, self._replay_image(r))
        with _saved_rounds_lock:
            key = (self.arena, self.player)
            _saved_rounds[key] = _saved_rounds.get(key, 0) + 1
        return SavedEpisode(self.dataset_id, episode_id, n, float(meta["duration_s"]), self.h5_path)

    def retag(self, episode_id: int, tags: Iterable[str]) -> None:
        """Replace the tags of a committed round (e.g. the one just finished).

        The episode's file is rewritten as a whole under a temporary name and renamed, so a
        crash leaves either the old or the new tags.
        """
        data = self.path / "data"
        try:
            with file_lock(lock_path(self.path)):
                with h5py.File(data / MAIN_DATA, "r") as f:
                    link = f.get(f"episode_{int(episode_id)}", getlink=True)
                if not isinstance(link, h5py.ExternalLink):
                    raise RecorderError(f"{data / MAIN_DATA}: no episode {episode_id} recorded by the playground")
                final = data / link.filename
                # edit a copy of the bytes, not the file: an open of the live path would share
                # HDF5's file with any reader of it in this process (see ``_links_image``)
                buf = io.BytesIO(final.read_bytes())
                with h5py.File(buf, "r+") as f:
                    f.attrs["tags"] = json.dumps([str(t) for t in tags])
                image = buf.getvalue()
                tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
                try:
                    self._write(tmp, image)
                    os.replace(tmp, final)
                finally:
                    tmp.unlink(missing_ok=True)
        except RecorderError:
            raise
        except Exception as exc:
            raise RecorderError(f"could not retag episode {episode_id} of {data / MAIN_DATA}: {exc}") from exc

    def summary(self):
        """The dataset's ``playground.demos.DatasetSummary`` (episodes, minutes, per-opponent
        breakdown) for a demonstrations panel, or None before the first commit."""
        from playground.demos import summary

        if not (self.path / "data" / METADATA).exists():
            return None
        # under the commit lock: HDF5 shares one open file between the threads of a process,
        # so reading main_data.hdf5 while this process's commit rebuilds it could lose links
        with file_lock(lock_path(self.path)):
            return summary(self.dataset_id, self.root)

    # ------------------------------------------------------------------ building an episode
    def _episode(self, r: _Round, final_obs, winner, end_cause, score):
        from minari.data_collector.episode_buffer import EpisodeBuffer

        cols = r.cols
        n = cols.n
        fo = np.asarray(final_obs, np.float32)
        if fo.shape != cols.cols["observations"].shape[1:]:
            raise ValueError(f"final_obs: expected shape {cols.cols['observations'].shape[1:]}, got {fo.shape}")
        truncs = cols["truncations"].copy()
        if not (cols["terminations"][-1] or truncs[-1]):
            truncs[-1] = True  # the round was cut short: the episode still has to end
        infos = {k: np.concatenate([start, cols[k]]) for k, start in self._start_info.items()}
        buffer = EpisodeBuffer(
            seed=r.seed,
            observations=np.concatenate([cols["observations"], fo[None]]),
            actions=cols["actions"].copy(),
            rewards=cols["rewards"].copy(),
            terminations=cols["terminations"].copy(),
            truncations=truncs,
            infos=infos,
        )
        if winner is None:
            outcome = "draw" if end_cause else "unfinished"
        else:
            outcome = "win" if int(winner) == r.seat else "loss"
        sc = (math.nan, math.nan) if score is None else (float(score[0]), float(score[1]))
        if r.seat == 1:
            sc = (sc[1], sc[0])
        meta: dict[str, Any] = {
            "arena": self.arena,
            "arena_version": int(self.arena_cls.version),
            "player": self.player,
            "seat": r.seat,
            "opponent": r.opponent,
            "app_version": self.app_version,
            "input_device": r.input_device,
            "dart_level": r.dart_level,
            "tags": json.dumps(r.tags),
            "outcome": outcome,
            "winner": -1 if winner is None else int(winner),
            "end_cause": end_cause or "",
            "score": np.array(sc, np.float64),
            "duration_s": round(n * self.decision_interval * PHYSICS_DT, 6),
            "started_at": r.started_at,
            "discarded_s": round(r.discarded_s, 6),
            "takeover_steps": int(infos["takeover"].sum()),
            # decisions a bot drove ("bot drives me" on, no takeover): the round is partly the bot's play
            "assisted_steps": int((infos["assisted"][1:] & ~infos["takeover"][1:]).sum()),
            "format": FORMAT,
        }
        for k, v in r.extra.items():
            meta[f"extra/{k}"] = v
        return buffer, meta

    def _replay_image(self, r: _Round) -> bytes | None:
        """The round's replay log as ``.npz`` bytes, or None when nothing was logged."""
        if r.log.n == 0 or r.seed is None:
            return None
        from playground.replay import ReplayLog, encode_log

        limit = self.arena_cls.DEFAULT_TIME_LIMIT if r.time_limit is None else r.time_limit
        return encode_log(ReplayLog(self.arena, int(self.arena_cls.version), r.seed, r.seat, limit,
                                    self.decision_interval, r.log.array().copy()))

    # ------------------------------------------------------------------ committing
    def _commit(self, buffer, meta: dict[str, Any], replay: bytes | None = None) -> int:
        folder = self.path
        target = self.h5_path
        staging = None
        try:
            # a finished round is saved whole: a Ctrl-C that lands while it is written waits for the end
            # (``demos generate`` says the finished rounds are kept; one half-saved would be dropped)
            with deferred_interrupts(), file_lock(lock_path(folder)):
                _remove_leftovers(folder)  # of a commit killed midway; we hold the lock
                try:
                    if not (folder / "data" / METADATA).exists():
                        if folder.exists():
                            raise RecorderError(
                                f"{folder}: a folder without a Minari metadata.json is in the way; move it away"
                            )
                        staging = folder.parent / f".{folder.name}.new-{os.getpid()}"
                        _rmtree(staging)
                        episode_id = self._stage_new(staging / "data", buffer, meta, replay)
                        os.rename(staging, folder)
                        staging = None
                        self._fsync_dir(folder.parent)
                    else:
                        staging = folder / f".staging-{os.getpid()}"
                        _rmtree(staging)
                        staging.mkdir()
                        episode_id = self._stage_append(folder / "data", staging, buffer, meta, replay)
                        os.replace(staging / MAIN_DATA, target)
                        os.replace(staging / METADATA, folder / "data" / METADATA)
                        # no directory fsync: after a power cut the old pair is still consistent
                finally:
                    if staging is not None:
                        _rmtree(staging)
        except RecorderError:
            raise
        except Exception as exc:  # OSError (disk full, read-only), a bad metadata.json, ...
            reason = os.strerror(exc.errno) if isinstance(exc, OSError) and exc.errno else str(exc) or type(exc).__name__
            if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
                reason += " (disk full?)"
            at = getattr(exc, "filename", None)
            if at and Path(at) != target:
                reason += f" (at {at})"
            raise RecorderError(
                f"could not save the round to {target}: {reason}; earlier rounds are untouched"
            ) from exc
        return episode_id

    def _stage_new(self, data: Path, buffer, meta, replay: bytes | None) -> int:
        data.mkdir(parents=True)
        storage = new_dataset_storage(data, self.arena, self.dataset_id, self.player, input_device=self.input_device,
                                      app_version=self.app_version, decision_interval=self.decision_interval)
        (data / EPISODES_DIR).mkdir()
        self._write_episode(data, 0, buffer, meta, replay)
        self._write(data / MAIN_DATA, _links_image(None, 0))
        storage.update_metadata({"total_episodes": 1, "total_steps": len(buffer.rewards)})
        if self.durable:
            fsync_file(data / METADATA)
        return 0

    def _stage_append(self, data: Path, staging: Path, buffer, meta, replay: bytes | None) -> int:
        try:
            saved = json.loads((data / METADATA).read_text())
        except (OSError, ValueError) as exc:
            raise RecorderError(f"{data / METADATA}: unreadable ({exc}); cannot append") from None
        problem = compatibility_problem(saved.get(NAMESPACE), self.arena_cls)
        if problem:
            raise RecorderError(f"{data / METADATA}: cannot append: {problem}")
        counted = int(saved.get("total_episodes", 0))
        with h5py.File(data / MAIN_DATA, "r") as f:
            n = len(f.keys())
            if n < counted:
                raise RecorderError(f"{data / MAIN_DATA}: holds {n} episodes but metadata.json counts {counted}")
            # an episode left complete but uncounted by a kill between the two renames is adopted
            uncounted = sum(int(f[f"episode_{i}"].attrs.get("total_steps", 0)) for i in range(counted, n))
        (data / EPISODES_DIR).mkdir(exist_ok=True)
        self._write_episode(data, n, buffer, meta, replay)
        self._write(staging / MAIN_DATA, _links_image(data / MAIN_DATA, n))
        saved["total_episodes"] = n + 1
        saved["total_steps"] = int(saved.get("total_steps", 0)) + uncounted + len(buffer.rewards)
        with open(staging / METADATA, "w") as f:
            json.dump(saved, f)
            f.flush()
            if self.durable:
                os.fsync(f.fileno())
        return n

    def _write_episode(self, data: Path, n: int, buffer, meta, replay: bytes | None = None) -> None:
        """Write episode ``n`` to its own file under a temporary name, then rename it into place.
        Not yet linked from ``main_data.hdf5``, it is invisible until the commit completes.

        The replay log goes beside it first (``episode_<n>.replay.npz``, same temporary-name
        dance), so a linked episode always has its log; a log left by a commit killed before
        the episode's rename belongs to an unlinked episode and is replaced (or removed, for a
        round without a log) by the next commit of that number."""
        self._replace_file(data / replay_file(n), replay)
        self._replace_file(data / episode_file(n), _episode_image(buffer, meta, n))

    def _replace_file(self, final: Path, image: bytes | None) -> None:
        if image is None:
            final.unlink(missing_ok=True)
            return
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        try:
            self._write(tmp, image)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)
        # no fsync of episodes/: journalling file systems persist this rename before the later
        # rename of main_data.hdf5 that links it; one fsync fewer per commit

    def _write(self, path: Path, image: bytes) -> None:
        with open(path, "wb") as f:
            f.write(image)
            f.flush()
            if self.durable:
                os.fsync(f.fileno())

    def _fsync_dir(self, path: Path) -> None:
        if self.durable:
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def _episode_image(buffer, meta: dict[str, Any], n: int) -> bytes:
    """One episode as an HDF5 file image whose root group is the episode, built in memory.

    HDF5 never touches the disk here: a write error inside HDF5 can leave its caches
    unflushable and crash the process at close (we saw a segfault under a file-size limit),
    whereas a plain ``write`` of the image fails with a clean OSError. The episode is written
    by Minari's own HDF5 writer (``_add_episode_to_group``, what ``HDF5Storage.update_episodes``
    calls), so the group's layout is exactly Minari's.
    """
    from minari.dataset._storages.hdf5_storage import _add_episode_to_group

    with core_file("episode") as f:
        f.attrs["id"] = n
        if buffer.seed is not None:
            f.attrs["seed"] = buffer.seed
        f.attrs["total_steps"] = len(buffer.rewards)
        _add_episode_to_group(
            {
                "observations": buffer.observations,
                "actions": buffer.actions,
                "rewards": buffer.rewards,
                "terminations": buffer.terminations,
                "truncations": buffer.truncations,
                "infos": buffer.infos,
            },
            f,
        )
        f.attrs.update(meta)
        f.flush()
        return f.id.get_file_image()


def _links_image(source: Path | None, n: int) -> bytes:
    """``main_data.hdf5`` with ``episode_<n>`` added as an external link to its own file.

    Built as a fresh in-memory file with the source's links copied in, never by opening the
    live file with the core driver: HDF5 shares one open file between all opens of a path in
    a process, so a core-driver "a" open while a reader (another thread) had it open wrote
    into the live file and left it with only the newest link."""
    links: list[tuple[str, str, str]] = []
    if source is not None:
        with h5py.File(source, "r") as src:
            for name in src.keys():
                link = src.get(name, getlink=True)
                if not isinstance(link, h5py.ExternalLink):
                    raise RecorderError(f"{source}: {name} is not a link to an episode file; cannot append")
                links.append((name, link.filename, link.path))
    with core_file("main") as f:
        for name, filename, path in links:
            if name != f"episode_{n}":
                f[name] = h5py.ExternalLink(filename, path)
        f[f"episode_{n}"] = h5py.ExternalLink(episode_file(n), "/")
        f.flush()
        return f.id.get_file_image()


def _remove_leftovers(folder: Path) -> None:
    for p in [*folder.parent.glob(f".{folder.name}.new-*"), *folder.glob(".staging-*"),
              *(folder / "data" / EPISODES_DIR).glob(".*.tmp-*")]:
        if p.is_dir():
            _rmtree(p)
        else:
            p.unlink(missing_ok=True)


def _rmtree(path: Path) -> None:
    if path.exists():
        shutil.rmtree(path, ignore_errors=True)


def _minari_version() -> str:
    import minari

    return minari.__version__


def outcome_reward(arena, seat: int) -> float:
    """The sparse reward of a finished match for ``seat``: +1 won, -1 lost, 0 a draw (or not over)."""
    if not arena.done or arena.winner is None:
        return 0.0
    return 1.0 if arena.winner == seat else -1.0
