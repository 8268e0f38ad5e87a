"""`playground train ARENA dqn --demos DATASET [--offline]`: a Q-network from recorded rounds
(seed 002_ section 4), on real datasets that `playground demos generate` records."""

from __future__ import annotations

import contextlib

import re
import shutil

import numpy as np
import pytest

from agents.checkpoint import read_metadata
from agents.dqn import make_args, train
from agents.gym_env import SingleSeatEnv
from agents.play import play_pair
from agents.rewards import ShapedReward, parse_reward
from agents.specs import make_policy
from envs.registry import arena_class
from playground.cli import main
from playground.demos import load_demonstrations
from playground.recorded_transitions import ACTION_TOLERANCE, recorded_transitions
from playground.replay import open_round

SOCCER = "playground/soccer/rand-v0"  # random table rows vs heuristic:5: every decision on the table
TANK = "playground/tank/rand-v0"
HEURISTIC = "playground/soccer/h5-v0"  # heuristic:5 steers proportionally: some decisions off the table


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos")
    for arena, teacher, player in (("soccer", "random", "rand"), ("tank", "random", "rand"), ("soccer", "heuristic:5", "h5")):
        assert main(["demos", "generate", "--root", str(root), "--arena", arena, "--teacher", teacher, "--opponent",
                     "heuristic:5", "--minutes", "0.3", "--time-limit", "10", "--player", player, "--json"]) == 0
    return root


class LoggedSeat:
    """Plays one seat's controls from a replay log, step by step of the env's arena."""

    spec = "logged"

    def __init__(self, log, seat: int, env: SingleSeatEnv):
        self.controls, self.seat, self.env = log.controls, seat, env

    def reset(self, seed=None):
        pass

    def act(self, observation):
        return self.controls[self.env.arena.step_count, self.seat]


def _online(root, dataset: str, episode: int, arena: str, reward: str):
    """The recorded round played again through the Gym env and the ShapedReward wrapper the
    trainer uses, the pilot's recorded table rows against the rival's logged controls."""
    rnd = open_round(dataset, episode, root)
    log = rnd.log
    demo = next(d for d in load_demonstrations([dataset], arena, root) if d.episode_id == episode)
    base = SingleSeatEnv(arena, seat=log.seat, time_limit=log.time_limit)
    base.set_opponent(LoggedSeat(log, 1 - log.seat, base))
    env = ShapedReward(base, parse_reward(arena, reward))
    obs, _ = env.reset(seed=log.seed)
    seen, rewards, dones = [obs], [], []
    for controls in demo.actions:
        obs, r, term, trunc, _ = env.step(base.arena_cls.actions.nearest(controls))
        seen.append(obs)
        rewards.append(r)
        dones.append(term or trunc)
    np.testing.assert_array_equal(np.array(seen), demo.observations)  # the same game, decision by decision
    return np.array(rewards), np.array(dones)


@pytest.mark.parametrize("arena, dataset, reward", [("soccer", SOCCER, "sec4.1"), ("tank", TANK, "default")])
def test_recorded_rewards_are_the_online_shaped_rewards_of_the_same_game(root, arena, dataset, reward):
    # tank's default set has 'danger', which reads the bullets in the live arena (privileged state)
    weights = parse_reward(arena, reward)
    demos = load_demonstrations([dataset], arena, root)
    one = recorded_transitions([dataset], arena, root, weights, n_step=1, gamma=0.9, deltas=False, log=print)
    assert one.size == sum(len(d) for d in demos) and one.sources["skipped_decisions"]["off_table"] == 0
    rewards, dones = zip(*(_online(root, dataset, d.episode_id, arena, reward) for d in demos))
    rewards, dones = np.concatenate(rewards), np.concatenate(dones)
    assert np.count_nonzero(rewards) > len(rewards) // 2  # dense terms at work, not only outcomes
    np.testing.assert_array_equal(one.returns, rewards.astype(np.float32))
    np.testing.assert_array_equal(one.dones, dones.astype(np.float32))
    np.testing.assert_array_equal(one.obs, np.concatenate([d.observations[:-1] for d in demos]))
    np.testing.assert_array_equal(one.next_obs, np.concatenate([d.observations[1:] for d in demos]))
    np.testing.assert_array_equal(one.actions, [arena_row(arena, c) for d in demos for c in d.actions])

    # 3-step returns and deltas, as the online loop's NStepWindow and net_input make them
    three = recorded_transitions([dataset], arena, root, weights, n_step=3, gamma=0.9, deltas=True, log=print)
    first = len(demos[0])
    r, f = rewards[:first], len(demos[0].observations[0])
    want = [sum(0.9**k * r[t + k] for k in range(min(3, first - t))) for t in range(first)]
    np.testing.assert_allclose(three.returns[:first], want, rtol=1e-6)
    np.testing.assert_allclose(three.discounts[:first], [0.9 ** min(3, first - t) for t in range(first)], rtol=1e-6)
    obs = demos[0].observations
    np.testing.assert_array_equal(three.obs[1, f:], obs[1] - obs[0])
    np.testing.assert_array_equal(three.obs[0, f:], 0.0)  # no change at the start of a round


def arena_row(arena: str, controls) -> int:
    return arena_class(arena).actions.nearest(controls)


def test_decisions_off_the_action_table_start_no_transition(root):
    demos = load_demonstrations([HEURISTIC], "soccer", root)
    table = arena_class("soccer").actions.table
    near = [np.abs(table - c).max(axis=1).min() <= ACTION_TOLERANCE for d in demos for c in d.actions]
    got = recorded_transitions([HEURISTIC], "soccer", root, parse_reward("soccer", "sec4.1"), n_step=3, gamma=0.99,
                               deltas=True, log=print)
    assert 0 < sum(near) < len(near)  # the proportional steering is off the table for a share of decisions
    assert got.size == sum(near) and got.sources["skipped_decisions"]["off_table"] == len(near) - sum(near)
    recorder_rows = sum(int((d.infos["action_index"][1:] >= 0).sum()) for d in demos)
    assert got.size == recorder_rows  # the recorder's own mark of a decision on the table


def test_offline_trains_on_the_recordings_and_writes_a_playable_checkpoint(root, tmp_path, capsys):
    out = tmp_path / "soccer_offline.safetensors"
    assert main(["train", "soccer", "dqn", "--demos", SOCCER, "--demos-root", str(root), "--offline", "--steps", "300",
                 "--eval-every", "150", "--eval-games", "2", "--reward", "sec4.1:near_goal=0.05", "--out", str(out),
                 "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    n = sum(len(d) for d in load_demonstrations([SOCCER], "soccer", root))
    assert f"offline, on the recordings alone: 300 gradient steps" in printed
    assert f"demonstrations: {n:,} transitions from 2 recorded rounds of {SOCCER}" in printed
    assert re.search(r"\[eval @ 150 updates, .*\[eval @ 300 updates", printed, re.S)
    assert "finished: 300 gradient steps" in printed and "curriculum reached" not in printed
    training = read_metadata(out)["training"]
    assert training["args"]["offline"] is True and training["args"]["demo_datasets"] == [SOCCER]
    assert training["demonstrations"]["datasets"] == [{"id": SOCCER, "episodes": 2, "skipped_episodes": 0, "transitions": n}]
    assert training["reward"]["set"] == "sec4.1:near_goal=0.05"
    assert training["reward"]["weights"] == parse_reward("soccer", "sec4.1:near_goal=0.05")
    bot = make_policy(str(out), "soccer")
    assert len(play_pair("soccer", bot, make_policy("random", "soccer"), 0)) == 2


def test_the_seed_002_preset_fits_002s_q_network_to_the_recordings(root, tmp_path, capsys):
    out = tmp_path / "seed002.safetensors"
    assert main(["train", "soccer", "double-dqn", "--preset", "seed-002", "--demos", SOCCER, "--demos-root", str(root),
                 "--offline", "--steps", "200", "--eval-every", "200", "--eval-games", "2", "--out", str(out),
                 "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    meta = read_metadata(out)
    args = meta["training"]["args"]
    assert meta["network"]["hidden"] == [32, 8] and not meta["network"]["dueling"]
    assert (args["gamma"], args["batch_size"], args["loss"], args["demo_weight"], args["reward"]) == (
        0.7, 100, "mse", 0.0, "sec4.1")
    assert main(["train", "tank", "dqn", "--preset", "seed-002", "--steps", "10", "--out", str(tmp_path / "t.safetensors")]) == 2
    assert "sec4.1" in capsys.readouterr().err  # the preset's reward is soccer's: another arena is told so


def test_margin_weight_sets_the_large_margin_loss_and_needs_demonstrations(root, tmp_path, capsys):
    out = tmp_path / "m.safetensors"
    assert main(["train", "soccer", "double-dqn", "--preset", "seed-002", "--demos", SOCCER, "--demos-root", str(root),
                 "--offline", "--margin-weight", "0.5", "--steps", "20", "--eval-every", "20", "--eval-games", "2",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    assert read_metadata(out)["training"]["args"]["demo_weight"] == 0.5  # over the preset's 0
    capsys.readouterr()
    for argv, said in ((["train", "soccer", "dqn", "--margin-weight", "1", "--steps", "10"], "give --demos"),
                       (["train", "soccer", "dqn", "--demos", "heuristic:1", "--margin-weight", "-1"], "must be a finite number >= 0"),
                       (["train", "soccer", "bc", "--demos", SOCCER, "--margin-weight", "1"], "DQN-family options, not for bc")):
        with pytest.raises(SystemExit) if "finite" in said else contextlib.nullcontext():
            assert main(argv + ["--out", str(tmp_path / "x.safetensors")]) == 2
        assert said in capsys.readouterr().err, argv
    assert not (tmp_path / "x.safetensors").exists()


def test_offline_learns_002s_backwards_reward_from_random_driving(root, tmp_path):
    """Seed 002_ section 4.3: Forwards weighted -1 and everything else 0; the net learns to
    reverse though the recordings drive forwards as often as backwards. With 002_'s loss, TD
    alone (mean squared error, gamma 0.7): the large-margin loss would rank the random rows first."""
    arena, reward = "soccer", "sparse:win=0,lose=0,forwards=-1"
    args = make_args("dqn", arena=arena, reward=reward, offline=True, demo_datasets=(SOCCER,), total_steps=1500,
                     demo_weight=0.0, loss="mse", gamma=0.7,
                     eval_every=10**9, eval_games=2, eval_opponents=("random",), hidden=(32,),
                     out=str(tmp_path / "back.safetensors"), log_dir=str(tmp_path / "tb"))
    recorded = recorded_transitions([SOCCER], arena, root, parse_reward(arena, reward), n_step=args.n_step,
                                    gamma=args.gamma, deltas=args.deltas, log=print)
    train(args, progress=False, log=lambda _: None, recorded=recorded)
    bot = make_policy(args.out, arena)
    throttle = [bot.act(o)[0] for d in load_demonstrations([SOCCER], arena, root) for o in d.observations[::10]]
    assert np.mean(np.array(throttle) < 0) > 0.8, np.mean(np.array(throttle) < 0)  # a third of the rows reverse


def test_recordings_pretrain_then_the_agent_plays_online(root, tmp_path):
    seen = []
    args = make_args("dueling-dqn", arena="soccer", reward="sec4.1", demo_datasets=(SOCCER,), total_steps=400,
                     num_envs=2, train_frequency=2, batch_size=16, hidden=(16,), demo_pretrain=30, eval_every=10**9,
                     eval_games=2, eval_opponents=("random",), time_limit=3.0, buffer_size=1000,
                     out=str(tmp_path / "pre.safetensors"), log_dir=str(tmp_path / "tb"))
    recorded = recorded_transitions([SOCCER], "soccer", root, parse_reward("soccer", "sec4.1"), n_step=args.n_step,
                                    gamma=args.gamma, deltas=args.deltas, log=print)
    result = train(args, progress=False, log=seen.append, recorded=recorded)
    assert any(m.startswith(f"[demos @ 0 steps] {recorded.size:,} demonstrated transitions from {SOCCER}, 30 pretraining")
               for m in seen), seen
    assert result.steps == 400 and [row["step"] for row in result.history] == [0, 400]


def test_rounds_without_a_log_or_that_do_not_replay_are_skipped_with_a_note_and_none_usable_is_an_error(root, tmp_path, capsys):
    copy = tmp_path / "root"
    shutil.copytree(root / "playground" / "soccer" / "rand-v0", copy / "playground" / "soccer" / "rand-v0")
    logs = sorted((copy / "playground" / "soccer" / "rand-v0" / "data" / "episodes").glob("*.replay.npz"))
    assert len(logs) == 2
    logs[0].unlink()
    common = ["train", "soccer", "dqn", "--demos", SOCCER, "--demos-root", str(copy), "--offline", "--steps", "20",
              "--eval-games", "2", "--no-progress", "--log-dir", str(tmp_path / "tb")]
    assert main([*common, "--out", str(tmp_path / "one.safetensors")]) == 0
    printed = capsys.readouterr().out
    assert re.search(rf"  skipped {SOCCER} episode 0: missing: the round was recorded before replays existed", printed)
    assert f"from 1 recorded rounds of {SOCCER}" in printed
    meta = read_metadata(tmp_path / "one.safetensors")["training"]["demonstrations"]
    assert meta["datasets"][0]["episodes"] == 1 and meta["datasets"][0]["skipped_episodes"] == 1
    with np.load(logs[1]) as z:  # the other round's rival now plays other controls: it no longer replays
        fields = dict(z)
    fields["controls"][200:, 1 - int(fields["seat"])] = 0.0
    np.savez(logs[1], **fields)
    assert main([*common, "--out", str(tmp_path / "none.safetensors")]) == 2
    captured = capsys.readouterr()
    assert f"skipped {SOCCER} episode 0: missing" in captured.out
    assert re.search(rf"skipped {SOCCER} episode 1: observation row \d+ \(step \d+\) differs from the recording: "
                     "the round does not replay", captured.out), captured.out
    assert f"--demos: no round of {SOCCER} can be replayed (2 skipped, see above)" in captured.err
    assert "Traceback" not in captured.err and not (tmp_path / "none.safetensors").exists()


def test_clear_errors_for_another_arenas_dataset_a_missing_one_and_mixed_demos(root, tmp_path, capsys):
    r = ["--demos-root", str(root)]
    cases = [
        (["train", "soccer", "dqn", "--demos", TANK, *r], "dataset of arena 'tank', not 'soccer'"),
        (["train", "soccer", "dqn", "--demos", "playground/soccer/nobody-v0", *r],
         "no such dataset (looked for an id under"),
        (["train", "soccer", "dqn", "--demos", "heurstic:5", *r], "unless it is 'strafe' or a policy spec (random, heuristic:1..5"),
        (["train", "soccer", "dqn", "--demos", SOCCER, "heuristic:5", *r], "one demonstrator that plays (heuristic:5) or recorded datasets"),
        (["train", "soccer", "dqn", "--demos", "heuristic:5", "--offline"], "--offline trains on recorded rounds alone"),
        (["train", "soccer", "dqn", "--demos", SOCCER, *r, "--offline", "--opponent", "random"], "--offline plays none"),
        (["train", "soccer", "dqn", "--demos", "heuristic:5", *r], "--demos-root is the folder of recorded datasets"),
        (["train", "soccer", "bc", "--demos", SOCCER, "--offline", *r], "--offline: DQN-family options, not for bc"),
        (["train", "soccer", "dqn", "--demos", str(tmp_path / "x.npz")], "an npz export holds no replay logs"),
    ]
    for argv, message in cases:
        assert main([*argv, "--out", str(tmp_path / "x.safetensors")]) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and err.count("\n") == 1, err


def test_the_strafe_demonstrator_still_plays_online(tmp_path, capsys):
    out = tmp_path / "strafe.safetensors"
    assert main(["train", "tank", "dqn", "--demos", "strafe", "--steps", "400", "--eval-games", "2", "--no-progress",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb")]) == 0
    assert re.search(r"\[demos @ \d+ steps\] \d+ demonstrated transitions from strafe", capsys.readouterr().out)
    training = read_metadata(out)["training"]
    assert training["args"]["demos"] == "strafe" and "demonstrations" not in training


def _hand_recorded_round(tmp_path, player: str, pilot, after=None):
    """A 2 s soccer round against heuristic:5 recorded as the session records one: ``pilot(decision, obs)``
    gives the controls of each physics step of the decision (the first is the recorded clean one);
    ``after(decision, rec)`` runs once each decision is recorded. Returns (recorder, decisions)."""
    from envs.arena import DECISION_INTERVAL
    from playground.recorder import Recorder

    arena = arena_class("soccer")(time_limit=2.0)
    arena.reset(3)
    rec = Recorder(tmp_path, "soccer", player, input_device="script", durable=False)
    rival = make_policy("heuristic:5", "soccer")
    rival.reset(0)
    rec.begin_round(seed=3, seat=0, opponent=rival.spec, time_limit=arena.time_limit)
    decisions = 0
    while not arena.done:
        obs = arena.observe(0)
        steps = [np.asarray(c, np.float32) for c in pilot(decisions, obs)]
        theirs = np.asarray(rival.act(arena.observe(1)), np.float32)
        events = []
        for k in range(DECISION_INTERVAL):
            mine = steps[min(k, len(steps) - 1)]
            rec.log_step(mine, theirs)
            events += arena.step_trusted(mine, theirs)
            if arena.done:
                break
        rec.record(obs, steps[0], terminated=arena.done, info={"events": events, "step": arena.step_count,
                                                                "executed": steps[0]})
        decisions += 1
        if after is not None:
            after(decisions, rec)
    rec.end_round(arena.observe(0), winner=arena.winner, end_cause=arena.end_cause, score=arena.score())
    return rec, decisions


def test_a_discard_cut_ends_the_n_step_chain_without_an_end_of_game(tmp_path):
    me = make_policy("random", "soccer")

    def cut(decisions, rec):
        if decisions == 30:
            assert rec.discard_last(0.3) == 9  # decisions 21..29 go; the log keeps their physics steps

    rec, decisions = _hand_recorded_round(tmp_path, "cutter", lambda d, obs: [me.act(obs)], after=cut)
    got = recorded_transitions([rec.dataset_id], "soccer", tmp_path, parse_reward("soccer", "sec4.1"), n_step=3,
                               gamma=0.9, deltas=True, log=print)
    assert got.size == decisions - 9
    odd = np.flatnonzero(np.abs(got.discounts - 0.9**3) > 1e-6)  # the windows that did not fill
    np.testing.assert_allclose(got.discounts[odd], [0.81, 0.9, 0.81, 0.9], rtol=1e-6)
    assert odd[:2].tolist() == [19, 20] and got.dones[odd].tolist() == [0, 0, 1, 1]  # bootstrapped at the cut
    half = got.obs.shape[1] // 2
    assert np.all(got.obs[21, half:] == 0) and np.any(got.obs[20, half:] != 0)  # deltas start again after it


def test_a_decision_whose_keys_changed_mid_decision_starts_no_transition_and_a_dataset_counts_once(tmp_path):
    table = arena_class("soccer").actions.table
    rng = np.random.default_rng(0)
    changed = 0

    def pilot(decision, obs):  # a pilot's keys are read every physics step: some change on a decision's second
        nonlocal changed
        first = table[rng.integers(len(table))]
        second = table[rng.integers(len(table))] if decision % 2 else first
        changed += not np.array_equal(first, second)
        return [first, second]

    rec, decisions = _hand_recorded_round(tmp_path, "human", pilot)
    weights = parse_reward("soccer", "sec4.1")
    got = recorded_transitions([rec.dataset_id], "soccer", tmp_path, weights, n_step=1, gamma=0.9, deltas=False,
                               log=lambda line: None)
    assert changed > 10 and got.sources["skipped_decisions"]["not_as_recorded"] == changed
    assert got.size == decisions - changed
    twice = recorded_transitions([rec.dataset_id, rec.dataset_id], "soccer", tmp_path, weights, n_step=1, gamma=0.9,
                                 deltas=False, log=lambda line: None)
    assert twice.size == got.size  # named twice, counted once


def test_demos_score_gives_each_round_the_return_the_online_env_pays(root, capsys):
    import json

    demos = load_demonstrations([SOCCER], "soccer", root)
    assert main(["demos", "score", SOCCER, "--root", str(root), "--reward", "sec4.1", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert [r["episode"] for r in got["rounds"]] == [d.episode_id for d in demos] and not got["skipped"]
    for r, d in zip(got["rounds"], demos):
        online, _ = _online(root, SOCCER, d.episode_id, "soccer", "sec4.1")
        assert r["return"] == pytest.approx(float(online.astype(np.float64).sum()), rel=1e-5)
        assert r["return"] == pytest.approx(sum(r["terms"].values()))
        # the re-simulation's result is the recorded one
        assert {"win": "won", "loss": "lost", "draw": "draw"}[d.metadata["outcome"]] == r["result"]
        assert r["decisions"] == len(d)
    means = got["mean_terms"]
    assert set(means) == set(parse_reward("soccer", "sec4.1")) and means["near_ball"] > 0
    # the text report: a line per round, then the terms by size
    assert main(["demos", "score", SOCCER, "--root", str(root), "--reward", "sec4.1", "--episode", "0"]) == 0
    text = capsys.readouterr().out
    assert "per term, mean per round over 1 round:" in text and "mean return by result:" in text
    assert re.search(r"^  0 +[\d,]+ +(won|lost|draw) ", text, re.M)


def test_demos_score_names_a_round_it_cannot_replay_and_refuses_a_bad_reward(root, tmp_path, capsys):
    from playground.demos import summary
    from playground.replay import log_path_for

    copy = tmp_path / "demos"
    shutil.copytree(root, copy)
    log_path_for(summary(SOCCER, copy).path, 0).unlink()
    assert main(["demos", "score", SOCCER, "--root", str(copy), "--reward", "sec4.1"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"episode 0: not scored: .*", text) and not re.search(r"^  0 +[\d,]+ ", text, re.M)
    assert main(["demos", "score", SOCCER, "--root", str(copy), "--reward", "table4"]) == 2
    assert "--reward: unknown reward 'table4' for soccer; choose one of: sparse, default, sec4.1" in capsys.readouterr().err
    assert main(["demos", "score", SOCCER, "--root", str(copy), "--episode", "99"]) == 2
    assert "--episode 99: the dataset holds episodes 0.." in capsys.readouterr().err


def test_rows_executed_without_being_decided_are_learnt_as_experience_not_demonstrations(tmp_path, capsys):
    # 002_'s random spells (--dart-switch) drive the arena with table rows nobody decided: off-policy data a
    # Q-network can learn from by its TD loss, but no label for the large-margin loss
    from envs.arena import DECISION_INTERVAL

    assert main(["demos", "generate", "--root", str(tmp_path), "--arena", "soccer", "--teacher", "random", "--opponent",
                 "heuristic:5", "--minutes", "0.3", "--time-limit", "10", "--player", "sw", "--dart-switch", "1",
                 "--json"]) == 0
    did = "playground/soccer/sw-v0"
    weights = parse_reward("soccer", "sec4.1")
    got = recorded_transitions([did], "soccer", tmp_path, weights, n_step=1, gamma=0.9, deltas=False, log=print)
    skip = got.sources["skipped_decisions"]
    assert 0 < skip["executed_rows"] <= skip["not_as_recorded"] and got.experience is not None
    assert got.sources["experience_transitions"] == len(got.experience[1]) == skip["executed_rows"]
    # independently, from the replay logs: the decisions whose executed controls held one row other than the decided one
    table = arena_class("soccer").actions.table
    want_obs, want_rows = [], []
    for d in load_demonstrations([did], "soccer", tmp_path):
        rnd = open_round(did, d.episode_id, tmp_path)
        for i, step in enumerate(rnd.obs_steps[:-1]):
            ran = rnd.log.controls[int(step):int(step) + DECISION_INTERVAL, rnd.log.seat]
            row = int(np.argmin(np.abs(table - ran[0]).max(axis=1)))
            decided = int(np.argmin(np.abs(table - d.actions[i]).max(axis=1)))
            if np.abs(table[row] - ran).max() <= ACTION_TOLERANCE and row != decided:
                want_obs.append(d.observations[i])
                want_rows.append(row)
    np.testing.assert_array_equal(got.experience[1], want_rows)
    np.testing.assert_array_equal(got.experience[0], np.array(want_obs, np.float32))
    # (spells of whole seconds start on a decision: here every decision is a demonstration or experience)
    assert got.size + len(want_rows) == sum(len(d) for d in load_demonstrations([did], "soccer", tmp_path))
    out = tmp_path / "q.safetensors"
    assert main(["train", "soccer", "dqn", "--demos", did, "--demos-root", str(tmp_path), "--reward", "sec4.1", "--offline",
                 "--steps", "200", "--eval-games", "2", "--no-progress", "--out", str(out), "--log-dir", str(tmp_path / "tb")]) == 0
    text = capsys.readouterr().out
    assert f"of the last two, {len(want_rows):,} whose executed controls held one table row are learnt as experience" in text
    assert read_metadata(out)["training"]["demonstrations"]["experience_transitions"] == len(want_rows)
