"""`playground train ARENA bc|distill --demos ...` end to end on real recorded datasets."""

from __future__ import annotations

import json
import re
import sys

import numpy as np
import pytest

from agents.checkpoint import read_metadata
from agents.specs import make_policy
from agents.play import play_pair
from envs.registry import arena_class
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
    assert "learning curve" not in printed and not out.with_suffix(".png").exists()  # no curve is plotted
    bot = make_policy(str(out), "tank")  # a bare path to an imitation net samples
    assert type(bot).__name__ in ("SamplingPolicy", "ControlPolicy")
    wins = sum(r.winner == "A" for seed in range(5) for r in play_pair("tank", bot, make_policy("random", "tank"), seed))
    assert wins >= 3, f"the tank clone won only {wins}/10 vs random"


def test_bc_takes_seed_002s_net_settings_from_the_command_line(demo_root, tmp_path, capsys, monkeypatch):
    out = tmp_path / "small_bc.safetensors"
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # a terminal, but --no-progress: no bar
    assert main(["train", "tank", "bc", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--hidden", "32,8", "--epochs", "2", "--batch-size", "100", "--out", str(out), "--eval-games", "3",
                 "--no-progress"]) == 0
    meta = read_metadata(out)
    assert meta["network"]["hidden"] == [32, 8]
    training = meta["training"]
    assert training["args"]["epochs"] == 2 and training["args"]["batch_size"] == 100
    printed = capsys.readouterr()
    assert "training:" not in printed.err and "final evaluation:" not in printed.err
    # the summary holds the metadata's numbers; 3 games are rounded up to 2 pairs, and the replay says so
    assert (f"net: training accuracy {100 * training['train_accuracy']:.1f}%, final loss {training['final_loss']:g} "
            f"(2 epochs over {training['samples']:,} samples") in printed.out
    assert f"stick axes: {100 * training['axes_snapped_to_zero']['share']:.1f}% of the demonstrated" in printed.out
    assert training["evaluation_seeds"] == [1_000_000, 1_000_001] and meta["evaluation"]["random"]["games"] == 4
    assert f"playground eval tank bc:{out} heuristic:5 --games 4 --seed 1000000 --no-db\n" in printed.out


def test_a_ctrl_c_in_the_final_evaluation_keeps_the_net_and_still_prints_the_summary(demo_root, tmp_path, capsys,
                                                                                     monkeypatch):
    import agents.evaluation

    def ctrl_c(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.evaluation, "evaluate_many", ctrl_c)
    out = tmp_path / "stopped_bc.safetensors"
    assert main(["train", "tank", "bc", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--hidden", "8", "--epochs", "1", "--out", str(out), "--eval-games", "2"]) == 130
    printed = capsys.readouterr().out
    assert "net: training accuracy" in printed and "stopped before an evaluation finished" in printed and out.exists()
    assert "replay it" not in printed  # no evaluation to replay


def test_a_large_share_of_axes_snapped_to_zero_says_which_axis_levels_to_try():
    from argparse import Namespace

    from playground.train_imitation import _snap_line

    snap = {"share": 0.36, "axes": {"move_x": 0.0, "turn": 0.36}, "threshold": 0.05}
    line = _snap_line(Namespace(action_table="extracted", axis_levels=3), snap)
    assert line.startswith("  stick axes: 36.0% of the demonstrated decisions moved an axis (|value| >= 0.05) that "
                           "their action row plays at 0 (turn 36.0%)")
    assert line.endswith("--axis-levels 3 snaps every |value| under 0.5 to 0: try --axis-levels 5 (under 0.25)")
    assert "fixed table has no half-way values: try --action-table extracted --axis-levels 5" in \
        _snap_line(Namespace(action_table="fixed", axis_levels=3), snap)
    assert "try" not in _snap_line(Namespace(action_table="extracted", axis_levels=3), {**snap, "share": 0.02})


def test_bc_continuous_fits_control_heads_and_the_bot_plays_them(demo_root, tmp_path, capsys):
    out = tmp_path / "cont_bc.safetensors"
    assert main(["train", "tank", "bc", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--continuous", "--epochs", "3", "--out", str(out), "--eval-games", "2"]) == 0
    meta = read_metadata(out)
    assert meta["training"]["args"]["continuous"] is True and meta["network"]["control_heads"] == ["axes", "buttons"]
    # the summary measures the heads the bot plays, not only the table head's accuracy
    t = meta["training"]
    assert 0.0 <= t["axes_mse"] < 1.0 and 0.5 < t["buttons_accuracy"] <= 1.0, t
    printed = capsys.readouterr().out
    assert ("(its table head), final loss" in printed and f"the control heads it plays: axes mean squared error "
            f"{t['axes_mse']:g}, buttons {100 * t['buttons_accuracy']:.1f}% right") in printed, printed
    bot = make_policy(str(out), "tank")
    assert type(bot).__name__ == "ControlPolicy"
    assert main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--continuous", "--out", str(tmp_path / "d.safetensors")]) == 2
    assert "--continuous" in capsys.readouterr().err
    # 002_'s loss with 000_'s heads: refused before any data is read, not a traceback after
    assert main(["train", "tank", "bc", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--continuous", "--heads", "split", "--out", str(tmp_path / "s.safetensors")]) == 2
    err = capsys.readouterr().err
    assert "--continuous fits its control heads on the single MLP: leave out --heads split" in err
    assert not (tmp_path / "s.safetensors").exists()


def test_distill_on_an_arena_without_rules_says_what_unseen_contexts_play(demo_root, tmp_path, capsys):
    out = tmp_path / "sumo_distilled.safetensors"
    assert main(["train", "sumo", "distill", "--demos", "playground/sumo/teach-v0", "--demos-root", str(demo_root),
                 "--bootstrap", "0.2", "--epochs", "1", "--out", str(out), "--eval-games", "2"]) == 0
    printed = capsys.readouterr()
    assert "warning: sumo has no hand-written rules" in printed.err and "most frequent recorded action" in printed.err
    assert "(sumo has no rules: see above)" in printed.out and "rules (the rules alone)" not in printed.out
    assert "kills" not in printed.out  # nobody is knocked out in sumo
    assert main(["train", "sumo", "distill", "--demos", "playground/sumo/teach-v0", "--demos-root", str(demo_root),
                 "--bootstrap", "0", "--epochs", "1", "--out", str(tmp_path / "b0.safetensors"), "--eval-games", "2"]) == 0
    err = capsys.readouterr().err
    assert "the net distils the recordings alone here (--bootstrap 0)" in err and "give --bootstrap 0" not in err


def test_dagger_with_an_expert_but_no_rounds_says_it_learns_from_the_recordings_alone(demo_root, tmp_path, capsys):
    assert main(["train", "tank", "dagger", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--expert", "heuristic:5", "--rounds", "0", "--epochs", "1", "--out", str(tmp_path / "d.safetensors"),
                 "--eval-games", "2"]) == 0
    printed = capsys.readouterr()
    assert "--rounds 0: heuristic:5 labels no round, so this learns from the recordings alone, which hold no " \
           "takeover corrections: plain behavioural cloning" in printed.err
    assert printed.out.startswith("DAgger from takeover labels on tank") and "heuristic:5's over" not in printed.out


def test_dagger_on_data_without_corrections_or_an_expert_warns_it_is_plain_bc(demo_root, tmp_path, capsys):
    out = tmp_path / "tank_dagger.safetensors"
    assert main(["train", "tank", "dagger", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--out", str(out), "--eval-games", "2"]) == 0
    err = capsys.readouterr().err
    assert "holds no takeover corrections" in err and "this is plain behavioural cloning" in err


def test_distill_runs_the_whole_pipeline_against_the_bootstrap_opponent_asked_for(demo_root, tmp_path, capsys,
                                                                                   monkeypatch):
    out = tmp_path / "tank_distilled.safetensors"
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # (capsys's stderr) a terminal: progress bars
    assert main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--bootstrap", "0.5", "--opponent", "heuristic:1", "--out", str(out), "--eval-games", "2"]) == 0
    assert make_policy(f"distilled:{out}", "tank").spec == str(out)  # it samples either way: one name
    printed = capsys.readouterr()
    # a bar for each long stage, on stderr
    for bar in ("bootstrap:", "decision/s", "training:", "epoch/s", "loss", "final evaluation:", "game/s"):
        assert bar in printed.err, bar
    assert "is little for a Markov ensemble" not in printed.err  # 1.5 minutes of play is enough not to warn
    meta = read_metadata(out)  # the provenance the DQN family's checkpoints hold too
    training, report = meta["training"], meta["training"]["distill"]
    assert training["command"]["opponent"] == "heuristic:1" and training["command"]["bootstrap"] == 0.5
    assert training["command"]["demos"] == ["playground/tank/teach-v0"]
    assert set(meta["evaluation"]) == {"random", "heuristic:1", "heuristic:5"} and meta["evaluation"]["random"]["games"] == 2
    # the summary counts what the net learnt from: demonstrations and bootstrap
    assert f"{training['samples']:,} training samples" in printed.out
    # ... and says what the checkpoint's metadata holds: the net's fit
    assert (f"net: training accuracy {100 * training['train_accuracy']:.1f}%, final loss {training['final_loss']:g} "
            f"({training['epochs']} epochs over {training['samples']:,} samples") in printed.out
    # the bootstrap: its games and time, and who answered its decisions, level by level
    boot = re.search(r"bootstrap: (\d+) games against heuristic:1 in ([\d.]+) s(?:, \d+ kills / \d+ deaths)?; its ([\d,]+) "
                     r"decisions were answered by (.*)", printed.out)
    assert boot and int(boot.group(1)) == report["bootstrap"]["games"] > 0, printed.out
    assert float(boot.group(2)) == report["bootstrap_seconds"]
    hits = report["level_hits"]
    assert int(boot.group(3).replace(",", "")) == sum(hits) == report["bootstrap"]["samples"]
    shares = re.findall(r"(level \d:\d|rules|overrides) (\d+)% \(([\d,]+)\)", boot.group(4))
    assert [n.removeprefix("level ") for n, _, _ in shares] == report["level_names"] == \
        ["5:3", "4:2", "3:2", "2:1", "1:1", "rules", "overrides"]
    assert [int(c.replace(",", "")) for _, _, c in shares] == hits
    assert [int(p) for _, p, _ in shares] == [round(100 * h / sum(hits)) for h in hits]
    assert f"{100 * report['rule_share']:.0f}% ({hits[-2]:,})" in boot.group(4)
    # the features the ensemble kept, picked by this tool (--features' default)
    assert f"features kept (--features 8: the most informative about the next action, beyond the previous one" \
           in printed.out and f": {', '.join(report['selected'])}\n" in printed.out
    snap = training["axes_snapped_to_zero"]
    assert f"stick axes: {100 * snap['share']:.1f}% of the demonstrated decisions moved an axis" in printed.out
    # the ensemble + rules agent is kept beside the net, for an ablation against it
    ensemble = out.with_suffix(".markov.json")
    assert f"saved as {ensemble} (play it as markov:{ensemble})" in printed.out
    wins = sum(r.winner == "A" for seed in range(2) for r in
               play_pair("tank", make_policy(f"markov:{ensemble}", "tank"), make_policy("random", "tank"), seed))
    assert wins >= 2
    # the final evaluation names its seeds, and the eval command it prints plays the same games
    assert training["evaluation_seeds"] == [1_000_000, 1_000_000]
    assert "the evaluation played 1 pair per opponent on seeds 1000000..1000000, sides swapped; replay it (--no-db" in printed.out
    for opp in ("random", "heuristic:5"):
        command = next(line.split() for line in printed.out.splitlines()
                       if line.strip().startswith("playground eval") and f" {opp} " in line)
        assert command[1:] == ["eval", "tank", f"distilled:{out}", opp, "--games", "2", "--seed", "1000000", "--no-db"]
        assert main([*command[1:], "--json"]) == 0
        replayed, measured = json.loads(capsys.readouterr().out), meta["evaluation"][opp]
        assert (replayed["wins"], replayed["draws"], replayed["losses"]) == \
            (measured["wins"], measured["draws"], measured["losses"])


def test_distill_warns_that_a_few_seconds_of_demonstrations_are_too_little(tmp_path, capsys):
    root = tmp_path / "demos"
    assert main(["demos", "generate", "--root", str(root), "--arena", "tank", "--teacher", "heuristic:5",
                 "--opponent", "random", "--minutes", "0.1", "--player", "tiny", "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "tiny.safetensors"
    assert main(["train", "tank", "distill", "--demos", "playground/tank/tiny-v0", "--demos-root", str(root),
                 "--bootstrap", "0", "--out", str(out), "--eval-games", "2"]) == 0
    assert "is little for a Markov ensemble" in capsys.readouterr().err and out.exists()
    # the net gone, its ensemble still there: that is a bot too, not replaced without --force
    ensemble = out.with_suffix(".markov.json")
    before = ensemble.read_bytes()
    out.unlink()
    assert main(["train", "tank", "distill", "--demos", "playground/tank/tiny-v0", "--demos-root", str(root),
                 "--bootstrap", "0", "--out", str(out), "--eval-games", "2"]) == 2
    assert f"{ensemble} exists; give --out NEWPATH, or --force" in capsys.readouterr().err
    assert ensemble.read_bytes() == before and not out.exists()


def test_a_ctrl_c_after_distills_ensemble_fit_keeps_the_ensemble(tmp_path, capsys, monkeypatch):
    import agents.markov

    root = tmp_path / "demos"
    assert main(["demos", "generate", "--root", str(root), "--arena", "tank", "--teacher", "heuristic:5",
                 "--opponent", "random", "--minutes", "0.1", "--player", "tiny", "--json"]) == 0
    capsys.readouterr()

    def ctrl_c(*_a, **_k):  # the bootstrap or the net's training, interrupted
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.markov, "distill", ctrl_c)
    out = tmp_path / "cut.safetensors"
    assert main(["train", "tank", "distill", "--demos", "playground/tank/tiny-v0", "--demos-root", str(root),
                 "--bootstrap", "1", "--out", str(out), "--eval-games", "2"]) == 130
    ensemble = out.with_suffix(".markov.json")
    assert ensemble.exists() and not out.exists()
    assert f"only {ensemble} is saved (play it as markov:{ensemble})" in capsys.readouterr().err
    from agents.specs import make_policy

    assert make_policy(f"markov:{ensemble}", "tank") is not None  # a bot that plays


def test_a_ctrl_c_in_imitation_training_says_nothing_was_saved(capsys):
    from playground.train_imitation import _NothingWritten

    with pytest.raises(KeyboardInterrupt), _NothingWritten("the bootstrap"):
        raise KeyboardInterrupt
    assert "stopped during the bootstrap, before the checkpoint was written: nothing is saved" in capsys.readouterr().err
    with _NothingWritten("training"):  # no stop: not a word
        pass
    assert capsys.readouterr().err == ""


def test_demos_of_another_arena_are_refused_naming_the_file(demo_root, tmp_path, capsys):
    code = main(["train", "tank", "bc", "--demos", "playground/sumo/teach-v0", "--demos-root", str(demo_root),
                 "--out", str(tmp_path / "x.safetensors")])
    err = capsys.readouterr().err
    assert code == 2 and "sumo" in err and str(demo_root) in err
    assert not (tmp_path / "x.safetensors").exists()


def test_bc_without_demos_says_how(tmp_path, capsys):
    assert main(["train", "tank", "bc", "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "--demos" in capsys.readouterr().err


# ---------------------------------------------------------------------- DAgger from takeover labels
BOT_CONTROLS = np.asarray([-1.0, -1.0, -1.0, 1.0], np.float32)  # tank: reverse-left, turret right, fire: never the teacher's


def _record_round(rec, seed, *, assist: str | None, takeover_every: int = 0):
    """One real tank round: heuristic:5 is 'the person'. With ``assist`` a constant bot drives
    the seat and the person takes over for 20 of every ``takeover_every`` decisions."""
    from envs.arena import DECISION_INTERVAL
    from envs.registry import arena_class

    arena = arena_class("tank")(time_limit=6.0)
    arena.reset(seed)
    person, rival = make_policy("heuristic:5", "tank"), make_policy("random", "tank")
    person.reset(seed)
    rival.reset(seed + 1)
    rec.begin_round(seed=seed, seat=0, opponent="random", **({"assist": assist} if assist else {}))
    t = 0
    while not arena.done:
        o = arena.observe(0)
        mine = np.asarray(person.act(o), np.float32)
        takeover = bool(assist) and takeover_every > 0 and t % takeover_every < 20
        played = mine if (assist is None or takeover) else BOT_CONTROLS
        theirs = rival.act(arena.observe(1))
        events = [e for _ in range(DECISION_INTERVAL) if not arena.done for e in arena.step(played, theirs)]
        rec.record(o, played, info={"events": events, "step": arena.step_count, "takeover": takeover})
        t += 1
    return rec.end_round(arena.observe(0), winner=arena.winner, end_cause=arena.end_cause, score=arena.score())


@pytest.fixture(scope="module")
def takeover_root(tmp_path_factory):
    """A dataset written through the real Recorder: 2 rounds the person drove, 3 'bot drives me'
    rounds with takeover rows, and a second dataset of assisted rounds without any takeover."""
    from playground.recorder import Recorder

    root = tmp_path_factory.mktemp("takeover")
    rec = Recorder(root, "tank", "pat", durable=False)
    for s in range(2):
        _record_round(rec, s, assist=None)
    for s in range(2, 5):
        saved = _record_round(rec, s, assist="bot:x", takeover_every=60)
        assert saved is not None
    idle = Recorder(root, "tank", "watcher", durable=False)
    for s in range(2):
        _record_round(idle, s, assist="bot:x")
    return root


def _has_bot_row(path) -> bool:
    from agents.checkpoint import load_checkpoint

    table = load_checkpoint(path, "tank").metadata["action_table"]["rows"]
    return any(np.allclose(r, BOT_CONTROLS) for r in table)


def test_dagger_learns_the_takeover_corrections_not_the_bots_driving(takeover_root, tmp_path, capsys):
    from agents.checkpoint import load_checkpoint

    out = tmp_path / "tank_dagger.safetensors"
    code = main(["train", "tank", "dagger", "--demos", "playground/tank/pat-v0", "--demos-root", str(takeover_root),
                 "--out", str(out), "--eval-games", "2", "--history", "2"])
    printed = capsys.readouterr().out
    assert code == 0 and out.exists(), printed
    meta = load_checkpoint(out, "tank").metadata
    info = meta["training"]["takeover"]
    assert info["episodes"] == 5 and info["assisted_episodes"] == 3
    assert info["correction_rows"] > 0 and info["bot_rows"] > info["correction_rows"]
    assert meta["training"]["correction_weight"] == 3.0 and meta["algorithm"] == "dagger"
    assert "takeover corrections x3" in printed and "context only" in printed
    assert not _has_bot_row(out), "the bot's own driving was learnt as if the person had played it"
    assert type(make_policy(str(out), "tank")).__name__ == "SamplingPolicy"  # a bare path samples
    # the same data with the bot's rows counted as labels does learn the bot's combination: the check can fail
    kept = tmp_path / "kept.safetensors"
    assert main(["train", "tank", "dagger", "--demos", "playground/tank/pat-v0", "--demos-root", str(takeover_root),
                 "--out", str(kept), "--eval-games", "2", "--keep-bot-rows"]) == 0
    assert _has_bot_row(kept)


def test_takeover_rounds_without_any_takeover_leave_nothing_to_learn(takeover_root, tmp_path, capsys):
    out = tmp_path / "x.safetensors"
    assert main(["train", "tank", "dagger", "--demos", "playground/tank/watcher-v0", "--demos-root", str(takeover_root),
                 "--out", str(out)]) == 2
    assert "nothing to learn from" in capsys.readouterr().err and not out.exists()


def test_a_fixed_table_that_cannot_express_the_recordings_is_refused(takeover_root, tmp_path, capsys):
    out = tmp_path / "x.safetensors"
    assert main(["train", "tank", "bc", "--demos", "playground/tank/pat-v0", "--demos-root", str(takeover_root),
                 "--out", str(out), "--action-table", "fixed", "--keep-bot-rows"]) == 2
    err = capsys.readouterr().err
    assert "fixed action table cannot express" in err and "--action-table extracted" in err and not out.exists()


def test_dagger_with_an_expert_adds_rounds_it_labels_to_the_takeover_data(takeover_root, tmp_path, capsys):
    from agents.checkpoint import read_metadata

    out = tmp_path / "tank_dagger_expert.safetensors"
    assert main(["train", "tank", "dagger", "--demos", "playground/tank/pat-v0", "--demos-root", str(takeover_root),
                 "--expert", "heuristic:5", "--rounds", "1", "--opponent", "random", "--out", str(out),
                 "--eval-games", "2"]) == 0
    text = capsys.readouterr().out
    meta = read_metadata(out)
    samples = meta["training"]["samples"]
    assert f"round 1: {samples:,} samples, the clone's games W-D-L " in text
    assert re.search(rf"finished: {samples:,} ", text), text  # the summary counts what the net was trained on
    dag = meta["training"]["dagger"]
    assert dag["expert"] == "heuristic:5" and dag["rounds"] == 1 and len(dag["history"]) == 1
    assert meta["training"]["samples"] > meta["training"]["args"]["weighted_samples"] > 0  # corrections still count 3x


@pytest.mark.parametrize("levels", ["2", "4"])
def test_an_even_axis_level_count_is_refused_before_training(tmp_path, capsys, levels):
    out = tmp_path / "x.safetensors"
    assert main(["train", "tank", "bc", "--demos", "nowhere", "--axis-levels", levels, "--out", str(out)]) == 2
    assert "--axis-levels must be odd" in capsys.readouterr().err and not out.exists()


def test_dagger_from_an_expert_alone_uses_the_table_flags(tmp_path):
    from agents.checkpoint import read_metadata

    ext, fixed = tmp_path / "ext.safetensors", tmp_path / "fixed.safetensors"
    base = ["train", "tank", "dagger", "--expert", "heuristic:5", "--rounds", "0", "--opponent", "random", "--eval-games", "2"]
    assert main(base + ["--out", str(ext), "--axis-levels", "5"]) == 0
    doc = read_metadata(ext)["action_table"]  # the expert's own combinations, on the 5-level grid
    assert doc["source"] == "extracted"
    assert read_metadata(ext)["training"]["args"]["action_table"] == "extracted"
    assert main(base + ["--out", str(fixed), "--action-table", "fixed", "--max-unexpressed", "1"]) == 0
    meta = read_metadata(fixed)
    assert "action_table" not in meta and meta["training"]["args"]["action_table"] == "fixed"


def test_expert_labels_join_an_extracted_table_and_a_fixed_one_refuses_or_snaps_them(tmp_path, capsys):
    from agents.checkpoint import read_metadata
    from envs.registry import arena_class
    from playground.recorder import Recorder

    cls = arena_class("tank")
    rec = Recorder(tmp_path, "tank", "still", durable=False)  # a person who only ever sat still
    a = cls()
    a.reset(0)
    rec.begin_round(seed=0, seat=0, opponent="random")
    for _ in range(60):
        rec.record(a.observe(0), cls.controller.neutral())
    rec.end_round(a.observe(0), winner=None, end_cause="timeout")
    out = tmp_path / "x.safetensors"
    args = ["train", "tank", "dagger", "--demos", "playground/tank/still-v0", "--demos-root", str(tmp_path),
            "--expert", "heuristic:5", "--rounds", "1", "--opponent", "random", "--out", str(out), "--eval-games", "2"]
    assert main(args) == 0  # extracted: the expert's combinations join the person's one row
    assert len(read_metadata(out)["action_table"]["rows"]) > 3
    out.unlink()
    assert main(args + ["--action-table", "fixed"]) == 2
    err = capsys.readouterr().err
    assert "fixed action table cannot express" in err and "--max-unexpressed" in err and not out.exists()
    assert main(args + ["--action-table", "fixed", "--max-unexpressed", "1"]) == 0 and out.exists()  # snapped


@pytest.mark.parametrize("algo", ["bc", "dagger"])
def test_rounds_without_an_expert_is_refused_not_ignored(tmp_path, capsys, algo):
    out = tmp_path / "x.safetensors"
    assert main(["train", "tank", algo, "--demos", "nowhere", "--rounds", "5", "--out", str(out)]) == 2
    assert "--rounds counts the rounds an --expert labels" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["tank", "ppo", "--reward", "sparse"], "--reward: DQN-family options, not for ppo"),
        (["tank", "bc", "--curriculum", "--reward-anneal", "100"], "--curriculum, --reward-anneal: DQN-family options, not for bc"),
        (["tank", "dqn", "--history", "2", "--heads", "split", "--action-table", "fixed"],
         "--action-table, --history, --heads: imitation options (bc, dagger, distill), not for dqn"),
        (["tank", "ppo", "--demos-root", "/tmp", "--axis-levels", "5", "--max-unexpressed", "0.5"],
         "--demos-root, --axis-levels, --max-unexpressed: imitation options (bc, dagger, distill), not for ppo"),
        (["tank", "distill", "--keep-bot-rows", "--correction-weight", "2"],
         "--correction-weight, --keep-bot-rows: options of bc and dagger (takeover rounds), not for distill"),
        (["tank", "bc", "--bootstrap", "3"], "--bootstrap: options of distill, not for bc"),
        (["tank", "dqn", "--bootstrap", "3"], "--bootstrap: options of distill, not for dqn"),
        (["tank", "bc", "--steps", "100", "--eval-every", "10"], "--steps, --eval-every: options of the DQN family and ppo, not for bc"),
        (["tank", "distill", "--minutes", "1", "--log-dir", "tb"], "--minutes, --log-dir: options of the DQN family and ppo, not for distill"),
        (["tank", "dagger", "--preset", "seed-table3"], "--preset: options of the DQN family and ppo, not for dagger"),
        (["tank", "ppo", "--gamma", "0.7"], "--gamma: DQN-family options, not for ppo"),
        (["tank", "ppo", "--hidden", "32,8"], "--hidden: options of the DQN family and imitation"),
        (["tank", "distill", "--batch-size", "100"], "--batch-size: options of bc and dagger, not for distill"),
        (["tank", "dqn", "--epochs", "3"], "--epochs: imitation options (bc, dagger, distill), not for dqn"),
        (["tank", "bc", "--opponent", "random"], "--opponent: options of the DQN family, ppo, dagger --expert and distill, not for bc"),
        (["tank", "dagger", "--opponent", "random"], "--opponent is who the clone plays in --expert rounds"),
    ],
)
def test_flags_the_algorithm_would_ignore_are_refused(tmp_path, capsys, argv, message):
    out = tmp_path / "x.safetensors"
    extra = ["--steps", "10"] if argv[1] in ("dqn", "ppo") else ["--demos", "nowhere"]
    assert main(["train", *argv, *extra, "--out", str(out), "--no-progress"]) == 2
    assert message in capsys.readouterr().err and not out.exists()


def test_ppo_keeps_its_name(tmp_path):
    from agents.checkpoint import read_metadata

    out = tmp_path / "p.safetensors"
    assert main(["train", "tank", "ppo", "--steps", "1000", "--eval-every", "1000", "--eval-games", "2",
                 "--name", "Tiny PPO", "--out", str(out), "--no-progress"]) == 0
    assert read_metadata(out)["name"] == "Tiny PPO"


def test_an_exported_npz_trains_like_its_dataset_and_can_be_filtered_first(takeover_root, tmp_path, capsys):
    from agents.checkpoint import load_checkpoint
    from playground.demos import DatasetError, load_demonstrations

    npz = tmp_path / "pat.npz"
    assert main(["demos", "export", "playground/tank/pat-v0", "--root", str(takeover_root), "--out", str(npz)]) == 0
    want = load_demonstrations(["playground/tank/pat-v0"], "tank", takeover_root)
    got = load_demonstrations([str(npz)], "tank")
    assert [len(d) for d in got] == [len(d) for d in want]
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g.observations, w.observations)
        np.testing.assert_array_equal(g.actions, w.actions)
        for k in ("takeover", "cut", "action_index"):  # what dagger and the context history read
            np.testing.assert_array_equal(g.step_infos[k], w.step_infos[k])
    out = tmp_path / "from_npz.safetensors"
    capsys.readouterr()
    assert main(["train", "tank", "dagger", "--demos", str(npz), "--out", str(out), "--eval-games", "2"]) == 0, capsys.readouterr()
    info = load_checkpoint(out, "tank").metadata["training"]["takeover"]
    assert info["episodes"] == 5 and info["assisted_episodes"] == 3 and info["correction_rows"] > 0
    # a researcher drops the first episode with numpy and trains on the rest
    with np.load(npz) as z:
        cols = {k: z[k] for k in z.files}
    keep = cols["episode"] != 0
    per_row = [k for k, v in cols.items() if v.ndim and len(v) == len(keep) and not k.startswith("episode_")]
    filtered = {k: (v[keep] if k in per_row else v) for k, v in cols.items()}
    np.savez(tmp_path / "rest.npz", **filtered)
    rest = load_demonstrations([str(tmp_path / "rest.npz")], "tank")
    assert [len(d) for d in rest] == [len(d) for d in want[1:]]
    meta = lambda ds: [(d.episode_id, d.metadata["seed"], d.metadata["seat"]) for d in ds]  # noqa: E731
    assert meta(rest) == meta(want[1:])
    # ... or filters the per-episode columns too (one entry per episode left): the same rounds
    both = {k: (v[1:] if k.startswith("episode_") else v) for k, v in filtered.items()}
    np.savez(tmp_path / "both.npz", **both)
    assert meta(load_demonstrations([str(tmp_path / "both.npz")], "tank")) == meta(want[1:])
    # ... or renumbers the episodes: the per-episode entries follow the rows' order
    np.savez(tmp_path / "renumbered.npz", **{**both, "episode": both["episode"] - 5})
    assert meta(load_demonstrations([str(tmp_path / "renumbered.npz")], "tank")) == meta(want[1:])
    # per-episode columns that fit neither way are refused, not matched up wrongly
    np.savez(tmp_path / "odd.npz", **{**both, "episode_seat": both["episode_seat"][1:]})
    with pytest.raises(DatasetError, match="odd.npz.*different lengths"):
        load_demonstrations([str(tmp_path / "odd.npz")], "tank")
    np.savez(tmp_path / "short.npz", **{**filtered, **{k: v[2:] for k, v in filtered.items() if k.startswith("episode_")}})
    with pytest.raises(DatasetError, match="short.npz.*entries for 4 episodes numbered 1..4"):
        load_demonstrations([str(tmp_path / "short.npz")], "tank")
    # the first episodes kept or every episode renumbered, with whole per-episode columns: unclear, so refused
    np.savez(tmp_path / "ambiguous.npz", **{**filtered, "episode": filtered["episode"] - 1})
    with pytest.raises(DatasetError, match="ambiguous.npz.*numbered 0..3 but the per-episode columns .* have 5 entries"):
        load_demonstrations([str(tmp_path / "ambiguous.npz")], "tank")
    np.savez(tmp_path / "empty.npz", **{k: (v[:0] if k in per_row else v) for k, v in cols.items()})
    with pytest.raises(DatasetError, match="empty.npz.*holds no rows"):
        load_demonstrations([str(tmp_path / "empty.npz")], "tank")
    np.savez(tmp_path / "floats.npz", **{**filtered, "episode": filtered["episode"].astype(float)})
    with pytest.raises(DatasetError, match="floats.npz.*'episode' holds float64 values, not integers"):
        load_demonstrations([str(tmp_path / "floats.npz")], "tank")
    with pytest.raises(DatasetError, match="is a csv; training reads Minari datasets and npz files"):
        load_demonstrations([str(tmp_path / "x.csv")], "tank")


def test_a_bad_npz_is_refused_naming_the_file_and_what_is_wrong(demo_root, tmp_path, capsys):
    from playground.demos import DatasetError, load_demonstrations

    sumo = tmp_path / "sumo.npz"
    assert main(["demos", "export", "playground/sumo/teach-v0", "--root", str(demo_root), "--out", str(sumo)]) == 0
    with pytest.raises(DatasetError, match=r"sumo.npz.*observation features differ from tank v\d+'s \(recorded in sumo\)"):
        load_demonstrations([str(sumo)], "tank")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(sumo.read_bytes()[:2000])
    with pytest.raises(DatasetError, match="cut.npz.*not a readable npz"):
        load_demonstrations([str(cut)], "sumo")
    with np.load(sumo) as z:
        cols = {k: z[k] for k in z.files}
    np.savez(tmp_path / "uneven.npz", **{**cols, "actions": cols["actions"][:-3]})
    with pytest.raises(DatasetError, match="uneven.npz.*column 'observations' has .* rows, the actions"):
        load_demonstrations([str(tmp_path / "uneven.npz")], "sumo")
    np.savez(tmp_path / "evil.npz", **{**cols, "episode_opponent": np.array([{"x": 1}], dtype=object)})
    with pytest.raises(DatasetError, match="evil.npz.*not a readable npz"):  # object arrays need pickle: refused
        load_demonstrations([str(tmp_path / "evil.npz")], "sumo")
    shuffled = {**cols, "episode": cols["episode"][::-1].copy()}
    np.savez(tmp_path / "shuffled.npz", **shuffled)
    with pytest.raises(DatasetError, match="not grouped by episode"):
        load_demonstrations([str(tmp_path / "shuffled.npz")], "sumo")
    assert main(["train", "tank", "bc", "--demos", str(tmp_path / "nope.npz"), "--out", str(tmp_path / "x.safetensors")]) == 2
    assert "nope.npz" in capsys.readouterr().err and not (tmp_path / "x.safetensors").exists()


def test_a_nan_or_an_action_out_of_range_is_named_with_its_episode_step_and_column(demo_root, tmp_path, capsys):
    from envs.registry import arena_class

    npz = tmp_path / "tank.npz"
    assert main(["demos", "export", "playground/tank/teach-v0", "--root", str(demo_root), "--out", str(npz)]) == 0
    with np.load(npz) as z:
        cols = {k: z[k] for k in z.files}
    second = int(np.flatnonzero(cols["episode"] == 1)[0])  # the first row of the second episode
    obs = cols["observations"].copy()
    obs[second + 3, 2] = np.nan
    np.savez(tmp_path / "nan.npz", **{**cols, "observations": obs})
    out = tmp_path / "x.safetensors"
    assert main(["train", "tank", "bc", "--demos", str(tmp_path / "nan.npz"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    episode = int(cols["episode_id"][1])
    feature = arena_class("tank").features.names[2]
    assert f"nan.npz (npz) episode {episode}: observation 3 has {feature}=nan" in err and not out.exists()
    act = cols["actions"].copy()
    act[second + 5, 0] = 3.0
    np.savez(tmp_path / "wide.npz", **{**cols, "actions": act})
    assert main(["train", "tank", "bc", "--demos", str(tmp_path / "wide.npz"), "--out", str(out)]) == 2
    assert f"episode {episode}: action 5 has move_x=3, outside [-1, 1]" in capsys.readouterr().err


def test_distill_takes_the_ensembles_levels_and_features_from_the_command_line(demo_root, tmp_path, capsys):
    from agents.markov import DEFAULT_LEVELS, load_markov
    from playground.commands.train import DEFAULT_MARKOV_LEVELS

    assert DEFAULT_MARKOV_LEVELS == DEFAULT_LEVELS  # what --help says is the default
    out = tmp_path / "d.safetensors"
    assert main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--bootstrap", "0", "--levels", "4:12,2:0", "--features", "aim_error,rival_dx,rival_dy",
                 "--out", str(out), "--eval-games", "2"]) == 0
    ens = load_markov(out.with_suffix(".markov.json"), "tank")
    assert ens.levels == [(4, 12), (2, 0)] and ens.selected == ["aim_error", "rival_dx", "rival_dy"]
    printed = capsys.readouterr().out
    assert "decisions, no bootstrap, extracted action table" in printed and " x0 " not in printed
    assert "no bootstrap (--bootstrap 0): the net learnt from the demonstrations alone" in printed
    assert "features (given): aim_error, rival_dx, rival_dy" in printed
    # a coarse level before a finer one would answer for it: refused (by the parser, or by the ensemble)
    try:
        code = main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                     "--levels", "1:1,5:3", "--out", str(tmp_path / "o.safetensors")])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and "5:3 after 1:1" in err and not (tmp_path / "o.safetensors").exists()
    # more features than the arena has: refused with the count, before anything is loaded
    n = len(arena_class("shooter").features)
    assert main(["train", "shooter", "distill", "--demos", "x", "--features", "100",
                 "--out", str(tmp_path / "f.safetensors")]) == 2
    assert f"--features 100: shooter has {n} features (`playground arenas shooter` lists them); give a count up to {n}" \
        in capsys.readouterr().err
    assert main(["train", "tank", "distill", "--demos", "playground/tank/teach-v0", "--demos-root", str(demo_root),
                 "--features", "aim_eror", "--out", str(tmp_path / "e.safetensors")]) == 2
    assert "tank has no features ['aim_eror'] (`playground arenas tank` lists them)" in capsys.readouterr().err
    for bad in ("5:3,9:0", "5-3"):
        with pytest.raises(SystemExit):
            main(["train", "tank", "distill", "--demos", "x", "--levels", bad])
        assert "--levels" in capsys.readouterr().err
    assert main(["train", "tank", "bc", "--demos", "x", "--levels", "5:3"]) == 2
    assert "--levels: options of distill, not for bc" in capsys.readouterr().err
