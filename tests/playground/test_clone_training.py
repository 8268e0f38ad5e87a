"""'Train a bot from my recordings': the real ``playground train ... dagger`` subprocess on a tiny dataset."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from playground.clone_training import CloneTraining, clone_path
from playground.opponents import opponent_specs

REPO = Path(__file__).resolve().parents[2]


def test_training_in_the_background_puts_the_clone_in_the_opponent_list(tmp_path):
    demos = tmp_path / "demos"
    models = tmp_path / "models"
    subprocess.run([sys.executable, "-m", "playground", "demos", "generate", "--root", str(demos), "--arena", "tank",
                    "--teacher", "heuristic:3", "--opponent", "random", "--minutes", "0.5", "--player", "Bob Smith"],
                   cwd=REPO, check=True, capture_output=True, timeout=120)
    out = clone_path("Bob Smith", "tank", models)
    assert out.name == "bob_smith_tank_clone.safetensors"
    assert str(out) not in opponent_specs("tank", [models])
    done = []
    run = CloneTraining("tank", "Bob Smith", "playground/tank/bob-smith-v0", demos, out=out, eval_games=2,
                        on_done=done.append).start()
    assert run.running and 0.0 <= run.progress() < 1.0  # start() returns at once: the caller stays responsive
    assert run.wait(180), run.status()
    st = run.status()
    assert st["stage"] == "done" and st["returncode"] == 0, st
    assert st["progress"] == 1.0 and st["elapsed"] > 0
    assert done == [run]
    assert out.exists()
    assert str(out) in opponent_specs("tank", [models])
    assert str(out) not in opponent_specs("sumo", [models])  # named for its arena
    from agents.checkpoint import read_metadata
    from agents.specs import make_policy

    make_policy(str(out), "tank")  # a bare path plays it
    meta = read_metadata(out)  # DAgger over the recordings: takeover corrections would count 3x
    assert meta["algorithm"] == "dagger" and meta["training"]["correction_weight"] == 3.0
    assert meta["training"]["takeover"]["demonstration_rows"] > 0 and "action_table" in meta
    again = CloneTraining("tank", "Bob Smith", "playground/tank/bob-smith-v0", demos, out=out, eval_games=2).start()
    assert again.wait(180) and again.status()["returncode"] == 0, again.status()  # training again replaces the clone


def test_a_missing_dataset_fails_with_the_commands_error(tmp_path):
    run = CloneTraining("tank", "nobody", "playground/tank/nobody-v0", tmp_path / "demos",
                        out=tmp_path / "models" / "nobody_tank_clone.safetensors", eval_games=2).start()
    assert run.wait(120)
    st = run.status()
    assert st["stage"] == "failed" and st["returncode"] != 0
    assert "nobody" in st["error"] or "error" in st["error"].lower(), st
    assert not (tmp_path / "models" / "nobody_tank_clone.safetensors").exists()
