"""Benchmark: one greedy decision of an ``sb3:`` policy at batch 1 (issue bar: <= 50 us).

    PYTHONPATH=. /tmp/venvtest/bin/python tests/agents/bench_sb3_inference.py [ZIP ...]

Without arguments it saves fresh sumo PPO ([64, 64] MLP) and RecurrentPPO (64-unit
LSTM, [64, 64]) files. For each it prints the median microseconds of
``SB3Policy.act`` (the safe loader's numpy pass, what matches and the UI use)
beside the peer measured in the same run: SB3's own ``model.predict`` at batch 1.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import torch
from bench_inference import median_us  # the same timing loop as the checkpoint benchmark (this folder)


def fresh_files(folder: Path) -> list[Path]:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    from agents.gym_env import SingleSeatEnv

    env = SingleSeatEnv("sumo", "random")
    arch = {"net_arch": [64, 64], "activation_fn": torch.nn.ReLU}
    PPO("MlpPolicy", env, policy_kwargs=arch, device="cpu").save(folder / "ppo.zip")
    RecurrentPPO("MlpLstmPolicy", env, policy_kwargs={**arch, "lstm_hidden_size": 64}, device="cpu").save(folder / "lstm.zip")
    return [folder / "ppo.zip", folder / "lstm.zip"]


def main(argv: list[str]) -> int:
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    from agents.sb3_policy import SB3Policy

    torch.set_num_threads(1)
    files = [Path(a) for a in argv] or fresh_files(Path(tempfile.mkdtemp()))
    obs = np.random.default_rng(0).uniform(-1, 1, (256, 23)).astype(np.float32)
    for path in files:
        ours = SB3Policy(path, "sumo")
        ours.reset()
        model = (RecurrentPPO if ours.family == "recurrent" else PPO).load(path, device="cpu")
        state = {"s": None}

        def peer(o, model=model):
            a, state["s"] = model.predict(o[None], state=state["s"], deterministic=True)
            return a

        print(f"{path.name} ({ours.family}): sb3: policy {median_us(ours.act, obs):6.1f} us/decision; "
              f"peer SB3 model.predict {median_us(peer, obs, number=200):6.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
