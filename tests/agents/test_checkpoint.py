"""Checkpoints: round trip, every refusal, and no unpickling ever."""

from __future__ import annotations

import json
import os
import pickle
import re
import struct
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.checkpoint import (
    CheckpointError,
    QPolicy,
    checkpoint_metadata,
    load_checkpoint,
    read_metadata,
    save_checkpoint,
    shipped_bots,
)
from agents.dqn import QNetwork
from agents.play import play_pair
from agents.specs import PolicySpecError, canonical_spec, make_policy
from envs.tank import TankArena

N_FEATURES, N_ACTIONS = len(TankArena.features), len(TankArena.actions)


def _save(path, dueling=True, hidden=(16, 8), **meta_overrides):
    torch.manual_seed(0)
    net = QNetwork(N_FEATURES, N_ACTIONS, hidden, dueling)
    meta = checkpoint_metadata("tank", "dueling-dqn" if dueling else "dqn", net.config(), training={"steps": 7})
    meta.update(meta_overrides)
    save_checkpoint(path, net.numpy_tensors(), meta)
    return net, path


@pytest.mark.parametrize("dueling", [True, False])
def test_round_trip_acts_like_the_network(tmp_path, dueling):
    net, path = _save(tmp_path / "bot.safetensors", dueling=dueling)
    ckpt = load_checkpoint(path, "tank")
    meta = ckpt.metadata
    assert meta["arena"] == "tank" and meta["arena_version"] == TankArena.version
    assert meta["features"] == list(TankArena.features.names)
    assert meta["actions"] == list(TankArena.actions.names)
    assert meta["training"]["steps"] == 7 and meta["network"]["dueling"] is dueling and "created" in meta
    policy = QPolicy(ckpt)
    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (64, N_FEATURES)).astype(np.float32)
    with torch.inference_mode():
        want = net(torch.from_numpy(obs)).numpy()
    got = np.stack([policy.q_values(o) for o in obs])
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)
    for o, q in zip(obs, want):
        np.testing.assert_array_equal(policy.act(o), TankArena.actions.table[int(np.argmax(q))])


def test_spec_kinds_and_bare_path_play_a_match(tmp_path):
    _, path = _save(tmp_path / "bot.safetensors")
    for spec in (f"dqn:{path}", str(path)):
        p = make_policy(spec, "tank")
        assert p.spec == str(path)  # a DQN net plays greedy either way: one bot, one name
        a, b = play_pair("tank", p, make_policy("random", "tank"), seed=3, time_limit=3.0)
        assert a.steps > 0 and b.steps > 0


def test_bytes_damaged_inside_a_tensor_are_refused_naming_the_tensor(tmp_path):
    _, path = _save(tmp_path / "bot.safetensors")
    blob = bytearray(path.read_bytes())
    blob[-4:] = struct.pack("<f", float("nan"))  # the last weight of the last tensor (safetensors keeps header order)
    path.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match=r"tensor '.+' holds 1 non-finite value \(NaN or inf\), so its bot "
                                              r"cannot play: the file is damaged"):
        load_checkpoint(path, "tank")
    with pytest.raises(PolicySpecError, match="non-finite"):  # what eval / match / the UI say
        make_policy(str(path), "tank")


def test_other_arena_is_refused(tmp_path):
    _, path = _save(tmp_path / "bot.safetensors", arena="sumo")
    with pytest.raises(CheckpointError, match="trained on sumo, not tank: play it in the sumo arena$"):
        load_checkpoint(path, "tank")


def test_a_variant_refuses_its_familys_checkpoint_and_says_they_are_kin(tmp_path):
    """Even soccer-sudden-death, whose features and actions are soccer's: its overtime is new to a soccer bot."""
    _, path = _save(tmp_path / "bot.safetensors")
    says = ("trained on tank, not tank-stationary: play it in the tank arena (tank-stationary and tank are both "
            "tank arenas, with other rules; a bot plays the arena it was trained on)")
    with pytest.raises(CheckpointError, match=re.escape(says)):
        load_checkpoint(path, "tank-stationary")
    with pytest.raises(CheckpointError, match="not tank-stationary"):
        make_policy(str(path), "tank-stationary")
    assert not [spec for _, spec in shipped_bots("soccer-sudden-death")]  # the shipped soccer bots stay soccer's


def test_a_shipped_bot_has_one_name_however_and_wherever_it_is_named(tmp_path, monkeypatch):
    """The store knows a shipped bot as static/bots/NAME, the same in every checkout and from
    every working folder, so its tallies survive a move; the bare file name finds it too."""
    monkeypatch.chdir(tmp_path)
    name = "static/bots/sumo_ppo.safetensors"
    for spelling in ("sumo_ppo.safetensors", name, str(SHIPPED.parent / "sumo_ppo.safetensors"),
                     str(SHIPPED.parent / ".." / "bots" / "sumo_ppo.safetensors")):
        assert make_policy(spelling, "sumo").spec == name, spelling
        assert canonical_spec(spelling) == name, spelling
    # a kind prefix stays only where it changes how the bot plays
    assert make_policy("dqn:sumo_ppo.safetensors", "sumo").spec == name  # greedy either way
    assert make_policy("bc:static/bots/soccer_bc.safetensors", "soccer").spec == "static/bots/soccer_bc.safetensors"
    assert make_policy("dqn:soccer_bc.safetensors", "soccer").spec == "dqn:static/bots/soccer_bc.safetensors"  # argmax
    assert canonical_spec("distilled:soccer_bc.safetensors") == "static/bots/soccer_bc.safetensors"
    a, _ = play_pair("sumo", make_policy(name, "sumo"), make_policy("random", "sumo"), seed=1, time_limit=2.0)
    assert a.steps > 0
    _save(tmp_path / "sumo_ppo.safetensors", arena="tank")  # a file of that name here comes first: by its path
    assert make_policy("sumo_ppo.safetensors", "tank").spec == str(tmp_path / "sumo_ppo.safetensors")
    copy = tmp_path / "static" / "bots" / "sumo_ppo.safetensors"  # a folder's own static/bots
    copy.parent.mkdir(parents=True)
    copy.write_bytes((SHIPPED.parent / "sumo_ppo.safetensors").read_bytes())
    assert make_policy(name, "sumo").spec == name  # static/bots/NAME is ours, whatever the folder holds
    assert make_policy("./static/bots/sumo_ppo.safetensors", "sumo").spec == str(copy)  # the folder's own
    with pytest.raises(CheckpointError, match="does not exist"):  # not a RuntimeError from pathlib
        make_policy("dqn:~no_such_user_here/x.safetensors", "sumo")
    with pytest.raises(CheckpointError, match="'nowhere.safetensors' does not exist"):
        make_policy("nowhere.safetensors", "sumo")


SHIPPED = Path(__file__).resolve().parents[2] / "static" / "bots" / "tank_dqn.safetensors"


@pytest.mark.skipif(not SHIPPED.exists(), reason="no shipped tank bot in this checkout")
def test_shipped_tank_bot_fits_the_arena_and_beats_heuristic5():
    for spec in (str(SHIPPED), f"dqn:{SHIPPED}"):
        assert make_policy(spec, "tank").spec == "static/bots/tank_dqn.safetensors"
    bot = make_policy(str(SHIPPED), "tank")
    assert bot.metadata["name"] == "Tank DQN" and bot.metadata["training"]["steps"] > 0
    wins = sum(r.winner == "A" for s in range(5) for r in play_pair("tank", bot, make_policy("heuristic:5", "tank"), 7000 + s))
    assert wins >= 7, f"shipped bot won only {wins}/10 against heuristic:5"
    assert ("Tank DQN", str(SHIPPED)) in shipped_bots("tank", root=SHIPPED.parent)
    assert str(SHIPPED) not in [spec for _, spec in shipped_bots("sumo", root=SHIPPED.parent)]


# ---------------------------------------------------------------------- malformed imitation metadata
@pytest.fixture(scope="module")
def imitation_nets(tmp_path_factory):
    """Two tiny shooter clones as the trainers write them: one MLP with history, one split net."""
    from agents.bc import train_bc
    from agents.demo_actions import extract_table
    from envs.shooter import ShooterArena

    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (300, len(ShooterArena.features))).astype(np.float32)
    act = ShooterArena.actions.table[rng.integers(0, len(ShooterArena.actions), 300)]
    table = extract_table("shooter", act, min_count=1, min_share=0.0)
    root = tmp_path_factory.mktemp("imit")
    out = {}
    starts = np.arange(300) % 100 == 0
    for kind, kw in {"single": {"history": 2}, "split": {"heads": "split", "history": 1, "discrete_hidden": (6, 6)}}.items():
        res = train_bc("shooter", obs, act, hidden=(8, 8), epochs=1, table=table, table_source="extracted",
                       starts=starts, path=root / f"{kind}.safetensors", **kw)
        out[kind] = (res.tensors, res.metadata)
    return out


def _net(**kw):
    return lambda t, m: m["network"].update(kw)


def _tensor(name, shape):
    return lambda t, m: t.__setitem__(name, np.zeros(shape, np.float32))


MALFORMED = {  # name: (net kind, mutation(tensors, metadata), what the refusal names)
    "history NaN": ("single", _net(history=float("nan")), "network.history"),
    "history text": ("single", _net(history="abc"), "network.history"),
    "history list": ("single", _net(history=[2]), "network.history"),
    "history null": ("single", _net(history=None), "network.history"),
    "history 2.9": ("single", _net(history=2.9), "network.history"),
    "history true": ("split", _net(history=True), "network.history"),
    "history beyond training's 0..29": ("single", _net(history=30), "network.history"),
    "table controls a number": ("single", lambda t, m: m["action_table"].__setitem__("controls", 5), "controls"),
    "table button 0.5": ("single", lambda t, m: m["action_table"]["rows"][0].__setitem__(-1, 0.5), "button values"),
    "table duplicate rows": ("single", lambda t, m: m["action_table"]["rows"].__setitem__(1, list(m["action_table"]["rows"][0])),
                             "repeats a row"),
    "network a string": ("single", lambda t, m: m.__setitem__("network", "q_mlp"), "'network'"),
    "hidden a number": ("single", _net(hidden=8), "network.hidden"),
    "middle layer shape": ("single", lambda t, m: (_tensor("hidden.1.weight", (4, 8))(t, m), _tensor("hidden.1.bias", (4,))(t, m)),
                           "hidden.1.weight"),
    "bias shape": ("single", _tensor("q.bias", (3,)), "q.bias"),
    "split middle layer shape": ("split", lambda t, m: (_tensor("motion.hidden.1.weight", (4, 8))(t, m),
                                                        _tensor("motion.hidden.1.bias", (4,))(t, m)), "motion.hidden.1.weight"),
    "split output reads the wrong width": ("split", _tensor("discrete.out.weight", (2, 5)), "discrete.out.weight"),
    "motion_of_row strings": ("split", lambda t, m: m["network"].__setitem__("motion_of_row", ["a"] * len(m["actions"])),
                              "network.motion_of_row"),
    "motion_of_row NaN": ("split", lambda t, m: m["network"].__setitem__("motion_of_row", [float("nan")] * len(m["actions"])),
                          "network.motion_of_row"),
    "motion_of_row +0.7": ("split", lambda t, m: m["network"].__setitem__("motion_of_row", [i + 0.7 for i in m["network"]["motion_of_row"]]),
                           "network.motion_of_row"),
    "motion_hidden 2": ("split", _net(motion_hidden=2), "network.motion_hidden"),
    "motion_hidden one layer of two stored": ("split", _net(motion_hidden=[8]), "not part of its network"),
    "continuous heads on a split net": ("split", lambda t, m: (_tensor("axes.weight", (3, 8))(t, m), _tensor("axes.bias", (3,))(t, m)),
                                        "not part of its network"),
    "temperature NaN": ("single", _net(temperature=float("nan")), "network.temperature"),
    "an activation other than ReLU": ("single", _net(activation="tanh"), "activation is 'tanh'"),  # (it played as ReLU)
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_malformed_imitation_metadata_is_refused_naming_the_file_and_field(imitation_nets, tmp_path, case):
    import copy

    kind, mutate, field = MALFORMED[case]
    tensors, meta = copy.deepcopy(imitation_nets[kind])
    mutate(tensors, meta)
    path = save_checkpoint(tmp_path / "bad.safetensors", tensors, meta)
    for spec in (str(path), f"dqn:{path}"):  # sampled and greedy: both build the network
        with pytest.raises(CheckpointError) as err:
            make_policy(spec, "shooter").act(np.zeros(len(meta["features"]), np.float32))
        assert str(path) in str(err.value) and field in str(err.value), str(err.value)


def test_the_untampered_imitation_nets_load(imitation_nets, tmp_path):
    for kind, (tensors, meta) in imitation_nets.items():
        path = save_checkpoint(tmp_path / f"{kind}.safetensors", tensors, meta)
        for spec in (str(path), f"dqn:{path}"):
            assert make_policy(spec, "shooter").act(np.zeros(len(meta["features"]), np.float32)).shape == (6,)


def test_decisions_someone_else_drove_join_the_action_history(imitation_nets, tmp_path):
    tensors, meta = imitation_nets["single"]
    path = save_checkpoint(tmp_path / "h.safetensors", tensors, meta)
    policy = make_policy(f"dqn:{path}", "shooter")
    obs = np.zeros(len(meta["features"]), np.float32)
    policy.reset(0)
    policy.observe_executed(obs, policy.table[3] + 0.01)  # a person's controls: their nearest row
    assert policy.recent == [3, -1]
    i = int(np.argmax(policy.q_values(obs)))
    policy.act(obs)
    assert policy.recent == [i, 3]
