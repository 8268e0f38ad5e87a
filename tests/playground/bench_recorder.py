"""Benchmark the recorder: cost of ``record`` per decision tick and of ``end_round`` per episode.

    /tmp/venvtest/bin/python tests/playground/bench_recorder.py [--arena tank] [--rounds 12]

Each round is 60 s of game time (1800 decisions) of real observations and controls from a
headless random-vs-heuristic game, recorded into a fresh dataset in a temporary folder with
events, DART noise and input latency in the infos, as the live loop does. The game itself is
played beforehand, so only the recorder is timed. Commits are timed with fsync on (the
default, ``durable=True``) and off, on a dataset that grows by one episode per round, and
once more after it has grown to an hour of play. Bars (issue 4): mean record cost <= 1 ms per
tick, commit <= 50 ms per episode.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from agents.specs import make_policy
from envs.arena import DECISION_INTERVAL
from envs.registry import arena_class
from playground.recorder import Recorder, dart_perturb

ROUND_SECONDS = 60.0


def play_source(arena: str, decisions: int, seed: int = 0) -> list[tuple]:
    """Decisions of real play: (obs, clean controls, executed controls, events, physics step)."""
    cls = arena_class(arena)
    a = cls(time_limit=ROUND_SECONDS)
    me, rival = make_policy("heuristic:2", arena), make_policy("random", arena)
    rng = np.random.default_rng(seed)
    out: list[tuple] = []
    game = 0
    while len(out) < decisions:
        a.reset(seed + game)
        me.reset(game)
        rival.reset(game + 1)
        game += 1
        while not a.done and len(out) < decisions:
            obs = a.observe(0)
            clean = np.asarray(me.act(obs), np.float32)
            executed = dart_perturb(clean, 0.2, rng, a.controller)
            events = []
            for _ in range(DECISION_INTERVAL):
                events += a.step(executed, rival.act(a.observe(1)))
                if a.done:
                    break
            out.append((obs, clean, executed, events, len(out) * DECISION_INTERVAL + DECISION_INTERVAL))
    return out


def run(arena: str, rounds: int, grow_to_minutes: float) -> dict[str, float]:
    n = int(round(ROUND_SECONDS / (DECISION_INTERVAL / 60.0)))
    source = play_source(arena, n)
    final_obs = source[-1][0]
    results: dict[str, float] = {}
    for durable in (True, False):
        with tempfile.TemporaryDirectory(prefix="bench_recorder_") as root:
            rec = Recorder(Path(root), arena, "bench", durable=durable)
            per_tick, commits = [], []
            for r in range(rounds):
                rec.begin_round(seed=r, seat=0, opponent="random", dart_level=0.2)
                ticks = []
                for i, (obs, clean, executed, events, step) in enumerate(source):
                    t = time.perf_counter()
                    rec.record(obs, clean, reward=0.0, terminated=False, truncated=i == n - 1,
                               info={"events": events, "step": step, "executed": executed,
                                     "frame_time": 1 / 30, "input_latency_ms": 20.0})
                    ticks.append(time.perf_counter() - t)
                per_tick.append(statistics.mean(ticks))
                t = time.perf_counter()
                rec.end_round(final_obs, winner=None, end_cause="timeout")
                commits.append(time.perf_counter() - t)
            tag = "fsync" if durable else "no_fsync"
            results[f"record_ms_per_tick_mean_{tag}"] = 1e3 * statistics.mean(per_tick)
            results[f"record_ms_per_tick_median_{tag}"] = 1e3 * statistics.median(per_tick)
            # the first commit creates the dataset (imports, folder rename): reported apart
            results[f"create_ms_{tag}"] = 1e3 * commits[0]
            results[f"commit_ms_median_{tag}"] = 1e3 * statistics.median(commits[1:])
            results[f"commit_ms_mean_{tag}"] = 1e3 * statistics.mean(commits[1:])
            results[f"commit_ms_max_{tag}"] = 1e3 * max(commits[1:])
            if durable and grow_to_minutes > 0:
                # grow the dataset cheaply to grow_to_minutes of play, then time a few commits more
                while len(commits) * ROUND_SECONDS / 60 < grow_to_minutes:
                    rec.begin_round(seed=0, seat=0, opponent="random")
                    for obs, clean, executed, events, step in source:
                        rec.record(obs, clean, info={"step": step, "executed": executed})
                    t = time.perf_counter()
                    rec.end_round(final_obs, winner=None, end_cause="timeout")
                    commits.append(time.perf_counter() - t)
                results["grown_minutes"] = len(commits) * ROUND_SECONDS / 60
                results["grown_size_mb"] = sum(f.stat().st_size for f in rec.h5_path.parent.rglob("*") if f.is_file()) / 1e6
                results["commit_ms_median_grown_fsync"] = 1e3 * statistics.median(commits[-5:])
    results["decisions_per_round"] = n
    return results


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arena", default="tank")
    p.add_argument("--rounds", type=int, default=12, help="60 s rounds per setting (default: 12)")
    p.add_argument("--grow-to", type=float, default=60.0, help="minutes of play to grow the dataset to (default: 60; 0 skips)")
    args = p.parse_args(argv)
    if args.rounds < 2:
        p.error("--rounds must be at least 2")
    r = run(args.arena, args.rounds, args.grow_to)
    print(f"recorder benchmark: {args.arena}, {args.rounds} rounds of {ROUND_SECONDS:.0f} s ({r['decisions_per_round']} decisions each)")
    for tag, label in (("fsync", "durable=True (default)"), ("no_fsync", "durable=False")):
        print(f"  {label}")
        print(f"    record per tick   mean {r[f'record_ms_per_tick_mean_{tag}']:.4f} ms   median {r[f'record_ms_per_tick_median_{tag}']:.4f} ms   (bar 1 ms)")
        print(f"    commit per round  median {r[f'commit_ms_median_{tag}']:.1f} ms   mean {r[f'commit_ms_mean_{tag}']:.1f} ms   "
              f"max {r[f'commit_ms_max_{tag}']:.1f} ms   (bar 50 ms; first, creating the dataset: {r[f'create_ms_{tag}']:.1f} ms)")
    if "grown_minutes" in r:
        print(f"  after growing to {r['grown_minutes']:.0f} min of play ({r['grown_size_mb']:.1f} MB): "
              f"commit median {r['commit_ms_median_grown_fsync']:.1f} ms (last 5, fsync)")
    ok = r["record_ms_per_tick_mean_fsync"] <= 1.0 and r["commit_ms_median_fsync"] <= 50.0
    print("bars met" if ok else "BARS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
