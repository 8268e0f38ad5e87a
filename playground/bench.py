"""Headless speed: physics steps per second per arena, beside reference loops run alongside.

Every arena step here is what a match costs: one 1/60 s physics step plus both
seats' observations. The references put the numbers in context on the same
machine in the same run: a minimal raw-pymunk loop of two bodies in a walled box
with a 30-float observation, and Gymnasium's LunarLander-v3 (Box2D) when installed.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
import pymunk

from envs.registry import make_arena


def arena_steps_per_second(name: str, seconds: float) -> float:
    arena = make_arena(name)
    arena.reset(0)
    rng = np.random.default_rng(0)
    c = arena.controller
    controls = [rng.uniform(c.low, c.high).astype(np.float32) for _ in range(64)]
    steps, seed = 0, 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for i in range(200):
            if arena.done:
                seed += 1
                arena.reset(seed)
            k = (steps + i) // 2 % 64  # a new control pair every decision
            arena.step_trusted(controls[k], controls[63 - k])
            arena.observe(0)
            arena.observe(1)
        steps += 200
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def raw_pymunk_steps_per_second(seconds: float) -> float:
    """Two dynamic circles in a walled box, forces each step, a 30-float observation."""
    space = pymunk.Space()
    h = 10.0
    for a, b in (((-h, -h), (h, -h)), ((h, -h), (h, h)), ((h, h), (-h, h)), ((-h, h), (-h, -h))):
        space.add(pymunk.Segment(space.static_body, a, b, 0.2))
    bodies = []
    for x in (-3.0, 3.0):
        body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, 0.5))
        body.position = (x, 0.0)
        space.add(body, pymunk.Circle(body, 0.5))
        bodies.append(body)
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for i in range(200):
            t = (steps + i) * 0.01
            bodies[0].apply_force_at_local_point((math.cos(t) * 5, math.sin(t) * 5))
            bodies[1].apply_force_at_local_point((-math.sin(t) * 5, math.cos(t) * 5))
            space.step(1 / 60)
            obs = []
            for b in bodies:
                obs.extend((b.position.x / h, b.position.y / h, b.velocity.x, b.velocity.y, b.angle))
            obs.extend(obs)
            obs.extend(obs[:10])
            np.array(obs, np.float32)
        steps += 200
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start)


def lunar_lander_steps_per_second(seconds: float) -> float | None:
    try:
        import gymnasium

        env = gymnasium.make("LunarLander-v3")
    except Exception:  # box2d missing: the reference is optional
        return None
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = 0
    start = time.perf_counter()
    deadline = start + seconds
    while True:
        for _ in range(200):
            _, _, term, trunc, _ = env.step(int(rng.integers(4)))
            if term or trunc:
                env.reset()
        steps += 200
        now = time.perf_counter()
        if now >= deadline:
            env.close()
            return steps / (now - start)


def run_bench(arenas: list[str], seconds: float = 1.0, repeats: int = 3) -> dict:
    """Median steps/s over interleaved repeats, so machine noise hits all loops alike."""
    samples: dict[str, list[float]] = {n: [] for n in arenas}
    refs: dict[str, list[float]] = {"raw_pymunk_two_body": [], "LunarLander-v3": []}
    for _ in range(repeats):
        for n in arenas:
            samples[n].append(arena_steps_per_second(n, seconds))
        refs["raw_pymunk_two_body"].append(raw_pymunk_steps_per_second(seconds))
        ll = lunar_lander_steps_per_second(seconds)
        if ll is not None:
            refs["LunarLander-v3"].append(ll)
    return {
        "arenas": {n: statistics.median(v) for n, v in samples.items()},
        "reference": {n: statistics.median(v) for n, v in refs.items() if v},
        "seconds_per_sample": seconds,
        "repeats": repeats,
    }
