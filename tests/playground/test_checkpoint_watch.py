"""The models folder watch that lists a newly trained bot in the open tabs (real files, no thread)."""

from __future__ import annotations

from playground.checkpoint_watch import CheckpointWatch


def test_a_new_file_is_reported_once_it_holds_still_and_a_removal_relists(tmp_path):
    calls = []
    watch = CheckpointWatch(calls.append, folders=[tmp_path])
    assert watch.check() is None and calls == []  # nothing changed
    net = tmp_path / "run.safetensors"
    net.write_bytes(b"half")
    assert watch.check() is None  # seen changing: it may still be being written
    net.write_bytes(b"half and the rest")
    assert watch.check() is None  # changed again since
    assert watch.check() == [net] and calls == [[net]]  # held still for a look: reported
    assert watch.check() is None
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    assert watch.check() is None and watch.check() is None  # other files are not watched
    net.unlink()
    watch.check()
    assert watch.check() == [] and calls[-1] == []  # gone: the lists are redrawn without it


def test_a_markov_ensemble_in_the_models_folder_is_offered_in_its_arena_and_plays(tmp_path):
    """`train shooter distill` writes NAME.markov.json beside its net: the list offers both."""
    from agents.markov import fit_markov
    from agents.bc import collect
    from agents.specs import make_policy
    from playground.opponents import menu_label, opponent_specs

    teacher, opp = make_policy("heuristic:5", "shooter"), make_policy("random", "shooter")
    o, a, _ = collect("shooter", teacher, opp, 1, seed=0, time_limit=4.0)
    fit_markov("shooter", [(o, a)], features=4).save(tmp_path / "mine.markov.json")
    (tmp_path / "notes.json").write_text("{}")  # other JSON is not a bot
    specs = opponent_specs("shooter", folders=[tmp_path])
    assert f"markov:{tmp_path / 'mine.markov.json'}" in specs and not any("notes" in s for s in specs)
    assert not any("mine" in s for s in opponent_specs("tank", folders=[tmp_path]))  # a shooter bot, in shooter only
    spec = f"markov:{tmp_path / 'mine.markov.json'}"
    assert menu_label(spec) == "mine.markov.json"
    o, a, tally = collect("shooter", make_policy(spec, "shooter"), opp, 1, seed=1, time_limit=2.0)
    assert tally["games"] == 1 and len(a) > 0


def test_an_eps_bot_named_at_serve_is_listed_with_its_share_and_only_where_its_file_plays():
    from playground.opponents import menu_label, opponent_specs

    spec = "eps:0.05:static/bots/sumo_ppo.safetensors"
    assert spec in opponent_specs("sumo", extra=(spec,))
    assert spec not in opponent_specs("tank", extra=(spec,))  # a sumo checkpoint, ε or not
    assert menu_label(spec) == f"{menu_label('static/bots/sumo_ppo.safetensors')} at ε 0.05"
    assert menu_label("eps:0.2:heuristic:5") == "heuristic:5 at ε 0.2"
