"""argparse ``type=`` checkers shared by the subcommands: bad values become usage errors
that name the flag and the rule, never a traceback from deep inside."""

from __future__ import annotations

import argparse
import datetime as dt
import math
import re
from collections.abc import Callable


def _checked(cast: Callable[[str], float], what: str, ok: Callable[[float], bool], rule: str):
    """A checker that parses with ``cast`` and accepts values for which ``ok`` holds."""

    def check(text: str):
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"{rule}, got {text}")
        return value

    check.__name__ = what  # argparse names the type in some messages
    return check


MAX_SEED = 2**32 - 1  # numpy's legacy seeding (and torch's manual_seed via it) takes 32 bits
seed = _checked(int, "a whole-number seed", lambda v: 0 <= v <= MAX_SEED, f"a seed must be 0..{MAX_SEED}")
positive_int = _checked(int, "a whole number", lambda v: v >= 1, "must be at least 1")
# a finite duration of at least one physics step (1/60 s)
seconds = _checked(float, "a number of seconds", lambda v: math.isfinite(v) and v >= 1.0 / 60.0,
                   "must be a finite number of seconds >= 1/60")
# a pause that may be zero (a countdown, a result screen), but not negative, inf or nan
pause_seconds = _checked(float, "a number of seconds", lambda v: math.isfinite(v) and v >= 0,
                         "must be a finite number of seconds >= 0")
minutes = _checked(float, "a number of minutes", lambda v: math.isfinite(v) and v > 0,
                   "must be a finite number of minutes > 0")
move_seconds = _checked(float, "a number of seconds", lambda v: math.isfinite(v) and v > 0,
                        "must be a finite number of seconds > 0")
MOVE_TIME_HELP = ("seconds a bot may take per decision: one whose act (or reset) takes longer loses that game on time "
                  "(a forfeit), as a chess engine does, and one that never returns is stopped there. Building the bot "
                  "(a py: bot's make_bot or class) is not timed: load a model there, not in the first act "
                  "(default: no limit)")
discount = _checked(float, "a discount factor", lambda v: 0 < v <= 1, "must be in (0, 1]")
weight = _checked(float, "a weight", lambda v: math.isfinite(v) and v >= 0, "must be a finite number >= 0")


def layer_widths(text: str) -> tuple[int, ...]:
    """``"32,8"`` -> (32, 8): hidden layer widths, each 1..4096."""
    try:
        widths = tuple(int(w) for w in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected layer widths like 128,128, got {text!r}") from None
    if not widths or not all(1 <= w <= 4096 for w in widths):
        raise argparse.ArgumentTypeError(f"each layer width must be 1..4096, got {text}")
    return widths


def markov_levels(text: str) -> tuple[tuple[int, int], ...]:
    """``"5:3,4:2,1:0"`` -> ((5, 3), (4, 2), (1, 0)): a Markov ensemble's levels, fine to coarse,
    each BITS:HISTORY (bits per feature 0..8, history 0..60 decisions)."""
    try:
        levels = tuple((int(b), int(h)) for b, h in (item.split(":") for item in text.split(",")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected levels like 5:3,4:2,1:0 (BITS:HISTORY, fine to coarse), "
                                         f"got {text!r}") from None
    if not all(0 <= b <= 8 and 0 <= h <= 60 for b, h in levels):
        raise argparse.ArgumentTypeError(f"each level is BITS:HISTORY with bits 0..8 and history 0..60, got {text}")
    # a decision is answered by the first level that has seen its context, and a coarser level has
    # seen every context a finer one has: a finer (or the same) level after it would hardly answer
    for (b0, h0), (b1, h1) in zip(levels, levels[1:]):
        if b1 > b0 or h1 > h0 or (b1, h1) == (b0, h0):
            raise argparse.ArgumentTypeError(
                f"levels go fine to coarse, bits and history never rising and no level twice (the first level "
                f"that has seen a context answers): {b1}:{h1} after {b0}:{h0} breaks that; got {text}")
    return levels


def feature_choice(text: str) -> int | tuple[str, ...]:
    """``"8"`` -> 8 (that many, picked by information), ``"aim_error,rival_dx"`` -> those names."""
    if text.isdigit():
        if int(text) < 1:
            raise argparse.ArgumentTypeError("at least 1 feature")
        return int(text)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected a count or feature names, got {text!r}")
    return names


def check_seed_range(first: int, pairs: int, offset: int = 0, what: str = "pairs of games") -> None:
    """Pair i plays on seed ``first + offset + i``: the last one must be a seed too (``offset``:
    games that play on seeds of their own, such as eval's --style games)."""
    from playground.errors import CliError

    if pairs > MAX_SEED + 1 - offset:  # no --seed could fit them: the games are the mistake
        raise CliError(f"{pairs:,} {what} need more seeds than there are ({MAX_SEED + 1 - offset:,} from seed "
                       f"{offset:,}); ask for fewer --games")
    last = first + offset + pairs - 1
    if last > MAX_SEED:
        via = f" (from seed {first + offset}: --seed + {offset:,})" if offset else ""
        raise CliError(f"--seed {first} with {pairs} {what}{via} reaches seed {last}, past {MAX_SEED}; "
                       f"start at --seed {MAX_SEED - pairs + 1 - offset} or lower")


def day(text: str) -> dt.date:
    """``"2025-03-01"`` -> that date: YYYY-MM-DD only, and a day the calendar has."""
    if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", text):
        raise argparse.ArgumentTypeError(f"expected a date as YYYY-MM-DD such as 2025-03-01, got {text!r}")
    try:
        return dt.date.fromisoformat(text)
    except ValueError as exc:  # "month must be in 1..12", "day is out of range for month"
        raise argparse.ArgumentTypeError(f"{text} is no date: {exc}") from None
