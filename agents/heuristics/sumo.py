"""Sumo heuristic: get between the rival and the centre, then push it outward.

Each decision picks a desired velocity and steers toward it (force = velocity
error, so the ball also brakes):

1. **Stage.** Aim for a point just behind the rival as seen from the centre; when
   the rival is in the way, swing around it instead of pushing it inward.
2. **Push.** Once lined up (``push_alignment`` high and close), drive through the
   rival at full force and dash into it. A rival near the centre is rammed from
   wherever I am: any way out of the middle leads toward an edge.
3. **Stay on.** If my position a moment ahead would be near the edge, steer for
   the centre instead.

Each episode draws a style (which way to swing round the rival, how well lined up
a push must be), so two level-5 bots do not mirror each other into a stalemate.
"""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy
from envs.sumo import BALL_RADIUS, PLATFORM_RADIUS, SPEED_BOUND, TOP_SPEED

STAGE_GAP = 2.0 * BALL_RADIUS + 0.35  # m behind the rival (from the centre) to line up at
PUSH_ALIGNMENT = (0.6, 0.85)  # per-episode range: cos of the line-up angle to start pushing
DASH_ALIGNMENT = 0.9  # cos at which a dash is worth spending
DASH_RANGE = 2.0  # m centre to centre
RAM_RADIUS = (0.5, 1.5)  # per-episode range: a rival this close to the centre is rammed head-on
RAM_SLANT = (math.radians(20.0), math.radians(60.0))  # per-episode range of the ram's sideways angle
DASH_CHANCE = 0.1  # per decision once a dash is ready and lined up: keeps two bots out of step
CONTACT_RANGE = 2.0 * BALL_RADIUS + 0.1  # m centre to centre: the balls are touching
STALL_SPEED = 0.5  # m/s, slower than this while touching counts as a stalled shove
STALL_PATIENCE = (10, 40)  # per-episode range: stalled decisions before a sidestep
DODGE_DECISIONS = 8  # decisions a sidestep lasts
LOOKAHEAD = 0.6  # s, how far ahead I predict my own position for the edge check
EDGE_MARGIN = 1.0  # m, the predicted position must stay this far inside the edge
STEER_GAIN = 1.5  # stick per m/s of velocity error


def _unit(x: float, y: float) -> tuple[float, float, float]:
    n = math.hypot(x, y)
    return (x / n, y / n, n) if n > 1e-9 else (0.0, 0.0, 0.0)


class SumoHeuristic(HeuristicPolicy):
    arena_name = "sumo"

    def reset_rules(self) -> None:
        self.side = 1.0 if self.rng.random() < 0.5 else -1.0
        self.push_alignment = float(self.rng.uniform(*PUSH_ALIGNMENT))
        self.ram_radius = float(self.rng.uniform(*RAM_RADIUS))
        self.ram_slant = self.side * float(self.rng.uniform(*RAM_SLANT))
        self.patience = int(self.rng.integers(*STALL_PATIENCE))
        self.stalled = 0  # decisions spent shoving without moving
        self.dodging = 0  # decisions of sidestep left

    def rules(self, obs: np.ndarray) -> np.ndarray:
        if not hasattr(self, "side"):
            self.reset_rules()
        R, V, D = PLATFORM_RADIUS, SPEED_BOUND, 2.0 * PLATFORM_RADIUS
        g = self.get
        sx, sy = g(obs, "self_x") * R, g(obs, "self_y") * R
        rx, ry = g(obs, "rival_x") * R, g(obs, "rival_y") * R
        dx, dy = g(obs, "rival_dx") * D, g(obs, "rival_dy") * D
        vx, vy = g(obs, "self_vx") * V, g(obs, "self_vy") * V
        ux, uy, dist = _unit(dx, dy)
        ox, oy, r_rad = _unit(rx, ry)  # the rival's way out, from the centre
        align = g(obs, "push_alignment")
        if r_rad < self.ram_radius:
            # a rival in the middle is rammed at a slant, so a head-on shove cannot stall
            c, s = math.cos(self.ram_slant), math.sin(self.ram_slant)
            ox, oy, align = c * ux - s * uy, s * ux + c * uy, 1.0
        dash = 0.0
        speed2 = vx * vx + vy * vy
        if self.dodging > 0:
            # sidestep out of a shoving match: the rival lurches into the space I left
            self.dodging -= 1
            want_x, want_y = -self.side * uy * TOP_SPEED, self.side * ux * TOP_SPEED
        elif align >= self.push_alignment and dist < STAGE_GAP + 1.5:
            # lined up: drive through the rival, bending slightly outward along its radius
            px, py, _ = _unit(ux + 0.3 * ox, uy + 0.3 * oy)
            want_x, want_y = px * TOP_SPEED, py * TOP_SPEED
            if (
                align >= DASH_ALIGNMENT
                and dist < DASH_RANGE
                and g(obs, "self_dash_cooldown") == 0.0
                and self.rng.random() < DASH_CHANCE
            ):
                dash = 1.0
        else:
            # stage behind the rival, kept well inside the disc
            tx, ty = rx - ox * STAGE_GAP, ry - oy * STAGE_GAP
            t_rad = math.hypot(tx, ty)
            limit = R - EDGE_MARGIN - 0.5
            if t_rad > limit:
                tx, ty = tx * limit / t_rad, ty * limit / t_rad
            gx, gy, gap = _unit(tx - sx, ty - sy)
            # the rival sits on the way: swing around it
            if dist < gap and gx * ux + gy * uy > 0.5 and dist < STAGE_GAP + 1.0:
                side = self.side if (ux * gy - uy * gx) >= 0 else -self.side
                gx, gy, _ = _unit(gx - side * uy * 1.5, gy + side * ux * 1.5)
            speed = min(TOP_SPEED, 1.5 * gap + 0.5)
            want_x, want_y = gx * speed, gy * speed
        if dist < CONTACT_RANGE and speed2 < STALL_SPEED * STALL_SPEED and self.dodging == 0:
            self.stalled += 1
            if self.stalled >= self.patience:
                self.stalled, self.dodging = 0, DODGE_DECISIONS
        else:
            self.stalled = 0
        # stay on: my position a moment ahead must stay inside the edge margin
        fx, fy = sx + vx * LOOKAHEAD, sy + vy * LOOKAHEAD
        if math.hypot(fx, fy) > R - EDGE_MARGIN:
            cx, cy, _ = _unit(-fx, -fy)
            want_x, want_y = cx * TOP_SPEED, cy * TOP_SPEED
            dash = 0.0
        ax, ay = (want_x - vx) * STEER_GAIN, (want_y - vy) * STEER_GAIN
        n = math.hypot(ax, ay)
        if n > 1.0:
            ax, ay = ax / n, ay / n
        return np.array([ax, ay, dash], np.float32)
