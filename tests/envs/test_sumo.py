"""Sumo-specific rules: ring outs, the seed's Eq. 3 features, mirrored seats, shoves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.specs import make_policy
from envs.arena import PHYSICS_DT
from envs.sumo import (
    ACTIONS,
    CONTROLLER,
    PLATFORM_RADIUS,
    SHOVE_RECOIL,
    SHOVE_SPEED,
    SPEED_BOUND,
    START_JITTER,
    SumoArena,
)

IDLE = CONTROLLER.neutral()


def _controls(force_x: float = 0.0, force_y: float = 0.0, shove: float = 0.0) -> np.ndarray:
    return np.array([force_x, force_y, shove], np.float32)


def _place(a: SumoArena, p0, p1, v0=(0.0, 0.0), v1=(0.0, 0.0)) -> None:
    for ball, p, v in ((a.balls[0], p0, v0), (a.balls[1], p1, v1)):
        ball.body.position = p
        ball.body.velocity = v


def _feature(a: SumoArena, seat: int, name: str) -> float:
    return float(a.observe(seat)[a.features.index[name]])


def _run(a: SumoArena, c0, c1, max_steps: int = 600) -> None:
    for _ in range(max_steps):
        if a.done:
            return
        a.step(c0, c1)


def test_pushed_off_the_disc_is_a_ring_out_for_the_pusher():
    a = SumoArena()
    a.reset(0)
    # seat 0 just inside seat 1, on the line from the centre: shove it north, off the edge
    _place(a, (0.0, 2.0), (0.0, 3.05))
    _run(a, _controls(force_y=1.0, shove=1.0), IDLE)
    assert a.done and a.winner == 0 and a.end_cause == "ring_out"
    outs = [e for e in a.events if e.kind == "ring_out"]
    assert len(outs) == 1 and outs[0].seat == 0 and outs[0].detail == "pushed"
    assert a.balls[1].body.position.length > PLATFORM_RADIUS >= a.balls[0].body.position.length


def test_rolling_off_alone_loses_and_credits_the_other_seat():
    a = SumoArena()
    a.reset(1)
    _place(a, (PLATFORM_RADIUS - 0.05, 0.0), (-1.0, 0.0), v0=(2.0, 0.0))
    _run(a, IDLE, IDLE, 30)
    assert a.done and a.winner == 1 and a.end_cause == "ring_out"
    assert [(e.kind, e.seat, e.detail) for e in a.events] == [("ring_out", 1, "fell")]


def test_both_out_on_the_same_step_is_a_draw():
    a = SumoArena()
    a.reset(2)
    edge = PLATFORM_RADIUS - 0.01
    _place(a, (edge, 0.0), (-edge, 0.0), v0=(3.0, 0.0), v1=(-3.0, 0.0))
    a.step(IDLE, IDLE)
    assert a.done and a.winner is None and a.end_cause == "double_ring_out"
    assert sorted(e.seat for e in a.events if e.kind == "ring_out") == [0, 1]


def test_time_up_is_a_stalemate_draw():
    a = SumoArena(time_limit=0.5)
    a.reset(3)
    _run(a, IDLE, IDLE)
    assert a.done and a.winner is None and a.end_cause == "stalemate"
    assert [e.kind for e in a.events] == ["timeout"]


def test_start_is_mirrored_through_the_centre_with_small_jitter():
    for seed in range(10):
        a = SumoArena()
        a.reset(seed)
        p0, p1 = a.balls[0].body.position, a.balls[1].body.position
        assert p0.y < 0.0 < p1.y, "seat 0 starts in the lower half, seat 1 in the upper"
        assert abs(p0.x + p1.x) <= START_JITTER and abs(p0.y + p1.y) <= START_JITTER
        assert a.balls[0].body.velocity.length == a.balls[1].body.velocity.length == 0.0


def test_mirrored_state_gives_both_seats_the_same_observation():
    a = SumoArena()
    a.reset(4)
    a.step(IDLE, IDLE)  # any time: both seats share the clock
    _place(a, (1.3, -2.1), (-1.3, 2.1), v0=(0.7, 1.9), v1=(-0.7, -1.9))
    a.balls[0].cooldown = a.balls[1].cooldown = 17
    np.testing.assert_allclose(a.observe(0), a.observe(1), atol=1e-6)
    # break the symmetry and the seats must disagree
    a.balls[1].body.velocity = (0.0, 0.0)
    assert not np.allclose(a.observe(0), a.observe(1))


def test_seat_one_steers_in_a_frame_rotated_by_half_a_turn():
    a = SumoArena()
    a.reset(5)
    _place(a, (-2.0, 0.0), (2.0, 0.0))
    push = _controls(force_x=1.0, force_y=0.5)
    for _ in range(20):
        a.step(push, push)
    v0, v1 = a.balls[0].body.velocity, a.balls[1].body.velocity
    assert v0.x > 0.5 and v0.y > 0.2, "seat 0's frame is the world frame"
    assert v1.x == pytest.approx(-v0.x) and v1.y == pytest.approx(-v0.y)
    # and both seats see themselves doing the same thing
    for name in ("self_vx", "self_vy", "self_x", "self_y"):
        assert _feature(a, 0, name) == pytest.approx(_feature(a, 1, name), abs=1e-6)


def test_eq3_features_on_a_constructed_state():
    a = SumoArena(time_limit=10.0)
    a.reset(6)
    for _ in range(150):  # 2.5 s of 10 s
        a.step(IDLE, IDLE)
    _place(a, (3.0, 0.0), (0.0, -4.0), v0=(1.5, -0.6), v1=(0.0, 2.4))
    f0 = a.features.as_dict(a.observe(0))
    assert f0["time_left"] == pytest.approx(0.75, abs=1e-6)
    assert f0["self_edge_distance"] == pytest.approx((5.0 - 3.0) / PLATFORM_RADIUS)
    assert f0["rival_edge_distance"] == pytest.approx((5.0 - 4.0) / PLATFORM_RADIUS)
    assert f0["rival_distance"] == pytest.approx(5.0 / (2 * PLATFORM_RADIUS))
    assert f0["self_vx"] == pytest.approx(1.5 / SPEED_BOUND)
    assert f0["self_vy"] == pytest.approx(-0.6 / SPEED_BOUND)
    assert f0["rival_vx"] == pytest.approx(0.0)
    assert f0["rival_vy"] == pytest.approx(2.4 / SPEED_BOUND)
    assert (f0["rival_dx"], f0["rival_dy"]) == pytest.approx((-0.3, -0.4))
    assert (f0["centre_dx"], f0["centre_dy"]) == pytest.approx((-1.0, 0.0))
    assert f0["self_outward_speed"] == pytest.approx(1.5 / SPEED_BOUND)
    assert f0["rival_outward_speed"] == pytest.approx(-2.4 / SPEED_BOUND)
    # the gap (-3, -4)/5 shrinks at -(v1 - v0) . gap_dir = -(-1.5 * -0.6 + 3.0 * -0.8) = 1.5 m/s
    assert f0["closing_speed"] == pytest.approx(1.5 / (2 * SPEED_BOUND))
    # seat 1 sees the same distances, its own velocity rotated by 180 degrees
    f1 = a.features.as_dict(a.observe(1))
    assert f1["time_left"] == f0["time_left"]
    assert f1["self_edge_distance"] == pytest.approx(0.2)
    assert f1["rival_distance"] == pytest.approx(f0["rival_distance"])
    assert (f1["self_vx"], f1["self_vy"]) == pytest.approx((0.0, -2.4 / SPEED_BOUND))
    assert (f1["rival_vx"], f1["rival_vy"]) == pytest.approx((-1.5 / SPEED_BOUND, 0.6 / SPEED_BOUND))


def test_push_alignment_says_who_is_lined_up():
    a = SumoArena()
    a.reset(7)
    _place(a, (0.0, 1.0), (0.0, 2.5))  # seat 0 between the centre and seat 1
    assert _feature(a, 0, "push_alignment") == pytest.approx(1.0)
    assert _feature(a, 1, "push_alignment") == pytest.approx(-1.0)


def test_shove_thrusts_a_touching_rival_away_then_cools_down():
    a = SumoArena()
    a.reset(8)
    _place(a, (0.0, 0.0), (0.6, 0.8))  # 1 m apart: touching, the rival up and to the right
    events = a.step(_controls(shove=1.0), IDLE)
    v0, v1 = a.balls[0].body.velocity, a.balls[1].body.velocity
    assert (v1.x, v1.y) == pytest.approx((0.6 * SHOVE_SPEED, 0.8 * SHOVE_SPEED), rel=0.05)
    assert (v0.x, v0.y) == pytest.approx((-0.6 * SHOVE_SPEED * SHOVE_RECOIL, -0.8 * SHOVE_SPEED * SHOVE_RECOIL), rel=0.05)
    assert [(e.kind, e.seat, e.detail) for e in events] == [("hit", 0, "shove")]
    assert a.seat_status(0)["shove_cooldown"] == pytest.approx(1.0)
    assert _feature(a, 0, "self_shove_cooldown") > 0.9 and _feature(a, 1, "rival_shove_cooldown") > 0.9
    # still cooling down: a second press does nothing even back in reach
    _place(a, (0.0, 0.0), (0.6, 0.8))
    assert a.step(_controls(shove=1.0), IDLE) == []
    assert a.balls[1].body.velocity.length < 0.1


def test_shove_out_of_reach_does_nothing_and_keeps_the_shove_ready():
    a = SumoArena()
    a.reset(9)
    _place(a, (0.0, 0.0), (0.0, 2.0))
    assert _feature(a, 0, "in_reach") == 0.0
    assert a.step(IDLE, _controls(shove=1.0)) == []
    assert a.balls[0].body.velocity.length == a.balls[1].body.velocity.length == 0.0
    assert a.seat_status(1)["shove_cooldown"] == 0.0


def test_a_held_shove_lands_on_the_first_touch():
    a = SumoArena()
    a.reset(13)
    _place(a, (0.0, -1.5), (0.0, 1.5))
    charge = _controls(force_y=1.0, shove=1.0)
    for _ in range(300):
        events = a.step(charge, IDLE)
        if events:
            break
    gap = (a.balls[1].body.position - a.balls[0].body.position).length
    assert [(e.kind, e.seat) for e in events] == [("hit", 0)]
    assert a.balls[1].body.velocity.y > 0.9 * SHOVE_SPEED
    assert gap < 1.2


def test_simultaneous_shoves_both_land():
    a = SumoArena()
    a.reset(10)
    _place(a, (0.0, -0.5), (0.0, 0.5))
    assert _feature(a, 0, "in_reach") == _feature(a, 1, "in_reach") == 1.0
    events = a.step(_controls(shove=1.0), _controls(shove=1.0))
    assert sorted(e.seat for e in events) == [0, 1]
    v0, v1 = a.balls[0].body.velocity, a.balls[1].body.velocity
    expected = SHOVE_SPEED * (1.0 + SHOVE_RECOIL)  # thrust away by the rival, plus my own recoil
    assert v0.y == pytest.approx(-expected, rel=0.05) and v1.y == pytest.approx(expected, rel=0.05)


def test_action_table_is_compass_idle_shove_and_compass_with_shove():
    assert len(ACTIONS) == 34 and ACTIONS.names[16:18] == ("idle", "shove")
    forces = ACTIONS.table[:16, :2]
    assert np.allclose(np.linalg.norm(forces, axis=1), 1.0)
    angles = {round(math.degrees(math.atan2(y, x)) * 2) / 2 % 360 for x, y in forces}
    assert angles == {22.5 * k for k in range(16)}
    assert ACTIONS.names[0] == "push_n" and ACTIONS.table[0, :2].tolist() == [0.0, 1.0]
    assert ACTIONS.names[4] == "push_e" and ACTIONS.table[4, :2].tolist() == [1.0, 0.0]
    assert np.all(ACTIONS.table[:16, 2] == 0.0)
    assert np.all(ACTIONS.table[16] == 0.0) and ACTIONS.table[17].tolist() == [0.0, 0.0, 1.0]
    # rows 18..33: the same compass pushes with shove held, in the same order
    assert np.array_equal(ACTIONS.table[18:, :2], forces) and np.all(ACTIONS.table[18:, 2] == 1.0)
    assert ACTIONS.names[18:] == tuple(n + "_shove" for n in ACTIONS.names[:16])


def test_push_and_shove_row_lands_the_shove_while_driving():
    recoil = {}
    shove, push_n_shove = ACTIONS.names.index("shove"), ACTIONS.names.index("push_n_shove")
    for row in (shove, push_n_shove):  # shove alone, then toward the rival with shove held
        a = SumoArena()
        a.reset(10)
        _place(a, (0.0, -0.5), (0.0, 0.5))
        events = a.step(ACTIONS.controls(row), IDLE)
        assert [(e.kind, e.seat) for e in events] == [("hit", 0)]
        recoil[row] = a.balls[0].body.velocity.y
    # both recoil south, but the driving shover keeps pushing north through the shove
    assert recoil[shove] < recoil[push_n_shove] < 0.0


def test_balls_roll_to_a_stop():
    a = SumoArena()
    a.reset(12)
    _place(a, (0.0, -1.0), (0.0, 3.0), v0=(2.0, 0.0))
    for _ in range(int(3.0 / PHYSICS_DT)):
        a.step(IDLE, IDLE)
    assert a.balls[0].body.velocity.length < 0.01
    assert not a.done


def test_render_state_has_the_platform_and_both_balls():
    a = SumoArena()
    a.reset(10)
    s = a.render_state()
    assert s["platform_radius"] == PLATFORM_RADIUS and s["ball_radius"] > 0
    assert len(s["balls"]) == 2
    for b, ball in zip(s["balls"], a.balls):
        assert (b["x"], b["y"]) == tuple(ball.body.position)
        assert set(b) >= {"x", "y", "vx", "vy", "shove_cooldown", "shove_ready"}
        assert all(isinstance(v, float) for v in b.values())


@pytest.mark.parametrize("seat", [0, 1])
def test_heuristic_pushes_a_still_rival_off(seat):
    a = SumoArena()
    a.reset(11)
    bot = make_policy("heuristic:5", "sumo")
    bot.reset(0)
    c = IDLE
    while not a.done:
        if a.step_count % 2 == 0:
            c = bot.act(a.observe(seat))
        a.step(*((c, IDLE) if seat == 0 else (IDLE, c)))
    assert a.winner == seat and a.end_cause == "ring_out"
    assert a.step_count < 10 / PHYSICS_DT


def test_a_random_pilot_rarely_rolls_off_alone():
    """Beating random must take pushing: alone, random rows seldom leave the disc in 20 s."""
    falls = 0
    for seed in range(20):
        a = SumoArena()
        a.reset(seed)
        bot = make_policy("random", "sumo")
        bot.reset(seed)
        c = IDLE
        while not a.done:
            if a.step_count % 2 == 0:
                c = bot.act(a.observe(0))
            a.step_trusted(c, IDLE)
        falls += a.winner == 1
    assert falls <= 6, f"random rolled off alone in {falls}/20 matches"
