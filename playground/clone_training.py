""""Train a bot from my recordings": ``playground train ARENA dagger`` in a background process.

The web UI starts one ``CloneTraining`` per click. It runs::

    python -m playground train ARENA dagger --demos DATASET --demos-root ROOT
        --out <models folder>/<player>_<arena>_clone.safetensors --no-progress --eval-games N --force

``dagger`` over recordings is behavioural cloning on the aggregate of what the person did:
the rounds they drove are demonstrations, and in "bot drives me" rounds the decisions where
they held the takeover key are corrections (DAgger labels, weighted 3x), while the bot's own
decisions there are not learnt from (``agents.bc.takeover_data``). Before this, the button ran
``bc`` over every recorded row, so the bot's driving in takeover rounds was cloned as if the
person had played it. The clone acts over the control combinations the person used
(``--action-table extracted``, the command's default).

in a subprocess (so the 60 Hz match loop never waits on it), reads its output line by
line on a thread, and exposes ``status()``: the stage (``starting`` > ``loading`` >
``training`` > ``evaluating`` > ``done`` / ``failed``), a progress fraction for a progress
bar (from the stage and elapsed time: BC prints no per-epoch lines), the last output line
and, on failure, the error the command printed. The checkpoint lands in the user's models
folder (``playground.opponents.models_dir()``), which the opponent dropdown lists.
"""

from __future__ import annotations

import os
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


def clone_path(player: str, arena: str, folder: Path | None = None) -> Path:
    """Where the clone of ``player`` in ``arena`` goes: ``<models>/<player>_<arena>_clone.safetensors``
    (``_clone``, not ``_bc``: it is trained with ``dagger``, and the file says what it is, a clone).

    The arena name stays in the file name so the opponent list offers it in that arena only."""
    name = sanitize_player(player).replace("-", "_")
    return (folder or models_dir()) / f"{name}_{arena}_clone.safetensors"


def train_command(arena: str, dataset_id: str, demos_root: Path | str | None, out: Path,
                  eval_games: int = DEFAULT_EVAL_GAMES) -> list[str]:
    return [sys.executable, "-m", "playground", "train", arena, "dagger", "--demos", dataset_id,
            "--demos-root", str(resolve_root(demos_root)), "--out", str(out), "--no-progress",
            "--eval-games", str(int(eval_games)), "--name", out.stem,
            "--force"]  # training the clone again replaces the last one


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
        self.on_done = on_done
        self.env = env
        self.stage = "starting"
        self.lines: deque[str] = deque(maxlen=40)
        self.returncode: int | None = None
        self.error = ""
        self.started = 0.0
        self.stage_started = 0.0
        self.finished = 0.0
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ running
    def start(self) -> CloneTraining:
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.started = self.stage_started = time.monotonic()
        env = {**os.environ, **(self.env or {}), "PYTHONUNBUFFERED": "1"}
        self._proc = subprocess.Popen(self.command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, text=True, env=env, bufsize=1)
        self._set_stage("loading")
        self._thread = threading.Thread(target=self._read, name="clone-training", daemon=True)
        self._thread.start()
        return self

    def _set_stage(self, stage: str) -> None:
        with self._lock:
            if STAGES.get(stage, 0) >= STAGES.get(self.stage, 0) and stage != self.stage:
                self.stage = stage
                self.stage_started = time.monotonic()

    def _read(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        for raw in proc.stdout:
            line = raw.rstrip()
            if not line:
                continue
            with self._lock:
                self.lines.append(line)
            if line.startswith(TRAINING_STARTS):
                self._set_stage("training")
            elif line.startswith("finished:"):
                self._set_stage("evaluating")  # printed after the evaluation; the summary follows
        rc = proc.wait()
        with self._lock:
            self.returncode = rc
            self.finished = time.monotonic()
            ok = rc == 0 and self.out.exists()
            if not ok:
                errors = [ln for ln in self.lines if "error" in ln.lower()]
                self.error = (errors[-1] if errors else (self.lines[-1] if self.lines else f"exit code {rc}"))[:300]
            self.stage = "done" if ok else "failed"
        if self.on_done is not None:
            try:
                self.on_done(self)
            except Exception:
                import traceback

                print("playground: clone training callback failed:", file=sys.stderr)
                traceback.print_exc()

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
            stage, rc, error = self.stage, self.returncode, self.error
        return {"stage": stage, "progress": self.progress(), "elapsed": self.elapsed(), "last_line": last,
                "returncode": rc, "error": error, "out": str(self.out), "dataset_id": self.dataset_id}
