"""``playground leaderboard ARENA``: the people-and-bots ladder of an arena, as the web UI's Leaderboard panel rates it."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sqlite3

from envs.registry import ARENAS
from playground.commands.tallies import aligned, conditions_arg, nothing_yet, open_to_read
from playground.ratings import anchoring_note, unanchored_bots
from playground.errors import CliError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "leaderboard",
        help="the arena's ladder of people and bots (openskill ratings from the stored games)",
        description=(
            "Every person and bot with a counted game in ARENA, best first, rated as the web UI's "
            "Leaderboard panel rates them (playground.ratings.leaderboard): openskill Plackett-Luce, "
            "bots anchored by their games against bots, people's games then moving only the people (a bot with "
            "no game against another bot is not anchored: its games against people move it too, and the "
            "ladder names it). "
            "Sorted by the ordinal mu - 3 sigma (a conservative rating); sigma is the rating's "
            "uncertainty (there is no other interval). Abandoned rounds are not rated. Reads the "
            "store without changing it; no store there is an error (exit 2), one with nothing "
            "recorded says so (exit 0)."
        ),
    )
    p.add_argument("arena", metavar="ARENA", help=f"arena whose games to rate ({', '.join(ARENAS)})")
    p.add_argument("--db", default=None, metavar="PATH", help="the store (default: the user data folder's, as serve/eval use)")
    p.add_argument("--conditions", type=conditions_arg, default="", metavar="KEY=VALUE,...",
                   help="rate the games played under these conditions, as eval's --time-limit / --move-time or serve's "
                        "--round-seconds set them (time_limit=15,move_time=0.05; default: the arena's own)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print one JSON object")
    out.add_argument("--markdown", action="store_true", help="print the ladder as the UI's markdown table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from playground.conditions import conditions_hint, parse_conditions
    from playground.ratings import ladder_table_markdown, leaderboard

    with open_to_read(args.db) as store:
        try:
            conditions = parse_conditions(args.conditions, args.arena)
            ratings = leaderboard(store, args.arena, conditions=conditions)
            recorded = {a for a, _, _ in store.matchups()}
            # the games the ladder leaves out (a bot's file changed since, rounds abandoned): said below it
            tallies = [store.tally(a, args.arena, b, conditions=conditions) for _, a, b in store.matchups(arena=args.arena)]
            hint = conditions_hint([c for c in store.conditions_played(args.arena) if c != conditions])
        except sqlite3.DatabaseError as exc:  # damaged past its header, or a games table of another shape
            raise CliError(f"cannot read the games in {store.path}: {exc}") from None
        path = store.path
    if args.json:
        print(json.dumps({"db": str(path), "arena": args.arena, "ratings": [dataclasses.asdict(r) for r in ratings]}))
        return 0
    if args.markdown:
        print(ladder_table_markdown(ratings, args.arena, conditions=conditions))
        return 0
    if not recorded:
        print(nothing_yet(path))
        return 0
    other = sum(t.other_conditions for t in tallies)
    if not ratings:
        earlier, abandoned = sum(t.earlier_versions for t in tallies), sum(t.abandoned for t in tallies)
        if args.arena not in recorded:
            why = f"games are stored in {', '.join(sorted(recorded))}"
        elif other and not earlier and not abandoned:
            asked = "these conditions" if conditions else "the arena's own conditions"
            why = (f"none was played under {asked}: its {other} games were played under others (`playground games "
                   f"--arena {args.arena}` lists them in its conditions column; {hint} rates them)")
        elif earlier and abandoned:
            why = (f"the bots' files have changed since their {earlier} games there were played (a retrained bot "
                   f"counts afresh), and {abandoned} rounds were abandoned")
        elif earlier:
            why = (f"the bots' files have changed since their {earlier} games there were played (a retrained bot "
                   f"counts afresh)")
        else:
            why = "its rounds there were all abandoned"
        print(f"no rated games in {args.arena} in {path}: {why}")
        return 0
    from playground.conditions import describe

    under = f"; games under {describe(conditions)} only" if conditions else ""
    print(f"ladder of {args.arena} from {path} (openskill; sorted by ordinal = mu - 3 sigma{under})")
    print(format_table(ratings))
    loose = unanchored_bots(ratings)
    if loose:
        print(anchoring_note(loose, args.arena, conditions=conditions))
    earlier = [t for t in tallies if t.earlier_versions]
    if earlier:  # a bot edited or retrained since (even a comment) counts afresh: its old games are not lost
        print("not rated, as the bot's file has changed since they were played (a new version counts afresh; "
              "playground tallies lists them): "
              + "; ".join(f"{t.player} vs {t.opponent}: {t.earlier_versions} games" for t in earlier))
    if other:
        print(f"not rated here: {other} games played under other conditions (`playground games --arena {args.arena}` "
              f"lists them in its conditions column; {hint} rates them)")
    return 0


def format_table(ratings: list) -> str:
    head = ("#", "name", "kind", "ordinal", "mu", "sigma", "games")
    body = [(str(i), r.name, r.kind, f"{r.ordinal:.1f}", f"{r.mu:.1f}", f"{r.sigma:.1f}", str(r.games))
            for i, r in enumerate(ratings, 1)]
    return aligned(head, body, right={0, 3, 4, 5, 6})
