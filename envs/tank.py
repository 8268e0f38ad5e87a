"""Tank duel (seed 003_…): two turret tanks in a walled square, 3 HP each.

Description
    Tanks move in four directions (analog for human pilots) and rotate their turret
    independently. Bullets fly straight, cost 1 HP on a hit, and each tank obeys a
    fire cooldown. A tank at 0 HP loses; time running out is a draw.

Controller
    axes ``move_x``, ``move_y`` (world-aligned in the seat's frame), ``turret``
    (rotation rate, + is counter-clockwise); button ``fire``.

Action table (seed Table 5)
    up, down, left, right, turret_ccw, turret_cw, fire, idle.

Observation
    ``FEATURES`` below: own and rival position, health, turret direction, cooldown,
    velocity; bearing of the rival relative to the own turret and vice versa;
    nearest incoming bullet; time left. Egocentric: seat 1 sees the arena rotated.

Episode end
    A tank reaches 0 HP (``kill``); both in the same step is a draw (``double_kill``);
    or the time limit (``timeout``, a draw).

Variant ``tank-stationary`` (seed §3.4, Experiment 1)
    ``TankStationaryArena``: both tanks stand on fixed spots with seeded turret angles and
    cannot drive; the controller is ``turret`` and ``fire`` alone and the action table is
    Table 1's four rows (turret_ccw, turret_cw, fire, idle). Same features (the velocities
    stay 0), bullets, health and endings as the tank duel.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from envs.arena import PHYSICS_DT, Arena
from envs.controls import ActionTable, Controller
from envs.features import Feature, FeatureSpec, flag, signed, unit, wrap_angle

ARENA_HALF = 10.0  # m, the arena is a 20 m square
WALL_RADIUS = 0.2  # m, half thickness of the boundary walls
TANK_HALF = 0.7  # m, half side of the square hull
TANK_SPEED = 4.0  # m/s at full stick
TURRET_RATE = 2.5  # rad/s at full turret axis
TURRET_LENGTH = 1.1  # m from hull centre to muzzle
BULLET_SPEED = 12.0  # m/s
BULLET_RADIUS = 0.15  # m
FIRE_COOLDOWN = 0.5  # s between shots
MAX_HEALTH = 3
HIT_RADIUS = TANK_HALF + BULLET_RADIUS  # bullets hit the hull's bounding circle
MAX_DIST = 2.0 * math.sqrt(2.0) * ARENA_HALF
_COOLDOWN_STEPS = int(round(FIRE_COOLDOWN / PHYSICS_DT))

CONTROLLER = Controller(axes=("move_x", "move_y", "turret"), buttons=("fire",))
ACTIONS = ActionTable(
    CONTROLLER,
    [
        ("up", {"move_y": 1.0}),
        ("down", {"move_y": -1.0}),
        ("left", {"move_x": -1.0}),
        ("right", {"move_x": 1.0}),
        ("turret_ccw", {"turret": 1.0}),
        ("turret_cw", {"turret": -1.0}),
        ("fire", {"fire": 1.0}),
        ("idle", {}),
    ],
)
# seed Table 1 (Experiment 1): the tanks stand still, so only the turret and the trigger remain
STATIONARY_CONTROLLER = Controller(axes=("turret",), buttons=("fire",))
STATIONARY_ACTIONS = ActionTable(
    STATIONARY_CONTROLLER,
    [
        ("turret_ccw", {"turret": 1.0}),
        ("turret_cw", {"turret": -1.0}),
        ("fire", {"fire": 1.0}),
        ("idle", {}),
    ],
)
STATIONARY_SPOTS = ((0.0, -6.0), (0.0, 6.0))  # m, world; point-symmetric, so both seats see the same spot
FEATURES = FeatureSpec(
    [
        Feature("self_x", "signed", "own x / half arena"),
        Feature("self_y", "signed", "own y / half arena"),
        Feature("rival_x", "signed", "rival x / half arena"),
        Feature("rival_y", "signed", "rival y / half arena"),
        Feature("rival_dx", "signed", "rival minus own x / arena size"),
        Feature("rival_dy", "signed", "rival minus own y / arena size"),
        Feature("rival_distance", "unit", "distance to rival / arena diagonal"),
        Feature("self_health", "unit", "own HP / 3"),
        Feature("rival_health", "unit", "rival HP / 3"),
        Feature("turret_cos", "signed", "own turret direction"),
        Feature("turret_sin", "signed", "own turret direction"),
        Feature("rival_turret_cos", "signed", "rival turret direction"),
        Feature("rival_turret_sin", "signed", "rival turret direction"),
        Feature("aim_error", "signed", "angle from own turret to rival / pi (+ = rival is ccw)"),
        Feature("rival_aim_error", "signed", "angle from rival turret to me / pi"),
        Feature("self_cooldown", "unit", "own fire cooldown left / cooldown"),
        Feature("rival_cooldown", "unit", "rival fire cooldown left / cooldown"),
        Feature("self_vx", "signed", "own velocity / top speed"),
        Feature("self_vy", "signed", "own velocity / top speed"),
        Feature("rival_vx", "signed", "rival velocity / top speed"),
        Feature("rival_vy", "signed", "rival velocity / top speed"),
        Feature("bullet_dx", "signed", "nearest incoming bullet minus own x / arena size"),
        Feature("bullet_dy", "signed", "nearest incoming bullet minus own y / arena size"),
        Feature("bullet_incoming", "flag", "a rival bullet is heading my way"),
        Feature("time_left", "unit", "time left / time limit"),
    ]
)


class Tank:
    __slots__ = ("body", "turret", "health", "cooldown")

    def __init__(self, body: pymunk.Body, turret: float):
        self.body = body
        self.turret = turret
        self.health = MAX_HEALTH
        self.cooldown = 0


class TankArena(Arena):
    name = "tank"
    score_name = "health left"
    objective = "hit the rival 3 times before it hits you 3 times"
    version = 1
    controller = CONTROLLER
    actions = ACTIONS
    features = FEATURES
    DEFAULT_TIME_LIMIT = 60.0
    end_causes = {"kill": "a tank at 0 HP loses", "double_kill": "both at 0 HP in one step: a draw",
                  "timeout": "time ran out: a draw"}
    control_docs = {
        "move_x": "+1 moves right, -1 left (in the seat's own frame: seat 1's right is the world's left)",
        "move_y": "+1 moves towards the rival's side, -1 back",
        "turret": "turret turn rate: +1 counter-clockwise, -1 clockwise",
        "fire": "fire when the cooldown allows",
    }

    def _build(self) -> None:
        space = pymunk.Space()
        space.iterations = 5
        h = ARENA_HALF
        walls = [((-h, -h), (h, -h)), ((h, -h), (h, h)), ((h, h), (-h, h)), ((-h, h), (-h, -h))]
        for a, b in walls:
            seg = pymunk.Segment(space.static_body, a, b, WALL_RADIUS)
            seg.friction = 0.0
            space.add(seg)
        self.tanks = []
        for (x, y), turret in self._starts():
            body = pymunk.Body(10.0, math.inf)  # no spin: tanks translate, turrets turn
            body.position = (x, y)
            hull = pymunk.Poly.create_box(body, (2 * TANK_HALF, 2 * TANK_HALF))
            hull.friction = 0.0
            space.add(body, hull)
            self.tanks.append(Tank(body, turret))
        # bullets are simple kinematics, not bodies: [x, y, vx, vy, owner]
        self.bullets: list[list[float]] = []
        self.space = space

    def _starts(self) -> list[tuple[tuple[float, float], float]]:
        """Each seat's ((x, y), turret angle) at the start, in world coordinates, from ``np_random``."""
        rng = self.np_random
        h = ARENA_HALF
        # seat 0 starts somewhere in the lower half, seat 1 somewhere in the upper half
        x0 = float(rng.uniform(-h + 2, h - 2))
        y0 = float(rng.uniform(-h + 2, -2.0))
        x1 = float(rng.uniform(-h + 2, h - 2))
        y1 = float(rng.uniform(2.0, h - 2))
        # turrets roughly at the rival's side (drawn after the positions, as they always were)
        t0 = math.pi / 2 + float(rng.uniform(-0.5, 0.5))
        t1 = -math.pi / 2 + float(rng.uniform(-0.5, 0.5))
        return [((x0, y0), t0), ((x1, y1), t1)]

    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        for seat, c in ((0, c0), (1, c1)):
            tank = self.tanks[seat]
            mx, my = float(c[0]), float(c[1])
            norm = math.hypot(mx, my)
            if norm > 1.0:
                mx, my = mx / norm, my / norm
            wx, wy = self.to_world(seat, mx * TANK_SPEED, my * TANK_SPEED)
            tank.body.velocity = (wx, wy)
            self._turn_and_fire(seat, tank, float(c[2]), c[3] > 0.5)
        self.space.step(PHYSICS_DT)
        self._keep_inside()
        self._move_bullets()

    def _turn_and_fire(self, seat: int, tank: Tank, turret: float, fire: bool) -> None:
        tank.turret = wrap_angle(tank.turret + turret * TURRET_RATE * PHYSICS_DT)
        if tank.cooldown > 0:
            tank.cooldown -= 1
        if tank.cooldown == 0 and fire:
            self._fire(seat, tank)

    def _keep_inside(self) -> None:
        """Velocity-driven bodies sink into static walls before pymunk pushes them out; clamp."""
        lim = ARENA_HALF - WALL_RADIUS - TANK_HALF
        for tank in self.tanks:
            x, y = tank.body.position
            cx, cy = min(max(x, -lim), lim), min(max(y, -lim), lim)
            if cx != x or cy != y:
                tank.body.position = (cx, cy)

    def _fire(self, seat: int, tank: Tank) -> None:
        tank.cooldown = _COOLDOWN_STEPS
        px, py = tank.body.position
        ca, sa = math.cos(tank.turret), math.sin(tank.turret)
        self.bullets.append(
            [px + ca * TURRET_LENGTH, py + sa * TURRET_LENGTH, ca * BULLET_SPEED, sa * BULLET_SPEED, seat]
        )
        self.emit("shot", seat)

    def _move_bullets(self) -> None:
        """Move bullets; resolve every hit of this step before deciding, so a trade is a draw."""
        kept = []
        limit = ARENA_HALF - BULLET_RADIUS
        for b in self.bullets:
            b[0] += b[2] * PHYSICS_DT
            b[1] += b[3] * PHYSICS_DT
            owner = int(b[4])
            target = self.tanks[1 - owner]
            tx, ty = target.body.position
            if target.health > 0 and (b[0] - tx) ** 2 + (b[1] - ty) ** 2 <= HIT_RADIUS * HIT_RADIUS:
                target.health -= 1
                self.emit("hit", owner)
                if target.health <= 0:
                    self.emit("kill", owner)
                continue
            if -limit < b[0] < limit and -limit < b[1] < limit:
                kept.append(b)
        self.bullets = kept
        dead = [t.health <= 0 for t in self.tanks]
        if dead[0] and dead[1]:
            self.finish(None, "double_kill")
        elif dead[0] or dead[1]:
            self.finish(1 if dead[0] else 0, "kill")

    # ------------------------------------------------------------------ observation
    def observe(self, seat: int) -> np.ndarray:
        me, rival = self.tanks[seat], self.tanks[1 - seat]
        sx, sy = self.to_seat(seat, *me.body.position)
        rx, ry = self.to_seat(seat, *rival.body.position)
        dx, dy = rx - sx, ry - sy
        dist = math.hypot(dx, dy)
        my_turret = self.angle_to_seat(seat, me.turret)
        rival_turret = self.angle_to_seat(seat, rival.turret)
        bearing = math.atan2(dy, dx)
        aim_error = wrap_angle(bearing - my_turret)
        rival_aim_error = wrap_angle(bearing + math.pi - rival_turret)
        svx, svy = self.to_seat(seat, *me.body.velocity)
        rvx, rvy = self.to_seat(seat, *rival.body.velocity)
        bdx, bdy, incoming = self._nearest_incoming(seat)
        size = 2.0 * ARENA_HALF
        out = [
            sx / ARENA_HALF, sy / ARENA_HALF, rx / ARENA_HALF, ry / ARENA_HALF,
            dx / size, dy / size, dist / MAX_DIST,
            me.health / MAX_HEALTH, rival.health / MAX_HEALTH,
            math.cos(my_turret), math.sin(my_turret), math.cos(rival_turret), math.sin(rival_turret),
            aim_error / math.pi, rival_aim_error / math.pi,
            me.cooldown / _COOLDOWN_STEPS, rival.cooldown / _COOLDOWN_STEPS,
            signed(svx, TANK_SPEED), signed(svy, TANK_SPEED), signed(rvx, TANK_SPEED), signed(rvy, TANK_SPEED),
            bdx / size, bdy / size, flag(incoming),
            unit(self.time_left, 0.0, self.time_limit),
        ]
        return np.clip(np.array(out, dtype=np.float32), FEATURES.low, FEATURES.high)

    def _nearest_incoming(self, seat: int) -> tuple[float, float, bool]:
        """Nearest rival bullet closing on me, in my frame (0, 0, False when none)."""
        px, py = self.tanks[seat].body.position
        best, best_d2 = None, math.inf
        for b in self.bullets:
            if b[4] == seat:
                continue
            ox, oy = px - b[0], py - b[1]
            if ox * b[2] + oy * b[3] <= 0.0:  # moving away
                continue
            d2 = ox * ox + oy * oy
            if d2 < best_d2:
                best, best_d2 = b, d2
        if best is None:
            return 0.0, 0.0, False
        dx, dy = self.to_seat(seat, best[0] - px, best[1] - py)
        return dx, dy, True

    # ------------------------------------------------------------------ HUD and drawing
    def score(self) -> tuple[float, float]:
        return float(self.tanks[0].health), float(self.tanks[1].health)

    def seat_status(self, seat: int) -> dict[str, float]:
        t = self.tanks[seat]
        return {"health": float(t.health), "max_health": float(MAX_HEALTH), "cooldown": t.cooldown / _COOLDOWN_STEPS}

    def render_state(self) -> dict[str, Any]:
        return {
            "arena_half": ARENA_HALF,
            "tank_half": TANK_HALF,
            "turret_length": TURRET_LENGTH,
            "max_health": MAX_HEALTH,
            "tanks": [
                {
                    "x": float(t.body.position.x),
                    "y": float(t.body.position.y),
                    "turret": t.turret,
                    "health": t.health,
                }
                for t in self.tanks
            ],
            "bullets": np.array([[b[0], b[1], b[4]] for b in self.bullets], np.float32).reshape(-1, 3),
            "bullet_radius": BULLET_RADIUS,
        }


class TankStationaryArena(TankArena):
    """Stationary tanks (seed 003_… Experiment 1): fixed in place, turrets turn, aiming is the task.

    Both tanks stand on ``STATIONARY_SPOTS`` (12 m apart) with turrets at seeded angles anywhere
    round the circle; nothing drives. The controller and the action
    table are Table 1's: turn the turret either way, fire, or idle. Everything else (bullets,
    cooldown, 3 HP, the features, the endings) is the tank duel's, so the tank family's scripted
    bots and reward sets (Table 4's ``table4`` among them) play here unchanged.
    """

    name = "tank-stationary"
    objective = "aim your turret (tanks stay put): hit the rival 3 times before it hits you"
    family = "tank"
    version = 1
    controller = STATIONARY_CONTROLLER
    actions = STATIONARY_ACTIONS
    control_docs = {
        "turret": "turret turn rate: +1 counter-clockwise, -1 clockwise (the tank itself never moves)",
        "fire": "fire when the cooldown allows",
    }

    def _starts(self) -> list[tuple[tuple[float, float], float]]:
        rng = self.np_random
        return [(spot, float(rng.uniform(-math.pi, math.pi))) for spot in STATIONARY_SPOTS]

    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        # no velocities and no physics step: the hulls never move, so pymunk has nothing to do
        for seat, c in ((0, c0), (1, c1)):
            self._turn_and_fire(seat, self.tanks[seat], float(c[0]), c[1] > 0.5)
        self._move_bullets()
