"""Tank duel: a walled square floor, two turret tanks, bullets and health pips.

Looks: a sand floor with a faint 2 m tile grid inside grey walls; each tank is a
seat-coloured hull (the person's green, the rival's red) on two dark tracks, with a
darker turret dome and barrel turned to ``turret``; bullets are small bright spheres in
their owner's colour at barrel height; one small cube per HP floats above each tank.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from playground.scene._base import Drawer
from playground.scene._kit import (
    DARK,
    GROUND_MARGIN,
    box,
    cylinder,
    quat_z,
    segment_blocks,
    sphere,
    unit_box,
)

FLOOR = (178, 166, 132)
TILE_LINE = (156, 145, 112)
WALL = (122, 126, 134)
GROUND = (70, 74, 80)
WALL_THICKNESS = 0.4  # m, the pymunk wall segments have radius 0.2
WALL_HEIGHT = 0.7  # m
HULL_BOTTOM = 0.1  # m, the hull rides on its tracks
HULL_HEIGHT = 0.45  # m
TURRET_Z = 0.72  # m, barrel axis height (bullets fly at this height)
PIP_SIZE = 0.22  # m
PIP_GAP = 0.32  # m between pip centres
PIP_Z = 1.35  # m


class TankDrawer(Drawer):
    arena = "tank"
    chase = (7.0, 5.0, 4.0)
    tallest = PIP_Z + PIP_SIZE

    def build(self, state: dict[str, Any]) -> None:
        h = float(state["arena_half"])
        th = float(state["tank_half"])
        self.half = h
        out = h + WALL_THICKNESS / 2
        self.static("ground", box(2 * (out + GROUND_MARGIN), 2 * (out + GROUND_MARGIN), 0.05, z0=-0.06), [(0, 0, 0)], GROUND,
                    flat_shading=True, cast_shadow=False)
        self.static("floor", box(2 * h, 2 * h, 0.05, z0=-0.05), [(0, 0, 0)], FLOOR,
                    flat_shading=True, cast_shadow=False)
        ticks = np.arange(-h + 2.0, h - 1e-6, 2.0)
        tiles = [((-h, t), (h, t)) for t in ticks] + [((t, -h), (t, h)) for t in ticks]
        pos, wxyz, scales = segment_blocks(tiles, 0.04, 0.004, z0=0.0)
        self.static("tile_lines", unit_box(), pos, TILE_LINE, wxyzs=wxyz, scales=scales,
                    flat_shading=True, cast_shadow=False)
        walls = [((-h, -h), (h, -h)), ((h, -h), (h, h)), ((h, h), (-h, h)), ((-h, h), (-h, -h))]
        pos, wxyz, scales = segment_blocks(walls, WALL_THICKNESS, WALL_HEIGHT, extend=WALL_THICKNESS / 2)
        self.static("walls", unit_box(), pos, WALL, wxyzs=wxyz, scales=scales, flat_shading=True)

        side = 2 * th
        track_w = 0.3
        tracks = box(track_w, side + 0.1, 0.4, z0=0.0).moved(dx=-(th - track_w / 2)) + box(
            track_w, side + 0.1, 0.4, z0=0.0
        ).moved(dx=th - track_w / 2)
        self.tracks = self.batch("tracks", tracks, DARK, flat_shading=True)
        self.hulls = self.batch("hulls", box(side - 0.1, side - 0.2, HULL_HEIGHT, z0=HULL_BOTTOM),
                                per_instance_colors=True, flat_shading=True)
        length = float(state["turret_length"])
        turret = cylinder(0.42, 0.3, z0=HULL_BOTTOM + HULL_HEIGHT - 0.02, sections=20) + box(
            length, 0.18, 0.18
        ).moved(dx=length / 2, dz=TURRET_Z)
        self.turrets = self.batch("turrets", turret, per_instance_colors=True, flat_shading=True)
        self.bullets = self.batch("bullets", sphere(float(state["bullet_radius"]), 1),
                                  per_instance_colors=True, cast_shadow=False)
        self.pips = self.batch("health_pips", box(PIP_SIZE, PIP_SIZE, PIP_SIZE), per_instance_colors=True,
                               flat_shading=True, cast_shadow=False)

    def layout(self, state: dict[str, Any]):
        return (state["arena_half"], state["tank_half"], state["turret_length"], state["bullet_radius"])

    def extent(self) -> tuple[float, float]:
        e = self.half + WALL_THICKNESS
        return e, e

    def entity_radius(self, state: dict[str, Any]) -> float:
        return 1.2 * float(state["tank_half"])  # (its tracks stand out past the hull)

    def entity_xy(self, state: dict[str, Any], seat: int) -> tuple[float, float]:
        t = state["tanks"][seat]
        return float(t["x"]), float(t["y"])

    def update(self, state: dict[str, Any]) -> None:
        tanks = state["tanks"]
        xy = np.array([(t["x"], t["y"]) for t in tanks], np.float32)
        ground = np.zeros((len(tanks), 3), np.float32)
        ground[:, :2] = xy
        self.tracks.set(ground)
        seats = range(len(tanks))
        self.hulls.set(ground, colors=self.colors(seats))
        self.turrets.set(ground, quat_z([t["turret"] for t in tanks]), colors=self.colors(seats, 0.72))

        bullets = np.asarray(state["bullets"], np.float32).reshape(-1, 3)
        n = bullets.shape[0]
        pos = np.empty((n, 3), np.float32)
        pos[:, :2] = bullets[:, :2]
        pos[:, 2] = TURRET_Z
        self.bullets.set(pos, colors=self.colors(bullets[:, 2], 1.35))

        pips, owners = [], []
        for seat, t in enumerate(tanks):
            hp = max(int(t["health"]), 0)
            for i in range(hp):
                pips.append((t["x"] + (i - (hp - 1) / 2) * PIP_GAP, t["y"], PIP_Z))
                owners.append(seat)
        self.pips.set(np.array(pips, np.float32).reshape(-1, 3), colors=self.colors(owners, 1.15))
