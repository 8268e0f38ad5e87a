""""Train a bot from my recordings": ``playground train ARENA dagger`` in a background process.

The web UI starts one ``CloneTraining`` per click (``start_training``). It runs::

    python -m playground train ARENA dagger --demos DATASET --demos-root ROOT
        --out <models folder>/<player>_<arena>_clone.safetensors --no-progress --eval-games N --force

``dagger`` over recordings is behavioural cloning on the aggregate of what the person did:
the rounds they drove are demonstrations, and in "bot drives me" rounds the decisions where
they held the takeover key are corrections (DAgger labels, weighted 3x), while the bot's own
decisions there are not learnt from (``agents.demo_data.takeover_data``). Before this, the button ran
``bc`` over every recorded row, so the bot's driving in takeover rounds was cloned as if the
person had played it. The clone acts over the control combinations the person used
(``--action-table extracted``, the command's default).

in a subprocess (so the 60 Hz match loop never waits on it), reads its output line by
line on a thread, and exposes ``status()``: the stage (``starting`` > ``loading`` >
``training`` > ``evaluating`` > ``done`` / ``failed``), what the run is doing in the
command's words (``activity``: "fitting: 1,122 decisions", "evaluating: 10 games against
each of random, ..."), a progress fraction for a progress bar (from the stage and elapsed
time: BC prints no per-epoch lines), the last output line, on failure the error the command
printed, and once done the clone's evaluation games (``results``, from its metadata). The
checkpoint lands in the user's models folder (``playground.opponents.models_dir()``), which
the opponent dropdown lists; the clone it replaces is kept beside it as
``<player>_<arena>_clone.prev.safetensors`` (one generation: training again is one click,
and losing a clone that played well should not be).

The runs live here, not in a tab: ``start_training`` keeps the latest run per clone file, so
a reloaded tab of the same player finds its run (``latest_training``) and ``subscribe``s to
its end, and a run that ended while no tab was open is announced once (``claim_announcement``).
A server that stops stops its runs (``stop_trainings``), each putting back the clone it was
replacing, rather than leave them to write a clone no tab is told of.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from playground.opponents import models_dir
from playground.recorder import resolve_root, sanitize_player

REPO = Path(__file__).resolve().parent.parent
# rough share of the run each stage ends at (the bar moves within a stage with elapsed time)
STAGES = {"starting": 0.0, "loading": 0.05, "training": 0.15, "evaluating": 0.6, "done": 1.0, "failed": 1.0}
STAGE_SECONDS = {"starting": 4.0, "loading": 3.0, "training": 10.0, "evaluating": 15.0}  # typical durations
DEFAULT_EVAL_GAMES = 10
TRAINING_STARTS = ("behavioural cloning on", "DAgger from takeover labels on")  # the command's first line
EVALUATION_STARTS = "evaluating:"  # printed (indented) once the net is fitted and saved, before the games
ACTIVITY = {"starting": "starting", "loading": "loading your recordings", "training": "fitting",
            "evaluating": "evaluating", "done": "done", "failed": "failed"}


def clone_path(player: str, arena: str, folder: Path | None = None) -> Path:
    """Where the clone of ``player`` in ``arena`` goes: ``<models>/<player>_<arena>_clone.safetensors``
    (``_clone``, not ``_bc``: it is trained with ``dagger``, and the file says what it is, a clone).

    The arena name stays in the file name so the opponent list offers it in that arena only."""
    name = sanitize_player(player).replace("-", "_")
    return (folder or models_dir()) / f"{name}_{arena}_clone.safetensors"


def previous_clone_path(out: Path) -> Path:
    """Where the clone a new training replaces is kept: ``<player>_<arena>_clone.prev.safetensors``
    (still named for its arena, so the opponent list offers it there too)."""
    return out.with_name(f"{out.stem}.prev{out.suffix}")


def clock_time(timestamp: float) -> str:
    """"14:02" today, "2024-05-03 14:02" before: when a clone was trained, as a person reads it."""
    when = time.localtime(timestamp)
    today = time.localtime()
    return time.strftime("%H:%M" if when[:3] == today[:3] else "%Y-%m-%d %H:%M", when)


def results_text(results: dict[str, dict]) -> str:
    """The evaluation in one line: "random 2-0-0, heuristic:1 1-0-1 (W-D-L of 2 games each)"."""
    if not results:
        return ""
    parts = [f"{opp} {r.get('wins', 0)}-{r.get('draws', 0)}-{r.get('losses', 0)}" for opp, r in results.items()]
    games = {int(r.get("games", 0)) for r in results.values()}
    each = f" of {games.pop()} games each" if len(games) == 1 else ""
    return ", ".join(parts) + f" (W-D-L{each})"


def train_command(arena: str, dataset_id: str, demos_root: Path | str | None, out: Path,
                  eval_games: int = DEFAULT_EVAL_GAMES) -> list[str]:
    return [sys.executable, "-m", "playground", "train", arena, "dagger", "--demos", dataset_id,
            "--demos-root", str(resolve_root(demos_root)), "--out", str(out), "--no-progress",
            "--eval-games", str(int(eval_games)), "--name", out.stem,
            "--force"]  # training the clone again replaces the last one (``CloneTraining`` keeps it as .prev first)


class CloneTraining:
    """One background ``playground train ... dagger`` run. Thread-safe ``status()``."""

    def __init__(self, arena: str, player: str, dataset_id: str, demos_root: Path | str | None = None, *,
                 out: Path | None = None, eval_games: int = DEFAULT_EVAL_GAMES,
                 on_done: Callable[[CloneTraining], None] | None = None, env: dict | None = None):
        self.arena = arena
        self.player = player
        self.dataset_id = dataset_id
        self.out = Path(out) if out is not None else clone_path(player, arena)
        self.command = train_command(arena, dataset_id, demos_root, self.out, eval_games)
        self.env = env
        self.stage = "starting"
        self.activity = ACTIVITY["starting"]
        self.lines: deque[str] = deque(maxlen=40)
        self.returncode: int | None = None
        self.error = ""
        self.results: dict[str, dict] = {}  # opponent -> wins, draws, losses, games, win_rate (the checkpoint's evaluation)
        self.started = 0.0
        self.stage_started = 0.0
        self.finished = 0.0
        self.finished_at = 0.0  # wall clock, for "trained at 14:02"
        self.replaced: Path | None = None  # where the clone this run replaces was kept
        self.replaced_at = 0.0  # when that clone was trained (its file's time)
        self.announced = False  # someone was told it ended (a tab's notice)
        self._ended = False  # the end was handed to every listener
        self._listeners: list[Callable[[CloneTraining], object]] = [on_done] if on_done is not None else []
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ running
    def start(self) -> CloneTraining:
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self._keep_previous()
        self.started = self.stage_started = time.monotonic()
        self._wall_started = time.time() - 1.0  # (file times are wall clock; a second's slack for coarse ones)
        env = {**os.environ, **(self.env or {}), "PYTHONUNBUFFERED": "1"}
        self._proc = subprocess.Popen(self.command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, text=True, env=env, bufsize=1)
        self._set_stage("loading")
        self._thread = threading.Thread(target=self._read, name="clone-training", daemon=True)
        self._thread.start()
        return self

    def _keep_previous(self) -> None:
        """Copy the clone this run will overwrite (``--force``) to ``.prev``: copied, not moved,
        so a run that fails leaves the opponent list as it was."""
        try:
            self.replaced_at = self.out.stat().st_mtime
        except OSError:
            return  # no earlier clone
        prev = previous_clone_path(self.out)
        shutil.copy2(self.out, prev)  # (copy2 keeps its time: "your clone of 14:02")
        self.replaced = prev

    def _undo_partial_write(self) -> None:
        """A run that failed after saving its net (stopped in its evaluation, say) leaves an
        unmeasured clone at ``out``: put the one it replaced back, or remove it if there was none,
        so a failed run leaves the Opponent list as it was."""
        try:
            written = self.out.stat().st_mtime
        except OSError:
            return  # nothing written
        if self.replaced is not None and written != self.replaced_at:
            shutil.copy2(self.replaced, self.out)
        elif self.replaced is None and written >= self._wall_started:
            self.out.unlink(missing_ok=True)

    def _set_stage(self, stage: str, activity: str | None = None) -> None:
        with self._lock:
            if STAGES.get(stage, 0) >= STAGES.get(self.stage, 0) and stage != self.stage:
                self.stage = stage
                self.stage_started = time.monotonic()
                self.activity = activity or ACTIVITY.get(stage, stage)

    def _read(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        for raw in proc.stdout:
            line = raw.rstrip()
            if not line:
                continue
            with self._lock:
                self.lines.append(line)
            text = line.strip()
            if text.startswith(TRAINING_STARTS):
                decisions = re.search(r": ([\d,]+) decisions", text)
                self._set_stage("training", f"fitting: {decisions.group(1)} decisions" if decisions else None)
            elif text.startswith(EVALUATION_STARTS):  # "evaluating: 10 games against each of ... (pairs on seeds ...)"
                self._set_stage("evaluating", text.split(" (", 1)[0])
        rc = proc.wait()
        ok = rc == 0 and self.out.exists()
        if not ok:
            self._undo_partial_write()
        results = self._read_results() if ok else {}
        if not ok and rc != 0:  # the run's own output (a traceback, say) is what its error line points at
            print(f"playground: training {self.out.name} failed (exit {rc}); the last of its output:\n  "
                  + "\n  ".join(list(self.lines)), file=sys.stderr, flush=True)
        with self._lock:
            self.returncode = rc
            self.finished = time.monotonic()
            self.finished_at = time.time()
            if not ok:
                errors = [ln for ln in self.lines if "error" in ln.lower()]
                error = (errors[-1] if errors else (self.lines[-1] if self.lines else f"exit code {rc}"))[:300]
                self.error = error.replace("the traceback above", "the traceback in the terminal running playground")
            self.results = results
            self.stage = "done" if ok else "failed"
            self.activity = ACTIVITY[self.stage]
        self._tell_listeners()

    def _read_results(self) -> dict[str, dict]:
        """The clone's evaluation games, as the command recorded them in its metadata."""
        try:
            from agents.checkpoint import read_metadata
            from agents.evaluation import REFERENCE_OPPONENTS

            evaluation = read_metadata(self.out).get("evaluation") or {}
            order = {opp: i for i, opp in enumerate(REFERENCE_OPPONENTS)}  # weakest first, as the command prints them
            return {opp: {k: r[k] for k in ("wins", "draws", "losses", "games", "win_rate") if k in r}
                    for opp, r in sorted(evaluation.items(), key=lambda kv: order.get(kv[0], len(order)))
                    if isinstance(r, dict)}
        except Exception as exc:  # the clone still plays; only its numbers are not shown
            print(f"playground: cannot read the evaluation of {self.out}: {exc}", file=sys.stderr)
            return {}

    def _tell_listeners(self) -> None:
        """Hand the end to every listener, also to one that subscribed while the others ran."""
        told, i = False, 0
        while True:
            with self._lock:
                if i >= len(self._listeners):
                    self._ended = True
                    self.announced = self.announced or told
                    return
                listener = self._listeners[i]
            i += 1
            try:
                told = bool(listener(self)) or told
            except Exception:
                import traceback

                print("playground: clone training callback failed:", file=sys.stderr)
                traceback.print_exc()

    def subscribe(self, listener: Callable[[CloneTraining], object]) -> bool:
        """Call ``listener(self)`` when the run ends (a true return: it told someone); False, and
        no call, if the run has ended already."""
        with self._lock:
            if self._ended:
                return False
            self._listeners.append(listener)
            return True

    def claim_announcement(self) -> bool:
        """True once, for the first caller, when the run has ended and no listener told anyone
        (every tab that watched it had closed): that caller tells the person."""
        with self._lock:
            if not self._ended or self.announced:
                return False
            self.announced = True
            return True

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the run ends; True if it did within ``timeout``."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def cancel(self) -> None:
        proc = self._proc
        if proc is not None and proc.poll() is None:
            proc.terminate()

    # ------------------------------------------------------------------ reading
    @property
    def running(self) -> bool:
        return self.stage not in ("done", "failed")

    def elapsed(self) -> float:
        end = self.finished or time.monotonic()
        return max(0.0, end - self.started) if self.started else 0.0

    def progress(self) -> float:
        """0..1 for a progress bar: the stage's start share plus elapsed time within it."""
        with self._lock:
            stage, since = self.stage, time.monotonic() - self.stage_started
        if stage in ("done", "failed"):
            return 1.0
        order = list(STAGES)
        lo = STAGES[stage]
        hi = STAGES[order[order.index(stage) + 1]]
        typical = STAGE_SECONDS.get(stage, 10.0)
        frac = since / (since + typical)  # approaches the next stage, never reaches it
        return min(0.99, lo + (hi - lo) * frac)

    def status(self) -> dict:
        with self._lock:
            last = self.lines[-1] if self.lines else ""
            stage, activity, rc, error, results = self.stage, self.activity, self.returncode, self.error, dict(self.results)
        return {"stage": stage, "activity": activity, "progress": self.progress(), "elapsed": self.elapsed(),
                "last_line": last, "returncode": rc, "error": error, "results": results, "out": str(self.out),
                "dataset_id": self.dataset_id, "player": self.player, "arena": self.arena,
                "replaced": str(self.replaced) if self.replaced else None}


# the latest run per clone file in this process: a tab reloaded mid-run finds it here
_latest: dict[str, CloneTraining] = {}
_latest_lock = threading.Lock()


class AlreadyTraining(RuntimeError):
    def __init__(self, run: CloneTraining):
        super().__init__(f"{run.out.name} is being trained already")
        self.run = run


def start_training(arena: str, player: str, dataset_id: str, demos_root: Path | str | None = None,
                   **kwargs) -> CloneTraining:
    """Start a ``CloneTraining`` and keep it as its clone file's latest run; ``AlreadyTraining``
    if a run for that file (this player in this arena) is still going, from any tab."""
    run = CloneTraining(arena, player, dataset_id, demos_root, **kwargs)
    key = str(run.out)
    with _latest_lock:  # (check and start under one lock: two tabs' clicks start one run)
        current = _latest.get(key)
        if current is not None and current.running:
            raise AlreadyTraining(current)
        run.start()
        _latest[key] = run
    return run


def latest_training(out: Path) -> CloneTraining | None:
    """The latest run (going or ended) started with ``start_training`` for the clone file ``out``."""
    with _latest_lock:
        return _latest.get(str(out))


def stop_trainings(timeout: float = 10.0) -> list[CloneTraining]:
    """Stop every run still going (the server is stopping) and wait for each to put back the
    clone it was replacing, so a stopped server leaves no half-measured clone behind; the runs
    it stopped."""
    with _latest_lock:
        going = [run for run in _latest.values() if run.running]
    for run in going:
        run.cancel()
    for run in going:
        run.wait(timeout)
    return going
