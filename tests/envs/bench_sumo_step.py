"""Benchmark: microseconds per sumo decision, beside peers measured in the same run.

    PYTHONPATH=. /tmp/venvtest/bin/python tests/envs/bench_sumo_step.py [--decisions 20000] [--repeats 5]

A decision of ``SingleSeatEnv("sumo", opponent="heuristic:5")`` (what self-play PPO steps)
is two observations, the heuristic's rules, the controls checks and two physics steps. The
peers put it in context: the arena's two physics steps alone (``step_trusted``, no
observation, no opponent) and the floor under them, two bare ``space.step`` calls of the
same two-ball space. Repeats alternate the three so machine noise hits all; the medians
and the ratios to the bare physics are printed. No number here is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from agents.gym_env import SingleSeatEnv
from envs.arena import DECISION_INTERVAL, PHYSICS_DT
from envs.sumo import SumoArena


def env_decision(n: int) -> float:
    """us per decision of the Gymnasium face with heuristic:5 inside (random table rows)."""
    env = SingleSeatEnv("sumo", opponent="heuristic:5", seat=0)
    env.reset(seed=1)
    actions = list(np.random.default_rng(0).integers(0, len(SumoArena.actions), n))  # np.int64, as a VecEnv passes
    t0 = time.perf_counter()
    for a in actions:
        if env.step(a)[2]:
            env.reset()
    return (time.perf_counter() - t0) / n * 1e6


def arena_physics(n: int) -> float:
    """us per decision of the arena's physics steps alone: the same table rows, no observing."""
    arena = SumoArena()
    arena.reset(1)
    rows = SumoArena.actions.table
    rng = np.random.default_rng(0)
    pairs = [(rows[i], rows[j]) for i, j in rng.integers(0, len(rows), (n, 2))]
    t0 = time.perf_counter()
    for c0, c1 in pairs:
        for _ in range(DECISION_INTERVAL):
            arena.step_trusted(c0, c1)
            if arena.done:
                arena.reset(1)
                break
    return (time.perf_counter() - t0) / n * 1e6


def bare_space(n: int) -> float:
    """us per decision of ``space.step`` alone on the arena's two-ball space (balls kept on)."""
    arena = SumoArena(time_limit=1e9)
    arena.reset(1)
    space = arena.space
    t0 = time.perf_counter()
    for _ in range(n):
        for _ in range(DECISION_INTERVAL):
            space.step(PHYSICS_DT)
    return (time.perf_counter() - t0) / n * 1e6


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--decisions", type=int, default=20_000, help="decisions per measurement (default: 20000)")
    p.add_argument("--repeats", type=int, default=5, help="measurements of each (default: 5)")
    a = p.parse_args(argv)
    runs = {"env decision (heuristic:5)": env_decision, "arena physics only": arena_physics,
            "bare space.step": bare_space}
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(a.repeats):
        for name, fn in runs.items():
            times[name].append(fn(a.decisions))
    floor = statistics.median(times["bare space.step"])
    print(f"sumo, {a.decisions:,} decisions x {a.repeats} (median us per decision, {DECISION_INTERVAL} physics steps each):")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"  {name:28s} {m:7.2f} us   {m / floor:5.1f}x bare space.step")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
