"""Top-down shooter (seed 000_…): two fighters, cover, ammo and med packs.

Description
    A walled square with a few static cover blocks, laid out symmetrically under a
    180-degree rotation about the centre so both seats get the same map (the seed
    picks one of ``LAYOUTS``). Each fighter walks (or sprints) in any direction,
    turns its facing independently, and fires hitscan shots along its facing with
    a small seeded spread. A shot stops at the first wall, cover block or fighter
    it meets and costs the fighter it hits ``SHOT_DAMAGE`` health. Fighters carry a
    magazine and a reserve; reloading moves rounds from reserve to magazine and
    takes ``RELOAD_TIME``. Med packs heal, ammo packs refill the reserve; both
    respawn ``PICKUP_RESPAWN`` seconds after they are taken. Sprinting moves faster
    but the fighter cannot fire while sprinting; walking widens the spread.

Controller
    axes ``move_x``, ``move_y`` (left stick, world-aligned in the seat's frame),
    ``turn`` (right stick: turn rate of the facing, + is counter-clockwise);
    buttons ``fire`` (held = automatic fire at the fire cooldown), ``sprint``,
    ``reload``. There is no automatic reload: an empty magazine stays empty until
    the fighter reloads.

Action table (seed §Action Space: the combinations that occur in play)
    idle, four moves, turn left/right, fire, move+fire in four directions,
    turn+fire both ways, sprint up, reload (16 rows).

Observation (seed §State Space)
    ``FEATURES`` below: continuous features first (distance to the rival squashed
    with arctan, angle between the line of sight and the facing, relative position
    and velocities in my frame, health, ammo, nearest med pack / ammo pack / cover
    spot, free-travel probes in four directions, time left), then 0/1 flags (line
    of sight, rival in the fire cone, sprinting, reloading, can fire, blocked
    directions, ...). A top-down view shows a human the whole arena, so the
    rival's position is always known; line of sight (and so whether shots can
    land) depends on cover. Egocentric: seat 1 sees the arena rotated by 180
    degrees. Line of sight and probes are ray casts against the axis-aligned
    boxes in plain Python (slab tests); line of sight is computed once per step.

Episode end
    A fighter's health reaches 0 (``kill``, won by the shooter; two fighters
    dying in the same step is a draw, ``double_kill``), or the time limit
    (``timeout``, a draw).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from envs.arena import PHYSICS_DT, Arena
from envs.controls import ActionTable, Controller
from envs.features import Feature, FeatureSpec, wrap_angle

ARENA_HALF = 12.0  # m, the arena is a 24 m square (inside the walls)
WALL_THICKNESS = 1.0  # m, the outer walls are boxes just outside the square
FIGHTER_RADIUS = 0.5  # m
FIGHTER_MASS = 70.0  # kg
WALK_SPEED = 4.0  # m/s at full stick
SPRINT_SPEED = 6.5  # m/s at full stick with sprint held
TURN_RATE = 3.5  # rad/s at full turn axis
MAX_HEALTH = 100.0
SHOT_DAMAGE = 25.0  # health per hit: four hits kill
MAGAZINE = 8  # rounds
START_RESERVE = 24  # rounds
MAX_RESERVE = 48  # rounds
FIRE_COOLDOWN = 0.25  # s between shots
RELOAD_TIME = 1.2  # s
SPREAD_STILL = 0.02  # rad, standard deviation of the aim error standing still
SPREAD_MOVING = 0.05  # rad, extra standard deviation at full walking speed
MED_HEAL = 40.0  # health per med pack
AMMO_PACK = 16  # rounds per ammo pack
PICKUP_RADIUS = 0.9  # m, centre distance at which a fighter takes a pickup
PICKUP_RESPAWN = 8.0  # s until a taken pickup is back
LOW_HEALTH = 40.0  # health at or below which the low-health flags are set
PROBE_RANGE = 6.0  # m, the free-travel probes see this far
BLOCKED_MARGIN = 0.12  # m, free travel below this counts as blocked
FIRE_CONE_MIN = math.radians(1.0)  # rad, the fire cone never gets narrower than this
FACING_CONE = math.radians(15.0)  # rad, "rival facing me" half angle
RECENT = 0.5  # s, window of the recently-hit / hit-confirmed / rival-firing flags
SPAWN_Y = 10.0  # m, seat 0 spawns at y = -SPAWN_Y, seat 1 at +SPAWN_Y (mirrored)
SPAWN_X = 8.0  # m, spawn x is seeded in [-SPAWN_X, SPAWN_X]
DIST_SCALE = 8.0  # m, distances squash to 0.5 at this range
SIZE = 2.0 * ARENA_HALF
_COOLDOWN_STEPS = int(round(FIRE_COOLDOWN / PHYSICS_DT))
_RELOAD_STEPS = int(round(RELOAD_TIME / PHYSICS_DT))
_RESPAWN_STEPS = int(round(PICKUP_RESPAWN / PHYSICS_DT))
_RECENT_STEPS = int(round(RECENT / PHYSICS_DT))
_INNER = ARENA_HALF - FIGHTER_RADIUS  # how far a fighter's centre can go
_INF = math.inf
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_INV_PI = 1.0 / math.pi
_TWO_OVER_PI = 2.0 / math.pi
_INV_DIST_SCALE = 1.0 / DIST_SCALE
_INV_SPRINT = 1.0 / SPRINT_SPEED
_COVER_MARGIN = FIGHTER_RADIUS + 0.3  # m, a cover spot is this far behind the block's edge
_PROBE_OVERLAP = 0.05  # m, grazing a box's corner by less than this does not block
_FORCE_GAIN = FIGHTER_MASS / PHYSICS_DT  # N per m/s: reach the stick's velocity in one step

# Layouts: half of each map, completed by the 180-degree rotation (x, y) -> (-x, -y).
# cover boxes are (centre x, centre y, half width, half height); points are (x, y).
# A box or point at the centre is its own mirror image and appears once.
LAYOUTS: tuple[dict[str, Any], ...] = (
    {
        "name": "pillars",
        "cover": [(0.0, 0.0, 1.5, 1.5), (-6.0, 3.0, 1.0, 2.0), (5.0, 6.5, 2.0, 0.6)],
        "med": [(-10.0, 0.0)],
        "ammo": [(0.0, 6.0)],
    },
    {
        "name": "lanes",
        "cover": [(0.0, 0.0, 3.0, 0.6), (-7.0, 0.0, 0.6, 2.5), (4.0, 5.5, 1.2, 1.2)],
        "med": [(-10.0, 6.0)],
        "ammo": [(-3.0, 3.0)],
    },
    {
        "name": "bunkers",
        "cover": [(-3.5, 3.0, 1.2, 1.2), (3.5, 3.0, 1.2, 1.2), (0.0, 7.5, 2.5, 0.5)],
        "med": [(0.0, 0.0)],
        "ammo": [(-9.0, 6.0)],
    },
)

CONTROLLER = Controller(axes=("move_x", "move_y", "turn"), buttons=("fire", "sprint", "reload"))
ACTIONS = ActionTable(
    CONTROLLER,
    [
        ("idle", {}),
        ("up", {"move_y": 1.0}),
        ("down", {"move_y": -1.0}),
        ("left", {"move_x": -1.0}),
        ("right", {"move_x": 1.0}),
        ("turn_left", {"turn": 1.0}),
        ("turn_right", {"turn": -1.0}),
        ("fire", {"fire": 1.0}),
        ("up_fire", {"move_y": 1.0, "fire": 1.0}),
        ("down_fire", {"move_y": -1.0, "fire": 1.0}),
        ("left_fire", {"move_x": -1.0, "fire": 1.0}),
        ("right_fire", {"move_x": 1.0, "fire": 1.0}),
        ("turn_left_fire", {"turn": 1.0, "fire": 1.0}),
        ("turn_right_fire", {"turn": -1.0, "fire": 1.0}),
        ("sprint_up", {"move_y": 1.0, "sprint": 1.0}),
        ("reload", {"reload": 1.0}),
    ],
)
FEATURES = FeatureSpec(
    [
        # continuous
        Feature("rival_distance", "squash", "distance to the rival, arctan-squashed (8 m -> 0.5)"),
        Feature("aim_error", "signed", "angle from my facing to the line to the rival / pi (+ = rival is ccw)"),
        Feature("rival_aim_error", "signed", "angle from the rival's facing to the line to me / pi"),
        Feature("rival_dx", "signed", "rival minus own x / arena size"),
        Feature("rival_dy", "signed", "rival minus own y / arena size"),
        Feature("facing_cos", "signed", "own facing direction"),
        Feature("facing_sin", "signed", "own facing direction"),
        Feature("self_x", "signed", "own x / half arena"),
        Feature("self_y", "signed", "own y / half arena"),
        Feature("self_vx", "signed", "own velocity / sprint speed"),
        Feature("self_vy", "signed", "own velocity / sprint speed"),
        Feature("rival_vx", "signed", "rival velocity / sprint speed"),
        Feature("rival_vy", "signed", "rival velocity / sprint speed"),
        Feature("self_health", "unit", "own health / 100"),
        Feature("rival_health", "unit", "rival health / 100"),
        Feature("ammo", "unit", "rounds in the magazine / magazine size"),
        Feature("reserve", "unit", "reserve rounds / 48"),
        Feature("reload_left", "unit", "reload time left / reload time (0 when not reloading)"),
        Feature("med_distance", "squash", "distance to the nearest available med pack (1 when none)"),
        Feature("med_dx", "signed", "unit direction to the nearest available med pack (0 when none)"),
        Feature("med_dy", "signed", "unit direction to the nearest available med pack (0 when none)"),
        Feature("ammo_pack_distance", "squash", "distance to the nearest available ammo pack (1 when none)"),
        Feature("ammo_pack_dx", "signed", "unit direction to the nearest available ammo pack"),
        Feature("ammo_pack_dy", "signed", "unit direction to the nearest available ammo pack"),
        Feature("cover_distance", "squash", "distance to the nearest spot behind cover, seen from the rival"),
        Feature("cover_dx", "signed", "unit direction to that cover spot"),
        Feature("cover_dy", "signed", "unit direction to that cover spot"),
        Feature("clear_up", "unit", "free travel up (+y in my frame) / 6 m"),
        Feature("clear_down", "unit", "free travel down / 6 m"),
        Feature("clear_left", "unit", "free travel left / 6 m"),
        Feature("clear_right", "unit", "free travel right / 6 m"),
        Feature("time_left", "unit", "time left / time limit"),
        # flags
        Feature("rival_in_sight", "flag", "line of sight to the rival (no cover between)"),
        Feature("rival_in_fire_cone", "flag", "in sight and a straight shot along my facing would hit"),
        Feature("rival_facing_me", "flag", "the rival faces me within 15 degrees"),
        Feature("sprinting", "flag", "I am sprinting (cannot fire)"),
        Feature("reloading", "flag", "I am reloading"),
        Feature("can_fire", "flag", "pulling the trigger now fires a shot"),
        Feature("magazine_empty", "flag", "no rounds in the magazine"),
        Feature("reserve_empty", "flag", "no reserve rounds"),
        Feature("low_health", "flag", "own health at or below 40"),
        Feature("rival_low_health", "flag", "rival health at or below 40"),
        Feature("rival_reloading", "flag", "the rival is reloading"),
        Feature("rival_sprinting", "flag", "the rival is sprinting"),
        Feature("med_available", "flag", "some med pack is available"),
        Feature("ammo_available", "flag", "some ammo pack is available"),
        Feature("recently_hit", "flag", "I was hit in the last 0.5 s"),
        Feature("hit_confirmed", "flag", "I hit the rival in the last 0.5 s"),
        Feature("rival_firing", "flag", "the rival fired in the last 0.5 s"),
        Feature("blocked_up", "flag", "cannot move up (+y in my frame)"),
        Feature("blocked_down", "flag", "cannot move down"),
        Feature("blocked_left", "flag", "cannot move left"),
        Feature("blocked_right", "flag", "cannot move right"),
    ]
)
_LOW, _HIGH = FEATURES.low, FEATURES.high


def _mirror_boxes(half: list[tuple[float, float, float, float]]) -> list[tuple[float, float, float, float]]:
    out = []
    for cx, cy, hw, hh in half:
        out.append((cx, cy, hw, hh))
        if cx != 0.0 or cy != 0.0:
            out.append((-cx, -cy, hw, hh))
    return out


def _mirror_points(half: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out = []
    for x, y in half:
        out.append((x, y))
        if x != 0.0 or y != 0.0:
            out.append((-x, -y))
    return out


def segment_blocked(x0: float, y0: float, x1: float, y1: float, boxes) -> bool:
    """Whether the segment (x0, y0)-(x1, y1) passes through any box (xmin, ymin, xmax, ymax)."""
    dx, dy = x1 - x0, y1 - y0
    sx0, sx1 = (x0, x1) if x0 < x1 else (x1, x0)
    sy0, sy1 = (y0, y1) if y0 < y1 else (y1, y0)
    for bx0, by0, bx1, by1 in boxes:
        if sx1 < bx0 or sx0 > bx1 or sy1 < by0 or sy0 > by1:
            continue  # bounding boxes do not overlap
        if ray_box(x0, y0, dx, dy, bx0, by0, bx1, by1) <= 1.0:
            return True
    return False


def ray_box(x0: float, y0: float, dx: float, dy: float, bx0: float, by0: float, bx1: float, by1: float) -> float:
    """Slab test: the ray parameter t >= 0 where (x0, y0) + t (dx, dy) enters the box, or inf."""
    lo, hi = 0.0, _INF
    if dx != 0.0:
        t1, t2 = (bx0 - x0) / dx, (bx1 - x0) / dx
        if t1 > t2:
            t1, t2 = t2, t1
        lo, hi = t1 if t1 > lo else lo, t2
    elif not bx0 <= x0 <= bx1:
        return _INF
    if dy != 0.0:
        t1, t2 = (by0 - y0) / dy, (by1 - y0) / dy
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > lo:
            lo = t1
        if t2 < hi:
            hi = t2
    elif not by0 <= y0 <= by1:
        return _INF
    return lo if lo <= hi else _INF


class Fighter:
    __slots__ = (
        "body", "facing", "health", "ammo", "reserve", "cooldown", "reload_left",
        "sprinting", "fired", "since_hit", "since_hit_given", "since_shot", "x", "y", "vx", "vy",
    )

    def __init__(self, body: pymunk.Body, facing: float):
        self.body = body
        self.facing = facing
        self.health = MAX_HEALTH
        self.ammo = MAGAZINE
        self.reserve = START_RESERVE
        self.cooldown = 0  # steps until the next shot may fire
        self.reload_left = 0  # steps until the reload completes; 0 when not reloading
        self.sprinting = False
        self.fired = False  # fired this step (for the renderer)
        self.since_hit = 10**9  # steps since I was last hit
        self.since_hit_given = 10**9  # steps since I last hit the rival
        self.since_shot = 10**9  # steps since I last fired
        x, y = body.position
        self.x, self.y, self.vx, self.vy = float(x), float(y), 0.0, 0.0


class Pickup:
    __slots__ = ("x", "y", "kind", "respawn")

    def __init__(self, x: float, y: float, kind: str):
        self.x, self.y, self.kind = x, y, kind
        self.respawn = 0  # steps until available again; 0 = available


class ShooterArena(Arena):
    name = "shooter"
    score_name = "health left"
    objective = "knock the rival out; pick up ammo and med packs"
    version = 1
    controller = CONTROLLER
    actions = ACTIONS
    features = FEATURES
    DEFAULT_TIME_LIMIT = 60.0
    end_causes = {"kill": "a fighter at 0 health loses", "double_kill": "both at 0 in one step: a draw",
                  "timeout": "time ran out: a draw"}
    control_docs = {
        "move_x": "+1 moves right, -1 left (the seat's own frame)",
        "move_y": "+1 moves towards the rival's side, -1 back",
        "turn": "facing turn rate: +1 counter-clockwise, -1 clockwise",
        "fire": "fire along the facing (hitscan) when loaded",
        "sprint": "move faster; no firing while sprinting",
        "reload": "reload the magazine from the reserve",
    }

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        rng = self.np_random
        self.layout = LAYOUTS[int(rng.integers(len(LAYOUTS)))]
        space = pymunk.Space()
        space.iterations = 5
        space.collision_slop = 0.02
        h, w = ARENA_HALF, WALL_THICKNESS
        walls = [(0.0, -h - w / 2, h + w, w / 2), (0.0, h + w / 2, h + w, w / 2),
                 (-h - w / 2, 0.0, w / 2, h + w), (h + w / 2, 0.0, w / 2, h + w)]
        cover = _mirror_boxes(self.layout["cover"])
        for cx, cy, hw, hh in walls + cover:
            box = pymunk.Poly(space.static_body, [(cx - hw, cy - hh), (cx + hw, cy - hh), (cx + hw, cy + hh), (cx - hw, cy + hh)])
            box.friction = 0.0
            space.add(box)
        # cover as (xmin, ymin, xmax, ymax) for the ray casts, and grown by the radius for probes
        self.cover = [(cx - hw, cy - hh, cx + hw, cy + hh) for cx, cy, hw, hh in cover]
        r = FIGHTER_RADIUS
        self._grown = [(x0 - r, y0 - r, x1 + r, y1 + r) for x0, y0, x1, y1 in self.cover]
        self._cover_centres = [(cx, cy, hw, hh) for cx, cy, hw, hh in cover]
        self.pickups = [Pickup(x, y, "med") for x, y in _mirror_points(self.layout["med"])]
        self.pickups += [Pickup(x, y, "ammo") for x, y in _mirror_points(self.layout["ammo"])]
        # seat 0 spawns at the bottom facing up, seat 1 at the mirrored spot facing down
        x0 = float(rng.uniform(-SPAWN_X, SPAWN_X))
        self.fighters = []
        for (x, y), facing in (((x0, -SPAWN_Y), math.pi / 2), ((-x0, SPAWN_Y), -math.pi / 2)):
            body = pymunk.Body(FIGHTER_MASS, math.inf)  # no spin: the facing is separate
            body.position = (x, y)
            disc = pymunk.Circle(body, FIGHTER_RADIUS)
            disc.friction = 0.0
            space.add(body, disc)
            self.fighters.append(Fighter(body, facing))
        self.space = space
        self.shots: list[tuple[float, float, float, float, int, bool]] = []  # this step's tracers
        self._update_sight()

    def place(self, seat: int, x: float, y: float, facing: float | None = None) -> None:
        """Teleport a fighter to world (x, y), at rest, optionally with a new world facing:
        for tests and scripted scenarios. Line of sight is brought up to date."""
        f = self.fighters[seat]
        f.body.position = (x, y)
        f.body.velocity = (0.0, 0.0)
        f.x, f.y, f.vx, f.vy = float(x), float(y), 0.0, 0.0
        if facing is not None:
            f.facing = wrap_angle(float(facing))
        self.space.reindex_shapes_for_body(f.body)
        self._update_sight()

    # ------------------------------------------------------------------ stepping
    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        fighters = self.fighters
        self.shots = []
        for seat, c in ((0, c0), (1, c1)):
            f = fighters[seat]
            f.fired = False
            mx, my = float(c[0]), float(c[1])
            norm = math.hypot(mx, my)
            if norm > 1.0:
                mx, my = mx / norm, my / norm
                norm = 1.0
            f.sprinting = c[4] > 0.5 and norm > 0.1
            speed = SPRINT_SPEED if f.sprinting else WALK_SPEED
            wx, wy = (mx * speed, my * speed) if seat == 0 else (-mx * speed, -my * speed)
            # steer by force, not by setting the velocity: pymunk moves bodies with the
            # velocity left by the previous solve, so only a force keeps walls solid
            f.body.force = ((wx - f.vx) * _FORCE_GAIN, (wy - f.vy) * _FORCE_GAIN)
            turn = float(c[2])
            if turn != 0.0:
                f.facing = wrap_angle(f.facing + turn * TURN_RATE * PHYSICS_DT)
            if f.cooldown > 0:
                f.cooldown -= 1
            if f.reload_left > 0:
                f.reload_left -= 1
                if f.reload_left == 0:
                    n = min(MAGAZINE - f.ammo, f.reserve)
                    f.ammo += n
                    f.reserve -= n
            elif c[5] > 0.5 and f.ammo < MAGAZINE and f.reserve > 0:
                f.reload_left = _RELOAD_STEPS
                self.emit("reload", seat)
            f.since_hit += 1
            f.since_hit_given += 1
            f.since_shot += 1
        self.space.step(PHYSICS_DT)
        for f in fighters:
            p, v = f.body.position, f.body.velocity
            f.x, f.y, f.vx, f.vy = p.x, p.y, v.x, v.y
        # shots are resolved after movement, both at once: a trade can kill both
        damage = [0.0, 0.0]
        for seat, c in ((0, c0), (1, c1)):
            f = fighters[seat]
            if c[3] > 0.5 and f.cooldown == 0 and f.ammo > 0 and f.reload_left == 0 and not f.sprinting:
                if self._fire(seat):
                    damage[1 - seat] += SHOT_DAMAGE
        for seat in (0, 1):
            if damage[seat] > 0.0:
                fighters[seat].health = max(0.0, fighters[seat].health - damage[seat])
        dead = [f.health <= 0.0 for f in fighters]
        if dead[0] and dead[1]:
            self.emit("kill", 0)
            self.emit("kill", 1)
            self.finish(None, "double_kill")
        elif dead[0] or dead[1]:
            killer = 1 if dead[0] else 0
            self.emit("kill", killer)
            self.finish(killer, "kill")
        if not self.done:  # the dead pick nothing up
            self._pickups()
        self._update_sight()

    def _fire(self, seat: int) -> bool:
        """Fire one hitscan shot from ``seat``; return whether it hit the rival."""
        f, rival = self.fighters[seat], self.fighters[1 - seat]
        f.ammo -= 1
        f.cooldown = _COOLDOWN_STEPS
        f.fired = True
        f.since_shot = 0
        speed = math.hypot(f.vx, f.vy)
        sd = SPREAD_STILL + SPREAD_MOVING * min(speed / WALK_SPEED, 1.0)
        angle = f.facing + float(self.np_random.normal(0.0, sd))
        dx, dy = math.cos(angle), math.sin(angle)
        x0, y0 = f.x, f.y
        t_end = self._ray_to_obstacle(x0, y0, dx, dy)
        # ray against the rival's disc
        ox, oy = rival.x - x0, rival.y - y0
        along = ox * dx + oy * dy
        hit = False
        if along > 0.0:
            perp2 = ox * ox + oy * oy - along * along
            r2 = FIGHTER_RADIUS * FIGHTER_RADIUS
            if perp2 <= r2:
                t_hit = along - math.sqrt(r2 - perp2)
                if t_hit < t_end:
                    t_end, hit = t_hit, True
        self.shots.append((x0, y0, x0 + dx * t_end, y0 + dy * t_end, seat, hit))
        self.emit("shot", seat)
        if hit:
            rival.since_hit = 0
            f.since_hit_given = 0
            self.emit("hit", seat)
        return hit

    def _ray_to_obstacle(self, x0: float, y0: float, dx: float, dy: float) -> float:
        """Distance along a unit ray to the first cover block or the outer wall."""
        h = ARENA_HALF
        tx = (h - x0) / dx if dx > 0.0 else (-h - x0) / dx if dx < 0.0 else _INF
        ty = (h - y0) / dy if dy > 0.0 else (-h - y0) / dy if dy < 0.0 else _INF
        t = tx if tx < ty else ty
        for bx0, by0, bx1, by1 in self.cover:
            tb = ray_box(x0, y0, dx, dy, bx0, by0, bx1, by1)
            if tb < t:
                t = tb
        return t

    def _pickups(self) -> None:
        """Hand out available pickups to fighters in reach who need them; when both do, the
        nearer one takes it (a seeded coin flip on an exact tie, so no seat is favoured)."""
        reach2 = PICKUP_RADIUS * PICKUP_RADIUS
        f0, f1 = self.fighters
        for p in self.pickups:
            if p.respawn > 0:
                p.respawn -= 1
                if p.respawn > 0:
                    continue
            d0 = (f0.x - p.x) ** 2 + (f0.y - p.y) ** 2
            d1 = (f1.x - p.x) ** 2 + (f1.y - p.y) ** 2
            if d0 > reach2 and d1 > reach2:
                continue
            if p.kind == "med":
                want0, want1 = f0.health < MAX_HEALTH, f1.health < MAX_HEALTH
            else:
                want0, want1 = f0.reserve < MAX_RESERVE, f1.reserve < MAX_RESERVE
            want0 = want0 and d0 <= reach2
            want1 = want1 and d1 <= reach2
            if want0 and want1:
                seat = 0 if d0 < d1 else 1 if d1 < d0 else int(self.np_random.integers(2))
            elif want0 or want1:
                seat = 0 if want0 else 1
            else:
                continue  # nobody in reach needs it: it stays
            f = self.fighters[seat]
            if p.kind == "med":
                f.health = min(MAX_HEALTH, f.health + MED_HEAL)
            else:
                f.reserve = min(MAX_RESERVE, f.reserve + AMMO_PACK)
            p.respawn = _RESPAWN_STEPS
            self.emit("pickup", seat, p.kind)

    def _update_sight(self) -> None:
        """Line of sight between the fighters, shared by both seats' observations."""
        a, b = self.fighters
        self.line_of_sight = not segment_blocked(a.x, a.y, b.x, b.y, self.cover)

    # ------------------------------------------------------------------ observation
    def observe(self, seat: int) -> np.ndarray:
        me, rival = self.fighters[seat], self.fighters[1 - seat]
        s = 1.0 if seat == 0 else -1.0  # the seat frame is the world frame times s
        px, py = me.x, me.y
        rx, ry = rival.x, rival.y
        dx, dy = rx - px, ry - py
        dist = math.sqrt(dx * dx + dy * dy)
        bearing = math.atan2(dy, dx)  # world frame; angle differences are frame-free
        aim_error = (bearing - me.facing + _PI) % _TWO_PI - _PI
        rival_aim_error = (bearing - rival.facing) % _TWO_PI - _PI  # bearing + pi - facing, wrapped
        facing = me.facing if seat == 0 else me.facing + _PI
        los = self.line_of_sight
        cone = math.atan2(FIGHTER_RADIUS, dist) if dist > FIGHTER_RADIUS else _PI
        if cone < FIRE_CONE_MIN:
            cone = FIRE_CONE_MIN
        # nearest available pickups
        med_d = ammo_d = _INF
        med_x = med_y = ammo_x = ammo_y = 0.0
        for p in self.pickups:
            if p.respawn:
                continue
            ox, oy = p.x - px, p.y - py
            d = math.sqrt(ox * ox + oy * oy)
            if p.kind == "med":
                if d < med_d:
                    med_d, med_x, med_y = d, ox, oy
            elif d < ammo_d:
                ammo_d, ammo_x, ammo_y = d, ox, oy
        if 0.0 < med_d < _INF:
            med_x, med_y = s * med_x / med_d, s * med_y / med_d
        else:
            med_x = med_y = 0.0
        if 0.0 < ammo_d < _INF:
            ammo_x, ammo_y = s * ammo_x / ammo_d, s * ammo_y / ammo_d
        else:
            ammo_x = ammo_y = 0.0
        cover_d, cover_x, cover_y = self._cover_spot(px, py, rx, ry)
        # free travel of my centre in the four world directions, then into my frame
        up, down, right, left = self._probes(px, py)
        if seat == 1:
            up, down, right, left = down, up, left, right
        blocked = BLOCKED_MARGIN
        ammo = me.ammo
        # counters tick down before the trigger is read, so 1 step left still fires this step
        can_fire = ammo > 0 and me.cooldown <= 1 and me.reload_left <= 1 and not me.sprinting
        recent = _RECENT_STEPS
        v = _INV_SPRINT * s
        svx, svy, rvx, rvy = me.vx * v, me.vy * v, rival.vx * v, rival.vy * v
        atan, k = math.atan, _INV_DIST_SCALE
        out = [
            _TWO_OVER_PI * atan(dist * k),
            aim_error * _INV_PI,
            rival_aim_error * _INV_PI,
            s * dx / SIZE,
            s * dy / SIZE,
            math.cos(facing),
            math.sin(facing),
            s * px / ARENA_HALF,
            s * py / ARENA_HALF,
            -1.0 if svx < -1.0 else 1.0 if svx > 1.0 else svx,
            -1.0 if svy < -1.0 else 1.0 if svy > 1.0 else svy,
            -1.0 if rvx < -1.0 else 1.0 if rvx > 1.0 else rvx,
            -1.0 if rvy < -1.0 else 1.0 if rvy > 1.0 else rvy,
            me.health / MAX_HEALTH,
            rival.health / MAX_HEALTH,
            ammo / MAGAZINE,
            me.reserve / MAX_RESERVE,
            me.reload_left / _RELOAD_STEPS,
            _TWO_OVER_PI * atan(med_d * k),
            med_x,
            med_y,
            _TWO_OVER_PI * atan(ammo_d * k),
            ammo_x,
            ammo_y,
            _TWO_OVER_PI * atan(cover_d * k),
            s * cover_x,
            s * cover_y,
            up / PROBE_RANGE,
            down / PROBE_RANGE,
            left / PROBE_RANGE,
            right / PROBE_RANGE,
            (self.max_steps - self.step_count) / self.max_steps,
            # flags
            1.0 if los else 0.0,
            1.0 if los and -cone <= aim_error <= cone else 0.0,
            1.0 if -FACING_CONE <= rival_aim_error <= FACING_CONE else 0.0,
            1.0 if me.sprinting else 0.0,
            1.0 if me.reload_left else 0.0,
            1.0 if can_fire else 0.0,
            1.0 if ammo == 0 else 0.0,
            1.0 if me.reserve == 0 else 0.0,
            1.0 if me.health <= LOW_HEALTH else 0.0,
            1.0 if rival.health <= LOW_HEALTH else 0.0,
            1.0 if rival.reload_left else 0.0,
            1.0 if rival.sprinting else 0.0,
            1.0 if med_d < _INF else 0.0,
            1.0 if ammo_d < _INF else 0.0,
            1.0 if me.since_hit < recent else 0.0,
            1.0 if me.since_hit_given < recent else 0.0,
            1.0 if rival.since_shot < recent else 0.0,
            1.0 if up < blocked else 0.0,
            1.0 if down < blocked else 0.0,
            1.0 if left < blocked else 0.0,
            1.0 if right < blocked else 0.0,
        ]
        obs = np.array(out, dtype=np.float32)
        obs.clip(_LOW, _HIGH, out=obs)  # a safety net: every entry is in bounds by construction
        return obs

    def _probes(self, px: float, py: float) -> tuple[float, float, float, float]:
        """Free travel of a fighter's centre from (px, py) up, down, right and left (world
        frame), capped at ``PROBE_RANGE``: axis-aligned ray casts against the cover boxes
        grown by the fighter radius, and against the walls."""
        cap = PROBE_RANGE
        up, down = _INNER - py, py + _INNER
        right, left = _INNER - px, px + _INNER
        e = _PROBE_OVERLAP
        for x0, y0, x1, y1 in self._grown:
            if x0 + e < px < x1 - e:  # the box spans my column: it limits up or down
                if py + py < y0 + y1:
                    d = y0 - py
                    if d < up:
                        up = d
                else:
                    d = py - y1
                    if d < down:
                        down = d
            elif y0 + e < py < y1 - e:  # it spans my row: it limits right or left
                if px + px < x0 + x1:
                    d = x0 - px
                    if d < right:
                        right = d
                else:
                    d = px - x1
                    if d < left:
                        left = d
        return (
            cap if up > cap else 0.0 if up < 0.0 else up,
            cap if down > cap else 0.0 if down < 0.0 else down,
            cap if right > cap else 0.0 if right < 0.0 else right,
            cap if left > cap else 0.0 if left < 0.0 else left,
        )

    def _cover_spot(self, px: float, py: float, rx: float, ry: float) -> tuple[float, float, float]:
        """Distance and world-frame unit direction from (px, py) to the nearest spot hidden
        from a rival at (rx, ry): just behind a cover block on the far side from the rival."""
        best_d2, bx, by = _INF, px, py
        lim = _INNER
        for cx, cy, hw, hh in self._cover_centres:
            ux, uy = cx - rx, cy - ry
            ax = ux if ux > 0.0 else -ux
            ay = uy if uy > 0.0 else -uy
            n = math.sqrt(ux * ux + uy * uy)
            if n < 1e-9:
                continue
            # centre + (ux, uy) * k lies on the box's edge, then a radius and a margin more
            k = hw / ax if hw * ay < hh * ax else hh / ay
            k += _COVER_MARGIN / n
            sx, sy = cx + ux * k, cy + uy * k
            if sx > lim:
                sx = lim
            elif sx < -lim:
                sx = -lim
            if sy > lim:
                sy = lim
            elif sy < -lim:
                sy = -lim
            d2 = (sx - px) * (sx - px) + (sy - py) * (sy - py)
            if d2 < best_d2:
                best_d2, bx, by = d2, sx, sy
        if best_d2 == _INF:
            return _INF, 0.0, 0.0
        d = math.sqrt(best_d2)
        if d < 1e-9:
            return 0.0, 0.0, 0.0
        return d, (bx - px) / d, (by - py) / d

    # ------------------------------------------------------------------ HUD and drawing
    def score(self) -> tuple[float, float]:
        return float(self.fighters[0].health), float(self.fighters[1].health)

    def seat_status(self, seat: int) -> dict[str, float]:
        f = self.fighters[seat]
        return {
            "health": float(f.health),
            "max_health": float(MAX_HEALTH),
            "ammo": float(f.ammo),
            "magazine": float(MAGAZINE),
            "reserve": float(f.reserve),
            "sprinting": float(f.sprinting),
            "reloading": float(f.reload_left > 0),
            "reload_left": f.reload_left / _RELOAD_STEPS,
            "cooldown": f.cooldown / _COOLDOWN_STEPS,
        }

    def render_state(self) -> dict[str, Any]:
        """World-frame drawing data. Rectangles are ``[xmin, ymin, xmax, ymax]``; shots are
        this step's tracers ``[x0, y0, x1, y1, seat, hit]``; pickup ``kind`` is "med" or "ammo"."""
        h, w = ARENA_HALF, WALL_THICKNESS
        return {
            "arena_half": ARENA_HALF,
            "fighter_radius": FIGHTER_RADIUS,
            "max_health": MAX_HEALTH,
            "layout": self.layout["name"],
            "walls": [[-h - w, -h - w, h + w, -h], [-h - w, h, h + w, h + w], [-h - w, -h, -h, h], [h, -h, h + w, h]],
            "cover": [list(b) for b in self.cover],
            "fighters": [
                {
                    "x": float(f.x),
                    "y": float(f.y),
                    "facing": float(f.facing),
                    "health": float(f.health),
                    "firing": float(f.fired),
                    "reloading": float(f.reload_left > 0),
                    "sprinting": float(f.sprinting),
                }
                for f in self.fighters
            ],
            "pickups": [
                {"x": p.x, "y": p.y, "kind": p.kind, "available": float(p.respawn == 0)} for p in self.pickups
            ],
            "shots": [[x0, y0, x1, y1, float(seat), float(hit)] for x0, y0, x1, y1, seat, hit in self.shots],
            "line_of_sight": float(self.line_of_sight),
        }
