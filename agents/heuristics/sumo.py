"""Sumo heuristic: get between the rival and the centre, then push it outward.

Each decision picks a desired velocity and steers toward it (force = velocity
error, so the ball also brakes):

1. **Sidestep.** A rival charging at me from outside my line-up is dodged on the
   side nearer the centre (the matador move).
2. **Push.** Once lined up (``push_alignment`` high and close), drive through the
   rival at full force. A rival near the centre is pushed straight from wherever
   I am: any way out of the middle leads to an edge.
3. **Stage.** Otherwise aim for a point just behind the rival as seen from the
   centre; when the rival is in the way, swing around it instead of pushing it in.
4. **Shove.** Hold the shove button whenever the rival is nearly in reach and my
   shove is ready (pressing out of reach costs nothing), so it lands on the first
   touch and a rival cannot shove first.
5. **Stay on.** If my position a moment ahead would be near the edge, steer for
   the centre instead.

Each episode draws a style (which way to swing round the rival, how well lined up
a push must be, how central a rival counts as "in the middle", how promptly it
shoves), so two level-5 bots do not mirror each other into a stalemate every time.
A spec can narrow the style: ``heuristic:5:middle_radius=0.75-1.25`` is the shipped
sumo PPO bot's second training anchor (``agents.selfplay.RECIPES``).
"""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy
from envs.sumo import BALL_RADIUS, FEATURES, PLATFORM_RADIUS, SPEED_BOUND, TOP_SPEED

STAGE_GAP = 2.0 * BALL_RADIUS + 0.35  # m behind the rival (from the centre) to line up at
PUSH_RANGE = STAGE_GAP + 1.5  # m centre to centre within which a lined-up push starts
PUSH_ALIGNMENT = (0.6, 0.85)  # per-episode range: cos of the line-up angle to start pushing
MIDDLE_RADIUS = (0.5, 1.5)  # per-episode range: a rival this close to the centre is pushed head-on
CONTACT = 2.0 * BALL_RADIUS  # m centre to centre
MATADOR_SPEED = 1.5  # m/s of closing speed that counts as a charge
MATADOR_RANGE = 2.0 * BALL_RADIUS + 1.2  # m centre to centre: sidestep a charge from this close
ARM_RANGE = 2.0 * BALL_RADIUS + 0.5  # m centre to centre: hold shove from this close
SHOVE_REFLEX = (0.6, 1.0)  # per-episode range: chance per decision of shoving once it would land
LOOKAHEAD = 0.8  # s, how far ahead I predict my own position for the edge check
EDGE_MARGIN = 1.0  # m, the predicted position must stay this far inside the edge
STEER_GAIN = 1.5  # stick per m/s of velocity error
# the positions of the features the rules read, looked up once
_F = FEATURES.index
(_SELF_X, _SELF_Y, _RIVAL_X, _RIVAL_Y, _RIVAL_DX, _RIVAL_DY, _SELF_VX, _SELF_VY, _ALIGN, _CLOSING, _COOLDOWN) = (
    _F[n] for n in ("self_x", "self_y", "rival_x", "rival_y", "rival_dx", "rival_dy", "self_vx", "self_vy",
                    "push_alignment", "closing_speed", "self_shove_cooldown"))


def _unit(x: float, y: float) -> tuple[float, float, float]:
    n = math.hypot(x, y)
    return (x / n, y / n, n) if n > 1e-9 else (0.0, 0.0, 0.0)


class SumoHeuristic(HeuristicPolicy):
    arena_name = "sumo"
    STYLE_RANGES = {"push_alignment": PUSH_ALIGNMENT, "middle_radius": MIDDLE_RADIUS, "reflex": SHOVE_REFLEX}

    def reset_rules(self) -> None:
        self.side = 1.0 if self.rng.random() < 0.5 else -1.0
        self.push_alignment = self.draw_style("push_alignment")
        self.middle_radius = self.draw_style("middle_radius")
        self.reflex = self.draw_style("reflex")

    def rules(self, obs: np.ndarray) -> np.ndarray:
        R, V, D = PLATFORM_RADIUS, SPEED_BOUND, 2.0 * PLATFORM_RADIUS
        # one conversion to Python floats (the values self.get's float(obs[i]) gives), then plain indexing
        o = np.asarray(obs).tolist()
        sx, sy = o[_SELF_X] * R, o[_SELF_Y] * R
        rx, ry = o[_RIVAL_X] * R, o[_RIVAL_Y] * R
        dx, dy = o[_RIVAL_DX] * D, o[_RIVAL_DY] * D
        vx, vy = o[_SELF_VX] * V, o[_SELF_VY] * V
        ux, uy, dist = _unit(dx, dy)  # toward the rival
        ox, oy, r_rad = _unit(rx, ry)  # the rival's way out, from the centre
        align = o[_ALIGN]
        if r_rad < self.middle_radius:
            ox, oy, align = ux, uy, 1.0
        closing = o[_CLOSING] * 2.0 * V
        cx, cy, _ = _unit(-sx, -sy)  # toward the centre
        if closing > MATADOR_SPEED and CONTACT < dist < MATADOR_RANGE and align < self.push_alignment:
            # a charge is coming: step aside (on the side nearer the centre) and let it pass
            side = 1.0 if (-uy * cx + ux * cy) >= 0.0 else -1.0
            want_x, want_y = -side * uy * TOP_SPEED, side * ux * TOP_SPEED
        elif align >= self.push_alignment and dist < PUSH_RANGE:
            # lined up: drive through the rival, bending slightly outward along its radius
            px, py, _ = _unit(ux + 0.3 * ox, uy + 0.3 * oy)
            want_x, want_y = px * TOP_SPEED, py * TOP_SPEED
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
        # shove whenever it lands: outward it wins ground, inward it throws back a rival
        # that would otherwise shove me first. Pressing out of reach costs nothing, so
        # hold it while closing in and the shove lands on the first touch.
        ready = dist < ARM_RANGE and o[_COOLDOWN] == 0.0
        shove = 1.0 if ready and self.rng.random() < self.reflex else 0.0
        # stay on: my position a moment ahead must stay inside the edge margin
        fx, fy = sx + vx * LOOKAHEAD, sy + vy * LOOKAHEAD
        if math.hypot(fx, fy) > R - EDGE_MARGIN:
            bx, by, _ = _unit(-fx, -fy)
            want_x, want_y = bx * TOP_SPEED, by * TOP_SPEED
        ax, ay = (want_x - vx) * STEER_GAIN, (want_y - vy) * STEER_GAIN
        n = math.hypot(ax, ay)
        if n > 1.0:
            ax, ay = ax / n, ay / n
        return np.array([ax, ay, shove], np.float32)
