"""The worker side of ``agents.vec_env.ChunkedVecEnv``: a chunk of envs and the message loop
of its process. Kept free of torch and Stable-Baselines3 so a spawned worker starts fast."""

from __future__ import annotations

import signal
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from agents.child_process import die_with_parent


class Chunk:
    """The envs of one worker: stepping with auto-reset, in SB3's conventions."""

    def __init__(self, factory: Callable[[list[int]], Any], indices: list[int]):
        self.host = factory(indices)
        self.envs = list(self.host.envs)
        if len(self.envs) != len(indices):
            raise ValueError(f"factory built {len(self.envs)} envs for {len(indices)} indices")

    def run_calls(self, calls: Sequence[tuple[str, tuple]]) -> None:
        for name, args in calls:
            getattr(self.host, name)(*args)

    def reset(self, seeds: Sequence[int | None]) -> np.ndarray:
        return np.stack([env.reset(seed=s)[0] for env, s in zip(self.envs, seeds)])

    def step(self, actions: np.ndarray):
        obs, rews, dones, infos = [], [], [], []
        for env, a in zip(self.envs, actions):
            o, r, terminated, truncated, info = env.step(a)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = o
                o, _ = env.reset()
            obs.append(o)
            rews.append(r)
            dones.append(done)
            infos.append(info)
        return np.stack(obs), np.asarray(rews, np.float32), np.asarray(dones, bool), infos


def serve(conn, factory, indices: list[int]) -> None:
    """Worker loop: build the chunk, then answer messages until "close"."""
    die_with_parent()  # a trainer killed with -9 cannot close us: the kernel does
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the trainer's to handle; it closes us
    try:
        chunk = Chunk(factory, indices)
        conn.send(("ok", (chunk.envs[0].observation_space, chunk.envs[0].action_space)))
    except BaseException:  # report, then leave: the parent raises it
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        try:
            kind = msg[0]
            if kind == "close":
                conn.send(("ok", None))
                return
            chunk.run_calls(msg[1])
            if kind == "step":
                conn.send(("ok", chunk.step(msg[2])))
            elif kind == "reset":
                conn.send(("ok", chunk.reset(msg[2])))
            elif kind == "getattr":
                conn.send(("ok", [getattr(chunk.envs[k], msg[2]) for k in msg[3]]))
            else:
                raise ValueError(f"unknown message {kind!r}")
        except BaseException:
            conn.send(("error", traceback.format_exc()))
