"""A Stable-Baselines3 ``VecEnv`` whose envs run in a few worker processes, a chunk each.

SB3's ``SubprocVecEnv`` gives every env its own process and pays a pipe round trip per
env per step; ``DummyVecEnv`` runs them all on one core and deep-copies every step's
infos. Self-play on a small machine wants neither: here ``workers`` processes each step
``n_envs / workers`` envs per message, so the envs use the other cores while the main
process runs the policy and the PPO updates. ``workers=0`` steps the same envs in the
calling process (no pipes, no copies), so both paths share one implementation.

The envs are built in the worker by ``factory(indices)``, which must be picklable (a
module-level class or function). It returns an object with an ``envs`` list (gymnasium
envs, in ``indices`` order) and any methods the trainer wants to call there (``call``):
calls are queued and travel with the next ``step`` message, so an opponent swap or a
schedule value costs no extra round trip.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

# the worker side lives apart so a spawned worker does not import torch (via SB3) to start
from agents.vec_worker import Chunk, serve


class WorkerError(RuntimeError):
    """An env or a call failed inside a worker process (the worker's traceback is attached)."""


class ChunkedVecEnv(VecEnv):
    """``n_envs`` envs from ``factory`` in ``workers`` processes (0: in this process)."""

    def __init__(self, factory: Callable[[list[int]], Any], n_envs: int, workers: int = 0,
                 start_method: str = "spawn"):
        if n_envs < 1:
            raise ValueError(f"n_envs must be at least 1, got {n_envs}")
        if workers < 0:
            raise ValueError(f"workers must be 0 (in process) or more, got {workers}")
        workers = min(workers, n_envs)
        self.chunks_of = [[int(i) for i in c] for c in np.array_split(np.arange(n_envs), max(1, workers)) if len(c)]
        self.pending: list[list[tuple[str, tuple]]] = [[] for _ in self.chunks_of]
        self.local: Chunk | None = None
        self.conns = []
        self.procs = []
        self.closed = False
        self.broken = False  # a worker failed: replies are out of step, only close() is safe
        self._actions: np.ndarray | None = None
        if workers == 0:
            self.local = Chunk(factory, self.chunks_of[0])
            probe = self.local.envs[0]
        else:
            ctx = mp.get_context(start_method)
            for indices in self.chunks_of:
                parent, child = ctx.Pipe()
                p = ctx.Process(target=serve, args=(child, factory, indices), daemon=True)
                p.start()
                child.close()
                self.conns.append(parent)
                self.procs.append(p)
            try:
                spaces = [self._receive(k) for k in range(len(self.conns))]
            except BaseException:
                self._stop_workers(grace=0.0)
                raise
        obs_space, act_space = (probe.observation_space, probe.action_space) if self.local is not None else spaces[0]
        super().__init__(n_envs, obs_space, act_space)

    # ------------------------------------------------------------------ messages
    def _died(self, k: int) -> WorkerError:
        self.broken = True
        self.procs[k].join(timeout=1)
        return WorkerError(f"worker {k} (envs {self.chunks_of[k]}) died; exit code {self.procs[k].exitcode}")

    def _receive(self, k: int):
        try:
            status, payload = self.conns[k].recv()
        except (EOFError, OSError):
            raise self._died(k) from None
        if status == "error":
            # the other workers' replies to this message stay unread: nothing but close() from here
            self.broken = True
            raise WorkerError(f"worker {k} (envs {self.chunks_of[k]}) failed:\n{payload}")
        return payload

    def _send(self, k: int, msg: tuple) -> None:
        if self.broken:
            raise WorkerError("a worker failed earlier; close this env and make a new one")
        try:
            self.conns[k].send(msg)
        except (BrokenPipeError, EOFError, OSError):
            raise self._died(k) from None

    def _chunk_of(self, i: int) -> tuple[int, int]:
        for k, indices in enumerate(self.chunks_of):
            if indices[0] <= i <= indices[-1]:
                return k, i - indices[0]
        raise IndexError(f"env {i} out of range 0..{self.num_envs - 1}")

    def call(self, name: str, *args, env: int | None = None) -> None:
        """Queue ``host.name(*args)`` on the worker holding ``env`` (every worker when None);
        it runs before that worker's next step or reset."""
        targets = range(len(self.chunks_of)) if env is None else [self._chunk_of(env)[0]]
        for k in targets:
            self.pending[k].append((name, args))

    def _flush(self, k: int) -> list:
        calls, self.pending[k] = self.pending[k], []
        return calls

    # ------------------------------------------------------------------ VecEnv
    def reset(self):
        seeds = list(self._seeds)
        if self.local is not None:
            self.local.run_calls(self._flush(0))
            obs = self.local.reset(seeds)
        else:
            for k, indices in enumerate(self.chunks_of):
                self._send(k, ("reset", self._flush(k), [seeds[i] for i in indices]))
            obs = np.concatenate([self._receive(k) for k in range(len(self.conns))])
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)
        if self.local is None:
            for k, indices in enumerate(self.chunks_of):
                self._send(k, ("step", self._flush(k), self._actions[indices[0]:indices[-1] + 1]))

    def step_wait(self):
        if self.local is not None:
            self.local.run_calls(self._flush(0))
            return self.local.step(self._actions)
        parts = [self._receive(k) for k in range(len(self.conns))]
        obs = np.concatenate([p[0] for p in parts])
        rews = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        infos = [info for p in parts for info in p[3]]
        return obs, rews, dones, infos

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self.local is not None:
            for env in self.local.envs:
                env.close()
            return
        for conn in self.conns:
            try:
                conn.send(("close", []))
                if conn.poll(5.0):  # a stuck worker is terminated below, not waited for
                    conn.recv()
            except (BrokenPipeError, EOFError, OSError):
                pass
        self._stop_workers()

    def _stop_workers(self, grace: float = 5.0) -> None:
        for p in self.procs:
            p.join(timeout=grace)
            if p.is_alive():
                p.terminate()
                p.join(timeout=5)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        wanted = list(self._get_indices(indices))
        if self.local is not None:
            return [getattr(self.local.envs[i], attr_name) for i in wanted]
        out = []
        for i in wanted:  # one round trip per env: SB3 asks this rarely (render_mode at start-up)
            k, j = self._chunk_of(i)
            self._send(k, ("getattr", self._flush(k), attr_name, [j]))
            out.extend(self._receive(k))
        return out

    # the rest reaches in-process envs only: the trainer talks to workers through call()

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if self.local is None:
            raise NotImplementedError("set_attr reaches only in-process envs (workers=0); use call()")
        for i in self._get_indices(indices):
            setattr(self.local.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if self.local is None:
            raise NotImplementedError("env_method reaches only in-process envs (workers=0); use call()")
        return [getattr(self.local.envs[i], method_name)(*method_args, **method_kwargs) for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        from stable_baselines3.common import env_util

        if self.local is None:
            return [False for _ in self._get_indices(indices)]
        return [env_util.is_wrapped(self.local.envs[i], wrapper_class) for i in self._get_indices(indices)]
