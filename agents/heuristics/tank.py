"""Tank heuristic (seed 003_… §3.2): track the rival with the turret, fire within
±2 degrees, pick a new random move direction after each shot.

It plays the whole tank family: on ``tank-stationary`` (no move controls) it only aims and
fires, the move it picks has nowhere to go."""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy

FIRE_CONE = math.radians(2.0)
_MOVES = ((0.0, 1.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 0.0), (0.0, 0.0))


class TankHeuristic(HeuristicPolicy):
    arena_name = "tank"

    def __init__(self, arena_cls, level: int = 5):
        self.controls = arena_cls.controller.names  # a variant may lack the move axes
        super().__init__(arena_cls, level)

    def reset_rules(self) -> None:
        self.move = _MOVES[int(self.rng.integers(len(_MOVES)))]

    def _out(self, turret: float, fire: float) -> np.ndarray:
        values = {"move_x": self.move[0], "move_y": self.move[1], "turret": turret, "fire": fire}
        return np.array([values[n] for n in self.controls], np.float32)

    def rules(self, obs: np.ndarray) -> np.ndarray:
        error = self.get(obs, "aim_error") * math.pi  # + means the rival is counter-clockwise
        # proportional turret control: full rate when far off, gentle near the target
        turret = max(-1.0, min(1.0, error / 0.15))
        fire = 0.0
        if abs(error) <= FIRE_CONE and self.get(obs, "self_cooldown") == 0.0:
            fire = 1.0
            self.move = _MOVES[int(self.rng.integers(len(_MOVES)))]
        return self._out(turret, fire)
