"""`playground train sumo ppo` end to end at a tiny budget: a loadable, playable checkpoint."""

from __future__ import annotations

from dataclasses import asdict

from agents.checkpoint import recorded_args
from agents.play import play_pair
from agents.selfplay import recipe_args
from agents.specs import make_policy
from playground.cli import main


def test_tiny_selfplay_run_gives_a_playable_checkpoint(tmp_path, capsys):
    out = tmp_path / "sumo_ppo.safetensors"
    # --finalists 1: the recipe's replay of 4 finalists x 200 games (20 s here) is tested in test_selfplay, smaller
    assert main(["train", "sumo", "ppo", "--steps", "4096", "--eval-every", "2048", "--eval-games", "2", "--finalists", "1",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    assert out.exists() and "self-play PPO on sumo" in capsys.readouterr().out
    bot = make_policy(str(out), "sumo")
    results = play_pair("sumo", bot, make_policy("random", "sumo"), 0)
    assert len(results) == 2 and all(r.steps > 0 for r in results)


def test_the_seed_001_preset_plays_only_past_snapshots_and_plots_their_elo(tmp_path, capsys):
    out = tmp_path / "s001.safetensors"
    assert main(["train", "sumo", "ppo", "--preset", "seed-001", "--steps", "2048", "--eval-every", "2048",
                 "--eval-games", "2", "--out", str(out), "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "anchors heuristic:5 (share 0)" in printed  # (the anchor plays only until the first snapshot exists)
    assert f"snapshot Elo: {tmp_path / 's001_elo.png'}" in printed and (tmp_path / "s001_elo.png").stat().st_size > 0
    assert main(["train", "sumo", "ppo", "--anchor-share", "1.5", "--steps", "10", "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "--anchor-share is a share from 0 to 1, got 1.5" in capsys.readouterr().err
    assert main(["train", "tank", "dqn", "--anchor-share", "0.5", "--steps", "10", "--out", str(tmp_path / "y.safetensors")]) == 2
    assert "--anchor-share" in capsys.readouterr().err


def test_ppo_trains_the_other_arenas_on_the_sparse_outcome(tmp_path, capsys):
    """The dense terms are sumo's; tank (like soccer and shooter) trains on win/loss alone."""
    out = tmp_path / "tank_ppo.safetensors"
    assert main(["train", "tank", "ppo", "--steps", "2000", "--eval-every", "1000", "--eval-games", "2",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "sparse reward only" in printed
    # PPO learns in whole rollouts: 2,000 asked-for steps run as the next whole number of them
    targs = recipe_args("tank")
    rollout = targs.n_envs * targs.n_steps
    assert f"finished: {-(-2000 // rollout) * rollout:,} steps" in printed
    bot = make_policy(str(out), "tank")
    assert all(r.steps > 0 for r in play_pair("tank", bot, make_policy("random", "tank"), 0))


def test_ppo_refuses_several_demonstrators(tmp_path, capsys):
    assert main(["train", "sumo", "ppo", "--steps", "10", "--demos", "heuristic:5", "random",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "one demonstrator" in capsys.readouterr().err


def test_ppo_refuses_a_dataset_as_its_demonstrator_before_the_banner(tmp_path, capsys):
    assert main(["train", "soccer", "ppo", "--steps", "10", "--demos", "playground/soccer/teach-v0",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    out, err = capsys.readouterr()
    assert "a policy spec such as heuristic:5" in err and "self-play" not in out


def test_tiny_lstm_run_writes_an_sb3_file_that_plays(tmp_path, capsys):
    out = tmp_path / "sumo_lstm.safetensors"
    assert main(["train", "sumo", "ppo", "--lstm", "--steps", "1024", "--eval-every", "1024", "--eval-games", "2",
                 "--out", str(out), "--log-dir", str(tmp_path / "tb"), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    zip_path = tmp_path / "sumo_lstm.zip"
    assert "recurrent (LSTM) PPO on sumo" in printed and f"playground eval sumo sb3:{zip_path} heuristic:5" in printed
    assert f"  checkpoint {zip_path} (with its metadata beside it, .json)" in printed  # the file it writes, not OUT
    assert "warm start none (it trains an MLP actor; an LSTM starts from scratch)" in printed
    bot = make_policy(f"sb3:{zip_path}", "sumo")
    assert all(r.steps > 0 for r in play_pair("sumo", bot, make_policy("random", "sumo"), 0))


def test_lstm_is_refused_outside_ppo_and_with_demos(tmp_path, capsys):
    assert main(["train", "sumo", "dqn", "--lstm", "--steps", "10", "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "--lstm is a ppo option" in capsys.readouterr().err
    assert main(["train", "sumo", "ppo", "--lstm", "--demos", "heuristic:5", "--steps", "10",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "not available with --lstm" in capsys.readouterr().err
    assert main(["train", "sumo", "ppo", "--lstm", "--finalists", "3", "--steps", "10",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "--finalists replays MLP snapshots; it is not available with --lstm" in capsys.readouterr().err


def test_the_default_preset_is_the_shipped_sumo_recipe_and_flags_win():
    """`playground train sumo ppo --minutes 20 --seed 2` resolves to the settings the shipped bot was trained with."""
    import argparse

    from agents.checkpoint import load_checkpoint
    from agents.selfplay import RECIPES
    from playground.commands.train import ppo_args, register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())

    def resolved(*argv):
        return ppo_args(parser.parse_args(["train", "sumo", "ppo", *argv]))

    shipped = load_checkpoint("static/bots/sumo_ppo.safetensors", "sumo").metadata["training"]["args"]
    a = resolved("--minutes", "20", "--seed", "2")
    for key in RECIPES["sumo"]:
        want = shipped[key]
        assert getattr(a, key) == (tuple(want) if isinstance(want, list) else want), key
    assert a.minutes == 20 and a.seed == shipped["seed"] == 2 and a.total_steps >= 10**9
    assert recorded_args(asdict(a))["total_steps"] is None  # the clock alone stops it: no step budget recorded
    # flags on top of the recipe
    b = resolved("--steps", "5000", "--opponent", "heuristic:3", "--demos", "random", "--eval-games", "4")
    assert (b.total_steps, b.anchors, b.warm_start, b.eval_games, b.n_envs) == (5000, ("heuristic:3",), "random", 4, 16)
    assert b.curriculum == ()  # an explicit opponent is trained against alone: no recipe ladder beside it
    c = resolved("--steps", "10", "--workers", "2", "--finalists", "3", "--lr-decay")
    assert (c.workers, c.finalists, c.lr_decay) == (2, 3, True)
    d = resolved("--steps", "10")
    assert (d.workers, d.finalists, d.lr_decay) == (0, 4, False)  # the recipe replays 4 finalists
    plain = resolved("--preset", "seed-001", "--steps", "10")
    # the seed's self-play: every swap a past snapshot, and their Elo rated at the end
    assert plain.warm_start == "" and plain.anchor_share == 0.0 and plain.elo_games > 0 and plain.dense == "sumo"
    assert resolved("--preset", "seed-001", "--steps", "10", "--anchor-share", "0.3").anchor_share == 0.3
    lstm = resolved("--lstm", "--steps", "10")
    assert (lstm.warm_start, lstm.finalists) == ("", 1)  # the recipe's warm start and finalists are MLP-only


def test_an_unknown_ppo_preset_is_refused(tmp_path, capsys):
    assert main(["train", "sumo", "ppo", "--preset", "seed-table3", "--steps", "10",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "unknown --preset 'seed-table3' for ppo; choose one of: default, seed-001" in capsys.readouterr().err


def test_ppo_only_flags_are_refused_elsewhere_and_checked(tmp_path, capsys):
    out = str(tmp_path / "x.safetensors")
    assert main(["train", "tank", "dqn", "--workers", "2", "--lr-decay", "--steps", "10", "--out", out]) == 2
    assert "--workers, --lr-decay: self-play PPO options, not for dqn" in capsys.readouterr().err
    assert main(["train", "sumo", "ppo", "--workers", "-1", "--steps", "10", "--out", out, "--no-progress"]) == 2
    assert "--workers must be 0 (in process) or more, got -1" in capsys.readouterr().err
    assert main(["train", "sumo", "ppo", "--finalists", "0", "--steps", "10", "--out", out, "--no-progress"]) == 2
    assert "--finalists must be at least 1" in capsys.readouterr().err


def test_an_unwritable_out_or_log_dir_fails_before_training(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    tiny = ["--steps", "1000", "--eval-every", "1000", "--eval-games", "2", "--no-progress"]
    for algo in ("dqn", "ppo"):
        assert main(["train", "tank", algo, *tiny, "--out", str(blocker / "x.safetensors")]) == 2
        err = capsys.readouterr().err
        assert f"--out: {blocker} is a file, not a folder; give a path in a folder" in err and "Traceback" not in err
        assert main(["train", "tank", algo, *tiny, "--out", str(tmp_path / "x.safetensors"), "--log-dir", str(blocker / "tb")]) == 2
        err = capsys.readouterr().err
        assert (f"--log-dir: {blocker} is a file, not a folder, so there can be no folder {blocker / 'tb'}" in err
                and "Traceback" not in err)
    assert not (tmp_path / "x.safetensors").exists() and blocker.read_text() == ""


def test_an_existing_checkpoint_is_kept_unless_forced(tmp_path, capsys, monkeypatch):
    tiny = ["--steps", "500", "--eval-every", "500", "--eval-games", "2", "--no-progress"]
    out = tmp_path / "bot.safetensors"
    out.write_bytes(b"precious")
    assert main(["train", "tank", "dqn", *tiny, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out} exists; give --out NEWPATH, or --force to overwrite it" in err
    assert out.read_bytes() == b"precious"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))  # the default --out is a new name: nothing is replaced
    earlier = tmp_path / "data" / "arena-playground" / "models" / "tank_dqn.safetensors"
    earlier.parent.mkdir(parents=True)
    earlier.write_bytes(b"precious")
    assert main(["train", "tank", "dqn", *tiny]) == 0
    assert earlier.read_bytes() == b"precious" and len(list(earlier.parent.glob("tank_dqn_*.safetensors"))) == 1
    assert main(["train", "tank", "dqn", *tiny, "--out", str(out), "--force"]) == 0
    assert out.read_bytes() != b"precious"
