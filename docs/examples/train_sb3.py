"""Train a bot of your own with Stable-Baselines3, save it, and play it against the playground's.

    python docs/examples/train_sb3.py                    # sumo, against random, 100,000 steps
    playground eval sumo sb3:sumo_sb3_ppo.zip random --games 100   # found in the models folder
    playground serve --arena sumo --opponent sb3:sumo_sb3_ppo.zip  # and in every tab's Opponent list

It trains PPO in one seat of the Gymnasium env (`playground/Sumo-v0` and the others) against a
bot of the playground, with one of the arena's named reward sets as a wrapper (sumo's eq1: seed
001_'s dense terms and its stalemate penalty; `playground arenas sumo` lists the sets), saves the
model where `playground train` writes its checkpoints, and then plays the saved file as `eval`
will: loaded by the safe loader (no unpickling), greedily, in seeded pairs of games with the seats
swapped, counting only who won. `playground arenas sumo` also lists the observation's features and
the action table the Discrete env steps with.

Measured on the 2-core development machine (2026-12-15): 90 s of training, then 11 wins, 28
draws and 1 loss in 40 games against random. That is a start, not a strong bot: the same budget
in tank (`--arena tank --reward default`) gave 5 wins and 24 losses against random, and
`playground train` (DQN family, self-play PPO) is the way to bots that beat the heuristics.

Run from the repository root, or anywhere with the playground installed (`pip install -e .`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
from stable_baselines3 import PPO

import envs  # registers playground/<Arena>-v0
from agents.play import play_pair
from agents.rewards import ShapedReward, parse_reward
from agents.specs import make_policy, models_dir


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arena", default="sumo", choices=sorted(envs.GYM_IDS))
    p.add_argument("--opponent", default="random", help="the bot to train against (any playground spec)")
    p.add_argument("--reward", default=None, help="a reward set of the arena, NAME or NAME:term=w,... "
                                                 "(default: eq1 in sumo, 'default' elsewhere)")
    p.add_argument("--steps", type=int, default=100_000, help="environment steps to train for")
    p.add_argument("--pairs", type=int, default=20, help="seeded pairs of games to evaluate the saved file on")
    p.add_argument("--out", type=Path, default=None, help="where to save (default: the models folder)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    env = gymnasium.make(envs.GYM_IDS[args.arena], opponent=args.opponent)
    reward = args.reward or ("eq1" if args.arena == "sumo" else "default")
    env = ShapedReward(env, parse_reward(args.arena, reward))  # info["sparse_reward"] keeps the outcome
    model = PPO("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0)
    model.learn(args.steps, progress_bar=True)

    out = args.out or models_dir() / f"{args.arena}_sb3_ppo.zip"  # (the UI lists a file under the arena its name starts with)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)

    mine, theirs = make_policy(f"sb3:{out}", args.arena), make_policy(args.opponent, args.arena)
    games = [g for seed in range(args.pairs) for g in play_pair(args.arena, mine, theirs, seed)]
    wins, losses = sum(g.winner == "A" for g in games), sum(g.winner == "B" for g in games)
    print(f"saved {out}\nagainst {args.opponent}: {wins} wins, {len(games) - wins - losses} draws, {losses} losses "
          f"in {len(games)} games\nplay it: playground serve --arena {args.arena} --opponent sb3:{out}")
    return {"out": out, "wins": wins, "losses": losses, "games": len(games)}


if __name__ == "__main__":
    main()
