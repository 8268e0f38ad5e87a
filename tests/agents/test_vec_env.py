"""ChunkedVecEnv: envs in worker processes step exactly like the same envs in this process,
calls reach them before their next step, and a failing or killed worker is named."""

from __future__ import annotations

import os
import signal
from functools import partial

import numpy as np
import pytest

from agents.selfplay import SelfPlayEnvs, describe
from agents.snapshot_pool import SnapshotPolicy
from agents.specs import make_policy
from agents.vec_env import ChunkedVecEnv, WorkerError
from envs.sumo import SumoArena

CONFIG = {"arena": "sumo", "dense": "sumo_pin", "stalemate": -1.0, "first_opponent": "heuristic:5"}


def _trajectory(workers: int, steps: int = 1500) -> list:
    rng = np.random.default_rng(0)
    n = len(SumoArena.actions)
    w = rng.normal(size=(23, n)).astype(np.float32)
    snap = SnapshotPolicy([(w, np.zeros(n, np.float32))], SumoArena.actions.table, "snapshot@7", step=7)
    venv = ChunkedVecEnv(partial(SelfPlayEnvs, CONFIG), 5, workers=workers)
    try:
        venv.seed(3)
        out = [venv.reset()]
        for t in range(steps):
            venv.call("set_alpha", 1.0 - t / steps)
            if t % 300 == 0:  # swaps to a snapshot and to scripted bots, as the pool does
                for i in range(5):
                    pick = snap if (i + t // 300) % 2 else make_policy("heuristic:1" if i % 3 else "random", "sumo")
                    venv.call("set_opponent", i, describe(pick), env=i)
            obs, rew, done, infos = venv.step(rng.integers(18, size=5))
            out.append((obs, rew, done, [i.get("opponent") for i in infos]))
        return out
    finally:
        venv.close()


def test_workers_step_the_envs_exactly_as_in_process():
    local, remote = _trajectory(0), _trajectory(2)
    assert np.array_equal(local[0], remote[0])
    ends = 0
    for a, b in zip(local[1:], remote[1:]):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
        assert a[3] == b[3]
        ends += int(a[2].sum())
    # episodes ended and were played against the swapped-in opponents
    assert ends > 5
    seen = {o for step in local[1:] for o in step[3] if o}
    assert {"snapshot@7", "random", "heuristic:1"} <= seen


def test_alpha_reaches_the_rewards_before_the_next_step():
    venv = ChunkedVecEnv(partial(SelfPlayEnvs, CONFIG), 2, workers=2)
    try:
        venv.seed(0)
        venv.reset()
        venv.call("set_alpha", 0.0)  # only the sparse outcome: zero until an episode ends
        rewards = [venv.step(np.array([8, 8]))[1] for _ in range(30)]
        assert np.count_nonzero(rewards) == 0
        venv.call("set_alpha", 1.0)  # the dense term: the balls move, so it is not zero
        dense = [venv.step(np.array([0, 4]))[1] for _ in range(30)]
        assert np.count_nonzero(dense) > 0
    finally:
        venv.close()


def _broken_factory(indices):
    raise RuntimeError(f"no envs for {indices} today")


def test_a_factory_that_fails_in_the_worker_is_reported_with_its_traceback():
    with pytest.raises(WorkerError, match=r"worker 0 \(envs \[0, 1\]\) failed:(.|\n)*no envs for \[0, 1\] today"):
        ChunkedVecEnv(_broken_factory, 3, workers=2)


def test_a_killed_worker_is_named_not_waited_for():
    venv = ChunkedVecEnv(partial(SelfPlayEnvs, CONFIG), 4, workers=2)
    try:
        venv.seed(0)
        venv.reset()
        os.kill(venv.procs[1].pid, signal.SIGKILL)
        venv.procs[1].join(timeout=10)
        with pytest.raises(WorkerError, match=r"worker 1 \(envs \[2, 3\]\) died; exit code -9"):
            venv.step(np.zeros(4, int))
    finally:
        venv.close()


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="n_envs must be at least 1"):
        ChunkedVecEnv(partial(SelfPlayEnvs, CONFIG), 0)
    with pytest.raises(ValueError, match="workers must be 0"):
        ChunkedVecEnv(partial(SelfPlayEnvs, CONFIG), 2, workers=-1)


class _FailOnAction:
    """Two envs of a toy host: env 0 raises when given action 1."""

    def __init__(self, indices):
        import gymnasium as gym

        class Toy(gym.Env):
            observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
            action_space = gym.spaces.Discrete(2)

            def __init__(self, i):
                self.i = i

            def reset(self, *, seed=None, options=None):
                return np.zeros(2, np.float32), {}

            def step(self, a):
                if self.i == 0 and a == 1:
                    raise RuntimeError("env 0 cannot take action 1")
                return np.full(2, 0.5, np.float32), 0.0, False, False, {}

        self.envs = [Toy(i) for i in indices]


def test_after_a_worker_error_only_close_is_allowed():
    venv = ChunkedVecEnv(_FailOnAction, 2, workers=2)
    try:
        venv.reset()
        with pytest.raises(WorkerError, match="env 0 cannot take action 1"):
            venv.step(np.array([1, 0]))
        # worker 1's reply to that step is unread: a reset now would read it as its own
        with pytest.raises(WorkerError, match="a worker failed earlier; close this env"):
            venv.reset()
    finally:
        venv.close()
    assert not any(p.is_alive() for p in venv.procs)
