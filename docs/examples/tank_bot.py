"""A tank bot with memory: aim the turret at the rival, fire when on target, and dodge
sideways while a bullet is incoming, keeping the dodge direction for a few decisions.

    playground serve --arena tank --opponent py:docs/examples/tank_bot.py
    playground eval tank py:docs/examples/tank_bot.py heuristic:3 --games 100

`playground arenas tank` lists the features and controls used here.
"""

import numpy as np

from envs.registry import arena_class

F = arena_class("tank").features.index


class Gunner:
    def __init__(self, arena: str):
        if arena != "tank":
            raise ValueError(f"this bot plays tank, not {arena}")
        self.rng = np.random.default_rng()
        self.dodge, self.dodge_left = 0.0, 0

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)  # seeded per round: headless games repeat exactly
        self.dodge, self.dodge_left = 0.0, 0

    def act(self, obs: np.ndarray):
        aim = float(obs[F["aim_error"]])  # + : the rival is counter-clockwise of my turret
        turret = float(np.clip(aim * 8.0, -1.0, 1.0))
        fire = float(abs(aim) < 0.03 and obs[F["self_cooldown"]] == 0.0)
        if obs[F["bullet_incoming"]] > 0.5 and self.dodge_left == 0:
            # step across the bullet's line, to the side away from it
            self.dodge, self.dodge_left = (-1.0 if obs[F["bullet_dx"]] > 0 else 1.0), 12
        if self.dodge_left:
            self.dodge_left -= 1
            return [self.dodge, 0.0, turret, fire]
        # otherwise keep a middle distance: close in when far, back off when near
        dx, dy, dist = obs[F["rival_dx"]], obs[F["rival_dy"]], obs[F["rival_distance"]]
        toward = 1.0 if dist > 0.45 else -1.0 if dist < 0.25 else 0.0
        norm = max(float(np.hypot(dx, dy)), 1e-6)
        wobble = self.rng.uniform(-0.3, 0.3)  # a little randomness keeps it hard to hit
        return [float(np.clip(toward * dx / norm + wobble, -1, 1)), float(np.clip(toward * dy / norm, -1, 1)), turret, fire]


make_bot = Gunner
