"""``playground eval`` and ``playground tournament`` end to end on the tank arena, at a tiny budget."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from playground import stats
from playground.cli import main
from playground.evaluate import SprtSpec, evaluate, make_chunks, pair_scores, run_tournament
from playground.store import Store

TIMING_KEYS = {"wall_seconds", "games_per_second", "workers", "workers_asked", "db", "match_id"}


def _eval(capsys, *argv: str) -> tuple[int, dict]:
    code = main(["eval", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_eval_json_fields_and_store(capsys, tmp_path):
    db = tmp_path / "p.sqlite3"
    code, o = _eval(capsys, "tank", "heuristic:2", "heuristic:3", "--games", "15", "--seed", "3", "--db", str(db))
    assert code == 0
    assert o["games"] == 16 and o["pairs"] == 8 and o["seeds"] == [3, 10]  # 15 rounds up to pairs
    assert o["wins"] + o["draws"] + o["losses"] == 16
    assert o["score"] == pytest.approx(stats.score_of(o["wins"], o["draws"], o["losses"]))
    assert (o["score_low"], o["score_high"]) == pytest.approx(stats.wilson_interval(o["wins"], o["draws"], o["losses"]))
    assert sum(o["pentanomial"]) == 8
    assert o["by_seat"]["seat0"]["games"] == o["by_seat"]["seat1"]["games"] == 8
    assert sum(d["wins"] for d in o["by_seat"].values()) == o["wins"]
    assert sum(o["end_causes"].values()) == 16 and sum(o["draws_by_cause"].values()) == o["draws"]
    assert o["mean_game_seconds"] > 0 and o["games_per_second"] > 0
    assert o["sprt"] is None and o["stopped_early"] is False
    with Store(db) as store:
        t = store.tally("heuristic:2", "tank", "heuristic:3")
        assert (t.wins, t.draws, t.losses) == (o["wins"], o["draws"], o["losses"])
        rows = store.games(match_id=o["match_id"])
        assert [r["seed"] for r in rows] == [s for s in range(3, 11) for _ in (0, 1)]
        assert {r["source"] for r in rows} == {"eval"}


def test_eval_says_when_the_store_already_holds_the_pairs_games_on_these_seeds(capsys, tmp_path):
    db = str(tmp_path / "p.sqlite3")
    code, first = _eval(capsys, "tank", "heuristic:2", "random", "--games", "4", "--seed", "3", "--db", db)
    assert code == 0 and first["repeated_games"] == 0
    assert main(["eval", "tank", "random", "heuristic:2", "--games", "6", "--seed", "4", "--db", db, "--json"]) == 0
    captured = capsys.readouterr()
    again = json.loads(captured.out)
    assert again["repeated_games"] == 2  # seed 4's pair, stored by the first run (the pair either way round)
    assert "already holds 2 games of random vs heuristic:2 with seeds in 4..6, the ones this run plays" in captured.err
    assert "--seed 7" in captured.err  # after the highest seed stored for the pair
    # said before the games: the warning comes ahead of the first progress line
    assert main(["eval", "tank", "random", "heuristic:2", "--games", "2", "--seed", "4", "--db", db]) == 0
    err = capsys.readouterr().err
    assert err.index("already holds") < err.index("random vs heuristic:2: ")
    code, fresh = _eval(capsys, "tank", "heuristic:2", "random", "--games", "2", "--seed", "7", "--db", db)
    assert fresh["repeated_games"] == 0


def test_a_tournament_says_before_playing_which_pairings_the_store_holds_on_its_seeds(capsys, tmp_path):
    db = str(tmp_path / "p.sqlite3")
    assert main(["eval", "tank", "random", "heuristic:2", "--games", "2", "--db", db, "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["tournament", "tank", "random", "heuristic:2", "heuristic:3", "--games", "2", "--db", db,
                 "--out", str(tmp_path / "t"), "--no-progress", "--seed", "0"]) == 0
    err = capsys.readouterr().err
    assert "the store already holds 2 games of random vs heuristic:2 with seeds in 0..0" in err and "--seed 1" in err


def test_two_evals_of_the_same_bots_started_at_once_play_different_seeds(capsys, tmp_path):
    # both read the store before either stored a game: they played one set of seeds twice, counted twice
    import subprocess
    import sys

    db = tmp_path / "p.sqlite3"
    holder = subprocess.Popen(  # another eval's process, its 50 pairs claimed, its games not stored yet
        [sys.executable, "-c", "import sys, time; from playground.store import Store; "
         "Store(sys.argv[1]).claim_new_seeds('tank', [('heuristic:2', 'random')], 50); print('claimed', flush=True); "
         "time.sleep(60)", str(db)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "claimed"
        assert main(["eval", "tank", "random", "heuristic:2", "--games", "4", "--db", str(db), "--json"]) == 0
    finally:
        holder.kill()
        holder.wait()
    captured = capsys.readouterr()
    assert json.loads(captured.out)["seeds"] == [50, 51]  # (either way round: one pairing)
    assert "seeds 50..51: a run still going plays these bots on seeds up to 49" in captured.err, captured.err
    # a claim lapses with its run: the seeds it never played are free again, after the stored ones
    code, later = _eval(capsys, "tank", "random", "heuristic:2", "--games", "2", "--db", str(db))
    assert code == 0 and later["seeds"] == [52, 52]  # (first and last)
    with Store(db) as store:
        assert store.claim_new_seeds("tank", [("random", "heuristic:3")], 3) == (0, None, None)


def test_without_seed_a_rerun_plays_the_seeds_after_the_stored_ones_so_the_tallies_count_no_copies(capsys, tmp_path):
    db = str(tmp_path / "p.sqlite3")
    code, first = _eval(capsys, "tank", "heuristic:2", "random", "--games", "4", "--db", db)
    assert code == 0 and first["seeds"] == [0, 1]
    assert main(["eval", "tank", "random", "heuristic:2", "--games", "4", "--db", db, "--json"]) == 0  # either way round
    captured = capsys.readouterr()
    again = json.loads(captured.out)
    assert again["seeds"] == [2, 3] and again["repeated_games"] == 0
    assert "seeds 2..3: the store holds games of these bots on seeds up to 1" in captured.err
    assert main(["tournament", "tank", "random", "heuristic:2", "heuristic:3", "--games", "2", "--db", db,
                 "--out", str(tmp_path / "t"), "--no-progress"]) == 0
    assert "seed 4: the store holds games of these pairings on seeds up to 3" in capsys.readouterr().err
    with Store(db) as store:
        seeds = [g["seed"] for g in store.games() if {g["a_name"], g["b_name"]} == {"random", "heuristic:2"}]
        assert sorted(seeds) == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]  # every game its own: no copy counted twice
        assert store.tally("heuristic:2", "tank", "random").games == 10
    code, fresh = _eval(capsys, "tank", "heuristic:1", "random", "--games", "2", "--db", db)  # a new pair: seed 0
    assert fresh["seeds"] == [0, 0]
    code, none = _eval(capsys, "tank", "heuristic:2", "random", "--games", "2", "--no-db")
    assert none["seeds"] == [0, 0]


def test_without_seed_after_a_run_on_the_last_seeds_the_error_says_to_give_one(capsys, tmp_path):
    db = str(tmp_path / "p.sqlite3")
    code, first = _eval(capsys, "tank", "heuristic:2", "random", "--games", "2", "--db", db, "--seed", "4294967295")
    assert code == 0 and first["seeds"] == [4294967295, 4294967295]  # (one seed per pair of games, sides swapped)
    assert main(["eval", "tank", "heuristic:2", "random", "--games", "2", "--db", db]) == 2
    err = capsys.readouterr().err
    assert "seeds up to 4294967295" in err and "give --seed S" in err, err


def test_eval_text_report(capsys, tmp_path):
    code = main(["eval", "tank", "heuristic:5", "random", "--games", "4", "--no-db"])
    out = capsys.readouterr().out
    assert code == 0
    assert "W / D / L    4 / 0 / 0" in out
    assert "Elo          n/a" in out  # a 100 % score has no finite Elo
    assert "A in seat 1" in out and "games/s" in out


def test_with_draws_the_report_gives_the_share_of_games_won_with_its_interval(capsys):
    from playground.stats import wilson

    code, o = _eval(capsys, "sumo", "static/bots/sumo_ppo.safetensors", "heuristic:5", "--games", "10", "--no-db")
    assert code == 0 and o["draws"] > 0 and o["wins"] > 0, o  # (the shipped bot draws most games and wins some)
    assert o["win_rate"] == o["wins"] / o["games"] < o["score"]
    assert (o["win_rate_low"], o["win_rate_high"]) == pytest.approx(wilson(o["wins"], o["games"]), abs=1e-4)  # (JSON rounds)
    main(["eval", "sumo", "static/bots/sumo_ppo.safetensors", "heuristic:5", "--games", "10", "--no-db"])
    out = capsys.readouterr().out
    assert f"  won          {100 * o['win_rate']:.1f}%  [" in out and "a draw no win" in out, out
    main(["eval", "tank", "heuristic:5", "random", "--games", "4", "--no-db"])
    assert "  won  " not in capsys.readouterr().out  # no draws: the score says it


def test_one_and_two_workers_play_identical_games_and_stop_at_the_same_pair(capsys, tmp_path):
    argv = ["tank", "heuristic:3", "heuristic:2", "--games", "200", "--sprt", "0,100", "--seed", "0", "--no-db"]
    code1, one = _eval(capsys, *argv, "--workers", "1")
    code2, two = _eval(capsys, *argv, "--workers", "2")
    assert {k: v for k, v in one.items() if k not in TIMING_KEYS} == {k: v for k, v in two.items() if k not in TIMING_KEYS}
    # the test decides long before 200 games, at a chunk boundary after the first chunk
    assert one["stopped_early"] and 16 < one["games"] < 200 and one["games"] % 16 == 0
    assert one["sprt"]["verdict"] == "H1" and code1 == code2 == 0
    assert one["sprt"]["llr"] >= one["sprt"]["upper"]


def test_evaluate_api_matches_across_workers_game_by_game():
    one = evaluate("tank", "heuristic:2", "heuristic:3", pairs=20, seed=11, workers=1)
    two = evaluate("tank", "heuristic:2", "heuristic:3", pairs=20, seed=11, workers=2)
    assert one.results == two.results
    assert 0 < one.summary["score"] < 1  # a mixed result, so the comparison means something


def test_sprt_exit_codes(capsys):
    code, o = _eval(capsys, "tank", "random", "heuristic:5", "--games", "100", "--sprt", "0,100", "--no-db")
    assert (code, o["sprt"]["verdict"]) == (1, "H0") and o["stopped_early"]
    code, o = _eval(capsys, "tank", "heuristic:5", "random", "--games", "2", "--sprt", "0,100", "--no-db")
    assert (code, o["sprt"]["verdict"]) == (3, "inconclusive")
    assert o["sprt"]["lower"] == pytest.approx(-2.944, abs=1e-3)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["tank", "nosuchbot", "random"], "valid: random, heuristic:1..5"),
        (["tank", "heuristic:5", "random", "--games", "0"], "--games must be at least 1"),
        (["tank", "heuristic:5", "random", "--sprt", "10,0"], "ELO0 < ELO1"),
        (["tank", "heuristic:5", "random", "--sprt", "ten"], "ELO0,ELO1"),
        (["tank", "heuristic:5", "random", "--workers", "0"], "--workers"),
        (["tank", "heuristic:5", "random", "--alpha", "0.9", "--sprt", "0,10"], "alpha"),
        (["nosucharena", "heuristic:5", "random"], "unknown arena"),
        (["tank", "heuristic:5", "random", "--alpha", "0.1"], "--alpha: an --sprt option"),
        (["tank", "heuristic:5", "random", "--style-games", "5"], "--style-games: a --style option"),
        (["tank", "heuristic:5", "random", "--db", "x.sqlite3"], "--db and --no-db contradict each other"),
    ],
)
def test_eval_user_errors_are_one_line_exit_2(capsys, argv, message):
    assert main(["eval", *argv, "--no-db"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("playground eval: error:") and err.count("\n") == 1


def test_ray_backend_needs_ray(capsys):
    pytest.importorskip("tqdm")
    try:
        import ray  # noqa: F401
    except ImportError:
        assert main(["eval", "tank", "heuristic:5", "random", "--backend", "ray", "--no-db"]) == 2
        assert 'pip install -c constraints.txt -e ".[ray]"' in capsys.readouterr().err
    else:  # pragma: no cover - ray is optional and not installed here
        pytest.skip("ray is installed")


def test_a_corrupt_store_is_a_cli_error(capsys, tmp_path):
    bad = tmp_path / "bad.sqlite3"
    bad.write_text("not sqlite at all\n" * 100)
    assert main(["eval", "tank", "heuristic:5", "random", "--games", "2", "--db", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err


def test_chunks_cover_the_seeds_in_order():
    chunks = make_chunks("tank", "a", "b", seed=5, pairs=19, chunk_pairs=8)
    assert [c.seeds for c in chunks] == [tuple(range(5, 13)), tuple(range(13, 21)), tuple(range(21, 24))]
    assert [c.index for c in chunks] == [0, 1, 2]


def test_sprt_spec_uses_pair_counts():
    run = evaluate("tank", "heuristic:2", "heuristic:3", pairs=8, seed=0)
    spec = SprtSpec(-50, 50)
    expected = stats.sprt(stats.pentanomial(pair_scores(run.results)), -50, 50)
    assert spec.test(run.results) == expected


# ---------------------------------------------------------------- tournament


def test_bradley_terry_two_players_recovers_the_elo_of_the_score():
    elo = stats.bradley_terry([[0, 75], [25, 0]], [[0, 100], [100, 0]], prior_sd_elo=1e6)
    assert elo[0] - elo[1] == pytest.approx(stats.elo_from_score(0.75), abs=0.01)
    assert sum(elo) == pytest.approx(0.0, abs=1e-9)


def test_bradley_terry_solves_the_score_equations():
    # with a negligible prior, each player's expected points equal its actual points
    points = [[0, 60, 80], [40, 0, 70], [20, 30, 0]]
    games = [[0, 100, 100], [100, 0, 100], [100, 100, 0]]
    elo = stats.bradley_terry(points, games, prior_sd_elo=1e6)
    for i in range(3):
        expected = sum(games[i][j] * stats.score_from_elo(elo[i] - elo[j]) for j in range(3) if j != i)
        assert expected == pytest.approx(sum(points[i]), abs=1e-3)
    assert elo[0] > elo[1] > elo[2]


def test_tournament_end_to_end(capsys, tmp_path):
    out, db = tmp_path / "report", tmp_path / "p.sqlite3"
    code = main(["tournament", "tank", "random", "heuristic:5", "heuristic:2", "--games", "8",
                 "--out", str(out), "--db", str(db), "--bootstrap", "50", "--json"])
    assert code == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["specs"][0] == "heuristic:5"  # ranked first
    assert rep["entered_as"] == ["random", "heuristic:5", "heuristic:2"] and rep["specs"][-1] == "random"
    assert [p["rank"] for p in rep["players"]] == [1, 2, 3]
    assert rep["games"] == 3 * 8 and rep["games_per_pairing"] == 8
    assert sum(p["elo"] for p in rep["players"]) == pytest.approx(0.0, abs=1e-6)
    for p in rep["players"]:
        assert p["elo_low"] <= p["elo"] + 1e-6 and p["elo"] <= p["elo_high"] + 1e-6
    x = rep["crosstable"]
    assert x[0][0] is None and x[0][1]["wins"] == x[1][0]["losses"]
    assert x[0][1]["score"] + x[1][0]["score"] == pytest.approx(1.0)
    assert (out / "heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "report.html").read_text()
    assert "heatmap.png" in html and "heuristic:2" in html and "Crosstable" in html
    assert json.loads((out / "results.json").read_text())["specs"] == rep["specs"]
    with Store(db) as store:
        assert len(store.games(source="tournament")) == 24
        assert store.tally("heuristic:5", "tank", "random").games == 8
    # the same --out again: refused before any game, the report kept, unless --force
    before = (out / "results.json").read_text()
    again = ["tournament", "tank", "random", "heuristic:1", "--games", "2", "--out", str(out), "--no-db", "--json"]
    assert main(again) == 2
    assert "already holds a tournament report" in capsys.readouterr().err
    assert (out / "results.json").read_text() == before
    assert main([*again, "--force"]) == 0
    assert json.loads((out / "results.json").read_text())["specs"] != rep["specs"]


def test_tournament_same_seeds_same_table_with_two_workers():
    one = run_tournament("tank", ["heuristic:2", "heuristic:3", "random"], pairs=4, seed=1, workers=1)
    two = run_tournament("tank", ["heuristic:2", "heuristic:3", "random"], pairs=4, seed=1, workers=2)
    assert one.results == two.results


# a bot that fails on some of its own seeds: late in the game, so the failing games are partly played
FLAKY_BOT = """
class Flaky:
    def reset(self, seed=None):
        self.n, self.fails = 0, seed % 3 == 0
    def act(self, obs):
        self.n += 1
        if self.fails and self.n > 20:
            raise RuntimeError("flaky bot gave up")
        return 0
make_bot = lambda arena: Flaky()
"""


def test_a_bot_that_raises_forfeits_those_games_and_the_round_robin_goes_on(capsys, tmp_path):
    bot = tmp_path / "flaky.py"
    bot.write_text(FLAKY_BOT)
    out, db = tmp_path / "report", tmp_path / "p.sqlite3"
    code = main(["tournament", "tank", f"py:{bot}", "random", "heuristic:1", "--games", "8",
                 "--out", str(out), "--db", str(db), "--bootstrap", "0", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    rep = json.loads(captured.out)
    assert rep["games"] == 3 * 8  # every pairing played out in full
    [f] = rep["forfeits"]
    assert f["spec"] == f"py:{bot}" and 0 < f["games"] < 16, f  # some of its games, not all
    assert "act raised RuntimeError: flaky bot gave up" in f["error"] and "flaky.py\", line 8" in f["error"]
    assert re.search(r"in the game on seed \d+, seat [01], (?!0\.00 )\d+\.\d\d s in", f["error"])
    flaky = next(p for p in rep["players"] if p["spec"] == f"py:{bot}")
    assert flaky["losses"] >= f["games"]  # each forfeit counts as its loss
    # the first error is said once, as it happens, with the bot's traceback
    assert captured.err.count("lost a game by its own error") == 1 and "raise RuntimeError" in captured.err
    html = (out / "report.html").read_text()
    assert "Forfeits" in html and "flaky bot gave up" in html and f"--seed {f['first_seed']}" in html
    with Store(db) as store:
        causes = [g["end_cause"] for g in store.games(source="tournament")]
    assert causes.count("forfeit") == f["games"] and len(causes) == 24
    # the replay command the report gives stops at that error
    replay = ["match", "--arena", "tank", "--p0", f"py:{bot}", "--p1", f["opponent"], "--games", "2",
              "--seed", str(f["first_seed"])]
    assert main(replay) == 2
    assert "flaky bot gave up" in capsys.readouterr().err


def test_a_bot_failing_mid_eval_ends_it_with_its_error_and_every_pair_before_it_is_reported_and_recorded(capsys, tmp_path):
    from agents.play import policy_seeds

    # fails in its 20th game, the second of pair 10 (seed 9, A in seat 1), inside the second chunk;
    # told by its reset seed, so in whichever worker process plays it
    bot = tmp_path / "late.py"
    bot.write_text(f"class Late:\n    def reset(self, seed=None):\n        self.n, self.seed = 0, seed\n"
                   f"    def act(self, obs):\n        self.n += 1\n"
                   f"        if self.seed == {policy_seeds(9)[1]} and self.n > 40:\n            raise ValueError('late failure')\n"
                   f"        return 0\nmake_bot = lambda arena: Late()\n")
    db = tmp_path / "e.sqlite3"
    assert main(["eval", "tank", f"py:{bot}", "random", "--games", "40", "--db", str(db)]) == 2
    out, err = capsys.readouterr()
    assert "18 games = 9 pairs on seeds 0..8" in out and "stopped by a bot's error" in out  # the report of those
    assert f"stopped the run after 18 games; the report above is of those, recorded in {db}" in err
    assert "act raised ValueError: late failure" in err and "in the game on seed 9" in err
    assert f"playground match --arena tank --p0 py:{bot} --p1 random --games 2 --seed 9" in err
    with Store(db) as store:
        assert len(store.games(source="eval")) == 18
    # two workers (the failing chunk in a worker process) keep the same pairs; --json says what stopped it
    assert main(["eval", "tank", f"py:{bot}", "random", "--games", "40", "--no-db", "--workers", "2", "--json"]) == 2
    out, err = capsys.readouterr()
    rep = json.loads(out)
    assert rep["games"] == 18 and rep["error"]["seed"] == 9 and "late failure" in rep["error"]["message"]
    assert rep["stopped_by_error"] is True and rep["stopped_early"] is False  # (stopped_early is the SPRT's)
    assert "not recorded (--no-db)" in err


def test_forfeits_are_the_same_with_two_workers_and_a_failing_reset_forfeits_too(tmp_path):
    bot = tmp_path / "flaky.py"
    bot.write_text(FLAKY_BOT)
    specs = [f"py:{bot}", "random", "heuristic:2"]
    one = run_tournament("tank", specs, pairs=4, seed=1, workers=1)
    two = run_tournament("tank", specs, pairs=4, seed=1, workers=2)
    assert one.results == two.results and one.forfeits() and one.forfeits() == two.forfeits()
    broken = tmp_path / "broken_reset.py"
    broken.write_text("class B:\n    def reset(self, seed=None):\n        raise ValueError('no reset')\n"
                      "    def act(self, obs):\n        return 0\nmake_bot = lambda arena: B()\n")
    t = run_tournament("tank", [f"py:{broken}", "random"], pairs=2, seed=0)
    assert [(r.winner, r.end_cause, r.steps) for r in t.results[(0, 1)]] == [("B", "forfeit", 0)] * 4
    assert "reset raised ValueError: no reset" in t.forfeits()[0]["error"]
    with pytest.raises(Exception, match="reset raised ValueError"):  # outside a tournament: the error ends the run
        run_tournament("tank", [f"py:{broken}", "random"], pairs=1, seed=0, forfeit=False)


def test_a_sweep_still_gets_an_elo_interval_that_holds_its_estimate():
    """Every pair alike (the sumo bot sweeps random): resampling the pairs alone would give a
    zero-width interval; the even pseudo pair keeps some doubt about the size of the gap."""
    t = run_tournament("sumo", ["random", "static/bots/sumo_ppo.safetensors"], pairs=5, seed=0)
    assert set(pair_scores(t.results[(0, 1)])) == {0.0}, "the premise: the bot wins every game"
    elo = t.elo(500.0)
    for (low, high), e in zip(t.elo_bootstrap(200, seed=0, prior_sd_elo=500.0), elo):
        assert high - low > 50.0 and low - 1e-6 <= e <= high + 1e-6, (low, e, high)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["tank", "random"], "at least two specs"),
        (["tank", "random", "random"], "repeated: random"),
        (["tank", "static/bots/tank_dqn.safetensors", "dqn:static/bots/tank_dqn.safetensors", "random"],
         "repeated: static/bots/tank_dqn.safetensors"),
        (["tank", "static/bots/tank_dqn.safetensors", "./static/bots/../bots/tank_dqn.safetensors"], "repeated: "),
        (["tank", "random", "heuristic:7"], "heuristic:1 .. heuristic:5"),
        (["tank", "random", "heuristic:1", "--games", "0"], "--games"),
    ],
)
def test_tournament_user_errors(capsys, tmp_path, argv, message):
    assert main(["tournament", *argv, "--no-db", "--out", str(tmp_path / "r")]) == 2
    assert message in capsys.readouterr().err


def test_same_spec_on_both_sides_is_two_independent_bots(capsys):
    """One shared object would share its RNG and rule clock between the seats."""
    import json

    from playground.cli import main

    assert main(["eval", "tank", "heuristic:3", "heuristic:3", "--games", "100", "--no-db", "--json"]) in (0, 2)
    result = json.loads(capsys.readouterr().out)
    seats = result["by_seat"]
    shares = [v["score"] for v in (seats.values() if isinstance(seats, dict) else seats)]
    assert all(0.2 < s < 0.8 for s in shares), seats


def test_style_flag_reports_distance_to_recorded_demos(tmp_path, capsys):
    import json

    from playground.cli import main

    root = tmp_path / "demos"
    assert main(["demos", "generate", "--root", str(root), "--arena", "tank", "--teacher", "heuristic:5",
                 "--opponent", "heuristic:3", "--minutes", "1", "--player", "t5", "--json"]) == 0
    capsys.readouterr()
    overall = {}
    for spec in ("heuristic:5", "random"):
        assert main(["eval", "tank", spec, "heuristic:3", "--games", "4", "--no-db", "--json", "--style",
                     "playground/tank/t5-v0", "--demos-root", str(root), "--style-games", "6"]) == 0
        style = json.loads(capsys.readouterr().out)["style"]
        assert style["datasets"] == ["playground/tank/t5-v0"] and 0.0 <= style["overall"] <= 1.0
        overall[spec] = style["overall"]
    assert overall["heuristic:5"] < overall["random"]
    assert main(["eval", "tank", "random", "heuristic:3", "--games", "2", "--no-db", "--style", "playground/tank/none-v0",
                 "--demos-root", str(root)]) == 2


def test_a_bad_style_dataset_is_refused_before_any_game(tmp_path, capsys):
    db = tmp_path / "p.sqlite3"
    assert main(["eval", "tank", "heuristic:2", "random", "--games", "4", "--db", str(db), "--json",
                 "--style", "playground/tank/typo-v0", "--demos-root", str(tmp_path / "demos")]) == 2
    captured = capsys.readouterr()
    assert "no such dataset" in captured.err and captured.out == ""
    if db.exists():  # nothing played, so nothing recorded
        with Store(db) as store:
            assert store.games(arena="tank") == []


def _interrupt_after_some_games(argv: list[str], tmp_path, sig=None) -> tuple[int, str, str]:
    """Run ``playground ARGV`` in its own process group, Ctrl-C it once its progress bar shows
    games played (or send ``sig`` to the command's own process, as ``kill PID`` does), and
    return (exit code, stdout, stderr)."""
    import os
    import re
    import signal
    import subprocess
    import sys
    import threading
    import time

    # SIGINT as a terminal gives it, even when the tests run in a background job (`cmd &` without
    # job control), whose children inherit SIGINT ignored and would play on through a Ctrl-C
    proc = subprocess.Popen([sys.executable, "-m", "playground", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    out: list[str] = []
    err: list[str] = []
    readers = [threading.Thread(target=lambda f=f, into=into: into.extend(iter(lambda: f.read(1), "")), daemon=True)
               for f, into in ((proc.stdout, out), (proc.stderr, err))]
    for r in readers:
        r.start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not re.search(r"\b([1-9]\d*)/\d+ (\[|games)", "".join(err)):
        time.sleep(0.1)
    if sig is None:
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group, pool workers too
    else:
        os.kill(proc.pid, sig)
    code = proc.wait(30)  # bounded: the pipes are drained by the readers meanwhile
    for r in readers:
        r.join(5)
    return code, "".join(out), "".join(err)


def test_ctrl_c_in_eval_reports_and_records_the_pairs_played(tmp_path):
    db = tmp_path / "e.sqlite3"
    code, out, err = _interrupt_after_some_games(
        ["eval", "tank", "random", "heuristic:1", "--games", "200000", "--time-limit", "3", "--db", str(db)], tmp_path)
    assert code == 130, err
    found = re.search(r"(\d+) games = (\d+) pairs?\b", out)
    assert found, (out, err)
    games, pairs = map(int, found.groups())
    assert "(interrupted: the pairs played before the stop)" in out
    assert 0 < games < 200000 and games == 2 * pairs
    with Store(db) as store:
        assert len(store.games(source="eval")) == games


@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigterm_stops_eval_like_ctrl_c_and_keeps_the_games_played(tmp_path, workers):
    import signal

    db = tmp_path / "e.sqlite3"
    code, out, err = _interrupt_after_some_games(
        ["eval", "tank", "random", "heuristic:1", "--games", "200000", "--time-limit", "3", "--db", str(db),
         "--workers", workers], tmp_path, sig=signal.SIGTERM)
    assert code == 143, err
    games = int(re.search(r"(\d+) games = \d+ pairs?\b", out).group(1))
    assert "(interrupted: the pairs played before the stop)" in out and games > 0
    with Store(db) as store:
        assert len(store.games(source="eval")) == games


def test_a_closed_terminal_stops_eval_and_keeps_the_games_played(tmp_path):
    import signal

    db = tmp_path / "e.sqlite3"  # (SIGHUP: the terminal closed or an SSH session dropped; the default ends it all)
    code, out, err = _interrupt_after_some_games(
        ["eval", "tank", "random", "heuristic:1", "--games", "200000", "--time-limit", "3", "--db", str(db)],
        tmp_path, sig=signal.SIGHUP)
    assert code == 129, err
    with Store(db) as store:
        games = len(store.games(source="eval"))
    assert games > 0 and games % 2 == 0  # whole pairs
    assert "Traceback" not in err
    # the output went to pipes, not the gone terminal: the report is there, as after SIGTERM
    reported = re.search(r"(\d+) games = (\d+) pairs?\b", out)  # ("1 pair" when the stop came that soon)
    assert reported and int(reported.group(1)) == games and "(interrupted: the pairs played before the stop)" in out


def test_a_closed_terminal_whose_pipe_reader_went_with_it_still_keeps_the_games(tmp_path):
    import signal
    import subprocess
    import sys
    import threading
    import time

    db = tmp_path / "e.sqlite3"  # (`eval ... | tee log` over SSH: tee goes with the session)
    proc = subprocess.Popen([sys.executable, "-m", "playground", "eval", "tank", "random", "heuristic:1", "--games",
                             "200000", "--time-limit", "3", "--db", str(db)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=tmp_path)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not re.search(r"\b([1-9]\d*)/\d+ (\[|games)", "".join(err)):
        time.sleep(0.1)
    proc.stdout.close()  # the report's reader is gone
    proc.send_signal(signal.SIGHUP)
    assert proc.wait(30) == 129, "".join(err)
    reader.join(5)
    with Store(db) as store:
        assert len(store.games(source="eval")) > 0


@pytest.mark.parametrize("command", [["eval"], ["tournament", "--out", "t"]])
def test_an_eval_or_tournament_killed_outright_keeps_the_chunks_it_finished(tmp_path, command):
    import signal
    import subprocess
    import sys
    import threading
    import time

    db = tmp_path / "e.sqlite3"  # (SIGKILL: the OOM killer, a `kill -9`; nothing of the process runs after it)
    proc = subprocess.Popen([sys.executable, "-m", "playground", command[0], "tank", "random", "heuristic:1", "--games",
                             "200000", "--time-limit", "3", "--db", str(db), *command[1:]], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, cwd=tmp_path)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 90
    played = lambda: max((int(n) for n in re.findall(r"\b(\d+)/200000", "".join(err))), default=0)  # noqa: E731
    while time.monotonic() < deadline and played() < 40:  # more than two chunks of 8 pairs
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(30) == -signal.SIGKILL
    reader.join(5)
    with Store(db) as store:
        kept = len(store.games(source=command[0]))
    assert kept >= 32 and kept % 2 == 0, (kept, "".join(err)[-300:])  # (all of them were lost, written at the end)


def test_an_eval_whose_ctrl_c_lands_in_a_finalizer_still_stops(monkeypatch, capsys):
    import cffi

    import playground.evaluate as evaluate

    ffi = cffi.FFI()

    def raise_in_a_gc_callback(exc):  # as a Ctrl-C landing in pymunk's shape finalizer (tests/agents/test_interrupts.py)
        def callback(_cdata):
            raise exc

        doomed = ffi.gc(ffi.new("int *"), callback)
        del doomed

    real_play_chunk = evaluate.play_chunk
    chunks = []

    def ctrl_c_in_a_finalizer_during_the_second_chunk(chunk, on_pair=None):
        if len(chunks) == 1:  # once some pairs are in: what a stop keeps is then reported
            raise_in_a_gc_callback(KeyboardInterrupt())
        chunks.append(chunk)
        return real_play_chunk(chunk, on_pair)

    monkeypatch.setattr(evaluate, "play_chunk", ctrl_c_in_a_finalizer_during_the_second_chunk)
    code = main(["eval", "tank", "random", "heuristic:1", "--games", "400", "--no-db", "--workers", "1"])
    out = capsys.readouterr().out
    assert code == 130, out
    assert "(interrupted: the pairs played before the stop)" in out
    assert len(chunks) < len(evaluate.make_chunks("tank", "random", "heuristic:1", 0, 200))


def test_sigterm_before_the_first_game_ends_still_exits_143(monkeypatch, capsys):
    import os
    import signal

    import playground.evaluate as evaluate

    def terminated_mid_chunk(_chunk, _on_pair=None):
        os.kill(os.getpid(), signal.SIGTERM)  # main() turns it into an interrupt, here in the main thread
        raise AssertionError("SIGTERM did not interrupt")

    monkeypatch.setattr(evaluate, "play_chunk", terminated_mid_chunk)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "20", "--no-db", "--workers", "1"]) == 143
    assert "terminated" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before  # main() gives the handler back


def _sigterm_handler_now():
    import signal

    return signal.getsignal(signal.SIGTERM)


def test_a_forked_pool_worker_does_not_keep_the_clis_sigterm_handler():
    import multiprocessing
    import signal
    from concurrent.futures import ProcessPoolExecutor

    import playground.evaluate as evaluate

    before = signal.signal(signal.SIGTERM, lambda *_: None)  # as main() installs one
    try:
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"), initializer=evaluate._init_worker) as pool:
            # the worker takes SIGTERM's default again, so terminating a broken pool ends it
            assert pool.submit(_sigterm_handler_now).result(30) == signal.SIG_DFL
    finally:
        signal.signal(signal.SIGTERM, before)


def test_eval_workers_do_not_outlive_a_parent_killed_with_sigkill(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-m", "playground", "eval", "tank", "random", "heuristic:1", "--games",
                             "200000", "--time-limit", "3", "--no-db", "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            cwd=tmp_path)
    err = ""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not re.search(r"\b[1-9]\d*/\d+ (\[|games)", err):
        err += proc.stderr.read(1)  # the progress bar shows games: the workers are busy
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    deadline = time.monotonic() + 20
    alive = True
    while alive and time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)  # anyone left in the command's process group?
            time.sleep(0.1)
        except ProcessLookupError:
            alive = False
    if alive:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not alive, "pool workers outlived their parent"


def test_ctrl_c_in_a_tournament_records_the_games_and_writes_no_report(tmp_path):
    db, out_dir = tmp_path / "t.sqlite3", tmp_path / "report"
    code, out, err = _interrupt_after_some_games(
        ["tournament", "tank", "random", "heuristic:1", "heuristic:2", "--games", "200000", "--time-limit", "3",
         "--db", str(db), "--out", str(out_dir)], tmp_path)
    assert code == 130, err
    played = int(re.search(r"interrupted after (\d+) of 600000 games; they are recorded in", err).group(1))
    assert played > 0 and not out_dir.exists()  # no half report, no empty folder left behind
    with Store(db) as store:
        assert len(store.games(source="tournament")) == played
    # what it can still say: each pairing's own results so far
    line = re.search(r"random vs heuristic:1\s+(\d+)-(\d+)-(\d+)\s+\((\d+) of 200000 games\)", out)
    assert line and sum(map(int, line.groups()[:3])) == int(line.group(4)) == played, out


def test_eval_reports_the_scoreboard_soccer_goals_for_and_against(capsys):
    """`match` counts games; the goals of a soccer evaluation come with it (static/bots/README.md quotes them)."""
    from agents.play import play_pair
    from agents.specs import make_policy

    assert main(["eval", "soccer", "heuristic:5", "random", "--games", "4", "--no-db", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    a, b = make_policy("heuristic:5", "soccer"), make_policy("random", "soccer")
    goals = [r.score for seed in (0, 1) for r in play_pair("soccer", a, b, seed)]
    assert rep["score_name"] == "goals" and rep["score_totals"] == [sum(g[0] for g in goals), sum(g[1] for g in goals)]
    assert rep["score_totals"][0] > rep["score_totals"][1]
    assert main(["eval", "soccer", "heuristic:5", "random", "--games", "4", "--no-db"]) == 0
    assert "scoreboard   goals at the end: A " in capsys.readouterr().out


def test_a_db_in_a_folder_that_does_not_exist_is_refused_not_created(tmp_path, capsys, monkeypatch):
    db = tmp_path / "no" / "such" / "x.sqlite3"
    assert main(["eval", "tank", "random", "heuristic:3", "--games", "2", "--db", str(db)]) == 2
    assert f"the folder {db.parent} does not exist" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()
    assert main(["tournament", "tank", "random", "heuristic:3", "--games", "2", "--db", str(db),
                 "--out", str(tmp_path / "t")]) == 2
    assert not (tmp_path / "no").exists()
    # ~ is the home folder, for the check and for the store alike (not a folder named "~")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    assert main(["eval", "tank", "random", "heuristic:3", "--games", "2", "--db", "~/home.sqlite3"]) == 0
    assert (tmp_path / "home.sqlite3").is_file() and not (tmp_path / "~").exists()


def test_a_bot_stuck_in_act_is_named_and_a_stop_ends_the_run_even_with_its_worker_stuck(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    slow = tmp_path / "slow.py"  # its first decision takes 7 s (the watch looks every 0.5 s from 3 s), then it plays on
    slow.write_text("import time\nfirst = [True]\ndef act(obs):\n    if first[0]:\n        first[0] = False\n"
                    "        time.sleep(7)\n    return 0\n")
    r = subprocess.run([sys.executable, "-m", "playground", "match", "--arena", "tank", "--p0", f"py:{slow}",
                        "--p1", "random", "--games", "2"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "act has run for more than 3 s, in slow.py line 6 (act), and may never" in r.stderr, r.stderr
    hang = tmp_path / "hang.py"  # never returns from its 200th decision
    hang.write_text("n = [0]\ndef act(obs):\n    n[0] += 1\n    while n[0] > 200:\n        pass\n    return 0\n")
    proc = subprocess.Popen([sys.executable, "-m", "playground", "eval", "tank", f"py:{hang}", "random", "--games", "40",
                             "--no-db", "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import threading

    chunks: list[str] = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    try:
        # the watch's line comes from a worker, 3 s into the stall
        wait_for = time.monotonic() + 60
        while "may never return" not in "".join(chunks) and time.monotonic() < wait_for and proc.poll() is None:
            time.sleep(0.1)
        err = "".join(chunks)
        assert "hang.py: act has run for more than 3 s, in hang.py line 4 (act)" in err, (proc.poll(), err)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 143  # not kept waiting by the stuck worker
    finally:
        if proc.poll() is None:
            proc.kill()


def test_an_sprt_stop_does_not_wait_on_a_worker_stuck_in_a_later_chunk(tmp_path):
    import subprocess
    import sys

    from agents.play import policy_seeds

    bot = tmp_path / "sprt_hang.py"  # heuristic:5, stuck for ever on pair 12 (the second chunk)
    bot.write_text("from agents.specs import make_policy\nclass Bot:\n    def __init__(self, arena):\n"
                   "        self.inner = make_policy('heuristic:5', arena)\n    def reset(self, seed=None):\n"
                   "        self.seed = seed\n        self.inner.reset(seed)\n    def act(self, obs):\n"
                   f"        while self.seed in {tuple(policy_seeds(12))}:\n            pass\n"
                   "        return self.inner.act(obs)\nmake_bot = Bot\n")
    r = subprocess.run([sys.executable, "-m", "playground", "eval", "tank", f"py:{bot}", "random", "--games", "200",
                        "--sprt", "0,200", "--workers", "2", "--no-db", "--json"], capture_output=True, text=True,
                       timeout=120, cwd=Path(__file__).resolve().parents[2])
    rep = json.loads(r.stdout)
    assert rep["stopped_early"] and rep["games"] == 16 and rep["sprt"]["verdict"] == "H1", r.stderr


def test_in_a_log_eval_prints_progress_lines_not_bar_redraws(tmp_path):
    """`playground eval ... 2>log`: a bar there is a stream of carriage-return redraws."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "playground", "eval", "tank", "random", "heuristic:1", "--games", "6",
                        "--no-db"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("random vs heuristic:1: ")]
    assert lines and lines[-1].startswith("random vs heuristic:1: 6/6 games, ")  # (games come by the chunk)
    assert all(re.fullmatch(r"random vs heuristic:1: [1-6]/6 games, [\d.]+ games/s", ln) for ln in lines), lines


def test_the_report_counts_the_processes_that_played_not_the_ones_asked_for(capsys):
    """--workers 64 for 4 games: one chunk, played in this process."""
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "4", "--workers", "64", "--no-db", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["workers"], out["workers_asked"]) == (1, 64)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_stop_in_the_middle_of_a_chunk_keeps_its_finished_pairs(tmp_path, workers):
    # a chunk is 8 pairs: a Ctrl-C in its third pair kept none of them, and "nothing played" was said.
    # The Ctrl-C comes from a bot's reset at the third pair's first game (in a worker too, whatever its start method)
    def bot(name: str):
        path = tmp_path / name
        path.write_text("n = [0]\nclass Bot:\n    def __init__(self, arena):\n        pass\n"
                        "    def reset(self, seed):\n        n[0] += 1\n        if n[0] == 5:\n"
                        "            raise KeyboardInterrupt\n    def act(self, obs):\n        return 0\n"
                        "def make_bot(arena):\n    return Bot(arena)\n")
        return f"py:{path}"

    shown = []
    run = evaluate("tank", bot("e.py"), "random", pairs=20, time_limit=2.0, workers=workers, progress=shown.append)
    # the two pairs before it (from a worker, its own interrupted chunk comes back with them)
    assert run.interrupted and [r.seed for r in run.results] == [0, 0, 1, 1], [r.seed for r in run.results]
    assert shown == ([2, 2] if workers == 1 else [4])  # in this process the bar moves pair by pair
    t = run_tournament("tank", [bot("t.py"), "heuristic:1", "heuristic:2"], pairs=3, time_limit=2.0, workers=workers)
    assert t.interrupted and sum(len(v) for v in t.results.values()) == 4  # the first matchup's two finished pairs


def test_a_slow_bot_is_said_to_be_slow_once_rather_than_looking_like_a_hang(tmp_path, capsys):
    slow = tmp_path / "slow.py"  # 0.3 s a decision: a 60 s round would take 9 minutes
    slow.write_text("import time\ndef act(obs):\n    time.sleep(0.3)\n    return 0\n")
    assert main(["eval", "tank", f"py:{slow}", "random", "--games", "2", "--time-limit", "0.2", "--no-db"]) == 0
    err = capsys.readouterr().err
    assert err.count("one decision took") == 1, err  # once, not every decision
    assert re.search(r"slow\.py: one decision took 0\.3\d s, and a game is a decision every 0\.033 s of play "
                     r"\(a 60 s round: 1,800\), so its games will take a while; --move-time S makes", err), err
    fast = tmp_path / "fast.py"
    fast.write_text("def act(obs):\n    return 0\n")
    assert main(["eval", "tank", f"py:{fast}", "random", "--games", "2", "--time-limit", "0.2", "--no-db"]) == 0
    assert "one decision took" not in capsys.readouterr().err


def test_games_under_a_shorter_round_or_a_move_clock_are_tallied_and_rated_apart(tmp_path, capsys):
    db = ["--db", str(tmp_path / "c.sqlite3")]
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "2", "--time-limit", "0.5", *db]) == 0
    err = capsys.readouterr().err
    assert "note: these games play under rounds of 0.5 s, not the arena's own conditions; the tallies and the ladder " \
           "count them apart (`playground tallies --conditions time_limit=0.5`" in err, err
    assert main(["tournament", "tank", "random", "heuristic:1", "--games", "2", "--move-time", "1", "--out",
                 str(tmp_path / "t"), *db]) == 0
    assert "these games play under a 1 s move clock" in capsys.readouterr().err
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "4", "--seed", "9", *db]) == 0  # the arena's own
    assert "these games play under" not in capsys.readouterr().err
    assert main(["eval", "tank", "random", "heuristic:1", "--games", "2", "--time-limit", "0.5", "--no-db"]) == 0
    assert "these games play under" not in capsys.readouterr().err  # nothing recorded: nothing to say
    with Store(tmp_path / "c.sqlite3") as store:
        assert [g["conditions"] for g in store.games()] == ["time_limit=0.5"] * 2 + ["move_time=1"] * 2 + [""] * 4
        assert store.tally("random", "tank", "heuristic:1").games == 4  # the arena's own games only ...
        assert store.tally("random", "tank", "heuristic:1").other_conditions == 4  # ... the others said apart
        assert store.tally("random", "tank", "heuristic:1", conditions="time_limit=0.5").games == 2
    assert main(["tallies", *db, "--json", "--conditions", "time_limit=0.5"]) == 0
    assert [t["games"] for t in json.loads(capsys.readouterr().out)["tallies"]] == [2]
    assert main(["tallies", *db]) == 0
    text = capsys.readouterr().out
    assert "tank: random vs heuristic:1: 4 games" in text  # (said below the table, with the options that show them)
    assert "`--conditions move_time=1` or `--conditions time_limit=0.5` tallies them" in text
    assert main(["leaderboard", "tank", *db, "--conditions", "move_time=1"]) == 0
    assert "`--conditions ''` or `--conditions time_limit=0.5` rates them" in capsys.readouterr().out
    assert main(["tallies", *db, "--conditions", "time_limit=9"]) == 0  # none such: no row of zeros, the others said
    text = capsys.readouterr().out
    assert text.startswith("no games in") and "under rounds of 9 s" in text and "tank: random vs heuristic:1: 8 games" in text
    assert main(["leaderboard", "tank", *db, "--conditions", "move_time=1", "--json"]) == 0
    assert {r["name"]: r["games"] for r in json.loads(capsys.readouterr().out)["ratings"]} == {"random": 2, "heuristic:1": 2}
    with pytest.raises(SystemExit) as usage:
        main(["tallies", *db, "--conditions", "time_limit=often"])
    assert usage.value.code == 2 and "time_limit must be a positive number of seconds" in capsys.readouterr().err


def test_two_bots_failing_on_one_decision_draw_and_both_are_named(tmp_path):
    # seat 0 was asked first, so it alone lost every such game: "2-0-2" for two broken bots
    from agents.play import DOUBLE_FORFEIT, play_pair

    nan = tmp_path / "nan.py"  # (its error has a " | " in it: each side's error is kept apart, not split from one string)
    nan.write_text("def act(obs):\n    raise ValueError('bad | mask')\n")
    shape = tmp_path / "shape.py"
    shape.write_text("def act(obs):\n    return [0.0]\n")
    games = play_pair("tank", f"py:{nan}", f"py:{shape}", 0, forfeit=True, time_limit=2.0)
    assert [(g.winner, g.end_cause) for g in games] == [(None, DOUBLE_FORFEIT)] * 2
    assert all("nan.py" in g.error and "shape.py" in g.error for g in games)
    t = run_tournament("tank", [f"py:{nan}", f"py:{shape}", "random"], pairs=1, time_limit=2.0)
    lost = {f["spec"]: f["games"] for f in t.forfeits()}
    assert lost == {f"py:{nan}": 4, f"py:{shape}": 4}, lost  # 2 double forfeits each, 2 forfeits to random each
    from playground.evaluate import forfeits_of

    errors = {f["side"]: f["error"] for f in forfeits_of(games, "nan", "shape")}
    assert "bad | mask" in errors["A"] and "shape.py" in errors["B"] and "bad | mask" not in errors["B"], errors
    totals = {spec: (row["wins"], row["draws"], row["losses"]) for spec, row in zip(t.specs, t.totals())}
    assert totals[f"py:{nan}"] == totals[f"py:{shape}"] == (0, 2, 2) and totals["random"] == (4, 0, 0), totals
    with pytest.raises(Exception, match="nan"):  # without forfeits the first bot's error still ends the run
        play_pair("tank", f"py:{nan}", f"py:{shape}", 0, time_limit=2.0)


def test_a_stop_while_a_finished_chunk_is_written_stores_it_once_and_counts_it(tmp_path):
    # a Ctrl-C landing as the write commits used to leave the chunk uncounted, so the run's end
    # stored it again: 96 games in the store for an eval that reported 80
    import os
    import signal

    from agents.play import play_pair
    from playground.commands.eval import GamesAsTheyFinish

    results = [r for seed in (0, 1) for r in play_pair("tank", "random", "heuristic:1", seed, time_limit=1.0)]
    with Store(tmp_path / "s.sqlite3") as store:
        store._conn.set_trace_callback(lambda sql: sql.startswith("COMMIT") and os.kill(os.getpid(), signal.SIGINT))
        recorded = GamesAsTheyFinish(store, "tank", "eval", "time_limit=1")
        with pytest.raises(KeyboardInterrupt):
            recorded.add(("random", "heuristic:1"), "random", "heuristic:1", (None, None), results)
        store._conn.set_trace_callback(None)
        assert recorded.rest(("random", "heuristic:1"), results) == []  # nothing left to store at the end
        assert len(store.games()) == 4


def test_a_tournament_names_every_bot_that_cannot_be_built_and_skip_broken_plays_the_rest(tmp_path, capsys):
    (tmp_path / "carol.py").write_text("def act(obs:\n")  # a syntax error
    (tmp_path / "dan.py").write_text("import nothing_here\n")  # a failing import
    (tmp_path / "ok.py").write_text("def act(obs):\n    return 7\n")
    specs = [f"py:{tmp_path / n}.py" for n in ("carol", "dan", "ok")] + ["random"]
    assert main(["tournament", "tank", *specs, "--games", "2", "--no-db", "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "2 bots cannot play tank (--skip-broken plays the others)" in err
    assert f"  {specs[0]}: carol.py line 1:" in err and f"  {specs[1]}: running dan.py raised ModuleNotFoundError" in err
    assert not (tmp_path / "r").exists()  # nothing played, no report
    assert main(["tournament", "tank", *specs, "--games", "2", "--no-db", "--out", str(tmp_path / "r"), "--no-progress",
                 "--skip-broken"]) == 0
    said = capsys.readouterr()
    assert f"playground tournament: left out {specs[0]}: carol.py line 1:" in said.err
    assert "Left out (could not be built, --skip-broken):" in said.out
    rep_specs = json.loads((tmp_path / "r" / "results.json").read_text())["specs"]
    assert f"play the winner in the browser: playground serve --arena tank --opponent {rep_specs[0]}" in said.out
    rep = json.loads((tmp_path / "r" / "results.json").read_text())
    assert [b["spec"] for b in rep["left_out"]] == specs[:2] and sorted(rep["specs"]) == sorted(specs[2:])
    assert "<h2>Left out</h2>" in (tmp_path / "r" / "report.html").read_text()


def test_a_tournament_spec_with_a_wildcard_enters_every_file_it_matches(tmp_path, capsys):
    for student, row in (("alice", 7), ("bob", 0)):
        (tmp_path / student).mkdir()
        (tmp_path / student / "bot.py").write_text(f"def act(obs):\n    return {row}\n")
        (tmp_path / student / "helpers.py").write_text("X = 1\n")  # not a bot: the pattern names bot.py
    assert main(["tournament", "tank", f"py:{tmp_path}/*/bot.py", "random", "--games", "2", "--no-db",
                 "--out", str(tmp_path / "r"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert sorted(rep["entered_as"]) == sorted([f"py:{tmp_path / 'alice' / 'bot.py'}", f"py:{tmp_path / 'bob' / 'bot.py'}",
                                                "random"])
    assert main(["tournament", "tank", f"py:{tmp_path}/*/nobot.py", "random", "--no-db"]) == 2
    assert "no file matches" in capsys.readouterr().err


def test_mute_bots_drops_what_a_bot_prints_in_workers_too(tmp_path, capfd, monkeypatch):
    from agents.bot_calls import MUTE_ENV

    monkeypatch.setenv(MUTE_ENV, "")  # (restored after the test: --mute-bots sets it for the process)
    # (capfd: the worker processes write to the file descriptors, which capsys does not see)
    chatty = tmp_path / "chatty.py"
    chatty.write_text("def act(obs):\n    print('CHATTY', obs[0])\n    return 7\n")
    spec = f"py:{chatty}"
    assert main(["match", "--arena", "tank", "--p0", spec, "--p1", "random", "--games", "2", "--time-limit", "1", "--json"]) == 0
    said = capfd.readouterr()
    assert "CHATTY" in said.err and "CHATTY" not in said.out  # to stderr by default
    assert main(["eval", "tank", spec, "random", "--games", "40", "--time-limit", "0.5", "--no-db", "--workers", "2",
                 "--mute-bots", "--json"]) == 0  # (more than one chunk of pairs: the worker processes play)
    said = capfd.readouterr()
    out = json.loads(said.out)
    assert "CHATTY" not in said.err and out["games"] == 40 and out["workers"] == 2
