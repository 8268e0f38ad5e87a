"""Sumo duel (seed 001_… §3.1): two roller balls on a round platform; push the rival off.

Description
    A disc-shaped platform seen from above. Each seat drives a rolling ball by
    applying force along two axes; rolling resistance brings a ball to a stop when
    no force is applied. Balls bounce off each other. While touching the rival, the
    ``shove`` button thrusts it away along the line between the two centres (the
    shover braces and barely recoils), then needs a cooldown. Pressed out of reach
    it does nothing and costs nothing, so a pilot may hold it while closing in. A
    ball whose centre leaves the disc is out.

Controller
    axes ``force_x``, ``force_y`` (in the seat's frame; the vector is clipped to
    length 1); button ``shove``.

Action table
    the 16 compass force directions (22.5 degrees apart, full force), idle, shove,
    then the 16 directions with shove held (34 rows). A scripted pilot pushes and
    holds shove at once while closing in, so its shove lands on the first touch
    (version 2 added those rows; without them a table pilot had to stop driving to
    shove). Version 3 went from 8 directions to 16: heuristic:5 played through the
    8-direction table lost 27 and won 4 of 200 games against heuristic:5; through the
    16 directions it loses 6 and wins 6, the script itself 14 and 14
    (``tests/agents/test_selfplay.py``).

Observation
    ``FEATURES`` below, all egocentric (seat 1 sees the platform rotated by 180
    degrees). The seed's Eq. 3 quantities are ``time_left``, ``self_edge_distance``,
    ``rival_distance``, ``self_vx``, ``self_vy``, ``rival_vx`` and ``rival_vy``; the
    rest (positions, the rival's offset and edge distance, the way to the centre,
    closing and outward speeds, push alignment, shove reach and cooldowns) save a
    policy from reconstructing geometry.

Events
    ``hit`` (detail ``shove``) when a shove lands; ``ring_out`` (detail ``pushed``
    if the balls touched within the last 2 s, else ``fell``); ``timeout``.

Starting state
    Seat 0 starts in the lower half of the disc at a seeded angle and radius; seat 1
    starts opposite it through the centre, with a little seeded jitter. Both at rest.

Episode end
    A ball's centre leaves the disc (``ring_out``, credited to the other seat; if
    both leave on the same step it is a draw, cause ``double_ring_out``), or the
    time limit (a ``timeout`` event; a draw with cause ``stalemate``, seed Eq. 2).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from envs.arena import PHYSICS_DT, Arena
from envs.controls import ActionTable, Controller
from envs.features import Feature, FeatureSpec, flag, signed, unit

PLATFORM_RADIUS = 5.0  # m, the ring a ball's centre must stay inside
BALL_RADIUS = 0.5  # m
BALL_MASS = 1.0  # kg
DRIVE_FORCE = 6.0  # N at full stick (6 m/s^2 on a lone ball)
ROLL_DAMPING = 2.0  # 1/s, linear velocity decay: top speed = force / (mass * damping)
TOP_SPEED = DRIVE_FORCE / (BALL_MASS * ROLL_DAMPING)  # m/s, 3 m/s at full stick
SHOVE_SPEED = 5.0  # m/s a shove adds to the rival, away from the shover
SHOVE_RECOIL = 0.25  # fraction of the shove the shover feels, backwards
SHOVE_REACH = 0.1  # m of gap between the balls within which a shove lands
SHOVE_COOLDOWN = 1.0  # s between shoves
BALL_ELASTICITY = 0.6  # restitution of ball-on-ball hits (pymunk multiplies the two shapes')
SPEED_BOUND = TOP_SPEED + SHOVE_SPEED  # m/s, the velocity features' full scale
START_RADIUS = (2.0, 3.0)  # m, seeded distance of seat 0 from the centre
START_SPREAD = math.radians(35.0)  # seat 0 starts within this angle of straight down
START_JITTER = 0.15  # m, seat 1's offset from the exact mirror image
CONTACT_MEMORY = 2.0  # s, a ring out within this long after a touch or shove counts as "pushed"
_COOLDOWN_STEPS = int(round(SHOVE_COOLDOWN / PHYSICS_DT))
_CONTACT_STEPS = int(round(CONTACT_MEMORY / PHYSICS_DT))
_DAMPING_PER_SECOND = math.exp(-ROLL_DAMPING)  # pymunk's space.damping: velocity kept per second
_CONTACT_DIST = 2.0 * BALL_RADIUS + 0.02  # m centre to centre: touching
_REACH_DIST = 2.0 * BALL_RADIUS + SHOVE_REACH  # m centre to centre: a shove lands

CONTROLLER = Controller(axes=("force_x", "force_y"), buttons=("shove",))
# the 16 points of the compass rose, clockwise from north, 22.5 degrees apart
_POINTS = ("n", "nne", "ne", "ene", "e", "ese", "se", "sse", "s", "ssw", "sw", "wsw", "w", "wnw", "nw", "nnw")
_COMPASS = tuple(
    (name, round(math.sin(math.radians(22.5 * k)), 12), round(math.cos(math.radians(22.5 * k)), 12))
    for k, name in enumerate(_POINTS)
)
ACTIONS = ActionTable(
    CONTROLLER,
    [(f"push_{n}", {"force_x": x, "force_y": y}) for n, x, y in _COMPASS]
    + [("idle", {}), ("shove", {"shove": 1.0})]
    # push and hold shove together (rows 18..33): the same directions, in the same order
    + [(f"push_{n}_shove", {"force_x": x, "force_y": y, "shove": 1.0}) for n, x, y in _COMPASS],
)
FEATURES = FeatureSpec(
    [
        Feature("self_x", "signed", "own x / platform radius"),
        Feature("self_y", "signed", "own y / platform radius"),
        Feature("rival_x", "signed", "rival x / platform radius"),
        Feature("rival_y", "signed", "rival y / platform radius"),
        Feature("rival_dx", "signed", "rival minus own x / platform diameter"),
        Feature("rival_dy", "signed", "rival minus own y / platform diameter"),
        Feature("rival_distance", "unit", "centre-to-centre distance to the rival / platform diameter (Eq. 3)"),
        Feature("self_edge_distance", "unit", "own radial distance to the edge / platform radius (Eq. 3)"),
        Feature("rival_edge_distance", "unit", "rival radial distance to the edge / platform radius"),
        Feature("centre_dx", "signed", "unit direction from me to the centre (0 at the centre)"),
        Feature("centre_dy", "signed", "unit direction from me to the centre (0 at the centre)"),
        Feature("self_vx", "signed", "own velocity / speed bound (Eq. 3)"),
        Feature("self_vy", "signed", "own velocity / speed bound (Eq. 3)"),
        Feature("rival_vx", "signed", "rival velocity / speed bound (Eq. 3)"),
        Feature("rival_vy", "signed", "rival velocity / speed bound (Eq. 3)"),
        Feature("self_outward_speed", "signed", "own speed away from the centre / speed bound"),
        Feature("rival_outward_speed", "signed", "rival speed away from the centre / speed bound"),
        Feature("closing_speed", "signed", "rate the gap to the rival shrinks / twice the speed bound"),
        Feature("push_alignment", "signed", "cos of angle between me-to-rival and centre-to-rival (+1: I push it straight out)"),
        Feature("in_reach", "flag", "the balls are close enough to shove"),
        Feature("self_shove_cooldown", "unit", "own shove cooldown left / cooldown"),
        Feature("rival_shove_cooldown", "unit", "rival shove cooldown left / cooldown"),
        Feature("time_left", "unit", "time left / time limit (Eq. 3)"),
    ]
)


class Ball:
    __slots__ = ("body", "cooldown")

    def __init__(self, body: pymunk.Body):
        self.body = body
        self.cooldown = 0  # physics steps until the next shove


class SumoArena(Arena):
    name = "sumo"
    score_name = "m from the edge"
    objective = "push the rival off the ring and stay on"
    version = 3  # 2: the push-and-shove rows; 3: 16 directions instead of 8
    replays_from = (1, 2)  # the physics has not changed since version 1
    controller = CONTROLLER
    actions = ACTIONS
    features = FEATURES
    DEFAULT_TIME_LIMIT = 20.0
    end_causes = {"ring_out": "a ball left the ring and loses", "double_ring_out": "both left in one step: a draw",
                  "stalemate": "time ran out: a draw (seed 001_'s stalemate)"}
    control_docs = {
        "force_x": "push force: +1 to the right, -1 left (the seat's own frame)",
        "force_y": "push force: +1 towards the rival's side, -1 back",
        "shove": "a short strong impulse when its cooldown allows",
    }

    def _build(self) -> None:
        space = pymunk.Space()
        space.iterations = 5
        space.damping = _DAMPING_PER_SECOND
        rng = self.np_random
        angle = -math.pi / 2 + float(rng.uniform(-START_SPREAD, START_SPREAD))
        radius = float(rng.uniform(*START_RADIUS))
        x0, y0 = radius * math.cos(angle), radius * math.sin(angle)
        jx, jy = (float(v) for v in rng.uniform(-START_JITTER, START_JITTER, size=2))
        self.balls = []
        for x, y in ((x0, y0), (-x0 + jx, -y0 + jy)):
            body = pymunk.Body(BALL_MASS, math.inf)  # no spin: the balls slide-roll without torque
            body.position = (x, y)
            shape = pymunk.Circle(body, BALL_RADIUS)
            shape.elasticity = math.sqrt(BALL_ELASTICITY)
            shape.friction = 0.0
            space.add(body, shape)
            self.balls.append(Ball(body))
        self.last_contact = -_CONTACT_STEPS - 1  # step of the most recent touch
        self.space = space

    def _step(self, c0: np.ndarray, c1: np.ndarray) -> None:
        shoves = []
        for seat, c in ((0, c0), (1, c1)):
            ball = self.balls[seat]
            fx, fy, shove = c.tolist()  # one conversion to Python floats, not three numpy scalars
            norm = math.hypot(fx, fy)
            if norm > 1.0:
                fx, fy = fx / norm, fy / norm
            if seat == 1:  # to_world's 180-degree rotation, inlined for speed
                fx, fy = -fx, -fy
            ball.body.force = (fx * DRIVE_FORCE, fy * DRIVE_FORCE)
            if ball.cooldown > 0:
                ball.cooldown -= 1
            elif shove > 0.5:
                shoves.append(seat)
        if shoves:
            self._shove(shoves)
        self.space.step(PHYSICS_DT)
        # each pymunk vector read builds a Vec2d (~1 us): read each once and unpack it
        (x0, y0), (x1, y1) = self.balls[0].body.position, self.balls[1].body.position
        if (x1 - x0) ** 2 + (y1 - y0) ** 2 <= _CONTACT_DIST * _CONTACT_DIST:
            self.last_contact = self.step_count
        r2 = PLATFORM_RADIUS * PLATFORM_RADIUS
        out0, out1 = x0 * x0 + y0 * y0 > r2, x1 * x1 + y1 * y1 > r2
        if not (out0 or out1):
            return
        detail = "pushed" if self.step_count - self.last_contact <= _CONTACT_STEPS else "fell"
        if out0:
            self.emit("ring_out", 1, detail)
        if out1:
            self.emit("ring_out", 0, detail)
        if out0 and out1:
            self.finish(None, "double_ring_out")
        else:
            self.finish(1 if out0 else 0, "ring_out")

    def _shove(self, seats: list[int]) -> None:
        """Shoves land only within reach; simultaneous shoves both land."""
        b0, b1 = self.balls[0].body, self.balls[1].body
        (x0, y0), (x1, y1) = b0.position, b1.position  # each read once (a Vec2d per read)
        nx, ny = x1 - x0, y1 - y0
        dist = math.hypot(nx, ny)
        if dist > _REACH_DIST or dist < 1e-9:
            return
        nx, ny = nx / dist, ny / dist  # from seat 0 toward seat 1
        # the velocities, read once and written once: shoves add up in seat order as before
        v = [list(b0.velocity), list(b1.velocity)]
        for seat in seats:
            sign = 1.0 if seat == 0 else -1.0  # the direction the rival is thrust
            rival, me = v[1 - seat], v[seat]
            kick, recoil = sign * SHOVE_SPEED, -sign * SHOVE_SPEED * SHOVE_RECOIL
            rival[0], rival[1] = rival[0] + nx * kick, rival[1] + ny * kick
            me[0], me[1] = me[0] + nx * recoil, me[1] + ny * recoil
            self.balls[seat].cooldown = _COOLDOWN_STEPS
            self.last_contact = self.step_count
            self.emit("hit", seat, "shove")
        b0.velocity, b1.velocity = tuple(v[0]), tuple(v[1])

    def _time_up(self) -> None:
        self.emit("timeout", -1)
        self.finish(None, "stalemate")

    # ------------------------------------------------------------------ observation
    def observe(self, seat: int) -> np.ndarray:
        me, rival = self.balls[seat], self.balls[1 - seat]
        # each pymunk vector read builds a Vec2d (~1 us): read each once and unpack it
        (sx, sy), (rx, ry) = me.body.position, rival.body.position
        (svx, svy), (rvx, rvy) = me.body.velocity, rival.body.velocity
        if seat == 1:  # the 180-degree rotation, inlined for speed
            sx, sy, rx, ry = -sx, -sy, -rx, -ry
            svx, svy, rvx, rvy = -svx, -svy, -rvx, -rvy
        R = PLATFORM_RADIUS
        dx, dy = rx - sx, ry - sy
        dist = math.sqrt(dx * dx + dy * dy)
        s_r = math.sqrt(sx * sx + sy * sy)
        r_r = math.sqrt(rx * rx + ry * ry)
        # unit direction to the centre, and outward speeds (zero exactly at the centre)
        cx, cy = (-sx / s_r, -sy / s_r) if s_r > 1e-9 else (0.0, 0.0)
        s_out = -(svx * cx + svy * cy)
        if r_r > 1e-9:
            rux, ruy = rx / r_r, ry / r_r
            r_out = rvx * rux + rvy * ruy
        else:
            rux = ruy = r_out = 0.0
        if dist > 1e-9:
            closing = -((rvx - svx) * dx + (rvy - svy) * dy) / dist
            align = (dx * rux + dy * ruy) / dist
        else:
            closing = align = 0.0
        D = 2.0 * R
        V = SPEED_BOUND
        # signed() and unit() divide and clip each value to its feature's bounds in Python, before
        # the float32 conversion: the same numbers np.clip gave on the float32 array (the bounds
        # are exact in float32 and rounding is monotonic; the one input where unit() and np.clip
        # differ, -0.0, cannot come out of a sqrt or R - r) at about half its cost. The flag and
        # the cooldowns are in bounds by construction.
        return np.array([
            signed(sx, R), signed(sy, R), signed(rx, R), signed(ry, R),
            signed(dx, D), signed(dy, D), unit(dist, 0.0, D),
            unit(R - s_r, 0.0, R), unit(R - r_r, 0.0, R),
            signed(cx, 1.0), signed(cy, 1.0),
            signed(svx, V), signed(svy, V), signed(rvx, V), signed(rvy, V),
            signed(s_out, V), signed(r_out, V),
            signed(closing, 2.0 * V),
            signed(align, 1.0),
            flag(dist <= _REACH_DIST), me.cooldown / _COOLDOWN_STEPS, rival.cooldown / _COOLDOWN_STEPS,
            unit(self.time_left, 0.0, self.time_limit),
        ], np.float32)

    # ------------------------------------------------------------------ HUD and drawing
    def edge_distance(self, seat: int) -> float:
        """Metres from the seat's ball centre to the platform edge (negative once out)."""
        p = self.balls[seat].body.position
        return float(PLATFORM_RADIUS - math.hypot(p.x, p.y))

    def score(self) -> tuple[float, float]:
        return self.edge_distance(0), self.edge_distance(1)

    def seat_status(self, seat: int) -> dict[str, float]:
        b = self.balls[seat]
        return {
            "edge_distance": self.edge_distance(seat),
            "speed": float(b.body.velocity.length),
            "shove_cooldown": b.cooldown / _COOLDOWN_STEPS,
        }

    def render_state(self) -> dict[str, Any]:
        return {
            "platform_radius": PLATFORM_RADIUS,
            "ball_radius": BALL_RADIUS,
            "balls": [
                {
                    "x": float(b.body.position.x),
                    "y": float(b.body.position.y),
                    "vx": float(b.body.velocity.x),
                    "vy": float(b.body.velocity.y),
                    "shove_cooldown": b.cooldown / _COOLDOWN_STEPS,
                    "shove_ready": float(b.cooldown == 0),
                }
                for b in self.balls
            ],
        }
