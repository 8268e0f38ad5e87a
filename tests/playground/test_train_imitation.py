"""`playground train ARENA bc|distill --demos ...` end to end on real recorded datasets."""

from __future__ import annotations

import pytest

from agents.specs import make_policy
from agents.play import play_pair
from playground.cli import main


@pytest.fixture(scope="module")
def demo_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos")
    for arena in ("tank", "sumo"):
        assert main(["demos", "generate", "--root", str(root), "--arena", arena, "--teacher", "heuristic:5",
                     "--opponent", "random", "--minutes", "1.5", "--player", "teach", "--json"]) == 0
    return root


def test_bc_from_recordings_gives_a_playable_sampled_bot(demo_root, tmp_path, capsys):
    out = tmp_path / "tank_bc.safetensors"
    code = main(["train", "tank", "bc", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--out", str(out), "--eval-games", "4", "--seed", "0"])
    assert code == 0 and out.exists()
    printed = capsys.readouterr().out
    assert "vs random" in printed and f"bc:{out}" in printed
    bot = make_policy(str(out), "tank")  # a bare path to an imitation net samples
    assert type(bot).__name__ in ("SamplingPolicy", "ControlPolicy")
    wins = sum(r.winner == "A" for seed in range(5) for r in play_pair("tank", bot, make_policy("random", "tank"), seed))
    assert wins >= 3, f"the tank clone won only {wins}/10 vs random"


def test_distill_runs_the_whole_pipeline(demo_root, tmp_path):
    out = tmp_path / "tank_distilled.safetensors"
    assert main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--bootstrap", "0.5", "--out", str(out), "--eval-games", "2"]) == 0
    assert make_policy(f"distilled:{out}", "tank").spec == f"distilled:{out}"


def test_demos_of_another_arena_are_refused_naming_the_file(demo_root, tmp_path, capsys):
    code = main(["train", "tank", "bc", "--demos", "playground/sumo/teach-v0", "--demos-root", str(demo_root),
                 "--out", str(tmp_path / "x.safetensors")])
    err = capsys.readouterr().err
    assert code == 2 and "sumo" in err and str(demo_root) in err
    assert not (tmp_path / "x.safetensors").exists()


def test_bc_without_demos_says_how(tmp_path, capsys):
    assert main(["train", "tank", "bc", "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "--demos" in capsys.readouterr().err
