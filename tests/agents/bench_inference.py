"""Benchmark: one greedy decision of a checkpoint policy at batch 1 (issue bar: <= 50 us).

    /tmp/venvtest/bin/python tests/agents/bench_inference.py [CHECKPOINT]

Prints the median microseconds per ``QPolicy.act`` (numpy, what matches and the UI
use) beside two peers: the bare numpy matmuls of the same MLP, and the torch
module under ``torch.inference_mode``. Without a checkpoint it builds a fresh
dueling [128, 128] network with delta inputs (the default preset).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from agents.checkpoint import QPolicy, checkpoint_metadata, load_checkpoint, save_checkpoint
from agents.dqn import QNetwork
from envs.registry import arena_class
from envs.tank import TankArena


def median_us(fn, obs: np.ndarray, repeats: int = 7, number: int = 2000) -> float:
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        for i in range(number):
            fn(obs[i % len(obs)])
        samples.append((time.perf_counter() - t) / number * 1e6)
    return statistics.median(samples)


def main(argv: list[str]) -> int:
    torch.set_num_threads(1)
    if argv:
        ckpt = load_checkpoint(argv[0])  # any arena: the file's own metadata says which
    else:
        net = QNetwork(len(TankArena.features), len(TankArena.actions), (128, 128), True, True)
        path = Path(tempfile.mkdtemp()) / "bench.safetensors"
        save_checkpoint(path, net.numpy_tensors(), checkpoint_metadata("tank", "dueling-dqn", net.config()))
        ckpt = load_checkpoint(path, "tank")
    policy = QPolicy(ckpt)
    net_cfg = ckpt.metadata["network"]
    cls = arena_class(ckpt.arena)
    module = QNetwork(len(cls.features), len(cls.actions), tuple(net_cfg["hidden"]), net_cfg["dueling"], net_cfg.get("inputs") == "obs+delta")
    module.load_state_dict({k: torch.from_numpy(v) for k, v in ckpt.tensors.items()})
    obs = np.random.default_rng(0).uniform(-1, 1, (256, len(cls.features))).astype(np.float32)

    layers = policy.layers + [policy.out]
    # the peers read what the net reads: with delta inputs, [obs, obs - previous obs]
    net_obs = np.concatenate([obs, obs - np.roll(obs, 1, axis=0)], axis=1) if policy.deltas else obs

    def bare_numpy(x):
        for w, b in layers[:-1]:
            x = np.maximum(x @ w + b, 0.0)
        return int(np.argmax(x @ layers[-1][0] + layers[-1][1]))

    def torch_act(x):
        with torch.inference_mode():
            return int(module(torch.from_numpy(x)).argmax())

    rows = [
        ("QPolicy.act (numpy)", median_us(policy.act, obs)),
        ("numpy matmul peer", median_us(bare_numpy, net_obs)),
        ("torch inference_mode", median_us(torch_act, net_obs, number=500)),
    ]
    print(f"network {net_cfg['hidden']} dueling={net_cfg['dueling']}, batch 1, median of 7 runs")
    for name, us in rows:
        print(f"  {name:<22} {us:7.1f} us per decision")
    ok = rows[0][1] <= 50.0
    print(f"bar <= 50 us: {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
