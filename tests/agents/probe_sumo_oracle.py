"""Probe: could better play on top of the shipped sumo bot beat heuristic:5? A clairvoyant planner.

    /tmp/venvtest/bin/python tests/agents/probe_sumo_oracle.py [--seeds 0-19] [--opponent SPEC]
        [--horizon 4] [--segment 4] [--bot static/bots/sumo_ppo.safetensors]

The planner drives seat 0 and cheats: every ``segment`` decisions it copies the whole
game (physics, the heuristic's drawn style and its random generator), tries each of
the 34 action rows for one segment and the bot's own choice, lets the bot play on for
``horizon`` seconds against the exact copy, and keeps the first choice that leads to a
win (the bot's own choice when none does). No real policy knows the rival's style or
its next random draw, so its win rate is an optimistic ceiling for a learner that
starts from this bot, not a bot to ship. Each game is also played by the bot alone,
so the two columns compare the same games.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time

import numpy as np

from agents.evaluation import wilson
from agents.play import policy_seeds
from agents.specs import make_policy
from envs.arena import DECISION_INTERVAL, PHYSICS_DT
from envs.registry import arena_class

SumoArena = arena_class("sumo")
ROWS = SumoArena.actions.table
FOLLOW = len(ROWS)  # choice index meaning "what the bot would do"


def play_for(game, bot, rival, choice: int, decisions: int) -> None:
    """Play ``decisions`` decisions with seat 0 on row ``choice`` (or the bot's own pick)."""
    for _ in range(decisions):
        if game.done:
            return
        c0 = np.asarray(bot.act(game.observe(0)), np.float32) if choice == FOLLOW else ROWS[choice]
        c1 = np.asarray(rival.act(game.observe(1)), np.float32)
        for _ in range(DECISION_INTERVAL):
            game.step_trusted(c0, c1)
            if game.done:
                return


def rollout_wins(game, bot, rival, choice: int, segment: int, lookahead: int, dice: list) -> int:
    """Seat 0's wins over roll-outs of ``choice``, each on a copy of the game: with the rival's
    own random generator (a ``None`` in ``dice``) or re-seeded from the entry."""
    wins = 0
    for d in dice:
        g, b, r = copy.deepcopy((game, bot, rival))
        if d is not None:
            r.rng = np.random.default_rng(d)
        play_for(g, b, r, choice, segment)
        play_for(g, b, r, FOLLOW, lookahead)
        wins += g.done and g.winner == 0
    return wins


def play(seed: int, bot_spec: str, rival_spec: str, horizon: float, segment: int,
         fresh_dice: int = 0) -> tuple[int | None, object]:
    """One game from arena seed ``seed``; horizon 0 is the bot alone. Returns (winner, rival).

    ``fresh_dice`` K > 0: each choice is rolled out K times with the rival's random
    generator re-seeded (the same K seeds for every choice), so the planner knows the
    rival's style but not its dice; the choice with the most wins is kept."""
    game = SumoArena()
    game.reset(seed)
    s0, s1 = policy_seeds(seed)  # the match runner's, so the bot-alone games are its games
    bot, rival = make_policy(bot_spec, "sumo"), make_policy(rival_spec, "sumo")
    bot.reset(s0)
    rival.reset(s1)
    lookahead = int(round(horizon / (DECISION_INTERVAL * PHYSICS_DT)))  # decisions
    while not game.done:
        pick = FOLLOW
        if lookahead:
            # the same re-seeds for every choice, so choices are compared on the same dice
            dice = np.random.default_rng([seed, game.step_count]).integers(2**31, size=fresh_dice).tolist() or [None]
            best = 0
            for choice in [FOLLOW, *range(len(ROWS))]:
                wins = rollout_wins(game, bot, rival, choice, segment, lookahead, dice)
                if wins > best:
                    pick, best = choice, wins
                if best == len(dice):
                    break
        play_for(game, bot, rival, pick, segment)
    return game.winner, rival


def seed_list(text: str) -> list[int]:
    try:
        lo, _, hi = text.partition("-")
        seeds = list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds wants FIRST-LAST or one seed, got {text!r}") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"--seeds {text!r} is empty: put the lower seed first")
    return seeds


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=seed_list, default=seed_list("0-19"), help="arena seeds, FIRST-LAST (default 0-19)")
    ap.add_argument("--opponent", default="heuristic:5", help="seat 1's policy spec (default heuristic:5)")
    ap.add_argument("--bot", default="static/bots/sumo_ppo.safetensors", help="the policy the planner starts from")
    ap.add_argument("--horizon", type=float, default=4.0, help="seconds the bot plays on after each tried row (default 4)")
    ap.add_argument("--segment", type=int, default=4, help="decisions each tried row is held (default 4, 133 ms)")
    ap.add_argument("--fresh-dice", type=int, default=0, metavar="K",
                    help="roll each choice out K times with the rival's dice re-seeded: the planner "
                         "knows the rival's style but not its random draws (default 0: it knows both)")
    args = ap.parse_args(argv)
    if args.horizon <= 0 or args.segment < 1 or args.fresh_dice < 0:
        ap.error("--horizon must be positive, --segment at least 1 and --fresh-dice at least 0")
    totals = {"bot": [0, 0, 0], "oracle": [0, 0, 0]}  # wins, draws, losses
    start = time.perf_counter()
    print(f"seat 0: {args.bot} alone, then with the clairvoyant planner; seat 1: {args.opponent}")
    for n, seed in enumerate(args.seeds, 1):
        row = []
        for name, horizon in (("bot", 0.0), ("oracle", args.horizon)):
            winner, rival = play(seed, args.bot, args.opponent, horizon, args.segment, args.fresh_dice)
            totals[name][{0: 0, None: 1, 1: 2}[winner]] += 1
            row.append({0: "win", None: "draw", 1: "loss"}[winner])
        style = " ".join(f"{k}={getattr(rival, k):.2f}" for k in getattr(rival, "STYLE_RANGES", {}))
        print(f"[{n}/{len(args.seeds)}] seed {seed:>5}  bot {row[0]:<4}  oracle {row[1]:<4}  {style}"
              f"  ({time.perf_counter() - start:.0f} s)", flush=True)
    games = len(args.seeds)
    for name, (w, d, l) in totals.items():
        lo, hi = wilson(w, games)
        print(f"{name:>6}: {w} W / {d} D / {l} L of {games}: {w / games:.1%} won (95% Wilson {lo:.1%}-{hi:.1%})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
