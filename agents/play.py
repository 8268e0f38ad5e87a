"""Headless games: the same arena and decision loop a person plays, as fast as the CPU allows.

Games come in **pairs**: both games of a pair use the same arena seed, with the
two policies swapping seats, so neither side profits from a lucky start.

A policy's controls are checked every decision (shape and range, as ``Controller.validate``
does, at a tenth of its cost): a bot out of its controller's range would otherwise play a
faster game than the rules allow. One policy object in both seats plays against its own copy
(``own_copy``), so the seats do not share an rng or memory.

A bot's own error (``BOT_ERRORS``: a ``py:`` bot's bug, any bot's controls out of range;
not an error in our own loaders, which still ends the run) ends the game by default with
the error, named with the game it happened in. With ``forfeit=True`` (tournaments) it ends
only that game instead: the failing seat loses with cause ``"forfeit"``, as a chess engine
that crashes loses its game, and the error travels in the result. Both seats failing on one
decision is a draw, cause ``"double_forfeit"``, both errors in the result.

With a ``move_time`` (seconds per decision, ``agents.move_clock``) a bot whose ``act`` (or
``reset``) takes longer loses the game on time, whether or not ``forfeit`` is set: overrunning the clock is
a result, as in chess, not a crash.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents.move_clock import MoveClock, OutOfTime
from agents.policy import Policy
from agents.specs import PolicySpecError, make_policy
from envs.arena import DECISION_INTERVAL, PHYSICS_DT, Arena, Event
from envs.controls import ControlError, Controller
from envs.registry import arena_class


@dataclass(frozen=True)
class GameResult:
    seed: int
    a_seat: int  # the seat policy A played
    winner: str | None  # "A", "B" or None (draw)
    end_cause: str
    steps: int  # physics steps
    score: tuple[float, float]  # A's then B's
    events: dict[str, int] = field(default_factory=dict)  # event counts, "kind:A|B"
    error: str = ""  # a forfeit: the losing bot's error, with the game it happened in
    side_errors: tuple[str, str] = ("", "")  # a double forfeit: A's error, then B's


def policy_seeds(seed: int) -> tuple[int, int]:
    """The seeds the two seats' policies are reset with on arena seed ``seed``."""
    s0, s1 = (int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(2))
    return s0, s1


def own_copy(policy: Policy, arena: str) -> Policy:
    """An independent twin of ``policy`` for a second seat or env: the same weights and
    settings, its own per-episode state (rng, memory, LSTM state).

    ``copy.deepcopy`` does it for every built-in kind; an object it cannot copy (a ``py:``
    bot holding a module or a generator, say) is rebuilt from its spec, and failing that
    the error says to pass two objects. A copy is a snapshot: weights updated in place on
    the original later (hand-rolled self-play) do not reach it, and state kept outside the
    object (module globals) stays shared; pass one object per place for either.
    """
    try:
        return copy.deepcopy(policy)
    except Exception as exc:  # noqa: BLE001 - whatever a user's object holds
        reason = f"{type(exc).__name__}: {exc}"
    from agents.specs import make_policy

    spec = getattr(policy, "spec", None)
    try:
        twin = make_policy(spec, arena)
    except Exception:  # noqa: BLE001 - not a spec that rebuilds it: the error below says what to do
        twin = None
    if type(twin) is type(policy):
        return twin
    raise TypeError(
        f"policy {spec!r} plays in two places at once (both seats, or several envs) and cannot be copied "
        f"({reason}); give each place its own object, e.g. make_policy(spec, arena) twice"
    )


def control_bounds(controller: Controller) -> list[tuple[float, float]]:
    """Per control, ``Controller.validate``'s (low, high) with its tolerance, as Python floats."""
    return list(zip((controller.low - 1e-6).tolist(), (controller.high + 1e-6).tolist()))


def checked_controls(controls, controller: Controller, bounds: list[tuple[float, float]], policy: Policy,
                     role: str = "", table: np.ndarray | None = None) -> np.ndarray:
    """A policy's controls as float32; a wrong shape, a NaN or a value out of range raises
    ``Controller.validate``'s ControlError naming the policy (``role`` prefixes it). With the
    arena's action ``table``, an int (or a one-element integer array, as a Stable-Baselines3
    ``predict`` returns) is that row of the table, as a ``py:`` bot's may be.

    The pure-Python bounds test costs under 1 us per call against ~6 us for ``validate`` (one
    decision's two physics steps take 8-15 us); ``validate`` runs only to word the error.
    """
    try:
        c = np.asarray(controls, np.float32)
    except (TypeError, ValueError):
        c = controls
    else:
        if c.shape == (len(bounds),):
            # a plain loop: all() over a generator costs about twice as much per call
            for x, (lo, hi) in zip(c.tolist(), bounds):
                if not lo <= x <= hi:
                    break
            else:
                return c
    who = f"{role}{getattr(policy, 'spec', policy)} controls"
    row = _row_index(controls)
    if table is not None and row is not None:
        if not 0 <= row < len(table):
            raise ControlError(f"{who}: action row {row} is not a row of the action table (0..{len(table) - 1})")
        return table[row]
    if isinstance(controls, tuple) and len(controls) == 2 and (controls[1] is None or isinstance(controls[1], tuple)):
        raise ControlError(f"{who}: got a pair (action, state), as a Stable-Baselines3 model's predict returns; "
                           "give its first item: model.predict(obs, deterministic=True)[0]")
    return controller.validate(c, who)


def _row_index(controls) -> int | None:
    """``controls`` as an action-table row if it is one integer (not a bool), else None."""
    if isinstance(controls, (bool, np.bool_)):
        return None
    if isinstance(controls, (int, np.integer)):
        return int(controls)
    if isinstance(controls, np.ndarray) and controls.size == 1 and controls.dtype.kind in "iu":
        return int(controls.reshape(()))
    return None


def play_game(
    arena: str,
    p0: Policy,
    p1: Policy,
    seed: int,
    time_limit: float | None = None,
    decision_interval: int = DECISION_INTERVAL,
    forfeit: bool = False,
    observer: Callable[[Arena], None] | None = None,
    move_time: float | None = None,
) -> tuple[int | None, str, int, tuple[float, float], list]:
    """Play one game, p0 in seat 0; return (winner seat, cause, steps, score, events).

    ``observer(arena)``, if given, sees the arena after the reset and after every physics
    step (``playground match --gif`` films a game with it).

    The same object as both ``p0`` and ``p1`` plays against its own copy (``own_copy``).
    With ``forfeit``, a bot's error loses it the game (cause ``"forfeit"``); the last event
    is then a ``forfeit`` event of its seat whose detail is the error.
    """
    p0, p1 = as_policy(p0, arena, "p0"), as_policy(p1, arena, "p1")
    a = arena_class(arena)(time_limit=time_limit)
    if p1 is p0:  # one object in both seats would share its rng and memory across them
        p1 = own_copy(p0, arena)
    ctl = a.controller
    bounds = control_bounds(ctl)
    a.reset(seed)
    events = []
    clock = MoveClock(move_time) if move_time is not None else None
    try:
        with clock or contextlib.nullcontext():
            for seat, (policy, policy_seed) in enumerate(zip((p0, p1), policy_seeds(seed))):
                try:
                    if clock is None:
                        policy.reset(policy_seed)
                    else:
                        clock.timed(policy.reset, policy_seed, what="reset")
                except OutOfTime as exc:
                    raise _placed(OutOfTime(f"{policy.spec}: {exc}"), seat, a, seed) from None
                except BOT_ERRORS as exc:
                    raise _placed(exc, seat, a, seed) from None
            c0 = c1 = None
            if observer is not None:
                observer(a)
            while not a.done:
                if a.step_count % decision_interval == 0 or c0 is None:
                    try:
                        c0 = _decision(p0, 0, a, ctl, bounds, seed, clock)
                    except (*BOT_ERRORS, OutOfTime) as first:
                        try:  # seat 1 decides too: both failing on one decision is nobody's win
                            _decision(p1, 1, a, ctl, bounds, seed, clock)
                        except (*BOT_ERRORS, OutOfTime) as second:
                            raise _BothFailed(first, second) from None
                        raise
                    c1 = _decision(p1, 1, a, ctl, bounds, seed, clock)
                events.extend(a.step_trusted(c0, c1))
                if observer is not None:
                    observer(a)
    except _BothFailed as both:
        crash = next((e for e in both.errors if not isinstance(e, OutOfTime)), None)
        if not forfeit and crash is not None:
            raise crash from None
        events.extend(Event("forfeit", e.seat, a.step_count, str(e)) for e in both.errors)
        return None, DOUBLE_FORFEIT, a.step_count, a.score(), events
    except (*BOT_ERRORS, OutOfTime) as exc:
        if not forfeit and not isinstance(exc, OutOfTime):
            raise
        events.append(Event("forfeit", exc.seat, a.step_count, str(exc)))
        return 1 - exc.seat, "forfeit", a.step_count, a.score(), events
    return a.winner, a.end_cause or "", a.step_count, a.score(), events


DOUBLE_FORFEIT = "double_forfeit"  # both bots failed on one decision (an error or over the clock): a draw


class _BothFailed(Exception):
    def __init__(self, *errors: Exception):
        super().__init__(*errors)
        self.errors = errors


BOT_ERRORS = (PolicySpecError, ControlError)  # a bot's own failure, as opposed to ours


def _decision(policy: Policy, seat: int, a, ctl: Controller, bounds, seed: int, clock: MoveClock | None = None):
    """One seat's checked controls (timed against the move clock, if there is one)."""
    try:
        obs = a.observe(seat)
        raw = policy.act(obs) if clock is None else clock.timed(policy.act, obs)
        return checked_controls(raw, ctl, bounds, policy, table=a.actions.table)
    except OutOfTime as exc:
        raise _placed(OutOfTime(f"{policy.spec}: {exc}"), seat, a, seed) from None
    except BOT_ERRORS as exc:
        raise _placed(exc, seat, a, seed) from None


def _placed(exc: Exception, seat: int, a, seed: int) -> Exception:
    """``exc`` saying which game it happened in, so that game can be played again to look at
    it; its ``seat`` attribute is the failing seat."""
    where = f"in the game on seed {seed}, seat {seat}, {a.step_count * PHYSICS_DT:.2f} s in"
    first, sep, rest = str(exc).partition("\n")  # (after the first line: the bot's traceback)
    try:
        placed = type(exc)(f"{first} ({where}){sep}{rest}")
    except Exception:  # noqa: BLE001 - an error class that takes other arguments: as it was
        placed = exc
    placed.seat = seat
    return placed


def as_policy(p: Policy | str, arena: str, name: str) -> Policy:
    """``p`` itself, the policy a spec string names (``"heuristic:5"``), or a plain function as one."""
    if isinstance(p, str):
        return make_policy(p, arena)
    if callable(getattr(p, "act", None)):
        return p  # as it is: one object in both seats must stay one (play_game copies it for the other)
    if callable(p) and not isinstance(p, type):
        from agents.policy import as_policy as wrap

        return wrap(p)  # a plain function of the observation, as the Gym env takes one
    from agents.policy import model_hint

    raise TypeError(f"{name} must be a policy (an object with act(observation)), a function of the observation "
                    f"or a spec string such as 'heuristic:5', not {type(p).__name__}{model_hint(p)}")


def play_pair(arena: str, a: Policy | str, b: Policy | str, seed: int, **kwargs) -> tuple[GameResult, GameResult]:
    """Two games on one seed: A in seat 0, then A in seat 1 (``a is b``: against its own copy).
    ``a`` and ``b`` are policies or spec strings."""
    a, b = as_policy(a, arena, "a"), as_policy(b, arena, "b")
    out = []
    for a_seat in (0, 1):
        p0, p1 = (a, b) if a_seat == 0 else (b, a)
        winner, cause, steps, score, events = play_game(arena, p0, p1, seed, **kwargs)
        label = None if winner is None else ("A" if winner == a_seat else "B")
        counts: dict[str, int] = {}
        for e in events:
            who = "-" if e.seat < 0 else ("A" if e.seat == a_seat else "B")
            key = f"{e.kind}:{who}"
            counts[key] = counts.get(key, 0) + 1
        sc = score if a_seat == 0 else (score[1], score[0])
        error = events[-1].detail if cause == "forfeit" else ""
        sides = ("", "")
        if cause == DOUBLE_FORFEIT:
            failed = {e.seat: e.detail for e in events if e.kind == "forfeit"}
            sides = (failed.get(a_seat, ""), failed.get(1 - a_seat, ""))
            error = " / ".join(sides)
        out.append(GameResult(seed, a_seat, label, cause, steps, sc, counts, error, sides))
    return out[0], out[1]
