"""The contract every arena meets: API checkers, determinism, named features, bad input."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import envs  # noqa: F401  (registers playground/<Arena>-v0)
from agents.specs import make_policy
from envs import GYM_IDS
from envs.arena import ArenaError
from envs.controls import ControlError
from envs.parallel import parallel_env
from envs.registry import UnknownArenaError, make_arena


def test_gymnasium_check_env(arena_name):
    env = gymnasium.make(GYM_IDS[arena_name], opponent="heuristic:3")
    check_env(env.unwrapped, skip_render_check=True)


def test_gymnasium_continuous_check_env(arena_name):
    env = gymnasium.make(GYM_IDS[arena_name], opponent="random", action_mode="continuous")
    check_env(env.unwrapped, skip_render_check=True)


def test_pettingzoo_parallel_api(arena_name):
    parallel_api_test(parallel_env(arena_name), num_cycles=300)


def test_pettingzoo_seed(arena_name):
    parallel_seed_test(lambda: parallel_env(arena_name))


def _play(arena_name: str, seed: int, steps: int) -> tuple[list[np.ndarray], list]:
    """Seeded random controls for both seats; returns both observations and events per step."""
    a = make_arena(arena_name)
    a.reset(seed)
    rng = np.random.default_rng(seed)
    c = a.controller
    trace, events = [], []
    for _ in range(steps):
        if a.done:
            break
        c0 = rng.uniform(c.low, c.high).astype(np.float32)
        c1 = rng.uniform(c.low, c.high).astype(np.float32)
        events.append(a.step(c0, c1))
        trace.append(np.concatenate([a.observe(0), a.observe(1)]))
    return trace, events


def test_same_seed_same_match_bit_for_bit(arena_name):
    t1, e1 = _play(arena_name, 7, 900)
    t2, e2 = _play(arena_name, 7, 900)
    assert len(t1) == len(t2)
    assert all(np.array_equal(x, y) for x, y in zip(t1, t2))
    assert e1 == e2
    t3, _ = _play(arena_name, 8, 900)
    assert not all(np.array_equal(x, y) for x, y in zip(t1, t3)), "different seeds gave the same match"


def test_observations_are_named_normalised_float32(arena_name):
    a = make_arena(arena_name)
    a.reset(0)
    f = a.features
    assert len(f.names) == len(set(f.names)) >= 8
    trace, _ = _play(arena_name, 3, 600)
    obs = np.stack(trace).reshape(len(trace), 2, -1)
    assert obs.dtype == np.float32 and obs.shape[-1] == len(f)
    assert np.all(obs >= f.low) and np.all(obs <= f.high)
    for i, feat in enumerate(f.features):
        if feat.kind == "flag":
            assert set(np.unique(obs[..., i])) <= {0.0, 1.0}, feat.name


def test_seats_are_mirrored(arena_name):
    """At a symmetric start both seats should see comparable worlds: same feature ranges."""
    a = make_arena(arena_name)
    a.reset(0)
    o0, o1 = a.observe(0), a.observe(1)
    assert o0.shape == o1.shape
    assert "time_left" in a.features.names
    i = a.features.index["time_left"]
    assert o0[i] == o1[i] == pytest.approx(1.0, abs=0.01)


def test_time_limit_ends_in_draw_when_nobody_acts(arena_name):
    a = make_arena(arena_name, time_limit=2.0)
    a.reset(1)
    idle = a.controller.neutral()
    steps = 0
    while not a.done:
        a.step(idle, idle)
        steps += 1
    assert a.max_steps == 120
    # soccer-sudden-death plays its capped overtime first (as long again); nobody else plays on
    assert steps == a.max_steps + getattr(a, "overtime_steps", 0)
    assert (a.overtime_left is None) == (steps == a.max_steps)
    assert a.winner is None
    assert any(e.kind == "timeout" for e in a.events)
    with pytest.raises(ArenaError, match="reset"):
        a.step(idle, idle)


def test_time_limit_below_one_physics_step_is_refused(arena_name):
    with pytest.raises(ValueError, match=r"at least one physics step, 0.01667 s"):
        make_arena(arena_name, time_limit=0.005)
    a = make_arena(arena_name, time_limit=1 / 60)  # the shortest match: one step
    a.reset(0)
    a.observe(0)
    for _ in range(1 + getattr(a, "overtime_steps", 0)):  # (and a level game's step of sudden death)
        a.step(a.controller.neutral(), a.controller.neutral())
    assert a.done and a.max_steps == 1


def test_bad_controls_are_named(arena_name):
    a = make_arena(arena_name)
    a.reset(0)
    c = a.controller
    with pytest.raises(ControlError, match="shape"):
        a.step(np.zeros(c.size + 1), c.neutral())
    too_big = c.neutral()
    too_big[0] = 3.0
    with pytest.raises(ControlError, match=c.names[0]):
        a.step(c.neutral(), too_big)
    with pytest.raises(ControlError, match="finite"):
        a.step(np.full(c.size, np.nan), c.neutral())
    # numbers as text would pass a float conversion; a bot that returns them has a bug to hear of
    with pytest.raises(ControlError, match="expected numbers, got text"):
        a.step(["0"] * c.size, c.neutral())
    with pytest.raises(ControlError, match="expected numbers, got text"):
        a.step([0.0] * (c.size - 1) + ["1"], c.neutral())


def test_action_table_rows_are_valid_controls(arena_name):
    a = make_arena(arena_name)
    t = a.actions
    assert 4 <= len(t) <= 64  # small enough for a DQN head and a readable table
    for row in t.table:
        a.controller.validate(row)
    assert len(set(map(tuple, t.table.tolist()))) == len(t), "duplicate rows in the action table"


def test_render_state_and_hud_are_plain(arena_name):
    a = make_arena(arena_name)
    a.reset(0)
    state = a.render_state()
    assert isinstance(state, dict) and state
    s0, s1 = a.score()
    assert isinstance(s0, float) and isinstance(s1, float)
    assert all(isinstance(v, float) for v in a.seat_status(0).values())


def test_unknown_arena_lists_valid():
    with pytest.raises(UnknownArenaError, match="tank"):
        make_arena("chess")


@pytest.mark.parametrize("spec", ["random", "heuristic:1", "heuristic:5"])
def test_policies_emit_valid_controls(arena_name, spec):
    a = make_arena(arena_name)
    a.reset(0)
    p = make_policy(spec, arena_name)
    p.reset(0)
    for _ in range(200):
        if a.done:
            break
        c0 = a.controller.validate(p.act(a.observe(0)))
        a.step(c0, a.controller.neutral())


def test_every_end_cause_and_control_is_declared_with_its_meaning(arena_name):
    import inspect
    import re

    from agents.play import play_game
    from envs.registry import arena_class

    cls = arena_class(arena_name)
    # the methods the arena plays with: each name's most derived definition, so a variant's
    # endings are its own (soccer-sudden-death replaces soccer's draw on time) and the base's
    # draw on time counts where nobody overrides it
    methods = {}
    for klass in reversed(cls.__mro__):
        methods.update({k: v for k, v in vars(klass).items() if inspect.isfunction(v)})
    source = "".join(inspect.getsource(f) for f in methods.values())
    finished = set(re.findall(r'finish\([^)]*?"(\w+)"\)', source))
    assert finished and finished <= set(cls.end_causes), (finished, cls.end_causes)
    seen = {play_game(arena_name, "heuristic:3", spec, seed, time_limit=8.0)[1]
            for seed in range(3) for spec in ("random", "heuristic:3")}
    assert seen <= set(cls.end_causes)
    assert set(cls.control_docs) == set(cls.controller.names) and all(cls.control_docs.values())


def test_render_modes_draw_every_arena_through_both_faces(arena_name):
    env = gymnasium.make(GYM_IDS[arena_name], opponent="random", render_mode="rgb_array")
    env.reset(seed=0)
    penv = parallel_env(arena_name, render_mode="rgb_array")
    penv.reset(seed=0)
    assert env.render().shape == penv.render().shape and env.render().dtype == np.uint8
