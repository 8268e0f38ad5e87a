"""`playground train sumo ppo` end to end at a tiny budget: a loadable, playable checkpoint."""

from __future__ import annotations

from agents.play import play_pair
from agents.specs import make_policy
from playground.cli import main


def test_tiny_selfplay_run_gives_a_playable_checkpoint(tmp_path, capsys):
    out = tmp_path / "sumo_ppo.safetensors"
    assert main(["train", "sumo", "ppo", "--steps", "4096", "--eval-every", "2048", "--eval-games", "2",
                 "--out", str(out), "--no-progress"]) == 0
    assert out.exists() and "self-play PPO on sumo" in capsys.readouterr().out
    bot = make_policy(str(out), "sumo")
    results = play_pair("sumo", bot, make_policy("random", "sumo"), 0)
    assert len(results) == 2 and all(r.steps > 0 for r in results)


def test_ppo_refuses_several_demonstrators(tmp_path, capsys):
    assert main(["train", "sumo", "ppo", "--steps", "10", "--demos", "heuristic:5", "random",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "one demonstrator" in capsys.readouterr().err


def test_tiny_lstm_run_writes_an_sb3_file_that_plays(tmp_path, capsys):
    out = tmp_path / "sumo_lstm.safetensors"
    assert main(["train", "sumo", "ppo", "--lstm", "--steps", "1024", "--eval-every", "1024", "--eval-games", "2",
                 "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    zip_path = tmp_path / "sumo_lstm.zip"
    assert "recurrent (LSTM) PPO on sumo" in printed and f"--p0 sb3:{zip_path}" in printed
    bot = make_policy(f"sb3:{zip_path}", "sumo")
    assert all(r.steps > 0 for r in play_pair("sumo", bot, make_policy("random", "sumo"), 0))


def test_lstm_is_refused_outside_ppo_and_with_demos(tmp_path, capsys):
    assert main(["train", "sumo", "dqn", "--lstm", "--steps", "10", "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "--lstm is a ppo option" in capsys.readouterr().err
    assert main(["train", "sumo", "ppo", "--lstm", "--demos", "heuristic:5", "--steps", "10",
                 "--out", str(tmp_path / "x.safetensors"), "--no-progress"]) == 2
    assert "not available with --lstm" in capsys.readouterr().err
