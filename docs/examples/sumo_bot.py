"""A sumo bot written in Python: charge the rival, shove when the push points outward,
and get back to the middle when the edge is close.

Play it, evaluate it, put it in a tournament:

    playground serve --arena sumo --opponent py:docs/examples/sumo_bot.py
    playground eval sumo py:docs/examples/sumo_bot.py heuristic:1 --games 100
    playground tournament sumo py:docs/examples/sumo_bot.py random heuristic:3 --games 20

`playground arenas sumo` lists the observation's features and the controls. In the web UI,
save this file and the next round plays the new version.
"""

import numpy as np

from envs.registry import arena_class

F = arena_class("sumo").features.index  # feature name -> its position in the observation


class Charger:
    def __init__(self, arena: str):
        if arena != "sumo":
            raise ValueError(f"this bot plays sumo, not {arena}")

    def reset(self, seed=None):
        pass  # nothing to forget between rounds; a bot with memory clears it here

    def act(self, obs: np.ndarray):
        to_rival = np.array([obs[F["rival_dx"]], obs[F["rival_dy"]]])
        to_middle = np.array([obs[F["centre_dx"]], obs[F["centre_dy"]]])
        if obs[F["self_edge_distance"]] < 0.3:  # close to the edge: back towards the middle first
            direction = to_middle + 0.5 * to_rival
        else:
            direction = to_rival
        direction = direction / max(float(np.linalg.norm(direction)), 1e-6)
        shove = obs[F["in_reach"]] > 0.5 and obs[F["push_alignment"]] > 0.3
        return [direction[0], direction[1], float(shove)]  # force_x, force_y, shove


make_bot = Charger  # what `py:FILE.py` calls with the arena's name (py:FILE.py:Charger works too)
