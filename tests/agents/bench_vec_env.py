"""Benchmark: self-play PPO learner steps per second with the envs in worker processes
(``--workers N``) beside the peer measured in the same run, the envs in the trainer's own
process (``--workers 0``).

    PYTHONPATH=. /tmp/venvtest/bin/python tests/agents/bench_vec_env.py [--steps 200000] [--workers 2] [--repeats 3]

Each configuration trains the sumo recipe's network and PPO settings (16 envs by default,
4096-step rollouts, [128, 128]) for ``--steps`` learner steps; repeats alternate the two so machine
noise hits both. Prints the median steps/s of each and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path


def run(workers: int, steps: int, folder: Path, n_envs: int = 16) -> float:
    from agents.selfplay import SelfPlayArgs, train_selfplay

    args = SelfPlayArgs(total_steps=steps, n_envs=n_envs, n_steps=4096 // n_envs, hidden=(128, 128), ent_coef=0.003,
                        anchor_share=0.8, dense="sumo_pin", eval_every=10**12, eval_games=2, workers=workers,
                        out=str(folder / f"bench_w{workers}.safetensors"))
    t0 = time.perf_counter()
    summary = train_selfplay(args, progress=False)
    # the final evaluation (2 games x 3 opponents) is in the wall time of both: it is small
    return summary["steps"] / (time.perf_counter() - t0)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=200_000, help="learner steps per run (default: 200000)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the measured configuration (default: 2)")
    p.add_argument("--repeats", type=int, default=3, help="runs of each configuration (default: 3)")
    p.add_argument("--n-envs", type=int, default=16, help="envs (rollouts stay 4096 steps per update; default: 16)")
    a = p.parse_args(argv)
    folder = Path(tempfile.mkdtemp())
    rates: dict[int, list[float]] = {0: [], a.workers: []}
    for _ in range(a.repeats):
        for w in rates:
            rates[w].append(run(w, a.steps, folder, a.n_envs))
            print(f"  workers={w}: {rates[w][-1]:,.0f} steps/s", flush=True)
    base, ours = statistics.median(rates[0]), statistics.median(rates[a.workers])
    print(f"sumo self-play, {a.n_envs} envs, {a.steps:,} steps x {a.repeats}: workers={a.workers} {ours:,.0f} steps/s (median); "
          f"peer workers=0 {base:,.0f} steps/s; ratio {ours / base:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
