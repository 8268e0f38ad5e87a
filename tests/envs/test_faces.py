"""The Gymnasium and PettingZoo faces: outcomes, termination and input checks."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import envs  # noqa: F401
from envs.controls import ControlError
from envs.parallel import parallel_env


def test_a_draw_on_time_terminates_in_both_faces():
    penv = parallel_env("tank", time_limit=0.5)
    penv.reset(seed=0)
    idle = 7  # "idle" row of the tank table
    while penv.agents:
        _, rewards, term, trunc, infos = penv.step({"player_0": idle, "player_1": idle})
    assert term == {"player_0": True, "player_1": True} and not any(trunc.values())
    assert rewards == {"player_0": 0.0, "player_1": 0.0} and infos["player_0"]["winner"] is None

    env = gymnasium.make("playground/Tank-v0", opponent="random", time_limit=0.5)
    env.reset(seed=0)
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(idle)
        done = terminated or truncated
    assert terminated and not truncated and info["end_cause"] in ("timeout", "kill", "double_kill")


def test_winner_gets_plus_one_in_the_parallel_face():
    penv = parallel_env("tank")
    penv.reset(seed=1)
    a = penv.arena
    a.tanks[1].health = 1
    a.tanks[0].body.position = (0.0, -5.0)
    a.tanks[1].body.position = (0.0, 5.0)
    a.tanks[0].turret = np.pi / 2
    rewards = {}
    while penv.agents:
        _, rewards, *_ = penv.step({"player_0": 6, "player_1": 7})  # fire / idle
    assert rewards == {"player_0": 1.0, "player_1": -1.0}


@pytest.mark.parametrize("bad", [2.7, "3", True, np.array([1, 2])])
def test_discrete_actions_must_be_integers(bad):
    penv = parallel_env("tank")
    penv.reset(seed=0)
    with pytest.raises(ControlError, match="integer action index"):
        penv.step({"player_0": bad, "player_1": 0})


def test_unknown_agent_keys_are_named():
    penv = parallel_env("sumo")
    penv.reset(seed=0)
    with pytest.raises(ValueError, match="player_2"):
        penv.step({"player_0": 0, "player_1": 0, "player_2": 0})


def test_opponent_must_be_a_spec_or_policy():
    with pytest.raises(TypeError, match="opponent"):
        gymnasium.make("playground/Tank-v0", opponent=3)
    with pytest.raises(ValueError, match="heuristic:1..5"):
        gymnasium.make("playground/Tank-v0", opponent="nope")


def test_each_agent_has_its_own_spaces_so_seeding_one_leaves_the_other():
    penv = parallel_env("tank")
    assert penv.action_space("player_0") is not penv.action_space("player_1")
    assert penv.observation_space("player_0") is not penv.observation_space("player_1")
    assert penv.action_space("player_0") is penv.action_space("player_0")  # stable per agent
    penv.action_space("player_0").seed(1)
    penv.action_space("player_1").seed(2)
    reference = gymnasium.spaces.Discrete(penv.action_space("player_0").n)
    reference.seed(1)
    samples = [int(penv.action_space("player_0").sample()) for _ in range(8)]
    assert samples == [int(reference.sample()) for _ in range(8)]
    with pytest.raises(ValueError, match="player_2"):
        penv.action_space("player_2")


def test_asking_for_spaces_does_not_keep_an_env_alive():
    import gc
    import weakref

    refs = []
    for _ in range(5):
        penv = parallel_env("tank")
        penv.observation_space("player_0")
        penv.action_space("player_1")
        refs.append(weakref.ref(penv))
        del penv
    gc.collect()
    assert [r() for r in refs] == [None] * 5


def test_render_modes_of_the_parallel_face():
    penv = parallel_env("sumo", render_mode="rgb_array")
    assert penv.metadata["render_modes"] == ["rgb_array"] and penv.metadata["render_fps"] == 30
    penv.reset(seed=2)
    assert penv.render().shape == (400, 400, 3)
    quiet = parallel_env("sumo", render_mode=None)
    quiet.reset(seed=2)
    with pytest.warns(UserWarning, match="render_mode=None"):
        assert quiet.render() is None
    with pytest.raises(ValueError, match=r"use None or 'rgb_array'.*playground demos replay"):
        parallel_env("sumo", render_mode="human")


def test_unseeded_resets_follow_the_last_seeded_one_as_in_gymnasium():
    runs = []
    for _ in range(2):
        penv = parallel_env("soccer")
        penv.reset(seed=5)
        runs.append([penv.reset()[0]["player_0"] for _ in range(3)])
    assert all(np.array_equal(a, b) for a, b in zip(*runs))
    assert not np.array_equal(runs[0][0], runs[0][1])  # each unseeded reset a new match
    fresh = [parallel_env("soccer").reset()[0]["player_0"] for _ in range(2)]
    assert not np.array_equal(*fresh)  # no seed ever: OS entropy


def test_action_mode_per_agent_seats_a_table_learner_against_a_controller_bot():
    from agents.specs import make_policy

    penv = parallel_env("sumo", action_mode={"player_0": "discrete", "player_1": "continuous"})
    assert penv.action_space("player_0").n == len(penv.arena_cls.actions)
    assert penv.action_space("player_1").shape == (len(penv.arena_cls.controller.low),)
    bot = make_policy("heuristic:5", "sumo")
    obs, _ = penv.reset(seed=1)
    bot.reset(0)
    penv.step({"player_0": 3, "player_1": bot.act(obs["player_1"])})
    with pytest.raises(ControlError, match="player_0: expected an integer action index"):
        penv.step({"player_0": bot.act(obs["player_0"]), "player_1": bot.act(obs["player_1"])})
    with pytest.raises(ValueError, match="exactly the agents"):
        parallel_env("sumo", action_mode={"player_0": "discrete"})
    with pytest.raises(ValueError, match="'tabular' for player_1"):
        parallel_env("sumo", action_mode={"player_0": "discrete", "player_1": "tabular"})



def test_both_faces_build_the_variants_with_their_own_spaces():
    from envs.registry import arena_family, make_arena

    assert (arena_family("tank-stationary"), arena_family("soccer-sudden-death"), arena_family("sumo")) == (
        "tank", "soccer", "sumo")
    assert make_arena("tank-stationary").name == "tank-stationary"
    env = gymnasium.make("playground/TankStationary-v0", opponent="heuristic:3")
    assert env.action_space.n == 4 and env.observation_space.shape == (25,)  # Table 1, the tank's features
    cont = gymnasium.make("playground/TankStationary-v0", opponent="random", action_mode="continuous")
    assert cont.action_space.shape == (2,)  # turret, fire
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, done, _, info = env.step(2)  # fire, never aimed: heuristic:3 aims and wins
    assert info["end_cause"] == "kill" and reward == -1.0

    penv = parallel_env("soccer-sudden-death", time_limit=0.5)
    penv.reset(seed=0)
    coast = 8  # coast_straight: nobody scores, so overtime runs to its cap
    steps = 0
    while penv.agents:
        _, rewards, term, _, infos = penv.step({"player_0": coast, "player_1": coast})
        steps += 1
    assert infos["player_0"]["end_cause"] == "overtime_draw" and all(term.values())
    assert steps == 30  # 0.5 s of regular time and 0.5 s of overtime, 2 physics steps a decision
