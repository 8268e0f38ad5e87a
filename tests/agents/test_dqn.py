"""DQN family: tiny real training runs, the curriculum rule, replay, rewards and the train CLI."""

from __future__ import annotations

import re
import sys
import time

import numpy as np
import pytest
import torch

import envs  # noqa: F401
from agents.checkpoint import load_checkpoint
from agents.dqn import PRESETS, VARIANTS, Curriculum, QNetwork, ReplayBuffer, make_args, train
from agents.rewards import RewardError, ShapedReward, parse_reward
from agents.gym_env import SingleSeatEnv
from playground.cli import main

TINY = dict(
    total_steps=800, learning_starts=200, num_envs=2, train_frequency=2, batch_size=16, hidden=(16,),
    eval_every=10**9, eval_games=2, eval_opponents=("random",), time_limit=3.0, buffer_size=1000,
)


def test_curriculum_raises_after_threshold_and_only_on_current_level():
    c = Curriculum(("random", "heuristic:1", "heuristic:5"), threshold=0.7, window=10, mix=0.0, rng=np.random.default_rng(0))
    assert c.current == "random"
    stream = [True] * 6 + [False] * 4  # 60% < 70%: stays
    assert not any(c.record("random", w) for w in stream)
    assert c.current == "random"
    # the oldest results leave the window first: six more wins keep it at 6/10, the seventh makes 7/10
    raised = [c.record("random", True) for _ in range(7)]
    assert raised == [False] * 6 + [True] and c.current == "heuristic:1"
    assert c.raised_on == 7  # what the raise was won on, for its log line
    # games against other levels do not count
    for _ in range(20):
        assert not c.record("random", True)
    assert c.current == "heuristic:1" and len(c.recent) == 0
    for _ in range(10):
        c.record("heuristic:1", True)
    assert c.current == "heuristic:5"
    for _ in range(50):
        c.record("heuristic:5", True)
    assert c.current == "heuristic:5"  # top of the ladder


def test_curriculum_mix_replays_easier_levels():
    c = Curriculum(("random", "heuristic:1", "heuristic:5"), 0.7, 10, mix=0.3, rng=np.random.default_rng(0))
    assert {c.sample() for _ in range(50)} == {"random"}
    c.level = 2
    draws = [c.sample() for _ in range(2000)]
    share = sum(d != "heuristic:5" for d in draws) / len(draws)
    assert 0.25 < share < 0.35 and "random" in draws and "heuristic:1" in draws


def test_replay_buffer_wraps_and_samples_what_was_added():
    rb = ReplayBuffer(5, 2, np.random.default_rng(0))
    for i in range(7):
        rb.add(np.full(2, i), i % 3, float(i), np.full(2, i + 1), 0.0, 0.99)
    assert len(rb) == 5 and rb.full
    assert sorted(rb.rewards.tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    obs, act, ret, nxt, done, disc = rb.sample(64)
    assert obs.shape == (64, 2) and torch.all(nxt[:, 0] == obs[:, 0] + 1) and torch.all(ret == obs[:, 0])


@pytest.mark.parametrize("dueling", [False, True])
def test_dueling_head_is_value_plus_centred_advantage(dueling):
    net = QNetwork(4, 3, (8,), dueling)
    x = torch.randn(5, 4)
    q = net(x)
    assert q.shape == (5, 3)
    if dueling:
        h = torch.relu(net.hidden[0](x))
        a = net.advantage(h)
        torch.testing.assert_close(q.mean(dim=1), net.value(h).squeeze(1) + 0 * a.mean(dim=1))


@pytest.mark.parametrize("algo", list(VARIANTS))
def test_variants_train_a_few_updates_and_save(tmp_path, algo):
    out = tmp_path / f"{algo}.safetensors"
    args = make_args(algo, out=str(out), log_dir=str(tmp_path / "tb"), tau=0.05 if algo == "dqn" else 1.0,
                     target_network_frequency=100, **TINY)
    result = train(args, progress=False, log=lambda *_: None)
    assert result.steps >= 800 and out.exists() and out.with_suffix(".curve.csv").exists()
    ckpt = load_checkpoint(out, "tank")
    assert ckpt.metadata["algorithm"] == algo
    assert ckpt.metadata["network"]["dueling"] == VARIANTS[algo]["dueling"]
    assert ckpt.metadata["evaluation"]["random"]["games"] == 2
    torch.manual_seed(args.seed)
    fresh = QNetwork(25, 8, args.hidden, args.dueling, args.deltas).numpy_tensors()
    assert any(not np.allclose(fresh[k], ckpt.tensors[k]) for k in fresh), "no gradient step changed the weights"


def test_interrupt_keeps_the_best_checkpoint(tmp_path):
    out = tmp_path / "int.safetensors"
    args = make_args("dueling-dqn", out=str(out), log_dir=str(tmp_path / "tb"), **{**TINY, "eval_every": 400, "total_steps": 100_000})

    def log(msg):
        if msg.startswith("[eval"):
            raise KeyboardInterrupt  # as if Ctrl-C arrived right after the first evaluation

    result = train(args, progress=False, log=log)
    assert result.interrupted and result.steps < 100_000
    assert load_checkpoint(out, "tank").metadata["training"]["steps"] == result.best_step


def test_an_interrupt_before_any_evaluation_saves_the_net_unevaluated_at_once(tmp_path, monkeypatch):
    """No best checkpoint yet: the net is kept as it is, with no final evaluation to sit
    through (a second, impatient Ctrl-C used to lose the run)."""
    import agents.dqn as dqn

    out = tmp_path / "early.safetensors"
    args = make_args("dueling-dqn", out=str(out), log_dir=str(tmp_path / "tb"), **{**TINY, "eval_every": 10**6, "total_steps": 100_000})
    real_schedule, steps, evaluations = dqn.linear_schedule, [], []

    def ctrl_c_after_300_steps(*a):  # called once per step of the loop: Ctrl-C arrives mid-training
        steps.append(1)
        if len(steps) > 300:
            raise KeyboardInterrupt
        return real_schedule(*a)

    monkeypatch.setattr(dqn, "linear_schedule", ctrl_c_after_300_steps)
    real_eval = dqn.evaluate_many
    monkeypatch.setattr(dqn, "evaluate_many", lambda *a, **kw: evaluations.append(1) or real_eval(*a, **kw))
    lines = []
    result = train(args, progress=False, log=lines.append)
    assert result.interrupted and result.unevaluated and not result.best_results and not evaluations, lines
    meta = load_checkpoint(out, "tank").metadata
    assert meta["training"]["unevaluated"] and meta["training"]["steps"] == result.steps == 600 and meta["evaluation"] == {}
    assert any("saving the net as it is, unevaluated" in m for m in lines)


def test_presets_and_variants_resolve():
    for preset in PRESETS:
        for algo in VARIANTS:
            a = make_args(algo, preset, arena="soccer" if preset == "seed-002" else "tank")  # (its reward set's arena)
            assert (a.double, a.dueling) == (VARIANTS[algo]["double"], VARIANTS[algo]["dueling"])
    t8 = make_args("dueling-dqn", "seed-table8")
    assert t8.hidden == (24, 24) and t8.learning_rate == 5e-3 and t8.exploration_steps == 10_000 and t8.curriculum
    t3 = make_args("dueling-dqn", "seed-table3")
    assert t3.hidden == (256,) and t3.optimizer == "rmsprop" and t3.tau == 0.01 and t3.loss == "mse"
    with pytest.raises(ValueError, match="unknown preset"):
        make_args("dqn", "nope")


def test_shaped_reward_keeps_the_sparse_outcome():
    env = ShapedReward(SingleSeatEnv("tank", opponent="heuristic:5", time_limit=20.0), parse_reward("tank", "default"))
    env.reset(seed=0)
    seen, sparse_total, done = set(), 0.0, False
    while not done:
        _, r, term, trunc, info = env.step(7)  # idle: the heuristic shoots us
        seen |= set(info["reward_terms"])
        sparse_total += info["sparse_reward"]
        done = term or trunc
    assert sparse_total == -1.0 and {"got_hit", "lose", "aim_gain", "danger"} <= seen
    assert parse_reward("tank", "default:aim=0.5")["aim"] == 0.5
    for bad in ("nope", "default:aim", "default:zap=1", "default:aim=x"):
        with pytest.raises(RewardError):
            parse_reward("tank", bad)


def test_cli_bad_arguments_are_one_line_errors(tmp_path, capsys):
    cases = [
        (["train", "tank", "ppo3"], "unknown ALGO"),
        (["train", "shooter", "distil"], "did you mean 'distill'?"),
        (["train", "shooter", "markov"], "is built by `playground train shooter distill`"),
        (["train", "tank", "dqn", "--preset", "x"], "unknown --preset"),
        (["train", "tank", "dqn", "--preset", "seed_table8"], "did you mean 'seed-table8'?"),
        (["train", "tank", "dqn", "--out", str(tmp_path / "a.pt")], "must end in .safetensors"),
        (["train", "tank", "dqn", "--reward", "zap"], "unknown reward"),
        (["train", "tank", "dqn", "--demos", "playground/tank/nobody-v0"], "no such dataset"),
        (["train", "tank", "dqn", "--demos", "heuristic:9"], "is a demonstrator that plays ('strafe' on tank, or a policy spec"),
        (["train", "soccer", "dqn", "--preset", "seed-table8"], "preset's reward table10 is tank's; for soccer give --reward"),
        (["train", "tank", "dqn", "--opponent", "heuristic:9"], "heuristic"),
        (["train", "tank", "dqn", "--steps", "0"], "--steps must be"),
        (["train", "tank", "dqn", "--minutes", "-1"], "--minutes must be"),
        (["train", "tank", "dqn", "--out", str(tmp_path / "a_file" / "q.safetensors")],
         f"--out: {tmp_path / 'a_file'} is a file, not a folder; give a path in a folder"),
        (["train", "tank", "dqn", "--no-curriculum", "--curriculum-threshold", "0.5"],
         "--curriculum-threshold shapes the curriculum, which --no-curriculum turns off"),
        (["train", "tank", "dqn", "--opponent", "random", "--curriculum-window", "20", "--curriculum-mix", "0.1"],
         "--curriculum-window and --curriculum-mix shape the curriculum, which --opponent without --curriculum turns off"),
    ]
    (tmp_path / "a_file").write_text("not a folder")
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and err.count("\n") == 1, err


def test_cli_default_out_is_the_models_folder_the_ui_lists(tmp_path, capsys, monkeypatch):
    from playground.opponents import opponent_specs

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert main(["train", "tank", "dqn", "--steps", "1000", "--eval-games", "2", "--no-progress"]) == 0
    [out] = (tmp_path / "data" / "arena-playground" / "models").glob("tank_dqn_*.safetensors")
    # named for the run's time: not the shipped bot's tank_dqn.safetensors, which the list also holds
    assert re.fullmatch(r"tank_dqn_\d{8}-\d{6}_seed1\.safetensors", out.name) and str(out) in opponent_specs("tank")
    assert f"pick {out.name} in the Opponent list" in capsys.readouterr().out
    monkeypatch.chdir(tmp_path)
    assert main(["train", "tank", "dqn", "--steps", "1000", "--eval-games", "2", "--no-progress",
                 "--out", str(tmp_path / "elsewhere.safetensors")]) == 0
    assert "playground serve --opponent " in capsys.readouterr().out  # how to play a bot kept elsewhere


def test_cli_replays_the_picked_checkpoint_on_fresh_seeds(tmp_path, capsys):
    # the best of several evaluations is picked on their games; the summary and the metadata add
    # the same file on seeds no evaluation played
    from agents.dqn import FRESH_SEED_BASE
    from agents.evaluation import evaluate_many
    from agents.checkpoint import load_policy

    out = tmp_path / "q.safetensors"
    assert main(["train", "tank", "dqn", "--steps", "1500", "--eval-every", "500", "--eval-games", "4", "--no-progress",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb")]) == 0
    text = capsys.readouterr().out
    meta = load_checkpoint(out, "tank").metadata
    fresh = meta["fresh_check"]
    evaluations = text.count("[eval @")
    assert fresh["seed"] == FRESH_SEED_BASE and f"picked as the best of {evaluations} evaluations" in text
    assert evaluations >= 2
    opponents = tuple(k for k in fresh if k != "seed")
    assert set(opponents) == {"random", "heuristic:1", "heuristic:5"}  # (the metadata sorts its keys)
    again = evaluate_many("tank", load_policy(out, "tank"), opponents, 4, FRESH_SEED_BASE)
    for opp, r in again.items():
        assert (fresh[opp]["wins"], fresh[opp]["losses"]) == (r.wins, r.losses)
        assert f"    vs {opp:<12} won {100 * r.win_rate:5.1f}%" in text.split("on fresh seeds")[1]
    assert main(["train", "tank", "dqn", "--steps", "300", "--eval-games", "2", "--no-progress", "--out", str(out),
                 "--force", "--log-dir", str(tmp_path / "tb")]) == 0
    assert "fresh seeds" not in capsys.readouterr().out  # one evaluation picked nothing
    assert "fresh_check" not in load_checkpoint(out, "tank").metadata


def test_cli_names_the_flags_that_override_a_preset(tmp_path, capsys):
    out = tmp_path / "q.safetensors"
    assert main(["train", "tank", "dueling-dqn", "--preset", "seed-table8", "--reward", "table9", "--hidden", "64",
                 "--gamma", "0.9", "--steps", "10", "--eval-games", "3", "--no-progress", "--out", str(out),
                 "--log-dir", str(tmp_path / "tb")]) == 0
    text = capsys.readouterr().out
    assert ("flags that override the seed-table8 preset: --reward table9 (the preset's: table10), --gamma 0.9 "
            "(the preset's: 0.99), --hidden 64 (the preset's: 24,24), --eval-games 3 (the preset's: 10)") in text
    assert "evaluated on 4 games against each of random, heuristic:1 (3 rounded up to pairs)" in text
    assert "dueling-dqn overrides" not in text  # the preset's own variant
    # a flag given at the preset's own value changes nothing, and says nothing
    assert main(["train", "tank", "dueling-dqn", "--preset", "seed-table8", "--reward", "table10", "--steps", "10",
                 "--no-progress", "--out", str(out), "--force", "--log-dir", str(tmp_path / "tb")]) == 0
    said = capsys.readouterr()
    assert "flags that override" not in said.out
    # the second run into the same --log-dir: TensorBoard would draw both as one run
    assert f"--log-dir {tmp_path / 'tb'} already holds a TensorBoard run" in said.err


def test_a_preset_whose_reward_is_another_arenas_still_names_its_overrides(tmp_path, capsys):
    # seed-table3's reward is tank's: on sumo --reward is required, and the banner must not trip on it
    assert main(["train", "sumo", "dqn", "--preset", "seed-table3", "--reward", "eq1", "--gamma", "0.9", "--steps", "10",
                 "--no-progress", "--out", str(tmp_path / "q.safetensors"), "--log-dir", str(tmp_path / "tb")]) == 0
    assert "flags that override the seed-table3 preset: --gamma 0.9 (the preset's: 0.99)" in capsys.readouterr().out


def test_a_learning_curve_of_one_perfect_evaluation_plots(tmp_path):
    # wilson()'s upper end for 60 of 60 is 1 - 1e-16: the single point's error bar must not go negative
    from agents.evaluation import EvalResult, plot_learning_curve

    row = {"step": 100, "results": {"random": EvalResult("random", 60, 60, 0, 0).as_dict(),
                                    "heuristic:5": EvalResult("heuristic:5", 22, 0, 22, 0).as_dict()}}
    plot_learning_curve([row], tmp_path / "one.png")
    assert (tmp_path / "one.png").stat().st_size > 1000


def test_a_learning_curve_draws_the_score_beside_the_win_rate_when_games_were_drawn(tmp_path):
    # sumo's bot won 8% of heuristic:5's games and drew the rest: its curve looked like a bot that loses
    from agents.evaluation import EvalResult, plot_learning_curve

    drawn = [{"step": s, "results": {"heuristic:5": EvalResult("heuristic:5", 20, w, 0, 20 - w).as_dict()}}  # (games, W, L, D)
             for s, w in ((100, 1), (200, 2))]
    assert "score % (draws half), dotted" in plot_learning_curve(drawn, tmp_path / "drawn.png")
    decided = [{"step": s, "results": {"random": EvalResult("random", 20, w, 20 - w, 0).as_dict()}}
               for s, w in ((100, 5), (200, 9))]
    assert plot_learning_curve(decided, tmp_path / "decided.png") == ["random"]  # win rate is the score there


def test_cli_a_clock_budget_names_the_steps_it_bought(tmp_path, capsys):
    # --minutes buys fewer steps on a slower machine; the summary names the --steps that repeat the budget
    out = tmp_path / "q.safetensors"
    assert main(["train", "tank", "dqn", "--minutes", "0.05", "--eval-games", "2", "--no-progress", "--out", str(out),
                 "--log-dir", str(tmp_path / "tb")]) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    training = load_checkpoint(out, "tank").metadata["training"]
    steps = training["steps"]
    assert f"the 0.05-minute clock stopped it at {steps:,} steps" in text and f"--steps {steps} instead" in text
    assert training["args"]["total_steps"] is None and training["args"]["minutes"] == 0.05  # no made-up step budget
    assert main(["train", "tank", "dqn", "--steps", "300", "--eval-games", "2", "--no-progress", "--out", str(out),
                 "--force", "--log-dir", str(tmp_path / "tb")]) == 0
    assert "clock stopped it" not in capsys.readouterr().out  # a step budget needs no such line
    assert load_checkpoint(out, "tank").metadata["training"]["args"]["total_steps"] == 300


def test_cli_the_progress_bar_is_drawn_on_a_terminal_only(tmp_path, capsys, monkeypatch):
    # into a log or a pipe its redraws would pile up as text: the lines say the progress there
    argv = ["train", "tank", "dqn", "--steps", "300", "--eval-games", "2", "--out", str(tmp_path / "q.safetensors"),
            "--force", "--log-dir", str(tmp_path / "tb")]
    assert main(argv) == 0
    piped = capsys.readouterr()
    assert "step/s" not in piped.err and "best checkpoint" in piped.out
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # (capsys's stderr) a terminal
    assert main(argv) == 0
    assert "304/304" in capsys.readouterr().err  # the whole steps of its 8 envs: the bar ends full


@pytest.mark.parametrize("steps", ["1", "50"])
def test_cli_a_budget_too_small_to_fill_the_buffer_still_ends_with_a_checkpoint(tmp_path, capsys, steps):
    # n-step windows and the demonstrations' first transitions need a few decisions: before
    # them there is nothing to learn from, which must not be an internal error
    out = tmp_path / "q.safetensors"
    assert main(["train", "tank", "dqn", "--steps", steps, "--eval-games", "2", "--no-progress", "--out", str(out),
                 "--log-dir", str(tmp_path / "tb")]) == 0, capsys.readouterr().err
    assert load_checkpoint(out, "tank").metadata["algorithm"] == "dqn"


def test_cli_tiny_training_run_plays_a_match(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # runs/ goes here
    out = tmp_path / "tiny.safetensors"
    code = main(["train", "tank", "dqn", "--steps", "2000", "--out", str(out), "--eval-games", "4",
                 "--eval-every", "1000", "--no-progress", "--seed", "3"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert out.exists() and out.with_suffix(".png").stat().st_size > 1000
    assert "best checkpoint" in text and "heuristic:5" in text
    assert list((tmp_path / "runs" / "tiny").glob("events.out.tfevents.*"))  # named as its checkpoint
    assert "TensorBoard: tensorboard --logdir runs (this run: runs/tiny)" in text
    assert load_checkpoint(out, "tank").metadata["training"]["args"]["log_dir"] == "runs/tiny"
    assert main(["match", "--arena", "tank", "--p0", str(out), "--p1", "random", "--games", "2", "--time-limit", "5"]) == 0
    assert main(["match", "--arena", "tank", "--p0", f"dqn:{out}", "--p1", "heuristic:1", "--games", "2", "--time-limit", "5"]) == 0


def test_a_budget_below_the_warm_up_still_learns_and_says_how(tmp_path):
    """Default learning_starts (5,000) and demo_steps (40,000) would leave a 3,000-step run
    untrained; the phases shrink to fit, and the log line says so."""
    out = tmp_path / "small.safetensors"
    seen = []
    args = make_args("dueling-dqn", out=str(out), log_dir=str(tmp_path / "tb"), demos="strafe",
                     **{**TINY, "total_steps": 3000, "learning_starts": 5000, "eval_every": 10**9})
    assert args.demo_steps == 40_000
    train(args, progress=False, log=seen.append)
    assert "a 3,000-step budget: demonstrations: 750 decisions (not 40,000), learning starts after 600 steps (not 5,000)" in seen
    assert any(m.startswith("[demos @ 750 steps]") for m in seen), seen
    torch.manual_seed(args.seed)
    fresh = QNetwork(25, 8, args.hidden, args.dueling, args.deltas).numpy_tensors()
    ckpt = load_checkpoint(out, "tank")
    assert any(not np.allclose(fresh[k], ckpt.tensors[k]) for k in fresh), "no gradient step changed the weights"


def test_strafe_demonstrator_beats_heuristic5_and_speaks_the_table():
    from agents.dqn import TankStrafePilot
    from agents.play import play_pair
    from agents.specs import make_policy
    from envs.tank import TankArena

    pilot = TankStrafePilot(TankArena)
    rows = {tuple(r) for r in TankArena.actions.table}
    pilot.reset()
    obs = np.zeros(len(TankArena.features), np.float32)
    assert all(tuple(pilot.act(obs)) in rows for _ in range(4))
    wins = sum(r.winner == "A" for s in range(5) for r in play_pair("tank", pilot, make_policy("heuristic:5", "tank"), 100 + s))
    assert wins >= 7, f"the strafe pilot won only {wins}/10 against heuristic:5"


def test_demonstration_start_fills_its_own_buffer_and_evaluates(tmp_path):
    out = tmp_path / "demo.safetensors"
    seen = []
    args = make_args("dueling-dqn", out=str(out), log_dir=str(tmp_path / "tb"), demos="strafe", demo_steps=400,
                     demo_pretrain=50, **{**TINY, "total_steps": 1000})
    result = train(args, progress=False, log=seen.append)
    assert any(re.match(r"\[demos @ 400 steps\] \d+ demonstrated transitions from strafe", m) for m in seen), seen
    assert result.history[0]["step"] == 400  # evaluated right after pretraining on the demonstrations
    assert load_checkpoint(out, "tank").metadata["training"]["args"]["demos"] == "strafe"


def test_sumo_eq1_dense_terms_anneal_and_soccer_action_terms():
    from agents.rewards import StepContext, soccer_forwards, soccer_save_boost, soccer_straight

    env = ShapedReward(SingleSeatEnv("sumo", opponent="random", time_limit=2.0), parse_reward("sumo", "eq1"), anneal_steps=20)
    env.reset(seed=1)
    dense_early = dense_late = 0.0
    for t in range(60):
        _, r, term, trunc, info = env.step(8)  # idle
        if term or trunc:
            assert info["sparse_reward"] in (-1.0, 0.0, 1.0)
            break
        if t < 5:
            dense_early += abs(r)
        elif t >= 20:
            dense_late += abs(r)
    assert env.alpha == 0.0 and dense_early > 0.0 and dense_late == 0.0
    from envs.registry import arena_class

    soccer = arena_class("soccer")
    row = soccer.actions.table[soccer.actions.names.index("fwd_straight_boost")]
    ctx = StepContext(0, np.zeros(1), np.zeros(1), [], False, None, {}, 0.0, arena=soccer, action="fwd_straight_boost",
                      controls=row)
    assert (soccer_forwards(ctx), soccer_straight(ctx), soccer_save_boost(ctx)) == (1.0, 1.0, 0.0)


def test_gamma_and_hidden_reach_the_dqn_from_the_command_line(tmp_path):
    out = tmp_path / "g.safetensors"
    assert main(["train", "soccer", "dqn", "--reward", "sec4.1", "--gamma", "0.7", "--hidden", "32,8", "--steps", "300",
                 "--out", str(out), "--eval-games", "2", "--no-progress", "--log-dir", str(tmp_path / "tb")]) == 0
    meta = load_checkpoint(out, "soccer").metadata
    assert meta["network"]["hidden"] == [32, 8] and meta["training"]["args"]["gamma"] == 0.7


@pytest.mark.parametrize("preset, algo, arena", [("seed-table3", "dqn", "tank"), ("seed-table8", "dueling-dqn", "tank"),
                                                 ("seed-table3", "dqn", "tank-stationary")])
def test_seed_presets_run_through_the_cli(tmp_path, preset, algo, arena, capsys):
    out = tmp_path / f"{preset}.safetensors"
    assert main(["train", arena, algo, "--preset", preset, "--steps", "600", "--out", str(out),
                 "--eval-games", "2", "--no-progress", "--log-dir", str(tmp_path / "tb")]) == 0
    banner = capsys.readouterr().out
    meta = load_checkpoint(out, arena).metadata
    # Table 3 was Experiment 1's, on stationary tanks: trained elsewhere, the banner says where its arena is
    note = ("  note: Table 3 was seed 003_'s Experiment 1, stationary tanks that only aim and fire: that arena is "
            "tank-stationary (playground train tank-stationary dqn --preset seed-table3); this run trains on tank\n")
    assert (note in banner) == (preset == "seed-table3" and arena == "tank")
    assert "note:" not in banner or preset == "seed-table3"
    assert meta["network"]["hidden"] == ([256] if preset == "seed-table3" else [24, 24])
    assert meta["training"]["args"]["reward"] == ("table4" if preset == "seed-table3" else "table10")
    # the preset and the command line are in the checkpoint, as an imitation run's command is
    assert meta["training"]["preset"] == preset and meta["training"]["args"]["preset"] == preset
    command = meta["training"]["command"]
    assert (command["algo"], command["preset"], command["steps"], command["out"]) == (algo, preset, 600, str(out))
    # the banner: the budget that runs beside the paper's, the paper's evaluation, and ALGO overriding the preset
    paper = "10,000,000" if preset == "seed-table3" else "5,000,000"
    assert f"600 steps (the paper's budget: {paper})" in banner
    assert "evaluated on 2 games against each of random, heuristic:1\n" in banner
    assert set(meta["evaluation"]) >= {"random", "heuristic:1"} and "heuristic:5" not in meta["evaluation"]
    if algo == "dqn":
        assert ("dqn overrides the seed-table3 preset: double DQN off (the preset's: on), "
                "dueling head off (the preset's: on)") in banner
        assert not meta["network"]["dueling"] and not meta["training"]["args"]["double"]
    else:
        assert "overrides" not in banner
        assert "curriculum random > heuristic:1" in banner


def test_seed_presets_record_the_papers_budget_opponent_and_evaluation():
    """Table 3 / 8's budgets are recorded, not run; Table 3 trains against random (on tank-stationary,
    Experiment 1's arena, a rival that stands still), Table 8 climbs the curriculum; both are measured
    as section 4.3 was."""
    from agents.dqn import Args
    from agents.heuristics.base import RULE_PERIOD
    from agents.selfplay import SelfPlayArgs
    from playground.commands.train import DQN_DEFAULT_STEPS, PPO_DEFAULT_STEPS

    assert RULE_PERIOD[1] == 100  # heuristic:1 plays its rules once every 100 decisions: the paper's evaluation bot
    t3, t8 = make_args("dueling-dqn", "seed-table3"), make_args("dueling-dqn", "seed-table8")
    assert (t3.paper_steps, t8.paper_steps) == (10_000_000, 5_000_000)
    assert t3.total_steps == t8.total_steps == Args.total_steps == DQN_DEFAULT_STEPS  # what --steps' help says
    assert SelfPlayArgs.total_steps == PPO_DEFAULT_STEPS
    assert (t3.curriculum, t3.opponent) == (False, "random") and t8.curriculum and t8.curriculum_levels[0] == "random"
    for a in (t3, t8):
        assert a.eval_opponents == ("random", "heuristic:1") and a.eval_games == 10
    assert make_args("dqn", "seed-table3", opponent="heuristic:3").opponent == "heuristic:3"
    assert make_args("dqn").paper_steps is None and make_args("dqn").preset == "default"
    assert make_args("dqn", "seed-table8").preset == "seed-table8"
    # Table 3's home is Experiment 1's arena, whose reward (Table 4) is the tank family's
    assert make_args("dqn", "seed-table3", arena="tank-stationary").reward == "table4"
    from agents.dqn import preset_arena_note

    assert preset_arena_note("seed-table3", "tank-stationary") is None and preset_arena_note("default", "tank") is None
    assert "that arena is tank (playground train tank dqn --preset seed-table8)" in preset_arena_note(
        "seed-table8", "tank-stationary", "dqn")


def test_tensorboard_has_the_opponent_level_from_the_start_and_each_reward_terms_episode_sum(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    args = make_args("dqn", out=str(tmp_path / "tb.safetensors"), log_dir=str(tmp_path / "tb"), reward="table10",
                     curriculum=True, **{**TINY, "eval_every": 400})
    train(args, progress=False, log=lambda *_: None)
    acc = EventAccumulator(str(tmp_path / "tb"))
    acc.Reload()
    scalars = {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}
    # no level was raised in 800 steps, yet the series is there: at the start and at each evaluation
    assert scalars["charts/opponent_level"] == [(0, 0.0), (400, 0.0), (800, 0.0)]
    assert [step for step, _ in scalars["charts/eval_mean_win_rate"]] == [400, 800]  # the pick, named for what it is
    terms = [t for t in scalars if t.startswith("rewards/")]
    assert set(terms) == {f"rewards/{k}" for k in parse_reward("tank", "table10")}
    returns = scalars["charts/episodic_return"]
    assert all(len(scalars[t]) == len(returns) for t in terms) and returns
    for k, (step, total) in enumerate(returns):  # the terms' sums add up to the episode's return
        assert sum(scalars[t][k][1] for t in terms) == pytest.approx(total, rel=1e-4, abs=1e-2)


def test_cli_ctrl_c_exits_130_with_the_best_checkpoint_kept(tmp_path, capsys, monkeypatch):
    import agents.dqn as dqn

    real, calls = dqn.evaluate_many, []

    def ctrl_c_at_the_second_evaluation(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(dqn, "evaluate_many", ctrl_c_at_the_second_evaluation)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "int.safetensors"
    code = main(["train", "tank", "dqn", "--steps", "100000", "--out", str(out), "--eval-games", "2",
                 "--eval-every", "1000", "--no-progress"])
    text = capsys.readouterr().out
    assert code == 130, text  # a script can tell it from a finished run
    assert "interrupted: " in text and "best checkpoint" in text and out.exists()


def test_curriculum_settings_reach_the_trainer_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "c.safetensors"
    assert main(["train", "tank", "dqn", "--steps", "300", "--curriculum-threshold", "0.55", "--curriculum-window", "20",
                 "--curriculum-mix", "0", "--out", str(out), "--eval-games", "2", "--no-progress",
                 "--log-dir", str(tmp_path / "tb")]) == 0
    args = load_checkpoint(out, "tank").metadata["training"]["args"]
    assert (args["curriculum_threshold"], args["curriculum_window"], args["curriculum_mix"]) == (0.55, 20, 0.0)
    capsys.readouterr()
    assert main(["train", "tank", "dqn", "--curriculum-mix", "1.5", "--out", str(tmp_path / "d.safetensors")]) == 2
    assert "--curriculum-mix is a share from 0 to 1, got 1.5" in capsys.readouterr().err
    assert main(["train", "tank", "bc", "--curriculum-window", "5", "--out", str(tmp_path / "e.safetensors")]) == 2
    assert "--curriculum-window" in capsys.readouterr().err
    assert main(["train", "tank", "dqn", "--curriculum", "--no-curriculum", "--out", str(tmp_path / "f.safetensors")]) == 2
    assert "contradict" in capsys.readouterr().err
    flat = tmp_path / "flat.safetensors"
    assert main(["train", "tank", "dqn", "--steps", "300", "--no-curriculum", "--out", str(flat), "--eval-games", "2",
                 "--no-progress", "--log-dir", str(tmp_path / "tb2")]) == 0
    assert "opponent heuristic:5" in capsys.readouterr().out
    assert load_checkpoint(flat, "tank").metadata["training"]["args"]["curriculum"] is False


def test_the_training_time_leaves_out_the_fresh_check_after_it(tmp_path):
    # a --minutes clock bounds the training; "finished in" says that time, and the check apart
    from playground.commands.train import took_line

    args = make_args("dqn", out=str(tmp_path / "q.safetensors"), log_dir=str(tmp_path / "tb"),
                     **{**TINY, "eval_every": 300, "eval_games": 4})
    began = time.time()
    result = train(args, progress=False, log=lambda *_: None)
    took = time.time() - began
    assert len(result.history) > 1 and result.fresh_results  # several evaluations, so a fresh check ran
    assert result.check_seconds > 0 and result.seconds + result.check_seconds <= took
    assert took_line(75, 0.4) == "1.2 min" and took_line(30, 90) == "30 s (then 1.5 min checking the kept checkpoint)"


def test_curriculum_raises_are_kept_and_marked_on_the_learning_curve(tmp_path):
    # threshold 0 over a window of 1: every finished game against the current level raises it
    from agents.evaluation import plot_learning_curve

    out = tmp_path / "cur.safetensors"
    args = make_args("dqn", out=str(out), log_dir=str(tmp_path / "tb"), curriculum=True, curriculum_threshold=0.0,
                     curriculum_window=1, curriculum_mix=0.0, curriculum_levels=("random", "heuristic:1", "heuristic:2"),
                     **{**TINY, "eval_every": 400})
    result = train(args, progress=False, log=lambda *_: None)
    assert [level for _, level in result.curriculum_raises] == ["heuristic:1", "heuristic:2"]
    steps = [step for step, _ in result.curriculum_raises]
    assert 0 < steps[0] < steps[1] <= result.steps
    assert load_checkpoint(out, "tank").metadata["training"]["curriculum_raises"] == [list(r) for r in result.curriculum_raises]
    texts = plot_learning_curve(result.history, tmp_path / "cur.png", marks=result.curriculum_raises)
    assert texts[-3:] == ["training opponent raised", "→ heuristic:1", "→ heuristic:2"]
    assert "training opponent raised" not in plot_learning_curve(result.history, tmp_path / "plain.png")


def test_a_short_run_of_a_seed_preset_finishes_its_exploration(tmp_path):
    # Table 8 anneals ε over 10,000 steps: a 2,000-step check of the preset would explore to its end
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, seen = tmp_path / "t8.safetensors", []
    args = make_args("dueling-dqn", "seed-table8", out=str(out), log_dir=str(tmp_path / "tb"), total_steps=2000,
                     num_envs=2, eval_every=10**9, eval_games=2, eval_opponents=("random",), time_limit=3.0)
    assert args.exploration_steps == 10_000
    train(args, progress=False, log=seen.append)
    assert any("ε anneals over 1,000 steps (not 10,000)" in m for m in seen), seen
    assert load_checkpoint(out, "tank").metadata["training"]["args"]["exploration_steps"] == 1000
    acc = EventAccumulator(str(tmp_path / "tb"))
    acc.Reload()
    assert acc.Scalars("charts/epsilon")[-1].value == pytest.approx(args.end_e)  # explored down to the preset's end


def test_two_runs_cannot_write_one_checkpoint_and_default_names_stay_apart(tmp_path, capsys, monkeypatch):
    """Two runs started in one second (a shell loop over seeds) wrote one file: the second seed's bot won."""
    import subprocess
    import sys

    from playground.commands.train import _free_default_out
    from playground.output_paths import CLAIM_SUFFIX

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])  # a run still going
    try:
        out = tmp_path / "bot.safetensors"
        mark = out.with_name(out.name + CLAIM_SUFFIX)
        mark.write_text(str(other.pid))
        argv = ["train", "tank", "dqn", "--steps", "1000", "--eval-games", "2", "--no-progress", "--out", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"is being written by another training run (pid {other.pid})" in err and not out.exists(), err
        # the same name by default, taken by that run: this one gets the next
        first = _free_default_out("tank", "dqn", 3)
        first_mark = first.with_name(first.name + CLAIM_SUFFIX)
        first_mark.write_text(str(other.pid))
        second = _free_default_out("tank", "dqn", 3)
        assert "_seed3" in first.name and second != first, (first, second)
        second.with_name(second.name + CLAIM_SUFFIX).unlink()
    finally:
        other.kill()
        other.wait()
    # a mark its run left behind when it died is taken over, and gone when this run ends
    assert main(argv) == 0 and out.exists() and not mark.exists()


def test_a_checkpoint_for_the_models_folder_may_not_take_a_shipped_bots_name(tmp_path, capsys, monkeypatch):
    # a bare `tank_dqn.safetensors` plays the shipped bot, so a file of that name in the models folder never played
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    models = tmp_path / "data" / "arena-playground" / "models"
    argv = ["train", "tank", "dqn", "--steps", "1000", "--eval-games", "2", "--no-progress"]
    assert main([*argv, "--out", str(models / "tank_dqn.safetensors")]) == 2
    err = capsys.readouterr().err
    assert "tank_dqn.safetensors is a shipped bot's name too" in err and "give it another name" in err, err
    assert not (models / "tank_dqn.safetensors").exists()
    assert main([*argv, "--out", str(tmp_path / "tank_dqn.safetensors")]) == 0  # elsewhere the path names it
