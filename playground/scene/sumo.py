"""Sumo ring: a disc platform over a dark void, two balls, shove-ready halos.

Looks: a straw-coloured disc (a flat cylinder) with a white edge ring just inside
its rim marking the ring-out line (a ball is out when its centre crosses it), over
a dark floor far below. The balls are seat-coloured spheres (the person's green, the
rival's red); a ball whose centre is past the edge sinks as it goes. A light halo on the
platform under a ball means its shove is ready (off cooldown).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from playground.scene._base import Drawer
from playground.scene._kit import box, cylinder, ring, sphere

PLATFORM = (214, 196, 150)
EDGE = (250, 250, 244)
VOID = (40, 42, 48)
PLATFORM_DEPTH = 0.6  # m
VOID_DEPTH = 4.0  # m below the platform top
EDGE_WIDTH = 0.12  # m
SINK_RATE = 2.0  # m of drop per m past the edge


class SumoDrawer(Drawer):
    arena = "sumo"
    chase = (4.5, 3.5, 2.0)
    tallest = 1.0

    def build(self, state: dict[str, Any]) -> None:
        r = float(state["platform_radius"])
        br = float(state["ball_radius"])
        self.radius, self.ball_radius = r, br
        self.static("void", box(8 * r, 8 * r, 0.1, z0=-VOID_DEPTH - 0.1), [(0, 0, 0)], VOID,
                    flat_shading=True, cast_shadow=False)
        self.static("platform", cylinder(r, PLATFORM_DEPTH, z0=-PLATFORM_DEPTH, sections=72), [(0, 0, 0)],
                    PLATFORM, flat_shading=True)
        self.static("edge_ring", ring(r - EDGE_WIDTH, r, 0.01, z0=0.0, sections=72), [(0, 0, 0)], EDGE,
                    flat_shading=True, cast_shadow=False)
        self.balls = self.batch("balls", sphere(br, 3), per_instance_colors=True)
        self.halos = self.batch("ready_halos", ring(br * 0.9, br * 1.3, 0.01, z0=0.012, sections=32),
                                per_instance_colors=True, flat_shading=True, cast_shadow=False)

    def layout(self, state: dict[str, Any]):
        return (state["platform_radius"], state["ball_radius"])

    def extent(self) -> tuple[float, float]:
        e = self.radius + self.ball_radius
        return e, e

    def entity_radius(self, state: dict[str, Any]) -> float:
        return float(state["ball_radius"])

    def entity_xy(self, state: dict[str, Any], seat: int) -> tuple[float, float]:
        b = state["balls"][seat]
        return float(b["x"]), float(b["y"])

    def update(self, state: dict[str, Any]) -> None:
        balls = state["balls"]
        pos = np.empty((len(balls), 3), np.float32)
        halos, owners = [], []
        for seat, b in enumerate(balls):
            x, y = float(b["x"]), float(b["y"])
            past_edge = max(0.0, math.hypot(x, y) - self.radius)
            pos[seat] = (x, y, self.ball_radius - SINK_RATE * past_edge)
            if _ready(b) and past_edge == 0.0:
                halos.append((x, y, 0.0))
                owners.append(seat)
        self.balls.set(pos, colors=self.colors(range(len(balls))))
        self.halos.set(np.array(halos, np.float32).reshape(-1, 3), colors=self.colors(owners, 1.5))


def _ready(ball: dict[str, Any]) -> bool:
    """Whether the ball's shove (``dash`` in early versions of the arena) is off cooldown."""
    return float(ball.get("shove_ready", ball.get("dash_ready", 0.0))) > 0.5
