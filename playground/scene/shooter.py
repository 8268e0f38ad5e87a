"""Top-down shooter: floor, walls, cover, fighters, pickups and shot tracers.

Looks: a concrete floor with a 2 m grid inside dark walls; cover blocks are tall
brown crates (taller than a fighter, so they read as cover in the chase view).
Fighters are seat-coloured cylinders (the person's green, the rival's red) with a dark gun
pointing along ``facing`` and a health bar over the head (shrinks with health); a
yellow cube floats above a reloading fighter. Med packs are white boxes with a red
cross, ammo packs olive boxes; a taken pickup is hidden until it respawns. Shots
are thin tracers from muzzle to impact in the shooter's colour, with a bright spark
where a shot hit a fighter. A tracer is drawn on the update of the step that fired
it and lingers, fading, for ``TRACER_LINGER - 1`` more updates so a 1/60 s shot is
still seen by a browser drawing at 20-60 fps.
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

FLOOR = (168, 170, 166)
GRID = (150, 152, 148)
GROUND = (60, 62, 68)
WALL = (92, 96, 108)
COVER = (150, 116, 80)
MED = (240, 240, 236)
MED_CROSS = (214, 40, 40)
AMMO = (112, 122, 62)
RELOAD = (250, 210, 40)
SPARK = (255, 244, 200)
WALL_HEIGHT = 1.4  # m
COVER_HEIGHT = 1.7  # m
FIGHTER_HEIGHT = 1.3  # m
GUN_Z = 1.0  # m, muzzle height: tracers fly at this height
HEALTH_BAR_Z = 1.6  # m
HEALTH_BAR = (1.0, 0.14, 0.1)  # m at full health
DEFAULT_MAX_HEALTH = 100.0  # used when the state does not say
TRACER_WIDTH = 0.06  # m
TRACER_LINGER = 4  # updates a tracer stays on screen, fading


def rect_blocks(rects, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions and (N, 3) scales of unit-box instances for ``[xmin, ymin, xmax, ymax]`` rectangles."""
    r = np.asarray(rects, np.float32).reshape(-1, 4)
    pos = np.stack([(r[:, 0] + r[:, 2]) / 2, (r[:, 1] + r[:, 3]) / 2, np.zeros(len(r), np.float32)], axis=1)
    scales = np.stack([r[:, 2] - r[:, 0], r[:, 3] - r[:, 1], np.full(len(r), height, np.float32)], axis=1)
    return pos.astype(np.float32), scales.astype(np.float32)


class ShooterDrawer(Drawer):
    arena = "shooter"
    chase = (5.5, 4.5, 4.0)
    tallest = COVER_HEIGHT

    def build(self, state: dict[str, Any]) -> None:
        h = float(state["arena_half"])
        r = float(state["fighter_radius"])
        walls = np.asarray(state["walls"], np.float32).reshape(-1, 4)
        self.half = float(max(np.abs(walls).max(), h)) if len(walls) else h
        out = self.half
        self.static("ground", box(2 * (out + GROUND_MARGIN), 2 * (out + GROUND_MARGIN), 0.05, z0=-0.07), [(0, 0, 0)], GROUND,
                    flat_shading=True, cast_shadow=False)
        self.static("floor", box(2 * h, 2 * h, 0.05, z0=-0.05), [(0, 0, 0)], FLOOR,
                    flat_shading=True, cast_shadow=False)
        ticks = np.arange(-h + 2.0, h - 1e-6, 2.0)
        grid = [((-h, t), (h, t)) for t in ticks] + [((t, -h), (t, h)) for t in ticks]
        pos, wxyz, scales = segment_blocks(grid, 0.04, 0.004)
        self.static("grid", unit_box(), pos, GRID, wxyzs=wxyz, scales=scales, flat_shading=True, cast_shadow=False)
        pos, scales = rect_blocks(walls, WALL_HEIGHT)
        self.static("walls", unit_box(), pos, WALL, scales=scales, flat_shading=True)
        self.cover = self.batch("cover", unit_box(), COVER, scaled=True, flat_shading=True)
        self._cover_key: tuple | None = None

        self.fighters = self.batch("fighters", cylinder(r, FIGHTER_HEIGHT, sections=20), per_instance_colors=True,
                                   flat_shading=True)
        self.guns = self.batch("guns", box(r + 0.45, 0.14, 0.14).moved(dx=(r + 0.45) / 2, dz=GUN_Z), DARK,
                               flat_shading=True)
        self.health_bars = self.batch("health_bars", box(*HEALTH_BAR), scaled=True, per_instance_colors=True,
                                      flat_shading=True, cast_shadow=False)
        self.reloading = self.batch("reload_marks", box(0.22, 0.22, 0.22), RELOAD, flat_shading=True,
                                    cast_shadow=False)
        self.meds = self.batch("med_packs", box(0.7, 0.7, 0.35, z0=0.0), MED, flat_shading=True)
        cross = box(0.5, 0.14, 0.02, z0=0.35) + box(0.14, 0.5, 0.02, z0=0.35)
        self.med_crosses = self.batch("med_crosses", cross, MED_CROSS, flat_shading=True, cast_shadow=False)
        self.ammo = self.batch("ammo_packs", box(0.8, 0.5, 0.4, z0=0.0), AMMO, flat_shading=True)
        self.tracers = self.batch("tracers", unit_box(), scaled=True,
                                  per_instance_colors=True, flat_shading=True, cast_shadow=False)
        self.sparks = self.batch("hit_sparks", sphere(0.18, 1), SPARK, cast_shadow=False)
        self._recent_shots: list[tuple[int, np.ndarray]] = []  # (age in updates, shots array)
        self._last_shots: list | None = None

    def layout(self, state: dict[str, Any]):
        return (state["arena_half"], state["fighter_radius"], tuple(map(tuple, state["walls"])))

    def extent(self) -> tuple[float, float]:
        return self.half, self.half

    def entity_radius(self, state: dict[str, Any]) -> float:
        return float(state["fighter_radius"])

    def entity_xy(self, state: dict[str, Any], seat: int) -> tuple[float, float]:
        f = state["fighters"][seat]
        return float(f["x"]), float(f["y"])

    def update(self, state: dict[str, Any]) -> None:
        cover_key = tuple(map(tuple, state["cover"]))
        if cover_key != self._cover_key:  # a new match may bring a new seeded layout
            pos, scales = rect_blocks(state["cover"], COVER_HEIGHT)
            self.cover.set(pos, scales=scales)
            self._cover_key = cover_key

        fighters = state["fighters"]
        n = len(fighters)
        pos = np.zeros((n, 3), np.float32)
        pos[:, 0] = [f["x"] for f in fighters]
        pos[:, 1] = [f["y"] for f in fighters]
        seats = np.arange(n)
        self.fighters.set(pos, colors=self.colors(seats))
        self.guns.set(pos, quat_z([f["facing"] for f in fighters]))
        max_health = float(state.get("max_health", DEFAULT_MAX_HEALTH))
        frac = np.clip(np.array([f["health"] for f in fighters], np.float32) / max_health, 0.0, 1.0)
        alive = frac > 0
        bar_pos = pos.copy()
        bar_pos[:, 2] = HEALTH_BAR_Z
        bar_pos[:, 0] -= (1.0 - frac) * HEALTH_BAR[0] / 2  # shrink towards the left end
        bar_scales = np.ones((n, 3), np.float32)
        bar_scales[:, 0] = np.maximum(frac, 1e-3)
        self.health_bars.set(bar_pos[alive], scales=bar_scales[alive], colors=self.colors(seats[alive], 1.3))
        rel = np.array([f.get("reloading", 0.0) > 0.5 for f in fighters], bool)
        mark = pos[rel].copy()
        mark[:, 2] = HEALTH_BAR_Z + 0.35
        self.reloading.set(mark)

        meds, ammo = [], []
        for p in state["pickups"]:
            if p["available"] > 0.5:
                (meds if p["kind"] == "med" else ammo).append((p["x"], p["y"], 0.0))
        meds_arr = np.array(meds, np.float32).reshape(-1, 3)
        self.meds.set(meds_arr)
        self.med_crosses.set(meds_arr)
        self.ammo.set(np.array(ammo, np.float32).reshape(-1, 3))
        self._draw_shots(state["shots"])

    def _draw_shots(self, shots) -> None:
        recent = [(age + 1, s) for age, s in self._recent_shots if age + 1 < TRACER_LINGER]
        if len(shots) and shots != self._last_shots:  # the same state drawn twice adds nothing
            recent.append((0, np.asarray(shots, np.float32).reshape(-1, 6)))
        self._last_shots = shots if len(shots) else None
        self._recent_shots = recent
        if not recent:
            self.tracers.set(np.zeros((0, 3), np.float32))
            self.sparks.set(np.zeros((0, 3), np.float32))
            return
        allshots = np.concatenate([s for _, s in recent])
        ages = np.concatenate([np.full(len(s), age, np.float32) for age, s in recent])
        segs = allshots[:, :4].reshape(-1, 2, 2)
        pos, wxyz, scales = segment_blocks(segs, TRACER_WIDTH, TRACER_WIDTH, z0=GUN_Z - TRACER_WIDTH / 2)
        fade = 1.0 - ages / TRACER_LINGER  # 1 when fired, dimmer as it lingers
        colors = self.colors(allshots[:, 4], 1.5).astype(np.float32) * (0.35 + 0.65 * fade[:, None])
        self.tracers.set(pos, wxyz, scales, colors.astype(np.uint8))
        hit = allshots[:, 5] > 0.5
        spark = np.zeros((int(hit.sum()), 3), np.float32)
        spark[:, :2] = allshots[hit, 2:4]
        spark[:, 2] = GUN_Z
        self.sparks.set(spark)
