"""Tank heuristic (seed 003_… §3.2): track the rival with the turret, fire within
±2 degrees, pick a new random move direction after each shot."""

from __future__ import annotations

import math

import numpy as np

from agents.heuristics.base import HeuristicPolicy

FIRE_CONE = math.radians(2.0)
_MOVES = ((0.0, 1.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 0.0), (0.0, 0.0))


class TankHeuristic(HeuristicPolicy):
    arena_name = "tank"

    def reset_rules(self) -> None:
        self.move = _MOVES[int(self.rng.integers(len(_MOVES)))]

    def rules(self, obs: np.ndarray) -> np.ndarray:
        error = self.get(obs, "aim_error") * math.pi  # + means the rival is counter-clockwise
        # proportional turret control: full rate when far off, gentle near the target
        turret = max(-1.0, min(1.0, error / 0.15))
        fire = 0.0
        if abs(error) <= FIRE_CONE and self.get(obs, "self_cooldown") == 0.0:
            fire = 1.0
            self.move = _MOVES[int(self.rng.integers(len(_MOVES)))]
        return np.array([self.move[0], self.move[1], turret, fire], np.float32)
