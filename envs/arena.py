"""The shared arena base: a two-seat pymunk duel at a fixed 1/60 s physics step.

An arena is pure simulation. It knows its controller, its discrete action table
and its named observation features; it steps physics, reports game events and
decides the outcome. It draws nothing: ``render_state()`` hands plain numbers to
whoever draws (the viser scene, a test, a plot).

Conventions every arena follows:

- **Seeding.** ``reset(seed)`` rebuilds the pymunk space from scratch and takes all
  randomness from ``self.np_random``; the same seed and the same controls replay
  the same match bit for bit.
- **Seats.** Seat 0 and seat 1. Observations and controls are egocentric: seat 1
  sees (and steers in) the world rotated by 180 degrees about the arena centre,
  so a policy plays both seats the same way. ``to_world(seat, x, y)`` converts.
- **Steps.** ``step(c0, c1)`` advances one physics step (1/60 s). Policies decide
  every ``DECISION_INTERVAL`` physics steps (action repeat, 30 decisions/s); the
  Gymnasium and PettingZoo faces and the match loop do the repeating.
- **Outcome.** ``done``, ``winner`` (0, 1 or None for a draw) and ``end_cause``
  (``"kill"``, ``"ring_out"``, ``"goals"``, ``"timeout"``, ...). Running out of time
  ends the match in a draw unless the arena has a score to compare (soccer goals).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding

from envs.controls import ActionTable, Controller, ControlError
from envs.features import FeatureSpec

PHYSICS_DT = 1.0 / 60.0
DECISION_INTERVAL = 2  # physics steps per policy decision: 30 decisions/s


@dataclass(frozen=True)
class Event:
    """Something that happened in a physics step, in the game's words.

    ``seat`` is the seat that caused it (the shooter, the scorer, the pusher), or -1
    when nobody did (a timeout).
    """

    kind: str
    seat: int
    step: int
    detail: str = ""


EVENT_KINDS = ("shot", "hit", "kill", "goal", "ring_out", "timeout", "pickup", "kickoff", "reload")


class ArenaError(RuntimeError):
    """Misuse of an arena, such as stepping a finished match."""


class Arena(ABC):
    """Base class of the duels. Subclasses fill in the class variables and hooks.

    A **variant** (``tank-stationary``, ``soccer-sudden-death``) is a subclass registered
    under its own ``name``: match logs, the store, datasets and checkpoints know it by that
    name. Its ``family`` names the arena it varies, where what is written per kind of arena
    is shared: the scripted bots, reward terms and sets, drawings, key bindings. An arena
    that does not declare a family is its own.
    """

    name: ClassVar[str]
    family: ClassVar[str]  # the arena this one is a variant of; its own name unless declared
    version: ClassVar[int]
    # earlier versions with this version's physics (only the action table changed): their
    # recorded rounds, which log controller values, still replay
    replays_from: ClassVar[tuple[int, ...]] = ()
    controller: ClassVar[Controller]
    actions: ClassVar[ActionTable]
    features: ClassVar[FeatureSpec]
    DEFAULT_TIME_LIMIT: ClassVar[float]  # seconds of play before the match ends
    score_name: ClassVar[str] = "score"  # what ``score()`` counts, for reports ("goals", "health left")
    objective: ClassVar[str] = ""  # what a round asks of a seat, in a player's words (the web UI's Controls folder)
    end_causes: ClassVar[dict[str, str]] = {"timeout": "time ran out: a draw"}  # every end_cause here: its meaning
    control_docs: ClassVar[dict[str, str]] = {}  # control name -> what it does, signs included

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # a family is declared, never inherited: a subclass with a name of its own and no family
        # of its own is a new arena, not silently its parent's variant
        if "name" in vars(cls) and "family" not in vars(cls):
            cls.family = cls.name

    def __init__(self, time_limit: float | None = None):
        limit = self.DEFAULT_TIME_LIMIT if time_limit is None else float(time_limit)
        if not (limit > 0 and math.isfinite(limit)):
            raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
        if limit < PHYSICS_DT:  # a match needs one physics step (and observations divide by max_steps)
            raise ValueError(
                f"time_limit must be at least one physics step, {PHYSICS_DT:.4g} s (1/60), got {time_limit!r}"
            )
        self.time_limit = limit
        self.max_steps = int(round(limit / PHYSICS_DT))
        self.np_random, self.seed = seeding.np_random(None)
        self.step_count = 0
        self.done = True
        self.winner: int | None = None
        self.end_cause: str | None = None
        self.events: list[Event] = []  # events of the most recent step

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None) -> None:
        """Start a new match. Same seed, same starting state."""
        self.np_random, self.seed = seeding.np_random(seed)
        self.step_count = 0
        self.done = False
        self.winner = None
        self.end_cause = None
        self.events = []
        self._build()

    def step(self, controls_0, controls_1) -> list[Event]:
        """Advance one physics step with both seats' controls; return its events."""
        c0 = self.controller.validate(controls_0, "seat 0 controls")
        c1 = self.controller.validate(controls_1, "seat 1 controls")
        return self.step_trusted(c0, c1)

    def step_trusted(self, c0: np.ndarray, c1: np.ndarray) -> list[Event]:
        """``step`` without validation, for callers whose controls are known good."""
        if self.done:
            if self.end_cause is None:
                raise ArenaError(f"{self.name}: no match in progress; call reset() first")
            raise ArenaError(f"{self.name}: the match is over ({self.end_cause}); call reset()")
        self.events = []
        self.step_count += 1
        self._step(c0, c1)
        if not self.done and self.step_count >= self.max_steps:
            self._time_up()
        return self.events

    # ------------------------------------------------------------------ helpers for subclasses
    def emit(self, kind: str, seat: int, detail: str = "") -> None:
        self.events.append(Event(kind, seat, self.step_count, detail))

    def finish(self, winner: int | None, cause: str) -> None:
        self.done = True
        self.winner = winner
        self.end_cause = cause

    def _time_up(self) -> None:
        """Default: time running out is a draw. Arenas with a score override this."""
        self.emit("timeout", -1)
        self.finish(None, "timeout")

    @property
    def time_left(self) -> float:
        """Seconds of regular time left; 0 once the clock has run out (overtime included)."""
        return max(0.0, (self.max_steps - self.step_count) * PHYSICS_DT)

    @property
    def overtime_left(self) -> float | None:
        """Seconds of overtime left while play goes on past the clock (soccer's sudden death),
        else None. The HUD and the pictures show it; arenas without overtime never have any."""
        return None

    @staticmethod
    def to_world(seat: int, x: float, y: float) -> tuple[float, float]:
        """Egocentric (seat's frame) vector to world frame: seat 1 is rotated 180 degrees."""
        return (x, y) if seat == 0 else (-x, -y)

    to_seat = to_world  # a 180-degree rotation is its own inverse

    @staticmethod
    def angle_to_seat(seat: int, angle: float) -> float:
        return angle if seat == 0 else angle + math.pi

    # ------------------------------------------------------------------ what subclasses provide
    @abstractmethod
    def _build(self) -> None:
        """Create the pymunk space and the starting state from ``self.np_random``."""

    @abstractmethod
    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        """Apply controls, step physics once, emit events, call ``finish`` when decided."""

    @abstractmethod
    def observe(self, seat: int) -> np.ndarray:
        """The seat's egocentric observation: float32, ordered as ``features``."""

    @abstractmethod
    def score(self) -> tuple[float, float]:
        """The scoreboard for the HUD (health left, goals, ...), seat 0 then seat 1."""

    @abstractmethod
    def seat_status(self, seat: int) -> dict[str, float]:
        """Per-seat HUD values, e.g. ``{"health": 2, "ammo": 7}`` or ``{"boost": 0.4}``."""

    @abstractmethod
    def render_state(self) -> dict[str, Any]:
        """Everything a renderer needs, in world coordinates: plain floats and arrays."""
