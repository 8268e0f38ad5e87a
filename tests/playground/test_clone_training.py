"""'Train a bot from my recordings': the real ``playground train ... dagger`` subprocess on a tiny dataset."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from playground.clone_training import CloneTraining, clone_path, previous_clone_path, results_text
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
    assert run.replaced is None  # no earlier clone to keep
    activities = []
    while not run.wait(0.02):
        activities.append(run.status()["activity"])
    st = run.status()
    assert st["stage"] == "done" and st["returncode"] == 0, st
    # what the run does, in the command's words: fitting N decisions, then its evaluation games
    assert any(a.startswith("fitting: ") and a.endswith(" decisions") for a in activities), set(activities)
    assert "evaluating: 2 games against each of random, heuristic:1, heuristic:5" in activities, set(activities)
    # its result against the evaluation bots, as the command printed it (W-D-L per opponent)
    assert list(st["results"]) == ["random", "heuristic:1", "heuristic:5"], st["results"]
    assert all(r["wins"] + r["draws"] + r["losses"] == r["games"] == 2 for r in st["results"].values())
    assert results_text(st["results"]).startswith("random ") and "(W-D-L of 2 games each)" in results_text(st["results"])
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
    first = out.read_bytes()
    again = CloneTraining("tank", "Bob Smith", "playground/tank/bob-smith-v0", demos, out=out, eval_games=2).start()
    assert again.wait(180) and again.status()["returncode"] == 0, again.status()  # training again replaces the clone
    prev = previous_clone_path(out)  # ... and keeps the one it replaced, still offered in its arena
    assert prev.name == "bob_smith_tank_clone.prev.safetensors" and again.replaced == prev
    assert prev.read_bytes() == first and out.read_bytes() != first
    assert str(prev) in opponent_specs("tank", [models])


def test_a_missing_dataset_fails_with_the_commands_error(tmp_path, capsys):
    run = CloneTraining("tank", "nobody", "playground/tank/nobody-v0", tmp_path / "demos",
                        out=tmp_path / "models" / "nobody_tank_clone.safetensors", eval_games=2).start()
    assert run.wait(120)
    st = run.status()
    assert st["stage"] == "failed" and st["returncode"] != 0
    assert "nobody" in st["error"] or "error" in st["error"].lower(), st
    assert not (tmp_path / "models" / "nobody_tank_clone.safetensors").exists()
    # the run's own output goes to the server's terminal, where a failure's error line sends the user
    err = wait_for_text(capsys, "training nobody_tank_clone.safetensors failed (exit ")
    assert st["error"] in err


def test_a_run_that_ended_with_no_tab_open_is_announced_once(tmp_path):
    """A tab that closed is told the end but tells nobody (False): the next tab of that
    player claims the notice, once; a run that has ended takes no more listeners."""
    run = CloneTraining("tank", "nobody", "playground/tank/nobody-v0", tmp_path / "demos",
                        out=tmp_path / "models" / "nobody_tank_clone.safetensors", eval_games=2)
    told = []
    assert run.subscribe(lambda r: told.append(r) and False)  # (a closed tab's listener)
    run.start()
    assert not run.claim_announcement()  # still running
    assert run.wait(120)
    assert told == [run] and not run.announced
    assert not run.subscribe(lambda r: True)
    assert run.claim_announcement() and not run.claim_announcement()


def test_a_run_stopped_after_saving_its_net_puts_the_earlier_clone_back(tmp_path):
    """`train dagger` saves the net before its evaluation games: a run stopped there ended
    "failed" with an unmeasured net already in the Opponent list in place of the earlier clone."""
    import time

    demos, models = tmp_path / "demos", tmp_path / "models"
    subprocess.run([sys.executable, "-m", "playground", "demos", "generate", "--root", str(demos), "--arena", "tank",
                    "--teacher", "heuristic:3", "--opponent", "random", "--minutes", "0.5", "--player", "ann"],
                   cwd=REPO, check=True, capture_output=True, timeout=120)
    out = clone_path("ann", "tank", models)
    models.mkdir()
    out.write_bytes(b"the clone ann liked")  # (its bytes, not a real net: only that they come back matters)
    run = CloneTraining("tank", "ann", "playground/tank/ann-v0", demos, out=out, eval_games=200).start()
    deadline = time.monotonic() + 120
    while run.status()["stage"] != "evaluating" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert run.status()["stage"] == "evaluating" and out.read_bytes() != b"the clone ann liked"  # the new net is saved
    run.cancel()
    assert run.wait(60) and run.status()["stage"] == "failed"
    assert out.read_bytes() == b"the clone ann liked"
    # with no earlier clone, a stopped run leaves no unmeasured one behind
    out.unlink()
    previous_clone_path(out).unlink()
    run = CloneTraining("tank", "ann", "playground/tank/ann-v0", demos, out=out, eval_games=200).start()
    deadline = time.monotonic() + 120
    while run.status()["stage"] != "evaluating" and time.monotonic() < deadline:
        time.sleep(0.05)
    run.cancel()
    assert run.wait(60) and run.status()["stage"] == "failed" and not out.exists()


def wait_for_text(capsys, text: str, seconds: float = 10.0) -> str:
    """stderr captured so far, once it holds ``text`` (a run's thread prints after its status is set)."""
    import time

    seen = ""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        seen += capsys.readouterr().err
        if text in seen:
            return seen
        time.sleep(0.05)
    raise AssertionError(f"never printed {text!r}; printed {seen!r}")
