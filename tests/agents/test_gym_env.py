"""The single-seat Gymnasium env and the match loop: checked opponent controls, one policy
object in two places, the same match for the same seed in every face, render_mode."""

from __future__ import annotations

import gc
import textwrap

import gymnasium
import numpy as np
import pytest

import envs  # noqa: F401  (registers playground/<Arena>-v0)
from agents.gym_env import SingleSeatEnv
from agents.play import own_copy, play_game, play_pair, policy_seeds
from agents.specs import make_policy
from envs.controls import ControlError
from envs.parallel import parallel_env
from envs.registry import ARENAS, arena_class


class FixedBot:
    """Plays one controller vector every decision (whatever it is: that is the point)."""

    def __init__(self, controls, spec="fixed"):
        self.controls = np.asarray(controls, np.float32)
        self.spec = spec

    def reset(self, seed=None):
        pass

    def act(self, observation):
        return self.controls


@pytest.mark.parametrize("controls, expected", [
    (np.zeros(6), r"opponent shooter-sized controls: expected shape \(4,\)"),
    ([0, 0, 10.0, 0], r"opponent shooter-sized controls: turret=10 is out of range \[-1, 1\]"),
    ([0, np.nan, 0, 0], r"opponent shooter-sized controls: values must be finite"),
])
def test_the_opponents_controls_are_checked_like_the_learners(controls, expected):
    env = SingleSeatEnv("tank", opponent=FixedBot(controls, "shooter-sized"))
    env.reset(seed=0)
    with pytest.raises(ControlError, match=expected):
        env.step(7)


def test_play_game_refuses_controls_out_of_range_naming_the_policy():
    fast = FixedBot([0, 0, 10.0, 0], "fast-turret")  # would turn the turret 10x faster than the rules allow
    with pytest.raises(ControlError, match=r"fast-turret controls: turret=10 is out of range"):
        play_game("tank", make_policy("random", "tank"), fast, seed=0)
    with pytest.raises(ControlError, match=r"random controls: expected shape \(4,\)"):
        play_game("tank", make_policy("random", "tank"), make_policy("random", "shooter"), seed=0)


# ---------------------------------------------------------------------- one object in two places
BOT_WITH_A_MODULE = """
    import numpy as np

    class Bot:  # holds a module: copy.deepcopy cannot copy it, so the copy is rebuilt from the spec
        def __init__(self, arena):
            self.np = np
        def reset(self, seed=None):
            self.rng = self.np.random.default_rng(seed)
        def act(self, obs):
            return int(self.rng.integers(8))

    def make_bot(arena):
        return Bot(arena)
"""

PLAIN_BOT = """
    import numpy as np

    class Bot:
        def reset(self, seed=None):
            self.rng = np.random.default_rng(seed)
        def act(self, obs):
            return int(self.rng.integers(8))

    def make_bot(arena):
        return Bot()
"""


@pytest.fixture(scope="module")
def kinds(tmp_path_factory):
    """(arena, spec) of every kind of policy, files made here where none ships."""
    from agents.bc import collect
    from agents.markov import fit_markov

    d = tmp_path_factory.mktemp("kinds")
    eps = [collect("tank", make_policy("heuristic:5", "tank"), make_policy("random", "tank"), 1, seed=g,
                   time_limit=8.0)[:2] for g in range(2)]
    markov = fit_markov("tank", eps, features=5).save(d / "m.json")
    (d / "plain.py").write_text(textwrap.dedent(PLAIN_BOT))
    (d / "module.py").write_text(textwrap.dedent(BOT_WITH_A_MODULE))
    out = {
        "random": ("tank", "random"),
        "heuristic": ("tank", "heuristic:3"),
        "checkpoint": ("tank", "static/bots/tank_dqn.safetensors"),
        "bc": ("soccer", "bc:static/bots/soccer_bc.safetensors"),
        "markov": ("tank", f"markov:{markov}"),
        "py": ("tank", f"py:{d / 'plain.py'}"),
        "py holding a module": ("tank", f"py:{d / 'module.py'}"),
    }
    try:
        from sb3_contrib import RecurrentPPO

        model = RecurrentPPO("MlpLstmPolicy", SingleSeatEnv("sumo", "random"), n_steps=32, batch_size=32, seed=0,
                             device="cpu", policy_kwargs={"net_arch": [16], "lstm_hidden_size": 16})
        model.save(d / "lstm.zip")
        out["sb3 (LSTM state)"] = ("sumo", f"sb3:{d / 'lstm.zip'}")
    except ImportError:
        pass
    return out


KINDS = ["random", "heuristic", "checkpoint", "bc", "markov", "py", "py holding a module", "sb3 (LSTM state)"]


@pytest.mark.parametrize("kind", KINDS)
def test_one_policy_object_in_both_seats_plays_like_two_objects(kinds, kind):
    if kind not in kinds:
        pytest.skip("sb3_contrib is not installed")
    arena, spec = kinds[kind]
    p = make_policy(spec, arena)
    for seed in (0, 1):
        same = play_pair(arena, p, p, seed, time_limit=6.0)
        two = play_pair(arena, make_policy(spec, arena), make_policy(spec, arena), seed, time_limit=6.0)
        assert same == two


def test_a_policy_that_cannot_be_copied_or_rebuilt_says_to_pass_two_objects():
    class Stream:
        spec = "my-stream"

        def __init__(self):
            self.moves = (np.zeros(4, np.float32) for _ in iter(int, 1))  # a generator: no deepcopy

        def reset(self, seed=None):
            pass

        def act(self, observation):
            return next(self.moves)

    s = Stream()
    with pytest.raises(TypeError, match=r"'my-stream' plays in two places at once .* its own object"):
        play_game("tank", s, s, seed=0)
    assert own_copy(make_policy("heuristic:2", "tank"), "tank").spec == "heuristic:2"


def _trajectory(env, seed, steps=60):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for t in range(steps):
        obs, _, term, _, _ = env.step(t % 8)
        out.append(obs)
        if term:
            break
    return np.array(out)


@pytest.mark.parametrize("spec", ["heuristic:3", "random"])
def test_vector_sub_envs_given_one_policy_object_each_play_their_own(spec):
    opponent = make_policy(spec, "tank")
    v = gymnasium.make_vec("playground/Tank-v0", num_envs=2, vectorization_mode="sync", opponent=opponent)
    subs = [e.unwrapped for e in v.envs]
    assert subs[0].opponent is opponent and subs[1].opponent is not opponent
    obs, _ = v.reset(seed=[1, 2])
    got = [[obs[0]], [obs[1]]]
    for t in range(60):
        obs, *_ = v.step(np.array([t % 8, t % 8]))
        got[0].append(obs[0])
        got[1].append(obs[1])
    for i, seed in enumerate((1, 2)):
        alone = _trajectory(SingleSeatEnv("tank", make_policy(spec, "tank")), seed)
        assert np.array_equal(np.array(got[i])[: len(alone)], alone)


def test_an_object_is_copied_only_while_another_live_env_plays_it():
    opponent = make_policy("heuristic:3", "tank")
    first = SingleSeatEnv("tank", opponent)
    second = SingleSeatEnv("tank", "random")
    second.set_opponent(opponent)
    assert first.opponent is opponent and second.opponent is not opponent
    first.set_opponent(opponent)  # the same env again: no copy
    assert first.opponent is opponent
    del first, second
    gc.collect()
    assert SingleSeatEnv("tank", opponent).opponent is opponent


# ---------------------------------------------------------------------- one seed, one match
@pytest.mark.parametrize("arena", [a for a, c in ((a, arena_class(a)) for a in ARENAS) if c.family == a])
def test_a_seed_is_the_same_match_in_the_gym_env_the_parallel_env_and_play_game(arena):
    seed, limit = 3, 6.0
    for seat in (0, 1):
        pilot, rival = make_policy("heuristic:5", arena), make_policy("heuristic:2", arena)
        pilot.reset(policy_seeds(seed)[seat])  # as play_game resets the seat it plays
        env = SingleSeatEnv(arena, opponent=rival, seat=seat, action_mode="continuous", time_limit=limit)
        obs, _ = env.reset(seed=seed)
        term = False
        while not term:
            obs, _, term, _, info = env.step(pilot.act(obs))
        a = env.arena
        gym_game = (a.winner, a.end_cause, a.step_count, a.score())

        players = [make_policy("heuristic:5", arena), make_policy("heuristic:2", arena)]
        if seat == 1:
            players.reverse()
        winner, cause, steps, score, _ = play_game(arena, *players, seed, time_limit=limit)
        assert gym_game == (winner, cause, steps, score)

        penv = parallel_env(arena, action_mode="continuous", time_limit=limit)
        obs, _ = penv.reset(seed=seed)
        for p, s in zip(players, policy_seeds(seed)):
            p.reset(s)
        while penv.agents:
            obs, *_ = penv.step({ag: p.act(obs[ag]) for ag, p in zip(("player_0", "player_1"), players)})
        b = penv.arena
        assert (b.winner, b.end_cause, b.step_count, b.score()) == gym_game


def test_unseeded_resets_after_a_seeded_one_repeat_and_differ_from_it():
    env = SingleSeatEnv("tank", "heuristic:3")
    runs = []
    for _ in range(2):
        env.reset(seed=5)
        runs.append([_trajectory(env, None, steps=5)[0] for _ in range(2)])
    assert all(np.array_equal(x, y) for x, y in zip(*runs))
    assert not np.array_equal(runs[0][0], env.reset(seed=5)[0])


def test_rgb_array_renders_the_match_and_other_modes_point_at_the_web_ui():
    env = gymnasium.make("playground/Tank-v0", render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["render_fps"] == 30
    env.reset(seed=1)
    first = env.render()
    for _ in range(30):
        env.step(0)  # the table's first row drives, so the green tank moves
    later = env.render()
    assert first.shape == later.shape == (400, 400, 3) and first.dtype == np.uint8
    assert not np.array_equal(first, later)
    quiet = gymnasium.make("playground/Tank-v0", render_mode=None)
    quiet.reset(seed=1)
    assert quiet.unwrapped.render_mode is None and quiet.render() is None
    with pytest.warns(UserWarning, match="render_mode"), pytest.raises(ValueError, match=r"rgb_array.*web UI"):
        gymnasium.make("playground/Tank-v0", render_mode="ansi")


def test_stable_baselines_make_vec_env_builds_the_env_with_its_default_render_mode():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("playground/Soccer-v0", n_envs=2, seed=3, env_kwargs={"opponent": "heuristic:1"})
    obs = venv.reset()
    assert obs.shape == (2, venv.observation_space.shape[0])
    assert venv.get_images()[0].ndim == 3  # SB3 asks for rgb_array: each sub-env draws
    venv.close()


def test_a_plain_function_is_an_opponent():
    def still(obs):
        return np.zeros(4, np.float32)

    env = SingleSeatEnv("tank", opponent=still)
    env.reset(seed=1)
    env.step(0)
    assert env.opponent.spec == "still"


def test_an_object_with_just_act_is_an_opponent():
    class Lefty:  # no spec, no reset: what a notebook user writes first
        def act(self, obs):
            return np.array([-1.0, 0.0, 0.0, 0.0], np.float32)

    env = SingleSeatEnv("tank", opponent=Lefty())
    env.reset(seed=1)
    env.step(0)
    assert env.opponent.spec == "Lefty"
    with pytest.raises(TypeError, match="act\\(observation\\)"):
        SingleSeatEnv("tank", opponent=object())


def test_an_opponent_may_return_a_row_of_the_action_table():
    # what a notebook user writes for an SB3 model: predict() gives a 0-d integer array
    table = SingleSeatEnv("sumo").arena_cls.actions.table
    east = list(SingleSeatEnv("sumo").arena_cls.actions.names).index("push_e")
    for returns in (east, np.int64(east), np.array(east), np.array([east])):
        env = SingleSeatEnv("sumo", opponent=lambda obs, r=returns: r, seat=0)
        env.reset(seed=3)
        before = env.arena.balls[1].body.position
        for _ in range(10):
            env.step(16)  # idle: only the opponent moves
        after = env.arena.balls[1].body.position
        # seat 1 sees the platform rotated by 180 degrees: its east is the world's west
        assert after.x < before.x - 0.05 and abs(after.y - before.y) < 0.05, returns
        assert np.array_equal(table[east], checked_row(returns))
    env = SingleSeatEnv("sumo", opponent=lambda obs: 34)
    env.reset(seed=3)
    with pytest.raises(ControlError, match=r"opponent <lambda> controls: action row 34 is not a row of the action table \(0\.\.33\)"):
        env.step(0)
    for bad in (True, 2.0):  # a bool or a float is no row: the shape error, as before
        env = SingleSeatEnv("sumo", opponent=lambda obs, b=bad: b)
        env.reset(seed=3)
        with pytest.raises(ControlError, match=r"expected shape \(3,\)"):
            env.step(0)
    # predict's whole (action, state) pair, the [0] forgotten: said so, not "expected shape (3,), got (2,)"
    for pair in ((np.array(east), None), (np.array([0.5, 0.0, 1.0]), None)):
        env = SingleSeatEnv("sumo", opponent=lambda obs, p=pair: p)
        env.reset(seed=3)
        with pytest.raises(ControlError, match=r"a pair \(action, state\).*model\.predict\(obs, deterministic=True\)\[0\]"):
            env.step(0)
    # the headless games take a row too
    winner, cause, *_ = play_game("sumo", lambda obs: east, make_policy("random", "sumo"), seed=0)
    assert cause in SingleSeatEnv("sumo").arena_cls.end_causes


def checked_row(returns):
    from agents.play import checked_controls, control_bounds
    from envs.sumo import SumoArena

    return checked_controls(returns, SumoArena.controller, control_bounds(SumoArena.controller), "bot",
                            table=SumoArena.actions.table)


def test_a_model_object_as_opponent_is_pointed_at_sb3_specs():
    class Model:  # a Stable-Baselines3 model predicts; it has no act
        def predict(self, obs, deterministic=False):
            return 0, None

    with pytest.raises(TypeError, match=r"sb3:PATH\.zip.*model\.predict\(obs, deterministic=True\)\[0\]"):
        SingleSeatEnv("sumo", opponent=Model())
    with pytest.raises(TypeError, match=r"sb3:PATH\.zip"):
        play_game("sumo", Model(), "random", seed=0)
