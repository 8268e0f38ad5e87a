"""Benchmark: one decision of the Markov ensemble + rules (issue 6 bar: <= 100 us), and of the
distilled net, beside the scripted teacher measured in the same run.

    PYTHONPATH=. /tmp/venvtest/bin/python tests/agents/bench_markov.py [--minutes 5]

Records MINUTES of ``heuristic:5`` vs ``heuristic:3`` on shooter (as ``playground demos
generate`` does), fits the ensemble over the arena's fixed action table and over the
demonstrations' own (``action_table="extracted"``), and times ``act`` on the recorded
observations (each policy keeps its action history, as in play). The distilled nets are
trained on the demonstrations only (no bootstrap) for a few epochs: their speed depends on
the shape, not on the fit. Prints median microseconds per decision; no timed asserts.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time

import numpy as np


def median_us(policy, obs: np.ndarray, repeats: int = 7, number: int = 2000) -> float:
    samples = []
    for _ in range(repeats):
        policy.reset(0)
        t = time.perf_counter()
        for i in range(number):
            policy.act(obs[i % len(obs)])
        samples.append((time.perf_counter() - t) / number * 1e6)
    return statistics.median(samples)


def main(argv: list[str]) -> int:
    import torch

    from agents.bc import train_bc
    from agents.demo_data import demo_episodes
    from agents.demo_actions import extract_table
    from agents.markov import MarkovPolicy, fit_markov
    from agents.specs import make_policy
    from playground.demos import generate, load_demonstrations

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=5.0)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    root = tempfile.mkdtemp()
    res = generate("shooter", "heuristic:5", "heuristic:3", args.minutes, root=root, player="bench", progress=False)
    eps = demo_episodes(load_demonstrations([res.dataset_id], "shooter", root=root))
    obs = np.concatenate([o for o, _ in eps])
    act = np.concatenate([a for _, a in eps])
    rows = [("heuristic:5 (peer)", median_us(make_policy("heuristic:5", "shooter"), obs))]
    for table in ("fixed", "extracted"):
        ens = fit_markov("shooter", eps, action_table=table)
        rows.append((f"markov, {table} table ({len(ens.table)} rows)", median_us(MarkovPolicy(ens, seed=0), obs)))
    extracted = extract_table("shooter", act)
    for label, kw in [("distilled single [256]", {}),
                      ("distilled split [256]+[32,32], history 4", {"heads": "split", "history": 4})]:
        net = train_bc("shooter", obs, act, hidden=(256,), epochs=1, table=extracted, table_source="extracted", **kw)
        rows.append((label, median_us(net.sampling_policy(), obs)))
    print(f"shooter, {len(obs):,} recorded decisions, batch 1, median of 7 runs")
    for name, us in rows:
        print(f"  {name:<44} {us:7.1f} us per decision")
    worst = max(us for name, us in rows if name.startswith("markov"))
    print(f"Markov bar <= 100 us: {'met' if worst <= 100 else 'NOT met'} (slowest ensemble {worst:.1f} us)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
