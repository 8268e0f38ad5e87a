"""``sb3:PATH.zip``: real SB3 files load without unpickling, act like SB3, and bad ones are refused."""

from __future__ import annotations

import base64
import json
import pickle
import re
import zipfile

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import torch  # noqa: E402
from sb3_contrib import RecurrentPPO  # noqa: E402
from stable_baselines3 import A2C, DQN, PPO  # noqa: E402

from agents.gym_env import SingleSeatEnv  # noqa: E402
from agents.play import play_pair  # noqa: E402
from agents.sb3_policy import SB3FileError  # noqa: E402
from agents.specs import PolicySpecError, make_policy  # noqa: E402
from envs.registry import arena_class  # noqa: E402

TINY = {"net_arch": [16, 16], "activation_fn": torch.nn.ReLU}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sb3")
    env = SingleSeatEnv("sumo", "random")
    out = {}
    for name, model in {
        "ppo": PPO("MlpPolicy", env, n_steps=32, batch_size=32, policy_kwargs=TINY, seed=0, device="cpu"),
        "dqn": DQN("MlpPolicy", env, policy_kwargs=TINY, seed=0, device="cpu"),
        "lstm": RecurrentPPO("MlpLstmPolicy", env, n_steps=32, batch_size=32, seed=0, device="cpu",
                             policy_kwargs={"net_arch": [16], "lstm_hidden_size": 16}),
        "tank": PPO("MlpPolicy", SingleSeatEnv("tank", "random"), n_steps=32, batch_size=32, policy_kwargs=TINY, device="cpu"),
        "continuous": PPO("MlpPolicy", SingleSeatEnv("sumo", "random", action_mode="continuous"), n_steps=32,
                          batch_size=32, policy_kwargs=TINY, device="cpu"),
        # optimizer settings land in policy_kwargs: A2C's default RMSprop, a PPO's Adam eps
        "a2c": A2C("MlpPolicy", env, n_steps=8, policy_kwargs=dict(TINY), seed=0, device="cpu"),
        "ppo_eps": PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu",
                       policy_kwargs={**TINY, "optimizer_kwargs": {"eps": 1e-5}}),
    }.items():
        if name in ("a2c", "ppo_eps", "continuous"):
            model.learn(256)  # trained weights, not the initial ones
        out[name] = d / f"{name}.zip"
        model.save(out[name])
    return out


def test_files_with_optimizer_settings_are_the_ones_under_test(files):
    """The two files below carry optimizer_class / optimizer_kwargs (which acting ignores)."""
    for kind, keys in (("a2c", {"optimizer_class", "optimizer_kwargs"}), ("ppo_eps", {"optimizer_kwargs"})):
        with zipfile.ZipFile(files[kind]) as z:
            assert keys <= set(json.loads(z.read("data"))["policy_kwargs"])


@pytest.mark.parametrize("kind, algo", [("ppo", PPO), ("dqn", DQN), ("lstm", RecurrentPPO), ("a2c", A2C),
                                        ("ppo_eps", PPO)])
def test_acts_like_sb3_own_greedy_predict(files, kind, algo):
    ours = make_policy(f"sb3:{files[kind]}", "sumo")
    model = algo.load(files[kind], device="cpu")  # SB3's own (pickle-reading) loader as the reference
    obs = np.random.default_rng(1).uniform(-1, 1, (40, 23)).astype(np.float32)
    for episode in range(2):  # the LSTM state must restart with the episode
        ours.reset(episode)
        state, start = None, np.ones(1, bool)
        for o in obs:
            if algo is RecurrentPPO:
                want, state = model.predict(o[None], state=state, episode_start=start, deterministic=True)
                start = np.zeros(1, bool)
            else:
                want, _ = model.predict(o[None], deterministic=True)
            assert ours.index(o) == int(want[0])
    games = play_pair("sumo", ours, make_policy("random", "sumo"), 0)
    assert all(g.steps > 0 for g in games)


def test_refuses_other_arena_files(files):
    with pytest.raises(SB3FileError, match=r"observation shape \(25,\) does not match sumo's 23 features"):
        make_policy(f"sb3:{files['tank']}", "sumo")
    with pytest.raises(SB3FileError, match=r"observation shape \(23,\) does not match tank's"):
        make_policy(f"sb3:{files['ppo']}", "tank")


def test_a_file_trained_on_the_controller_vector_plays_the_clipped_gaussian_mean(files, tmp_path):
    ours = make_policy(f"sb3:{files['continuous']}", "sumo")
    model = PPO.load(files["continuous"], device="cpu")
    obs = np.random.default_rng(2).uniform(-1, 1, (40, 23)).astype(np.float32)
    got = np.array([ours.act(o) for o in obs])
    want = np.array([model.predict(o[None], deterministic=True)[0][0] for o in obs])
    assert np.allclose(got, want, atol=1e-5) and np.ptp(got) > 0  # a trained net: not one constant action
    with pytest.raises(TypeError, match="picks no table row"):
        ours.index(obs[0])
    assert all(g.steps > 0 for g in play_pair("sumo", ours, make_policy("random", "sumo"), 0))
    # a Box that is no rescaling of the controller's is refused, naming both Boxes and the fix
    for low, why in (("[-inf -inf  0.]", "a bound is infinite"),
                     ("[-1. -1.  1.]", "a low bound is not below its high one")):
        bad = tmp_path / "bad_box.zip"
        _rewrite_data(files["continuous"], bad, lambda d: d["action_space"].update(low=low))
        with pytest.raises(SB3FileError, match=re.escape(
                f"sb3 file {str(bad)!r}: action Box low {low.replace('.', '').replace('  ', ' ').replace(' ', ', ')} "
                f"high [1, 1, 1] is neither sumo's controller (low [-1, -1, 0] high [1, 1, 1]) nor a rescaling of it "
                f"({why}); train on the env's own action Box, with no action wrapper")):
            make_policy(f"sb3:{bad}", "sumo")
    sde = PPO("MlpPolicy", SingleSeatEnv("sumo", "random", action_mode="continuous"), n_steps=32, batch_size=32,
              use_sde=True, policy_kwargs=TINY, device="cpu")
    sde.save(tmp_path / "sde.zip")
    with pytest.raises(SB3FileError, match=r"gSDE \(use_sde=True\).*train with use_sde=False"):
        make_policy(f"sb3:{tmp_path / 'sde.zip'}", "sumo")


@pytest.mark.parametrize("bounds", [(np.float32(-1), np.float32(1)),
                                    (np.array([0, -3, -1, -2], np.float32), np.array([1, 3, 2, 5], np.float32))])
def test_a_file_trained_behind_rescale_action_plays_its_actions_mapped_back(tmp_path, bounds):
    """SB3's check_env warns that tank's controller Box ([-1, -1, -1, 0] .. 1) is not symmetric and
    points at RescaleAction; a file trained behind it plays here as it played there: SB3's action
    (clipped to the file's Box) mapped onto the controller by the wrapper's own map."""
    from gymnasium.wrappers import RescaleAction

    env = RescaleAction(SingleSeatEnv("tank", "random", action_mode="continuous"), *bounds)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, policy_kwargs=TINY, seed=0, device="cpu")
    model.learn(128)
    model.save(tmp_path / "tank_rescaled.zip")
    ours = make_policy(f"sb3:{tmp_path / 'tank_rescaled.zip'}", "tank")
    ctl = arena_class("tank").controller
    assert np.allclose(ours.rescaled[0], env.action_space.low) and np.allclose(ours.rescaled[1], env.action_space.high)
    obs = np.random.default_rng(3).uniform(-1, 1, (60, len(arena_class("tank").features))).astype(np.float32)
    said = np.array([model.predict(o[None], deterministic=True)[0][0] for o in obs])  # in the file's Box
    want = np.array([env.action(a) for a in said])  # what the wrapper handed the arena
    got = np.array([ours.act(o) for o in obs])
    assert np.allclose(got, want, atol=1e-5)
    assert np.all(got >= ctl.low) and np.all(got <= ctl.high) and np.ptp(got) > 0
    assert not np.allclose(got, np.clip(said, ctl.low, ctl.high), atol=1e-3)  # the map is not the identity
    assert all(g.steps > 0 for g in play_pair("tank", ours, make_policy("random", "tank"), 0))


def test_a_truncated_or_corrupt_file_says_so(files, tmp_path):
    """A file cut short: zipfile finds the end record of the torch zip inside (policy.pth,
    pytorch_variables.pth) and lists *its* members, so 'no data, policy.pth inside' named the wrong
    trouble; one cut at its tail, a bit flipped, or bytes before the archive are the same trouble."""
    whole = files["ppo"].read_bytes()
    with zipfile.ZipFile(files["ppo"]) as z:
        policy_at = z.getinfo("policy.pth").header_offset
        after_policy = min(i.header_offset for i in z.infolist() if i.header_offset > policy_at)
        data = z.getinfo("data")
        data_at = data.header_offset + 30 + len(data.filename) + len(data.extra)
    flipped = bytearray(whole)
    flipped[data_at + 5] ^= 0x01  # inside 'data': its CRC no longer holds
    for name, blob, says in [
        ("half", whole[: len(whole) // 2], "not a whole zip archive"),
        ("after_policy", whole[:after_policy], "not a whole zip archive"),  # ends on policy.pth's own end record
        ("tail", whole[:-1], "not a whole zip archive"),
        ("tail_record", whole[:-22], "not a whole zip archive"),
        ("prefixed", b"junk" + whole, "not a whole zip archive"),
        ("flipped", bytes(flipped), "Bad CRC-32 for file 'data'"),
    ]:
        path = tmp_path / f"{name}.zip"
        path.write_bytes(blob)
        with pytest.raises(SB3FileError, match=re.escape(
                f"sb3 file {str(path)!r}: truncated or corrupt ({len(blob)} bytes; re-save or re-download it): {says}")):
            make_policy(f"sb3:{path}", "sumo")
    for name in ("half", "after_policy"):  # the embedded archive zipfile reads in place of the file
        assert zipfile.is_zipfile(tmp_path / f"{name}.zip")
        assert "policy.pth" not in zipfile.ZipFile(tmp_path / f"{name}.zip").namelist()


def test_a_whole_zip64_archive_still_loads(files, tmp_path, monkeypatch):
    """zipfile writes zip64 end records past 65535 members or 2 GiB; forced here on a small file."""
    monkeypatch.setattr(zipfile, "ZIP_FILECOUNT_LIMIT", 1)
    big = tmp_path / "zip64.zip"
    _rewrite_data(files["ppo"], big, lambda d: None)
    assert b"PK\x06\x06" in big.read_bytes()[-200:]
    obs = np.zeros(23, np.float32)
    assert make_policy(f"sb3:{big}", "sumo").index(obs) == make_policy(f"sb3:{files['ppo']}", "sumo").index(obs)


def test_refuses_what_is_not_an_sb3_file(tmp_path):
    with pytest.raises(SB3FileError, match="no such file$"):
        make_policy(f"sb3:{tmp_path / 'missing.zip'}", "sumo")
    (tmp_path / "saved.zip").write_bytes(b"PK")  # model.save("saved") wrote saved.zip
    with pytest.raises(SB3FileError, match=re.escape(f"no such file (model.save added .zip: sb3:{tmp_path / 'saved.zip'})")):
        make_policy(f"sb3:{tmp_path / 'saved'}", "sumo")
    with pytest.raises(SB3FileError, match="'/': no such file$"):  # a path with no name: no .zip to look for
        make_policy("sb3:/", "sumo")
    text = tmp_path / "notes.zip"
    text.write_text("hello")
    with pytest.raises(SB3FileError, match="not a zip archive"):
        make_policy(f"sb3:{text}", "sumo")
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "x")
    with pytest.raises(SB3FileError, match="no data, policy.pth inside"):
        make_policy(f"sb3:{other}", "sumo")
    with pytest.raises(PolicySpecError, match="give a Stable-Baselines3 model file"):
        make_policy("sb3:", "sumo")


def _rewrite_data(src, dst, change) -> None:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.namelist():
            blob = zin.read(item)
            if item == "data":
                data = json.loads(blob)
                change(data)
                blob = json.dumps(data).encode()
            zout.writestr(item, blob)


class _Planted:
    """Unpickling this creates a file: the proof that a loader ran code from the archive."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_never_unpickles_the_archive(files, tmp_path):
    marker = tmp_path / "pwned"
    blob = base64.b64encode(pickle.dumps(_Planted(marker))).decode()

    def plant(data):
        for key in ("policy_kwargs", "observation_space", "action_space", "lr_schedule", "policy_class"):
            data[key][":serialized:"] = blob

    bad = tmp_path / "planted.zip"
    _rewrite_data(files["ppo"], bad, plant)
    policy = make_policy(f"sb3:{bad}", "sumo")  # the readable descriptions are all it needs
    assert policy.index(np.zeros(23, np.float32)) in range(len(arena_class("sumo").actions))
    assert not marker.exists()
    with pytest.raises(Exception):  # noqa: B017 - the planted objects are no spaces; how it fails is SB3's
        PPO.load(bad, device="cpu")  # the peer: SB3's own loader does run the planted code
    assert marker.exists()


def test_refuses_weights_that_do_not_fit(files, tmp_path):
    bad = tmp_path / "lying.zip"
    _rewrite_data(files["ppo"], bad, lambda d: d["policy_kwargs"].update(net_arch="[32, 32]"))
    with pytest.raises(SB3FileError, match="weights do not fit a ActorCriticPolicy"):
        make_policy(f"sb3:{bad}", "sumo")


def test_refuses_spaces_that_are_not_objects_and_pickled_weights_without_advising_an_unsafe_load(files, tmp_path):
    bad = tmp_path / "strs.zip"
    _rewrite_data(files["ppo"], bad, lambda d: d.update(observation_space="x", action_space="y"))
    with pytest.raises(SB3FileError, match="observation_space is 'x', not a space SB3 wrote"):
        make_policy(f"sb3:{bad}", "sumo")
    pickled = tmp_path / "pickled_pth.zip"
    with zipfile.ZipFile(files["ppo"]) as zin, zipfile.ZipFile(pickled, "w") as zout:
        for item in zin.namelist():
            blob = zin.read(item)
            if item == "policy.pth":
                buf = __import__("io").BytesIO()
                torch.save({"w": _Planted(tmp_path / "pwned")}, buf)  # not plain tensors
                blob = buf.getvalue()
            zout.writestr(item, blob)
    with pytest.raises(SB3FileError, match="holds objects other than tensors") as e:
        make_policy(f"sb3:{pickled}", "sumo")
    assert "weights_only" not in str(e.value) and not (tmp_path / "pwned").exists()


def test_an_sb3_file_in_the_models_folder_is_listed_as_a_spec_that_plays(files, tmp_path):
    """The UI's Opponent list passes its entries to make_policy: a .zip must come as sb3:PATH."""
    import shutil

    from playground.opponents import opponent_specs

    shutil.copy(files["lstm"], tmp_path / "sumo_lstm.zip")
    specs = [s for s in opponent_specs("sumo", [tmp_path]) if s.endswith(".zip")]
    assert specs == [f"sb3:{tmp_path / 'sumo_lstm.zip'}"]
    assert make_policy(specs[0], "sumo").spec.endswith("sumo_lstm.zip")


def test_a_zip_named_for_a_variant_is_listed_in_that_arena_alone(tmp_path):
    """A variant's name holds its family's: tank-stationary_ppo.zip is tank-stationary's, not
    'unknown' (which every arena's list would show, and which fails when picked)."""
    from playground.opponents import opponent_specs

    for name in ("tank-stationary_ppo_1.zip", "soccer-sudden-death_ppo_1.zip", "tank_ppo_1.zip"):
        (tmp_path / name).write_bytes(b"PK")  # listing reads the name only
    listed = {arena: {s.rsplit("/", 1)[-1] for s in opponent_specs(arena, [tmp_path]) if s.endswith(".zip")}
              for arena in ("tank", "tank-stationary", "soccer", "soccer-sudden-death", "sumo")}
    assert listed == {"tank": {"tank_ppo_1.zip"}, "tank-stationary": {"tank-stationary_ppo_1.zip"}, "soccer": set(),
                      "soccer-sudden-death": {"soccer-sudden-death_ppo_1.zip"}, "sumo": set()}


def test_serve_names_the_real_reason_an_sb3_file_plays_no_arena(tmp_path):
    from stable_baselines3 import SAC

    from playground.commands.serve import _arenas_it_plays
    from playground.errors import CliError

    path = tmp_path / "sumo_sac.zip"  # trained on sumo, by an algorithm the safe loader does not rebuild
    SAC("MlpPolicy", SingleSeatEnv("sumo", "random", action_mode="continuous"), policy_kwargs={"net_arch": [8]},
        device="cpu").save(path)
    with pytest.raises(CliError) as refused:
        _arenas_it_plays(f"sb3:{path}", "tank")  # (the start arena, where its shapes alone are wrong)
    said = str(refused.value)
    assert "plays no arena; in sumo:" in said and "SACPolicy not supported" in said, said
