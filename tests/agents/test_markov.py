"""Markov ensemble: back-off to the finest seen level, rules when unseen, safe JSON round trip."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import torch

from agents.bc import collect, kill_death
from agents.demo_data import BCDataError
from agents.checkpoint import load_checkpoint
from agents.markov import (
    MARKOV_OPTIONS,
    MarkovEnsemble,
    MarkovError,
    MarkovPolicy,
    Rules,
    bootstrap,
    distill,
    fit_markov,
    load_markov,
    select_features,
)
from agents.specs import make_policy
from envs.shooter import ShooterArena

torch.set_num_threads(1)
ARENA = "shooter"
F = ShooterArena.features.index
A = {n: i for i, n in enumerate(ShooterArena.actions.names)}
N_F = len(ShooterArena.features)


def obs_with(**values) -> np.ndarray:
    o = np.zeros(N_F, np.float32)
    o[F["rival_distance"]] = 0.5
    for k, v in values.items():
        o[F[k]] = v
    return o


@pytest.fixture
def ensemble() -> MarkovEnsemble:
    """Two levels: aim_error in 8 bins + the last action, then aim_error in 2 bins, no history."""
    ens = MarkovEnsemble(ARENA, ["aim_error", "rival_in_sight"], levels=[(3, 1), (1, 0)])
    # episode 1: aim 0.9 (fine bin 7, coarse bin 1), always "left"
    ens.add_episode(np.stack([obs_with(aim_error=0.9, rival_in_sight=1)] * 5), np.full(5, A["left"]))
    # episode 2: aim 0.6 (fine bin 6, coarse bin 1), always "right"
    ens.add_episode(np.stack([obs_with(aim_error=0.6, rival_in_sight=1)] * 3), np.full(3, A["right"]))
    return ens


def test_backoff_answers_from_the_finest_level_that_saw_the_context(ensemble):
    pol = MarkovPolicy(ensemble, seed=0, overrides=False)
    pol.history = [A["left"]]
    assert pol.choose(obs_with(aim_error=0.9, rival_in_sight=1)) == (A["left"], 0)  # seen at the fine level
    # fine context (bin 6, last action "left") never seen -> the coarse level, which saw both actions
    picks = [pol.choose(obs_with(aim_error=0.6, rival_in_sight=1)) for _ in range(400)]
    assert {lv for _, lv in picks} == {1}
    share_left = np.mean([a == A["left"] for a, _ in picks])
    assert 0.5 < share_left < 0.75  # counts 5 : 3 -> 0.625
    pol.history = [A["right"]]
    assert pol.choose(obs_with(aim_error=0.6, rival_in_sight=1)) == (A["right"], 0)


def test_unseen_context_falls_back_to_the_rules(ensemble):
    pol = MarkovPolicy(ensemble, seed=0, overrides=False)
    # aim -0.9 is coarse bin 0: nobody saw it -> rules: the rival is clockwise, turn right
    assert pol.choose(obs_with(aim_error=-0.9, rival_in_sight=1)) == (A["turn_right"], 2)
    # aimed, rival in the fire cone and a shot is ready -> fire
    a, lv = pol.choose(obs_with(aim_error=-0.01, rival_in_sight=1, rival_in_fire_cone=1, can_fire=1))
    assert (a, lv) == (A["fire"], 2)
    # aimed, nothing to shoot: approach the rival (ahead = +y in my frame)
    assert pol.choose(obs_with(aim_error=-0.01, rival_dy=0.5, rival_dx=0.1)) == (A["up"], 2)
    assert pol.choose(obs_with(aim_error=-0.01, rival_dy=0.5, rival_dx=0.1, magazine_empty=1)) == (A["reload"], 2)
    pol.act(obs_with(aim_error=-0.9))
    assert pol.hits.tolist() == [0, 0, 1, 0]
    # without rules: blind sampling from all demonstrated actions
    blind = MarkovPolicy(ensemble, rules=False, seed=0, overrides=False)
    assert blind.choose(obs_with(aim_error=-0.9))[0] in (A["left"], A["right"])


def test_never_pushes_into_a_blocked_direction(ensemble):
    ens = MarkovEnsemble(ARENA, ["aim_error"], levels=[(3, 0), (1, 0)])
    ens.add_episode(np.stack([obs_with(aim_error=0.9)] * 4), np.full(4, A["up"]))
    ens.add_episode(np.stack([obs_with(aim_error=0.6)] * 2), np.full(2, A["left"]))
    pol = MarkovPolicy(ens, seed=0, overrides=False)
    assert pol.choose(obs_with(aim_error=0.9)) == (A["up"], 0)
    # blocked up: the fine level only knows "up" -> the coarse level, minus "up" -> "left"
    assert pol.choose(obs_with(aim_error=0.9, blocked_up=1)) == (A["left"], 1)
    # blocked up and left: nothing left to sample -> rules, which avoid both
    a, lv = pol.choose(obs_with(aim_error=0.01, rival_dy=0.5, blocked_up=1, blocked_left=1))
    assert lv == 2 and a not in (A["up"], A["left"], A["sprint_up"], A["up_fire"], A["left_fire"])
    rules = Rules(ShooterArena)
    for _ in range(50):
        o = np.random.default_rng().uniform(ShooterArena.features.low, ShooterArena.features.high).astype(np.float32)
        o[F["blocked_up"]] = o[F["blocked_right"]] = 1.0
        row = ShooterArena.actions.table[rules.act_index(o)]
        assert row[1] <= 0 and row[0] <= 0


def test_override_rules_aim_and_reload_what_table_rows_cannot_show(ensemble):
    pol = MarkovPolicy(ensemble, seed=0)
    n = len(ensemble.levels)
    pol.history = [A["left"]]
    # the fine level says "left", but the rival is in sight 0.9 * pi off the aim: turn toward it
    assert pol.choose(obs_with(aim_error=0.9, rival_in_sight=1)) == (A["turn_left"], n + 1)
    # out of sight nothing overrules the demonstration
    pol.history = [A["left"]]
    assert pol.choose(obs_with(aim_error=0.9, rival_in_sight=0))[1] != n + 1
    # an empty magazine with reserve left is reloaded, unless a reload is running or no reserve
    pol.history = [A["left"]]
    assert pol.choose(obs_with(aim_error=0.9, rival_in_sight=1, magazine_empty=1)) == (A["reload"], n + 1)
    assert pol.choose(obs_with(aim_error=0.9, magazine_empty=1, reloading=1))[1] != n + 1
    assert pol.choose(obs_with(aim_error=0.9, magazine_empty=1, reserve_empty=1))[1] != n + 1
    pol.act(obs_with(aim_error=0.9, rival_in_sight=1))
    assert pol.hits[-1] == 1


@pytest.fixture(scope="module")
def teacher_episodes():
    teacher, opp = make_policy("heuristic:5", ARENA), make_policy("heuristic:3", ARENA)
    eps = []
    for g in range(12):
        o, a, _ = collect(ARENA, teacher, opp, 1, seed=g)
        eps.append((o, a))
    return eps


def test_save_load_round_trip_behaves_the_same(teacher_episodes, tmp_path):
    ens = fit_markov(ARENA, teacher_episodes, features=6)
    assert len(ens.selected) == 6 and ens.size()[0] > ens.size()[-1] > 0
    path = ens.save(tmp_path / "m.json")
    back = load_markov(path, ARENA)
    assert back.tables == ens.tables and back.levels == ens.levels and back.selected == ens.selected
    assert back.prior == ens.prior
    p1, p2 = MarkovPolicy(ens, seed=3), MarkovPolicy(back, seed=3)
    p1.reset(7)
    p2.reset(7)
    for o in teacher_episodes[0][0][:200]:
        assert np.array_equal(p1.act(o), p2.act(o))
    trimmed = back.trim(2)
    assert trimmed.levels == back.levels[:2]


def test_bad_files_and_data_are_refused(tmp_path, teacher_episodes):
    p = tmp_path / "evil.json"
    p.write_bytes(pickle.dumps({"kind": "markov_ensemble"}))
    with pytest.raises(MarkovError, match="not valid JSON"):
        load_markov(p, ARENA)
    good = fit_markov(ARENA, teacher_episodes[:2], features=3)
    doc = good.to_dict()
    with pytest.raises(MarkovError, match="trained on shooter, not tank"):
        load_markov(good.save(tmp_path / "m.json"), "tank")
    doc["tables"][0] = {"1,2|": {"99": 1}}
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(MarkovError, match="out of range"):
        load_markov(tmp_path / "bad.json", ARENA)
    with pytest.raises(MarkovError, match="does not exist"):
        load_markov(tmp_path / "missing.json", ARENA)
    with pytest.raises(MarkovError, match="is a checkpoint, not an ensemble's JSON: play it as distilled:"):
        make_policy("markov:static/bots/soccer_bc.safetensors", "soccer")  # what train ... distill writes
    with pytest.raises(BCDataError, match="no training data"):
        fit_markov(ARENA, [])
    with pytest.raises(BCDataError, match="another arena"):
        fit_markov(ARENA, [(np.zeros((5, 25)), np.zeros((5, 6)))])


@pytest.mark.parametrize("edit,said", [
    (lambda d: d["tables"][0].update({next(iter(d["tables"][0])): {}}), "has no action counts"),
    (lambda d: d.update(min_count="many"), "min_count must be a whole number"),
    (lambda d: d.update(info=[1]), "info must be an object"),
    (lambda d: d.update(selected="self_x"), "selected must be a list of feature names"),
])
def test_a_file_that_would_fail_at_its_first_decision_is_refused_when_loaded(tmp_path, teacher_episodes, edit, said):
    doc = fit_markov(ARENA, teacher_episodes[:2], features=3).to_dict()
    edit(doc)
    (tmp_path / "m.json").write_text(json.dumps(doc))
    with pytest.raises(MarkovError, match=said):  # (an IndexError, a ValueError or a TypeError mid-game before)
        load_markov(tmp_path / "m.json", ARENA)


def test_select_features_skips_constants_and_finds_the_signal():
    rng = np.random.default_rng(0)
    obs = rng.uniform(ShooterArena.features.low, ShooterArena.features.high, (2000, N_F)).astype(np.float32)
    obs[:, F["time_left"]] = 1.0
    labels = np.where(obs[:, F["aim_error"]] > 0, A["turn_left"], A["turn_right"])
    chosen = select_features(ARENA, obs, labels, count=3)
    assert chosen[0] == "aim_error" and "time_left" not in chosen


def test_ensemble_plays_and_distils_into_a_checkpoint(teacher_episodes, tmp_path):
    ens = fit_markov(ARENA, teacher_episodes)
    r = kill_death(ARENA, MarkovPolicy(ens, seed=0), "random", 5)
    assert r["wins"] >= 3 and r["wins"] > r["losses"], r
    path = tmp_path / "distilled.safetensors"
    res, report = distill(ARENA, teacher_episodes, ensemble=ens, bootstrap_factor=1.0, hidden=(64,), epochs=3, path=path,
                          dagger_rounds=1, dagger_games=2)
    assert report["bootstrap"]["samples"] >= report["demo_samples"] > 0
    assert report["dagger"][0]["games"] == 2
    assert res.stats["samples"] == report["dagger"][0]["samples"] > report["demo_samples"] + report["bootstrap"]["samples"]
    assert load_checkpoint(path, ARENA).metadata["algorithm"] == "distilled"
    assert kill_death(ARENA, make_policy(str(path), ARENA), "random", 1)["games"] == 2


def test_fit_refuses_actions_outside_the_controls():
    act = np.zeros((5, ShooterArena.controller.size), np.float32)
    act[2, 0] = -3.0
    with pytest.raises(BCDataError, match="move_x=-3"):
        fit_markov(ARENA, [(np.zeros((5, N_F)), act)])


def test_every_arena_fits_plays_and_round_trips(arena_name, tmp_path):
    """The pipeline is arena-agnostic: rules fall back to the commonest action where the
    arena lacks aim / rival-direction features."""
    teacher, opp = make_policy("heuristic:5", arena_name), make_policy("random", arena_name)
    eps = []
    for g in range(2):
        o, a, _ = collect(arena_name, teacher, opp, 1, seed=g, time_limit=8.0)
        eps.append((o, a))
    ens = fit_markov(arena_name, eps, features=5)
    back = load_markov(ens.save(tmp_path / "m.json"), arena_name)
    pol = MarkovPolicy(back, seed=0)
    o, a, tally = collect(arena_name, pol, opp, 1, seed=5, time_limit=8.0)
    assert len(o) > 0 and tally["games"] == 1
    table = pol.table
    assert all(np.any(np.all(table == row, axis=1)) for row in a)  # every decision is a table row


def test_fit_accepts_recorded_episodes_directly(teacher_episodes):
    from types import SimpleNamespace

    recs = [SimpleNamespace(observations=np.concatenate([o, o[-1:]]), actions=a) for o, a in teacher_episodes[:3]]
    a, b = fit_markov(ARENA, recs, features=4), fit_markov(ARENA, teacher_episodes[:3], features=4)
    assert a.tables == b.tables and a.selected == b.selected


def test_an_extracted_table_rides_in_the_file_and_the_rules_find_their_rows_in_it(teacher_episodes, tmp_path):
    from agents.demo_actions import ActionTableError

    ens = fit_markov(ARENA, teacher_episodes, features=6, action_table="extracted")
    assert ens.table_source == "extracted" and list(ens.table.names) != list(ShooterArena.actions.names)
    doc = json.loads(ens.save(tmp_path / "m.json").read_text())
    assert doc["actions"] == list(ens.table.names) and doc["action_table"]["source"] == "extracted"
    back = load_markov(tmp_path / "m.json", ARENA)
    assert np.array_equal(back.table.table, ens.table.table)
    pol = MarkovPolicy(back, seed=1)
    assert np.array_equal(pol.table, ens.table.table)
    rules = pol.rules
    if rules.reload_row is not None:  # a rule row does what it is for, or the rule is off
        assert rules.table[rules.reload_row][ShooterArena.controller.names.index("reload")] == 1.0
    empty = obs_with(magazine_empty=1.0, aim_error=0.0)
    o = rules.override(empty, 0)
    assert o is None or rules.table[o][ShooterArena.controller.names.index("reload")] == 1.0
    pol.reset(0)
    for obs in teacher_episodes[0][0][:50]:
        a = pol.act(obs)
        assert any(np.array_equal(a, r) for r in ens.table.table)
    doc["action_table"]["rows"][0] = [5.0] * 6  # outside the controls
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(MarkovError, match="outside"):
        load_markov(tmp_path / "bad.json", ARENA)
    with pytest.raises(ActionTableError, match="cannot express"):
        fit_markov(ARENA, [(np.zeros((10, N_F), np.float32), np.tile([[1, 1, 0, 1, 1, 0]], (10, 1)).astype(np.float32))],
                   features=["aim_error"], action_table="fixed", max_unexpressed=0.0)


def test_a_discard_cut_starts_the_context_history_afresh():
    from types import SimpleNamespace

    from agents.markov import NO_ACTION

    T = ShooterArena.actions.table
    acts = np.stack([T[A["left"]]] * 6 + [T[A["right"]]] * 4)
    cut = np.zeros(11, bool)
    cut[1 + 6] = True  # infos row t+1 describes decision t: decision 6 follows a discard cut
    rec = SimpleNamespace(observations=np.stack([obs_with(aim_error=0.9)] * 11), actions=acts, infos={"cut": cut})
    ens = fit_markov(ARENA, [rec], features=["aim_error"], levels=[(1, 1)], action_table="fixed")
    first = {ctx: counts for ctx, counts in ens.tables[0].items() if ctx[-1] == NO_ACTION}
    assert [c.get(A["right"], 0) for c in first.values()] == [1], "the decision after the cut has no history"
    assert all(A["right"] not in c for ctx, c in ens.tables[0].items() if ctx[-1] == A["left"])


def test_decisions_someone_else_drove_join_the_context_history(ensemble):
    pol = MarkovPolicy(ensemble, seed=0)
    T = ensemble.table.table
    pol.observe_executed(obs_with(aim_error=0.9), T[A["right"]])
    assert pol.history == [A["right"]]


def test_rules_alone_play_tank_and_shooter_deterministically_and_beat_random():
    from agents.play import play_pair
    from agents.specs import PolicySpecError, valid_spec_help

    for arena in ("tank", "shooter", "tank-stationary"):  # (the stationary tanks: aiming alone)
        bot = make_policy("rules", arena)
        assert bot.spec == "rules"
        games = [g for seed in range(3) for g in play_pair(arena, bot, make_policy("random", arena), seed)]
        wins = sum(g.winner == "A" for g in games)
        assert wins >= 4 and not any(g.winner == "B" for g in games), (arena, [g.winner for g in games])
        again = [g for seed in range(3) for g in play_pair(arena, make_policy("rules", arena), make_policy("random", arena), seed)]
        assert [(g.winner, g.steps) for g in again] == [(g.winner, g.steps) for g in games]  # nothing random in it
    with pytest.raises(PolicySpecError, match="'rules' plays tank, shooter and tank-stationary: sumo has none"):
        make_policy("rules", "sumo")
    with pytest.raises(PolicySpecError, match="takes no argument"):
        make_policy("rules:x", "tank")
    assert "rules" in valid_spec_help() and "rules:..." not in valid_spec_help()


def test_distances_are_binned_from_zero_and_the_file_keeps_where_bins_start(teacher_episodes, tmp_path):
    from agents.markov import binning_low

    obs = np.concatenate([o for o, _ in teacher_episodes])
    low = binning_low(ShooterArena, obs)
    for name in ("rival_distance", "cover_distance"):  # squashed into (-1, 1), never below 0
        assert ShooterArena.features.low[F[name]] == -1.0 and low[F[name]] == 0.0
    assert low[F["aim_error"]] == -1.0  # a signed feature keeps its declared range
    shifted = obs.copy()
    shifted[0, F["rival_distance"]] = -0.2  # a squashed value below 0 in the data: the declared range
    assert binning_low(ShooterArena, shifted)[F["rival_distance"]] == -1.0
    ens = fit_markov(ARENA, teacher_episodes, features=["rival_distance", "aim_error"], levels=[(1, 0)])
    assert ens.lo.tolist() == [0.0, -1.0]
    near, far = obs_with(rival_distance=0.3), obs_with(rival_distance=0.7)
    assert ens.quantise(near)[0] == 0 and ens.quantise(far)[0] == 1  # from -1 both were in the upper bin
    doc = ens.to_dict()
    assert doc["low"] == [0.0, -1.0]
    assert load_markov(ens.save(tmp_path / "m.json"), ARENA).lo.tolist() == [0.0, -1.0]
    del doc["low"]  # a file from before: the declared lows, so it plays as it always did
    (tmp_path / "old.json").write_text(json.dumps(doc))
    assert load_markov(tmp_path / "old.json", ARENA).lo.tolist() == [-1.0, -1.0]
    doc["low"] = [0.0]
    (tmp_path / "short.json").write_text(json.dumps(doc))
    with pytest.raises(MarkovError, match="short.json.*bin lows \\[0.0\\] do not fit the 2 selected"):
        load_markov(tmp_path / "short.json", ARENA)


@pytest.mark.parametrize("levels, message", [
    ([(1, 1), (5, 3)], "5:3 after 1:1 has more bits and more history"),  # gave level_hits [7271, 0, ...]
    ([(5, 1), (4, 3)], "4:3 after 5:1 has more history"),
    ([(5, 3), (4, 2), (4, 2)], "4:2 after 4:2 repeats it"),
])
def test_levels_out_of_fine_to_coarse_order_are_refused_naming_the_pair(levels, message):
    # lookup answers from the first level that saw the context: a coarse one first silences the finer ones
    with pytest.raises(ValueError, match=message):
        MarkovEnsemble(ARENA, ["aim_error"], levels=levels)
    for ok in ([(5, 3), (4, 2), (3, 2), (2, 1), (1, 1)], [(5, 3), (5, 2), (5, 0)], [(4, 12), (2, 0)]):
        assert MarkovEnsemble(ARENA, ["aim_error"], levels=ok).levels == ok


def test_an_ensemble_saved_with_levels_out_of_order_still_loads(ensemble, tmp_path):
    """Files fitted before the order was checked play as they were fitted."""
    doc = ensemble.to_dict()
    doc["levels"], doc["tables"] = doc["levels"][::-1], doc["tables"][::-1]  # coarse first
    (tmp_path / "old.json").write_text(json.dumps(doc))
    old = load_markov(tmp_path / "old.json", ARENA)
    assert [tuple(lv) for lv in old.levels] == [(1, 0), (3, 1)]


def test_the_bootstrap_reports_its_progress_up_to_the_samples_asked(ensemble):
    calls = []
    eps, tally = bootstrap(ARENA, MarkovPolicy(ensemble, seed=0), samples=300, opponent="random",
                           progress=lambda done, total: calls.append((done, total)))
    assert len(calls) == tally["games"] and {t for _, t in calls} == {300}
    assert [d for d, _ in calls] == sorted(d for d, _ in calls) and calls[-1][0] == 300 <= tally["samples"]


def test_the_ablation_specs_play_the_ensemble_without_its_rules_or_its_overrides(teacher_episodes, tmp_path):
    from agents.markov import MarkovError

    path = tmp_path / "ens.markov.json"
    fit_markov(ARENA, teacher_episodes, features=6).save(path)
    full, alone, no_over = (make_policy(f"markov:{path}{o}", ARENA) for o in ("", ":norules", ":nooverrides"))
    assert (full.use_rules, full.use_overrides) == (True, True)
    assert (alone.use_rules, alone.use_overrides) == (False, False)
    assert (no_over.use_rules, no_over.use_overrides) == (True, False)
    assert alone.spec == f"markov:{path}:norules"  # stored apart from the full agent
    from agents.specs import spec_file

    assert spec_file(alone.spec) == spec_file(full.spec) == path  # (a refit file counts its games afresh)
    with pytest.raises(MarkovError, match=r"unknown option 'norule'; markov:PATH.json takes :norules or :nooverrides"):
        make_policy(f"markov:{path}:norule", ARENA)
    from agents.play import play_pair

    assert all(g.steps > 0 for g in play_pair(ARENA, alone, make_policy("random", ARENA), seed=0, time_limit=3.0))


def test_the_ensemble_alone_plays_its_recorded_actions_unfiltered():
    # "never push into a blocked direction" is one of 000_'s rules: :norules, the ensemble alone,
    # plays what was recorded; the agents with rules bar it (see test_never_pushes_into_a_blocked_direction)
    ens = MarkovEnsemble(ARENA, ["aim_error"], levels=[(3, 0), (1, 0)])
    ens.add_episode(np.stack([obs_with(aim_error=0.9)] * 4), np.full(4, A["up"]))
    ens.add_episode(np.stack([obs_with(aim_error=0.6)] * 2), np.full(2, A["left"]))
    blocked = obs_with(aim_error=0.9, blocked_up=1)
    alone = MarkovPolicy(ens, seed=0, **MARKOV_OPTIONS["norules"])
    no_over = MarkovPolicy(ens, seed=0, **MARKOV_OPTIONS["nooverrides"])
    assert alone.choose(blocked) == (A["up"], 0)  # the fine level's own answer, wall or not
    assert no_over.choose(blocked) == (A["left"], 1)  # the rules bar "up": the coarse level answers
