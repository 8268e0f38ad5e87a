"""Replays of recorded rounds: re-simulate from the replay log, check, seek, branch.

A recorded episode holds only the pilot's observations and clean actions, which is not
enough to draw the match. The arenas are deterministic given the seed and both seats'
executed controls (``tests/envs/test_arena_contract.py``), so the recorder also keeps a
**replay log** per round beside its episode::

    <dataset>/data/episodes/episode_000003.hdf5         the Minari episode (training data)
    <dataset>/data/episodes/episode_000003.replay.npz   its replay log (this module)

The log is a plain ``.npz`` (``numpy.savez``, read with ``allow_pickle=False``); Minari
never opens it. It is written under a temporary name and renamed into place before the
episode file is (``Recorder._write_episode``), so every linked episode that has a log has
a complete one.

=================  ============  ========================================================
format             () i64        ``LOG_FORMAT``
arena              () str        arena name
arena_version      () i64        the arena's version when recorded (replays need the same)
seed               () i64        ``Arena.reset`` seed
seat               () i64        the recorded pilot's seat
time_limit         () f64        the arena's time limit in seconds
decision_interval  () i64        physics steps per recorded decision
controls           (S, 2, C) f32 per physics step, the controls both seats executed
                                 (after DART noise; the rival's too), seat order
=================  ============  ========================================================

``controls`` holds every physics step of the round, including decisions that a
``discard_last`` cut removed from the episode: the cut edits the training data, not what
happened. Episode observation row ``i < N`` was taken at the start of its decision, step
``((infos/step[i+1] - 1) // decision_interval) * decision_interval`` (decisions start on
multiples of the interval; the last one may be cut short by the end of the round); row
``N`` (the final observation) at step ``infos/step[N]``.

Reading a dataset (``open_round``, ``list_rounds``, ``scan_datasets``) takes its commit lock
(``Recorder._commit``'s): the Replay folder reads in the server process where tabs commit,
and HDF5 shares one open file between all opens of a path in a process.

Use::

    rnd = open_round("playground/tank/alice-v0", episode=3, root=None)
    report = check(rnd)                 # re-simulate; observations row by row, winner, score
    rep = Replayer(rnd.log)
    frames = rep.cursor()               # frames[k]: render state + HUD values, k in 0..S
    arena = rep.arena_at(k)             # a live arena at step k: "play from here"

Seeking re-simulates from the seed (an arena steps tens of thousands of physics steps per
second, so a whole round is well under a second). ``cursor()`` keeps one live arena and
steps it forward for playback, restarting from the seed for a frame before it, so its
memory does not grow with the round; ``frames()`` keeps every frame (tests, tools).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import threading
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from envs.arena import PHYSICS_DT, Arena
from envs.registry import UnknownArenaError, arena_class

LOG_FORMAT = 1
LOG_SUFFIX = ".replay.npz"
_SCALARS = {"format": np.int64, "arena": str, "arena_version": np.int64, "seed": np.int64, "seat": np.int64,
            "time_limit": np.float64, "decision_interval": np.int64}


class ReplayError(RuntimeError):
    """A round cannot be replayed; the message starts with the file it is about."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


# --------------------------------------------------------------------------- the log
@dataclasses.dataclass(frozen=True)
class ReplayLog:
    arena: str
    arena_version: int
    seed: int
    seat: int
    time_limit: float
    decision_interval: int
    controls: np.ndarray  # (S, 2, C) float32

    @property
    def steps(self) -> int:
        return int(self.controls.shape[0])

    @property
    def seconds(self) -> float:
        return self.steps * PHYSICS_DT


def encode_log(log: ReplayLog) -> bytes:
    """The log as ``.npz`` bytes (the recorder writes them crash-safely)."""
    buf = io.BytesIO()
    np.savez(
        buf, format=np.int64(LOG_FORMAT), arena=np.array(log.arena), arena_version=np.int64(log.arena_version),
        seed=np.int64(log.seed), seat=np.int64(log.seat), time_limit=np.float64(log.time_limit),
        decision_interval=np.int64(log.decision_interval), controls=np.asarray(log.controls, np.float32),
    )
    return buf.getvalue()


class MissingLogError(ReplayError):
    """The round has no replay log (recorded before replays existed): not a broken one."""


def read_log(path: Path | str) -> ReplayLog:
    """Load and validate a replay log; ``ReplayError`` naming the file if it is missing
    (``MissingLogError``) or bad."""
    path = Path(path)
    if not path.exists():
        raise MissingLogError(path, "missing: the round was recorded before replays existed (or by a "
                                "recorder that did not log controls), or its log was moved or deleted; "
                                "it cannot be replayed")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = sorted((set(_SCALARS) | {"controls"}) - set(z.files))
            if missing:
                raise ReplayError(path, f"not a replay log (missing {', '.join(missing)})")
            v = {k: _scalar(path, k, z[k]) for k in _SCALARS}
            controls = z["controls"]
    except ReplayError:
        raise
    except Exception as exc:  # OSError, BadZipFile, ValueError, EOFError, ...: the reason is the useful part
        # (not numpy's advice to load a pickle "unsafely": a replay log is plain arrays, never pickles)
        reason = "it holds pickled objects, which are never loaded" if "allow_pickle" in str(exc) else f"{type(exc).__name__}: {exc}"
        raise ReplayError(path, f"replay log unreadable, truncated or corrupt ({reason})") from None
    if v["format"] != LOG_FORMAT:
        raise ReplayError(path, f"replay log format {v['format']}, this version reads {LOG_FORMAT}")
    if controls.dtype != np.float32 or controls.ndim != 3 or controls.shape[1] != 2:
        raise ReplayError(path, f"controls must be (steps, 2, C) float32, got {controls.shape} {controls.dtype}")
    if not np.all(np.isfinite(controls)):
        raise ReplayError(path, "controls hold non-finite values")
    return ReplayLog(v["arena"], v["arena_version"], v["seed"], v["seat"], v["time_limit"], v["decision_interval"],
                     controls)


def _scalar(path: Path, key: str, a: np.ndarray):
    """A log field as a Python scalar: a 0-d array of the right kind (ints for ints, a number
    for floats, a string for strings), else ``ReplayError`` naming the field."""
    want = _SCALARS[key]
    kinds = {np.int64: "iu", np.float64: "iuf", str: "U"}[want]
    if a.ndim != 0 or a.dtype.kind not in kinds:
        kind = {"iu": "integer", "iuf": "number", "U": "string"}[kinds]
        raise ReplayError(path, f"field {key!r} must be a single {kind}, got shape {a.shape} {a.dtype}")
    return str(a) if want is str else int(a) if want is np.int64 else float(a)


def _check_arena(log: ReplayLog, where: Path | str) -> type[Arena]:
    try:
        cls = arena_class(log.arena)
    except UnknownArenaError as exc:
        raise ReplayError(where, str(exc)) from None
    if int(cls.version) != log.arena_version and log.arena_version not in cls.replays_from:
        raise ReplayError(where, f"recorded with {log.arena} v{log.arena_version}, this is v{cls.version}: "
                                 "the physics may differ, so it cannot be replayed")
    if log.controls.shape[2] != cls.controller.size:
        raise ReplayError(where, f"controls have {log.controls.shape[2]} values, {log.arena} has {cls.controller.size}")
    if log.seat not in (0, 1) or not (log.time_limit > 0 and math.isfinite(log.time_limit)) or log.decision_interval < 1:
        raise ReplayError(where, f"bad seat {log.seat}, time limit {log.time_limit} or decision interval {log.decision_interval}")
    return cls


# --------------------------------------------------------------------------- a recorded round
@dataclasses.dataclass(frozen=True)
class RecordedRound:
    """One episode and its replay log."""

    dataset_id: str
    episode_id: int
    log_path: Path
    meta: dict[str, Any]  # the episode's metadata (``playground.demos`` decoding)
    observations: np.ndarray  # (N+1, F) as recorded
    obs_steps: np.ndarray  # (N+1,) the physics step each observation row was taken at
    log: ReplayLog

    @property
    def label(self) -> str:
        return f"{self.dataset_id} episode {self.episode_id}"


def log_path_for(data: Path, episode_id: int, h5: h5py.File | None = None) -> Path:
    """Where episode ``episode_id``'s replay log lives (beside the file ``main_data.hdf5`` links).

    ``h5``: ``main_data.hdf5`` already open (under the dataset's lock, see ``_locked``)."""
    from playground.dataset_files import MAIN_DATA, episode_file

    name = episode_file(int(episode_id))
    try:
        with contextlib.ExitStack() as stack:
            f = h5 if h5 is not None else stack.enter_context(_locked_h5(data))
            link = f.get(f"episode_{int(episode_id)}", getlink=True)
            if isinstance(link, h5py.ExternalLink):
                name = link.filename
    except OSError:
        pass
    p = data / name
    return p.with_name(p.name.removesuffix(".hdf5") + LOG_SUFFIX)


@contextlib.contextmanager
def _dataset_lock(folder: Path):
    """The dataset's commit lock (the one ``Recorder._commit`` holds): in the server process,
    HDF5 shares one open file between all opens of a path, so a read of ``main_data.hdf5``
    must not overlap a tab's commit rebuilding it. Without write access to take the lock (a
    read-only dataset) no commit can be running either, so it reads unlocked."""
    from playground.dataset_files import file_lock, lock_path

    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(file_lock(lock_path(folder)))
        except OSError:
            pass
        yield


@contextlib.contextmanager
def _locked(dataset: str | Path, root: Path | str | None):
    """The dataset's summary, read and held under its commit lock."""
    from playground.demos import DatasetError, _check, resolve

    did, data = resolve(str(dataset), root)
    with _dataset_lock(data.parent):
        s = _check(data, did)
        if s.error:
            raise DatasetError(s.error_path or data, s.error_reason)
        yield s


@contextlib.contextmanager
def _locked_h5(data: Path):
    from playground.dataset_files import MAIN_DATA

    with _dataset_lock(data.parent), h5py.File(data / MAIN_DATA, "r") as f:
        yield f


def open_round(dataset: str | Path, episode: int, root: Path | str | None = None) -> RecordedRound:
    """Episode ``episode`` of a dataset (id, folder or file) with its replay log.

    Raises ``playground.demos.DatasetError`` for an unknown or broken dataset or episode and
    ``ReplayError`` for a missing or bad log; nothing is written. Reads under the dataset's
    commit lock (``_locked``)."""
    from playground.demos import DatasetError, _decode_attrs
    from playground.dataset_files import MAIN_DATA

    with _locked(dataset, root) as s:
        n = s.episodes
        if not 0 <= int(episode) < n:
            raise DatasetError(s.path / MAIN_DATA, f"no episode {episode}; it holds episodes 0..{n - 1}" if n else "holds no episodes")
        ep = int(episode)
        with h5py.File(s.path / MAIN_DATA, "r") as f:
            g = f[f"episode_{ep}"]
            meta = _decode_attrs(g.attrs)
            obs = np.asarray(g["observations"])
            link = f.get(f"episode_{ep}", getlink=True)
            where = s.path / link.filename if isinstance(link, h5py.ExternalLink) else s.path / MAIN_DATA
            if "infos" not in g or "step" not in g["infos"]:
                raise ReplayError(where, f"episode_{ep} has no infos/step (not recorded by the playground?), "
                                         "so its observations cannot be matched to the replay")
            steps = np.asarray(g["infos"]["step"]).astype(np.int64)
            path = log_path_for(s.path, ep, f)
    log = read_log(path)
    check_log_fits(log, path, s.arena, ep, len(obs), steps)
    d = log.decision_interval
    obs_steps = np.empty(len(obs), np.int64)
    obs_steps[:-1] = ((steps[1:] - 1) // d) * d
    # the final observation is taken when the round ends, after every logged step: a
    # discard cut in the last decision leaves infos/step at the last kept decision's step
    obs_steps[-1] = log.steps
    return RecordedRound(s.dataset_id, ep, path, meta, obs, obs_steps, log)


def check_log_fits(log: ReplayLog, path: Path, arena: str, episode: int, n_observations: int, steps) -> None:
    """Raise ``ReplayError`` unless the replay log ``log`` (read from ``path``) can replay
    ``episode`` of ``arena``: its arena and version, and as many physics steps as the episode's
    ``infos/step`` column says it lasted. ``demos repair`` asks the same of every log."""
    _check_arena(log, path)
    if log.arena != arena:
        raise ReplayError(path, f"log of arena {log.arena!r} beside an episode of {arena!r}")
    steps = np.asarray(steps).astype(np.int64)
    if n_observations < 2 or len(steps) != n_observations:
        raise ReplayError(path, f"episode {episode} has {n_observations} observation rows and {len(steps)} infos/step")
    if int(steps[-1]) > log.steps:
        raise ReplayError(path, f"the log holds {log.steps} physics steps but the episode ends at step {int(steps[-1])}")


def list_rounds(dataset: str | Path, root: Path | str | None = None) -> list[dict[str, Any]]:
    """One line per episode for a chooser: id, date, opponent, outcome, seconds, seat, replayable.
    Reads under the dataset's commit lock, ``main_data.hdf5`` opened once."""
    from playground.dataset_files import MAIN_DATA

    out = []
    with _locked(dataset, root) as s, h5py.File(s.path / MAIN_DATA, "r") as f:
        for i, m in enumerate(s.episode_meta):
            out.append({
                "episode": i, "started_at": str(m.get("started_at", "")), "opponent": str(m.get("opponent", "?")),
                "outcome": str(m.get("outcome", "?")), "seconds": float(m.get("duration_s", 0.0)),
                "seat": int(m.get("seat", 0)), "tags": m.get("tags", []),
                "replayable": log_path_for(s.path, i, f).exists(),
            })
    return out


def scan_datasets(root: Path | str | None = None) -> list:
    """The datasets under the root (``playground.demos.DatasetSummary``, loaded or with the
    reason it failed), each read under its commit lock: ``demos.scan`` for the server process."""
    from playground.demos import _check
    from playground.recorder import resolve_root

    base = resolve_root(root)
    out = []

    def walk(d: Path) -> None:
        if (d / "data").is_dir():
            with _dataset_lock(d):
                out.append(_check(d / "data", d.relative_to(base).as_posix()))
            return
        for child in sorted(d.iterdir()):
            if child.is_dir() and not child.name.startswith("."):
                walk(child)

    if base.is_dir():
        walk(base)
    return out


# --------------------------------------------------------------------------- re-simulation
class Replayer:
    """Re-simulates a logged round: a fresh arena from the seed, then the logged controls."""

    def __init__(self, log: ReplayLog, where: Path | str = "replay log"):
        self.log = log
        self.arena_cls = _check_arena(log, where)

    @property
    def steps(self) -> int:
        return self.log.steps

    def start(self) -> Arena:
        a = self.arena_cls(time_limit=self.log.time_limit)
        a.reset(self.log.seed)
        return a

    def arena_at(self, k: int) -> Arena:
        """A live arena after ``k`` logged physics steps (0: the start): ready to play on."""
        if not 0 <= k <= self.steps:
            raise ValueError(f"step {k} is outside the round (0..{self.steps})")
        a = self.start()
        c = self.log.controls
        for i in range(k):
            a.step_trusted(c[i, 0], c[i, 1])
        return a

    def cursor(self) -> FrameCursor:
        """Frames on demand, in constant memory (what the Replay folder plays from)."""
        return FrameCursor(self)

    def frames(self) -> list[dict[str, Any]]:
        """Every frame ``k`` (0..S) at once: ``render`` (the arena's render state), ``time``
        (s), ``time_left``, ``score`` and ``status`` in seat order, ``events`` of that step.
        2-5 KiB a frame (15-33 MiB for a 120 s round): for tests and tools; the UI uses ``cursor``."""
        a = self.start()
        c = self.log.controls
        out = [_frame(a, [])]
        for i in range(self.steps):
            if a.done:  # a log longer than the round: never written by the recorder
                break
            ev = a.step_trusted(c[i, 0], c[i, 1])
            out.append(_frame(a, ev))
        return out


class FrameCursor:
    """Frame ``k`` of a logged round (``Replayer.frames`` layout) without keeping the others:
    one live arena re-simulated forward from the seed; a frame before it restarts from the
    seed. Playback moves forward a few steps a frame and a seek back costs one re-simulation
    (an arena steps ~100k physics steps per second: under 0.1 s for a 120 s round), so memory
    stays one arena and a few frames however long the round. (Copies of the arena as
    keyframes would make seeks back shorter, but a copied pymunk space does not continue
    bit for bit in every arena: soccer diverged.) Thread-safe."""

    def __init__(self, replayer: Replayer):
        self.replayer = replayer
        self._lock = threading.Lock()
        self._arena: Arena | None = None
        self._events: list = []  # of the arena's newest step
        self._recent: dict[int, dict[str, Any]] = {}  # a few frames, for repeated draws
        self.resimulated = 0  # physics steps stepped (a measure of seek cost)

    def __len__(self) -> int:
        return self.replayer.steps + 1

    def __getitem__(self, k: int) -> dict[str, Any]:
        k = int(k)
        if not 0 <= k < len(self):
            raise IndexError(f"frame {k} is outside the round (0..{len(self) - 1})")
        with self._lock:
            f = self._recent.get(k)
            if f is not None:
                return f
            a = self._arena
            if a is None or a.step_count > k:
                a = self._arena = self.replayer.start()
                self._events = []
            c = self.replayer.log.controls
            while a.step_count < k and not a.done:  # done early: never written by the recorder
                self._events = a.step_trusted(c[a.step_count, 0], c[a.step_count, 1])
                self.resimulated += 1
            f = _frame(a, self._events)
            if len(self._recent) >= 4:
                self._recent.pop(next(iter(self._recent)))
            self._recent[k] = f
            return f

    def release(self) -> None:
        """Drop the live arena and cached frames (the next frame re-simulates)."""
        with self._lock:
            self._arena, self._events, self._recent = None, [], {}


def _frame(a: Arena, events) -> dict[str, Any]:
    return {
        "render": a.render_state(), "step": a.step_count, "time": a.step_count * PHYSICS_DT,
        "time_left": a.time_left, "score": list(a.score()), "status": [a.seat_status(0), a.seat_status(1)],
        "events": [(e.kind, e.seat) for e in events], "done": a.done, "winner": a.winner,
    }


@dataclasses.dataclass(frozen=True)
class CheckReport:
    label: str
    ok: bool
    rows: int  # observation rows compared
    first_mismatch: int | None  # observation row, or None
    steps: int
    seat: int  # the recorded player's seat
    winner: int | None  # re-simulated, a seat
    recorded_winner: int | None
    score: tuple[float, float]  # re-simulated, the recorded seat's view (own, rival)
    recorded_score: tuple[float, float]
    problems: tuple[str, ...]
    seconds: float  # wall time of the re-simulation

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check(rnd: RecordedRound) -> CheckReport:
    """Re-simulate the round and compare: every recorded observation row bit for bit, the
    end (done, winner) and the score with the episode's metadata."""
    rep = Replayer(rnd.log, rnd.log_path)
    t0 = time.perf_counter()
    a = rep.start()
    c = rnd.log.controls
    seat = rnd.log.seat
    rows, mismatch, problems = 0, None, []
    want = {int(s): i for i, s in enumerate(rnd.obs_steps)}
    if len(want) != len(rnd.obs_steps):
        problems.append("observation rows share a physics step (not a recorder episode?)")
    for k in range(rep.steps + 1):
        i = want.get(k)
        if i is not None:
            rows += 1
            if mismatch is None and not np.array_equal(a.observe(seat), rnd.observations[i]):
                mismatch = i
        if k == rep.steps:
            break
        if a.done:
            problems.append(f"the re-simulated round ended at step {k}, the log goes on to {rep.steps}")
            break
        a.step_trusted(c[k, 0], c[k, 1])
    wall = time.perf_counter() - t0
    if mismatch is not None:
        problems.append(f"observation row {mismatch} (step {int(rnd.obs_steps[mismatch])}) differs from the recording")
    if rows != len(rnd.obs_steps):
        problems.append(f"compared {rows} of {len(rnd.obs_steps)} observation rows")
    m = rnd.meta
    rec_winner = None if int(m.get("winner", -1)) < 0 else int(m["winner"])
    finished = m.get("outcome") in ("win", "loss", "draw")
    if a.done != finished:
        problems.append(f"re-simulated round {'ended' if a.done else 'did not end'}, the recording says {m.get('outcome')!r}")
    if a.winner != rec_winner:
        problems.append(f"re-simulated winner {a.winner}, recorded {rec_winner}")
    sc = tuple(float(x) for x in a.score())
    if seat == 1:
        sc = (sc[1], sc[0])
    rec_sc = tuple(float(x) for x in m.get("score", (math.nan, math.nan)))
    if not all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(sc, rec_sc)):
        problems.append(f"re-simulated score {sc}, recorded {rec_sc}")
    return CheckReport(rnd.label, not problems, rows, mismatch, rep.steps, seat, a.winner, rec_winner, sc, rec_sc,
                       tuple(problems), wall)


def describe(r: dict[str, Any]) -> str:
    """A chooser label for a ``list_rounds`` row: ``#3 · 2026-12-13 07:31 · heuristic:3 · win · 12.4 s``."""
    when = r["started_at"].replace("T", " ")[:16]
    extra = "" if r["replayable"] else " · no replay"
    return f"#{r['episode']} · {when} · {r['opponent']} · {r['outcome']} · {r['seconds']:.1f} s{extra}"
