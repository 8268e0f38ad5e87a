"""Tank-specific rules (seed 003_…): walls hold, bullets cost 1 HP, cooldown, mirrored seats; and the
stationary variant (Experiment 1): nothing drives, turrets turn, shots still hit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.controls import ControlError
from envs.tank import (
    ARENA_HALF,
    FIRE_COOLDOWN,
    STATIONARY_SPOTS,
    TANK_HALF,
    TURRET_RATE,
    WALL_RADIUS,
    TankArena,
    TankStationaryArena,
)

IDLE = np.zeros(4, np.float32)


def _arena(seed: int = 0) -> TankArena:
    a = TankArena()
    a.reset(seed)
    return a


def test_driving_into_a_wall_stops_at_its_face():
    a = _arena()
    up = np.array([0.0, 1.0, 0.0, 0.0], np.float32)
    for _ in range(240):
        a.step(up, IDLE)
    y = a.tanks[0].body.position.y
    assert y <= ARENA_HALF - WALL_RADIUS - TANK_HALF + 1e-6
    assert y > ARENA_HALF - WALL_RADIUS - TANK_HALF - 0.05


def test_seat_one_controls_are_mirrored():
    a = _arena()
    up = np.array([0.0, 1.0, 0.0, 0.0], np.float32)
    y0, y1 = a.tanks[0].body.position.y, a.tanks[1].body.position.y
    for _ in range(10):
        a.step(up, up)
    assert a.tanks[0].body.position.y > y0  # seat 0's "up" is world +y
    assert a.tanks[1].body.position.y < y1  # seat 1's "up" is world -y


def test_aimed_shot_hits_costs_one_hp_and_respects_cooldown():
    a = _arena(3)
    me, rival = a.tanks
    dx, dy = rival.body.position - me.body.position
    me.turret = math.atan2(dy, dx)
    fire = np.array([0.0, 0.0, 0.0, 1.0], np.float32)
    kinds = []
    for _ in range(int(FIRE_COOLDOWN * 60) + 80):
        kinds += [e.kind for e in a.step(fire, IDLE)]
        if a.done:
            break
    assert kinds.count("shot") >= 2
    assert kinds.count("hit") >= 1 and rival.health == 3 - kinds.count("hit")
    shots = [i for i, k in enumerate(kinds) if k == "shot"]
    assert len(shots) <= 1 + (int(FIRE_COOLDOWN * 60) + 80) // int(FIRE_COOLDOWN * 60)


def test_three_hits_kill():
    a = _arena(5)
    me, rival = a.tanks
    fire = np.array([0.0, 0.0, 0.0, 1.0], np.float32)
    for _ in range(60 * 10):
        dx, dy = rival.body.position - me.body.position
        me.turret = math.atan2(dy, dx)
        a.step(fire, IDLE)
        if a.done:
            break
    assert a.done and a.winner == 0 and a.end_cause == "kill" and rival.health == 0


def test_observations_mirror_for_symmetric_positions():
    a = _arena()
    a.tanks[0].body.position = (2.0, -5.0)
    a.tanks[1].body.position = (-2.0, 5.0)
    a.tanks[0].turret = 0.3
    a.tanks[1].turret = 0.3 + math.pi
    o0, o1 = a.observe(0), a.observe(1)
    assert np.allclose(o0, o1, atol=1e-6)


def test_aim_error_points_at_the_rival():
    a = _arena()
    a.tanks[0].body.position = (0.0, 0.0)
    a.tanks[1].body.position = (5.0, 5.0)
    a.tanks[0].turret = 0.0
    err = a.observe(0)[a.features.index["aim_error"]] * math.pi
    assert math.isclose(err, math.pi / 4, abs_tol=1e-5)


def test_a_trade_of_last_hits_is_a_draw():
    a = _arena()
    a.tanks[0].body.position = (0.0, -5.0)
    a.tanks[1].body.position = (0.0, 5.0)
    a.tanks[0].turret = math.pi / 2
    a.tanks[1].turret = -math.pi / 2
    a.tanks[0].health = a.tanks[1].health = 1
    fire = np.array([0.0, 0.0, 0.0, 1.0], np.float32)
    for _ in range(120):
        a.step(fire, fire)
        if a.done:
            break
    assert a.done and a.winner is None and a.end_cause == "double_kill"


def test_cooldown_spacing_is_exact():
    a = _arena()
    a.tanks[0].turret = -math.pi / 2  # aim at the wall, away from the rival
    fire = np.array([0.0, 0.0, 0.0, 1.0], np.float32)
    shots = []
    for step in range(200):
        if any(e.kind == "shot" and e.seat == 0 for e in a.step(fire, IDLE)):
            shots.append(step)
    gaps = set(np.diff(shots).tolist())
    assert gaps == {int(round(FIRE_COOLDOWN * 60))}


def test_fire_is_pressed_above_a_half_as_the_arenas_listing_says():
    from playground.commands.arenas import describe

    assert describe("tank")["controls"][3]["range"] == "[0, 1], pressed above 0.5"

    def shots(fire: float) -> int:
        arena = TankArena()
        arena.reset(0)
        n = 0
        for _ in range(120):
            n += sum(e.kind == "shot" for e in arena.step(np.array([0, 0, 0, fire], np.float32), np.zeros(4, np.float32)))
        return n

    assert shots(0.5) == 0 and shots(0.51) > 0


# ---------------------------------------------------------------------- tank-stationary (seed 003_ Experiment 1)
def _stationary(seed: int = 0) -> TankStationaryArena:
    a = TankStationaryArena()
    a.reset(seed)
    return a


def test_stationary_is_table_1_a_turret_and_a_trigger():
    a = _stationary()
    assert a.family == "tank" and TankArena.family == "tank"
    assert a.controller.names == ("turret", "fire")
    assert a.actions.names == ("turret_ccw", "turret_cw", "fire", "idle")
    assert a.features.names == TankArena.features.names  # the tank's observation, velocities always 0
    with pytest.raises(ControlError, match="shape"):
        a.step(IDLE, np.zeros(2, np.float32))  # a tank's 4 controls: no move axes here


def test_stationary_tanks_never_move_whatever_the_controls():
    a = _stationary(4)
    rng = np.random.default_rng(4)
    f = a.features.index
    turrets = [t.turret for t in a.tanks]
    for _ in range(300):
        if a.done:
            break
        a.step(rng.uniform(a.controller.low, a.controller.high), rng.uniform(a.controller.low, a.controller.high))
        assert [tuple(t.body.position) for t in a.tanks] == list(STATIONARY_SPOTS)
        for seat in (0, 1):
            o = a.observe(seat)
            assert o[f["self_vx"]] == o[f["self_vy"]] == o[f["rival_vx"]] == o[f["rival_vy"]] == 0.0
    assert [t.turret for t in a.tanks] != turrets  # the turrets did turn


def test_stationary_turrets_start_at_seeded_angles_on_fixed_spots():
    starts = {seed: [t.turret for t in _stationary(seed).tanks] for seed in range(6)}
    assert starts[3] == [t.turret for t in _stationary(3).tanks]  # same seed, same angles
    flat = [x for angles in starts.values() for x in angles]
    assert len(set(flat)) == len(flat) and max(flat) - min(flat) > math.pi  # anywhere round the circle
    assert [tuple(t.body.position) for t in _stationary(5).tanks] == list(STATIONARY_SPOTS)


def test_stationary_turret_turns_and_an_aimed_shot_hits():
    a = _stationary(2)
    me, rival = a.tanks
    before = me.turret
    a.step(np.array([1.0, 0.0], np.float32), np.zeros(2, np.float32))  # turret_ccw
    assert me.turret == pytest.approx(before + TURRET_RATE / 60.0)
    dx, dy = rival.body.position - me.body.position
    me.turret = math.atan2(dy, dx)
    kinds = []
    for _ in range(90):
        kinds += [e.kind for e in a.step(np.array([0.0, 1.0], np.float32), np.zeros(2, np.float32))]
    assert kinds.count("shot") >= 2 and "hit" in kinds and rival.health < 3


def test_the_tank_heuristic_plays_stationary_and_wins_by_aiming():
    from agents.play import play_game

    for seed in range(2):
        winner, cause, steps = play_game("tank-stationary", "heuristic:5", "random", seed)[:3]
        assert (winner, cause) == (0, "kill") and steps < 60 * 20
