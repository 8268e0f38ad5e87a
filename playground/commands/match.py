"""``playground match``: headless games between two policies, seeded pairs with sides swapped."""

from __future__ import annotations

import argparse
import json
import sys
import time

from pathlib import Path

from agents.bot_calls import watch_stuck_bots
from agents.play import BOT_ERRORS, play_pair
from agents.specs import make_policy, valid_spec_help
from envs.registry import ARENAS, arena_class
from playground import argtypes, stats, usage_hints
from playground.errors import CliError, first_line
from playground.output_paths import output_file
from playground.evaluate import forfeit_lines, forfeits_of, score_totals


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "match",
        help="play headless games between two bots and print the result",
        description=(
            "Play GAMES headless games between P0 and P1. Games come in pairs on the same "
            "seed with seats swapped, so an odd count is rounded up. Wins are counted per "
            "policy, not per seat: p0_wins are games P0 won from either seat."
        ),
    )
    p.add_argument("--arena", default="tank", help=f"arena to play: {', '.join(ARENAS)} (default: tank)")
    p.add_argument("--p0", default="heuristic:5", metavar="SPEC",
                   help=f"first policy spec ({', '.join(valid_spec_help())}; default: heuristic:5)")
    p.add_argument("--p1", default="random", metavar="SPEC", help="second policy spec (default: random)")
    usage_hints.takes_as_options(p, "its arena and players", "--arena", "--p0", "--p1")  # eval's ARENA A B
    p.add_argument("--games", type=argtypes.positive_int, default=20, help="number of games, rounded up to pairs (default: 20)")
    p.add_argument("--seed", type=argtypes.seed, default=0, help="seed of the first pair; pair i uses seed+i (default: 0)")
    p.add_argument("--time-limit", type=argtypes.seconds, default=None, help="seconds per game (default: the arena's)")
    p.add_argument("--move-time", type=argtypes.move_seconds, default=None, metavar="SECONDS", help=argtypes.MOVE_TIME_HELP)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--mute-bots", action="store_true", help="drop what py: bots print (by default it goes to stderr, beside the progress)")
    p.add_argument("--gif", type=Path, default=None, metavar="FILE.gif",
                   help="also film the first game (P0 in seat 0, the first seed) as an animated top-down GIF, "
                        "15 pictures a second in real time; for a README, a paper or a bug report")
    p.add_argument("--gif-size", type=argtypes.positive_int, default=320, metavar="PX",
                   help="the GIF's longer side in pixels, 32..800 (default: 320; a minute of play at 800 px holds about "
                        "600 MB while the GIF is written)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    arena_class(args.arena)
    a = make_policy(args.p0, args.arena)
    b = make_policy(args.p1, args.arena)
    pairs = (args.games + 1) // 2
    argtypes.check_seed_range(args.seed, pairs)
    film = _filmstrip(args)
    results = []
    watch_stuck_bots()  # a py: bot stuck in act is named, not just a silent hang
    start = time.perf_counter()
    show_progress = not args.json and sys.stderr.isatty()
    error = None
    for i in range(pairs):
        try:
            filming = {"observer": film} if film is not None and i == 0 else {}  # it keeps the first game only
            results.extend(play_pair(args.arena, a, b, args.seed + i, time_limit=args.time_limit,
                                     move_time=args.move_time, **filming))
        except BOT_ERRORS as exc:  # the games before it are reported, then the error
            error = exc
            break
        if show_progress:
            print(f"\r{len(results)}/{2 * pairs} games", end="", file=sys.stderr, flush=True)
    if show_progress:
        print(file=sys.stderr)
    elapsed = time.perf_counter() - start
    if error is not None and not results:
        if args.json:
            print(json.dumps({"arena": args.arena, "p0": a.spec, "p1": b.spec, "games": 0, "seed": args.seed,
                              "error": {"message": first_line(error), "seed": args.seed}}))
        raise error
    wins_a = sum(r.winner == "A" for r in results)
    wins_b = sum(r.winner == "B" for r in results)
    draws = len(results) - wins_a - wins_b
    causes: dict[str, int] = {}
    for r in results:
        causes[r.end_cause] = causes.get(r.end_cause, 0) + 1
    summary = {
        "arena": args.arena,
        "p0": a.spec,
        "p1": b.spec,
        "games": len(results),
        "p0_wins": wins_a,
        "p1_wins": wins_b,
        "draws": draws,
        "p0_score": (wins_a + 0.5 * draws) / len(results),
        "p0_score_interval": list(stats.wilson_interval(wins_a, draws, wins_b)),  # 95%, as eval's
        "p0_win_rate": wins_a / len(results),  # a draw no win, as the bars read
        "p0_win_rate_interval": list(stats.wilson_interval(wins_a, 0, len(results) - wins_a)),
        "end_causes": causes,
        "forfeits": forfeits_of(results, a.spec, b.spec),  # what the forfeiting bot did wrong
        "score_name": arena_class(args.arena).score_name,  # the arena's scoreboard at the end (goals, ...)
        "score_totals": score_totals(results),
        "mean_game_seconds": sum(r.steps for r in results) / len(results) / 60.0,
        "seed": args.seed,
        "wall_seconds": elapsed,
    }
    if film is not None and results:
        film.save(args.gif)
        summary["gif"] = str(args.gif)
    if error is not None:
        summary["error"] = {"message": first_line(error), "seed": args.seed + len(results) // 2}
    if args.json:
        print(json.dumps(summary))
    else:
        played = max(1, len(results) // 2)  # (a bot's error can stop it before the pairs asked for)
        print(f"{args.arena}: {a.spec} vs {b.spec}, {len(results)} games (seeds {args.seed}..{args.seed + played - 1}, sides swapped)")
        na, nb = (f"P0 {a.spec}", f"P1 {b.spec}") if a.spec == b.spec else (a.spec, b.spec)  # a bot against itself
        print(f"  {na:>14} wins {wins_a:4d}   {nb} wins {wins_b:4d}   draws {draws:4d}")
        lo, hi = summary["p0_score_interval"]
        print(f"  score {100 * summary['p0_score']:.1f}% [{100 * lo:.1f}%, {100 * hi:.1f}%] for {a.spec}; ends: "
              + ", ".join(f"{k} {v}" for k, v in sorted(causes.items())))
        if draws:
            lo, hi = summary["p0_win_rate_interval"]
            print(f"  won {100 * summary['p0_win_rate']:.1f}% [{100 * lo:.1f}%, {100 * hi:.1f}%] of the games by {a.spec}, "
                  "a draw no win")
        for line in forfeit_lines(summary["forfeits"]):
            print(f"  forfeit: {line}")
        tot = summary["score_totals"]
        n = max(len(results), 1)  # a mean per game reads; a sum of distances over 200 games does not
        print(f"  scoreboard at the end ({summary['score_name']}), per game: {a.spec} {tot[0] / n:.2f}, "
              f"{b.spec} {tot[1] / n:.2f}; {round(tot[0], 2):g} : {round(tot[1], 2):g} in all")
        print(f"  mean game {summary['mean_game_seconds']:.1f} s of play; {len(results) / elapsed:.1f} games/s")
        if film is not None:
            print(f"  the first game filmed: {args.gif}")
    if error is not None:
        print(f"playground match: a bot's error stopped the match after {len(results)} games; "
              f"the result above is of those", file=sys.stderr)
        raise error
    return 0


def _filmstrip(args: argparse.Namespace):
    return None if args.gif is None else filmstrip_for(args.gif, args.gif_size)


def filmstrip_for(path: Path, size: int):
    """A ``Filmstrip`` for ``--gif PATH --gif-size PX`` (match, demos replay), the flags checked first."""
    from envs.drawing import Filmstrip

    if path.suffix.lower() != ".gif":
        raise CliError(f"--gif {path}: give a file name ending in .gif")
    if not 32 <= size <= 800:
        raise CliError(f"--gif-size {size}: must be 32..800 pixels")
    output_file(path, "--gif")
    return Filmstrip(size=size)

