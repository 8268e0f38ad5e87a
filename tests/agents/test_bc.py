"""Behavioural cloning and DAgger: the clone plays, the export round-trips, bad data is refused."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents.bc import collect, dagger, kill_death, train_bc
from agents.demo_data import BCDataError, action_indices, demo_arrays
from agents.checkpoint import Checkpoint, CheckpointError, QPolicy, load_checkpoint
from agents.specs import make_policy
from envs.shooter import ShooterArena

torch.set_num_threads(1)
ARENA = "shooter"


@pytest.fixture(scope="module")
def teacher_data(tmp_path_factory):
    """About 1.5 minutes of heuristic:5 vs heuristic:3, recorded and loaded like a real dataset."""
    from playground.demos import generate, load_demonstrations

    root = tmp_path_factory.mktemp("datasets")
    res = generate(ARENA, "heuristic:5", "heuristic:3", 1.5, root=root, player="bc-test", progress=False)
    eps = load_demonstrations([res.dataset_id], ARENA, root=root)
    obs, act = demo_arrays(eps)
    assert np.array_equal(obs[: len(eps[0].actions)], eps[0].observations[:-1])
    return obs, act


@pytest.fixture(scope="module")
def clone(teacher_data, tmp_path_factory):
    obs, act = teacher_data
    path = tmp_path_factory.mktemp("bc") / "clone.safetensors"
    return train_bc(ARENA, obs, act, hidden=(64, 64), epochs=20, seed=0, class_balance=1.0, path=path)


def test_nearest_row_labels_match_the_action_table():
    table = ShooterArena.actions.table
    noisy = table + np.random.default_rng(0).uniform(-0.2, 0.2, table.shape).astype(np.float32)
    idx, dist = action_indices(ARENA, noisy)
    assert idx.tolist() == [ShooterArena.actions.nearest(r) for r in noisy]
    assert idx.tolist() == list(range(len(table)))
    assert np.all(dist > 0)


def test_clone_fits_the_teacher_and_beats_random(clone, teacher_data):
    assert len(teacher_data[0]) >= 2000
    assert clone.stats["train_accuracy"] > 0.8
    r = kill_death(ARENA, clone.policy, "random", 10)
    # random vs random: hardly any kills in 20 games of 60 s; the clone must hunt and win
    assert r["wins"] >= 2 and r["wins"] > r["losses"], r
    # sampling the clone's softmax unfreezes it (the argmax idles where the teacher only waited)
    s = kill_death(ARENA, clone.sampling_policy(), "random", 10)
    assert s["wins"] >= 4 and s["wins"] > s["losses"] + 2, s


def test_exported_checkpoint_round_trips_and_plays(clone):
    ckpt = load_checkpoint(clone.path, ARENA)
    assert ckpt.metadata["algorithm"] == "bc"
    assert ckpt.metadata["network"]["type"] == "q_mlp"
    assert set(ckpt.tensors) == {"hidden.0.weight", "hidden.0.bias", "hidden.1.weight", "hidden.1.bias", "q.weight", "q.bias"}
    loaded = make_policy(f"dqn:{clone.path}", ARENA)  # dqn: asks for the greedy argmax
    assert isinstance(loaded, QPolicy)
    assert type(make_policy(str(clone.path), ARENA)).__name__ == "SamplingPolicy"  # a bare path samples
    obs = np.random.default_rng(1).uniform(ShooterArena.features.low, ShooterArena.features.high, (50, len(ShooterArena.features))).astype(np.float32)
    for o in obs:
        np.testing.assert_allclose(loaded.q_values(o), clone.policy.q_values(o), rtol=1e-5, atol=1e-5)
        assert np.array_equal(loaded.act(o), clone.policy.act(o))
    r = kill_death(ARENA, loaded, "random", 1)
    assert r["games"] == 2


def test_folded_batch_norm_equals_the_torch_net_in_eval_mode():
    from agents.bc import _build_net, export_tensors

    torch.manual_seed(0)
    net = _build_net(7, (5, 4), 3, batch_norm=True)
    net.train()
    for _ in range(5):  # give the running statistics non-trivial values
        net(torch.randn(32, 7) * 3 + 1)
    for m in net:
        if isinstance(m, torch.nn.BatchNorm1d):
            m.weight.data.uniform_(0.5, 2.0)
            m.bias.data.uniform_(-1, 1)
    net.eval()
    t = export_tensors(net, (5, 4), batch_norm=True)
    x = torch.randn(20, 7)
    h = x.numpy()
    for i in range(2):
        h = np.maximum(h @ t[f"hidden.{i}.weight"].T + t[f"hidden.{i}.bias"], 0)
    out = h @ t["q.weight"].T + t["q.bias"]
    np.testing.assert_allclose(out, net(x).detach().numpy(), rtol=1e-4, atol=1e-5)


def test_bad_data_is_refused_and_nothing_written(tmp_path):
    path = tmp_path / "x.safetensors"
    n_f, n_c = len(ShooterArena.features), ShooterArena.controller.size
    with pytest.raises(BCDataError, match="no training data"):
        train_bc(ARENA, np.zeros((0, n_f)), np.zeros((0, n_c)), epochs=1, path=path)
    with pytest.raises(BCDataError, match="another arena"):
        train_bc(ARENA, np.zeros((10, 25)), np.zeros((10, n_c)), epochs=1, path=path)
    with pytest.raises(BCDataError, match="actions must have shape"):
        train_bc(ARENA, np.zeros((10, n_f)), np.zeros((10, 2)), epochs=1, path=path)
    assert not path.exists()


def test_dagger_runs_tiny_rounds_and_labels_with_the_expert(tmp_path):
    path = tmp_path / "dagger.safetensors"
    rounds = []
    res = dagger(ARENA, "heuristic:5", 2, games_per_round=2, initial_games=4, hidden=(32,), epochs=3,
                 path=path, log=lambda r, s: rounds.append(s))
    assert [s["games"] for s in rounds] == [2, 2]
    assert rounds[1]["samples"] > rounds[0]["samples"] > 0
    assert load_checkpoint(path, ARENA).metadata["algorithm"] == "dagger"
    # collected labels are the expert's controls for the visited states
    obs, lab, _ = collect(ARENA, res.policy, make_policy("heuristic:3", ARENA), 1, labeller=make_policy("heuristic:5", ARENA))
    expert = make_policy("heuristic:5", ARENA)
    ss = np.random.SeedSequence(0)
    expert.reset(int(ss.spawn(3)[2].generate_state(1)[0]))
    np.testing.assert_allclose(lab[:20], np.array([expert.act(o) for o in obs[:20]]))


def test_dagger_labels_a_given_table_cannot_express_are_refused_past_the_share():
    from agents.demo_actions import ActionTableError
    from envs.controls import ActionTable

    idle = ActionTable(ShooterArena.controller, [("idle", {})])
    kw = dict(games_per_round=1, initial_games=1, hidden=(8,), epochs=1, table=idle)
    with pytest.raises(ActionTableError, match="labelled in round 1"):
        dagger(ARENA, "heuristic:5", 1, max_unexpressed=0.05, **kw)
    assert dagger(ARENA, "heuristic:5", 1, **kw).stats["actions"] == 1  # default: snapped to the one row


def test_actions_outside_the_controls_are_refused_with_the_control_named():
    n_f, n_c = len(ShooterArena.features), ShooterArena.controller.size
    act = np.zeros((10, n_c), np.float32)
    act[4, 3] = 2.0  # fire = 2
    with pytest.raises(BCDataError, match=r"step 4: fire=2 not in \[0, 1\]"):
        train_bc(ARENA, np.zeros((10, n_f)), act, epochs=1)


def test_demo_arrays_align_observations_with_actions():
    from types import SimpleNamespace

    eps = [SimpleNamespace(observations=np.arange(12, dtype=np.float32).reshape(4, 3), actions=np.ones((3, 2))),
           SimpleNamespace(observations=np.zeros((3, 3)), actions=np.zeros((2, 2)))]
    obs, act = demo_arrays(eps)
    assert obs.shape == (5, 3) and act.shape == (5, 2)
    assert obs[2].tolist() == [6, 7, 8]
    with pytest.raises(BCDataError, match="no training data"):
        demo_arrays([])


def test_sampling_policy_draws_rows_in_proportion_to_the_softmax(clone):
    from agents.bc import SamplingPolicy, sampling_policy_from_spec

    pol = sampling_policy_from_spec(ARENA, str(clone.path), f"distilled:{clone.path}")
    assert isinstance(pol, SamplingPolicy) and pol.temperature == 1.0
    o = np.random.default_rng(2).uniform(ShooterArena.features.low, ShooterArena.features.high).astype(np.float32)
    hot = SamplingPolicy(load_checkpoint(clone.path, ARENA), temperature=20.0)
    p = hot.probabilities(o)
    assert abs(p.sum() - 1) < 1e-6 and p.max() < 0.9  # a hot softmax spreads the choices
    hot.reset(0)
    rows = [ShooterArena.actions.nearest(hot.act(o)) for _ in range(3000)]
    freq = np.bincount(rows, minlength=len(p)) / len(rows)
    assert np.abs(freq - p).max() < 0.04
    hot.reset(0)
    assert [ShooterArena.actions.nearest(hot.act(o)) for _ in range(3000)] == rows  # seeded
    cold = clone.sampling_policy(temperature=1e-3)
    cold.reset(0)
    assert np.array_equal(cold.act(o), clone.policy.act(o))  # T -> 0 is the argmax
    with pytest.raises(CheckpointError, match="temperature"):
        clone.sampling_policy(temperature=0)
    with pytest.raises(CheckpointError, match="give a checkpoint path"):
        sampling_policy_from_spec(ARENA, None, "distilled:")


def test_continuous_heads_imitate_the_recorded_controls_and_ride_in_the_checkpoint(teacher_data, tmp_path):
    from agents.bc import ControlPolicy, sampling_policy_from_spec

    obs, act = teacher_data
    path = tmp_path / "cont.safetensors"
    res = train_bc(ARENA, obs, act, hidden=(64, 64), epochs=30, seed=0, continuous=True, path=path)
    pol = sampling_policy_from_spec(ARENA, str(path), f"bc:{path}")
    assert isinstance(pol, ControlPolicy)
    assert isinstance(make_policy(str(path), ARENA), QPolicy)  # the table head still loads everywhere
    out = np.array([pol.act(o) for o in obs[:2000]])
    ShooterArena.controller.validate(out[0])
    n_axes = len(ShooterArena.controller.axes)
    assert np.all(np.abs(out[:, :n_axes]) <= 1) and set(np.unique(out[:, n_axes:])) <= {0.0, 1.0}
    # the heads follow what was recorded: far closer than doing nothing, and the proportional
    # turn (which no table row expresses) correlates with the teacher's
    head_err = np.abs(out[:, :n_axes] - act[:2000, :n_axes]).mean(axis=0)
    assert np.all(head_err < 0.85 * np.abs(act[:2000, :n_axes]).mean(axis=0)), head_err
    turn = ShooterArena.controller.names.index("turn")
    assert np.corrcoef(out[:, turn], act[:2000, turn])[0, 1] > 0.6, np.corrcoef(out[:, turn], act[:2000, turn])
    assert np.mean(out[:, n_axes:] == act[:2000, n_axes:]) > 0.9
    with pytest.raises(CheckpointError, match="no continuous heads"):
        res_plain = train_bc(ARENA, obs[:500], act[:500], hidden=(8,), epochs=1)
        ControlPolicy(Checkpoint(tmp_path / "x", res_plain.metadata, res_plain.tensors))


def test_input_standardisation_folds_into_the_first_layer():
    from agents.bc import _fold_input_scaling

    rng = np.random.default_rng(0)
    w, b = rng.normal(size=(4, 6)), rng.normal(size=4)
    mu, sd = rng.normal(size=6), rng.uniform(0.05, 2, size=6)
    x = rng.normal(size=(10, 6))
    w2, b2 = _fold_input_scaling(w, b, mu, sd)
    np.testing.assert_allclose(x @ w2.T + b2, ((x - mu) / sd) @ w.T + b, rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------- the demonstrations' own table, history, split heads
def test_extracted_table_keeps_the_combinations_that_occur_and_maps_rare_ones_to_the_nearest():
    from agents.demo_actions import extract_table, label_actions

    c = ShooterArena.controller  # move_x, move_y, turn, fire, sprint, reload
    diag_fire = [1.0, 0.9, 0.0, 1.0, 0.0, 0.0]  # a diagonal with fire: no row of the fixed table
    turn_move = [0.0, 1.0, -0.7, 0.0, 0.0, 0.0]
    rare = [1.0, 1.0, -1.0, 1.0, 0.0, 0.0]  # seen twice only
    acts = np.asarray([diag_fire] * 50 + [turn_move] * 30 + [rare] * 2, np.float32)
    table = extract_table(ARENA, acts, min_count=3, min_share=0.0)
    rows = {tuple(r) for r in table.table.tolist()}
    assert (1.0, 1.0, 0.0, 1.0, 0.0, 0.0) in rows and (0.0, 1.0, -1.0, 0.0, 0.0, 0.0) in rows
    assert tuple(c.neutral().tolist()) in rows  # always there, for the rules and the first decision
    assert len(table) == 3 and len(set(table.names)) == 3 and table.names[0] == "move_x+1 move_y+1 fire"
    idx, _ = label_actions(table, np.asarray([rare], np.float32))
    assert table.names[int(idx[0])] == "move_x+1 move_y+1 fire"  # the rare combination -> its nearest kept row
    # a button pressed only in a rare combination (a reload once per magazine) stays playable
    reload_once = [0.0, 1.0, 0.0, 0.0, 1.0, 1.0]
    table = extract_table(ARENA, np.asarray([diag_fire] * 50 + [reload_once], np.float32), min_count=3, min_share=0.0)
    assert "move_y+1 sprint reload" in table.names and len(table) == 3


def test_a_fixed_table_refuses_recordings_it_cannot_express_by_name():
    from agents.demo_actions import ActionTableError, resolve_table

    acts = np.asarray([[1.0, 1.0, 0.0, 1.0, 0.0, 0.0]] * 40 + [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]] * 60, np.float32)
    with pytest.raises(ActionTableError, match=r"40.0% .*move_x\+1 move_y\+1 fire.*--action-table extracted"):
        resolve_table(ARENA, acts, "fixed", max_unexpressed=0.05)
    table, source = resolve_table(ARENA, acts, "fixed", max_unexpressed=0.5)  # snapping accepted
    assert source == "fixed" and table is ShooterArena.actions


def test_history_and_split_heads_round_trip_and_the_history_is_read(teacher_data, tmp_path):
    from agents.bc import sampling_policy_from_spec
    from agents.demo_actions import extract_table

    obs, act = teacher_data
    table = extract_table(ARENA, act)
    path = tmp_path / "split.safetensors"
    starts = np.zeros(len(obs), bool)
    starts[::300] = True
    res = train_bc(ARENA, obs, act, hidden=(64,), discrete_hidden=(16,), epochs=3, seed=0, table=table,
                   table_source="extracted", history=3, heads="split", starts=starts, path=path)
    meta = load_checkpoint(path, ARENA).metadata
    assert meta["network"]["type"] == "split_mlp" and meta["network"]["history"] == 3
    assert meta["actions"] == list(table.names) and meta["action_table"]["source"] == "extracted"
    bot = sampling_policy_from_spec(ARENA, str(path), f"distilled:{path}")
    assert np.array_equal(bot.table, table.table)
    bot.reset(0)
    q0 = bot.q_values(obs[10])
    bot.remember(1)
    bot.remember(2)
    q1 = bot.q_values(obs[10])
    assert not np.allclose(q0, q1), "the action history does not reach the net"
    bot.reset(0)
    assert np.allclose(bot.q_values(obs[10]), q0)  # reset clears it
    # the numpy forward equals the in-memory result's (exported, batch norm folded)
    mem = res.sampling_policy()
    mem.reset(0)
    assert np.allclose(mem.q_values(obs[10]), q0, atol=1e-4)
    # split logits are log p(motion) + log p(buttons): the rows' mass is at most 1 (combinations
    # of a motion and a button set that no row holds take the rest; sampling renormalises)
    assert 0.2 < np.exp(q0).sum() <= 1.0 + 1e-5
    bot.reset(3)
    for o in obs[:5]:
        a = bot.act(o)
        assert any(np.array_equal(a, r) for r in table.table)


def test_a_tampered_stored_table_is_refused(clone, tmp_path):
    from agents.checkpoint import save_checkpoint
    from agents.demo_actions import table_doc
    from envs.tank import TankArena

    meta = dict(clone.metadata)
    meta["action_table"] = table_doc(TankArena.actions, "extracted")  # tank's controls in a shooter checkpoint
    meta["actions"] = list(TankArena.actions.names)
    p = save_checkpoint(tmp_path / "bad.safetensors", clone.tensors, meta)
    with pytest.raises(CheckpointError, match="controls"):
        load_checkpoint(p, ARENA)


def test_zero_weight_rows_are_history_context_not_labels(teacher_data):
    from agents.demo_actions import extract_table

    obs, act = teacher_data
    w = np.zeros(len(obs), np.float32)
    w[:400] = 1.0
    starts = np.zeros(len(obs), bool)
    res = train_bc(ARENA, obs, act, hidden=(16,), epochs=1, table=extract_table(ARENA, act), sample_weight=w, history=2,
                   starts=starts)
    assert res.stats["samples"] == 400
    with pytest.raises(BCDataError, match="no row left"):
        train_bc(ARENA, obs, act, hidden=(16,), epochs=1, sample_weight=np.zeros(len(obs)))
    with pytest.raises(ValueError, match="needs starts"):
        train_bc(ARENA, obs, act, hidden=(16,), epochs=1, history=2)


def _episode(n, **infos):
    """A recorded-looking episode of ``n`` decisions; ``infos`` are per-decision flags (Minari's
    row 0, the start, is prepended)."""
    from types import SimpleNamespace

    extra = infos.pop("extra", None)
    return SimpleNamespace(observations=np.arange((n + 1) * 2, dtype=np.float32).reshape(n + 1, 2),
                           actions=np.zeros((n, 2), np.float32),
                           infos={k: np.concatenate([[False], np.asarray(v, bool)]) for k, v in infos.items()},
                           metadata={"extra": extra} if extra else {})


def test_who_drove_is_read_per_decision_when_bot_drives_me_is_switched_mid_round():
    from agents.demo_data import takeover_data

    on = np.r_[np.zeros(4, bool), np.ones(6, bool)]  # switched on after 4 decisions, no takeover
    off = ~on  # begun assisted (extra.assist), switched off after 4: the person drives the rest
    tk = np.zeros(10, bool)
    data = takeover_data([_episode(10, assisted=on, takeover=tk), _episode(10, assisted=off, takeover=tk, extra={"assist": "b"})])
    assert data.weights[:10].tolist() == [1.0] * 4 + [0.0] * 6, "the bot's decisions are no demonstration"
    assert data.weights[10:].tolist() == [0.0] * 4 + [1.0] * 6, "the person's own driving after 'off' counts"
    s = data.summary
    assert s["bot_rows"] == 10 and s["demonstration_rows"] == 10 and s["assisted_episodes"] == 2
    # a takeover while assisted is a correction
    tk2 = np.zeros(10, bool)
    tk2[7] = True
    assert takeover_data([_episode(10, assisted=on, takeover=tk2)], 3.0).weights[7] == 3.0
    # recordings without the column: the round's mark decides for all its decisions
    old = takeover_data([_episode(10, takeover=tk, extra={"assist": "b"}), _episode(5, takeover=np.zeros(5))])
    assert old.weights.tolist() == [0.0] * 10 + [1.0] * 5


def test_a_discard_cut_starts_the_action_history_afresh():
    from agents.demo_data import demo_episodes, takeover_data

    cut = np.zeros(10, bool)
    cut[6] = True
    ep = _episode(10, cut=cut)
    assert np.flatnonzero(takeover_data([ep]).starts).tolist() == [0, 6]
    pieces = demo_episodes([ep])
    assert [len(a) for _, a in pieces] == [6, 4]
    assert pieces[1][0][0].tolist() == ep.observations[6].tolist()  # observations stay with their decisions
    assert [len(a) for _, a in demo_episodes([_episode(10, cut=np.zeros(10))])] == [10]


@pytest.mark.parametrize("levels", [2, 4, 1, 0])
def test_axis_levels_must_be_odd_so_an_axis_at_rest_is_a_level(levels):
    from agents.demo_actions import ActionTableError, extract_table, quantise_controls

    c = ShooterArena.controller
    with pytest.raises(ActionTableError, match="odd"):
        extract_table(ARENA, ShooterArena.actions.table, axis_levels=levels)
    assert quantise_controls(c, c.neutral()[None], 5)[0].tolist() == c.neutral().tolist()


def test_dagger_mixture_decisions_the_expert_drove_enter_the_learners_history(teacher_data):
    """With beta > 0 the expert executes some decisions; a history-reading learner must
    remember the row that was played there, as its training data shows it, not its own pick."""
    obs, act = teacher_data
    starts = np.zeros(len(obs), bool)
    starts[::300] = True
    res = train_bc(ARENA, obs, act, hidden=(16,), epochs=1, seed=0, history=2, starts=starts)
    bot = res.policy
    seen: list[int] = []

    class Watch:  # the learner, noting its newest history entry after every decision
        spec = "watched"

        def reset(self, seed=None):
            bot.reset(seed)

        def act(self, o):
            out = bot.act(o)
            seen.append(bot.recent[0])
            return out

        def observe_executed(self, o, controls):
            bot.observe_executed(o, controls)
            seen.append(bot.recent[0])

    trace: dict = {}
    collect(ARENA, Watch(), make_policy("heuristic:3", ARENA), 1, labeller=make_policy("heuristic:5", ARENA),
            beta=0.5, seed=3, trace=trace)
    executed = trace["executed"]
    played = [int(np.argmin(np.abs(bot.table - e).sum(axis=1))) for e in executed]
    assert len(seen) == len(played) > 50
    assert seen == played


def test_training_reports_each_epochs_loss_and_the_last_is_the_final_loss(teacher_data):
    obs, act = teacher_data
    calls = []
    res = train_bc(ARENA, obs[:600], act[:600], hidden=(8,), epochs=3, progress=lambda *c: calls.append(c))
    assert [(d, t) for d, t, _ in calls] == [(1, 3), (2, 3), (3, 3)]
    assert round(calls[-1][2], 4) == res.stats["final_loss"]


def test_the_share_of_stick_movement_a_table_plays_at_zero_is_counted_per_axis():
    from agents.demo_data import axes_snapped_to_zero
    from agents.demo_actions import extract_table

    # move_x, move_y, turn, fire, sprint, reload: small turns while moving, a full turn, and pad noise
    small = [[0.0, 1.0, 0.3, 0.0, 0.0, 0.0]] * 36
    full = [[0.0, 1.0, -1.0, 0.0, 0.0, 0.0]] * 14
    noise = [[0.0, 1.0, 0.02, 0.0, 0.0, 0.0]] * 50
    acts = np.asarray(small + full + noise, np.float32)
    three = axes_snapped_to_zero(extract_table(ARENA, acts, axis_levels=3), acts)
    assert three["share"] == 0.36 and three["axes"] == {"move_x": 0.0, "move_y": 0.0, "turn": 0.36}
    five = axes_snapped_to_zero(extract_table(ARENA, acts, axis_levels=5), acts)  # 0.3 -> 0.5: kept
    assert five["share"] == 0.0
