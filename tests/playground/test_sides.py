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
from playground.store import Store


class Events:
    def __init__(self):
        self.seen: list[tuple[str, dict]] = []

    def on_frame(self, session, state):
        pass

    def on_event(self, session, kind, data):
        self.seen.append((kind, data))

    def of(self, kind):
        return [d for k, d in self.seen if k == kind]


def _session(arena="sumo", **kw):
    pilot = PilotInput(KeyMap(arena, arena_class(arena).controller))
    kw.setdefault("opponent", "heuristic:5")
    kw.setdefault("countdown", 0.05)
    kw.setdefault("result_seconds", 0.05)
    s = Session(arena, pilot=pilot, seed=3, **kw)
    ev = Events()
    s.viewers.append(ev)
    return s, pilot, ev


def _play(s, until, limit=400_000):
    for _ in range(limit):
        if until():
            return
        s.tick()
    raise AssertionError("the session never got there")


@pytest.fixture
def store(tmp_path):
    st = Store(tmp_path / "t.sqlite3")
    yield st
    st.close()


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
