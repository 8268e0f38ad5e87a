"""Blind sessions: the counterbalanced schedule, stored answers and their Wilson shares, and
real sessions (headless ``tick()``) that hide the opponent and wait for the answer."""

from __future__ import annotations

import itertools
import json
from collections import Counter

import pytest

from envs.registry import arena_class
from playground.blind import PERSON, BlindError, BlindRun, neutral_labels, schedule, summarize, williams_square
from playground.pilot import KeyMap, PilotInput
from playground.session import Session
from playground.store import Store


@pytest.fixture
def store(tmp_path):
    st = Store(tmp_path / "blind.sqlite3")
    yield st
    st.close()


# ---------------------------------------------------------------- schedule


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_williams_square_is_latin_and_carry_over_balanced(n):
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for r in rows:
        assert sorted(r) == list(range(n))
    for col in range(n):  # every symbol equally often in every position
        assert Counter(r[col] for r in rows) == {s: len(rows) // n for s in range(n)}
    pairs = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    expect = len(rows) * (n - 1) // (n * (n - 1))
    assert pairs == {p: expect for p in itertools.permutations(range(n), 2)}  # each ordered pair as often


def test_two_opponents_play_abba():
    plan = schedule(["random", "heuristic:1"], 2, seed=3)
    assert plan in (["random", "heuristic:1", "heuristic:1", "random"], ["heuristic:1", "random", "random", "heuristic:1"])


@pytest.mark.parametrize("entries,k", [(["a", "b", "c"], 6), (["a", "b", "c", "d"], 4), (["a", "b", "c", "d"], 8), (["a", "b"], 3)])
def test_schedule_balance(entries, k):
    n = len(entries)
    plan = schedule(entries, k, seed=11)
    assert len(plan) == n * k
    assert Counter(plan) == {e: k for e in entries}
    blocks = [plan[i:i + n] for i in range(0, len(plan), n)]
    assert all(sorted(b) == sorted(entries) for b in blocks)  # each block plays everyone once
    square = len(williams_square(n))
    if k % square == 0:  # whole passes over the square: every entry in every position equally often
        for pos in range(n):
            assert Counter(b[pos] for b in blocks) == {e: k // n for e in entries}


def test_schedule_is_seeded():
    entries = ["random", "heuristic:1", "heuristic:3", PERSON]
    assert schedule(entries, 4, seed=7) == schedule(entries, 4, seed=7)
    assert len({tuple(schedule(entries, 4, seed=s)) for s in range(10)}) > 1


@pytest.mark.parametrize("entries,k,words", [
    (["random"], 2, "at least 2"),
    (["random", "random"], 2, "repeated: random"),
    (["random", "heuristic:1"], 0, "rounds per opponent"),
])
def test_schedule_rejects_bad_setups(entries, k, words):
    with pytest.raises(BlindError, match=words):
        schedule(entries, k, seed=0)


def test_labels_follow_first_appearance():
    assert neutral_labels(["x", "y", "x", "z"]) == {"x": "Opponent A", "y": "Opponent B", "z": "Opponent C"}


def test_bad_spec_fails_at_the_start_naming_it(store):
    with pytest.raises(BlindError, match="no_such_bot"):
        BlindRun(["random", "no_such_bot"], 1, arena="tank", player="ann", store=store)
    assert store.blind_sessions() == []


# ---------------------------------------------------------------- answers and summary (real SQLite)


def _play_out(run: BlindRun, guesses: dict[str, list[str]]):
    """Finish every scheduled round (a draw each) and answer from ``guesses[entry]`` in turn."""
    left = {e: list(g) for e, g in guesses.items()}
    while not run.complete:
        e = run.entry
        if e == PERSON and run.guest is None:
            run.guest = (None, "bob")
        run.finish_round(outcome="draw", player="ann", game_id=None)
        run.answer(run.question, left[e].pop(0))


def test_bot_taken_for_a_person_share_and_wilson_from_the_store(store):
    run = BlindRun(["random", "heuristic:1"], 5, arena="tank", player="ann", store=store, seed=1)
    # 7 of the 10 bot rounds are taken for a person: the Wilson bar, [0.397, 0.892]
    _play_out(run, {"random": ["human"] * 4 + ["bot"], "heuristic:1": ["human"] * 3 + ["bot"] * 2})
    s = run.summary()
    assert (s.rounds, s.answered) == (10, 10)
    b = s.bot_taken_for_person
    assert (b.k, b.n) == (7, 10)
    assert (round(b.low, 3), round(b.high, 3)) == (0.397, 0.892)
    assert s.human_accuracy is None
    assert (s.accuracy.k, s.accuracy.n) == (3, 10)
    per = {o.truth_name: o for o in s.opponents}
    assert per["random"].bot_taken_for_person.k == 4 and per["random"].rounds == 5
    assert per["heuristic:1"].said_human == 3 and per["heuristic:1"].draws == 5
    # what is stored: truth, label, round, player, session id; the reveal maps labels back
    rows = store.blind_rounds(run.id)
    assert [r["round"] for r in rows] == list(range(1, 11))
    assert [r["truth_name"] for r in rows] == run.plan
    assert all(r["player"] == "ann" and r["guess"] in ("human", "bot") for r in rows)
    (sess,) = store.blind_sessions()
    assert sess["schedule"] == run.plan and sess["reveal"] == {v: k for k, v in run.labels.items()}
    assert summarize(rows, blind_id=run.id, labels=run.labels) == s  # the CLI's path gives the same numbers


def test_a_session_that_asked_nothing_reveals_scores_not_turing_test_shares(store, tmp_path, capsys):
    from playground.blind import summary_markdown
    from playground.cli import main

    run = BlindRun(["random", "heuristic:1"], 2, arena="tank", player="ann", store=store, seed=0, ask=False)
    outcomes = {"random": ["win", "draw"], "heuristic:1": ["loss", "loss"]}
    for _ in range(4):
        e = run.seat()[0].name
        run.finish_round(outcome=outcomes[e].pop(0), player="ann", game_id=None)
    md = summary_markdown(run.summary(), label=str)
    assert "no human-or-bot answers" in md and "Bot taken for a person" not in md and "said human" not in md
    assert "| 1-1-0 | 75% (20–97%) |" in md and "| 0-0-2 | 0% (0–66%) |" in md
    asked = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    asked.seat()
    asked.finish_round(outcome="win", player="ann", game_id=None)
    asked.answer(asked.question, "bot")
    shown = summary_markdown(asked.summary())
    assert "Answers right: 1 of 1" in shown and "All answers" not in shown and "said human" in shown
    assert main(["blind", "report", "--db", str(store.path), "--session", run.id[:8]]) == 0
    out = capsys.readouterr().out
    assert "no human-or-bot answers" in out and "bot taken for a person" not in out
    assert "(seed 0)" in out  # rounds with no game row here: no conditions to name
    assert "W-D-L 1-1-0  score 75% (20–97%)" in out and "said human" not in out


def test_person_rounds_give_accuracy(store):
    run = BlindRun(["random", PERSON], 2, arena="tank", player="ann", store=store, seed=2)
    _play_out(run, {"random": ["human", "bot"], PERSON: ["human", "bot"]})
    s = run.summary()
    assert (s.human_accuracy.k, s.human_accuracy.n) == (1, 2)
    assert (s.bot_taken_for_person.k, s.bot_taken_for_person.n) == (1, 2)
    person = next(o for o in s.opponents if o.truth_kind == "human")
    assert person.truth_name == "bob" and person.bot_taken_for_person is None


def test_bad_answers_are_refused_and_lose_nothing(store):
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    run.finish_round(outcome="win", player="ann", game_id=None)
    with pytest.raises(BlindError, match="one of human, bot"):
        run.answer(1, "robot")
    with pytest.raises(BlindError, match="round 2 .* not been played"):
        run.answer(2, "bot")
    run.answer(1, "bot")
    with pytest.raises(BlindError, match="already answered"):
        run.answer(1, "human")
    assert [r["guess"] for r in store.blind_rounds(run.id)] == ["bot"]


# ---------------------------------------------------------------- real sessions


class Events:
    def __init__(self):
        self.seen: list[tuple[str, dict]] = []

    def on_frame(self, session, state):
        pass

    def on_event(self, session, kind, data):
        self.seen.append((kind, data))


def _session(store, opponent="heuristic:2"):
    pilot = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s = Session("tank", opponent=opponent, pilot=pilot, player="ann", store=store, seed=0,
                round_seconds=1.0, countdown=0.05, result_seconds=0.05, best_of=3)
    ev = Events()
    s.viewers.append(ev)
    return s, ev


def _tick_until(s, cond, limit=20000):
    for _ in range(limit):
        if cond():
            return
        s.tick()
    raise AssertionError("condition not reached")

def _blind_with_bob(store):
    """A session with bob joined in seat 1, then a one-round-each blind run of him and random."""
    s, _ = _session(store)
    run = BlindRun([PERSON, "random"], 1, arena="tank", player="ann", store=store, seed=0, ask=False)
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(guest, "bob")
    s.start_blind(run)
    return s, run, guest



def test_a_blind_session_turns_takeover_off_and_links_its_own_rounds_game_rows(store):
    s, ev = _session(store)
    _tick_until(s, lambda: len(s.round_results) >= 1)  # one ordinary round: game 1
    assert s.set_assist("heuristic:1") is None  # "Bot drives me" left on when the session starts
    s.tick()
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=5)
    s.start_blind(run)
    _tick_until(s, lambda: run.question is not None)
    assert not s.seats[0].assisted and ("assist", {"spec": None}) in ev.seen
    linked = [r["game_id"] for r in store.blind_rounds(run.id)]
    games = {g["id"]: g for g in store.games(arena="tank")}
    assert linked and all(games[g]["b_name"] in ("random", "heuristic:1") and g != 1 for g in linked), (linked, games)


def test_a_friend_who_joined_during_a_blind_session_leaves_to_the_bot_from_before(store):
    s, _ = _session(store, opponent="random")
    run = BlindRun([PERSON, "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    s.tick()
    s.blind_guest(PilotInput(KeyMap("tank", arena_class("tank").controller)), "bob")
    s.tick()
    s.stop_blind()  # bob stays: human vs human
    s.tick()
    assert (s.seats[1].kind, s.seats[1].name) == ("pilot", "bob")
    s.blind_guest(None)
    s.tick()
    s.tick()
    assert (s.seats[1].kind, s.seats[1].name) == ("bot", "random")


def test_session_hides_the_opponent_waits_for_answers_and_records_the_truth(store):
    s, ev = _session(store)
    run = BlindRun(["random", "heuristic:1"], 2, arena="tank", player="ann", store=store, seed=5)
    s.start_blind(run)
    seen_seat1 = []
    while not run.complete:
        _tick_until(s, lambda: s.phase == "playing" or run.question is not None)
        if run.question is None:
            seen_seat1.append(s.seats[1].name)
            _tick_until(s, lambda: run.question is not None)
        q = run.question
        for _ in range(120):  # two seconds of game time: the next round waits for the answer
            s.tick()
        assert s.phase in ("round_over", "match_over") and run.question == q
        snap = s.snapshot()
        if not run.complete:
            assert snap["blind"]["question"] == q and "answer" in snap["blind"]["waiting"]
        run.answer(q, "human" if q % 2 else "bot")
    assert seen_seat1 == run.plan  # the schedule decided seat 1 each round
    # every round recorded under the true opponent and linked to its blind row
    rows = store.blind_rounds(run.id)
    games = {g["id"]: g for g in store.games(arena="tank")}
    assert [games[r["game_id"]]["b_name"] for r in rows] == run.plan
    assert store.blind_game_ids() == {r["game_id"] for r in rows}
    # nothing the session told its viewers named a hidden bot, until the end
    text = json.dumps([d for _, d in ev.seen])
    for name in ("random", "heuristic:1"):
        assert name not in text
    assert [d["state"] for k, d in ev.seen if k == "blind"] == ["started", "over"]
    assert s.blind is None and s.phase == "match_over" and s.seats[1].name == "heuristic:2"  # back to the old opponent
    assert run.summary().bot_taken_for_person.n == 4
    assert s.best_of == 4  # the HUD shows the blind result until the next match, which is best of 3 again
    s.rematch()
    s.tick()
    assert s.best_of == 3 and s.round_index == 1 and s.opponent == "heuristic:2"


def test_a_checkpoint_rewritten_during_a_blind_session_is_reloaded_and_each_round_stamped_with_what_played(
        store, tmp_path, capsys):
    import shutil
    from pathlib import Path

    from agents.checkpoint import update_metadata
    from playground.bot_versions import file_version

    live = tmp_path / "live.safetensors"
    shutil.copy(Path(__file__).resolve().parents[2] / "static/bots/tank_dqn.safetensors", live)
    first = file_version(str(live))
    s, _ev = _session(store)
    run = BlindRun([str(live), "random"], 2, arena="tank", player="ann", store=store, seed=5, ask=False)
    loaded = run.policies[str(live)]
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing")
    update_metadata(live, {"name": "retrained"})  # as `train --force` into the same file, mid-session
    while not run.complete:
        _tick_until(s, lambda: run.complete or s.phase == "playing")
        if not run.complete:
            _tick_until(s, lambda: s.phase != "playing")
    stamps = [g["b_version"] for g in store.games(arena="tank") if g["b_name"] == str(live)]
    # round 1 was under way when the file changed: it played the old net, every later round the new
    new = file_version(str(live))
    assert stamps == [first if i == 0 else new for i, e in enumerate(run.plan) if e == str(live)] and new != first
    assert run.policies[str(live)] is not loaded  # the schedule's later rounds play the new file
    from playground.cli import main

    assert main(["blind", "report", "--db", str(store.path), "--session", run.id[:8]]) == 0
    assert "; rounds of 1 s)" in capsys.readouterr().out  # the session's header names its server's short rounds


def test_a_python_bot_edited_during_a_blind_session_stamps_its_later_rounds_with_the_new_version(store, tmp_path):
    import os

    from playground.bot_versions import file_version

    bot = tmp_path / "mine.py"
    bot.write_text("def act(observation):\n    return 7\n")
    spec = f"py:{bot}"
    first = file_version(spec)
    s, _ev = _session(store)
    run = BlindRun([spec, "random"], 2, arena="tank", player="ann", store=store, seed=4, ask=False)
    assert run.plan == ["random", spec, spec, "random"]  # its two rounds both after the edit: the second took the old stamp
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing")
    before = bot.stat().st_mtime_ns
    bot.write_text("def act(observation):\n    return 0\n")  # edited mid-session: it reloads between rounds
    os.utime(bot, ns=(before + 10**9, before + 10**9))
    new = file_version(spec)
    while not run.complete:
        _tick_until(s, lambda: run.complete or s.phase == "playing")
        if not run.complete:
            _tick_until(s, lambda: s.phase != "playing")
    stamps = [g["b_version"] for g in store.games(arena="tank") if g["b_name"] == spec]
    assert stamps == [first if i == 0 else new for i, e in enumerate(run.plan) if e == spec] and new != first


def test_public_state_names_no_opponent(store):
    s, _ = _session(store)
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing")
    pub = json.dumps(s.snapshot()["blind"])
    assert "Opponent A" in pub and "random" not in pub and "heuristic" not in pub
    a, b = run.labels["random"], run.labels["heuristic:1"]
    assert run.scrub("random controls: heuristic:1 failed") == f"{a} controls: {b} failed"


def test_person_round_waits_for_a_joined_tab_then_seats_it(store):
    s, _ = _session(store)
    run = BlindRun([PERSON, "random"], 1, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    person_first = run.plan[0] == PERSON
    if not person_first:  # play the bot round first
        _tick_until(s, lambda: run.question is not None)
        run.answer(1, "bot")
    for _ in range(300):
        s.tick()
    assert s.phase == "round_over" and "join code" in run.waiting()
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.blind_guest(guest, "bob")
    _tick_until(s, lambda: s.phase == "playing")
    assert s.seats[1].kind == "pilot" and s.seats[1].pilot is guest
    _tick_until(s, lambda: run.question is not None)
    run.answer(run.question, "human")
    if person_first:
        _tick_until(s, lambda: run.question is not None)
        run.answer(2, "bot")
    assert run.complete
    person = next(r for r in store.blind_rounds(run.id) if r["truth_kind"] == "human")
    assert person["truth_name"] == "bob" and person["guess"] == "human"
    assert store.games()[person["game_id"] - 1]["b_name"] == "human:bob"
    assert run.summary().human_accuracy.k == 1
    assert s.seats[1].kind == "pilot"  # the person is still joined: human vs human afterwards


def test_switching_opponent_ends_the_blind_session(store):
    s, ev = _session(store)
    run = BlindRun(["random", "heuristic:1"], 2, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing")
    assert s.set_opponent("heuristic:4") is None
    s.tick()
    assert s.blind is None and s.seats[1].name in ("heuristic:4", "heuristic:2")
    assert ("blind", {"state": "stopped", "id": run.id}) in ev.seen


# ---------------------------------------------------------------- the CLI view


def _stored_run(path, seed=1):
    with Store(path) as st:
        run = BlindRun(["random", "heuristic:1"], 5, arena="tank", player="ann", store=st, seed=seed)
        _play_out(run, {"random": ["human"] * 4 + ["bot"], "heuristic:1": ["human"] * 3 + ["bot"] * 2})
        return run


def test_cli_report_gives_the_reveal_and_wilson(tmp_path, capsys):
    from playground.cli import main

    db = tmp_path / "cli.sqlite3"
    run = _stored_run(db)
    assert main(["blind", "report", "--db", str(db), "--session", run.id[:8]]) == 0
    out = capsys.readouterr().out
    assert "bot taken for a person: 7 of 10 (70%, 95% CI 40–89%)" in out
    assert f"{run.labels['random']:<11} was random" in out and "said human 4 of 5" in out
    assert out.count("  round ") == 10
    _stored_run(db, seed=2)
    assert main(["blind", "report", "--db", str(db), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["sessions"]) == 2
    overall = data["overall"]["bot_taken_for_person"]
    assert (overall["k"], overall["n"]) == (14, 20) and overall["share"] == 0.7
    per = {o["label"]: o["said_human"] for o in data["overall"]["opponents"]}
    assert per == {"bot:random": 8, "bot:heuristic:1": 6}


def _stored_run_under(path, arena: str, conditions: str, seed: int) -> BlindRun:
    """A session whose every round is a draw stored as a game under ``conditions``, all bots said human."""
    with Store(path) as st:
        run = BlindRun(["random", "heuristic:1"], 2, arena=arena, player="ann", store=st, seed=seed)
        while not run.complete:
            game = st.record_round(player="ann", arena=arena, opponent=run.policies[run.entry].spec, outcome="draw",
                                   conditions=conditions)
            run.finish_round(outcome="draw", player="ann", game_id=game)
            run.answer(run.question, "human")
        return run


def test_cli_report_pools_sessions_only_within_one_arena_and_one_set_of_conditions(tmp_path, capsys):
    from playground.cli import main

    db = tmp_path / "cli.sqlite3"
    own = [_stored_run_under(db, "tank", "", seed) for seed in (1, 2)]
    short = [_stored_run_under(db, "tank", "time_limit=5", seed) for seed in (3, 4)]
    sumo = _stored_run_under(db, "sumo", "", 5)
    assert main(["blind", "report", "--db", str(db), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    pools = {(p["arena"], p["conditions"]): p for p in data["pools"]}
    assert set(pools) == {("tank", ""), ("tank", "time_limit=5"), ("sumo", "")} and data["overall"] is None
    assert pools[("tank", "")]["sessions"] == [r.id for r in own]
    assert pools[("tank", "time_limit=5")]["sessions"] == [r.id for r in short]
    assert pools[("sumo", "")]["sessions"] == [sumo.id]
    assert [p["summary"]["rounds"] for p in data["pools"]] == [8, 8, 4]
    assert main(["blind", "report", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "all 2 sessions in tank (2 complete): 8 rounds" in out
    assert "all 2 sessions in tank, rounds of 5 s (2 complete): 8 rounds" in out
    assert "all 3 sessions" not in out and "all 5 sessions" not in out and "sessions in sumo" not in out  # one session
    assert "pooled per arena and conditions" in out
    db2 = tmp_path / "one.sqlite3"
    for seed in (1, 2):  # one pool: "overall" is it, and the lines need not say where
        _stored_run_under(db2, "tank", "time_limit=5", seed)
    assert main(["blind", "report", "--db", str(db2), "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert one["overall"] == one["pools"][0]["summary"] and one["overall"]["rounds"] == 8
    assert main(["blind", "report", "--db", str(db2)]) == 0
    out = capsys.readouterr().out
    assert "all 2 sessions (2 complete): 8 rounds" in out and "pooled per arena" not in out


@pytest.mark.parametrize("args,needle", [
    (["--db", "{missing}"], "no store at"),
    (["--db", "{db}", "--session", "zzzz"], "no blind session id starts with 'zzzz'"),
])
def test_cli_report_errors_are_one_line(tmp_path, capsys, args, needle):
    from playground.cli import main

    db = tmp_path / "e.sqlite3"
    _stored_run(db)
    argv = [a.format(missing=tmp_path / "nope.sqlite3", db=db) for a in args]
    assert main(["blind", "report", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "nope.sqlite3").exists()  # a report creates no store


def test_person_leaving_mid_round_abandons_it_and_the_round_is_played_again(store):
    s, _ = _session(store)
    run = BlindRun([PERSON, "random"], 1, arena="tank", player="ann", store=store, seed=0, ask=False)
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(guest, "bob")  # a friend had joined before: the run takes them as its person
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing" and s.seats[1].kind == "pilot" and s.arena.step_count > 5)
    s.blind_guest(None)
    s.tick()
    assert s.phase == "round_over" and run.position == (0 if run.plan[0] == PERSON else 1)
    assert [g["outcome"] for g in store.games() if g["b_name"] == "human:bob"] == ["abandoned"]
    for _ in range(200):
        s.tick()
    assert s.phase == "round_over" and "join code" in run.waiting()  # the person round waits again
    s.blind_guest(guest, "bob")
    _tick_until(s, lambda: run.complete)
    rows = store.blind_rounds(run.id)
    assert sorted(r["truth_kind"] for r in rows) == ["bot", "human"]  # the abandoned try is not a blind round
    for _ in range(5):
        s.tick()
    snap = s.snapshot()
    assert (snap["round"], snap["best_of"]) == (2, 2)  # the round played again kept its number: not "3 of 2"


# ---------------------------------------------------------------- review fixes (issue 7 item 4)


def test_stopping_with_the_question_open_closes_it_and_refuses_a_late_answer(store):
    s, _ = _session(store)
    run = BlindRun(["random", "heuristic:1"], 2, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    _tick_until(s, lambda: run.question is not None)
    s.stop_blind()
    s.tick()
    assert s.blind is None and run.closed and run.question is None and run.waiting() is None
    with pytest.raises(BlindError, match="stopped"):
        run.answer(1, "human")
    assert [r["guess"] for r in store.blind_rounds(run.id)] == [None]  # nothing landed in the stopped run


def test_round_over_shows_the_round_just_played_until_the_next_one_starts(store):
    s, _ = _session(store)
    run = BlindRun(["random", "heuristic:1"], 2, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    _tick_until(s, lambda: s.phase == "playing")
    first = s.snapshot()["blind"]
    assert first["round"] == 1 and first["label"] == run.labels[run.plan[0]]
    _tick_until(s, lambda: run.question is not None)
    for _ in range(30):
        s.tick()
    over = s.snapshot()["blind"]
    assert (over["round"], over["label"]) == (1, first["label"])  # not round 2's number or label
    run.answer(1, "bot")
    _tick_until(s, lambda: s.phase == "playing")
    nxt = s.snapshot()["blind"]
    assert (nxt["round"], nxt["label"]) == (2, run.labels[run.plan[1]])


def test_a_second_start_while_a_run_is_on_is_refused(store):
    s, ev = _session(store)
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    other = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=1)
    s.start_blind(run)
    s.start_blind(other)
    s.tick()
    assert s.blind is run and other.closed
    assert any(k == "error" and "already running" in d["message"] for k, d in ev.seen)
    _tick_until(s, lambda: s.phase == "playing")
    assert s.seats[1].name == run.plan[0]


def test_a_friend_joining_when_no_run_is_on_sits_in_seat_1_and_the_outcome_is_reported(store):
    s, _ = _session(store)
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0)
    s.start_blind(run)
    s.stop_blind()  # e.g. stopped in the same tick the friend joined: the loop thread decides
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    outcome = []
    s.blind_guest(guest, "bob", then=outcome.append)
    s.tick()
    assert outcome == [False] and s.blind is None
    assert s.seats[1].kind == "pilot" and s.seats[1].name == "bob"
    s.blind_guest(None, then=outcome.append)
    s.tick()
    assert outcome == [False, False] and s.seats[1].kind == "bot"


def _foreign(path):
    import sqlite3

    con = sqlite3.connect(path)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()


def _newer(path):
    import sqlite3

    Store(path).close()
    con = sqlite3.connect(path)
    con.execute("PRAGMA user_version = 99")
    con.close()


@pytest.mark.parametrize("make,needle", [
    (lambda p: p.write_bytes(bytes(range(256)) * 20), "not a playground SQLite database"),
    (_foreign, "not a playground store (it has no blind_sessions, blind_rounds table)"),
    (_newer, "written by a newer Arena Playground (schema 99"),
])
def test_cli_report_on_a_file_it_cannot_read_is_a_one_line_error_and_changes_nothing(tmp_path, capsys, make, needle):
    import sqlite3

    from playground.cli import main

    db = tmp_path / "bad.sqlite3"
    make(db)
    before = db.read_bytes()
    assert main(["blind", "report", "--db", str(db)]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1
    assert db.read_bytes() == before  # no schema written, no switch to WAL
    if make is _foreign:
        con = sqlite3.connect(db)
        assert [n for (n,) in con.execute("SELECT name FROM sqlite_master")] == ["t"]
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
        con.close()


def test_cli_report_reads_without_writing(tmp_path, capsys):
    import sqlite3

    from playground.cli import main

    db = tmp_path / "r.sqlite3"
    _stored_run(db)
    con = sqlite3.connect(db)
    con.execute("PRAGMA journal_mode = DELETE")  # e.g. copied off a machine: opening it to write would switch it to WAL
    con.close()
    before = db.read_bytes()
    assert main(["blind", "report", "--db", str(db)]) == 0
    assert "bot taken for a person: 7 of 10" in capsys.readouterr().out
    assert db.read_bytes() == before
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    con.close()


# ---------------------------------------------------------------- the panel (real viser GUI, real Session)


class _Tab:
    """The parts of ``TabUI`` the Blind session folder uses, around a real viser GUI and a real Session."""

    def __init__(self, gui, session, store):
        import types

        from playground.blind_ui import BlindPanel
        from playground.opponent_menu import OpponentMenu
        from playground.serial_worker import SerialWorker

        self.client = types.SimpleNamespace(gui=gui)
        self.panels = SerialWorker("test-panels")
        self.app = types.SimpleNamespace(store=store)
        self.session, self.player, self.host, self.guest, self.code = session, "ann", None, None, "CODE"
        self.replay = types.SimpleNamespace(showing=False)
        self.opponents = OpponentMenu()
        self.opp_box = gui.add_dropdown("Opponent", self.opponent_labels("tank"), initial_value="heuristic:2")
        self.arena_box, self.watch_btn, self.play_btn, assist_box, self.join_btn = (
            gui.add_button(n) for n in ("arena", "watch", "play", "assist", "join"))
        self.demos = types.SimpleNamespace(assist_box=assist_box, rendered=0)  # the Demonstrations folder's part in it
        self.demos.render = lambda: setattr(self.demos, "rendered", self.demos.rendered + 1)
        self.tally_md, self.ladder_md = gui.add_markdown(""), gui.add_markdown("")
        self.plot = types.SimpleNamespace(data=None)
        self.notes: list[tuple] = []
        self.scripts: list[str] = []  # what the page was asked to run
        self.refreshed_blind: list[bool] = []
        self.blind_panel = BlindPanel(self, self.opponents.labels())
        session.viewers.append(self)

    def opponent_labels(self, _arena):
        return self.opponents.relist(("random", "heuristic:1", "heuristic:2"))

    def notify(self, *a) -> None:
        self.notes.append(a)

    def run_javascript(self, source: str) -> None:
        self.scripts.append(source)

    def refresh_tallies(self) -> None:
        self.refreshed_blind.append(self.blind_panel.active)  # what a real refresh would hide or show

    def on_frame(self, session, state) -> None:
        pass

    def on_event(self, session, kind, data) -> None:
        self.blind_panel.on_event(session, kind, data)


@pytest.fixture
def tab(gui, store):
    s = Session("tank", opponent="heuristic:2", pilot=PilotInput(KeyMap("tank", arena_class("tank").controller)),
                player="ann", store=store, seed=0, round_seconds=1.0, countdown=0.05, result_seconds=0.05, best_of=3)
    t = _Tab(gui, s, store)
    for name in ("random", "heuristic:1"):
        t.blind_panel._checks[name].value = True
    return t


def _wait(cond, seconds=10.0):
    import time

    end = time.monotonic() + seconds
    while not cond():
        assert time.monotonic() < end, "condition not reached in time"
        time.sleep(0.01)


def _question_open(panel) -> bool:
    return panel._modal is not None and not panel._modal.closed


def test_panel_stop_with_the_question_open_closes_it_and_ordinary_rounds_ask_nothing(tab, store):
    p, s = tab.blind_panel, tab.session
    p.rounds_box.value = 2
    p.start()
    _tick_until(s, lambda: _question_open(p))
    run = p.run
    s.stop_blind()  # what Stop does while the run is the session's
    s.tick()
    _wait(lambda: p._revealed and not p.locked)  # the reveal runs off the loop thread
    assert p._revealed and not _question_open(p) and not p.locked
    rounds = len(s.round_results)
    _tick_until(s, lambda: s.phase == "playing")
    _tick_until(s, lambda: len(s.round_results) > rounds)  # an ordinary round against heuristic:2
    s.tick()
    assert s.seats[1].name == "heuristic:2" and not _question_open(p)
    p.answer(1, "human")  # a click on the old dialog arriving late: ignored, nothing stored
    assert [r["guess"] for r in store.blind_rounds(run.id)] == [None]


def test_panel_stop_after_the_last_round_reveals_and_rematch_waits_for_it(tab, store):
    p, s = tab.blind_panel, tab.session
    p.rounds_box.value = 1
    p.start()
    _tick_until(s, lambda: _question_open(p))
    p.answer(p.run.question, "bot")
    _tick_until(s, lambda: s.phase == "match_over" and _question_open(p))  # the last question is open
    assert s.blind is None and p.active
    from playground.hud import hud_markdown

    # not "Blind session over" yet: a participant who believed it could close the page unanswered
    assert hud_markdown(p.mask(s.snapshot(), 0), 0).startswith("**All rounds played** — answer the last question")
    assert p.refuses_rematch() and "Answer the last question" in tab.notes[-1][1]
    rendered = tab.demos.rendered
    p.stop()
    assert p._revealed and not p.active and not p.locked and not _question_open(p)
    assert tab.demos.rendered > rendered  # the demonstrations table, opponents hidden while blind, is drawn again
    assert not p.refuses_rematch()
    assert "Blind session stopped" in p.status_md.content and "random" in p.status_md.content


def test_panel_double_start_stores_one_session(tab, store):
    p = tab.blind_panel
    p.start()
    p.start()  # the second click, before the loop took the first run
    tab.session.tick()
    assert len(store.blind_sessions()) == 1 and tab.session.blind is p.run
    assert tab.notes[-1][0] == "Already blind"


def test_panels_are_redrawn_hidden_once_the_loop_has_taken_the_run(tab, store):
    """A refresh at the Start click still sees no blind session (the loop takes the run on
    its next tick), so the tallies and ladder would keep naming who plays: one must follow."""
    tab.blind_panel.start()
    _wait(lambda: tab.panels.pending == 0)  # whatever the click asked for has been drawn
    tab.session.tick()
    _wait(lambda: tab.panels.pending == 0 and tab.refreshed_blind)
    assert tab.refreshed_blind[-1] is True, tab.refreshed_blind


def test_panel_start_is_refused_while_a_replay_is_open(tab, store):
    tab.replay.showing = True
    tab.blind_panel.start()
    tab.session.tick()
    assert tab.session.blind is None and store.blind_sessions() == [] and tab.notes[-1][0] == "Cannot start"


def _state(store, run):
    return next((s["state"], s["ended_at"] is not None) for s in store.blind_sessions() if s["id"] == run.id)


def test_every_games_row_of_a_blind_session_is_flagged_abandoned_and_the_persons_own_too(store):
    s, run, guest = _blind_with_bob(store)
    _tick_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    s.stop_blind()  # the round in play is abandoned
    s.tick()
    blind_rows = [g for g in store.games() if g["id"] in store.blind_game_ids()]
    assert blind_rows and all(g["outcome"] == "abandoned" for g in blind_rows)
    assert run.plan[0] == PERSON  # (seed 0) so bob's own row (seat 1) is flagged as well as ann's
    assert sorted(g["a_name"] for g in blind_rows) == ["ann", "bob"]
    assert _state(store, run) == ("stopped", True)
    _tick_until(s, lambda: len(s.round_results) > 0)  # later ordinary rounds are not blind
    assert len(store.games()) > len(blind_rows) and store.blind_game_ids() == {g["id"] for g in blind_rows}


def test_a_session_ends_complete_stopped_or_abandoned(store):
    s, _ = _session(store)
    done = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0, ask=False)
    s.start_blind(done)
    assert _state(store, done) == (None, False)
    _tick_until(s, lambda: done.complete)
    assert _state(store, done) == ("complete", True)
    s.rematch()
    gone = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=1)
    s.start_blind(gone)
    _tick_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    s.close()  # the tab went away
    assert _state(store, gone) == ("abandoned", True)
    assert any(g["outcome"] == "abandoned" for g in store.games() if g["id"] in store.blind_game_ids())


def test_the_reveal_of_a_stopped_session_names_opponents_never_played(tmp_path, capsys):
    from playground.cli import main

    db = tmp_path / "stop.sqlite3"
    with Store(db) as st:
        run = BlindRun(["random", "heuristic:1", PERSON], 1, arena="tank", player="ann", store=st, seed=3)
        if run.plan[0] == PERSON:
            run.guest = (None, "bob")
        run.finish_round(outcome="win", player="ann", game_id=None)
        run.close()
        first = run.plan[0]
    assert main(["blind", "report", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "1/3 rounds played, 0 answered, stopped" in out
    for e in ("random", "heuristic:1"):
        assert f"was {e}" in out
    assert "was person " in out
    assert out.count("rounds   0") == 2 and first in out


def test_an_older_store_gets_the_new_blind_columns_on_open(tmp_path):
    import sqlite3

    db = tmp_path / "old.sqlite3"
    con = sqlite3.connect(db)  # blind_sessions as the first blind release wrote it
    con.execute("CREATE TABLE blind_sessions (id TEXT PRIMARY KEY, player TEXT NOT NULL, arena TEXT NOT NULL,"
                " seed INTEGER NOT NULL, rounds_per_opponent INTEGER NOT NULL, reveal TEXT NOT NULL,"
                " schedule TEXT NOT NULL, created_at REAL NOT NULL)")
    con.execute("INSERT INTO blind_sessions VALUES ('old', 'ann', 'tank', 1, 1, '{}', '[]', 0)")
    con.execute("PRAGMA user_version = 1")
    con.commit()
    con.close()
    with Store(db) as st:
        st.end_blind_session("old", "stopped")
        assert [(s["id"], s["state"]) for s in st.blind_sessions()] == [("old", "stopped")]
        with pytest.raises(ValueError, match="complete, stopped or abandoned"):
            st.end_blind_session("old", "finished")


def test_scrub_replaces_whole_names_only_and_never_guesses_between_two(store):
    run = BlindRun(["random", "heuristic:1"], 1, arena="tank", player="guest", store=store, seed=0)
    a, b = run.labels["random"], run.labels["heuristic:1"]
    assert run.scrub("heuristic:1 beat heuristic:12; random.") == f"{b} beat heuristic:12; {a}."
    assert run.scrub("models/random.safetensors and randomly") == "models/random.safetensors and randomly"
    person = BlindRun([PERSON, "random"], 1, arena="tank", player="guest", store=store, seed=0)
    person.guest = (None, "guest")  # the default name on both tabs: the player's own name stays
    assert person.scrub("guest: round 1 win") == "guest: round 1 win"
    person.guest = (None, "bob")
    assert person.scrub("bob took seat 1") == f"{person.labels[PERSON]} took seat 1"


def test_scrub_of_a_name_two_hidden_checkpoints_share(store):
    class P:
        def __init__(self, spec):
            self.spec = spec

    run = BlindRun(["a/net.safetensors", "b/net.safetensors"], 1, arena="tank", player="ann", store=store,
                   seed=0, policy_factory=lambda spec, arena: P(spec))
    assert run.scrub("net.safetensors vs you") == "a hidden opponent vs you"  # the short name of both
    assert run.scrub("a/net.safetensors") == run.labels["a/net.safetensors"]


def test_a_second_click_on_an_answer_is_ignored_silently(tab, store):
    p, s = tab.blind_panel, tab.session
    p.start()
    _tick_until(s, lambda: _question_open(p))
    q = p.run.question
    p.answer(q, "bot")
    p.answer(q, "human")  # the double click's second half
    assert not [n for n in tab.notes if n[0] == "Answer not taken"]
    assert [r["guess"] for r in store.blind_rounds(p.run.id)] == ["bot"]


def test_after_the_reveal_with_a_friend_in_seat_1_the_dropdown_shows_the_bot_from_before(tab, store):
    p, s = tab.blind_panel, tab.session
    tab.opp_box.value = "heuristic:1"
    s.seat_remote_pilot(PilotInput(KeyMap("tank", arena_class("tank").controller)), "bob")
    s.tick()
    p.start()
    s.tick()
    assert tab.opp_box.value == "?"
    s.stop_blind()
    s.tick()
    _wait(lambda: not p.locked)
    assert s.seats[1].kind == "pilot"  # the friend is still joined: human vs human again
    assert tab.opp_box.value == "heuristic:1" and "?" not in tab.opp_box.options


# ---------------------------------------------------------------- the person's own tab (a study walk-through)


def test_the_persons_hud_names_no_hidden_bot_and_counts_the_sessions_rounds(store):
    from playground.blind_ui import HIDDEN_SEAT_BOT, BlindPanel
    from playground.hud import hud_markdown

    s, _ = _session(store)
    run = BlindRun([PERSON, "random", "heuristic:1"], 1, arena="tank", player="ann", store=store, seed=0, ask=False)
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(guest, "bob")
    s.start_blind(run)
    seen = {"bot": 0, "pilot": 0}
    for _ in range(20000):
        if run.complete:
            break
        s.tick()
        if s.phase == "round_over" and s.seats[1].kind == "bot" and s.blind is not None:  # not "Round won"
            assert hud_markdown(BlindPanel._mask_for_the_person(s.snapshot(), 1), 1, guest=True).startswith("Round over")
        if s.phase != "playing":
            continue
        snap = s.snapshot()
        text = hud_markdown(BlindPanel._mask_for_the_person(snap, 1), 1, guest=True)
        kind = snap["seats"][1]["kind"]
        seen[kind] += 1
        assert f"Round **{snap['blind']['round']}** of 3" in text
        assert "rounds won" not in text  # the session's count mixes the hidden bots' rounds into theirs
        if kind == "bot":  # a hidden bot plays the person's seat: not named, and nothing of its round is theirs
            assert "random" not in text and "heuristic:1" not in text, text
            assert f"**You** ({HIDDEN_SEAT_BOT}, green)" in text
            assert text.startswith("A hidden bot plays your seat this round")
        else:
            assert "**You** (bob, green)" in text
    assert run.complete and seen["bot"] > 0 and seen["pilot"] > 0


def test_a_joined_persons_new_name_is_what_their_rounds_are_stored_under(store):
    s, ev = _session(store)
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(guest, "p04")
    _tick_until(s, lambda: s.seats[1].kind == "pilot" and s.phase == "playing")
    s.rename_guest(guest, "p04b")
    _tick_until(s, lambda: s.seats[1].name == "p04b")
    _tick_until(s, lambda: any(g["b_name"] == "human:p04b" for g in store.games()))
    assert not any(g["b_name"] == "human:p04" and g["outcome"] != "abandoned" for g in store.games())
    # in a blind session the person's name is the truth the reveal and the store give
    run = BlindRun([PERSON, "random"], 1, arena="tank", player="ann", store=store, seed=0, ask=False)
    s.start_blind(run)
    s.rename_guest(guest, "p04c")
    _tick_until(s, lambda: run.complete)
    person = next(r for r in store.blind_rounds(run.id) if r["truth_kind"] == "human")
    assert person["truth_name"] == "p04c"


def test_a_round_the_person_left_reads_abandoned_not_draw(store):
    from playground.hud import hud_markdown

    s, run, guest = _blind_with_bob(store)
    _tick_until(s, lambda: s.phase == "playing" and s.seats[1].kind == "pilot" and s.arena.step_count > 5)
    s.blind_guest(None)
    s.tick()
    assert s.phase == "round_over"
    assert hud_markdown(s.snapshot(), 0).startswith("Round abandoned (not counted)")


def test_the_page_asks_before_leaving_a_blind_session_and_a_closed_page_is_told_to_the_next_tab(tab, store):
    from playground import next_page
    from playground.blind_ui import BLIND_CUT_SHORT, LEAVE_GUARD_OFF, LEAVE_GUARD_ON, note_cut_short

    p, s = tab.blind_panel, tab.session
    p.rounds_box.value = 1
    p.start()
    assert tab.scripts[-1] == LEAVE_GUARD_ON  # a reload would end it: the browser asks first
    _tick_until(s, lambda: _question_open(p))
    p.answer(p.run.question, "bot")
    run = p.run
    note_cut_short("ann", run)  # what TabUI.close does when the page goes mid-session
    (title, text, seconds), = next_page.take("ann")
    assert title == BLIND_CUT_SHORT and seconds is None  # (it stays up until closed)
    assert "after 1 of 2 rounds (1 answered)" in text and f"--session {run.id}" in text
    assert next_page.take("ann") == [] and next_page.take("bob") == []  # said once, to that player
    assert tab.opp_box.label == "Opponent (hidden: blind session)"  # why it shows "?" and is locked
    p.stop()
    _tick_until(s, lambda: not p.locked)  # the loop ends it, and the reveal unlocks the panel
    _wait(lambda: tab.scripts[-1] == LEAVE_GUARD_OFF)
    assert tab.opp_box.label == "Opponent"


def test_watching_two_bots_is_refused_while_a_friend_sits_in_seat_1(store):
    s, ev = _session(store)
    guest = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(guest, "bob")
    _tick_until(s, lambda: s.seats[1].kind == "pilot")
    assert s.spectate("heuristic:5") is None
    s.tick()
    assert not s.spectating and s.seats[0].kind == "pilot" and s.seats[1].name == "bob"
    assert any(k == "notice" and d["title"] == "A friend is in your match" for k, d in ev.seen), ev.seen


def test_cli_report_says_how_the_pooled_sessions_ended_and_complete_pools_only_finished_ones(tmp_path, capsys):
    from playground.cli import main

    db = tmp_path / "cli.sqlite3"
    done = _stored_run(db)
    with Store(db) as st:  # a second session, left after one round (its page closed)
        cut = BlindRun(["random", "heuristic:1"], 5, arena="tank", player="ann", store=st, seed=3)
        cut.finish_round(outcome="win", player="ann", game_id=None)
        cut.close("abandoned")
    assert main(["blind", "report", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "all 2 sessions (1 abandoned, 1 complete): 11 rounds" in out and "--complete pools only" in out, out
    assert main(["blind", "report", "--db", str(db), "--complete", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [s["id"] for s in data["sessions"]] == [done.id] and data["overall"]["rounds"] == 10
    assert main(["blind", "report", "--db", str(db), "--complete", "--session", cut.id[:8]]) == 0
    assert "none of the 1 blind session shown without --complete ran to its end" in capsys.readouterr().out


def test_before_its_first_round_a_blind_session_that_waits_for_the_person_reads_waiting_not_draw(store):
    from playground.hud import hud_markdown

    s, _ = _session(store)
    _tick_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10)
    run = next(r for seed in range(20) if (r := BlindRun([PERSON, "random"], 1, arena="tank", player="ann",
                                                         store=store, seed=seed, ask=False)).plan[0] == PERSON)
    s.start_blind(run)
    for _ in range(30):
        s.tick()
    assert s.phase == "round_over" and "join code" in run.waiting()
    text = hud_markdown(s.snapshot(), 0)
    assert text.startswith("Blind session: waiting to start") and "abandoned" not in text, text
