"""A session's demonstrations: the rounds a person plays, decision by decision, into a Recorder.

``Session`` says when things happen (a round begins, a decision boundary passes, a physics
step runs, the round ends or is abandoned); this class turns that into the recorder's calls
and owns what lies between them: the decision still open, the tags given between rounds, and
the worker that writes finished rounds to disk off the 60 Hz loop, one at a time and in order.

A decision is recorded when the next one starts (or the round ends), with the events of the
physics steps in between; its ``info`` carries ``takeover`` (the person held the takeover key)
and ``assisted`` (a bot was driving then), since "bot drives me" can change mid-round.
Everything here runs on the session's loop thread, under its lock, except the commits.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from envs.arena import Arena
from playground.recorder import outcome_reward
from playground.serial_worker import SerialWorker


class RoundRecording:
    def __init__(self, recorder_factory: Callable[[str, str], Any] | None,
                 emit: Callable[..., None], submit: Callable[[Callable[[], None]], None]):
        self.factory = recorder_factory  # (arena name, player) -> playground.recorder.Recorder
        self._emit = emit  # the session's event emitter (loop thread)
        self._submit = submit  # the session's command queue (from the commit worker)
        self.on = False  # the person asked to record their rounds
        self.recorder = None
        self._pending = None  # (obs, controls, events, takeover, assisted) of the decision in progress
        self.seat = 0  # the seat the person plays in the round being recorded
        self._pending_tags: list[str] = []  # tags given between rounds: they go on the next one
        self.episodes_saved = 0
        self._commits = SerialWorker("demo-commit")  # finished rounds being written, in round order

    @property
    def this_round(self) -> bool:
        """The round on screen is being recorded (recording switched on mid-round starts with the next)."""
        return bool(self.on and self.recorder is not None and self.recorder.recording)

    @property
    def round_steps(self) -> int:
        return self.recorder.round_steps if self.recorder is not None and self.on else 0

    @property
    def commits_pending(self) -> int:
        return self._commits.pending

    def wait(self, timeout: float) -> bool:
        """Block until the rounds handed to the writer are on disk (or ``timeout`` passes)."""
        return self._commits.wait(timeout)

    def close(self, timeout: float) -> None:
        self._commits.wait(timeout)  # (a failing commit submits its error meanwhile)
        self._commits.close()

    # -------------------------------------------------------------- the round's life
    def begin(self, arena: Arena, arena_name: str, player: str, seed: int, opponent: str, assist: str | None,
              seat: int = 0) -> None:
        """A round starts with the person in ``seat`` (the session checks that the round is theirs)."""
        self._pending = None
        self.seat = seat
        if not self.on or self.factory is None:
            return
        try:
            rec = self.recorder
            if rec is None or rec.arena != arena_name or rec.player != player:
                rec = self.recorder = self.factory(arena_name, player)
            tags, self._pending_tags = self._pending_tags, []
            rec.begin_round(seed=seed, seat=seat, opponent=opponent, tags=tags, time_limit=arena.time_limit,
                            **({"assist": assist} if assist is not None else {}))
        except Exception as exc:
            self.on = False
            self.recorder = None
            self._emit("error", message=f"recording stopped: {exc}")

    def wants_decision(self) -> bool:
        """Whether a decision boundary matters to the recording: a decision is open, or a round is recorded."""
        return self._pending is not None or (self.recorder is not None and self.recorder.recording)

    def decision(self, arena: Arena, seat: int, controls: np.ndarray, takeover: bool, assisted: bool) -> None:
        """At a decision boundary: close the previous decision, open the next one (``seat``'s)."""
        if self._pending is not None:
            obs, c, events, tk, assisted_then = self._pending
            self.recorder.record(obs, c, info={"events": events, "step": arena.step_count, "takeover": tk,
                                               "assisted": assisted_then})
        self._pending = (arena.observe(seat), np.array(controls, np.float32), [], bool(takeover), bool(assisted))

    def log_step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        """The replay log: both seats' controls of the physics step about to run."""
        if self.recorder is not None and self.recorder.recording:
            self.recorder.log_step(c0, c1)

    def add_events(self, events: list) -> None:
        if self._pending is not None:
            self._pending[2].extend(events)

    def forget_decision(self) -> None:
        """The arena on screen changed under the open decision (a replay branch): drop it."""
        self._pending = None

    def end(self, arena: Arena, input_device: str | None = None) -> None:
        """The round ended: its last decision is recorded, with the outcome as its reward (+1 a
        win, -1 a loss of the person's seat), and the round goes to the writer. Every end of
        the match terminates the episode, a draw on time too: the clock is observed
        (``time_left``), as in the Gym env. ``input_device``: what the person drove with."""
        rec, pending = self.recorder, self._pending
        self._pending = None
        if rec is None or not rec.recording:
            return
        try:
            if pending is not None:
                obs, c, events, tk, assisted = pending
                rec.record(obs, c, reward=outcome_reward(arena, seat=self.seat), terminated=True, truncated=False,
                           info={"events": events, "step": arena.step_count, "takeover": tk, "assisted": assisted})
            final = arena.observe(self.seat)
            winner, cause, score = arena.winner, arena.end_cause, arena.score()  # the arena resets before the commit runs
        except Exception as exc:
            self._emit("error", message=f"recording failed: {exc}")
            rec.abort_round()
            return
        # taken off the recorder here, on the loop thread: the commit saves this round however
        # late it runs, and the next round (begun meanwhile) records on untouched
        rnd = rec.detach_round()
        if rnd is None:
            return
        if input_device:
            rnd.input_device = input_device

        def commit() -> None:  # off the 60 Hz loop, one at a time
            try:
                saved = rec.commit_round(rnd, final, winner=winner, end_cause=cause, score=score)
            except Exception as exc:
                message = f"could not save the demonstration: {exc}"  # (exc is unbound after the except)
                self._submit(lambda: self._emit("error", message=message))
                return
            if saved is not None:
                self.episodes_saved += 1  # this worker is its only writer

        self._commits.submit(commit)

    def abort(self, started: bool) -> None:
        """The round is dropped unsaved; a round that never ``started`` hands its tags to the next."""
        self._pending = None
        if self.recorder is not None:
            tags = self.recorder.abort_round()
            if not started:
                self._pending_tags = list(dict.fromkeys([*tags, *self._pending_tags]))

    # -------------------------------------------------------------- curation
    def discard_last(self, seconds: float) -> tuple[int, str]:
        """Drop the last ``seconds`` of game time from this round: (decisions dropped, why none)."""
        rec = self.recorder
        if not self.on or rec is None or rec.round_steps == 0 and self._pending is None:
            return 0, "nothing recorded in this round yet"
        n = rec.discard_last(float(seconds))
        if self._pending is not None:  # the decision in progress is within the last seconds too
            self._pending = None
            n += 1
        return n, ""

    def tag(self, tag: str, round_live: bool) -> bool:
        """Tag this round if it is being recorded and ``round_live``, else the next; True: this one."""
        rec = self.recorder
        if self.on and rec is not None and rec.recording and round_live:
            rec.tag(tag)
            return True
        if tag not in self._pending_tags:
            self._pending_tags.append(tag)
        return False

