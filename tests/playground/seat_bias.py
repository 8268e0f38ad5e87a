"""How unlike the two seats of each arena are: seat 0's and seat 1's wins when a bot plays itself.

    python tests/playground/seat_bias.py [--games 200] [--bots heuristic:5 heuristic:3]

Each game is one seed with both seats the same bot (fresh per-seat seeds), so a seat's edge
shows as the gap between its wins and the other seat's. Why the web UI swaps a person's seat
every round by default (``playground.session.SIDES``). Not a test: it prints numbers.
"""

from __future__ import annotations

import argparse

from agents.evaluation import wilson
from agents.play import as_policy, play_game
from envs.registry import ARENAS


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--games", type=int, default=200, help="games per arena and bot (default: 200)")
    p.add_argument("--bots", nargs="+", default=["heuristic:5", "heuristic:3"], help="bots that play themselves")
    args = p.parse_args()
    print(f"{'arena':20} {'bot':12} {'seat 0':>7} {'seat 1':>7} {'draws':>6}  seat 0's share of decided games (95% Wilson)")
    for arena in ARENAS:
        for spec in args.bots:
            a, b = as_policy(spec, arena, "a"), as_policy(spec, arena, "b")
            wins = [0, 0, 0]
            for seed in range(args.games):
                a.reset(2 * seed)
                b.reset(2 * seed + 1)
                winner = play_game(arena, a, b, seed=seed)[0]
                wins[2 if winner is None else winner] += 1
            decided = wins[0] + wins[1]
            lo, hi = wilson(wins[0], decided) if decided else (0.0, 1.0)
            share = f"{wins[0] / decided:.0%} ({lo:.0%}-{hi:.0%})" if decided else "-"
            print(f"{arena:20} {spec:12} {wins[0]:7d} {wins[1]:7d} {wins[2]:6d}  {share}", flush=True)


if __name__ == "__main__":
    main()
