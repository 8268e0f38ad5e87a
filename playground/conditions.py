"""The conditions a game was played under, when they are not its arena's own.

A round cut to 15 s (``serve --round-seconds``, ``eval --time-limit``) or a bot held to a move
clock (``--move-time``) plays another game than the arena's: a bot that wins slowly draws, a slow
bot forfeits. Each stored game keeps its conditions as one canonical text, empty for the arena's
own ("time_limit=15" or "move_time=0.05,time_limit=15"), and the tallies and the ladder count the
games of one conditions text at a time: the arena's own unless asked for others (``--conditions``).
"""

from __future__ import annotations

import math

from envs.registry import arena_class

KEYS = ("move_time", "time_limit")  # in the order the text lists them
OWN = ""  # the arena's own conditions


class ConditionsError(ValueError):
    """A conditions text that names an unknown key or a value that is no positive number."""


def conditions_text(arena: str, *, time_limit: float | None = None, move_time: float | None = None) -> str:
    """The canonical text of these conditions in ``arena``: ``OWN`` when they are its own (no
    move clock, and no time limit or the arena's own)."""
    parts = {}
    if move_time is not None:
        parts["move_time"] = float(move_time)
    if time_limit is not None and float(time_limit) != float(arena_class(arena).DEFAULT_TIME_LIMIT):
        parts["time_limit"] = float(time_limit)
    return _text(parts)


def _text(parts: dict[str, float]) -> str:
    # 10 significant digits: one spelling per value (2 and 2.0 alike), and no two values merged
    return ",".join(f"{k}={parts[k]:.10g}" for k in KEYS if k in parts)


def parse_conditions(text: str, arena: str | None = None) -> str:
    """``--conditions`` as the store keeps it: "time_limit=15, move_time=0.05" becomes
    "move_time=0.05,time_limit=15"; "" and "own" are the arena's own. Raises ConditionsError."""
    text = text.strip()
    if text in ("", "own"):
        return OWN
    values: dict[str, float] = {}
    for part in text.split(","):
        key, sep, value = (p.strip() for p in part.partition("="))
        if key not in KEYS or not sep:
            raise ConditionsError(f"--conditions {text!r}: {part.strip()!r} is not KEY=VALUE with KEY one of "
                                  f"{', '.join(KEYS)} (e.g. time_limit=15,move_time=0.05; own for the arena's own)")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not (number > 0 and math.isfinite(number)):
            raise ConditionsError(f"--conditions {text!r}: {key} must be a positive number of seconds, got {value!r}")
        if key in values:
            raise ConditionsError(f"--conditions {text!r}: {key} is given twice")
        values[key] = number
    if arena is not None:
        return conditions_text(arena, time_limit=values.get("time_limit"), move_time=values.get("move_time"))
    return _text(values)


def describe(text: str) -> str:
    """The conditions in words: "the arena's own", "rounds of 15 s, a 0.05 s move clock"."""
    if not text:
        return "the arena's own"
    words = {"time_limit": "rounds of {} s", "move_time": "a {} s move clock"}
    parts = dict(p.split("=", 1) for p in text.split(","))
    return ", ".join(words[k].format(parts[k]) for k in reversed(KEYS) if k in parts)


def conditions_hint(left_out: list[str]) -> str:
    """The ``--conditions`` options that show games left out: one per conditions text they were
    played under, the arena's own as ``''``."""
    others = [f"--conditions {c or chr(39) * 2}" for c in left_out]
    if not others:
        return "--conditions"
    return " or ".join(f"`{o}`" for o in others[:3]) + (" (or another)" if len(others) > 3 else "")


def settings(text: str) -> dict[str, float]:
    """A stored conditions text as the keyword arguments that play a game under it
    (``{"time_limit": 15.0}``; empty for the arena's own)."""
    return {} if not text else {k: float(v) for k, v in (p.split("=", 1) for p in text.split(","))}
