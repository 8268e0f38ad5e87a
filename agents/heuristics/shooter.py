"""Shooter heuristic (seed 000_… §Capturing Implicit Human Knowledge with Embedded Rules).

The rules, in priority order, read the observation by feature name:

- aim: always turn the facing toward the rival (proportional control);
- fire when the rival is in the fire cone and the weapon is ready, after a short
  random reaction time to a new sighting (which also keeps two identical bots
  from always trading their shots in the same step); stand still
  while in sight, because walking widens the spread;
- reload when the magazine is empty and the rival is out of sight (or top up a
  half-empty magazine behind cover); with an empty magazine in sight, take cover;
- hurt and a med pack is up: go and get it; hurt, none up and the rival healthier
  than me: take cover; short of rounds and an ammo pack is up: go and get it;
- otherwise "turn to and approach the target": walk toward the rival until there
  is a line of sight, sprinting while far; now and then wait a moment in ambush
  instead (two identical chasers would circle a block forever);
- "do not run indefinitely in a blocked direction": drop a blocked component of
  the move, and when the move is blocked outright, detour sideways along the
  obstacle, then past it, before heading for the target again.
"""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy
from envs.shooter import DIST_SCALE

SPRINT_DISTANCE = 7.0  # m, sprint toward the rival (out of sight) when farther than this
DETOUR_SIDE = 30  # decisions at most spent sliding along an obstacle
DETOUR_PAST = 8  # decisions spent moving past the obstacle once the way is clear
HOLD_CHANCE = 0.02  # per decision out of sight: chance to start waiting in ambush
HOLD_DECISIONS = (15, 60)  # how long an ambush lasts, in decisions
REACTION_DECISIONS = 6  # at most this many decisions (0.2 s) of reaction time to a new sighting
AIM_GAIN = 0.12  # rad of aim error for a full-rate turn (about one decision of turning)


class ShooterHeuristic(HeuristicPolicy):
    arena_name = "shooter"

    def reset_rules(self) -> None:
        self.detour: tuple[float, float] | None = None  # blocked direction being detoured
        self.side = (0.0, 0.0)  # the sideways direction of the detour
        self.detour_steps = 0
        self.past_steps = 0
        self.hold = 0  # decisions left of waiting in ambush
        self.react = 0  # decisions left before the first shot at a rival just seen
        self.saw = False  # the rival was in sight at the previous decision

    def rules(self, obs: np.ndarray) -> np.ndarray:
        g = self.get
        aim = g(obs, "aim_error") * math.pi
        turn = max(-1.0, min(1.0, aim / AIM_GAIN))
        in_sight = g(obs, "rival_in_sight") > 0.5
        dist = DIST_SCALE * math.tan(0.5 * math.pi * min(g(obs, "rival_distance"), 0.999))
        empty = g(obs, "magazine_empty") > 0.5
        reloading = g(obs, "reloading") > 0.5
        reserve = g(obs, "reserve")
        ammo = g(obs, "ammo")

        if in_sight and not self.saw:  # a human needs a moment to react to a new sighting
            self.react = int(self.rng.integers(REACTION_DECISIONS + 1))
        self.saw = in_sight
        fire = 0.0
        if self.react > 0:
            self.react -= 1
        elif g(obs, "rival_in_fire_cone") > 0.5 and g(obs, "can_fire") > 0.5:
            fire = 1.0
        reload = 0.0
        if not reloading and reserve > 0.0 and ammo < 1.0:
            if empty and (not in_sight or g(obs, "cover_distance") > 0.4):
                reload = 1.0  # out of sight, or cover too far to bother
            elif not in_sight and ammo <= 0.5:
                reload = 1.0  # top up behind cover
        if reload:
            fire = 0.0

        move, sprint = self._goal(obs, in_sight, dist, empty, reloading, ammo, reserve)
        mx, my = self._steer(obs, move)
        if sprint and (mx or my) and not fire:
            sprint_b = 1.0
        else:
            sprint_b = 0.0
        return np.array([mx, my, turn, fire, sprint_b, reload], np.float32)

    def _goal(self, obs, in_sight, dist, empty, reloading, ammo, reserve) -> tuple[tuple[float, float], bool]:
        """Where to move (a unit vector in my frame, or zero) and whether to sprint."""
        g = self.get
        if g(obs, "low_health") > 0.5 and g(obs, "med_available") > 0.5:
            return (g(obs, "med_dx"), g(obs, "med_dy")), not in_sight
        if in_sight and (empty or reloading):
            return (g(obs, "cover_dx"), g(obs, "cover_dy")), False
        if in_sight and g(obs, "low_health") > 0.5 and g(obs, "rival_low_health") < 0.5:
            return (g(obs, "cover_dx"), g(obs, "cover_dy")), False  # hurt, no med pack up: hide
        if reserve < 0.2 and ammo < 0.5 and g(obs, "ammo_available") > 0.5:
            return (g(obs, "ammo_pack_dx"), g(obs, "ammo_pack_dy")), not in_sight
        if in_sight:
            self.detour = None
            return (0.0, 0.0), False  # stand and shoot: walking widens the spread
        # now and then wait for the rival to show instead of chasing: two chasers circling
        # one block in step would never see each other
        if self.hold > 0:
            self.hold -= 1
            return (0.0, 0.0), False
        if self.detour is None and self.rng.random() < HOLD_CHANCE:
            self.hold = int(self.rng.integers(HOLD_DECISIONS[0], HOLD_DECISIONS[1]))
            return (0.0, 0.0), False
        dx, dy = g(obs, "rival_dx"), g(obs, "rival_dy")
        n = math.hypot(dx, dy)
        if n < 1e-6:
            return (0.0, 0.0), False
        return (dx / n, dy / n), dist > SPRINT_DISTANCE

    def _blocked(self, obs, vx: float, vy: float) -> tuple[bool, bool]:
        """Whether the x and the y component of a move are blocked."""
        g = self.get
        bx = (vx > 0.0 and g(obs, "blocked_right") > 0.5) or (vx < 0.0 and g(obs, "blocked_left") > 0.5)
        by = (vy > 0.0 and g(obs, "blocked_up") > 0.5) or (vy < 0.0 and g(obs, "blocked_down") > 0.5)
        return bx, by

    def _steer(self, obs, move: tuple[float, float]) -> tuple[float, float]:
        """The move, minus blocked components, with a sideways detour when fully blocked."""
        vx, vy = move
        if vx == 0.0 and vy == 0.0:
            return 0.0, 0.0
        if self.detour is not None:
            out = self._detour_step(obs)
            if out is not None:
                return out
        bx, by = self._blocked(obs, vx, vy)
        if bx:
            vx = 0.0
        if by:
            vy = 0.0
        if math.hypot(vx, vy) >= 0.35:
            n = math.hypot(vx, vy)
            return vx / n, vy / n
        # mostly blocked: detour along the obstacle toward the side with more room
        if by or (not bx and abs(move[1]) >= abs(move[0])):
            self.detour = (0.0, 1.0 if move[1] > 0.0 else -1.0)
            self.side = (self._side(obs, move[0], "clear_right", "clear_left"), 0.0)
        else:
            self.detour = (1.0 if move[0] > 0.0 else -1.0, 0.0)
            self.side = (0.0, self._side(obs, move[1], "clear_up", "clear_down"))
        self.detour_steps = DETOUR_SIDE
        self.past_steps = 0
        out = self._detour_step(obs)
        return out if out is not None else (0.0, 0.0)

    def _side(self, obs, lean: float, plus: str, minus: str) -> float:
        """Which way (+1 or -1) to slide along an obstacle: the way the target leans, else
        the side with more room, else a coin flip (which also breaks mirror-image stalemates)."""
        if abs(lean) > 0.2:
            return 1.0 if lean > 0.0 else -1.0
        room = self.get(obs, plus) - self.get(obs, minus)
        if abs(room) > 0.1:
            return 1.0 if room > 0.0 else -1.0
        return 1.0 if self.rng.random() < 0.5 else -1.0

    def _detour_step(self, obs) -> tuple[float, float] | None:
        """One decision of the detour, or None when it is over."""
        assert self.detour is not None
        fx, fy = self.detour
        bfx, bfy = self._blocked(obs, fx, fy)
        if self.past_steps > 0:  # the way forward opened: go past the obstacle
            self.past_steps -= 1
            if self.past_steps == 0 or bfx or bfy:
                self.detour = None
                return None
            return fx, fy
        if not (bfx or bfy):
            self.past_steps = DETOUR_PAST
            return fx, fy
        self.detour_steps -= 1
        if self.detour_steps <= 0:
            self.detour = None
            return None
        sx, sy = self.side
        bsx, bsy = self._blocked(obs, sx, sy)
        if bsx or bsy:  # cornered on this side: try the other
            self.side = (-sx, -sy)
            sx, sy = self.side
        return sx, sy
