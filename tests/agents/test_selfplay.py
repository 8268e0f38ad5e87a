"""Self-play PPO (seed 001_…): a tiny real run, the pool sampling, Eq. 1 annealing, the ladder and Elo."""

from __future__ import annotations

import tempfile
import time
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import envs  # noqa: F401
from agents.checkpoint import load_checkpoint
from agents.evaluation import bradley_terry
from agents.gym_env import SingleSeatEnv
from agents.play import play_pair
from agents.selfplay import SelfPlayArgs, train_selfplay
from agents.selfplay_rewards import AnnealedReward, sumo_dense
from agents.selfplay_warm_start import TableDemonstrator
from agents.snapshot_elo import elo_trend
from agents.snapshot_pool import Ladder, OpponentPool, SnapshotPolicy
from agents.specs import make_policy
from envs.registry import arena_class


def _pool(**kw) -> OpponentPool:
    args = SelfPlayArgs(anchors=(), **kw)
    table = arena_class("sumo").actions.table
    pool = OpponentPool(args, table, np.random.default_rng(0))
    layers = [(np.zeros((23, len(table)), np.float32), np.zeros(len(table), np.float32))]
    for step in range(1, 21):
        pool.add(layers, step * 100)
    return pool


def test_pool_respects_latest_ratio_and_window():
    pool = _pool(play_against_latest_ratio=0.7, window=5)
    picks = Counter(pool.sample(0).spec for _ in range(4000))
    allowed = {f"snapshot@{s * 100}" for s in range(16, 21)}
    assert set(picks) == allowed  # only the last `window` snapshots
    # latest: 0.7 + 0.3 / 5; each older one: 0.3 / 5
    assert abs(picks["snapshot@2000"] / 4000 - 0.76) < 0.03
    for tag in allowed - {"snapshot@2000"}:
        assert abs(picks[tag] / 4000 - 0.06) < 0.02
    assert len(pool.history) == 4000


def test_pool_anchor_share():
    pool = _pool(play_against_latest_ratio=1.0, window=3, anchor_share=0.25)
    pool.anchors = [make_policy("heuristic:5", "sumo")]
    picks = Counter(pool.sample(0).spec for _ in range(4000))
    assert set(picks) == {"heuristic:5", "snapshot@2000"}
    assert abs(picks["heuristic:5"] / 4000 - 0.25) < 0.03


def test_ladder_climbs_only_on_the_current_rung():
    lad = Ladder(("heuristic:3", "heuristic:4", "heuristic:5"), promote_at=0.6, window=10)
    assert lad.current == "heuristic:3"
    assert not any(lad.record("heuristic:3", w) for w in [False] * 5 + [True] * 5)
    assert not any(lad.record("heuristic:5", True) for _ in range(20))  # other opponents do not count
    assert [lad.record("heuristic:3", True) for _ in range(1)] == [True]  # window now 6/10
    assert lad.current == "heuristic:4"
    for _ in range(10):
        lad.record("heuristic:4", True)
    assert lad.current == "heuristic:5"
    assert not any(lad.record("heuristic:5", True) for _ in range(30))  # top rung
    assert lad.current == "heuristic:5"


def test_annealing_goes_from_dense_to_sparse():
    env = SingleSeatEnv("sumo", opponent="heuristic:5", seat=0)
    alpha = {"v": 1.0}
    wrapped = AnnealedReward(env, sumo_dense, lambda: alpha["v"])
    index = env.arena_cls.features.index
    obs, _ = wrapped.reset(seed=3)
    dense_seen = []
    for t in range(4000):
        alpha["v"] = max(0.0, 1.0 - t / 1000)  # 1 -> 0, like the trainer's schedule
        prev = obs
        obs, r, term, trunc, info = wrapped.step(4)  # push south, toward seat 0's edge
        d = sumo_dense(prev, obs, index)
        assert r == pytest.approx(alpha["v"] * d + (1 - alpha["v"]) * info["sparse_reward"], abs=1e-6)
        dense_seen.append(d)
        if term or trunc:
            obs, _ = wrapped.reset()
    assert alpha["v"] == 0.0 and any(abs(d) > 0 for d in dense_seen)
    # alpha = 0: only the sparse outcome; a draw (stalemate) counts -1 (Eq. 2)
    env2 = AnnealedReward(SingleSeatEnv("sumo", opponent="heuristic:5", time_limit=0.5), sumo_dense, lambda: 0.0)
    env2.reset(seed=0)
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, info = env2.step(8)
        total += r
        done = term or trunc
    assert info.get("winner") is None and total == -1.0


def test_bradley_terry_ranks_the_stronger_player_higher():
    # A beats B 80%, B beats C 80%, A beats C 95%
    p = {(0, 1): 0.8, (1, 2): 0.8, (0, 2): 0.95}
    score = np.zeros((3, 3))
    played = np.zeros((3, 3))
    for (i, j), w in p.items():
        played[i, j] = played[j, i] = 100
        score[i, j], score[j, i] = 100 * w, 100 * (1 - w)
    elo = bradley_terry(score, played)
    assert elo[0] > elo[1] > elo[2]
    assert abs(np.mean(elo)) < 1e-6
    assert 150 < elo[0] - elo[1] < 350  # 80% is about 240 Elo
    assert elo_trend([("a", 0, 0.0), ("b", 1_000_000, 100.0), ("h", None, 5.0)]) == pytest.approx(100.0)


def test_the_elo_plot_draws_a_trend_only_through_enough_snapshots(tmp_path):
    from agents.snapshot_elo import MIN_TREND_SNAPSHOTS, plot_elo

    anchor = ("heuristic:5", None, 40.0)
    two = [("s0", 0, -20.0), ("s1", 127_000, 37.0), anchor]  # a 1-minute run: +445 Elo / 1M from two points
    legend = plot_elo(two, tmp_path / "two.png")
    assert not any(line.startswith("trend") for line in legend) and f"fewer than {MIN_TREND_SNAPSHOTS}" in " ".join(legend)
    many = [(f"s{i}", i * 400_000, 10.0 * i) for i in range(MIN_TREND_SNAPSHOTS)] + [anchor]
    legend = plot_elo(many, tmp_path / "many.png")
    assert "trend +25 Elo / 1M steps" in legend and "heuristic:5 (+40)" in legend
    assert (tmp_path / "two.png").stat().st_size > 0 and (tmp_path / "many.png").stat().st_size > 0


def test_table_demonstrator_plays_rows_of_the_action_table():
    demo = TableDemonstrator("heuristic:5", "sumo")
    script = demo.inner
    said = []

    class Recorded:  # what the script itself decided, beside the row it became
        def reset(self, seed=None):
            script.reset(seed)

        def act(self, o):
            said.append(script.act(o))
            return said[-1]

    demo.inner = Recorded()
    env = SingleSeatEnv("sumo", opponent="heuristic:5")
    obs, _ = env.reset(seed=1)
    demo.reset(1)
    names = arena_class("sumo").actions.names
    seen = set()
    for _ in range(300):
        i = demo.index(obs)
        c = said[-1]
        assert 0 <= i < len(names)
        # a shove-held row (shove, push_*_shove) exactly when the script holds shove
        assert names[i].endswith("shove") == (c[2] > 0.5)
        seen.add(i)
        obs, _, term, trunc, _ = env.step(i)
        if term or trunc:
            obs, _ = env.reset()
    assert len(seen) >= 3 and any(names[i].startswith("push_") and names[i].endswith("_shove") for i in seen)  # it pushes with shove held, too


def test_the_action_table_costs_heuristic5_little_as_a_defender():
    """The warm start and the learner act through the table, so it must not cripple a pilot:
    heuristic:5 played through it loses about as often to heuristic:5 as the script itself.
    (Through sumo v2's 8 directions it lost 27 of these 200 games, the script 14, v3's 6.)"""

    def losses(pilot) -> int:
        out = 0
        for seed in range(100):
            for g in play_pair("sumo", pilot, make_policy("heuristic:5", "sumo"), seed):
                out += g.winner == "B"
        return out

    script, table = losses(make_policy("heuristic:5", "sumo")), losses(TableDemonstrator("heuristic:5", "sumo"))
    assert table <= script + 7, (table, script)


def test_snapshot_greedy_is_argmax_of_logits():
    table = arena_class("sumo").actions.table
    w = np.zeros((23, len(table)), np.float32)
    b = np.zeros(len(table), np.float32)
    b[9] = 5.0
    snap = SnapshotPolicy([(w, b)], table, "s", greedy=True)
    assert np.array_equal(snap.act(np.zeros(23, np.float32)), table[9])


def test_tiny_selfplay_run_gives_a_loadable_checkpoint(tmp_path):
    out = tmp_path / "sumo_ppo.safetensors"
    args = SelfPlayArgs(
        total_steps=5000, n_envs=4, n_steps=128, batch_size=128, n_epochs=2, hidden=(16, 16),
        save_steps=1500, swap_steps=500, eval_every=2500, eval_games=2, elo_games=2,
        anchors=("random",), curriculum=("heuristic:1", "heuristic:3"), promote_window=5, out=str(out),
        warm_start="heuristic:5", warm_games=4, warm_epochs=1, finalists=2, final_games=4,
    )
    began = time.monotonic()
    summary = train_selfplay(args, progress=False)
    took = time.monotonic() - began
    assert summary["steps"] >= 5000 and out.exists()
    # the training and the checks after it (finalists, export check, Elo) are timed apart
    assert summary["check_seconds"] > 0 and summary["seconds"] + summary["check_seconds"] <= took
    # the two best evaluations were replayed on fresh seeds; the export is one of them
    assert len(summary["finalists"]) == 2 and all(f["games"] == 4 for f in summary["finalists"])
    assert summary["best_step"] in {f["step"] for f in summary["finalists"]}
    top = max(summary["finalists"], key=lambda f: f["win_rate"])["win_rate"]
    assert next(f for f in summary["finalists"] if f["step"] == summary["best_step"])["win_rate"] == top
    assert summary["warm_start"]["samples"] > 100
    assert summary["pool"].snapshots[0].step == 0  # the starting policy opens the pool
    assert out.with_suffix(".png").exists() and (tmp_path / "sumo_ppo_elo.png").exists()
    assert len(summary["pool"].snapshots) >= 3
    steps = [s for _, s, _ in summary["elo"] if s is not None]
    assert steps == sorted(steps) and len(steps) == len(summary["pool"].snapshots)
    ckpt = load_checkpoint(out, "sumo")
    assert ckpt.metadata["algorithm"] == "ppo-selfplay" and ckpt.metadata["network"]["type"] == "q_mlp"
    assert set(ckpt.metadata["evaluation"]) == {"random", "heuristic:1", "heuristic:5"}
    policy = make_policy(str(out), "sumo")
    games = play_pair("sumo", policy, make_policy("random", "sumo"), seed=0)
    assert len(games) == 2 and all(g.steps > 0 for g in games)
    # the exported checkpoint acts exactly like the greedy snapshot it came from
    best = next(s for s in summary["pool"].snapshots if s.step == summary["best_step"]) if any(
        s.step == summary["best_step"] for s in summary["pool"].snapshots
    ) else None
    if best is not None:
        obs = np.random.default_rng(0).uniform(-1, 1, (20, 23)).astype(np.float32)
        greedy = best.as_greedy()
        for o in obs:
            assert np.array_equal(policy.act(o), greedy.act(o))


def test_tensorboard_logs_use_the_charts_and_losses_layout_and_nothing_lands_in_tmp(tmp_path, monkeypatch):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where SB3's default logger makes its folders
    args = SelfPlayArgs(
        total_steps=1024, n_envs=2, n_steps=128, batch_size=128, n_epochs=1, hidden=(8,), save_steps=512,
        swap_steps=256, eval_every=512, eval_games=2, elo_games=2, anchors=("random",),
        out=str(tmp_path / "sumo.safetensors"), log_dir=str(tmp_path / "tb"),
    )
    train_selfplay(args, progress=False)
    tags, alpha = set(), []
    for events in (tmp_path / "tb").glob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
        if "charts/dense_reward_alpha" in acc.Tags()["scalars"]:
            alpha += [e.value for e in acc.Scalars("charts/dense_reward_alpha")]
    # Eq. 1's anneal is a curve: a point per rollout (4 of 256 steps here), falling from 1 to 0
    assert len(alpha) == 4 and alpha == sorted(alpha, reverse=True) and alpha[0] < 1.0, alpha
    for tag in ("losses/policy_loss", "losses/value_loss", "losses/entropy_loss", "charts/SPS",
                "charts/eval_win_rate/heuristic:5", "charts/eval_wilson_low/heuristic:5", "charts/snapshot_elo"):
        assert tag in tags, sorted(tags)
    assert not any(t.startswith("train/") and "loss" in t for t in tags)
    # and without a log_dir, no TensorBoard at all: no empty SB3-* folder per run in the temp dir
    train_selfplay(replace(args, log_dir=None, out=str(tmp_path / "b.safetensors")), progress=False)
    assert [p.name for p in scratch.iterdir() if p.name.startswith("SB3-")] == []


def test_tiny_lstm_selfplay_run_exports_an_sb3_file_the_safe_loader_plays(tmp_path):
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "sumo_lstm.safetensors"
    args = SelfPlayArgs(
        total_steps=1024, n_envs=2, n_steps=128, batch_size=128, n_epochs=1, hidden=(16,), lstm=True,
        lstm_hidden=8, save_steps=512, swap_steps=256, eval_every=512, eval_games=2, elo_games=2,
        anchors=("random",), out=str(out),
    )
    summary = train_selfplay(args, progress=False)
    zip_path = tmp_path / "sumo_lstm.zip"
    assert summary["checkpoint"] == str(zip_path) and zip_path.exists() and not out.exists()
    assert summary["pool"].snapshots[0].recurrent and len(summary["elo"]) >= 3
    meta = __import__("json").loads((tmp_path / "sumo_lstm.json").read_text())
    assert meta["algorithm"] == "recurrent-ppo-selfplay" and meta["network"]["lstm_hidden"] == 8
    policy = make_policy(f"sb3:{zip_path}", "sumo")
    # the exported file acts like the greedy snapshot it came from, LSTM state and all
    best = next(s for s in summary["pool"].snapshots if s.step == summary["best_step"]).as_greedy()
    policy.reset(0)
    best.reset(0)
    obs = np.random.default_rng(0).uniform(-1, 1, (30, 23)).astype(np.float32)
    assert [policy.index(o) for o in obs] == [int(np.argmax(best.logits(o))) for o in obs]
    games = play_pair("sumo", policy, make_policy("random", "sumo"), seed=0)
    assert all(g.steps > 0 for g in games)


def test_lstm_refuses_a_warm_start():
    with pytest.raises(ValueError, match="not available with --lstm"):
        train_selfplay(SelfPlayArgs(lstm=True, warm_start="heuristic:5"), progress=False)


def test_the_module_cli_explains_every_flag_and_parses_booleans(capsys):
    from agents.selfplay import SelfPlayArgs, _parse

    with pytest.raises(SystemExit):
        _parse(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    # each field's docstring is the flag's help, with its default
    assert "probability that a swap picks a scripted anchor instead of a snapshot (default: 0.5)" in out
    assert "discount factor (default: 0.995)" in out
    args = _parse(["--lstm", "--anchors", "heuristic:5", "random", "--hidden", "32", "32"])
    assert args.lstm is True and args.anchors == ("heuristic:5", "random") and args.hidden == (32, 32)
    assert _parse([]).lstm is False and isinstance(_parse([]), SelfPlayArgs)


def test_lr_decay_lowers_the_step_size_over_the_budget(tmp_path, monkeypatch):
    import stable_baselines3.ppo.ppo as sb3_ppo

    seen: list[float] = []
    update = sb3_ppo.PPO._update_learning_rate

    def watch(self, optimizers):  # the real update, then read what the optimizer got
        update(self, optimizers)
        seen.append(optimizers.param_groups[0]["lr"])

    monkeypatch.setattr(sb3_ppo.PPO, "_update_learning_rate", watch)
    args = SelfPlayArgs(total_steps=4096, n_envs=4, n_steps=256, batch_size=256, n_epochs=1, hidden=(16,),
                        eval_every=10**9, eval_games=2, lr_decay=True, out=str(tmp_path / "lr.safetensors"))
    train_selfplay(args, progress=False)
    assert seen == pytest.approx([3e-4 * f for f in (0.75, 0.5, 0.25, 0.05)])


def test_env_worker_processes_train_the_same_bot_as_one_process(tmp_path):
    """--workers only moves the envs to other cores: same seed, bit-identical checkpoint."""
    tensors = []
    for workers in (0, 2):
        out = tmp_path / f"w{workers}.safetensors"
        args = SelfPlayArgs(total_steps=6144, n_envs=4, n_steps=256, batch_size=256, n_epochs=1, hidden=(16,),
                            save_steps=1024, swap_steps=512, eval_every=10**9, eval_games=2, workers=workers,
                            anchor_share=0.5, out=str(out))
        train_selfplay(args, progress=False)
        tensors.append(load_checkpoint(out, "sumo").tensors)
    assert tensors[0].keys() == tensors[1].keys()
    assert all(np.array_equal(tensors[0][k], tensors[1][k]) for k in tensors[0])


def test_ctrl_c_mid_training_keeps_a_checkpoint_and_says_interrupted(tmp_path, monkeypatch):
    import agents.evaluation as evaluation

    real, calls = evaluation.evaluate_many, []

    def ctrl_c_after_two_evaluations(*a, **kw):
        calls.append(1)
        if len(calls) == 3:  # two evaluations done (two finalists to replay): Ctrl-C arrives now
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(evaluation, "evaluate_many", ctrl_c_after_two_evaluations)
    out = tmp_path / "int.safetensors"
    args = SelfPlayArgs(
        total_steps=100_000, n_envs=4, n_steps=128, batch_size=128, n_epochs=1, hidden=(16, 16),
        save_steps=1024, swap_steps=512, eval_every=1024, eval_games=2, elo_games=2, anchors=("random",),
        out=str(out), warm_start="", finalists=3,
    )
    said: list[str] = []
    summary = train_selfplay(args, progress=False, log=lambda line, **_kw: said.append(line))
    assert summary["interrupted"] and summary["steps"] < 100_000
    assert load_checkpoint(out, "sumo").metadata["training"]["steps"] == summary["steps"]
    # the stop asked for is not kept waiting: no finalists' replay, no snapshot Elo, and it says so
    assert summary["finalists"] == [] and "elo" not in summary
    assert any("no finalists' replay and no snapshot Elo" in line for line in said), said


def test_the_elo_plot_tells_anchors_of_nearly_one_rating_apart(tmp_path):
    # heuristic:5 and its middle-radius variant rate 5 Elo apart: one line would hide the other
    from agents.snapshot_elo import plot_elo

    ratings = [(f"s{i}", i * 400_000, 20.0 * i) for i in range(6)] + [
        ("heuristic:5", None, -65.0), ("heuristic:5:middle_radius=0.75-1.25", None, -70.0), ("random", None, -1172.0)]
    legend = plot_elo(ratings, tmp_path / "elo.png")
    assert legend[-3:] == ["heuristic:5 (-65)", "heuristic:5:middle_radius=0.75-1.25 (-70)", "random (-1172)"]
