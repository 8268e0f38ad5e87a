"""Car soccer: a striped pitch with lines and goals, the ball, two cars, boost flames.

Looks: a green pitch (long axis y, corners cut at 45 degrees) with mown stripes,
white halfway line, centre circle and spot, penalty boxes and goal lines, inside
low grey walls. Each goal has white posts and crossbar and a translucent net
tinted with the colour of the seat that defends it (seat 0 at -y, seat 1 at +y;
the person's green, the rival's red), over a tinted goal floor. The ball is a big white sphere; each car is a
seat-coloured body with a cabin set back from the nose (dark; white on the person's car) and four dark wheels,
and an orange flame cone out of its tail while it boosts.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from playground.scene._base import Drawer
from playground.scene._kit import (
    DARK,
    GROUND_MARGIN,
    LINE_WHITE,
    box,
    cone_x,
    cylinder,
    fan,
    quat_z,
    rect_outline_segments,
    ring,
    segment_blocks,
    sphere,
    unit_box,
)

GRASS = (72, 150, 74)
STRIPE = (84, 164, 84)
GROUND = (58, 64, 70)
WALL = (150, 160, 176)
BALL = (242, 242, 236)
CABIN = (38, 46, 58)
OWN_CABIN = (245, 245, 240)  # the person's car's cabin
FLAME = (255, 152, 36)
WALL_THICKNESS = 0.25  # m (the pymunk wall segments have radius 0.1)
WALL_HEIGHT = 1.0  # m
GOAL_HEIGHT = 2.4  # m, crossbar height
POST_RADIUS = 0.15  # m
LINE = 0.12  # m, width of the painted lines
CENTRE_CIRCLE = 3.0  # m radius
PENALTY_MARGIN = 2.5  # m, penalty box reaches this far beyond each post
PENALTY_DEPTH = 5.0  # m into the pitch
STRIPES = 10  # mown bands between the corner cuts
CAR_BODY_HEIGHT = 0.5  # m
CAR_CLEARANCE = 0.18  # m under the body
WHEEL_RADIUS = 0.3  # m


def pitch_outline(w: float, h: float, c: float, g: float, d: float) -> list[tuple[float, float]]:
    """The closed wall polyline, goal nets included (the same shape envs.soccer builds)."""
    return [
        (g, -h), (w - c, -h), (w, -h + c), (w, h - c), (w - c, h), (g, h),
        (g, h + d), (-g, h + d), (-g, h),
        (-w + c, h), (-w, h - c), (-w, -h + c), (-w + c, -h), (-g, -h),
        (-g, -h - d), (g, -h - d),
    ]


class SoccerDrawer(Drawer):
    arena = "soccer"
    chase = (8.0, 5.0, 6.0)
    tallest = GOAL_HEIGHT

    def build(self, state: dict[str, Any]) -> None:
        w = float(state["pitch_half_width"])
        h = float(state["pitch_half_length"])
        c = float(state["corner_cut"])
        g = float(state["goal_half_width"])
        d = float(state["goal_depth"])
        self.half = (w, h + d)
        outline = state.get("outline")
        outline = pitch_outline(w, h, c, g, d) if outline is None else [tuple(map(float, p)) for p in outline]

        self.static("ground", box(2 * (w + GROUND_MARGIN), 2 * (h + d + GROUND_MARGIN), 0.05, z0=-0.07), [(0, 0, 0)], GROUND,
                    flat_shading=True, cast_shadow=False)
        self.static("pitch", fan(outline, z=0.0), [(0, 0, 0)], GRASS, flat_shading=True, cast_shadow=False)
        band = 2 * (h - c) / STRIPES
        ys = [-(h - c) + band * (i + 0.5) for i in range(0, STRIPES, 2)]
        self.static("stripes", unit_box(), [(0, y, 0.001) for y in ys], STRIPE,
                    scales=np.array([(2 * w, band, 0.002)] * len(ys), np.float32),
                    flat_shading=True, cast_shadow=False)

        # painted lines: halfway, goal lines, penalty boxes (as flat blocks), circle and spot
        lines = [((-w, 0.0), (w, 0.0))]
        for sign in (-1.0, 1.0):
            lines.append(((-g, sign * h), (g, sign * h)))
            px = g + PENALTY_MARGIN
            box_y = sign * (h - PENALTY_DEPTH / 2)
            lines += rect_outline_segments(0.0, box_y, px, PENALTY_DEPTH / 2)
        pos, wxyz, scales = segment_blocks(lines, LINE, 0.003, z0=0.002, extend=LINE / 2)
        self.static("lines", unit_box(), pos, LINE_WHITE, wxyzs=wxyz, scales=scales,
                    flat_shading=True, cast_shadow=False)
        self.static("centre_circle", ring(CENTRE_CIRCLE - LINE / 2, CENTRE_CIRCLE + LINE / 2, 0.003, z0=0.002),
                    [(0, 0, 0)], LINE_WHITE, flat_shading=True, cast_shadow=False)
        self.static("centre_spot", cylinder(0.25, 0.003, z0=0.002, sections=16), [(0, 0, 0)], LINE_WHITE,
                    flat_shading=True, cast_shadow=False)

        # walls, with the three sides of each goal recess drawn as its net instead
        segs = list(zip(outline, outline[1:] + outline[:1]))
        walls = [s for s in segs if max(abs(s[0][1]), abs(s[1][1])) <= h + 1e-6]
        nets = [s for s in segs if max(abs(s[0][1]), abs(s[1][1])) > h + 1e-6]
        pos, wxyz, scales = segment_blocks(walls, WALL_THICKNESS, WALL_HEIGHT, extend=WALL_THICKNESS / 2)
        self.static("walls", unit_box(), pos, WALL, wxyzs=wxyz, scales=scales, flat_shading=True)
        pos, wxyz, scales = segment_blocks(nets, 0.06, GOAL_HEIGHT, extend=0.03)
        self._defender = [0 if s[0][1] + s[1][1] < 0 else 1 for s in nets]  # seat 0 defends -y
        self.static("nets", unit_box(), pos, wxyzs=wxyz, scales=scales, colors=self._goal_colors("nets"),
                    opacity=0.45, flat_shading=True, side="double", cast_shadow=False)
        ends = (-1.0, 1.0)
        self.static("net_roofs", unit_box(), [(0, s * (h + d / 2), GOAL_HEIGHT) for s in ends],
                    scales=np.array([(2 * g, d, 0.04)] * 2, np.float32), colors=self._goal_colors("net_roofs"),
                    opacity=0.35, flat_shading=True, side="double", cast_shadow=False)
        self.static("goal_floors", unit_box(), [(0, s * (h + d / 2), 0.001) for s in ends],
                    scales=np.array([(2 * g, d, 0.002)] * 2, np.float32), colors=self._goal_colors("goal_floors"),
                    flat_shading=True, cast_shadow=False)
        self.static("posts", cylinder(POST_RADIUS, GOAL_HEIGHT, sections=12),
                    [(x, s * h, 0) for s in ends for x in (-g, g)], LINE_WHITE, flat_shading=True)
        self.static("crossbars", box(2 * g, 2 * POST_RADIUS, 2 * POST_RADIUS),
                    [(0, s * h, GOAL_HEIGHT) for s in ends], LINE_WHITE, flat_shading=True)

        # dynamic: ball, cars (body, cabin, wheels), boost flames
        self.ball_radius = float(state["ball"]["radius"])
        self.ball = self.batch("ball", sphere(self.ball_radius, 3), BALL)
        length, width = float(state["car_length"]), float(state["car_width"])
        self.car_length = length
        self.bodies = self.batch("car_bodies", box(length, width, CAR_BODY_HEIGHT, z0=CAR_CLEARANCE),
                                 per_instance_colors=True, flat_shading=True)
        cabin_z = CAR_CLEARANCE + CAR_BODY_HEIGHT
        self.cabins = self.batch("car_cabins", box(0.5 * length, 0.85 * width, 0.32, z0=cabin_z - 0.01).moved(
            dx=-0.12 * length), CABIN, per_instance_colors=True, flat_shading=True)
        wheel = cylinder(WHEEL_RADIUS, 0.22, z0=-0.11, sections=12)
        wheel = type(wheel)(wheel.vertices[:, [0, 2, 1]], wheel.faces[:, ::-1])  # axle along y
        wheels = None
        for sx in (-0.32 * length, 0.32 * length):
            for sy in (-width / 2, width / 2):
                one = wheel.moved(dx=sx, dy=sy, dz=WHEEL_RADIUS)
                wheels = one if wheels is None else wheels + one
        self.wheels = self.batch("car_wheels", wheels, DARK, flat_shading=True)
        self.flames = self.batch("boost_flames", cone_x(0.3, 1.3).moved(dx=-length / 2, dz=cabin_z - 0.2),
                                 FLAME, cast_shadow=False, flat_shading=True)

    def _goal_colors(self, key: str) -> np.ndarray:
        """The goal batches' colours, each part tinted for the seat that defends it."""
        return {"nets": lambda: self.colors(self._defender, 1.4), "net_roofs": lambda: self.colors([0, 1], 1.4),
                "goal_floors": lambda: self.colors([0, 1], 0.6)}[key]()

    def recolor_static(self) -> None:
        for key in ("nets", "net_roofs", "goal_floors"):
            self.batches[key].recolor(self._goal_colors(key))

    def layout(self, state: dict[str, Any]):
        return (
            state["pitch_half_width"], state["pitch_half_length"], state["corner_cut"],
            state["goal_half_width"], state["goal_depth"], state["car_length"], state["car_width"],
            state["ball"]["radius"],
        )

    def extent(self) -> tuple[float, float]:
        return self.half[0] + WALL_THICKNESS, self.half[1] + WALL_THICKNESS

    def entity_radius(self, state: dict[str, Any]) -> float:
        return 0.5 * float(state["car_length"])  # (it turns: its nose reaches this far whichever way it points)

    def entity_xy(self, state: dict[str, Any], seat: int) -> tuple[float, float]:
        car = state["cars"][seat]
        return float(car["x"]), float(car["y"])

    def entity_heading(self, state: dict[str, Any], seat: int) -> float | None:
        return float(state["cars"][seat]["angle"])

    def update(self, state: dict[str, Any]) -> None:
        b = state["ball"]
        self.ball.set(np.array([[b["x"], b["y"], self.ball_radius]], np.float32))
        cars = state["cars"]
        pos = np.zeros((len(cars), 3), np.float32)
        pos[:, 0] = [car["x"] for car in cars]
        pos[:, 1] = [car["y"] for car in cars]
        wxyz = quat_z([car["angle"] for car in cars])
        self.bodies.set(pos, wxyz, colors=self.colors(range(len(cars))))
        # the person's car (green, on a green pitch) gets a white cabin: it stands out as the red one does
        self.cabins.set(pos, wxyz, colors=np.array([OWN_CABIN if seat == self.own_seat else CABIN
                                                    for seat in range(len(cars))], np.uint8))
        self.wheels.set(pos, wxyz)
        boosting = np.array([bool(car["boosting"]) for car in cars], bool)
        self.flames.set(pos[boosting], wxyz[boosting])

