"""Shooter arena: cover, hitscan shots, ammo and reload, med packs, mirrored seats, and
the heuristic's rules, on constructed positions of the "pillars" map (a 3 m block at the
centre, med packs at (+-10, 0))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.heuristics.shooter import ShooterHeuristic
from envs import shooter as S
from envs.shooter import ShooterArena

IDLE = np.zeros(S.CONTROLLER.size, np.float32)
C = {n: i for i, n in enumerate(S.CONTROLLER.names)}
UP, DOWN = math.pi / 2, -math.pi / 2


def controls(**values: float) -> np.ndarray:
    c = IDLE.copy()
    for k, v in values.items():
        c[C[k]] = v
    return c


def arena_with(layout: str, time_limit: float | None = None) -> ShooterArena:
    """A reset arena whose seed picked the named map."""
    a = ShooterArena(time_limit=time_limit)
    for seed in range(200):
        a.reset(seed)
        if a.layout["name"] == layout:
            return a
    raise AssertionError(f"no seed below 200 picks {layout}")


def obs(a: ShooterArena, seat: int) -> dict[str, float]:
    return S.FEATURES.as_dict(a.observe(seat))


def kinds(events) -> list[str]:
    return [e.kind for e in events]


def test_feature_list_has_enough_continuous_and_flag_features():
    flags = [f for f in S.FEATURES.features if f.kind == "flag"]
    continuous = [f for f in S.FEATURES.features if f.kind != "flag"]
    assert len(continuous) >= 15 and len(flags) >= 15
    # the seed's recipe: continuous first, then the binary flags
    assert [f.kind == "flag" for f in S.FEATURES.features] == [False] * len(continuous) + [True] * len(flags)
    assert len(S.ACTIONS) >= 12 and "reload" in S.ACTIONS.names and "sprint_up" in S.ACTIONS.names


def test_layouts_are_symmetric_under_half_turn():
    for seed in range(12):
        a = ShooterArena()
        a.reset(seed)
        boxes = {tuple(round(v, 6) for v in b) for b in a.cover}
        mirrored = {tuple(round(v, 6) + 0.0 for v in (-b[2], -b[3], -b[0], -b[1])) for b in a.cover}
        assert boxes == mirrored, a.layout["name"]
        spots = {(p.kind, round(p.x, 6), round(p.y, 6)) for p in a.pickups}
        assert spots == {(k, round(-x, 6) + 0.0, round(-y, 6) + 0.0) for k, x, y in spots}
        f0, f1 = a.fighters
        assert (f0.x, f0.y) == (-f1.x, -f1.y)


def test_cover_blocks_line_of_sight():
    a = arena_with("pillars")
    a.place(0, 0.0, -4.0)
    a.place(1, 0.0, 4.0)  # the centre block is between them
    assert not a.line_of_sight
    assert obs(a, 0)["rival_in_sight"] == obs(a, 1)["rival_in_sight"] == 0.0
    a.place(1, 5.0, 4.0)  # the line now passes beside the block
    assert a.line_of_sight
    assert obs(a, 0)["rival_in_sight"] == 1.0
    a.place(1, 1.2, 4.0)  # it clips the block's corner
    assert not a.line_of_sight


def test_shot_in_the_open_hits_and_costs_health():
    a = arena_with("pillars")
    a.place(0, 3.0, -4.0, facing=UP)
    a.place(1, 3.0, 0.0, facing=DOWN)
    assert obs(a, 0)["rival_in_fire_cone"] == 1.0
    events = a.step(controls(fire=1.0), IDLE)
    assert kinds(events) == ["shot", "hit"]
    assert a.fighters[1].health == S.MAX_HEALTH - S.SHOT_DAMAGE
    assert a.fighters[0].ammo == S.MAGAZINE - 1
    x0, y0, x1, y1, seat, hit = a.render_state()["shots"][0]
    assert seat == 0.0 and hit == 1.0 and y1 == pytest.approx(0.0 - S.FIGHTER_RADIUS, abs=0.05)
    assert obs(a, 1)["recently_hit"] == 1.0 and obs(a, 0)["hit_confirmed"] == 1.0
    # the cooldown holds the next shot back
    assert kinds(a.step(controls(fire=1.0), IDLE)) == []


def test_shot_through_cover_stops_at_the_block():
    a = arena_with("pillars")
    a.place(0, 0.0, -4.0, facing=UP)
    a.place(1, 0.0, 4.0, facing=DOWN)
    events = a.step(controls(fire=1.0), IDLE)
    assert kinds(events) == ["shot"]
    assert a.fighters[1].health == S.MAX_HEALTH
    x0, y0, x1, y1, seat, hit = a.render_state()["shots"][0]
    assert hit == 0.0 and y1 == pytest.approx(-1.5, abs=1e-6)  # the block's lower face


def test_kill_ends_the_match_for_the_shooter():
    a = arena_with("pillars")
    a.place(0, 3.0, -4.0, facing=UP)
    a.place(1, 3.0, 0.0, facing=UP)  # looking away
    a.fighters[1].health = S.SHOT_DAMAGE
    events = a.step(controls(fire=1.0), controls(fire=1.0))
    assert kinds(events) == ["shot", "hit", "shot", "kill"]
    assert a.done and a.winner == 0 and a.end_cause == "kill"
    assert a.score() == (S.MAX_HEALTH, 0.0)


def test_a_killed_fighter_picks_nothing_up():
    a = arena_with("pillars")
    med = next(p for p in a.pickups if p.kind == "med" and p.x > 0)
    a.place(1, med.x, med.y, facing=math.pi)
    a.place(0, med.x - 4.0, med.y, facing=0.0)
    a.fighters[1].health = S.SHOT_DAMAGE
    a.step(controls(fire=1.0), IDLE)
    assert a.done and a.winner == 0 and a.fighters[1].health == 0.0 and med.respawn == 0


def test_sprinting_blocks_fire():
    a = arena_with("pillars")
    a.place(0, 3.0, -4.0, facing=UP)
    a.place(1, 3.0, 0.0)
    events = a.step(controls(move_x=1.0, fire=1.0, sprint=1.0), IDLE)
    assert "shot" not in kinds(events)
    assert a.seat_status(0)["sprinting"] == 1.0 and obs(a, 0)["can_fire"] == 0.0


def test_ammo_runs_out_and_reload_refills_from_reserve():
    a = arena_with("pillars")
    a.place(0, 3.0, -8.0, facing=DOWN)  # shooting at the wall
    a.place(1, -3.0, 8.0)
    shots = 0
    for _ in range(S.MAGAZINE * S._COOLDOWN_STEPS + 40):
        shots += kinds(a.step(controls(fire=1.0), IDLE)).count("shot")
    assert shots == S.MAGAZINE and a.fighters[0].ammo == 0
    o = obs(a, 0)
    assert o["magazine_empty"] == 1.0 and o["can_fire"] == 0.0 and o["ammo"] == 0.0
    assert kinds(a.step(controls(reload=1.0), IDLE)) == ["reload"]
    assert obs(a, 0)["reloading"] == 1.0
    for _ in range(S._RELOAD_STEPS - 1):
        a.step(controls(fire=1.0), IDLE)
    assert a.fighters[0].ammo == 0  # not yet
    a.step(IDLE, IDLE)
    f = a.fighters[0]
    assert (f.ammo, f.reserve) == (S.MAGAZINE, S.START_RESERVE - S.MAGAZINE)
    assert obs(a, 0)["reloading"] == 0.0 and obs(a, 0)["can_fire"] == 1.0
    # with an empty reserve, reload does nothing
    f.ammo, f.reserve = 3, 0
    assert kinds(a.step(controls(reload=1.0), IDLE)) == []
    assert obs(a, 0)["reserve_empty"] == 1.0


def test_med_pack_heals_and_respawns_after_its_delay():
    a = arena_with("pillars")
    a.place(1, 3.0, 8.0)
    med = next(p for p in a.pickups if p.kind == "med" and p.x < 0)
    f = a.fighters[0]
    f.health = 50.0
    a.place(0, med.x, med.y)
    events = a.step(IDLE, IDLE)
    assert [(e.kind, e.seat, e.detail) for e in events] == [("pickup", 0, "med")]
    assert f.health == 50.0 + S.MED_HEAL
    assert a.render_state()["pickups"][a.pickups.index(med)]["available"] == 0.0
    # standing on the empty spot heals nothing until it respawns
    f.health = 50.0
    for _ in range(S._RESPAWN_STEPS - 1):
        assert kinds(a.step(IDLE, IDLE)) == []
    assert f.health == 50.0
    events = a.step(IDLE, IDLE)
    assert kinds(events) == ["pickup"] and f.health == 50.0 + S.MED_HEAL


def test_full_health_leaves_the_med_pack():
    a = arena_with("pillars")
    med = next(p for p in a.pickups if p.kind == "med")
    a.place(0, med.x, med.y)
    assert kinds(a.step(IDLE, IDLE)) == []
    assert med.respawn == 0


def test_ammo_pack_refills_reserve():
    a = arena_with("pillars")
    pack = next(p for p in a.pickups if p.kind == "ammo")
    f = a.fighters[0]
    f.reserve = 0
    a.place(0, pack.x, pack.y)
    assert [(e.kind, e.detail) for e in a.step(IDLE, IDLE)] == [("pickup", "ammo")]
    assert f.reserve == S.AMMO_PACK


@pytest.mark.parametrize("layout", ["pillars", "lanes", "bunkers"])
def test_mirrored_placement_gives_equal_observations(layout):
    a = arena_with(layout)
    np.testing.assert_allclose(a.observe(0), a.observe(1), atol=1e-6)  # the spawn is mirrored
    rng = np.random.default_rng(5)
    grown = a._grown
    for _ in range(6):
        while True:
            x, y = rng.uniform(-10, 10, size=2)
            inside = any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in grown)
            if not inside and math.hypot(2 * x, 2 * y) > 2.0:
                break
        facing = float(rng.uniform(-math.pi, math.pi))
        a.place(0, x, y, facing)
        a.place(1, -x, -y, facing + math.pi)
        np.testing.assert_allclose(a.observe(0), a.observe(1), atol=1e-6)
    # the same egocentric controls keep the world mirrored
    c = controls(move_x=0.6, move_y=-0.8, turn=0.5)
    for _ in range(40):
        a.step(c, c)
    np.testing.assert_allclose(a.observe(0), a.observe(1), atol=1e-4)


def test_blocked_flags_and_cover_is_solid():
    a = arena_with("pillars")
    a.place(0, 0.0, -2.3)  # just below the centre block
    a.place(1, 0.0, 2.3)  # just above it: "up" in its own frame
    for _ in range(60):
        a.step(controls(move_y=1.0), controls(move_y=1.0))
    assert a.fighters[0].y < -1.5 - S.FIGHTER_RADIUS + 0.05
    assert a.fighters[1].y > 1.5 + S.FIGHTER_RADIUS - 0.05
    o0, o1 = obs(a, 0), obs(a, 1)
    for o in (o0, o1):
        assert o["blocked_up"] == 1.0 and o["clear_up"] == 0.0
        assert o["blocked_down"] == o["blocked_left"] == o["blocked_right"] == 0.0
    a.place(0, -S.ARENA_HALF + S.FIGHTER_RADIUS, 5.0)
    assert obs(a, 0)["blocked_left"] == 1.0 and obs(a, 0)["blocked_right"] == 0.0


def test_cover_spot_is_hidden_from_the_rival():
    a = arena_with("pillars")
    a.place(0, 3.0, -4.0)
    a.place(1, 3.0, 4.0)
    assert a.line_of_sight
    o = obs(a, 0)
    d = S.DIST_SCALE * math.tan(0.5 * math.pi * o["cover_distance"])
    sx, sy = 3.0 + o["cover_dx"] * d, -4.0 + o["cover_dy"] * d
    a.place(0, sx, sy)
    assert not a.line_of_sight


def test_double_kill_is_a_draw():
    a = arena_with("pillars")
    a.place(0, 3.0, -4.0, facing=UP)
    a.place(1, 3.0, 0.0, facing=DOWN)
    a.fighters[0].health = a.fighters[1].health = S.SHOT_DAMAGE
    fire = controls(fire=1.0)
    a.step(fire, fire)
    assert a.done and a.winner is None and a.end_cause == "double_kill"


# ---------------------------------------------------------------------- the heuristic's rules
REACTION = 7  # decisions: the heuristic's longest reaction time to a new sighting, plus one


def heuristic() -> ShooterHeuristic:
    h = ShooterHeuristic(ShooterArena, level=5)
    h.reset(0)
    return h


def test_heuristic_reloads_when_empty_out_of_sight_and_fires_in_sight():
    a = arena_with("pillars")
    a.place(0, 0.0, -4.0, facing=UP)
    a.place(1, 0.0, 4.0)
    a.fighters[0].ammo = 0
    c = heuristic().act(a.observe(0))
    assert c[C["reload"]] == 1.0 and c[C["fire"]] == 0.0
    a.fighters[0].ammo = S.MAGAZINE
    a.place(0, 3.0, -4.0, facing=UP)
    a.place(1, 3.0, 0.0)  # in the open, straight ahead
    h = heuristic()
    fired = [h.act(a.observe(0))[C["fire"]] for _ in range(REACTION + 1)]
    assert fired[-1] == 1.0


def test_heuristic_does_not_push_into_a_blocked_direction():
    a = arena_with("pillars")
    a.place(0, 0.0, -2.0)  # against the centre block, the rival straight behind it
    a.place(1, 0.0, 4.0)
    h = heuristic()
    for _ in range(20):
        o = a.observe(0)
        c = h.act(o)
        if S.FEATURES.as_dict(o)["blocked_up"]:
            assert c[C["move_y"]] <= 0.0
        a.step(c, IDLE)
        a.step(c, IDLE)
    assert abs(a.fighters[0].x) > 0.3  # it slid sideways round the block


def test_heuristic_goes_for_a_med_pack_when_hurt():
    a = arena_with("pillars")
    a.place(0, -6.0, -8.0)
    a.place(1, 6.0, 8.0)
    a.fighters[0].health = 25.0
    c = heuristic().act(a.observe(0))
    med = min((p for p in a.pickups if p.kind == "med"), key=lambda p: math.hypot(p.x + 6, p.y + 8))
    want = np.array([med.x + 6.0, med.y + 8.0])
    assert np.dot(c[:2], want / np.linalg.norm(want)) > 0.9


def test_contested_pickup_goes_to_the_nearer_fighter():
    a = arena_with("bunkers")  # one med pack, at the centre
    (med,) = [p for p in a.pickups if p.kind == "med"]
    a.fighters[0].health = a.fighters[1].health = 50.0
    a.place(0, med.x + 0.25, med.y)
    a.place(1, med.x - 0.8, med.y)  # also in reach, but farther
    events = a.step(IDLE, IDLE)
    assert [(e.kind, e.seat) for e in events] == [("pickup", 0)]
    assert (a.fighters[0].health, a.fighters[1].health) == (50.0 + S.MED_HEAL, 50.0)
