"""Sumo heuristic: get between the rival and the centre, then push it outward.

Each decision picks a desired velocity and steers toward it (force = velocity
error, so the ball also brakes):

1. **Stage.** Aim for a point just behind the rival as seen from the centre; when
   the rival is in the way, swing around it instead of pushing it inward.
2. **Push.** Once lined up (``push_alignment`` high and close), drive through the
   rival at full force and dash into it.
3. **Stay on.** If my position a moment ahead would be near the edge, steer for
   the centre instead; if the rival is lined up to push me out, sidestep.
"""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy
from envs.sumo import BALL_RADIUS, PLATFORM_RADIUS, SPEED_BOUND, TOP_SPEED

STAGE_GAP = 2.0 * BALL_RADIUS + 0.35  # m behind the rival (from the centre) to line up at
PUSH_ALIGNMENT = 0.8  # cos of the line-up angle at which I start pushing
DASH_ALIGNMENT = 0.93  # cos at which a dash is worth spending
DASH_RANGE = 2.0  # m centre to centre
LOOKAHEAD = 0.6  # s, how far ahead I predict my own position for the edge check
EDGE_MARGIN = 1.0  # m, the predicted position must stay this far inside the edge
STEER_GAIN = 1.5  # stick per m/s of velocity error


def _unit(x: float, y: float) -> tuple[float, float, float]:
    n = math.hypot(x, y)
    return (x / n, y / n, n) if n > 1e-9 else (0.0, 0.0, 0.0)


class SumoHeuristic(HeuristicPolicy):
    arena_name = "sumo"

    def rules(self, obs: np.ndarray) -> np.ndarray:
        R, V, D = PLATFORM_RADIUS, SPEED_BOUND, 2.0 * PLATFORM_RADIUS
        g = self.get
        sx, sy = g(obs, "self_x") * R, g(obs, "self_y") * R
        rx, ry = g(obs, "rival_x") * R, g(obs, "rival_y") * R
        dx, dy = g(obs, "rival_dx") * D, g(obs, "rival_dy") * D
        vx, vy = g(obs, "self_vx") * V, g(obs, "self_vy") * V
        ux, uy, dist = _unit(dx, dy)
        # outward direction of the rival from the centre (through me if it sits at the centre)
        ox, oy, r_rad = _unit(rx, ry)
        if r_rad < 0.2:
            ox, oy = ux, uy
        align = g(obs, "push_alignment") if r_rad >= 0.2 else 1.0
        dash = 0.0
        if align >= PUSH_ALIGNMENT and dist < STAGE_GAP + 1.5:
            # lined up: drive through the rival, bending slightly outward along its radius
            px, py, _ = _unit(ux + 0.3 * ox, uy + 0.3 * oy)
            want_x, want_y = px * TOP_SPEED, py * TOP_SPEED
            if align >= DASH_ALIGNMENT and dist < DASH_RANGE and g(obs, "self_dash_cooldown") == 0.0:
                dash = 1.0
        else:
            # stage behind the rival, kept well inside the disc
            tx, ty = rx - ox * STAGE_GAP, ry - oy * STAGE_GAP
            tx, ty, t_rad = *_unit(tx, ty)[:2], math.hypot(tx, ty)
            t_rad = min(t_rad, R - EDGE_MARGIN - 0.5)
            tx, ty = tx * t_rad, ty * t_rad
            gx, gy, gap = _unit(tx - sx, ty - sy)
            # the rival sits on the way: swing around it on the side I am already on
            if dist < gap and gx * ux + gy * uy > 0.5 and dist < STAGE_GAP + 1.0:
                side = 1.0 if (ux * gy - uy * gx) >= 0 else -1.0
                gx, gy, _ = _unit(gx - side * uy * 1.5, gy + side * ux * 1.5)
            speed = min(TOP_SPEED, 1.5 * gap + 0.5)
            want_x, want_y = gx * speed, gy * speed
        # stay on: my position a moment ahead must stay inside the edge margin
        fx, fy = sx + vx * LOOKAHEAD, sy + vy * LOOKAHEAD
        f_rad = math.hypot(fx, fy)
        if f_rad > R - EDGE_MARGIN:
            cx, cy, _ = _unit(-fx, -fy)
            want_x, want_y = cx * TOP_SPEED, cy * TOP_SPEED
            dash = 0.0
        ax, ay = (want_x - vx) * STEER_GAIN, (want_y - vy) * STEER_GAIN
        n = math.hypot(ax, ay)
        if n > 1.0:
            ax, ay = ax / n, ay / n
        return np.array([ax, ay, dash], np.float32)
