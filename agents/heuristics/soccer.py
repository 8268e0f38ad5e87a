"""Soccer heuristic: get goal-side of the ball, then drive through it at the rival goal.

Rules, in the seat's frame (every seat attacks +Y):

- **Shoot.** When the car is behind the ball on the line from the ball to the rival
  goal (within a cone), drive at a point just behind the ball's centre so the hit
  sends it goalwards; boost when lined up.
- **Get goal-side.** Otherwise drive to an approach point behind the ball on that
  line, swinging wide of the ball when the car is on the wrong side of it so it
  does not knock the ball towards its own goal.
- **Defend.** When the ball is deep in the own half and the car is not goal-side,
  race back to the own goal mouth first (boosting), then clear the ball.

The ball's position is led by its velocity so the car meets it rather than chases it.
"""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy
from envs.soccer import (
    BALL_MAX_SPEED,
    BALL_RADIUS,
    BOOST_SPEED,
    GOAL_HALF_WIDTH,
    PITCH_HALF_LENGTH,
    PITCH_HALF_WIDTH,
)

APPROACH_BACK = 3.5  # m behind the ball (along the shot line) to line up from
SWING_WIDE = 2.5  # m sideways of the approach point when coming from the wrong side
SHOOT_CONE = 0.6  # rad: within this of the shot line behind the ball, go for it
DEFEND_DEPTH = 9.0  # m from the own goal line: the ball this deep means defend
STEER_GAIN = 2.5  # steer per radian of heading error
LEAD_TIME = 0.6  # s of ball velocity to lead by, at most
STALL_SPEED = 1.0  # m/s: slower than this while driving counts as stalled
STALL_DECISIONS = 12  # stalled for this many rule calls in a row (0.4 s at level 5) -> back out
BACK_DECISIONS = 15  # rule calls (0.5 s at level 5) of reversing to get unstuck
TURN_SPEED = 5.0  # m/s to take a sharp turn onto a near target at


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class SoccerHeuristic(HeuristicPolicy):
    arena_name = "soccer"

    def reset_rules(self) -> None:
        self.stalled = 0  # decisions in a row spent pushing without moving
        self.backing = 0  # decisions of reversing left (getting unstuck from a wall)

    def rules(self, obs: np.ndarray) -> np.ndarray:
        hw, hl = PITCH_HALF_WIDTH, PITCH_HALF_LENGTH
        g = self.get
        sx, sy = g(obs, "self_x") * hw, g(obs, "self_y") * hl
        heading = math.atan2(g(obs, "self_sin"), g(obs, "self_cos"))
        speed = math.hypot(g(obs, "self_vx"), g(obs, "self_vy")) * BOOST_SPEED
        bx, by = g(obs, "ball_x") * hw, g(obs, "ball_y") * hl
        bvx, bvy = g(obs, "ball_vx") * BALL_MAX_SPEED, g(obs, "ball_vy") * BALL_MAX_SPEED
        # lead the ball by the time it takes to get there (roughly), keeping it on the pitch
        dist = math.hypot(bx - sx, by - sy)
        lead = min(LEAD_TIME, dist / BOOST_SPEED)
        bx = max(-hw + BALL_RADIUS, min(hw - BALL_RADIUS, bx + bvx * lead))
        by = max(-hl - BALL_RADIUS, min(hl + BALL_RADIUS, by + bvy * lead))
        tx, ty, urgent = self._target(sx, sy, bx, by, dist)
        return self._drive_to(tx, ty, sx, sy, heading, speed, urgent, g(obs, "self_boost"))

    @staticmethod
    def _target(sx: float, sy: float, bx: float, by: float, dist: float) -> tuple[float, float, bool]:
        """Where to drive (seat frame) for the led ball (bx, by) at ``dist`` now, and whether to boost."""
        hw, hl = PITCH_HALF_WIDTH, PITCH_HALF_LENGTH
        shot = math.atan2(hl - by, -bx)  # the shot line: from the ball to the rival goal centre
        dx, dy = math.cos(shot), math.sin(shot)
        off_line = abs(_wrap(math.atan2(by - sy, bx - sx) - shot))
        if by < -hl + DEFEND_DEPTH and sy > by - 0.5:
            # defend: back to the goal mouth first, then clear the ball from there
            tx, ty = bx * 0.3, -hl + 1.0
            if math.hypot(tx - sx, ty - sy) < 2.5:
                tx, ty = bx, by
            urgent = True
        elif off_line < SHOOT_CONE or (dist < 3.0 and off_line < 1.2 and sy < by):
            # shoot: drive through a point just behind the ball's centre
            tx, ty = bx - dx * 0.4, by - dy * 0.4
            urgent = off_line < 0.25
        else:
            # get goal-side: the approach point behind the ball on the shot line,
            # swinging wide when the car is on the wrong side so it does not drive through
            tx, ty = bx - dx * APPROACH_BACK, by - dy * APPROACH_BACK
            if (sx - bx) * dx + (sy - by) * dy > -1.0:
                side = 1.0 if (sx - bx) * -dy + (sy - by) * dx >= 0.0 else -1.0  # + = car left of the line
                tx -= dy * side * SWING_WIDE
                ty += dx * side * SWING_WIDE
            urgent = False
        tx = max(-hw + 1.0, min(hw - 1.0, tx))
        ty = max(-hl + 0.8, min(hl - 0.8, ty))
        if abs(sy) > hl - 0.5 and abs(tx - sx) > 1.0:  # in a goal mouth: drive out of it first
            tx = max(-GOAL_HALF_WIDTH + 1.0, min(GOAL_HALF_WIDTH - 1.0, sx))
            ty = math.copysign(hl - 2.5, sy)
        return tx, ty, urgent

    def _drive_to(
        self, tx: float, ty: float, sx: float, sy: float, heading: float, speed: float, urgent: bool, boost_left: float
    ) -> np.ndarray:
        """Steer at the target, slow for sharp turns, back out when stuck against a wall."""
        err = _wrap(math.atan2(ty - sy, tx - sx) - heading)  # + = target is to the left
        steer = max(-1.0, min(1.0, -err * STEER_GAIN))
        self.stalled = self.stalled + 1 if speed < STALL_SPEED else 0
        if self.stalled > STALL_DECISIONS:
            self.stalled, self.backing = 0, BACK_DECISIONS
        if self.backing > 0:  # reverse out, turning the nose towards the target
            self.backing -= 1
            return np.array([-1.0, -steer, 0.0], np.float32)
        far = math.hypot(tx - sx, ty - sy)
        # slow down for a sharp turn onto a near target rather than orbit it
        wanted = TURN_SPEED if abs(err) > 0.8 and far < 6.0 else BOOST_SPEED
        throttle = 1.0 if speed < wanted else (0.0 if speed < wanted + 2.0 else -1.0)
        boost = 1.0 if abs(err) < 0.3 and boost_left > 0.02 and (urgent or far > 8.0) else 0.0
        return np.array([throttle, steer, boost], np.float32)
