"""Soccer-specific rules: goals and kickoffs, boost, car handling, mirroring, the final whistle; and
the sudden-death variant's overtime."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from agents.specs import make_policy
from envs.arena import PHYSICS_DT
from envs.soccer import (
    BOOST_DRAIN,
    BOOST_SPEED,
    GOAL_HALF_WIDTH,
    KICKOFF_Y,
    MAX_SPEED,
    PITCH_HALF_LENGTH,
    REVERSE_SPEED,
    SoccerArena,
    SoccerSuddenDeathArena,
    seed_reward_terms,
    seed_shaped_reward,
)

IDLE = np.zeros(3, np.float32)


def _arena(seed: int = 0, **kwargs) -> SoccerArena:
    a = SoccerArena(**kwargs)
    a.reset(seed)
    return a


def _park_cars(a: SoccerArena) -> None:
    """Cars out of the ball's way, near the side walls, at rest."""
    a.place_car(0, -8.0, -4.0, math.pi / 2)
    a.place_car(1, 8.0, 4.0, -math.pi / 2)


def _run(a: SoccerArena, steps: int, c0=IDLE, c1=IDLE) -> list:
    events = []
    for _ in range(steps):
        if a.done:
            break
        events.extend(a.step(c0, c1))
    return events


@pytest.mark.parametrize("direction,scorer", [(1.0, 0), (-1.0, 1)])
def test_ball_into_goal_scores_for_the_attacker_and_kicks_off(direction, scorer):
    a = _arena(3)
    _park_cars(a)
    a.place_ball(1.0, direction * (PITCH_HALF_LENGTH - 3.0), 0.0, direction * 15.0)
    events: list = []
    while not any(e.kind == "kickoff" for e in events):
        assert a.step_count < 60, "the ball never went in"
        events = a.step(IDLE, IDLE)
    assert [(e.kind, e.seat) for e in events] == [("goal", scorer), ("kickoff", -1)]
    expected = [0.0, 0.0]
    expected[scorer] = 1.0
    assert a.score() == tuple(expected)
    assert a.seat_status(scorer)["goals"] == 1.0
    # the kickoff re-centred the ball at rest and put both cars on their spots, facing it
    s = a.render_state()
    assert (s["ball"]["x"], s["ball"]["y"], s["ball"]["vx"], s["ball"]["vy"]) == (0.0, 0.0, 0.0, 0.0)
    assert s["cars"][0]["y"] == pytest.approx(-KICKOFF_Y)
    assert s["cars"][1]["y"] == pytest.approx(KICKOFF_Y)
    assert math.cos(s["cars"][0]["angle"] - math.pi / 2) > 0.9  # facing up the pitch
    assert math.cos(s["cars"][1]["angle"] + math.pi / 2) > 0.9  # facing down the pitch
    assert s["goals"] == expected
    # play goes on after the kickoff
    assert not a.done
    assert not any(e.kind == "goal" for e in _run(a, 30))


def test_ball_wide_of_the_posts_bounces_back_without_a_goal():
    a = _arena(0)
    _park_cars(a)
    a.place_ball(GOAL_HALF_WIDTH + 2.0, PITCH_HALF_LENGTH - 4.0, 0.0, 15.0)
    events = _run(a, 90)
    assert not any(e.kind == "goal" for e in events)
    assert a.score() == (0.0, 0.0)
    assert a.ball.velocity.y < 0.0  # came back off the end wall


def test_ball_on_the_line_is_not_yet_a_goal():
    """The whole ball must cross: half over the line is still in play."""
    a = _arena(0)
    _park_cars(a)
    a.place_ball(0.0, PITCH_HALF_LENGTH + 0.5, 0.0, 0.0)
    assert not any(e.kind == "goal" for e in _run(a, 10))
    a.place_ball(0.0, PITCH_HALF_LENGTH + 0.5, 0.0, 3.0)
    assert any(e.kind == "goal" and e.seat == 0 for e in _run(a, 30))


def test_boost_drains_is_finite_and_raises_top_speed():
    a = _arena(0)
    a.place_ball(9.0, 0.0)  # out of the way
    a.place_car(0, 0.0, -16.0, math.pi / 2)
    a.cars[0].boost = 1.0
    boost = np.array([0.0, 0.0, 1.0], np.float32)  # boost alone pushes forward
    levels = []
    top = 0.0
    for _ in range(int(1.0 / BOOST_DRAIN / PHYSICS_DT) + 30):
        a.step(boost, IDLE)
        levels.append(a.seat_status(0)["boost"])
        top = max(top, abs(a.cars[0].body.velocity))
    assert all(x >= y for x, y in zip(levels, levels[1:])), "boost must only drain while held"
    assert levels[-1] == 0.0 and not a.cars[0].boosting
    assert a.render_state()["cars"][0]["boosting"] is False
    assert MAX_SPEED < top <= BOOST_SPEED + 1e-6
    # a full tank lasts 1 / BOOST_DRAIN seconds
    assert levels.index(0.0) == pytest.approx(1.0 / BOOST_DRAIN / PHYSICS_DT, abs=1)
    # with the button up it refills, slowly
    _run(a, 60)
    assert 0.0 < a.cars[0].boost < 0.15


def test_throttle_top_speed_and_reverse_are_capped():
    a = _arena(0)
    a.place_ball(9.0, 0.0)
    a.place_car(0, 0.0, -14.0, math.pi / 2)
    _run(a, 100, np.array([1.0, 0.0, 0.0], np.float32))
    assert a.cars[0].body.velocity.y == pytest.approx(MAX_SPEED, abs=0.05)
    _run(a, 100, np.array([-1.0, 0.0, 0.0], np.float32))  # brake, then reverse
    assert a.cars[0].body.velocity.y == pytest.approx(-REVERSE_SPEED, abs=0.05)


def test_steering_needs_speed_and_tyres_kill_sideways_slide():
    a = _arena(0)
    a.place_ball(9.0, 0.0)
    a.place_car(0, 0.0, -10.0, math.pi / 2)
    _run(a, 30, np.array([0.0, 1.0, 0.0], np.float32))  # steer without moving
    assert a.cars[0].body.angle == pytest.approx(math.pi / 2, abs=1e-6)
    _run(a, 30, np.array([1.0, 1.0, 0.0], np.float32))  # driving and steering right
    assert a.cars[0].body.angle < math.pi / 2 - 0.3, "steer +1 turns right (clockwise)"
    a.place_car(0, 0.0, -10.0, math.pi / 2, vx=8.0, vy=0.0)  # sliding sideways
    _run(a, 30)
    assert abs(a.cars[0].body.velocity.x) < 0.5  # the tyres ate the sideways slide


def test_controls_are_car_relative_for_both_seats():
    """Full throttle from kickoff drives each car towards the ball at the centre."""
    a = _arena(5)
    fwd = np.array([1.0, 0.0, 0.0], np.float32)
    y0, y1 = a.cars[0].body.position.y, a.cars[1].body.position.y
    _run(a, 30, fwd, fwd)
    assert a.cars[0].body.position.y > y0 + 1.0
    assert a.cars[1].body.position.y < y1 - 1.0


def test_symmetric_placement_gives_equal_observations():
    a = _arena(0)
    a.place_ball(0.0, 0.0, 0.0, 0.0)
    a.place_car(0, 2.0, -6.0, 1.2, vx=1.0, vy=3.0)
    a.place_car(1, -2.0, 6.0, 1.2 + math.pi, vx=-1.0, vy=-3.0)
    a.cars[0].boost = a.cars[1].boost = 0.3
    o0, o1 = a.observe(0), a.observe(1)
    np.testing.assert_allclose(o0, o1, atol=1e-6)
    # and after some identical driving the world stays mirrored
    c = np.array([1.0, 0.4, 0.0], np.float32)
    _run(a, 20, c, c)
    np.testing.assert_allclose(a.observe(0), a.observe(1), atol=1e-4)


def test_each_seat_attacks_plus_y():
    a = _arena(0)
    a.place_ball(3.0, -8.0)  # in seat 0's half
    f = a.features.index
    o0, o1 = a.observe(0), a.observe(1)
    assert o0[f["ball_y"]] < 0.0 < o1[f["ball_y"]]
    assert o0[f["ball_x"]] > 0.0 > o1[f["ball_x"]]
    assert o0[f["ball_own_goal_distance"]] < o0[f["ball_rival_goal_distance"]]
    assert o1[f["ball_own_goal_distance"]] > o1[f["ball_rival_goal_distance"]]


def _score(a: SoccerArena, seat: int) -> None:
    sign = 1.0 if seat == 0 else -1.0
    a.place_ball(0.0, sign * (PITCH_HALF_LENGTH - 1.0), 0.0, sign * 15.0)
    for _ in range(30):
        if any(e.kind == "goal" for e in a.step(IDLE, IDLE)):
            return
    raise AssertionError("no goal")


def test_time_up_with_more_goals_wins():
    a = _arena(0, time_limit=2.0)
    _score(a, 1)
    events = _run(a, 200)
    assert a.done and a.winner == 1 and a.end_cause == "goals"
    assert any(e.kind == "timeout" for e in events)
    assert a.step_count == 120


def test_time_up_with_equal_goals_is_a_draw():
    a = _arena(0, time_limit=2.0)
    _score(a, 0)
    _score(a, 1)
    assert a.score() == (1.0, 1.0)
    _run(a, 200)
    assert a.done and a.winner is None and a.end_cause == "timeout"


def test_score_diff_feature_follows_goals():
    a = _arena(0)
    _score(a, 0)
    i = a.features.index["score_diff"]
    assert a.observe(0)[i] > 0.0 > a.observe(1)[i]


def test_action_table_is_the_seed_discretisation():
    """Seed §4.2: throttle and steer in {-1, 0, 1}, boost in {0, 1}: 18 actions."""
    t = SoccerArena.actions
    assert len(t) == 18
    c = SoccerArena.controller
    assert c.names == ("throttle", "steer", "boost")
    rows = {tuple(r) for r in t.table.tolist()}
    assert rows == set(itertools.product((-1.0, 0.0, 1.0), (-1.0, 0.0, 1.0), (0.0, 1.0)))
    row = dict(zip(t.names, t.table.tolist()))
    assert row["fwd_left_boost"] == [1.0, -1.0, 1.0]
    assert row["rev_right"] == [-1.0, 1.0, 0.0]
    assert row["coast_straight"] == [0.0, 0.0, 0.0]


def test_seed_artificial_rewards_favour_good_play():
    """Seed §4.1: goal-side, near the ball, ball up the pitch, driving straight on > the reverse."""
    a = _arena(0)
    a.place_ball(0.0, 8.0)
    a.place_car(0, 0.0, 6.0, math.pi / 2)  # just behind the ball, facing the rival goal
    a.place_car(1, 0.0, 14.0, -math.pi / 2)  # ahead of it (for seat 1: behind, far from its goal)
    a.cars[0].boost = a.cars[1].boost = 1.0
    drive = np.array([1.0, 0.0, 0.0], np.float32)
    flail = np.array([-1.0, 1.0, 1.0], np.float32)
    terms = seed_reward_terms(a.observe(0), drive)
    assert terms["behind_ball"] == 1.0 and terms["near_goal"] > 0.0
    assert terms["forwards"] == terms["straight"] == terms["save_boost"] == 1.0
    good = seed_shaped_reward(a.observe(0), drive)
    assert good > seed_shaped_reward(a.observe(0), flail)
    assert good > seed_shaped_reward(a.observe(1), drive)
    best = 0.1 * (3.0 + 0.3 + 0.1 + 0.2) + 0.2 * (0.6 + 0.6 + 0.1)
    shortfall = 0.1 * (3.0 * (1.0 - terms["near_ball"]) + 0.3 * (1.0 - terms["near_goal"]))
    assert good == pytest.approx(best - shortfall)


@pytest.mark.parametrize("seat", [0, 1])
def test_heuristic_scores_against_an_idle_rival_from_either_seat(seat):
    """The tuning keeps goals reachable: the scripted bot scores within 20 s of kickoff."""
    a = _arena(11)
    bot = make_policy("heuristic:5", "soccer")
    bot.reset(0)
    c = IDLE
    for _ in range(int(20.0 / PHYSICS_DT)):
        if a.step_count % 2 == 0:
            c = a.controller.validate(bot.act(a.observe(seat)))
        events = a.step(c, IDLE) if seat == 0 else a.step(IDLE, c)
        if any(e.kind == "goal" for e in events):
            break
    assert a.score()[seat] == 1.0 and a.score()[1 - seat] == 0.0


# ---------------------------------------------------------------------- soccer-sudden-death (seed 002_ sec. 2.1.4)
def _sudden(seed: int = 0, time_limit: float = 2.0) -> SoccerSuddenDeathArena:
    a = SoccerSuddenDeathArena(time_limit=time_limit)
    a.reset(seed)
    return a


def test_sudden_death_is_soccer_until_the_clock_ends_level():
    a = _sudden()
    assert a.family == "soccer" and a.features.names == SoccerArena.features.names
    assert a.actions.names == SoccerArena.actions.names and a.overtime_steps == a.max_steps == 120
    _park_cars(a)
    _score(a, 0)  # a goal in regular time kicks off as in soccer
    assert a.score() == (1.0, 0.0) and not a.done and a.overtime_left is None


def test_a_level_game_goes_to_overtime_and_the_next_goal_wins_it():
    a = _sudden()
    _park_cars(a)
    events = _run(a, 125)
    assert not a.done and a.step_count == 125 and a.score() == (0.0, 0.0)
    assert not any(e.kind == "timeout" for e in events)  # the clock ran out, the match did not
    assert a.overtime_left == pytest.approx((240 - 125) * PHYSICS_DT)
    i = a.features.index["time_left"]
    assert a.time_left == 0.0 and a.observe(0)[i] == a.observe(1)[i] == 0.0  # regular time left: none
    _score(a, 1)
    assert a.done and a.winner == 1 and a.end_cause == "sudden_death" and a.score() == (0.0, 1.0)
    assert [e.kind for e in a.events] == ["goal"]  # no kickoff after the winning goal
    assert a.step_count < 240


def test_a_goalless_overtime_ends_at_the_cap_in_a_draw():
    a = _sudden(1)
    _park_cars(a)
    _run(a, 1000)
    assert a.done and a.winner is None and a.end_cause == "overtime_draw"
    assert a.step_count == 240 and a.overtime_left == 0.0
    assert any(e.kind == "timeout" for e in a.events)
    assert set(a.end_causes) == {"goals", "sudden_death", "overtime_draw"}


def test_a_lead_at_full_time_wins_on_goals_without_overtime():
    a = _sudden()
    _park_cars(a)
    _score(a, 1)
    _run(a, 1000)
    assert a.done and a.winner == 1 and a.end_cause == "goals" and a.step_count == 120
    assert a.overtime_left is None
