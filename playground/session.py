"""One tab's match: two seats, best-of-N rounds, countdown, pause, rematch, opponent switching.

A ``Session`` is plain Python with no UI in it. ``tick()`` advances it by one physics step
(1/60 s of game time): countdowns and result pauses are counted in ticks too, so a test
can drive a whole match by calling ``tick()`` in a loop as fast as the CPU allows, and
what it sees is exactly what a person plays. A browser tab paces it with
``playground.session_runner.SessionRunner``.

Sides and seats: my side (``me``) is the person at this tab (a ``pilot``, anything with
``controls()``) or, when spectating, a bot; their side (``them``) is a bot or another tab's pilot
(human vs human). ``sides`` says which arena seat my side plays: ``swap`` (the person's rounds
alternate seats, across matches too, in pairs on one seed: seats are not alike in every arena, so
the tallies stay fair), or always
``0`` or ``1``; ``mine`` is the seat of the round on screen (a watched bot always plays seat 0).
Round results count sides, so a match's score is the person's whatever seat each round gave
them; the snapshot and the events give them in seats, as the round on screen sits. A pilot's
controls are read every physics tick, so input latency stays under one tick; a bot decides
every ``DECISION_INTERVAL`` ticks and its action repeats in between, as in headless play.

Takeover ("bot drives me", ``set_assist``): a pilot seat can carry a bot that drives it;
while the pilot holds its takeover key (``pilot.takeover``) the person's controls drive
instead, and the recorded decisions are flagged ``takeover=True`` (corrective labels);
every decision also records ``assisted`` (a bot was driving then), since it can be switched mid-round.
A round the bot drove any part of is recorded for training but not tallied: its result is
not the person's alone.
Curation while recording: ``discard_last(seconds)`` and ``tag_round(tag)``. While recording,
every physics step's executed controls (both seats) go to the recorder's replay log.

Replay branch ("play from here", ``branch``): a replayed arena re-simulated to some frame
becomes the match's arena and one round plays on from it, me in my recorded seat against a
chosen bot; such rounds are neither tallied nor recorded.

Blind sessions (``start_blind``, ``playground.blind.BlindRun``): the run chooses their side
before every round (a bot of its schedule, or the joined person's pilot), every scheduled
round is played (no early end on a majority), the next round waits while the run says so
(an unanswered "human or bot?", a person round with nobody joined), and events carry no
opponent names. When the schedule is done the opponent from before comes back; a command
that changes who plays (opponent, arena, spectating, ``seat_remote_pilot``) ends the blind
session first. A tab joining or leaving goes through ``blind_guest``, which decides on the
loop thread whether a run is on (it may start or end in the same tick). One run at a time:
a second ``start_blind`` is refused. Every ``games`` row written while a run is on is
flagged blind (``BlindRun.link_games``); a stop ends it "stopped", ``close`` "abandoned".

Everything that changes the match from outside (GUI callbacks, other threads) goes through
the command queue and is applied at the start of the next tick under the session lock.
"""

from __future__ import annotations

import json
import math
import queue
import sys
import threading
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from agents.checkpoint import OtherArenaError
from agents.policy import Policy
from agents.specs import PolicySpecError, make_policy
from agents.stoppable_calls import BotStopped, StoppableCalls
from envs.arena import DECISION_INTERVAL, PHYSICS_DT, Arena
from envs.registry import UnknownArenaError, arena_class
from playground.bot_versions import file_version
from playground.conditions import conditions_text
from playground.errors import first_line, log
from playground.opponents import short_name
from playground.round_recording import RoundRecording
from playground.store import HUMAN_PREFIX

TICK_HZ = 60
DEFAULT_BEST_OF = 5
COUNTDOWN_SECONDS = 3.0
RESULT_SECONDS = 2.5  # the round result stays on screen this long before the next countdown
SPECTATE_SPEEDS = (1, 2, 4)  # physics ticks per paced tick
# the seat a person plays: swapped every round (seats are not alike: shooter's seat 1 wins 57% of
# heuristic:5's mirror games to seat 0's 37%), or always seat 0 or seat 1
SIDES = ("swap", "0", "1")
DEFAULT_OPPONENT = "heuristic:3"  # the bot a new tab meets, and the placeholder when a seat needs one
SPECTATOR_BOT = "heuristic:5"  # the bot that takes seat 0 when a tab spectates without naming one
#: what becomes of a round a switch, a rematch or a reload cuts short, as the tab says it
ABANDONED_NOTE = "The round is stored as abandoned: it counts in neither the match nor your W-D-L."
# a decision every 2 ticks of 16.7 ms, which also step physics and draw: a bot slower than this
# per decision (median) makes the game fall behind real time
SLOW_DECISION_SECONDS = 0.008
SLOW_CHECK_DECISIONS = 30  # a second of decisions: enough for a median, soon enough to be useful


def _without_spec(exc: Exception, spec: str) -> str:
    """An error's text without the spec it starts with (``py:`` errors name theirs), since
    the line that reports it names the spec already."""
    text = str(exc)
    return text[len(repr(spec)) + 2:] if text.startswith(f"{spec!r}: ") else text


def _bot_error_text(exc: Exception) -> str:
    """A bot's error as the user reads it: our own errors say it all; others get their type. The
    first line is the notice's; the traceback below it is for the terminal (a ``py:`` bot's error
    carries its own, the user's frames only)."""
    if isinstance(exc, (PolicySpecError, BotStopped)):
        return str(exc)
    first = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
    return first + "\n" + "".join(traceback.format_exception(exc)).rstrip()


class _BotRaised(Exception):
    """A seat's bot raised while deciding (carried out of the seat loop to ``_bot_failed``)."""

    def __init__(self, index: int, error: Exception | BotStopped):
        super().__init__(index, error)
        self.index, self.error = index, error


class Pilot(Protocol):
    def controls(self) -> np.ndarray: ...


class Viewer(Protocol):
    """Something that shows a session: the viser tab(s). Called from the session's loop thread."""

    def on_frame(self, session: Session, render_state: dict[str, Any]) -> None: ...

    def on_event(self, session: Session, kind: str, data: dict[str, Any]) -> None: ...


@dataclass
class Seat:
    kind: str  # "pilot" or "bot"
    name: str  # player name (pilot) or policy spec (bot)
    pilot: Pilot | None = None
    policy: Policy | None = None  # a bot seat's policy, or the bot that drives a pilot seat ("bot drives me")
    last: np.ndarray | None = None  # a bot's repeated action
    taking_over: bool = False  # a driven pilot seat: the person holds the takeover key this decision
    # the file digest of the bot in this seat as loaded (``bot_versions``): a bot seat's, what its
    # rounds are stamped with, or my takeover driver's, so a rewritten file drives from the next round
    version: str | None = None
    unloadable: str | None = None  # the digest of a changed file that failed to load (said once, not every round)

    def __post_init__(self) -> None:
        if self.kind == "bot":
            self.version = file_version(self.name)

    @property
    def assisted(self) -> bool:
        return self.kind == "pilot" and self.policy is not None

    @property
    def opponent_name(self) -> str:
        """This seat as the store names an opponent: a bot's spec, a person as ``human:NAME``."""
        return self.name if self.kind == "bot" else HUMAN_PREFIX + self.name


class Session:
    """A match between two seats in one arena. Thread-safe: commands queue, ``tick()`` applies."""

    def __init__(
        self,
        arena_name: str = "tank",
        *,
        opponent: str = DEFAULT_OPPONENT,
        pilot: Pilot | None = None,
        player: str = "guest",
        best_of: int = DEFAULT_BEST_OF,
        play_all: bool = False,
        rematch_on_key: bool = True,
        round_seconds: float | None = None,
        countdown: float = COUNTDOWN_SECONDS,
        result_seconds: float = RESULT_SECONDS,
        store=None,
        seed: int | None = None,
        policy_factory: Callable[[str, str], Policy] = make_policy,
        recorder_factory: Callable[[str, str], Any] | None = None,
        wait_for_pilot: bool = False,
        sides: str = "0",
    ):
        if best_of < 1:
            raise ValueError(f"best_of must be at least 1, got {best_of}")
        if round_seconds is not None and not (round_seconds > 0 and math.isfinite(round_seconds)):
            raise ValueError(f"round_seconds must be a positive number, got {round_seconds}")
        if sides not in SIDES:
            raise ValueError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")
        self.lock = threading.RLock()
        self.bot_calls = StoppableCalls()  # the loop's calls into bots: a stuck one is stopped (playground.stall_watch)
        self._commands: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self.policy_factory = policy_factory
        self.store = store
        self.best_of = int(best_of)
        self.play_all = bool(play_all)  # play every one of the best_of rounds, even once the match is decided
        self.rematch_on_key = bool(rematch_on_key)  # after a match a fresh press starts the next (else only Rematch)
        self.round_seconds = round_seconds
        self.countdown_ticks = max(0, int(round(countdown * TICK_HZ)))
        self.result_ticks = max(1, int(round(result_seconds * TICK_HZ)))
        self.rng = np.random.default_rng(seed)
        self.viewers: list[Viewer] = []
        self.player = player or "guest"
        self.pilot = pilot
        self.paused = False
        self.speed = 1
        self.ticks = 0  # session ticks ever run
        self.last_events: list = []  # arena events of the newest physics step
        self.recent_events: deque = deque(maxlen=64)  # (tick, kind, seat) for tests and the HUD
        self.last_goal: tuple[int, int] | None = None  # (arena step, scorer) of this round's latest goal, for the HUD
        self.round_abandoned = False  # the round on screen was cut off (a blind session's person left)
        self.rounds_recorded = 0
        # rounds the store refused (a full disk, a locked file): (row, blind run), stored again
        # before each later round and at close, so a freed disk loses none of them
        self.unstored_rounds: list[tuple[dict, Any]] = []
        self.closed = False
        self.pending_opponent: tuple[str, Policy] | None = None
        self._pending_version: tuple[Policy | None, str | None] = (None, None)  # the queued bot's file as loaded
        self.pending_player: str | None = None  # a name given during a recorded round, for the next one
        self.blind = None  # a playground.blind.BlindRun choosing their side round by round, or None
        self._before_blind: tuple[Seat, int] | None = None  # their side and best_of to restore after it
        self._best_of_next: int | None = None  # best_of from before a blind session, for the next match
        self.last_game_id: int | None = None  # store row of my side's newest recorded round
        # demonstrations (playground.recorder): off until ``set_recording(True)``
        self.rec = RoundRecording(recorder_factory, self._emit, self.submit)
        self.branched: str | None = None  # "play from here": the replayed round this match continues
        self._bot_before_friend = DEFAULT_OPPONENT  # the bot a joining friend took the other side from
        # [my side, theirs], my seat, and the queued opponent switch from before a branch
        self._pre_branch: tuple[list[Seat], int, tuple[str, Policy] | None] = ([], 0, None)
        self.arena_name = arena_name
        self.arena: Arena = self._new_arena(arena_name)
        opp = self.policy_factory(opponent, arena_name)
        # my side (this tab's pilot, or the bot it watches) and theirs; ``mine`` is the seat my side
        # sits in this round (``sides``), ``seats`` the two in seat order
        self.sides = sides
        self.mine = 0
        # (seat, seed) of the person's last round played here (out, or cut off mid-play): swap takes
        # the other seat next, and a seat-1 round replays the seat-0 round before it (a pair)
        self._last_turn: tuple[int, int] | None = None
        self.me = self._pilot_seat() if pilot is not None else self._bot_seat(SPECTATOR_BOT, arena_name)
        self.them = Seat("bot", opp.spec, policy=opp)
        # the first round waits for the person's first key, stick or touch, and so does the replay
        # of a round nobody played (``_nobody_played``: not counted, tallied or recorded): a tab
        # left open while its pilot reads the controls must not lose rounds that count in the tallies
        self.wait_for_pilot = bool(wait_for_pilot)
        self.waiting = bool(wait_for_pilot and pilot is not None)
        self.idle_paused = False  # waiting again after a round nobody played
        self.input_this_round = False  # a pilot pressed, touched or held a control since the round began
        self._round_presses = 0
        self._presses_seen: dict[int, int] = {}  # id(PilotInput) -> its presses at the last look
        self._decision_seconds: tuple[list[float], list[float]] = ([], [])  # per seat, this round's bot decisions
        self._slow_said: set[str] = set()  # bots already reported slow
        self._pressed_since_last_look()  # keys before this session do not start it
        self._new_match()

    # ------------------------------------------------------------------ building blocks
    def _new_arena(self, name: str) -> Arena:
        return arena_class(name)(time_limit=self.round_seconds)

    def _pilot_seat(self) -> Seat:
        return Seat("pilot", self.player, pilot=self.pilot)

    def _bot_seat(self, spec: str, arena_name: str) -> Seat:
        p = self.policy_factory(spec, arena_name)
        return Seat("bot", p.spec, policy=p)

    @property
    def seats(self) -> list[Seat]:
        """The two seats in seat order (the arena's): mine is ``self.mine``."""
        return [self.me, self.them] if self.mine == 0 else [self.them, self.me]

    def _my_seat_this_round(self) -> int:
        """Where my side sits in the round starting now: a bot I watch in seat 0; a pilot as
        ``sides`` says. ``swap`` alternates over the person's rounds in this tab, across matches
        (a match restarting at round 1 would hand seat 0 the extra round of every odd-length
        match); in a blind session each hidden opponent's rounds alternate (``BlindRun.person_seat``)."""
        if self.me.kind != "pilot" or self.sides == "0":
            return 0
        if self.sides == "1":
            return 1
        if self.blind is not None:
            return self.blind.person_seat()
        return 0 if self._last_turn is None else 1 - self._last_turn[0]

    def _count_seat_turn(self) -> None:
        """A round of the person's own was played out or cut off mid-play: the next one takes the other seat."""
        if self.me.kind == "pilot" and not self.branched:
            self._last_turn = (self.mine, self.round_seed)

    def _side_of(self, seat: int | None) -> int | None:
        """The side (0 mine, 1 theirs) sitting in ``seat`` this round (None stays None: a draw)."""
        return None if seat is None else (0 if seat == self.mine else 1)

    @property
    def opponent(self) -> str:
        return self.them.name

    @property
    def conditions(self) -> str:
        """How this server's rounds differ from the arena's own (``serve --round-seconds``), as
        the store keeps it: the tallies count such rounds apart (``playground.conditions``)."""
        return conditions_text(self.arena_name, time_limit=self.round_seconds)

    @property
    def spectating(self) -> bool:
        return self.me.kind == "bot"

    def _new_match(self) -> None:
        self._unbranch()
        if self._best_of_next is not None:  # after a blind session (its result stays on screen until now)
            self.best_of, self._best_of_next = self._best_of_next, None
        self.match_id = uuid.uuid4().hex
        self.idle_paused = False  # (a pause for a round nobody played is the old match's)
        self.round_index = 0  # rounds started in this match
        self.round_results: list[int | None] = []  # winner side per finished round (0 mine, 1 theirs)
        self.match_winner: int | None = None
        self._start_round()

    def _start_round(self) -> None:
        self._apply_pending_player()  # (renamed during the last round)
        if self.blind is not None:  # blind: the schedule says who plays the other side this round
            self.them, self.match_id = self.blind.seat()
            # and which round it is: one played again (the person had left) keeps its number
            self.round_index = self.blind.position + 1
        else:
            self.round_index += 1
        self.mine = self._my_seat_this_round()
        self.bot_drove = False  # a takeover bot drove my seat at some point of this round
        self.input_this_round, self._round_presses = False, self._pilot_presses()
        # swapped seats come in pairs on one seed, as headless games do: the round in seat 1
        # replays the start of the seat-0 round before it, so neither seat gets the luckier start
        # (in a blind session, the same hidden opponent's rounds pair up: ``BlindRun.round_seed``)
        fresh = int(self.rng.integers(2**31 - 1))
        last = self._last_turn
        if self.blind is not None:
            self.round_seed = self.blind.round_seed(fresh) if self.sides == "swap" and self.me.kind == "pilot" else fresh
        elif self.sides == "swap" and self.mine == 1 and last is not None and last[0] == 0:
            self.round_seed = last[1]
        else:
            self.round_seed = fresh
        self.arena.reset(self.round_seed)
        for i, seat in enumerate(self.seats):
            seat.last = None
            if seat.policy is not None:
                # (a blind session's hidden bot is not announced: "Bot reloaded" would say it is one)
                quiet = self.blind is not None and seat is self.them
                try:
                    reloaded = self._reload_if_changed(seat.policy, quiet=quiet)
                except BotStopped as exc:  # its edited file's make_bot (or top level) never returned
                    if self._bot_failed(i, exc):
                        return
                    continue
                if reloaded and seat.kind == "bot":
                    seat.version = file_version(seat.name)  # the new code plays from here
                    if self.blind is not None:  # (the schedule hands out the bot, and its version, each round)
                        self.blind.reloaded(seat.policy, seat.policy, seat.version)
                elif not hasattr(seat.policy, "reload_if_changed"):
                    self._reload_changed_file(seat, quiet)
                try:
                    # (seeded by side, not seat: a bot draws the same style in both rounds of a pair)
                    self.bot_calls.run(seat.policy.reset, self.round_seed + 1 + (seat is self.them), label="reset")
                except (Exception, BotStopped) as exc:  # noqa: BLE001 - a bot's own bug; the match goes on without it
                    if self._bot_failed(i, exc):
                        return  # (a new match started, and with it this round afresh)
        self.phase = "countdown" if self.countdown_ticks else "playing"
        self.phase_ticks = self.countdown_ticks
        self.last_events = []
        self.last_goal = None
        self.round_abandoned = False
        for times in self._decision_seconds:
            times.clear()
        self._rec_begin()
        self._emit("round_start", round=self.round_index, of=self.best_of, seat=self.mine)

    def _reload_if_changed(self, policy: Policy, quiet: bool = False) -> bool:
        """A bot written in Python (``py:``) whose file changed plays its new version from this
        round on; one that no longer loads keeps the old one. Either way the tab is told (with
        ``quiet``, only the server log). Returns whether the new version was loaded."""
        reload = getattr(policy, "reload_if_changed", None)
        outcome = self.bot_calls.run(reload, label="reload") if reload is not None else None  # (BotStopped: the caller's)
        if outcome is None:
            return False
        reloaded, message = outcome
        if quiet:
            print(f"playground: {message}", file=sys.stderr, flush=True)
            return reloaded
        self._emit("notice", title="Bot reloaded" if reloaded else "Bot not reloaded", message=message,
                   color="blue" if reloaded else "yellow")
        return reloaded

    def _reload_changed_file(self, seat: Seat, quiet: bool) -> None:
        """A checkpoint (or ensemble, SB3 zip) rewritten since it was loaded (``train --force``,
        a copy over it) plays its new file from this round, so a round is stamped with the
        version that played it. A new file that does not load leaves the old net playing, and
        the tab is told: its rounds then count for no version the tallies still count."""
        spec = seat.name if seat.kind == "bot" else seat.policy.spec  # (a pilot seat: my takeover driver)
        now = file_version(spec)
        if seat.version is None or now is None or now in (seat.version, seat.unloadable):
            return
        try:
            policy = self.policy_factory(spec, self.arena_name)
        except Exception as exc:  # noqa: BLE001 - a truncated copy, another arena's net: said, not fatal
            seat.unloadable = now
            title, message = "Bot not reloaded", (
                f"{short_name(spec)} changed on disk, and its new file cannot be used ({first_line(exc)}); "
                + ("the one loaded before plays on, and its rounds do not count in the tallies (they count the file "
                   "as it is now). " if seat.kind == "bot" else "the one loaded before drives on. ")
                + "Once the file is whole again, it is loaded at the next round.")
        else:
            if self.blind is not None and seat.kind == "bot":  # (its schedule hands out the bot again each round)
                self.blind.reloaded(seat.policy, policy, now)
            seat.policy, seat.version = policy, now
            title, message = "Bot reloaded", (f"{short_name(spec)} changed on disk: its new file "
                                              f"{'plays' if seat.kind == 'bot' else 'drives'} from this round.")
        if quiet:
            print(f"playground: {title}: {message}", file=sys.stderr, flush=True)
        else:
            self._emit("notice", title=title, message=message, color="blue" if title == "Bot reloaded" else "yellow")

    def _bot_failed(self, index: int, exc: Exception) -> bool:
        """The bot in seat ``index`` (or driving it) raised: a user's ``py:`` bot with a bug, a
        checkpoint that misbehaves. The round is abandoned (stored as such: no win, loss or
        draw for anyone), since it was not played out.
        A seat-1 or spectated bot is replaced by a built-in one in a new match; a takeover
        driver is switched off. The event carries the whole message (the user's traceback).
        Returns whether a new match was started."""
        seat = self.seats[index]
        failing = seat.policy
        spec = failing.spec if failing is not None else seat.name
        message = _bot_error_text(exc)
        if seat.kind == "pilot":  # my takeover driver: my keys drive again, the round goes on
            seat.policy, seat.last, seat.taking_over = None, None, False
            if self.branched and self._pre_branch[0]:
                self._pre_branch[0][0].policy = None  # nor after the branch (its first seat is my side's)
            self._emit("bot_failed", spec=spec, message=message, replaced_by=None)
            self._emit("assist", spec=None)
            return False
        self._abandon_round()  # (leaves a branch: the seats from before it are back)
        self._drop_blind()  # (ends a blind session: its seats from before, a joined friend, are back)
        if self.pending_opponent is not None and self.pending_opponent[0] == spec:
            self.pending_opponent = None
        # the failing bot may sit elsewhere now, or nowhere (it was the branch's or the blind
        # session's): only a seat it still holds gets a built-in bot; a person keeps theirs
        where = next((side for side, st in enumerate((self.me, self.them)) if st.kind == "bot" and st.policy is failing), None)
        fallback = None
        if where is not None:
            fallback = SPECTATOR_BOT if where == 0 else DEFAULT_OPPONENT
            if fallback == spec:
                fallback = "random"
            if where == 0:
                self.me = self._bot_seat(fallback, self.arena_name)
            else:
                self.them = self._bot_seat(fallback, self.arena_name)
        self._emit("bot_failed", spec=spec, message=message, replaced_by=fallback or self.them.name)
        if where == 0:
            self._emit("spectate", spec=fallback, speed=self.speed)
        elif where == 1:
            self._emit("opponent", spec=fallback, when="now")
        self._new_match()
        return True

    def loop_failed(self, exc: BaseException) -> None:
        """The paced loop caught ``exc`` from a tick or a frame: say so to every viewer now."""
        self._emit("error", message=f"match loop error: {exc!r}")

    def _emit(self, kind: str, **data) -> None:
        for v in list(self.viewers):
            try:
                v.on_event(self, kind, data)
            except Exception as exc:  # a broken viewer must not stop the match
                log(f"playground: viewer error on {kind}: {exc!r}")

    # ------------------------------------------------------------------ commands (any thread)
    def submit(self, fn: Callable[[], None]) -> None:
        self._commands.put(fn)

    def set_opponent(self, spec: str, at_once: bool = False) -> str | None:
        """Switch their side to the bot ``spec`` from the next round (or at once, which starts a
        new match). Returns an error message if the spec cannot be built; the match then
        carries on with the current opponent."""
        try:
            policy, version = self._load_versioned(spec)
        except (PolicySpecError, UnknownArenaError, ValueError, OSError, RuntimeError) as exc:
            return self._report(f"cannot use opponent {spec!r}: {_without_spec(exc, spec)}")
        except Exception as exc:  # a corrupt checkpoint can fail in many ways
            return self._report(f"cannot use opponent {spec!r}: {exc!r}")

        def apply() -> None:
            self._drop_blind()
            # nothing of this match played yet: switching now costs nothing, and queueing would
            # play round 1 against the bot just replaced
            if at_once or self.untouched or self.phase == "match_over":
                self._abandon_round(why="the opponent switch")
                self.them = Seat("bot", policy.spec, policy=policy)
                self.them.version = version
                self.pending_opponent = None
                self._emit("opponent", spec=policy.spec, when="now")
                self._new_match()
            elif self.them.kind == "bot" and policy.spec == self.them.name:
                # picked back the bot that plays: a queued switch is called off
                if self.pending_opponent is not None:
                    self.pending_opponent = None
                    self._emit("opponent", spec=policy.spec, when="kept")
            else:
                self.pending_opponent = (policy.spec, policy)
                self._pending_version = (policy, version)
                self._emit("opponent", spec=policy.spec, when="next_round")

        self.submit(apply)
        return None

    def _report(self, message: str) -> str:
        """Show an error on the session's viewers (from the loop thread) and return it."""
        self.submit(lambda: self._emit("error", message=message))
        return message

    @property
    def untouched(self) -> bool:
        """Nothing of this match has been played: a fresh tab waiting for its first key, or
        round 1's countdown (not a "play from here" countdown: its replayed position is the point)."""
        return not self.branched and ((self.waiting and not (self.idle_paused and self.round_results))
                                      or (self.phase == "countdown" and not self.round_results))

    @property
    def recording(self) -> bool:
        """The person asked to record their rounds (``set_recording``)."""
        return self.rec.on

    @property
    def recording_this_round(self) -> bool:
        """The round on screen is being recorded (recording switched on mid-round starts with the next)."""
        return self.rec.this_round

    @property
    def episodes_saved(self) -> int:
        return self.rec.episodes_saved

    def set_recording(self, on: bool) -> None:
        """Record my rounds as demonstrations: from this round if it has not started yet
        (its countdown, or waiting for my first key), else from the next one."""

        def apply() -> None:
            if self.rec.factory is None:
                self._emit("error", message="recording is not available in this server")
                return
            was, self.rec.on = self.rec.on, bool(on)
            if not on:
                self._rec_abort()
            elif not was and self.phase == "countdown" and self.arena.step_count == 0:
                self._rec_begin()  # this round has not started yet: it is the "next round"
            self._emit("recording", on=self.recording, this_round=self.recording_this_round)

        self.submit(apply)

    def _load_versioned(self, spec: str) -> tuple[Policy, str | None]:
        """The bot ``spec`` and the version of its file that it is: read before the load and again
        after it, and loaded again if the file changed meanwhile (a `train --force` finishing, an
        editor saving a py: file), so no round is stamped with a version other than the one playing."""
        version = file_version(spec)
        policy = self.policy_factory(spec, self.arena_name)
        if file_version(spec) != version:
            version = file_version(spec)
            policy = self.policy_factory(spec, self.arena_name)
        return policy, version

    def set_assist(self, spec: str | None) -> str | None:
        """Takeover mode ("bot drives me"): the bot ``spec`` drives my seat while I watch;
        holding the pilot's takeover key hands control to my keys, and releasing it gives it
        back. Recorded decisions carry ``takeover=True`` while I hold it. ``None``: I drive."""
        policy = version = None
        if spec is not None:
            try:
                policy, version = self._load_versioned(spec)
            except Exception as exc:
                return self._report(f"cannot let {spec!r} drive: {_without_spec(exc, spec)}")

        def apply() -> None:
            seat = self.me
            if seat.kind != "pilot":
                self._emit("error", message="take your seat back before letting a bot drive it")
                return
            if policy is not None:
                try:
                    self.bot_calls.run(policy.reset, self.round_seed + 1, label="reset")
                except (Exception, BotStopped) as exc:  # noqa: BLE001 - its own bug: it does not drive, and the tab is told
                    self._emit("bot_failed", spec=policy.spec, message=_bot_error_text(exc), replaced_by=None)
                    return
            seat.policy, seat.last, seat.taking_over = policy, None, False
            seat.version, seat.unloadable = version, None
            if self.branched and self._pre_branch[0]:  # still my choice when the branch ends
                kept = self._pre_branch[0][0]
                kept.policy, kept.version, kept.unloadable = policy, version, None
            self._emit("assist", spec=policy.spec if policy is not None else None)

        self.submit(apply)
        return None

    def discard_last(self, seconds: float) -> None:
        """Curation: drop the last ``seconds`` of game time from the round being recorded."""

        def apply() -> None:
            n, reason = self.rec.discard_last(float(seconds))
            self._emit("discarded", decisions=n, seconds=float(seconds), reason=reason)

        self.submit(apply)

    def tag_round(self, tag: str) -> None:
        """Curation: tag the round being recorded (between rounds: the next one)."""
        tag = (tag or "").strip()[:60]
        if not tag:
            return

        def apply() -> None:
            if self.rec.tag(tag, round_live=self.phase in ("countdown", "playing")):
                self._emit("tagged", tag=tag, round=self.round_index, when="now")
            else:
                self._emit("tagged", tag=tag, round=self.round_index + 1, when="next_round")

        self.submit(apply)

    def set_player(self, name: str, at_once: bool = False) -> None:
        """A new name takes over at once, the round under way with it, unless that round is being
        recorded: its episode already goes to the old name's dataset, so the round stays whole
        under the old name (tally and recording) and the new name plays from the next round.
        ``at_once``: the name the browser kept from an earlier visit, the person's all along: it
        takes a recorded round too, whose recording is then dropped rather than split."""
        name = (name or "").strip()[:40] or "guest"

        def apply() -> None:
            if name == self.player:  # (the box sent the same name again, or took back a queued one)
                self.pending_player = None
                return
            live = (self.phase in ("countdown", "playing") and not self.branched and self.me.kind == "pilot"
                    and self.rec.recorder is not None and self.rec.recorder.recording)
            if live and self.arena.step_count > 0 and not at_once:
                if self.pending_player is None:  # once, not per keystroke: the box sends each one
                    where = "the recording" if self.bot_drove else "the tallies and the recording"
                    self._emit("notice", title="New name from the next round", color="blue",
                               message=f"This round stays {self.player}'s, in {where}; the new name plays "
                                       f"from the next round.")
                self.pending_player = name
                return
            self.pending_player = None
            if live and self.arena.step_count > 0:  # a restored name: this round is the person's, unsplit
                self._say_unrecorded()
                self.rec.abort(started=True)
                self._rename(name)
                return
            self._rename(name)
            if live:  # nothing played yet (a countdown, a wait for the first key): record it under the new name
                self.rec.abort(started=False)
                self._rec_begin()

        self.submit(apply)

    def _rename(self, name: str) -> None:
        self.player = name
        if self.me.kind == "pilot":
            self.me.name = name

    def _apply_pending_player(self) -> None:
        if self.pending_player is not None:
            self._rename(self.pending_player)
            self.pending_player = None

    def set_sides(self, sides: str) -> None:
        """Which seat my side plays (``SIDES``), from the next round: a round under way keeps its
        seats, and one nothing of which is played yet (a fresh tab's, a countdown) starts again in its new seat."""
        if sides not in SIDES:
            raise ValueError(f"sides must be one of {', '.join(SIDES)}, got {sides!r}")

        def apply() -> None:
            self.sides = sides
            now = self._reseat_unplayed_round()
            self._emit("sides", sides=sides, when="now" if now else "next_round")

        self.submit(apply)

    @property
    def last_turn(self) -> tuple[int, int] | None:
        """(seat, seed) of the person's last round here, played out or cut off: what ``resume_turn`` takes."""
        return self._last_turn

    def resume_turn(self, seat: int, seed: int) -> None:
        """Go on from a person's last round in an earlier page (a reload): the next round takes the
        other seat, a seat-1 one on that round's seed. Only before this session has a turn of its
        own; a round nothing of which is played yet is seated afresh."""
        if seat not in (0, 1) or not isinstance(seed, int) or isinstance(seed, bool):
            raise ValueError(f"a turn is a seat (0 or 1) and an integer seed, got {seat!r}, {seed!r}")

        def apply() -> None:
            if self._last_turn is None and self.me.kind == "pilot":
                self._last_turn = (seat, seed)
                self._reseat_unplayed_round()

        self.submit(apply)

    def _reseat_unplayed_round(self) -> bool:
        """The round on screen, if nothing of it is played yet (a countdown, a wait for the first
        key) and ``sides`` now puts me in the other seat, starts again there; whether it did."""
        unplayed = (self.phase == "countdown" or self.waiting) and self.arena.step_count == 0
        if not unplayed or self.branched or self.blind is not None or self._my_seat_this_round() == self.mine:
            return False
        self.rec.abort(started=False)  # (its tags go to the round played instead)
        self.round_index -= 1  # the same round, in the new seat
        self._start_round()
        return True

    def set_paused(self, paused: bool) -> None:
        def apply() -> None:
            self.paused = bool(paused)
            self._emit("paused", paused=self.paused)

        self.submit(apply)

    def toggle_paused(self) -> None:
        """Pause or resume, decided on the loop thread: two quick presses cancel out."""

        def apply() -> None:
            self.paused = not self.paused
            self._emit("paused", paused=self.paused)

        self.submit(apply)

    def rematch(self) -> None:
        def apply() -> None:
            if self.blind is not None:
                self._emit("error", message="a blind session is on: stop it first to start a new match")
                return
            self.waiting = self.idle_paused = False  # a click on Rematch is the person's go too
            self._abandon_round(why="the rematch")
            self.paused = False
            self._apply_pending_opponent()
            self._new_match()

        self.submit(apply)

    def set_arena(self, name: str) -> None:
        arena_class(name)  # raises UnknownArenaError in the caller's thread
        self.submit(lambda: self._switch_arena(name))

    def restore(self, arena: str, opponent: str | None) -> None:
        """A reloaded tab's last picks: ``arena`` and the bot ``opponent``. They apply only if
        nothing of this match has been played when the loop gets to them, so a key pressed
        meanwhile wins; a bot that cannot be built (deleted since) is left out silently."""
        arena_class(arena)
        try:
            policy = self.policy_factory(opponent, arena) if opponent else None
        except Exception:
            policy = None

        def apply() -> None:
            if not self.untouched or self.blind is not None or self.them.kind != "bot":
                return
            take = policy is not None and policy.spec != self.them.name
            # ("restored": the person's own pick from their last page, no news to toast)
            if arena != self.arena_name:
                self._switch_arena(arena, built=policy if take else None, restored=True)
            elif take:
                self.them = Seat("bot", policy.spec, policy=policy)
                self._emit("opponent", spec=policy.spec, when="now", restored=True)
                self._new_match()

        self.submit(apply)

    def _switch_arena(self, name: str, built: Policy | None = None, restored: bool = False) -> None:
        """``built``: their side's bot, already built for ``name`` (a restore, ``restored``), so none is built here."""
        self._abandon_round(why="the arena switch")
        self._drop_blind()
        self.arena_name = name
        self.arena = self._new_arena(name)
        # a queued switch was promised for the next round, and the new arena's match is it
        queued = self.pending_opponent[0] if self.pending_opponent is not None else None
        self.pending_opponent = None
        before = self.them
        refused, elsewhere = [], []  # bots that could not play here: by fault, or made for another arena
        if before.kind == "bot" and built is not None:
            self.them = Seat("bot", built.spec, policy=built)
        elif before.kind == "bot":
            for spec in dict.fromkeys(s for s in (queued, before.name, DEFAULT_OPPONENT) if s is not None):
                try:  # (a py: bot's make_bot runs here, on the loop: stoppable)
                    self.them = self.bot_calls.run(self._bot_seat, spec, name, label="make_bot")
                    break
                except OtherArenaError as exc:  # a bot of the arena left behind: expected, not a fault
                    elsewhere.append(f"{short_name(spec)} plays {exc.trained_on} only")
                except (Exception, BotStopped) as exc:
                    refused.append(f"{spec} cannot play {name} ({exc})")
            if refused:
                self._emit("error", message="; ".join(refused) + f"; using {self.them.name}")
            elif elsewhere:
                self._emit("notice", title=f"{short_name(self.them.name)} plays {name}", color="blue",
                           message="; ".join(elsewhere) + f", so {name} starts against {short_name(self.them.name)}.")
        if self.them.name != before.name:  # ("said": that notice named the new opponent already)
            self._emit("opponent", spec=self.them.name, when="now", said=bool(elsewhere) and not refused,
                       restored=restored)
        me = self.me
        if me.assisted:
            try:  # (stoppable, as the opponent's above)
                me.policy = self.bot_calls.run(self.policy_factory, me.policy.spec, name, label="make_bot")
            except (Exception, BotStopped) as exc:
                me.policy = None
                self._emit("error", message=f"{me.name}'s driver cannot play {name} ({exc}); you drive")
            me.last, me.taking_over = None, False
        if me.kind == "bot":
            self.me = self._bot_seat(me.name if me.name.split(":")[0] in ("random", "heuristic") else SPECTATOR_BOT, name)
        self._emit("arena", name=name)
        self._new_match()

    def spectate(self, spec: str | None, speed: int = 1) -> str | None:
        """Put the bot ``spec`` on my side, in seat 0, and watch (``None``: take the seat back)."""
        if speed not in SPECTATE_SPEEDS:
            return f"speed must be one of {SPECTATE_SPEEDS}"
        policy = None
        if spec is not None:
            try:
                policy = self.policy_factory(spec, self.arena_name)
            except Exception as exc:
                return self._report(f"cannot spectate {spec!r}: {_without_spec(exc, spec)}")

        def apply() -> None:
            friend = self.them.kind == "pilot" and self.them.pilot is not self.pilot
            if policy is not None and friend and self.blind is None:  # bot vs my friend: tallied as theirs
                self._emit("notice", title="A friend is in your match", color="yellow",
                           message="Watching two bots needs both seats: one is the friend's until they leave "
                                   "the match (Leave match on their page); then Watch again.")
                return
            self._abandon_round(why="watching two bots")
            self._drop_blind()
            self.me = Seat("bot", policy.spec, policy=policy) if policy is not None else self._pilot_seat()
            self.speed = speed if policy is not None else 1
            self._emit("spectate", spec=policy.spec if policy else None, speed=self.speed)
            self._new_match()
            if policy is None and self.wait_for_pilot and self.pilot is not None:
                # taking the seat back is a click, not play: as on a page load, the round waits for a key
                self.waiting = True
                self._pressed_since_last_look()

        self.submit(apply)
        return None

    def set_speed(self, speed: int) -> None:
        if speed in SPECTATE_SPEEDS:
            self.submit(lambda: setattr(self, "speed", speed if self.spectating else 1))

    def rename_guest(self, pilot: Pilot, name: str) -> None:
        """The tab that joined with ``pilot`` renamed its player: their side, and a blind session's
        person, go by the new name from now on (the rounds are stored under it; nothing of their side
        is recorded, so no round is split). No notice: the box sends every keystroke, and the
        host's HUD shows the name anyway."""
        name = (name or "").strip()[:40] or "guest"

        def apply() -> None:
            run = self.blind
            if run is not None and run.guest is not None and run.guest[0] is pilot:
                run.guest = (pilot, name)
            seat = self.them
            if seat.kind == "pilot" and seat.pilot is pilot:
                seat.name = name

        self.submit(apply)

    def seat_remote_pilot(self, pilot: Pilot | None, name: str = "friend") -> None:
        """Human vs human: another tab's pilot takes their side (``None`` gives it back to a bot)."""

        def apply() -> None:
            self._abandon_round()
            self._drop_blind()
            if pilot is not None:
                if self.them.kind == "bot":  # the friend leaving gives this bot its seat back
                    self._bot_before_friend = self.them.name
                self.them = Seat("pilot", name, pilot=pilot)
                self._emit("opponent", spec=HUMAN_PREFIX + name, when="now")
            else:
                try:  # (the arena may have changed meanwhile, to one this bot cannot play)
                    self.them = self._bot_seat(self._bot_before_friend, self.arena_name)
                except Exception:
                    self.them = self._bot_seat(DEFAULT_OPPONENT, self.arena_name)
                self._emit("opponent", spec=self.them.name, when="now")
            self._new_match()

        self.submit(apply)

    # ------------------------------------------------------------------ replay branch ("play from here")
    def branch(self, arena: Arena, opponent: str, origin: str = "", seat: int = 0) -> str | None:
        """Continue a replayed round live (``playground.replay``): ``arena``, re-simulated to
        the chosen frame, becomes this match's arena with me (this session's pilot) in ``seat``,
        the seat I was recorded in, and the bot ``opponent`` in the other; after the countdown
        (the world stays frozen meanwhile) one round plays out from exactly that state.
        Returns an error message if it cannot (a bad bot, another arena, a friend seated).

        A branched round is neither tallied nor recorded as a demonstration: its start is a
        replayed position, not a fresh round, so it would skew tallies and ratings, and its
        episode would have no replayable start. The match is that one round; Rematch (or an
        arena or opponent change) returns to ordinary rounds, in the seats ``sides`` gives, with the
        seats, takeover driver and queued opponent switch the match had before the branch.

        Checked here (an immediate answer for the caller, who shows it) and again when the
        command applies on the loop thread: an arena change or a friend's join queued before
        it wins, and the branch is dropped with an "error" event."""
        problem = self._branch_problem(arena, seat)
        if problem:
            return problem
        try:
            policy = self.policy_factory(opponent, self.arena_name)
        except Exception as exc:
            return f"cannot play from here against {opponent!r}: {exc}"

        def apply() -> None:
            problem = self._branch_problem(arena, seat)
            if problem:
                self._emit("error", message=f"cannot play from here: {problem}")
                return
            try:  # before anything changes: a bot that cannot start leaves the match as it was
                self.bot_calls.run(policy.reset, int(self.rng.integers(2**31 - 1)), label="reset")
            except (Exception, BotStopped) as exc:  # noqa: BLE001
                self._emit("bot_failed", spec=policy.spec, message=_bot_error_text(exc), replaced_by=None)
                return
            self._abandon_round()
            self.idle_paused = False
            self._pre_branch = ([self.me, self.them], self.mine, self.pending_opponent)  # _unbranch puts them back
            self.paused = False
            self.speed = 1
            self.pending_opponent = None
            self.me, self.them, self.mine = self._pilot_seat(), Seat("bot", policy.spec, policy=policy), seat
            self.arena = arena
            self.match_id = uuid.uuid4().hex
            self.round_index, self.round_results, self.match_winner = 1, [], None
            self.round_seed = int(arena.seed) if isinstance(arena.seed, (int, np.integer)) else -1
            self.branched = origin or "replay"
            self.bot_drove = False
            self.phase = "countdown" if self.countdown_ticks else "playing"
            self.phase_ticks = self.countdown_ticks
            self.last_events = []
            self.last_goal = None  # (the match's own: its step counts are another arena's)
            self.rec.forget_decision()
            self._emit("branch", origin=self.branched, step=arena.step_count, opponent=policy.spec, seat=seat)
            self._emit("round_start", round=1, of=1, seat=seat)

        self.submit(apply)
        return None

    def _branch_problem(self, arena: Arena, seat: int) -> str | None:
        if arena.name != self.arena_name:
            return f"cannot branch a {arena.name} round into a {self.arena_name} match"
        if seat not in (0, 1) or self.pilot is None:
            return f"cannot play from here in seat {seat!r} without a pilot"
        if self.blind is not None:  # a branch would replace the hidden opponent and break the schedule
            return "a blind session is running: stop it before playing from a replay"
        if self.them.kind == "pilot" and self.them.pilot is not self.pilot:
            return "a friend is in this match: leave the joined match before playing from a replay"
        return None

    @property
    def branch_seat(self) -> int | None:
        """My seat in a branched match (None when not branched)."""
        return self.mine if self.branched else None
    # ------------------------------------------------------------------ blind sessions (playground.blind)
    def start_blind(self, run) -> None:
        """Play the schedule of ``run`` (a ``BlindRun``) from the next tick; the round in progress is abandoned."""

        def apply() -> None:
            if self.blind is not None:  # one run at a time: a second would orphan the first's schedule
                if self.blind is not run:
                    run.close()
                    self._emit("error", message="a blind session is already running: stop it first")
                return
            self._abandon_round()
            if self.me.assisted:  # a blind round is the person's own play: no bot drives it
                self.me.policy, self.me.last, self.me.taking_over = None, None, False
                self._emit("assist", spec=None)
            self._before_blind = (self.them, self._best_of_next or self.best_of)
            if self.them.kind == "pilot" and run.guest is None:  # a friend already joined: they are the person
                run.guest = (self.them.pilot, self.them.name)
            self.blind, self.pending_opponent, self.paused, self.idle_paused = run, None, False, False
            self.best_of = run.rounds
            self.match_id = uuid.uuid4().hex
            self.round_index, self.round_results, self.match_winner = 0, [], None
            self.phase, self.phase_ticks = "round_over", 1  # the first round starts once the run is ready
            self.mine = self._my_seat_this_round()  # (the wait for it shows the person in the seat they will play)
            self._emit("blind", state="started", id=run.id, rounds=run.rounds)

        self.submit(apply)

    def stop_blind(self) -> None:
        """End the blind session now (the round in progress is abandoned) and bring the old opponent back."""

        def apply() -> None:
            if self.blind is None:
                return
            self._drop_blind()
            self._new_match()

        self.submit(apply)

    def blind_guest(self, pilot: Pilot | None, name: str = "friend", then: Callable[[bool], None] | None = None) -> None:
        """A tab joined (or left, ``None``) this match: during a blind session it is the person.

        Whether a blind session is on is decided here, on the loop thread (a run can start or
        end between the caller's look and this command): without one it is plain human vs
        human (``seat_remote_pilot``). ``then(blind)`` is called with the outcome. A person
        round in progress when they leave is abandoned and played again once someone is back."""

        def apply() -> None:
            run = self.blind
            if then is not None:
                try:
                    then(run is not None)
                except Exception as exc:  # a broken notification must not stop the seat change
                    log(f"playground: blind_guest callback error: {exc!r}")
            if run is None:  # no blind session (or it ended meanwhile): plain human vs human
                self.seat_remote_pilot(pilot, name)
                return
            run.guest = (pilot, name) if pilot is not None else None
            if pilot is None and self.them.kind == "pilot":
                self._abandon_round()
                self.them = self._bot_seat(DEFAULT_OPPONENT, self.arena_name)  # nobody drives it: a placeholder
                self.phase, self.phase_ticks = "round_over", self.result_ticks
                self.round_abandoned = True  # (the HUD: not a draw)

        self.submit(apply)

    def _end_blind_round(self, outcome: str, winner: int | None) -> None:
        run = self.blind
        try:
            run.finish_round(outcome=outcome, player=self.me.name, game_id=self.last_game_id)
        except Exception as exc:  # the round itself is in the games table already
            self._emit("error", message=f"could not store the blind round: {exc}")
            run.position += 1
        self._emit("round_end", outcome=outcome, winner=winner, cause=self.arena.end_cause, detail=self._end_detail(),
                   round=run.position)
        if run.complete:
            self.match_winner = self._side_ahead()
            self._leave_blind()
            self.phase = "match_over"
            self._emit("blind", state="over", id=run.id)
        else:
            self.phase, self.phase_ticks = "round_over", self.result_ticks

    def _drop_blind(self) -> None:
        """A command that changes who plays (opponent, arena, spectating, a friend) ends a blind session."""
        if self.blind is not None:
            self._abandon_round()
            run = self._leave_blind()
            run.close()  # its open question goes away: a late answer must not land in a revealed session
            self._emit("blind", state="stopped", id=run.id)

    def _leave_blind(self):
        run, self.blind = self.blind, None
        seat, self._best_of_next = self._before_blind
        self._before_blind = None
        if run.guest is not None:  # the person is still joined: back to human vs human
            if seat.kind == "bot":  # and when they leave, the bot from before the session comes back
                self._bot_before_friend = seat.name
            self.them = Seat("pilot", run.guest[1], pilot=run.guest[0])
        else:
            self.them = seat if seat.kind == "bot" else self._bot_seat(DEFAULT_OPPONENT, self.arena_name)
        return run

    def close(self, commit_timeout: float = 10.0) -> None:
        """The tab went away: a round in progress is recorded as abandoned, and finished
        rounds still being written get ``commit_timeout`` seconds to reach the disk."""
        with self.lock:
            self._drain()
            self._abandon_round()
            self._store_unstored()
            self._say_unstored()
            if self.blind is not None:  # the tab went away mid-session: stored as abandoned
                self.blind.close("abandoned")
            self.closed = True
        self.rec.close(commit_timeout)  # outside the lock: a failing commit submits its error

    # ------------------------------------------------------------------ the tick
    def tick(self) -> None:
        """Advance one physics step of game time (countdown and result pauses included)."""
        with self.lock:
            self._drain()
            if self.closed:
                return
            moved = fresh = False
            if self.paused or self.waiting or self.phase != "playing":
                neutral = self.arena.controller.neutral()
                for seat in self.seats:  # input is read every tick, so its latency is one tick at most
                    if seat.kind == "pilot":
                        moved |= not np.array_equal(seat.pilot.controls(), neutral)
                fresh = self._pressed_since_last_look()
                moved |= fresh
            if self.paused:  # (a tab away in a friend's match is paused: its keys there start nothing here)
                if not self.input_this_round:  # keys in a pause (a replay's, a phone's panel) are not play either
                    self._round_presses = self._pilot_presses()
                return
            if self.waiting:
                if not moved and any(seat.kind == "pilot" for seat in self.seats):
                    return
                self.waiting = self.idle_paused = False
                self.input_this_round = True  # (the key that started it)
                self._emit("started")
            self.ticks += 1
            if self.phase == "countdown":
                self.phase_ticks -= 1
                if self.phase_ticks <= 0:
                    self.phase = "playing"
                    self._emit("go")
            elif self.phase == "playing":
                self._step()
            elif self.phase == "round_over":
                if self.blind is not None and not self.blind.ready():  # the answer, or the person, first
                    return
                self.phase_ticks -= 1
                if self.phase_ticks <= 0:
                    if self.pending_opponent is not None:
                        self._apply_pending_opponent()
                        self._new_match()
                    else:
                        self._start_round()
            elif self.phase == "match_over" and self.blind is None and self._best_of_next is None:
                # wait for Rematch (or an opponent switch); once the result has shown, a fresh press
                # is a rematch too: a phone's touch pad has no panel button to reach
                if self.phase_ticks > 0:
                    self.phase_ticks -= 1
                elif fresh and self.rematch_on_key:
                    self._apply_pending_opponent()
                    self._new_match()

    def _pilot_presses(self) -> int:
        return sum(seat.pilot.presses for seat in self.seats if seat.kind == "pilot")

    def _pilot_gave_input(self) -> bool:
        """Some pilot pressed, touched or moved anything this round, or holds a control now."""
        if self._pilot_presses() != self._round_presses:
            return True
        neutral = self.arena.controller.neutral()
        # (peek: a look that stamps no key latencies, which only the tick's own read should)
        return any(seat.kind == "pilot" and not np.array_equal(getattr(seat.pilot, "peek", seat.pilot.controls)(), neutral)
                   for seat in self.seats)

    def _nobody_played(self) -> bool:
        """The round just over had pilots and none of them gave any input (a tab left open with
        the person away). Only with ``wait_for_pilot`` (the web UI's sessions); a round a bot drove,
        a branched round or a blind one is left to its own rules."""
        return (self.wait_for_pilot and not self.input_this_round and not self.bot_drove and not self.branched
                and self.blind is None and any(seat.kind == "pilot" for seat in self.seats))

    def _void_idle_round(self) -> None:
        """Nobody played the round just over: drop it (no result, tally or demonstration) and
        wait for a key before playing it again."""
        self.rec.abort(started=False)  # (tags given for it go to the round played instead)
        self._emit("notice", title="Nobody played that round", color="yellow", until="started",  # (gone once played)
                   message="No key, stick or touch all round, so it does not count: not in the match, the tallies "
                           "or the recording. Press a key to play it again.")
        if self.pending_opponent is not None:  # a switch queued for the next round starts its match, as a round end does
            self._apply_pending_opponent()
            self._new_match()
            self.waiting = True
            return
        self.round_index -= 1  # (it is played again under its number)
        self._start_round()
        self.waiting = self.idle_paused = True

    def _pressed_since_last_look(self) -> bool:
        """A pilot pressed a key, touched or moved a stick since the last tick: a tap that
        is down and up again within one tick holds nothing now, yet it is a first input."""
        fresh = False
        for seat in self.seats:
            if seat.kind == "pilot":
                p = seat.pilot
                fresh |= p.presses > self._presses_seen.get(id(p), p.presses)
                self._presses_seen[id(p)] = p.presses
        return fresh

    def _drain(self) -> None:
        while True:
            try:
                fn = self._commands.get_nowait()
            except queue.Empty:
                return
            fn()

    def _step(self) -> None:
        arena = self.arena
        decide = arena.step_count % DECISION_INTERVAL == 0
        try:
            controls = self._seat_controls(decide)
        except _BotRaised as failure:
            self._bot_failed(failure.index, failure.error)
            return
        me = self.me
        if me.assisted and not me.taking_over:
            self.bot_drove = True
        if decide and self.rec.wants_decision():
            self.rec.decision(arena, self.mine, controls[self.mine], me.assisted and me.taking_over, me.assisted)
        # float32, the controller's type: the replay log stores these exact values
        c0, c1 = np.asarray(controls[0], np.float32), np.asarray(controls[1], np.float32)
        self.rec.log_step(c0, c1)  # replay log: what this physics step executed
        if self.wait_for_pilot and not self.input_this_round:  # (only a waiting session voids idle rounds)
            self.input_this_round = self._pilot_gave_input()
        events = arena.step_trusted(c0, c1)
        self.last_events = events
        self.rec.add_events(events)
        for e in events:
            self.recent_events.append((self.ticks, e.kind, e.seat))
            if e.kind == "goal":  # soccer resets to kick-off at once: the HUD says it for a moment
                self.last_goal = (arena.step_count, e.seat)
        if arena.done:
            self._end_round()

    def _seat_controls(self, decide: bool) -> list:
        """Both seats' controls for this physics step: a pilot's keys (or the bot driving it),
        a bot's decision every ``DECISION_INTERVAL`` steps, repeated in between."""
        controls = []
        for i, seat in enumerate(self.seats):
            if seat.kind == "pilot":
                c = seat.pilot.controls()
                if seat.policy is not None:  # bot drives me, unless I hold the takeover key
                    human = bool(getattr(seat.pilot, "takeover", False))
                    if decide:
                        seat.taking_over = human
                        if human:  # a history-reading bot remembers what I played, as in training
                            observe = getattr(seat.policy, "observe_executed", None)
                            if observe is not None:
                                observe(self.arena.observe(i), c)
                        else:
                            seat.last = self._decide(i, seat.policy, f"{seat.policy.spec} controls")
                    if human:
                        seat.last = np.array(c, np.float32)  # released mid-decision: mine until the next one
                    elif seat.last is not None:  # (None: switched on mid-decision, mine until the next one)
                        c = seat.last
            else:
                if decide or seat.last is None:
                    seat.last = self._decide(i, seat.policy, f"{seat.name} controls")
                c = seat.last
            controls.append(c)
        return controls

    def _decide(self, index: int, policy: Policy, who: str) -> np.ndarray:
        """One decision of a bot, validated and timed; whatever it raises comes out as ``_BotRaised``."""
        observation = self.arena.observe(index)  # (ours: an error here is no bot's fault)
        start = time.perf_counter()
        try:
            controls = self.arena.controller.validate(self.bot_calls.run(policy.act, observation, label="act"), who)
        except (Exception, BotStopped) as exc:  # noqa: BLE001
            raise _BotRaised(index, exc) from exc
        times = self._decision_seconds[index]
        times.append(time.perf_counter() - start)
        if len(times) == SLOW_CHECK_DECISIONS:  # a second into the round: say it now, not at its end
            self._warn_if_slow(clear=False)
        return controls

    def _warn_if_slow(self, clear: bool = True) -> None:
        """A second into a round and at its end: a bot whose median decision took longer than
        ``SLOW_DECISION_SECONDS`` makes the 60 Hz game fall behind real time; say so once per
        bot (a user's ``py:`` bot doing a search, typically), with the number."""
        for index, times in enumerate(self._decision_seconds):
            seat = self.seats[index]
            hidden = self.blind is not None and seat is self.them  # a blind session's opponent: "Slow bot" would unmask it
            if len(times) >= 10 and seat.policy is not None and seat.policy.spec not in self._slow_said and not hidden:
                median = float(np.median(times))
                if median > SLOW_DECISION_SECONDS:
                    self._slow_said.add(seat.policy.spec)
                    self._emit("notice", title="Slow bot", color="yellow",
                               message=f"{seat.policy.spec} took {median * 1e3:.1f} ms per decision (median of "
                                       f"{len(times)}); above {SLOW_DECISION_SECONDS * 1e3:.0f} ms the game falls "
                                       "behind real time. Profile its act(), e.g. with python -m cProfile.")
            if clear:
                times.clear()

    def _end_round(self) -> None:
        winner = self.arena.winner
        self._warn_if_slow()
        if self._nobody_played():
            self._void_idle_round()
            return
        self._count_seat_turn()
        self._rec_end()
        self.round_results.append(self._side_of(winner))
        outcome = _outcome(winner, self.mine)  # (my side's: the tab's, the tally's and a blind round's)
        self.last_game_id = None  # (an untallied round has no game row for a blind session to link)
        if not (self.branched or self.bot_drove):  # neither a branched round (see ``branch``) nor a bot's is tallied
            self._tally_round(outcome)
        if self.blind is not None:
            self._end_blind_round(outcome, winner)
            return
        wins = self._side_wins()
        need = self.best_of + 1 if self.play_all else self.best_of // 2 + 1  # (play_all: only the count ends it)
        if self.branched or max(wins) >= need or len(self.round_results) >= self.best_of:
            self.match_winner = self._side_ahead()
            if self.pending_opponent is not None:  # a queued switch starts the next match by itself
                self.phase = "round_over"
                self.phase_ticks = self.result_ticks
            else:
                self.phase = "match_over"
                self.phase_ticks = self.result_ticks  # then a fresh key, touch or stick starts a rematch
            self._emit("round_end", outcome=outcome, winner=winner, cause=self.arena.end_cause,
                       detail=self._end_detail(), round=self.round_index, ends_match=True)  # (a match_end follows at once)
            # (in seats, as this last round sat, as the round events are)
            self._emit("match_end", winner=self._seat_of(self.match_winner), wins=self.round_wins())
        else:
            self.phase = "round_over"
            self.phase_ticks = self.result_ticks
            self._emit("round_end", outcome=outcome, winner=winner, cause=self.arena.end_cause,
                       detail=self._end_detail(), round=self.round_index)

    def _end_detail(self) -> str:
        """The detail of the event that ended the round (a sumo ring-out's "pushed" or "fell"), if any."""
        cause = self.arena.end_cause or ""
        return next((e.detail for e in reversed(self.last_events or ()) if e.kind == cause), "")

    def _apply_pending_opponent(self) -> None:
        self._unbranch()
        if self.pending_opponent is not None:
            spec, policy = self.pending_opponent
            self.them = Seat("bot", spec, policy=policy)
            loaded, version = self._pending_version
            if loaded is policy:  # (as loaded when picked, a round or more ago: a file changed since is reloaded)
                self.them.version = version
            self.pending_opponent = None
            self._emit("opponent", spec=spec, when="applied")

    def _abandon_round(self, why: str = "") -> None:
        """End the round under way as abandoned, if one is (``why``: what cut it short, for the toast)."""
        cut = self._round_under_way()
        said = self._say_unrecorded(abandoned=cut)
        self._rec_abort()
        if cut:
            self._count_seat_turn()
            if not self.bot_drove:
                self._tally_round("abandoned")
            self.phase = "round_over"
            self.phase_ticks = self.result_ticks
            # ("said": the notice above told the person already; else the tab says what became of the round)
            self._emit("round_end", outcome="abandoned", winner=None, cause="abandoned", round=self.round_index,
                       said=said, why=why)
        self._unbranch()  # every command that changes the match starts here

    def _unbranch(self) -> None:
        """Leave a branched match: the replayed arena (and its time limit) goes; the seats (me in
        my side, the opponent, my takeover driver) and a queued opponent switch are as before
        the branch, and the events the tab's dropdowns and notices follow say so."""
        if not self.branched:
            return
        branch_bot = self.them.name
        (self.me, self.them), self.mine, pending = self._pre_branch
        self._pre_branch = ([], 0, None)
        if self.pending_opponent is None:  # a switch queued during the branch is the newer choice
            self.pending_opponent = pending
        self.branched = None
        self.last_goal = None
        self.arena = self._new_arena(self.arena_name)
        for seat in self.seats:
            seat.last, seat.taking_over = None, False
            if seat.pilot is self.pilot:
                seat.name = self.player  # renamed while branched
        if self.them.name != branch_bot:
            self._emit("opponent", spec=self.them.name, when="now")
        if self.me.assisted:
            self._emit("assist", spec=self.me.policy.spec)

    # ------------------------------------------------------------------ demonstrations
    def _rec_begin(self) -> None:
        """Record this round if it is the person's own (my side a pilot, not a replay branch)."""
        me = self.me
        if me.kind != "pilot" or self.branched:
            self.rec.forget_decision()
            return
        if callable(getattr(me.pilot, "take_devices", None)):
            me.pilot.take_devices()  # count this round's input devices from here
        self.rec.begin(self.arena, self.arena_name, me.name, self.round_seed, seat=self.mine,
                       opponent=self.them.opponent_name,
                       assist=me.policy.spec if me.assisted else None)

    def _rec_end(self) -> None:
        me = self.me
        take = getattr(me.pilot, "take_devices", None) if me.kind == "pilot" else None
        device = take() if callable(take) else None
        self.rec.end(self.arena, input_device=device)

    def _say_unrecorded(self, abandoned: bool = False) -> bool:
        """A round being recorded is cut short (a switch, a new match, the tab closing): a
        demonstration keeps whole rounds only, so its decisions so far are dropped. Say so, in
        the tab and in the server's log (a closed tab shows nothing), rather than lose them quietly.
        ``abandoned``: the round ends here too (it does not count), which the notice says as well.
        True if it said anything."""
        if not self._recording_under_way():
            return False
        seconds = self.arena.step_count * PHYSICS_DT
        self._emit("notice", title="Round cut short: not recorded", color="yellow",
                   message=f"The {seconds:.0f} s of round {self.round_index} played so far are not kept: a "
                           f"demonstration holds whole rounds only (the Demonstrations panel counts those saved)."
                           + (f" {ABANDONED_NOTE}" if abandoned else ""))
        log(f"playground: {self.player}'s round {self.round_index} in {self.arena_name} was cut short after "
              f"{seconds:.0f} s and is not recorded (datasets keep whole rounds)", flush=True)
        return True

    def _round_under_way(self) -> bool:
        """A round is being played and not over: cutting it now leaves it abandoned."""
        return self.phase == "playing" and self.arena.step_count > 0 and not self.arena.done and not self.branched

    def _recording_under_way(self) -> bool:
        """The round under way is being recorded and has decisions a cut would drop."""
        rec = self.rec.recorder
        return rec is not None and bool(rec.recording) and bool(rec.round_steps) and not self.arena.done

    def _rec_abort(self) -> None:
        self.rec.abort(started=self.arena.step_count > 0)

    def _tally_round(self, outcome: str) -> None:
        """Store the round for every person in it (from their own seat's view)."""
        self.last_game_id = None
        if self.store is None:
            return
        self._store_unstored()
        cause = self.arena.end_cause or ("abandoned" if outcome == "abandoned" else "")
        gids = []
        for i, seat in enumerate(self.seats):
            if seat.kind != "pilot":
                continue
            other = self.seats[1 - i]
            mine = "abandoned" if outcome == "abandoned" else _outcome(self.arena.winner, i)
            row = dict(player=seat.name, arena=self.arena_name, opponent=other.opponent_name, outcome=mine, seat=i,
                       seed=self.round_seed, steps=self.arena.step_count, end_cause=cause,
                       match_id=self.match_id, source="ui", opponent_version=other.version,
                       conditions=self.conditions, played_at=time.time(),
                       # (a blind session's match is its schedule, not a best-of series)
                       best_of=None if self.blind is not None else self.best_of, play_all=self.play_all)
            try:
                gid = self.store.record_round(**row)
            except ValueError as exc:  # a row the store can never take (no name): trying again would not help
                self._emit("error", message=f"could not record the round: {exc}")
                continue
            except Exception as exc:  # the match goes on even if the database is unhappy
                self.unstored_rounds.append((row, self.blind))
                self._emit("error", message=f"could not record the round: {exc}. It is kept here and stored "
                                            f"after a later round, once the store can take it.")
                continue
            self.rounds_recorded += 1
            gids.append(gid)
            if seat is self.me:
                self.last_game_id = gid
        self._link_blind(self.blind, gids)

    def _link_blind(self, blind, gids: list[int]) -> None:
        """Every row of a blind round is flagged, abandoned ones and the person's too."""
        if blind is None or not gids:
            return
        try:
            blind.link_games(gids)
        except Exception as exc:
            self._emit("error", message=f"could not flag the round as blind: {exc}")

    def _store_unstored(self) -> None:
        """Store the rounds the store refused before, oldest first, and stop at the first refusal."""
        stored = 0
        while self.unstored_rounds and self.store is not None:
            row, blind = self.unstored_rounds[0]
            try:
                gid = self.store.record_round(**row)
            except Exception:
                break
            self.unstored_rounds.pop(0)
            self.rounds_recorded += 1
            stored += 1
            self._link_blind(blind, [gid])
        if stored:
            left = f"; {len(self.unstored_rounds)} still wait" if self.unstored_rounds else ""
            self._emit("notice", title="Earlier rounds stored", color="green",
                       message=f"{stored} round{'s' * (stored != 1)} the store refused before "
                               f"{'are' if stored != 1 else 'is'} stored now{left}.")

    def _say_unstored(self) -> None:
        """The tab is going: rounds the store still refuses are written to the server's log (stderr),
        each as a line ending in its row as JSON, so the person running it can see what the tallies miss."""
        for row, _ in self.unstored_rounds:
            print(f"playground: a round the store refused is lost with this tab: {json.dumps(row)}", file=sys.stderr,
                  flush=True)

    # ------------------------------------------------------------------ reading
    def _side_wins(self) -> tuple[int, int]:
        """Rounds won in this match: my side's, theirs."""
        return (sum(w == 0 for w in self.round_results), sum(w == 1 for w in self.round_results))

    def _side_ahead(self) -> int | None:
        wins = self._side_wins()
        return None if wins[0] == wins[1] else (0 if wins[0] > wins[1] else 1)

    def _seat_of(self, side: int | None) -> int | None:
        """The seat ``side`` (0 mine, 1 theirs) sits in this round (None stays None)."""
        return None if side is None else (self.mine if side == 0 else 1 - self.mine)

    def round_wins(self) -> tuple[int, int]:
        """Rounds won in this match by whoever sits in seat 0 and seat 1 this round (the sides
        swap seats between rounds with ``sides="swap"``): what the HUD, seen from a seat, shows."""
        wins = self._side_wins()
        return wins if self.mine == 0 else (wins[1], wins[0])

    def render_state(self) -> dict[str, Any]:
        with self.lock:
            return self.arena.render_state()

    def cut_short_note(self) -> str | None:
        """What closing the page now does to the person's round under way, for their next page
        (``playground.next_page``); None when no round of theirs is being played, or when the loop is
        stuck in a bot's call (it holds the lock; a closing tab must not wait for it)."""
        if not self.lock.acquire(timeout=0.25):
            return None
        try:
            if (not self._round_under_way() or self.spectating or self.blind is not None or self.me.kind != "pilot"
                    or (self.wait_for_pilot and not self.input_this_round)):  # (nobody played it: it would not count)
                return None
            unrecorded = self._recording_under_way()
            return (f"Round {self.round_index} in {self.arena_name} against {short_name(self.them.name)} ended when "
                    f"the page closed, after {self.arena.step_count * PHYSICS_DT:.0f} s. {ABANDONED_NOTE}"
                    + (" It is not recorded either: a demonstration holds whole rounds only." if unrecorded else ""))
        finally:
            self.lock.release()

    def snapshot(self) -> dict[str, Any]:
        """HUD values (and what tests assert on), as plain JSON-able data."""
        with self.lock:
            a = self.arena
            return {
                "arena": self.arena_name,
                "phase": self.phase,
                "paused": self.paused,
                "waiting": self.waiting,
                "idle_paused": self.idle_paused,
                "countdown": self.phase_ticks / TICK_HZ if self.phase == "countdown" else 0.0,
                "round": self.round_index,
                "best_of": self.best_of,
                "round_wins": list(self.round_wins()),
                "round_results": [self._seat_of(w) for w in self.round_results],  # (as round_wins: seats as now)
                "match_winner": self._seat_of(self.match_winner),
                "time_left": a.time_left,
                "overtime_left": a.overtime_left,  # None unless the round plays on past its clock
                "step": a.step_count,
                # this round's latest goal: its scorer and how long ago in game time
                "round_abandoned": self.round_abandoned,
                "goal": None if self.last_goal is None else
                {"seat": self.last_goal[1], "ago": (a.step_count - self.last_goal[0]) * PHYSICS_DT},
                "score": list(a.score()),
                "status": [a.seat_status(0), a.seat_status(1)],
                "seats": [{"kind": s.kind, "name": s.name} for s in self.seats],
                "mine": self.mine,  # the seat my side (this tab's pilot or watched bot) sits in this round
                "sides": self.sides,
                "round_seed": self.round_seed,
                "last_turn": list(self._last_turn) if self._last_turn is not None else None,
                "opponent": self.opponent,
                "pending_opponent": self.pending_opponent[0] if self.pending_opponent else None,
                "player": self.player,
                "pending_player": self.pending_player,
                "spectating": self.spectating,
                "speed": self.speed,
                "ticks": self.ticks,
                "rounds_recorded": self.rounds_recorded,
                "recording": self.recording,
                "episodes_saved": self.episodes_saved,
                "commits_pending": self.rec.commits_pending,
                "assist": self.me.policy.spec if self.me.assisted else None,
                "taking_over": bool(self.me.assisted and self.me.taking_over),
                "rec_round_steps": self.rec.round_steps,
                # this round is being recorded (recording switched on mid-round starts with the next one)
                "rec_this_round": self.recording_this_round,
                "winner": a.winner,
                "end_cause": a.end_cause,
                "branched": self.branched,
                # a blind session's last match is on screen; its seats are back to the bot from before it
                "blind_over": self._best_of_next is not None and self.phase == "match_over",
                "bot_drove": self.bot_drove,
                "branch_seat": self.branch_seat,
                "conditions": self.conditions,  # (how the store keeps this server's rounds apart)
                "rematch_on_key": self.rematch_on_key,
                "blind": self.blind.public() if self.blind is not None else None,
            }


def _outcome(winner: int | None, seat: int) -> str:
    if winner is None:
        return "draw"
    return "win" if winner == seat else "loss"
