"""Headless games: the same arena and decision loop a person plays, as fast as the CPU allows.

Games come in **pairs**: both games of a pair use the same arena seed, with the
two policies swapping seats, so neither side profits from a lucky start.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.policy import Policy
from envs.arena import DECISION_INTERVAL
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


def policy_seeds(seed: int) -> tuple[int, int]:
    """The seeds the two seats' policies are reset with on arena seed ``seed``."""
    s0, s1 = (int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(2))
    return s0, s1


def play_game(
    arena: str,
    p0: Policy,
    p1: Policy,
    seed: int,
    time_limit: float | None = None,
    decision_interval: int = DECISION_INTERVAL,
) -> tuple[int | None, str, int, tuple[float, float], list]:
    """Play one game, p0 in seat 0; return (winner seat, cause, steps, score, events)."""
    a = arena_class(arena)(time_limit=time_limit)
    a.reset(seed)
    s0, s1 = policy_seeds(seed)
    p0.reset(s0)
    p1.reset(s1)
    events = []
    c0 = c1 = None
    while not a.done:
        if a.step_count % decision_interval == 0 or c0 is None:
            c0 = np.asarray(p0.act(a.observe(0)), np.float32)
            c1 = np.asarray(p1.act(a.observe(1)), np.float32)
            if c0.shape != (a.controller.size,) or c1.shape != (a.controller.size,):
                # policies are trusted for speed, but a wrong shape must still be named
                a.controller.validate(c0, f"{p0.spec} controls")
                a.controller.validate(c1, f"{p1.spec} controls")
        events.extend(a.step_trusted(c0, c1))
    return a.winner, a.end_cause or "", a.step_count, a.score(), events


def play_pair(arena: str, a: Policy, b: Policy, seed: int, **kwargs) -> tuple[GameResult, GameResult]:
    """Two games on one seed: A in seat 0, then A in seat 1."""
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
        out.append(GameResult(seed, a_seat, label, cause, steps, sc, counts))
    return out[0], out[1]
