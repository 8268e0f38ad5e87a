"""Real sessions driven headless with ``tick()`` as fast as the CPU allows."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from envs.registry import arena_class
from playground.pilot import KeyMap, PilotInput
from playground.session import ABANDONED_NOTE, Session
from playground.session_runner import SessionRunner
from playground.store import Store

REPO = Path(__file__).resolve().parents[2]


class Recorder:
    """A viewer that keeps the events it saw."""

    def __init__(self):
        self.events: list[tuple[str, dict]] = []
        self.frames = 0

    def on_frame(self, session, state):
        self.frames += 1

    def on_event(self, session, kind, data):
        self.events.append((kind, data))

    def kinds(self):
        return [k for k, _ in self.events]

    def of(self, kind):
        return [d for k, d in self.events if k == kind]


def make(arena="tank", store=None, **kw):
    pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
    kw.setdefault("opponent", "random")
    kw.setdefault("round_seconds", 2.0)
    kw.setdefault("countdown", 0.1)
    kw.setdefault("result_seconds", 0.1)
    s = Session(arena, pilot=pilot, store=store, seed=0, **kw)
    rec = Recorder()
    s.viewers.append(rec)
    return s, pilot, rec


def run_until(s: Session, cond, limit=20000):
    for _ in range(limit):
        if cond():
            return
        s.tick()
    raise AssertionError("condition not reached")


@pytest.fixture
def store(tmp_path):
    st = Store(tmp_path / "t.sqlite3")
    yield st
    st.close()


def test_best_of_three_plays_to_match_over_and_records_every_round(store):
    s, _, rec = make(store=store, best_of=3)
    run_until(s, lambda: s.phase == "match_over")
    assert 2 <= len(s.round_results) <= 3
    t = store.tally("guest", "tank", "random", conditions=s.conditions)
    assert t.games == len(s.round_results)
    assert rec.kinds().count("round_end") == len(s.round_results)
    assert "match_end" in rec.kinds()
    # rematch starts round 1 of a new match
    s.rematch()
    s.tick()
    assert s.phase in ("countdown", "playing") and s.round_index == 1 and s.round_results == []


def test_play_all_plays_every_round_of_a_decided_match(store):
    s, _, rec = make(store=store, best_of=3, play_all=True, opponent="heuristic:5", round_seconds=30.0)
    run_until(s, lambda: s.phase == "match_over", limit=200000)
    assert s.round_wins()[1] >= 2  # decided after two rounds: a best-of-3 would have stopped there
    assert len(s.round_results) == 3 and rec.kinds().count("round_end") == 3
    assert store.tally("guest", "tank", "heuristic:5", conditions=s.conditions).games == 3


def test_countdown_then_play(store):
    s, _, _ = make(store=store, countdown=0.5)
    assert s.phase == "countdown"
    for _ in range(29):
        s.tick()
    assert s.phase == "countdown" and s.arena.step_count == 0
    s.tick()
    assert s.phase == "playing"


def test_held_keys_drive_the_pilot_seat_every_tick():
    s, pilot, _ = make(countdown=0.0, round_seconds=10)
    y0 = s.arena.tanks[0].body.position.y
    pilot.key("KeyW", True)
    for _ in range(30):
        s.tick()
    y1 = s.arena.tanks[0].body.position.y
    assert y1 - y0 == pytest.approx(4.0 * 30 / 60, rel=0.05)  # full speed up for half a second
    pilot.key("KeyW", False)
    s.tick()
    y2 = s.arena.tanks[0].body.position.y
    s.tick()
    assert s.arena.tanks[0].body.position.y == pytest.approx(y2)


def test_space_fires_a_shot():
    s, pilot, _ = make(countdown=0.0, round_seconds=10)
    pilot.key("Space", True)
    s.tick()
    assert any(e.kind == "shot" and e.seat == 0 for e in s.last_events)


def test_bot_decides_every_second_tick():
    calls = []

    class Counting:
        spec = "counting"

        def reset(self, seed=None):
            pass

        def act(self, obs):
            calls.append(1)
            return np.zeros(4, np.float32)

    s = Session("tank", opponent="random", pilot=PilotInput(KeyMap("tank", arena_class("tank").controller)),
                countdown=0.0, round_seconds=10, policy_factory=lambda spec, arena: Counting())
    for _ in range(20):
        s.tick()
    assert len(calls) == 10


def test_opponent_switch_applies_next_round_and_says_so(store):
    s, _, rec = make(store=store, best_of=9)
    run_until(s, lambda: s.phase == "playing")  # round 1 under way: the switch waits for the next
    assert s.set_opponent("heuristic:2") is None
    s.tick()
    assert s.opponent == "random" and s.pending_opponent[0] == "heuristic:2"
    assert ("opponent", {"spec": "heuristic:2", "when": "next_round"}) in rec.events
    r = s.round_index
    run_until(s, lambda: s.opponent == "heuristic:2")
    assert s.round_index == 1 and s.round_results == []  # a new match against the new bot
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games >= 1
    assert r == 1


def test_picking_back_the_playing_bot_calls_off_a_queued_switch(store):
    s, _, rec = make(store=store, best_of=9)
    run_until(s, lambda: s.phase == "playing")
    s.set_opponent("heuristic:2")
    s.set_opponent("random")  # changed my mind before the loop looked: random plays on
    s.tick()
    assert s.pending_opponent is None
    assert ("opponent", {"spec": "random", "when": "kept"}) in rec.events
    run_until(s, lambda: s.round_index >= 2)
    assert s.opponent == "random"


def test_an_opponent_picked_before_anything_is_played_takes_the_seat_at_once(store):
    """A fresh tab waits for its first key; a bot picked meanwhile must play round 1, not round 2."""
    s, pilot, rec = make(store=store, wait_for_pilot=True)
    s.tick()
    s.set_opponent("heuristic:2")
    s.tick()
    assert s.opponent == "heuristic:2" and s.pending_opponent is None and s.waiting
    assert ("opponent", {"spec": "heuristic:2", "when": "now"}) in rec.events
    pilot.key("KeyW", True)
    run_until(s, lambda: s.round_index == 2)
    assert store.tally("guest", "tank", "heuristic:2", conditions=s.conditions).games == 1 and store.tally("guest", "tank", "random", conditions=s.conditions).games == 0


def test_a_queued_switch_survives_an_arena_change(store):
    s, _, rec = make(store=store, best_of=9)
    run_until(s, lambda: s.phase == "playing")
    s.set_opponent("heuristic:1")
    s.tick()
    assert s.pending_opponent[0] == "heuristic:1"
    s.set_arena("soccer")  # the new arena's match is the "next round" the switch was promised for
    s.tick()
    assert s.arena_name == "soccer" and s.opponent == "heuristic:1" and s.pending_opponent is None


def test_a_queued_bot_that_cannot_play_the_new_arena_leaves_the_current_one_and_says_so(store):
    s, _, rec = make(store=store, best_of=9, opponent="heuristic:1")
    run_until(s, lambda: s.phase == "playing")
    s.set_opponent("static/bots/tank_dqn.safetensors")
    s.tick()
    assert s.pending_opponent is not None
    s.set_arena("sumo")
    s.tick()
    assert s.arena_name == "sumo" and s.opponent == "heuristic:1" and s.pending_opponent is None
    # a bot of the arena left behind is no fault: a notice says so, not an error
    assert not [d for k, d in rec.events if k == "error"]
    notes = [d for k, d in rec.events if k == "notice"]
    assert [n["title"] for n in notes] == ["heuristic:1 plays sumo"], notes
    assert notes[0]["message"] == "tank_dqn.safetensors plays tank only, so sumo starts against heuristic:1.", notes
    assert notes[0]["color"] == "blue"


def test_a_bot_that_fails_to_build_in_the_new_arena_is_still_an_error(store, tmp_path):
    bot = tmp_path / "tank_only.py"
    bot.write_text("def make_bot(arena):\n    if arena != 'tank':\n        raise RuntimeError('my bug')\n"
                   "    return lambda obs: 0\n")
    s, _, rec = make(store=store, best_of=9, opponent=f"py:{bot}")
    run_until(s, lambda: s.phase == "playing")
    s.set_arena("sumo")
    s.tick()
    errors = [d["message"] for k, d in rec.events if k == "error"]
    assert any("cannot play sumo" in m and "my bug" in m and m.endswith("; using heuristic:3") for m in errors), errors


def test_opponent_switch_at_once_abandons_the_round(store):
    s, _, rec = make(store=store)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    s.set_opponent("heuristic:4", at_once=True)
    s.tick()
    assert s.opponent == "heuristic:4"
    t = store.tally("guest", "tank", "random", conditions=s.conditions)
    assert t.abandoned == 1 and t.games == 0


def test_bad_opponent_reports_and_carries_on():
    s, _, rec = make()
    err = s.set_opponent("heuristic:9")
    assert err and "heuristic" in err
    s.tick()
    assert s.opponent == "random"
    assert rec.kinds().count("error") == 1
    err = s.set_opponent("/no/such/checkpoint.pt")
    assert err
    for _ in range(10):
        s.tick()
    assert s.opponent == "random"


def test_closing_mid_round_records_abandoned_not_lost(store):
    s, _, _ = make(store=store)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10)
    s.close()
    t = store.tally("guest", "tank", "random", conditions=s.conditions)
    assert (t.abandoned, t.games, t.losses) == (1, 0, 0)
    s.tick()  # a closed session does nothing
    assert s.closed


def test_closing_during_countdown_records_nothing(store):
    s, _, _ = make(store=store, countdown=1.0)
    s.tick()
    s.close()
    assert store.tallies("guest", "tank", conditions=s.conditions) == []


def test_pause_stops_the_clock():
    s, _, _ = make(countdown=0.0)
    s.tick()
    s.set_paused(True)
    step = s.arena.step_count
    for _ in range(50):
        s.tick()
    assert s.arena.step_count == step and s.paused
    s.set_paused(False)
    s.tick()
    assert s.arena.step_count == step + 1
    s.toggle_paused()
    s.toggle_paused()  # two presses within one tick cancel out
    s.tick()
    assert not s.paused and s.arena.step_count == step + 2
    s.toggle_paused()
    s.tick()
    assert s.paused


def test_player_name_is_used_for_the_tally(store):
    s, _, _ = make(store=store, best_of=1)
    s.set_player("alice")
    run_until(s, lambda: s.phase == "match_over")
    assert store.tally("alice", "tank", "random", conditions=s.conditions).games == 1
    assert store.tallies("guest", "tank", conditions=s.conditions) == []


def test_spectate_bot_vs_bot_records_nothing(store):
    s, _, rec = make(store=store, best_of=1)
    assert s.spectate("heuristic:5", speed=4) is None
    s.tick()
    assert s.spectating and s.speed == 4 and s.seats[0].kind == "bot"
    run_until(s, lambda: s.phase == "match_over")
    assert store.tallies("guest", "tank", conditions=s.conditions) == []
    s.spectate(None)
    s.tick()
    assert not s.spectating and s.speed == 1


def test_taking_the_seat_back_waits_for_the_pilots_first_input_as_a_page_load_does(store):
    s, pilot, _ = make(store=store, best_of=1, wait_for_pilot=True, opponent="heuristic:5", round_seconds=5.0)
    pilot.key("KeyW", True)  # the person plays a little, then watches bots
    pilot.key("KeyW", False)
    s.spectate("heuristic:3", speed=4)
    for _ in range(30):
        s.tick()
    s.spectate(None)  # "Take my seat back": a click in the panel, no key
    for _ in range(2000):
        s.tick()
    assert s.waiting and s.phase == "countdown" and s.arena.step_count == 0  # nothing played in my name
    assert store.tallies("guest", "tank", conditions=s.conditions) == []
    pilot.key("KeyD", True)
    run_until(s, lambda: s.phase == "match_over", limit=200000)
    assert store.tally("guest", "tank", "heuristic:5", conditions=s.conditions).games == 1


def test_a_fresh_press_after_the_result_has_shown_starts_a_rematch(store):
    s, pilot, _ = make(store=store, best_of=1, result_seconds=0.5)

    def hold() -> None:  # W, a stick and a touch button held through the match, reported every frame
        pilot.gamepad([0.0, -1.0, 0.0, 0.0], [])
        pilot.touch("fire", 1.0)

    pilot.key("KeyW", True)
    for _ in range(20000):
        hold()
        s.tick()
        if s.phase == "match_over":
            break
    first = s.match_id
    for _ in range(120):  # still held, no new press: the result stays
        hold()
        s.tick()
    assert s.phase == "match_over" and s.match_id == first, "held input is no fresh press"
    pilot.key("KeyW", False)
    pilot.key("KeyW", True)  # a fresh press (a phone's pad button comes as one)
    s.tick()
    assert s.phase in ("countdown", "playing") and s.match_id != first and s.round_results == []


def test_with_rematch_by_button_a_press_after_the_series_starts_nothing_and_rematch_does(store):
    from playground.hud import hud_markdown

    s, pilot, _ = make(store=store, best_of=1, result_seconds=0.2, rematch_on_key=False)  # serve --rematch-by-button
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "match_over")
    first = s.match_id
    for _ in range(30):  # past the result's pause
        s.tick()
    pilot.key("KeyW", False)
    pilot.key("KeyW", True)  # a fresh press: with a key rematch it would start the next match
    for _ in range(30):
        s.tick()
    assert s.phase == "match_over" and s.match_id == first
    hud = hud_markdown(s.snapshot(), 0)
    assert "press Rematch to play again" in hud and "any key" not in hud
    s.rematch()
    s.tick()
    assert s.match_id != first and s.phase in ("countdown", "playing")


def test_human_vs_human_records_both_views(store):
    s, _, _ = make(store=store, best_of=1)
    friend = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(friend, "bob")
    s.tick()
    assert s.seats[1].kind == "pilot" and s.seats[1].name == "bob"
    friend.key("Space", True)  # bob fires, guest idles
    run_until(s, lambda: s.phase == "match_over")
    a = store.tally("guest", "tank", "human:bob", conditions=s.conditions)
    b = store.tally("bob", "tank", "human:guest", conditions=s.conditions)
    assert a.games == b.games == 1
    assert (a.wins, a.losses) == (b.losses, b.wins)


def test_a_friend_leaving_gives_seat_1_back_to_the_bot_it_took_it_from():
    s, _, _ = make(opponent="random")
    friend = PilotInput(KeyMap("tank", arena_class("tank").controller))
    s.seat_remote_pilot(friend, "bob")
    s.tick()
    assert s.seats[1].name == "bob"
    s.seat_remote_pilot(None)
    s.tick()
    assert (s.seats[1].kind, s.seats[1].name) == ("bot", "random")


def test_switching_arena_starts_a_new_match(arena_name):
    s, pilot, rec = make()
    s.set_arena(arena_name)
    pilot.set_keymap(KeyMap(arena_name, arena_class(arena_name).controller))
    for _ in range(40):
        s.tick()
    assert s.arena_name == arena_name and s.arena.name == arena_name
    assert ("arena", {"name": arena_name}) in rec.events


def test_runner_paces_at_60_hz():
    s, _, rec = make(round_seconds=30)
    r = SessionRunner(s)
    r.start()
    time.sleep(1.0)
    r.stop()
    st = r.stats()
    # paced, not free-running (thousands) and not stalled; a loaded machine drops late ticks
    # (the runner resyncs rather than race), so the lower bound is loose; speed is bench_latency's job
    assert 20 <= st["ticks"] <= 70
    assert st["interval_mean_ms"] == pytest.approx(1000 / 60, rel=0.15)
    assert rec.frames >= 45


# ---------------------------------------------------------------- `playground serve` argument errors
def _serve(*args, timeout=60):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "playground", "serve", *args], capture_output=True, text=True, timeout=timeout)


def test_serve_refuses_a_taken_port_in_one_line(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = _serve("--port", str(port), "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2
    assert "already in use" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("host, needle", [("foo.invalid", "--host foo.invalid: unknown host"),
                                           ("192.0.2.1", "--host 192.0.2.1: not an address of this machine")])
def test_serve_reports_a_bad_host_as_such_not_as_a_taken_port(tmp_path, host, needle):
    r = _serve("--host", host, "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and needle in r.stderr and "already in use" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_serve_refuses_a_demos_root_that_recording_could_never_write_to(tmp_path, monkeypatch, capsys):
    # (else every recorded round fails to save, and only a toast says so)
    (tmp_path / "afile").write_text("x")
    r = _serve("--demos-root", str(tmp_path / "afile" / "demos"), "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and f"{tmp_path / 'afile'} is a file, not a folder" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.sqlite3").exists()

    from playground.cli import main

    monkeypatch.setenv("HOME", str(tmp_path))  # ~ as the recorder reads it, not a folder named "~"
    assert main(["serve", "--demos-root", "~/afile/demos", "--db", str(tmp_path / "x.sqlite3")]) == 2
    assert f"{tmp_path / 'afile'} is a file, not a folder" in capsys.readouterr().err


def test_serve_names_the_valid_arenas(tmp_path):
    r = _serve("--arena", "chess", "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and "tank" in r.stderr and "Traceback" not in r.stderr


def test_serve_rejects_a_bad_opponent(tmp_path):
    r = _serve("--opponent", "heuristic:7", "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and "heuristic:1" in r.stderr
    bad = tmp_path / "bad_bot.py"
    bad.write_text("def make_bot(arena)\n")
    r = _serve("--opponent", "random", "--opponent", f"py:{bad}", "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and "bad_bot.py line 1" in r.stderr  # every bot named is checked, not just the first


def test_the_bots_serve_names_are_listed_in_their_arena_by_absolute_path(tmp_path, monkeypatch):
    from agents.specs import canonical_spec
    from playground.opponents import opponent_specs, short_name

    bot = tmp_path / "bots" / "mine.py"
    bot.parent.mkdir()
    bot.write_text("")
    monkeypatch.chdir(tmp_path)
    spec = canonical_spec("py:bots/mine.py:Charger")
    assert spec == f"py:{bot}:Charger" and short_name(spec) == "mine.py:Charger"
    assert canonical_spec("py:bots/mine.py") == f"py:{bot}" and canonical_spec("py:team.bots:A") == "py:team.bots:A"
    sumo_ckpt = str(REPO / "static" / "bots" / "sumo_ppo.safetensors")
    extra = (spec, sumo_ckpt)
    assert opponent_specs("tank", folders=[], extra=extra)[-1:] == [spec]  # a sumo checkpoint stays out of tank
    assert opponent_specs("sumo", folders=[], extra=extra)[-2:] == [spec, sumo_ckpt]


def test_recording_writes_one_episode_per_finished_round(tmp_path):
    from playground.recorder import Recorder, load_dataset

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=3, recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)
    s.rematch()  # recording starts with the next round
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "match_over")
    deadline = time.time() + 20
    while s.episodes_saved < len(s.round_results) and time.time() < deadline:
        time.sleep(0.05)
    assert s.episodes_saved == len(s.round_results) >= 2
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    assert ds.total_episodes == s.episodes_saved
    ep = next(iter(ds.iterate_episodes()))
    assert ep.actions.shape[1] == 4 and (ep.actions[:, 1] == 1.0).all()  # W held: move_y = 1 throughout


def test_a_recorded_round_carries_its_outcome_as_reward_terminates_and_names_the_input_device(tmp_path):
    from playground.recorder import Recorder, load_dataset

    root = tmp_path / "datasets"
    s, pilot, _ = make(best_of=3, opponent="heuristic:5", round_seconds=30.0,
                       recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)
    s.rematch()
    pilot.touch("move_x", 1.0, hold_seconds=600)  # a phone's pad: drive right into the wall and sit there
    run_until(s, lambda: s.phase == "match_over", limit=200000)
    deadline = time.time() + 20
    while s.episodes_saved < len(s.round_results) and time.time() < deadline:
        time.sleep(0.05)
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    metas = list(ds.storage.get_episode_metadata(list(range(ds.total_episodes))))
    assert len(metas) == len(s.round_results) >= 2
    for ep, meta in zip(ds.iterate_episodes(), metas):
        want = {"win": 1.0, "loss": -1.0, "draw": 0.0}[meta["outcome"]]
        assert ep.rewards.sum() == want and ep.rewards[-1] == want  # the sparse outcome, on the last decision
        assert ep.terminations[-1] and not ep.truncations.any()  # every end of the match terminates
        assert meta["input_device"] == "touch"
    assert any(m["outcome"] == "loss" for m in metas)  # heuristic:5 against a parked tank: a reward of -1 is seen


def test_a_slow_disk_saves_every_round_as_itself_in_order(tmp_path):
    """Commits slower than the result pause: each round is still saved whole, as the round
    that ended (its own seed), in round order, and the loop never errors."""
    from playground.recorder import Recorder, load_dataset

    class SlowDisk(Recorder):  # the real recorder, its writes delayed like a loaded disk's
        def _commit(self, *a, **kw):
            time.sleep(0.3)
            return super()._commit(*a, **kw)

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=9, round_seconds=0.5, recorder_factory=lambda a, p: SlowDisk(root, a, p, durable=False))
    s.set_recording(True)
    s.rematch()
    seeds = []
    pilot.key("KeyW", True)
    for _ in range(4):  # four rounds back to back, far quicker than their commits
        run_until(s, lambda: s.phase == "playing")
        seeds.append(s.round_seed)
        run_until(s, lambda: s.phase != "playing")
    assert s.snapshot()["commits_pending"] >= 1  # still writing: the race the queue is for
    s.close()  # waits for the queued commits
    assert s.snapshot()["commits_pending"] == 0 and s.episodes_saved == 4
    assert "error" not in rec.kinds(), [d for k, d in rec.events if k == "error"]
    eps = list(load_dataset(s.rec.recorder.dataset_id, root).iterate_episodes())
    assert [int(e.id) for e in eps] == [0, 1, 2, 3]
    from playground.demos import summary

    meta = summary(s.rec.recorder.dataset_id, root).episode_meta
    assert [m["seed"] for m in meta] == seeds
    assert all(len(e) >= 10 for e in eps)  # whole rounds, not the next one's first decisions


def test_a_failed_commit_is_reported_with_its_reason_and_the_loop_goes_on(tmp_path):
    from playground.recorder import Recorder, RecorderError

    class FullDisk(Recorder):
        def _commit(self, *a, **kw):
            raise RecorderError("disk full (simulated)")

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=9, round_seconds=0.3, recorder_factory=lambda a, p: FullDisk(root, a, p, durable=False))
    s.set_recording(True)
    s.rematch()
    run_until(s, lambda: s.round_index >= 2)
    assert s.rec.wait(10)
    run_until(s, lambda: any(k == "error" for k in rec.kinds()), limit=200)
    errors = [d["message"] for k, d in rec.events if k == "error"]
    assert errors and all("could not save the demonstration: disk full (simulated)" in m for m in errors), errors
    assert s.episodes_saved == 0
    run_until(s, lambda: s.round_index >= 3)  # the match goes on


def test_recording_is_off_by_default_and_an_abandoned_round_is_not_saved(tmp_path):
    from playground.recorder import Recorder

    root = tmp_path / "datasets"
    s, _, _ = make(recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    run_until(s, lambda: len(s.round_results) >= 1)  # a whole round played with recording off
    assert s.rec.recorder is None and s.rec.wait(10) and s.episodes_saved == 0
    s.set_recording(True)
    s.rematch()
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10)
    s.close()  # waits for any commit under way
    assert s.rec.commits_pending == 0 and s.episodes_saved == 0


class _Backer:
    """A bot that always reverses (move_y = -1): easy to tell from a pilot holding W."""

    spec = "backer"

    def __init__(self, arena_name):
        self.controller = arena_class(arena_name).controller

    def reset(self, seed=None):
        pass

    def act(self, obs):
        c = self.controller.neutral()
        c[self.controller.names.index("move_y")] = -1.0
        return c


def _factory(spec, arena_name):
    from agents.specs import make_policy

    return _Backer(arena_name) if spec == "backer" else make_policy(spec, arena_name)


def _wait_saved(s, n, timeout=20):
    deadline = time.time() + timeout
    while s.episodes_saved < n and time.time() < deadline:
        time.sleep(0.02)
    assert s.episodes_saved >= n


def test_takeover_bot_drives_my_seat_and_held_key_hands_me_control(tmp_path):
    from playground.pilot import TAKEOVER_KEY
    from playground.recorder import Recorder, load_dataset

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=1, round_seconds=3.0, policy_factory=_factory,
                         recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    assert s.set_assist("backer") is None
    s.set_recording(True)
    s.rematch()
    s.tick()
    assert s.seats[0].kind == "pilot" and s.seats[0].assisted and s.snapshot()["assist"] == "backer"
    assert not s.spectating
    pilot.key("KeyW", True)  # W is held all round: it only counts while T is held too
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count >= 40)
    y0 = s.arena.render_state()["tanks"][0]["y"]
    run_until(s, lambda: s.arena.step_count >= 60)
    assert s.arena.render_state()["tanks"][0]["y"] < y0, "the bot drives my tank backwards"
    pilot.key(TAKEOVER_KEY, True)  # take over: my W drives
    run_until(s, lambda: s.arena.step_count >= 80)
    y1 = s.arena.render_state()["tanks"][0]["y"]
    run_until(s, lambda: s.arena.step_count >= 120)
    assert s.arena.render_state()["tanks"][0]["y"] > y1, "while T is held my keys drive"
    assert s.snapshot()["taking_over"]
    pilot.key(TAKEOVER_KEY, False)  # release: the bot resumes
    run_until(s, lambda: s.arena.step_count >= 130)
    y2 = s.arena.render_state()["tanks"][0]["y"]
    run_until(s, lambda: s.arena.step_count >= 150)
    assert s.arena.render_state()["tanks"][0]["y"] < y2, "released: the bot drives again"
    run_until(s, lambda: s.phase == "match_over")
    _wait_saved(s, 1)
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    ep = next(iter(ds.iterate_episodes()))
    take = np.asarray(ep.infos["takeover"][1:], bool)  # row t+1 describes decision t
    move_y = ep.actions[:, 1]
    assert take.any() and not take.all()
    assert (move_y[take] == 1.0).all(), "takeover decisions record my keys"
    assert (move_y[~take] == -1.0).all(), "the other decisions record the bot's action"
    steps = np.asarray(ep.infos["step"][1:])
    assert steps[take].min() > 60 and steps[take].max() <= 122  # exactly the decisions while T was held (steps 60..120)
    assert take.sum() == (120 - 60) // 2
    meta = ds.storage.get_episode_metadata([0])
    meta = next(iter(meta))
    assert int(meta["takeover_steps"]) == int(take.sum())
    assert meta["extra"]["assist"] == "backer"  # the round is marked: its other rows are the bot's (agents.demo_data.takeover_data)
    # off again: my keys drive without T
    s.set_assist(None)
    s.tick()
    assert not s.seats[0].assisted and s.snapshot()["assist"] is None
    assert ("assist", {"spec": "backer"}) in rec.events and ("assist", {"spec": None}) in rec.events


def test_a_round_a_bot_drove_is_not_tallied_and_the_hud_says_so(store):
    from playground.hud import hud_markdown

    s, _, _ = make(store=store, best_of=1, round_seconds=0.5, opponent="random", policy_factory=_factory)
    assert s.set_assist("backer") is None
    s.rematch()
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    assert s.snapshot()["bot_drove"] and "not tallied (a bot drove)" in hud_markdown(s.snapshot(), 0)
    run_until(s, lambda: s.phase == "match_over")
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 0 and s.rounds_recorded == 0
    s.set_assist(None)  # my own round again: tallied
    s.rematch()
    run_until(s, lambda: s.phase == "playing")
    assert not s.snapshot()["bot_drove"]
    run_until(s, lambda: s.phase == "match_over")
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1


class _Historian(_Backer):
    """A backer that notes when it is asked to act and which of my decisions it is shown."""

    spec = "historian"

    def __init__(self, arena_name):
        super().__init__(arena_name)
        self.session = None
        self.acts, self.shown = [], []

    def act(self, obs):
        self.acts.append(self.session.arena.step_count)
        return super().act(obs)

    def observe_executed(self, obs, controls):
        self.shown.append((self.session.arena.step_count, np.asarray(controls).tolist()))


def test_a_bot_driving_me_sees_my_takeover_decisions_and_acts_only_at_decisions():
    from envs.arena import DECISION_INTERVAL
    from playground.pilot import TAKEOVER_KEY

    bot = _Historian("tank")
    s, pilot, _ = make(best_of=1, round_seconds=3.0, policy_factory=lambda spec, arena: bot if spec == "historian" else _factory(spec, arena))
    bot.session = s
    assert s.set_assist("historian") is None
    s.rematch()
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count >= 20)
    pilot.key(TAKEOVER_KEY, True)
    run_until(s, lambda: s.arena.step_count >= 40)
    run_until(s, lambda: s.arena.step_count % DECISION_INTERVAL == 1)  # release between two decisions
    released = s.arena.step_count
    pilot.key(TAKEOVER_KEY, False)
    run_until(s, lambda: s.arena.step_count >= 60)
    assert all(step % DECISION_INTERVAL == 0 for step in bot.acts), "the bot acts on its decision schedule only"
    assert len(bot.acts) == len(set(bot.acts))
    held = [step for step, _ in bot.shown]
    assert held and all(20 <= step < released for step in held) and all(step % DECISION_INTERVAL == 0 for step in held)
    assert all(c[1] == 1.0 for _, c in bot.shown), "it is shown my controls (W held)"
    assert not set(held) & set(bot.acts)  # each decision: either it acted or it was shown mine
    assert min(a for a in bot.acts if a > released) == released + 1, "it takes back over at the next decision"


def test_bot_drives_me_switched_on_and_off_mid_round_is_recorded_per_decision(tmp_path):
    from agents.demo_data import takeover_data
    from playground.demos import load_demonstrations
    from playground.recorder import Recorder

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=1, round_seconds=3.0, policy_factory=_factory,
                         recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)
    s.rematch()
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count >= 40)
    s.set_assist("backer")  # on mid-round, never taken over: the bot drives
    run_until(s, lambda: s.arena.step_count >= 100)
    s.set_assist(None)  # off again: the person drives (presses nothing)
    run_until(s, lambda: s.phase == "match_over")
    _wait_saved(s, 1)
    d, = load_demonstrations([s.rec.recorder.dataset_id], "tank", root)
    assisted = d.step_infos["assisted"]
    backing = d.actions[:, 1] == -1.0  # the bot's move_y
    assert backing.any() and not backing.all()
    assert (assisted == backing).all(), "each decision says who drove it"
    assert not (d.metadata.get("extra") or {}).get("assist")  # the round began unassisted
    w = takeover_data([d]).weights
    assert (w[assisted] == 0).all() and (w[~assisted] == 1).all()
    assert d.metadata["assisted_steps"] == int(assisted.sum()) > 0  # what the panel and `demos show` count
    from playground.demos import summary

    assert summary(s.rec.recorder.dataset_id, root).as_dict()["bot_drove"] == 1


def test_discard_last_and_tags_curate_the_recorded_round(tmp_path):
    from playground.recorder import Recorder, load_dataset

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=3, round_seconds=8.0,
                         recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.discard_last(5.0)  # not recording: nothing to discard, said so
    s.tick()
    assert any(k == "discarded" and d["decisions"] == 0 for k, d in rec.events)
    s.set_recording(True)
    s.tag_round("warmup")  # between rounds / before recording: goes on the next round
    s.rematch()
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count >= 6 * 60)
    s.tag_round("comeback")
    s.discard_last(5.0)
    s.tick()
    dropped = [d for k, d in rec.events if k == "discarded" and d["decisions"]]
    assert dropped and dropped[0]["decisions"] >= 5 * 60 // 4 - 2
    run_until(s, lambda: len(s.round_results) >= 1)
    _wait_saved(s, 1)
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    ep = next(iter(ds.iterate_episodes()))
    meta = next(iter(ds.storage.get_episode_metadata([0])))
    import json

    tags = meta["tags"] if isinstance(meta["tags"], list) else json.loads(meta["tags"])
    assert "warmup" in tags and "comeback" in tags
    assert float(meta["discarded_s"]) >= 4.5
    assert np.asarray(ep.infos["cut"]).any()


@pytest.mark.parametrize("flag, value", [("--countdown", "nan"), ("--countdown", "-1"), ("--result-seconds", "inf"),
                                         ("--round-seconds", "inf"), ("--round-seconds", "0")])
def test_serve_refuses_a_duration_that_is_not_finite_or_out_of_range(tmp_path, flag, value):
    r = _serve(flag, value, "--db", str(tmp_path / "x.sqlite3"), timeout=20)
    assert r.returncode == 2 and f"argument {flag}" in r.stderr and "Traceback" not in r.stderr


def test_a_waiting_first_round_starts_on_the_pilots_first_input_only(store):
    s, pilot, rec = make(store=store, wait_for_pilot=True)
    for _ in range(600):  # ten seconds of an untouched tab: no countdown, no round, no tally
        s.tick()
    snap = s.snapshot()
    assert snap["waiting"] and snap["phase"] == "countdown" and snap["step"] == 0
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 0
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10, limit=600)
    assert not s.snapshot()["waiting"] and "started" in rec.kinds()
    pilot.key("KeyW", False)
    run_until(s, lambda: s.round_index == 2, limit=2000)  # later rounds start by themselves
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1


def test_a_round_nobody_plays_is_not_counted_tallied_or_recorded_and_waits_for_a_key(store, tmp_path):
    """The person looked away: in a 10-game human matchup those rounds would count as losses."""
    from playground.recorder import Recorder

    s, pilot, rec = make(store=store, best_of=3, wait_for_pilot=True, recorder_factory=lambda arena, player: Recorder(
        tmp_path / "datasets", arena, player, durable=False))
    s.set_recording(True)
    pilot.key("KeyW", True)  # round 1: played
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    pilot.key("KeyW", False)
    run_until(s, lambda: s.round_index == 2)
    s.tag_round("ambush")  # round 2's tag: it goes on the round 2 that is played
    run_until(s, lambda: s.waiting, limit=2000)  # round 2: no key, stick or touch all round
    snap = s.snapshot()
    assert snap["idle_paused"] and s.round_index == 2 and len(s.round_results) == 1 and s.arena.step_count == 0
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1
    assert [d["title"] for k, d in rec.events if k == "notice"] == ["Nobody played that round"]
    assert [d["round"] for k, d in rec.events if k == "round_end"] == [1]  # the idle one ended nothing
    for _ in range(600):  # and it stays paused, whatever the time
        s.tick()
    assert s.waiting and s.arena.step_count == 0 and store.tally("guest", "tank", "random", conditions=s.conditions).games == 1
    pilot.key("KeyD", True)  # back: round 2 is played, and counts
    run_until(s, lambda: len(s.round_results) == 2, limit=2000)
    assert not s.snapshot()["idle_paused"] and store.tally("guest", "tank", "random", conditions=s.conditions).games == 2
    deadline = time.time() + 20
    while s.episodes_saved < 2 and time.time() < deadline:
        time.sleep(0.05)
    assert s.episodes_saved == 2  # rounds 1 and 2 as played; the idle one was dropped
    time.sleep(0.3)
    assert s.episodes_saved == 2
    from playground.recorder import load_dataset

    ds = load_dataset(s.rec.recorder.dataset_id, tmp_path / "datasets")
    tags = [m["tags"] for m in ds.storage.get_episode_metadata([0, 1])]
    assert ["ambush" in (t if isinstance(t, list) else json.loads(t)) for t in tags] == [False, True]


def test_keys_pressed_while_the_match_is_paused_do_not_make_a_round_nobody_played_count(store):
    # the person pauses (a replay opened, a phone's panel) in a round they have not touched, presses
    # keys there (Space to pause the replay), comes back and plays nothing: nobody played that round
    s, pilot, rec = make(store=store, best_of=3, wait_for_pilot=True)
    pilot.key("KeyW", True)  # round 1: played
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    pilot.key("KeyW", False)
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    s.set_paused(True)
    run_until(s, lambda: s.paused)
    for key in ("Space", "KeyQ", "Space"):  # pressed and let go while paused
        pilot.key(key, True)
        s.tick()
        pilot.key(key, False)
        s.tick()
    s.set_paused(False)
    run_until(s, lambda: s.waiting, limit=2000)
    assert s.idle_paused and len(s.round_results) == 1 and s.round_index == 2
    assert [d["title"] for k, d in rec.events if k == "notice"] == ["Nobody played that round"]
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1
    # a key before the pause is play: that round counts, whatever the pause did
    pilot.key("KeyD", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10)
    pilot.key("KeyD", False)
    s.set_paused(True)
    run_until(s, lambda: s.paused)
    s.set_paused(False)
    run_until(s, lambda: len(s.round_results) == 2, limit=2000)
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 2


def test_after_a_round_nobody_played_a_queued_switch_starts_its_match_and_a_pick_waits_for_the_next(store):
    s, pilot, rec = make(store=store, best_of=5, wait_for_pilot=True)
    pilot.key("KeyW", True)
    run_until(s, lambda: s.round_index == 2)
    pilot.key("KeyW", False)
    run_until(s, lambda: s.phase == "playing")
    s.set_opponent("heuristic:2")  # queued: "plays from the next round, which starts a new match"
    run_until(s, lambda: s.waiting, limit=2000)
    assert s.opponent == "heuristic:2" and s.round_index == 1 and s.round_results == [] and not s.idle_paused
    pilot.key("KeyW", True)  # a new match against heuristic:2; then its round 2 goes unplayed
    run_until(s, lambda: s.round_index == 2)
    pilot.key("KeyW", False)
    run_until(s, lambda: s.waiting, limit=2000)
    assert s.idle_paused and len(s.round_results) == 1
    s.set_opponent("heuristic:1")  # picked during the pause of a match under way: queued, the match is kept
    s.tick()
    assert s.opponent == "heuristic:2" and s.pending_opponent[0] == "heuristic:1" and len(s.round_results) == 1
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1 and store.tally("guest", "tank", "heuristic:2", conditions=s.conditions).games == 1
    s.rematch()  # a new match leaves the pause behind
    s.tick()
    assert not s.idle_paused


def test_without_waiting_for_a_pilot_a_round_nobody_plays_still_counts(store):
    # (a library session, a test's or a script's: only the web UI's tabs wait for their person)
    s, _, _ = make(store=store, best_of=3)
    run_until(s, lambda: s.round_index == 2)
    assert not s.waiting and store.tally("guest", "tank", "random", conditions=s.conditions).games == 1


def test_a_tap_shorter_than_a_tick_starts_the_waiting_round():
    s, pilot, _ = make(wait_for_pilot=True)
    for _ in range(60):
        s.tick()
    pilot.key("KeyA", True)  # down and up again between two ticks: nothing is held at the next one
    pilot.key("KeyA", False)
    run_until(s, lambda: s.phase == "playing", limit=600)
    assert not s.waiting


def test_with_no_countdown_the_waiting_round_still_starts_on_the_first_key():
    s, pilot, _ = make(wait_for_pilot=True, countdown=0.0)
    for _ in range(120):
        s.tick()
    assert s.waiting and s.arena.step_count == 0
    pilot.key("KeyW", True)
    run_until(s, lambda: s.arena.step_count > 10, limit=300)


def test_a_paused_tab_does_not_start_on_keys_given_elsewhere():
    """A tab away in a friend's match is paused, and its pilot's keys drive the friend's match."""
    s, pilot, _ = make(wait_for_pilot=True)
    s.set_paused(True)
    pilot.key("KeyW", True)
    for _ in range(120):
        s.tick()
    assert s.waiting and s.arena.step_count == 0
    s.set_paused(False)
    pilot.key("KeyW", False)
    for _ in range(120):
        s.tick()
    assert s.waiting  # back home with no key held: still waiting for my go


def test_rematch_or_no_person_in_a_seat_does_not_wait():
    s, _, _ = make(wait_for_pilot=True)
    s.rematch()
    run_until(s, lambda: s.phase == "playing", limit=600)
    bots_only = Session("tank", pilot=None, opponent="random", seed=0, countdown=0.1, wait_for_pilot=True)
    run_until(bots_only, lambda: bots_only.phase == "playing", limit=600)


def test_recording_switched_on_before_a_round_starts_records_that_round(tmp_path):
    from playground.recorder import Recorder

    root = tmp_path / "datasets"
    s, pilot, rec = make(best_of=3, wait_for_pilot=True,
                         recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)  # the first round waits for my key: it has not started, so it is recorded
    s.tick()
    assert s.snapshot()["rec_this_round"]
    assert ("recording", {"on": True, "this_round": True}) in rec.events  # the notice says so too
    first_seed = s.round_seed
    pilot.key("KeyW", True)
    run_until(s, lambda: s.round_index == 2)
    deadline = time.time() + 20
    while s.episodes_saved < 1 and time.time() < deadline:
        time.sleep(0.05)
    assert s.episodes_saved == 1 and s.snapshot()["rec_this_round"]
    s.set_recording(False)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 5)
    s.set_recording(True)  # mid-round: from the next round on, and the HUD's flag says not this one
    s.tick()
    assert s.recording and not s.snapshot()["rec_this_round"]
    assert rec.events[-1] == ("recording", {"on": True, "this_round": False})
    assert first_seed != s.round_seed


# ---------------------------------------------------------------- bots that fail while playing
BROKEN_BOT = """
class Bot:
    def __init__(self, arena):
        self.n = 0
    def reset(self, seed=None):
        if {fail_reset}:
            raise RuntimeError("reset went wrong")
    def act(self, obs):
        self.n += 1
        if self.n > {after}:
            return 1 / 0
        return [0.0, 0.0, 0.0, 0.0]
make_bot = Bot
"""


def _broken_bot(folder, after=30, fail_reset=False):
    path = folder / "broken.py"
    path.write_text(BROKEN_BOT.format(after=after, fail_reset=fail_reset))
    return f"py:{path}"


def test_an_opponent_that_raises_mid_round_is_replaced_and_the_round_abandoned(store, tmp_path):
    spec = _broken_bot(tmp_path)
    s, _, rec = make(store=store, opponent=spec, round_seconds=5.0)
    run_until(s, lambda: "bot_failed" in rec.kinds(), limit=600)
    failed = dict(rec.events)["bot_failed"]
    assert failed["spec"] == spec and failed["replaced_by"] == "heuristic:3"
    assert "act raised ZeroDivisionError" in failed["message"] and "broken.py line 11" in failed["message"]
    assert s.opponent == "heuristic:3" and s.round_index == 1  # a new match against the built-in bot
    t = store.tally("guest", "tank", spec, conditions=s.conditions)
    assert (t.abandoned, t.games) == (1, 0)
    for _ in range(200):  # and it plays on
        s.tick()
    assert s.phase in ("countdown", "playing") and rec.kinds().count("bot_failed") == 1


def test_a_library_bots_error_carries_its_traceback_for_the_terminal(store):
    from agents.specs import make_policy

    class Faulty:  # a bot of our own kinds failing inside (as a malformed ensemble did): not a py: bot's UserBotError
        spec = "faulty"

        def reset(self, seed=None):
            pass

        def act(self, observation):
            return [][0]

    s, _, rec = make(store=store, round_seconds=5.0,
                     policy_factory=lambda spec, arena: Faulty() if spec == "faulty" else make_policy(spec, arena))
    assert s.set_opponent("faulty", at_once=True) is None
    run_until(s, lambda: "bot_failed" in rec.kinds(), limit=600)
    message = dict(rec.events)["bot_failed"]["message"]
    assert message.splitlines()[0] == "IndexError: list index out of range"  # the notice's line
    assert "Traceback (most recent call last)" in message and "in act" in message  # the terminal's


def test_an_opponent_whose_reset_raises_is_replaced_before_the_round(tmp_path):
    spec = _broken_bot(tmp_path, fail_reset=True)
    s, _, rec = make()
    assert s.set_opponent(spec) is None
    s.tick()
    failed = dict(rec.events)["bot_failed"]
    assert "reset raised RuntimeError: reset went wrong" in failed["message"]
    assert s.opponent == "heuristic:3"
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 10)


def test_a_takeover_driver_that_raises_hands_my_seat_back_and_the_round_goes_on(tmp_path):
    spec = _broken_bot(tmp_path, after=5)
    s, _, rec = make(round_seconds=5.0)
    assert s.set_assist(spec) is None
    run_until(s, lambda: "bot_failed" in rec.kinds(), limit=600)
    assert dict(rec.events)["bot_failed"]["replaced_by"] is None
    assert not s.seats[0].assisted and s.phase == "playing" and s.opponent == "random"
    steps = s.arena.step_count
    s.tick()
    assert s.arena.step_count == steps + 1


def test_a_python_bot_reloads_between_rounds_when_its_file_changed(tmp_path):
    import os

    path = tmp_path / "live.py"
    path.write_text("def make_bot(arena):\n    class B:\n        def act(self, obs):\n            return 7\n    return B()\n")
    s, _, rec = make(opponent=f"py:{path}", round_seconds=0.5, best_of=3)
    run_until(s, lambda: s.phase == "playing")
    table = arena_class("tank").actions.table
    s.tick()
    assert np.array_equal(s.seats[1].last, table[7])  # idle
    before = path.stat().st_mtime_ns
    path.write_text("def make_bot(arena):\n    class B:\n        def act(self, obs):\n            return 0\n    return B()\n")
    os.utime(path, ns=(before + 10**9, before + 10**9))
    assert s.seats[1].last is not None and np.array_equal(s.seats[1].last, table[7])  # not mid-round
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing" and s.arena.step_count > 2)
    notice = dict(rec.events)["notice"]
    assert notice["title"] == "Bot reloaded" and "live.py changed" in notice["message"]
    assert np.array_equal(s.seats[1].last, table[0])  # up


def test_a_checkpoint_rewritten_while_it_plays_is_reloaded_between_rounds_and_its_rounds_stamped_so(tmp_path, store):
    import shutil

    from agents.checkpoint import update_metadata
    from playground.bot_versions import file_version

    live = tmp_path / "live.safetensors"
    shutil.copy(REPO / "static/bots/tank_dqn.safetensors", live)
    first = file_version(str(live))
    s, _, rec = make(store=store, opponent=str(live), round_seconds=0.5, best_of=9)
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing")
    update_metadata(live, {"name": "Tank DQN retrained"})  # as `train --force` into the same file
    second = file_version(str(live))
    assert second != first, loads
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    notices = [d for k, d in rec.events if k == "notice"]
    assert [n["title"] for n in notices] == ["Bot reloaded"] and "live.safetensors changed on disk" in notices[0]["message"]
    assert s.seats[1].version == second
    run_until(s, lambda: s.round_index == 3 and s.phase == "playing")
    stamps = [g["b_version"] for g in store.games()]
    assert stamps[:2] == [first, second]  # each round under the version that played it, so both count
    live.write_bytes(live.read_bytes()[:500])  # a copy caught half written
    run_until(s, lambda: s.round_index == 5 and s.phase == "playing")
    refused = [d for k, d in rec.events if k == "notice" and d["title"] == "Bot not reloaded"]
    assert len(refused) == 1 and "cannot be used" in refused[0]["message"]  # once, not every round
    assert s.seats[1].version == second and s.opponent == str(live)  # the loaded net plays on


def test_an_opponent_rewritten_while_it_loads_plays_its_new_file_from_its_first_round(tmp_path, store):
    # the file's version is read before the load and after it: a rewrite landing during the load (a
    # `train --force` finishing) loads the new file at once, not the old weights stamped as the new
    import shutil

    from agents.checkpoint import update_metadata
    from agents.specs import make_policy
    from playground.bot_versions import file_version

    live = tmp_path / "live.safetensors"
    shutil.copy(REPO / "static/bots/tank_dqn.safetensors", live)
    first = file_version(str(live))
    loads = []

    def rewritten_while_loading(spec, arena):
        policy = make_policy(spec, arena)
        if spec == str(live) and spec not in loads:
            update_metadata(live, {"name": "Tank DQN retrained"})  # lands just after the file was read
        loads.append(spec)
        return policy

    s, _, rec = make(store=store, round_seconds=0.5, best_of=9, policy_factory=rewritten_while_loading)
    assert s.set_opponent(str(live), at_once=True) is None
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing" and s.opponent == str(live))
    second = file_version(str(live))
    assert second != first, loads
    assert loads.count(str(live)) == 2, "the new file was loaded for the round"
    assert s.seats[1].version == second and s.seats[1].policy.name == "Tank DQN retrained"
    assert [d["title"] for k, d in rec.events if k == "notice"] == []  # (loaded again at the pick: no reload to say)
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert loads.count(str(live)) == 2 and [g["b_version"] for g in store.games()] == [second]


def test_a_python_bot_edited_while_it_loads_is_loaded_again_and_stamped_as_it_is_now(tmp_path, store):
    # a py: bot reloads on its own stamps (taken after the load), so only the second look at its
    # version catches an edit that lands while its file runs
    from agents.specs import make_policy
    from playground.bot_versions import file_version

    bot = tmp_path / "edited.py"
    bot.write_text("VERSION = 1\ndef act(observation):\n    return 7\n")
    loads = []

    def edited_while_loading(spec, arena):
        policy = make_policy(spec, arena)
        if spec == f"py:{bot}" and spec not in loads:
            bot.write_text("VERSION = 2\ndef act(observation):\n    return 6\n")  # saved as it ran
        loads.append(spec)
        return policy

    s, _, rec = make(store=store, round_seconds=0.5, best_of=9, policy_factory=edited_while_loading)
    assert s.set_opponent(f"py:{bot}", at_once=True) is None
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing" and s.opponent == f"py:{bot}")
    assert loads.count(f"py:{bot}") == 2 and s.seats[1].version == file_version(f"py:{bot}")
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert [g["b_version"] for g in store.games()] == [file_version(f"py:{bot}")]


def test_a_takeover_driver_rewritten_while_it_drives_me_drives_its_new_file_from_the_next_round(tmp_path, store):
    import shutil

    from agents.checkpoint import update_metadata
    from playground.bot_versions import file_version

    live = tmp_path / "driver.safetensors"
    shutil.copy(REPO / "static/bots/tank_dqn.safetensors", live)
    s, _, rec = make(store=store, round_seconds=0.5, best_of=9)
    assert s.set_assist(str(live)) is None
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing")
    loaded = s.seats[0].policy
    assert loaded is not None and s.seats[0].version == file_version(str(live))
    update_metadata(live, {"name": "retrained driver"})
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    notices = [d for k, d in rec.events if k == "notice"]
    assert [n["title"] for n in notices] == ["Bot reloaded"] and "drives from this round" in notices[0]["message"]
    assert s.seats[0].policy is not loaded and s.seats[0].version == file_version(str(live))
    reloaded = s.seats[0].policy
    live.write_bytes(live.read_bytes()[:500])  # a copy caught half written
    run_until(s, lambda: s.round_index == 4 and s.phase == "playing")
    refused = [d for k, d in rec.events if k == "notice" and d["title"] == "Bot not reloaded"]
    assert len(refused) == 1 and "drives on" in refused[0]["message"] and "tallies" not in refused[0]["message"]
    assert s.seats[0].policy is reloaded and s.seats[0].kind == "pilot"


def test_a_takeover_driver_picked_during_a_replay_branch_keeps_its_version_after_it(tmp_path, store):
    import shutil

    from agents.checkpoint import update_metadata
    from playground.bot_versions import file_version

    first, second = tmp_path / "first.safetensors", tmp_path / "second.safetensors"
    for path in (first, second):
        shutil.copy(REPO / "static/bots/tank_dqn.safetensors", path)
    update_metadata(second, {"name": "another driver"})
    s, _, rec = make(store=store, round_seconds=0.5, best_of=9)
    assert s.set_assist(str(first)) is None
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing")
    replayed = arena_class("tank")()
    replayed.reset(3)
    assert s.branch(replayed, "random", seat=0) is None
    run_until(s, lambda: s.branched and s.phase == "playing")
    assert s.set_assist(str(second)) is None  # picked while playing on from the replay: still mine after it
    s.tick()
    s.rematch()  # the branch ends with the match
    run_until(s, lambda: not s.branched and s.phase == "playing")
    assert s.seats[0].policy.spec == str(second) and s.seats[0].version == file_version(str(second))
    assert not [d for k, d in rec.events if k == "notice" and d["title"].startswith("Bot")]  # no false "changed on disk"
    update_metadata(second, {"name": "retrained"})
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert [d["title"] for k, d in rec.events if k == "notice"] == ["Bot reloaded"]


def test_a_queued_opponent_whose_file_changes_before_its_round_plays_its_new_file(tmp_path, store):
    import shutil

    from agents.checkpoint import update_metadata

    live = tmp_path / "queued.safetensors"
    shutil.copy(REPO / "static/bots/tank_dqn.safetensors", live)
    s, _, rec = make(store=store, round_seconds=0.5, best_of=9)
    run_until(s, lambda: s.round_index == 1 and s.phase == "playing" and s.arena.step_count > 5)
    assert s.set_opponent(str(live)) is None  # queued for the next round, loaded now
    s.tick()
    queued = s.pending_opponent[1]
    update_metadata(live, {"name": "retrained"})  # before its first round
    run_until(s, lambda: s.opponent == str(live) and s.phase == "playing")
    # it takes the seat as loaded, and the round start sees the file changed: the new file plays, stamped so
    assert s.seats[1].policy is not queued and [d["title"] for k, d in rec.events if k == "notice"] == ["Bot reloaded"]
    from playground.bot_versions import file_version

    assert s.seats[1].version == file_version(str(live))


def test_a_bot_slower_than_the_game_is_reported_once_with_its_time(tmp_path):
    path = tmp_path / "thinker.py"
    path.write_text("import time\nclass Bot:\n    def __init__(self, arena):\n        pass\n"
                    "    def act(self, obs):\n        time.sleep(0.012)\n        return 7\nmake_bot = Bot\n")
    s, _, rec = make(opponent=f"py:{path}", round_seconds=2.0, best_of=3)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count >= 61)  # 31 decisions: a second in
    assert [d for k, d in rec.events if k == "notice" and d["title"] == "Slow bot"], "said during the round"
    run_until(s, lambda: s.round_index == 3 and s.phase == "playing")
    slow = [d for k, d in rec.events if k == "notice" and d["title"] == "Slow bot"]
    assert len(slow) == 1, slow  # once, not every round
    ms = float(slow[0]["message"].split(" took ")[1].split(" ms")[0])
    assert 12.0 <= ms < 100.0 and "thinker.py" in slow[0]["message"]
    fast, _, rec2 = make(opponent="heuristic:5", round_seconds=0.5, best_of=3)
    run_until(fast, lambda: fast.round_index == 3 and fast.phase == "playing")
    assert not [d for k, d in rec2.events if k == "notice"]


def test_a_python_bot_that_does_not_load_is_refused_naming_it_once_and_the_match_goes_on(tmp_path):
    path = tmp_path / "halfway.py"
    path.write_text("import math\nraise RuntimeError('not finished')\n")
    s, _, rec = make()
    err = s.set_opponent(f"py:{path}")
    assert err.startswith(f"cannot use opponent 'py:{path}': running halfway.py raised RuntimeError: not finished "
                          "(halfway.py line 2)")
    assert err.count(str(path)) == 2  # the spec once, and the traceback's file line; not the spec twice
    s.tick()
    assert s.opponent == "random" and [k for k in rec.kinds() if k == "error"] == ["error"]


def test_serve_lists_each_named_bot_in_the_arenas_it_plays_and_refuses_one_that_plays_none(tmp_path):
    from playground.commands.serve import _arenas_it_plays
    from playground.errors import CliError

    assert _arenas_it_plays(f"py:{REPO / 'docs/examples/sumo_bot.py'}", "tank") == ("sumo",)
    assert _arenas_it_plays(str(REPO / "static/bots/tank_dqn.safetensors"), "sumo") == ("tank",)
    from envs.registry import ARENAS

    assert _arenas_it_plays("heuristic:2", "tank") == tuple(ARENAS)  # the variants play their family's bot
    nowhere = tmp_path / "nowhere.py"
    nowhere.write_text("def make_bot(arena):\n    raise ValueError(f'not {arena} either')\n")
    with pytest.raises(CliError, match=r"plays no arena; in soccer: .*not soccer either"):
        _arenas_it_plays(f"py:{nowhere}", "soccer")


def test_two_bots_of_one_file_name_are_told_apart_by_folder_in_the_opponent_list():
    from playground.opponent_menu import unused_label

    taken: dict[str, str] = {}
    for spec in ("py:/bots/v1/bot.py", "py:/bots/v2/bot.py", "py:/other/v2/bot.py", "heuristic:3"):
        taken[unused_label(spec, taken)] = spec
    assert list(taken) == ["bot.py", "v2/bot.py", "v2/bot.py'", "heuristic:3"]


def test_a_takeover_driver_whose_reset_fails_at_a_round_start_lets_that_round_start_normally(tmp_path):
    path = tmp_path / "flaky_reset.py"
    path.write_text("class Bot:\n    def __init__(self, arena):\n        self.resets = 0\n"
                    "    def reset(self, seed=None):\n        self.resets += 1\n"
                    "        if self.resets == 2:\n            raise RuntimeError('second reset')\n"
                    "    def act(self, obs):\n        return 0\nmake_bot = Bot\n")
    s, _, rec = make(round_seconds=0.3, best_of=3)
    assert s.set_assist(f"py:{path}") is None  # its first reset: when it takes the seat
    run_until(s, lambda: "bot_failed" in rec.kinds(), limit=2000)  # its second: round 2's start
    assert not s.seats[0].assisted and s.round_index == 2 and s.phase in ("countdown", "playing")
    run_until(s, lambda: len(s.round_results) == 2)
    assert s.round_index == 2  # round 2 was played, not skipped


def test_a_takeover_driver_whose_first_reset_fails_never_takes_the_seat(tmp_path):
    path = tmp_path / "no_start.py"
    path.write_text("class Bot:\n    def __init__(self, arena):\n        pass\n"
                    "    def reset(self, seed=None):\n        raise RuntimeError('cannot start')\n"
                    "    def act(self, obs):\n        return 0\nmake_bot = Bot\n")
    s, _, rec = make()
    assert s.set_assist(f"py:{path}") is None
    s.tick()
    failed = dict(rec.events)["bot_failed"]
    assert "cannot start" in failed["message"] and not s.seats[0].assisted


def test_serve_with_a_sumo_bot_alone_starts_in_sumo_and_with_tank_asked_says_where_it_plays(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    sumo_bot = "static/bots/sumo_ppo.safetensors"
    r = _serve("--arena", "tank", "--opponent", sumo_bot, "--db", str(tmp_path / "x.sqlite3"))
    assert r.returncode == 2 and "cannot play tank" in r.stderr and "start there with --arena sumo" in r.stderr
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "playground", "serve", "--port", str(port), "--opponent", sumo_bot,
                             "--db", str(tmp_path / "x.sqlite3")], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    import threading

    out: list[str] = []
    threading.Thread(target=lambda: out.extend(iter(lambda: proc.stdout.read(1), "")), daemon=True).start()
    try:
        deadline = time.monotonic() + 30
        while "open http://" not in "".join(out) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        text = "".join(out)
        assert text.startswith("playground serve: starting in sumo, the arena static/bots/sumo_ppo.safetensors plays"), text
        assert "open http://" in text, (proc.poll(), text)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(20)


def make_recorded(store, tmp_path, **kw):
    """``make`` with Record demos on, into datasets under ``tmp_path``."""
    from playground.recorder import Recorder

    s, pilot, rec = make(store=store, recorder_factory=lambda arena, player: Recorder(
        tmp_path / "datasets", arena, player, durable=False), **kw)
    s.set_recording(True)
    return s, pilot, rec


def wait_saved(s, episodes: int) -> None:
    """Until the writer has saved ``episodes`` rounds (it writes on its own thread), 20 s at most."""
    deadline = time.time() + 20
    while s.episodes_saved < episodes and time.time() < deadline:
        time.sleep(0.05)


def test_a_name_given_mid_round_takes_over_from_the_next_round_so_the_round_stays_whole(store, tmp_path):
    """Renamed 8 s into a round: its tally went to the new name, its recording to the old one's dataset."""
    from playground.recorder import load_dataset

    s, pilot, rec = make_recorded(store, tmp_path, best_of=3)
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    for typed in ("g", "gamedev", "gamedev2"):  # the name box sends every keystroke
        s.set_player(typed)
        s.tick()
    assert s.player == "guest" and s.snapshot()["pending_player"] == "gamedev2"
    assert [d["title"] for k, d in rec.events if k == "notice"] == ["New name from the next round"]  # said once
    run_until(s, lambda: s.round_index == 2)  # round 1 over: stored as guest's; round 2 is gamedev2's
    assert s.player == "gamedev2" and s.seats[0].name == "gamedev2"
    assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 1 and store.tally("gamedev2", "tank", "random", conditions=s.conditions).games == 0
    run_until(s, lambda: len(s.round_results) == 2)
    assert store.tally("gamedev2", "tank", "random", conditions=s.conditions).games == 1
    wait_saved(s, 2)
    root = tmp_path / "datasets"
    assert load_dataset("playground/tank/guest-v0", root).total_episodes == 1
    assert load_dataset("playground/tank/gamedev2-v0", root).total_episodes == 1
    s.set_player("ada")  # between rounds (the result showing): at once
    s.tick()
    assert s.player == "ada" and s.snapshot()["pending_player"] is None


def test_a_name_given_before_the_first_key_records_that_round_under_it(store, tmp_path):
    from playground.recorder import load_dataset

    s, pilot, rec = make_recorded(store, tmp_path, best_of=1, wait_for_pilot=True)
    s.tick()
    assert s.waiting
    s.set_player("zoe")  # the restored name arrives while the tab waits for its first key
    s.tick()
    assert s.player == "zoe" and s.snapshot()["pending_player"] is None
    pilot.key("KeyW", True)
    run_until(s, lambda: len(s.round_results) == 1)
    wait_saved(s, 1)
    assert load_dataset("playground/tank/zoe-v0", tmp_path / "datasets").total_episodes == 1
    assert store.tally("zoe", "tank", "random", conditions=s.conditions).games == 1 and store.tally("guest", "tank", "random", conditions=s.conditions).games == 0


def test_a_restored_name_takes_the_round_under_way_and_drops_its_recording_rather_than_split_it(store, tmp_path):
    from playground.recorder import load_dataset

    s, pilot, rec = make_recorded(store, tmp_path, best_of=3)
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    s.tag_round("mytag")
    s.set_player("zoe", at_once=True)  # the browser's stored name, arriving late
    s.tick()
    assert s.player == "zoe" and s.snapshot()["pending_player"] is None
    assert [d["title"] for k, d in rec.events if k == "notice"] == ["Round cut short: not recorded"]
    assert s.rec._pending_tags == []  # the dropped round's tag is not stamped on the next one
    run_until(s, lambda: len(s.round_results) == 2)
    assert store.tally("zoe", "tank", "random", conditions=s.conditions).games == 2 and store.tally("guest", "tank", "random", conditions=s.conditions).games == 0
    wait_saved(s, 1)
    time.sleep(0.3)
    assert s.episodes_saved == 1  # round 2 only: round 1 began under guest, and is not split into zoe's
    assert load_dataset("playground/tank/zoe-v0", tmp_path / "datasets").total_episodes == 1


def test_a_recorded_round_cut_short_says_it_is_not_kept(store, tmp_path, capsys):
    """An arena switch mid-round dropped 17 s of a demonstration without a word."""
    s, pilot, rec = make_recorded(store, tmp_path, best_of=3, round_seconds=30.0)
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 130)
    s.set_arena("soccer")
    s.tick()
    notes = [d for k, d in rec.events if k == "notice" and d["title"] == "Round cut short: not recorded"]
    assert len(notes) == 1 and "The 2 s of round 1 played so far are not kept" in notes[0]["message"], notes
    assert ABANDONED_NOTE in notes[0]["message"]  # the switch ended the round too: one toast says both
    assert [d["said"] for k, d in rec.events if k == "round_end" and d["outcome"] == "abandoned"] == [True]
    assert "saved before it" not in notes[0]["message"]  # (round 1: there were none)
    assert "guest's round 1 in tank was cut short after 2 s and is not recorded" in capsys.readouterr().out
    s.set_recording(False)  # not recording: nothing to say when a round is cut
    s.set_arena("tank")
    s.tick()
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    s.rematch()
    s.tick()
    assert len([d for k, d in rec.events if k == "notice" and d["title"].startswith("Round cut short")]) == 1
    # not recording: the tab says what became of the round (``said`` False), once
    assert [d["said"] for k, d in rec.events if k == "round_end" and d["outcome"] == "abandoned"] == [True, False]


def test_a_reloaded_pages_own_picks_come_back_without_an_opponent_switched_toast(store):
    s, pilot, rec = make(store=store, wait_for_pilot=True)
    s.restore("sumo", "heuristic:1")  # the last page's arena and bot, from localStorage
    s.tick()
    assert s.arena_name == "sumo" and s.opponent == "heuristic:1"
    assert [d.get("restored") for k, d in rec.events if k == "opponent"] == [True]
    s.restore("sumo", "heuristic:2")  # (the same arena: only the bot)
    s.tick()
    assert s.opponent == "heuristic:2" and [d.get("restored") for k, d in rec.events if k == "opponent"] == [True, True]
    s.set_opponent("heuristic:3")  # a pick of the person's own is news
    s.tick()
    assert [d.get("restored") for k, d in rec.events if k == "opponent"][-1] in (None, False)


def test_the_note_for_a_closed_pages_next_page_names_the_round_under_way_and_only_one_that_was_played(store):
    s, pilot, rec = make(store=store, wait_for_pilot=True, best_of=3)
    assert s.cut_short_note() is None  # waiting for the first key: nothing to lose
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 60)
    note = s.cut_short_note()
    assert note.startswith("Round 1 in tank against random ended when the page closed, after 1 s.") and ABANDONED_NOTE in note
    pilot.key("KeyW", False)
    run_until(s, lambda: s.round_index == 2 and s.phase == "playing" and s.arena.step_count > 10)
    assert s.cut_short_note() is None  # round 2, untouched so far: it would not count anyway


def test_a_name_given_mid_round_with_nothing_recorded_takes_that_round_at_once(store):
    """Only a recording ties a round to the old name; a tally alone goes to the person's name."""
    s, pilot, rec = make(store=store, best_of=1)
    pilot.key("KeyW", True)
    run_until(s, lambda: s.phase == "playing" and s.arena.step_count > 30)
    s.set_player("ada")
    s.tick()
    assert s.player == "ada" and s.snapshot()["pending_player"] is None
    run_until(s, lambda: s.phase == "match_over")
    assert store.tally("ada", "tank", "random", conditions=s.conditions).games == 1 and store.tallies("guest", "tank", conditions=s.conditions) == []


def test_switching_arena_away_from_a_markov_ensemble_is_a_notice_too(store, tmp_path):
    from agents.bc import collect
    from agents.markov import fit_markov
    from agents.specs import make_policy

    teacher, opp = make_policy("heuristic:5", "shooter"), make_policy("random", "shooter")
    o, a, _ = collect("shooter", teacher, opp, 1, seed=0, time_limit=4.0)
    path = fit_markov("shooter", [(o, a)], features=4).save(tmp_path / "eve.markov.json")
    s, _, rec = make("shooter", store=store, best_of=9, opponent=f"markov:{path}")
    s.set_arena("tank")
    s.tick()
    assert not [d for k, d in rec.events if k == "error"], rec.events
    notes = [d for k, d in rec.events if k == "notice"]
    assert notes and notes[-1]["message"] == "eve.markov.json plays shooter only, so tank starts against heuristic:3."
    # that notice named the new opponent: the tab's "Opponent switched" toast is not said again
    assert [(d["spec"], d.get("said")) for k, d in rec.events if k == "opponent"] == [("heuristic:3", True)]


def test_in_a_blind_session_a_slow_hidden_bot_is_not_announced_as_one(tmp_path):
    # "Slow bot: Opponent B took ..." would tell the player that Opponent B is a bot
    from playground.blind import BlindRun

    path = tmp_path / "thinker.py"
    path.write_text("import time\nclass Bot:\n    def __init__(self, arena):\n        pass\n"
                    "    def act(self, obs):\n        time.sleep(0.012)\n        return 7\nmake_bot = Bot\n")
    s, _, rec = make(opponent="random", round_seconds=1.5, best_of=3)
    run = BlindRun([f"py:{path}", "random"], 1, arena="tank", player="guest", seed=0, ask=False)
    s.start_blind(run)
    run_until(s, lambda: run.complete)
    assert not [d for k, d in rec.events if k == "notice" and d["title"] == "Slow bot"]


def test_rounds_a_full_disk_refused_are_stored_once_it_has_room_and_named_in_the_log_if_never(disk, capsys):
    with Store(disk.path / "s.sqlite3") as store:
        s, _, rec = make(store=store, best_of=9, play_all=True)
        run_until(s, lambda: len(s.round_results) == 1)
        assert len(store.games()) == 1
        disk.fill()
        run_until(s, lambda: len(s.round_results) == 2)
        errors = [d["message"] for k, d in rec.events if k == "error"]
        assert len(store.games()) == 1 and len(s.unstored_rounds) == 1
        assert any("could not record the round" in m and "stored after a later round" in m for m in errors), errors
        ended_second = time.time()
        disk.free()
        run_until(s, lambda: len(s.round_results) == 3)
        games = store.games()
        assert len(games) == 3 and s.unstored_rounds == [] and s.rounds_recorded == 3
        assert [g["seed"] for g in games] == [g["seed"] for g in sorted(games, key=lambda g: g["created_at"])]
        assert games[1]["created_at"] <= ended_second < games[2]["created_at"]  # the late one keeps its time
        assert ("notice", "Earlier rounds stored") in [(k, d.get("title")) for k, d in rec.events]
        assert store.tally("guest", "tank", "random", conditions=s.conditions).games == 3
        disk.fill()  # and a round the store still refuses when the tab goes is named in the server's log
        run_until(s, lambda: len(s.round_results) == 4)
        capsys.readouterr()
        s.close()
        lost = [line for line in capsys.readouterr().err.splitlines() if "lost with this tab" in line]
        assert len(lost) == 1 and json.loads(lost[0].split(": ", 2)[2])["seed"] == s.round_seed
        disk.free()
    with Store(disk.path / "s.sqlite3") as store:
        assert len(store.games()) == 3  # nothing stored twice, nothing half written


def test_a_sumo_ball_that_drives_off_by_itself_is_not_told_it_was_pushed(store, tmp_path):
    # "Round 2: LOSS / pushed off the ring" when the person drove off the edge alone, far from the bot
    from playground.hud import cause_text

    still = tmp_path / "still.py"  # a rival that never moves: nobody pushes anybody
    still.write_text("def make_bot(arena):\n    class B:\n        def act(self, obs):\n"
                     "            return 16  # idle\n    return B()\n")
    s, pilot, rec = make("sumo", store=store, opponent=f"py:{still}", round_seconds=20.0)
    pilot.key("KeyD", True)  # straight off the side of the disc
    run_until(s, lambda: any(k == "round_end" for k, _ in rec.events), limit=4000)
    end = next(d for k, d in rec.events if k == "round_end")
    assert end["cause"] == "ring_out" and end["outcome"] == "loss" and end["detail"] == "fell", end
    assert cause_text(end["cause"], detail=end["detail"]) == "off the ring, nobody pushed"


def test_a_series_is_stored_with_its_planned_length(store):
    # a study's `games --per-match` reads "7 of 10": the store keeps best-of with the match
    s, pilot, rec = make(store=store, best_of=3, play_all=True)
    pilot.key("KeyW", True)
    run_until(s, lambda: len(s.round_results) == 1, limit=4000)
    assert store.match_plans() == {s.match_id: (3, True)}
