"""The seat a person plays (``Session(sides=...)``): swapped every round by default in the web UI,
since seats are not alike in every arena, with each round stored, recorded and scored from the
seat the person actually sat in."""

from __future__ import annotations

import time

import pytest

from envs.registry import arena_class
from playground.pilot import KeyMap, PilotInput
from playground.recorder import Recorder, load_dataset
from playground.session import Session
from test_session import Recorder as Events, run_until as _play, store  # noqa: F401  (the same headless-session helpers)


def _session(arena="sumo", **kw):
    pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
    kw.setdefault("opponent", "heuristic:5")
    kw.setdefault("countdown", 0.05)
    kw.setdefault("result_seconds", 0.05)
    s = Session(arena, pilot=pilot, seed=3, **kw)
    ev = Events()
    s.viewers.append(ev)
    return s, pilot, ev


def test_swapped_sides_seat_the_person_in_seat_0_then_1_and_score_each_round_from_that_seat(store, tmp_path):
    root = tmp_path / "datasets"
    s, pilot, ev = _session(sides="swap", best_of=4, play_all=True, round_seconds=6.0, store=store,
                            recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)
    pilot.key("KeyW", True)  # drive at the rival all round: heuristic:5 wins some, the clock others
    seats_seen = []

    def round_over():
        if s.phase == "playing" and (not seats_seen or len(seats_seen) < s.round_index):
            seats_seen.append(s.mine)
            assert s.seats[s.mine] is s.me and s.seats[1 - s.mine] is s.them and s.me.kind == "pilot"
        return s.phase == "match_over"

    _play(s, round_over)
    assert seats_seen == [0, 1, 0, 1]
    assert [d["seat"] for d in ev.of("round_start")] == [1, 0, 1]  # (round 1 started before the viewer came)
    ends = ev.of("round_end")
    rows = store.games(match_id=s.match_id)
    assert [r["a_seat"] for r in rows] == [0, 1, 0, 1]
    for seat, end, row in zip(seats_seen, ends, rows):
        winner = end["winner"]  # the seat that won, in the arena
        mine = "draw" if winner is None else "win" if winner == seat else "loss"
        assert row["outcome"] == end["outcome"] == mine, (seat, end, row)
    assert any(r["outcome"] == "loss" for r in rows) or any(r["outcome"] == "win" for r in rows)  # not all draws
    # the match score is the person's rounds, whichever seat they won them from
    person_wins = sum(r["outcome"] == "win" for r in rows)
    snap = s.snapshot()
    assert snap["round_wins"][snap["mine"]] == person_wins
    assert snap["round_wins"][1 - snap["mine"]] == sum(r["outcome"] == "loss" for r in rows)
    # each recorded round is the person's own seat: its observations, its keys, its outcome
    deadline = time.time() + 20
    while s.episodes_saved < 4 and time.time() < deadline:
        time.sleep(0.05)
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    metas = list(ds.storage.get_episode_metadata(list(range(ds.total_episodes))))
    assert [m["seat"] for m in metas] == [0, 1, 0, 1]
    assert [m["outcome"] for m in metas] == [r["outcome"] for r in rows]
    push_y = arena_class("sumo").controller.names.index("force_y")
    for ep, m in zip(ds.iterate_episodes(), metas):
        assert (ep.actions[:, push_y] == 1.0).all()  # W held, as the person's own controls
        assert ep.rewards[-1] == {"win": 1.0, "loss": -1.0, "draw": 0.0}[m["outcome"]]


def test_the_person_drives_the_seat_they_sit_in():
    # round 2: the person's keys go to the arena's seat 1, the bot's decisions to seat 0
    s, pilot, _ = _session("tank", sides="swap", best_of=3, play_all=True, round_seconds=1.0, opponent="random")
    pilot.key("KeyW", True)
    _play(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert s.mine == 1
    executed = []
    step = s.arena.step_trusted
    s.arena.step_trusted = lambda c0, c1: (executed.append((list(c0), list(c1))), step(c0, c1))[1]  # a spy on the real step
    for _ in range(30):
        s.tick()
    forward = arena_class("tank").controller.names.index("move_y")
    assert executed and all(c1[forward] == 1.0 for _, c1 in executed)
    assert not all(c0[forward] == 1.0 for c0, _ in executed)  # random's rows, not my W


@pytest.mark.parametrize("sides, want", [("0", [0, 0, 0]), ("1", [1, 1, 1])])
def test_a_fixed_side_keeps_its_seat_every_round(sides, want):
    s, pilot, ev = _session("tank", sides=sides, best_of=3, play_all=True, round_seconds=0.5, opponent="random")
    pilot.key("KeyW", True)
    _play(s, lambda: s.phase == "match_over")
    assert [d["seat"] for d in ev.of("round_start")] == want[1:]  # (round 1 started before the viewer came)


def test_a_side_picked_mid_match_applies_from_the_next_round():
    s, pilot, ev = _session("tank", sides="0", best_of=3, play_all=True, round_seconds=0.5, opponent="random")
    pilot.key("KeyW", True)
    _play(s, lambda: s.phase == "playing")
    s.set_sides("1")
    s.tick()
    assert s.mine == 0 and s.sides == "1"  # the round on screen keeps its seats
    _play(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert s.mine == 1
    with pytest.raises(ValueError, match="sides must be one of swap, 0, 1"):
        s.set_sides("left")
    with pytest.raises(ValueError, match="sides must be one of"):
        Session("tank", sides="2")


def test_a_spectated_bot_stays_in_seat_0_and_taking_the_seat_back_swaps_again():
    s, pilot, ev = _session("tank", sides="swap", best_of=3, play_all=True, round_seconds=0.5, opponent="random")
    s.spectate("heuristic:5")
    _play(s, lambda: s.spectating and s.round_index == 2 and s.phase == "playing")
    assert s.mine == 0 and s.seats[0] is s.me and s.me.kind == "bot"
    s.spectate(None)
    pilot.key("KeyW", True)
    _play(s, lambda: not s.spectating and s.round_index == 2 and s.phase == "playing")
    assert s.mine == 1 and s.seats[1].kind == "pilot"


def test_a_side_picked_before_anything_is_played_seats_that_round_at_once(tmp_path):
    # a reloaded tab restores its "always seat 1" while round 1 waits for the first key: round 1 is in seat 1
    root = tmp_path / "datasets"
    s, pilot, ev = _session("tank", sides="swap", best_of=3, round_seconds=0.5, opponent="random", wait_for_pilot=True,
                            recorder_factory=lambda arena, player: Recorder(root, arena, player, durable=False))
    s.set_recording(True)
    s.tick()
    assert s.waiting and s.mine == 0 and s.round_index == 1
    s.set_sides("1")
    s.tick()
    assert s.mine == 1 and s.round_index == 1 and s.waiting  # the same round 1, still waiting for the key
    assert ev.of("round_start")[-1] == {"round": 1, "of": 3, "seat": 1}
    pilot.key("KeyW", True)
    _play(s, lambda: s.round_index == 2 and s.phase == "countdown")
    deadline = time.time() + 20
    while s.episodes_saved < 1 and time.time() < deadline:
        time.sleep(0.05)
    ds = load_dataset(s.rec.recorder.dataset_id, root)
    assert [m["seat"] for m in ds.storage.get_episode_metadata([0])] == [1]  # recorded from the seat it played


def test_swapped_rounds_come_in_pairs_on_one_seed_and_the_bot_keeps_its_draw(store):
    # as headless games do: round 2 replays round 1's start with the seats swapped; round 3 is a new pair
    s, pilot, _ = _session("sumo", sides="swap", best_of=4, play_all=True, round_seconds=0.5, store=store)
    pilot.key("KeyW", True)
    styles = []
    _play(s, lambda: (s.phase == "playing" and len(styles) < s.round_index
                      and styles.append(s.them.policy.middle_radius)) or s.phase == "match_over")
    seeds = [r["seed"] for r in store.games(match_id=s.match_id)]
    assert seeds[0] == seeds[1] and seeds[2] == seeds[3] and seeds[0] != seeds[2], seeds
    assert styles[0] == styles[1] and styles[2] == styles[3] and styles[0] != styles[2], styles  # heuristic:5's style
    s0, _, _ = _session("sumo", sides="0", best_of=2, play_all=True, round_seconds=0.5, store=store)
    s0.pilot.key("KeyW", True)
    _play(s0, lambda: s0.phase == "match_over")
    fixed = [r["seed"] for r in store.games(match_id=s0.match_id)]
    assert fixed[0] != fixed[1]  # a fixed seat: every round a new start


def test_seats_keep_alternating_across_matches_so_one_round_matches_are_fair_too(store):
    # a match restarts at round 1; the person's seat does not: best-of-1 matches alternate seats
    s, pilot, _ = _session("tank", sides="swap", best_of=1, round_seconds=0.3, opponent="random", store=store)
    pilot.key("KeyW", True)
    for _ in range(4):
        _play(s, lambda: s.phase == "match_over")
        s.rematch()
        s.tick()
    seats = [r["a_seat"] for r in store.games()]
    assert seats == [0, 1, 0, 1], seats


def test_a_blind_session_seats_each_hidden_opponent_on_both_seats():
    # the schedule says who plays; the seat alternates per opponent, so no opponent is met in one seat only
    from playground.blind import BlindRun

    s, pilot, _ = _session("tank", sides="swap", round_seconds=0.3, opponent="random")
    run = BlindRun(["random", "heuristic:1", "heuristic:2"], 2, arena="tank", player="guest", seed=0)
    s.start_blind(run)
    pilot.key("KeyW", True)
    seen: list[tuple[str, int]] = []
    for _ in range(200_000):
        if run.complete and run.question is None:
            break
        if run.question is not None:
            run.answer(run.question, "bot")
        if s.phase == "playing" and s.blind is not None and len(seen) < run.position + 1:
            seen.append((run.entry, s.mine, s.round_seed))
        s.tick()
    assert len(seen) == 6
    for entry in ("random", "heuristic:1", "heuristic:2"):
        assert sorted(seat for e, seat, _ in seen if e == entry) == [0, 1], seen
        assert len({seed for e, _, seed in seen if e == entry}) == 1, seen  # one start, played from both seats


def test_going_back_to_swapping_seats_the_next_round_in_the_other_seat_on_the_last_rounds_seed(store):
    s, pilot, ev = _session("tank", sides="0", best_of=5, play_all=True, round_seconds=0.3, opponent="random", store=store)
    pilot.key("KeyW", True)
    _play(s, lambda: s.round_index == 2 and s.phase == "countdown")  # round 1 played in seat 0
    s.set_sides("swap")
    s.tick()
    assert ev.of("sides")[-1] == {"sides": "swap", "when": "now"}  # round 2 had not been played: it moved at once
    _play(s, lambda: s.round_index == 3 and s.phase == "countdown")
    rows = store.games(match_id=s.match_id)
    assert [r["a_seat"] for r in rows] == [0, 1] and rows[0]["seed"] == rows[1]["seed"], rows
    _play(s, lambda: s.phase == "playing")
    s.set_sides("1")
    s.tick()
    assert ev.of("sides")[-1] == {"sides": "1", "when": "next_round"}  # the round under way keeps its seat


def test_the_wait_for_a_blind_sessions_first_round_shows_the_seat_it_is_played_in():
    from playground.blind import PERSON, BlindRun

    s, pilot, _ = _session("tank", sides="swap", round_seconds=0.3, opponent="random")
    pilot.key("KeyW", True)
    _play(s, lambda: s.round_index == 2 and s.phase == "playing")
    assert s.mine == 1  # the round before the session: seat 1
    run = BlindRun([PERSON, "random"], 1, arena="tank", player="guest", seed=0)
    assert run.plan[0] == PERSON  # (seed 0) so round 1 waits for a person to join
    s.start_blind(run)
    for _ in range(30):
        s.tick()
    assert s.blind is run and s.phase == "round_over" and s.mine == run.person_seat() == 0  # the wait: in seat 0


def test_a_reloaded_page_goes_on_from_the_browsers_last_turn():
    # the last round of the page before was in seat 0 on seed 4242: the unplayed round 1 becomes its seat-1 pair
    s, pilot, ev = _session("tank", sides="swap", round_seconds=0.3, opponent="random", wait_for_pilot=True)
    s.tick()
    assert s.waiting and s.mine == 0
    s.resume_turn(0, 4242)
    s.tick()
    assert s.mine == 1 and s.round_seed == 4242 and s.round_index == 1 and s.waiting
    s.resume_turn(1, 7)  # once the session has a turn of its own (or took one), a later one changes nothing
    s.tick()
    assert s.last_turn == (0, 4242) and s.mine == 1
    t, _, _ = _session("tank", sides="swap", round_seconds=0.3, opponent="random", wait_for_pilot=True)
    t.resume_turn(1, 99)  # the last round was in seat 1: seat 0 next, a fresh start
    t.tick()
    assert t.mine == 0 and t.round_seed != 99
    with pytest.raises(ValueError, match="a turn is a seat"):
        t.resume_turn(2, 5)
