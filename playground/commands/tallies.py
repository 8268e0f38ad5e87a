"""``playground tallies``: the stored W-D-L of every person and bot against each opponent, with Wilson intervals."""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import sqlite3
from pathlib import Path

from playground import argtypes
from playground.errors import CliError, did_you_mean

COUNTING = (
    "Counted as the web UI's Tallies panel counts them (Store.tallies): wins, draws and losses are the "
    "games, score = (W + D/2) / games with its Wilson 95% interval; abandoned rounds (left mid-round) "
    "are listed in their own column and not counted, as are games a file bot played from an earlier "
    "version of its file (retrained with --force, or a py: bot edited since); rounds a bot drove any part of (Bot drives me) "
    "and rounds played on from a replay are never stored, so never counted. Blind-session rounds count "
    "under the true opponent; a round between two people is each person's own row, from their seat."
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tallies",
        help="stored W-D-L, score %% and Wilson 95%% interval per player (or bot), opponent and arena",
        description=(
            "One row per player (a person, or a bot's spec) against each opponent in each arena, from the "
            "store the web UI, eval and tournament record into. A pair of bots is listed once, from the side "
            "that was A in its first game; a person's rounds from the person's side. " + COUNTING
            + " Reads the store without changing it; no store there is an error (exit 2), "
            "one with nothing recorded says so (exit 0)."
        ),
    )
    p.add_argument("--db", default=None, metavar="PATH", help="the store (default: the user data folder's, as serve/eval use)")
    p.add_argument("--arena", default=None, help="only this arena")
    p.add_argument("--player", default=None, metavar="NAME",
                   help="only this person's (or bot spec's) rows, from their side")
    p.add_argument("--opponent", default=None, metavar="SPEC",
                   help="only rows against this bot spec (or human:NAME for a person), from the other side")
    p.add_argument("--since", type=argtypes.day, default=None, metavar="YYYY-MM-DD",
                   help="only games recorded on or after that day (from local midnight)")
    p.add_argument("--conditions", type=conditions_arg, default="", metavar="KEY=VALUE,...",
                   help="only games played under these conditions, as eval's --time-limit / --move-time or serve's "
                        "--round-seconds set them (time_limit=15,move_time=0.05; default: the arena's own)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def conditions_arg(text: str) -> str:
    """``--conditions`` as the store keeps them (``playground.conditions.parse_conditions``)."""
    from playground.conditions import ConditionsError, parse_conditions

    try:
        return parse_conditions(text)
    except ConditionsError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix(f"--conditions {text!r}: ")) from None


def open_to_read(db: str | None):
    """The store at ``--db`` (or the default one), read-only: a read creates no file and no
    folder, migrates nothing; a missing store is a one-line error saying where it looked."""
    from playground.commands.eval import db_path
    from playground.store import Store, StoreError, default_db_path

    path = db_path(db) if db is not None else default_db_path(make_folder=False)
    if not path.is_file():
        raise CliError(f"nothing recorded yet: no store at {path} (the web UI, eval and tournament create it "
                       "when they record); pass the --db they used")
    try:
        return Store.open_read_only(path, tables=("games",))
    except StoreError as exc:
        raise CliError(str(exc)) from None


def nothing_yet(path: Path) -> str:
    return (f"nothing recorded yet in {path}: the web UI's rounds and eval / tournament games land there "
            "(--db picks another store)")


def stored_name(name: str | None) -> str | None:
    """A bot spec as the store names it (``./static/bots/x`` is ``static/bots/x``, a checkpoint its
    absolute path); a person's name, a built-in and ``human:NAME`` as given."""
    if name is None:
        return None
    from agents.specs import canonical_spec

    return canonical_spec(name)


def as_stored(name: str | None, stored: set[str], flag: str) -> str | None:
    """``flag``'s name as the store names it: as given when stored so, else the one stored bot
    the web UI shows by that name ("Tank DQN (tank_dqn.safetensors)", or its file's name), else
    as given (the caller then says what is near). A name two stored bots go by is refused."""
    if name is None or name in stored:
        return name
    from playground.opponents import menu_label, short_name

    named = sorted(n for n in stored if name in (menu_label(n), short_name(n)))
    if len(named) > 1:
        raise CliError(f"{flag} {name}: {len(named)} stored bots go by that name ({', '.join(named[:4])}"
                       f"{', …' if len(named) > 4 else ''}); give the one meant by its path")
    return named[0] if named else name


def since_time(day: dt.date | None) -> float | None:
    return None if day is None else dt.datetime.combine(day, dt.time()).timestamp()


def _asked_for(pairs, player: str | None, opponent: str | None):
    """The ``(arena, A, B)`` pairs ``--player`` / ``--opponent`` ask for, the asked-for player as A
    and the asked-for opponent as B (a pair is stored from either side)."""
    for arena, a, b in pairs:
        if player == b or opponent == a:
            a, b = b, a
        if player in (None, a) and opponent in (None, b):
            yield arena, a, b


def run(args: argparse.Namespace) -> int:
    from playground.conditions import parse_conditions  # ("" is the arena's own, in each arena's terms)

    player, opponent = stored_name(args.player), stored_name(args.opponent)
    since = since_time(args.since)
    with open_to_read(args.db) as store:
        try:
            everything = store.matchups()
            stored = {n for _, a, b in everything for n in (a, b)}
            player, opponent = as_stored(player, stored, "--player"), as_stored(opponent, stored, "--opponent")
            pairs = everything if args.arena is None and since is None else store.matchups(arena=args.arena, since=since)
            rows = [store.tally(a, arena, b, since=since, conditions=parse_conditions(args.conditions, arena))
                    for arena, a, b in _asked_for(pairs, player, opponent)]
            # the conditions the games left out were played under, for the hint below the table
            left_out = sorted({c for t in rows if t.other_conditions
                               for c in store.conditions_played(t.arena, between=(t.player, t.opponent))
                               if c != parse_conditions(args.conditions, t.arena)})
        except sqlite3.DatabaseError as exc:  # damaged past its header, or a games table of another shape
            raise CliError(f"cannot read the games in {store.path}: {exc}") from None
        path = store.path
    rows.sort(key=lambda t: (t.arena, t.player, -t.games, -t.abandoned, t.opponent))
    filters = {"arena": args.arena, "player": player, "opponent": opponent,
               "since": None if args.since is None else args.since.isoformat(), "conditions": args.conditions or None}
    if args.json:
        print(json.dumps({"db": str(path), "filters": filters, "tallies": [dataclasses.asdict(t) for t in rows]}))
        return 0
    if not everything:
        print(nothing_yet(path))
        return 0
    shown = [t for t in rows if t.played_here]  # (games under other conditions only: said below)
    if not shown and not rows:
        asked = " ".join(f"--{k} {v}" for k, v in filters.items() if v is not None)
        names = {n for _, a, b in everything for n in (a, b)}
        hints = "".join(did_you_mean(n, names) for n in (player, opponent) if n is not None and n not in names)
        print(f"no games in {path} match {asked}{hints}")
        return 0
    from playground.conditions import conditions_hint, describe

    asked_for = parse_conditions(args.conditions, args.arena) if args.arena else args.conditions
    under = f"; games under {describe(asked_for)} only" if args.conditions else ""
    if shown:
        print(f"tallies from {path} (abandoned rounds are not counted in W-D-L, games or score{under})")
        print(format_table(shown))
    else:
        print(f"no games in {path} under {describe(asked_for)}{' conditions' if not asked_for else ''}")
    other = [t for t in rows if t.other_conditions]
    if other:  # a shortened round or a move clock plays another game: its tally is another one
        print(_listed(f"not counted{' above' if shown else ''}, as they were played under other conditions "
                      f"(`playground games` lists them in its conditions column; {conditions_hint(left_out)} tallies them)",
                      [f"{t.arena}: {t.player} vs {t.opponent}: {t.other_conditions} games" for t in other]))
    earlier = [t for t in shown if t.earlier_versions]
    if earlier:  # said below the table, not as a column: it is rare and the table is wide already
        print(_listed("not counted above, as the bot's file has changed since they were played",
                      [f"{t.player} vs {t.opponent}: {t.earlier_versions} games" for t in earlier]))
    return 0


def _listed(head: str, items: list[str]) -> str:
    """``head: a; b`` for a few items, else one item a line below it (a class's 55 pairings)."""
    if len(items) <= 3:
        return f"{head}: " + "; ".join(items)
    return f"{head}:\n" + "\n".join(f"  {item}" for item in items)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def format_table(rows: list) -> str:
    """The tallies as aligned columns; a matchup with only abandoned rounds has no score ("–")."""
    head = ("arena", "player", "opponent", "W-D-L", "games", "score", "95% CI", "abandoned", "note")
    body = [
        (t.arena, t.player, t.opponent, f"{t.wins}-{t.draws}-{t.losses}", str(t.games),
         _pct(t.score) if t.games else "–",
         f"{_pct(t.wilson_low)}–{_pct(t.wilson_high)}" if t.games else "–",
         str(t.abandoned), _note(t))
        for t in rows
    ]
    return aligned(head, body, right={3, 4, 5, 6, 7})  # the numbers line up on the right


def _note(t) -> str:
    """Why a row's numbers say little: few games, or none counted and why."""
    if t.games:
        return "few games" if t.few_games else ""
    if t.earlier_versions:
        return "none by the file as it is now (see below)"
    return "abandoned rounds only" if t.abandoned else ""


def aligned(head: tuple[str, ...], body: list[tuple[str, ...]], right: set[int]) -> str:
    """Rows of text cells as columns two spaces apart; the columns in ``right`` flush right."""
    widths = [max(len(r[i]) for r in (head, *body)) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip()
                     for r in (head, *body))
