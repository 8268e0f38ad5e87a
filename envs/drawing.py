"""Top-down pictures of a match as RGB arrays, drawn with Pillow from ``Arena.render_state()``.

This is what ``render_mode="rgb_array"`` returns in the Gymnasium and PettingZoo faces (so
SB3's ``make_vec_env`` and Gymnasium's video wrappers work) and what ``playground match --gif``
writes. The web UI draws the same state in 3-D; this is the flat, dependency-free view for
scripts, notebooks and papers. World +y is up in the picture; seat 0 is green, seat 1 red.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from envs.arena import PHYSICS_DT, Arena

SEAT_COLORS = ((46, 164, 79), (218, 54, 51))  # seat 0 green, seat 1 red (the web UI's: green is the person's seat there)
SEAT_COLOR_NAMES = ("green", "red")  # how the HUD says which one is yours
FLOOR = (226, 226, 220)
WALL = (90, 90, 96)
INK = (30, 30, 34)
WHITE = (250, 250, 250)
CAPTION = (255, 255, 255)
NIGHT = (40, 44, 52)  # around the sumo disc
SAND = (214, 196, 160)
RING = (170, 60, 40)
GRASS = (86, 150, 86)
LINES = (120, 180, 120)
BOOST = (255, 200, 40)
COVER = (140, 140, 150)
MED = (240, 240, 240)
AMMO = (230, 190, 40)
# every colour a picture uses, so a film's one palette holds them all (the text's grey ramp joins from a picture)
PALETTE_COLORS = (*SEAT_COLORS, FLOOR, WALL, INK, WHITE, CAPTION, NIGHT, SAND, RING, GRASS, LINES, BOOST, COVER, MED, AMMO)
DEFAULT_SIZE = 400  # px along the picture's longer side


class Canvas:
    """A picture of the world box [x0, x1] x [y0, y1], ``size`` pixels along its longer side."""

    def __init__(self, x0: float, x1: float, y0: float, y1: float, size: int, background=FLOOR):
        if not (isinstance(size, (int, np.integer)) and 32 <= size <= 4096):
            raise ValueError(f"size must be a whole number of pixels from 32 to 4096, got {size!r}")
        self.x0, self.y1 = x0, y1
        self.scale = size / max(x1 - x0, y1 - y0)  # px per metre
        self.image = Image.new("RGB", (round((x1 - x0) * self.scale), round((y1 - y0) * self.scale)), background)
        self.draw = ImageDraw.Draw(self.image)

    def px(self, x: float, y: float) -> tuple[float, float]:
        return (x - self.x0) * self.scale, (self.y1 - y) * self.scale

    def circle(self, x: float, y: float, r: float, fill=None, outline=None, width: float = 0.0) -> None:
        cx, cy = self.px(x, y)
        rr = r * self.scale
        self.draw.ellipse((cx - rr, cy - rr, cx + rr, cy + rr), fill=fill, outline=outline,
                          width=max(1, round(width * self.scale)) if outline else 0)

    def polygon(self, points, fill=None, outline=None) -> None:
        self.draw.polygon([self.px(float(x), float(y)) for x, y in points], fill=fill, outline=outline)

    def rect(self, xmin: float, ymin: float, xmax: float, ymax: float, fill) -> None:
        self.polygon([(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)], fill=fill)

    def line(self, x0: float, y0: float, x1: float, y1: float, fill, width: float) -> None:
        self.draw.line([self.px(x0, y0), self.px(x1, y1)], fill=fill, width=max(1, round(width * self.scale)))

    def bar(self, x: float, y: float, half_width: float, fraction: float, color) -> None:
        """A small health bar centred at (x, y): ``fraction`` of it filled."""
        f = min(1.0, max(0.0, fraction))
        h = 0.12
        self.rect(x - half_width, y - h, x + half_width, y + h, fill=INK)
        if f > 0:
            self.rect(x - half_width, y - h, x - half_width + 2 * half_width * f, y + h, fill=color)

    def caption(self, text: str) -> None:
        """``text`` at the top left, on a light band so it reads over any background."""
        px = max(10, round(max(self.image.size) / 32))
        try:
            font = ImageFont.load_default(size=px)
        except TypeError:  # Pillow built without FreeType: the fixed bitmap font
            font = ImageFont.load_default()
        box = self.draw.textbbox((6, 4), text, font=font)
        self.draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=CAPTION)
        self.draw.text((6, 4), text, fill=INK, font=font)


def _rotated_box(x: float, y: float, half_l: float, half_w: float, angle: float) -> list[tuple[float, float]]:
    c, s = math.cos(angle), math.sin(angle)
    return [(x + c * u - s * v, y + s * u + c * v) for u, v in ((half_l, half_w), (-half_l, half_w),
                                                                (-half_l, -half_w), (half_l, -half_w))]


def _tank(st: dict, size: int) -> Canvas:
    h, t = st["arena_half"], st["tank_half"]
    cv = Canvas(-h - 0.4, h + 0.4, -h - 0.4, h + 0.4, size, background=WALL)
    cv.rect(-h, -h, h, h, fill=FLOOR)
    for b in st["bullets"]:
        cv.circle(float(b[0]), float(b[1]), st["bullet_radius"], fill=SEAT_COLORS[int(b[2])])
    for seat, tk in enumerate(st["tanks"]):
        x, y = tk["x"], tk["y"]
        cv.rect(x - t, y - t, x + t, y + t, fill=SEAT_COLORS[seat])
        tl = st["turret_length"]
        cv.line(x, y, x + tl * math.cos(tk["turret"]), y + tl * math.sin(tk["turret"]), fill=INK, width=0.2)
        cv.circle(x, y, 0.3, fill=INK)
        cv.bar(x, y + t + 0.35, t, tk["health"] / st["max_health"], SEAT_COLORS[seat])
    return cv


def _sumo(st: dict, size: int) -> Canvas:
    r, br = st["platform_radius"], st["ball_radius"]
    m = r + br + 0.5
    cv = Canvas(-m, m, -m, m, size, background=NIGHT)
    cv.circle(0.0, 0.0, r + br, fill=SAND)  # the disc; a centre past r is out
    cv.circle(0.0, 0.0, r, outline=RING, width=0.08)
    for seat, b in enumerate(st["balls"]):
        ready = b["shove_ready"] > 0.5
        cv.circle(b["x"], b["y"], br, fill=SEAT_COLORS[seat], outline=WHITE if ready else INK, width=0.08)
    return cv


def _soccer(st: dict, size: int) -> Canvas:
    w, h, d = st["pitch_half_width"], st["pitch_half_length"], st["goal_depth"]
    cv = Canvas(-w - 0.5, w + 0.5, -h - d - 0.5, h + d + 0.5, size, background=WALL)
    cv.polygon(st["outline"], fill=GRASS)
    g = st["goal_half_width"]
    # seat 0 attacks +y, so the goal at -y is seat 0's own
    cv.rect(-g, -h - d, g, -h, fill=SEAT_COLORS[0])
    cv.rect(-g, h, g, h + d, fill=SEAT_COLORS[1])
    cv.line(-w, 0.0, w, 0.0, fill=LINES, width=0.1)
    cv.circle(0.0, 0.0, 3.0, outline=LINES, width=0.1)
    hl, hw = st["car_length"] / 2, st["car_width"] / 2
    for seat, c in enumerate(st["cars"]):
        body = _rotated_box(c["x"], c["y"], hl, hw, c["angle"])
        cv.polygon(body, fill=SEAT_COLORS[seat], outline=INK)
        nose = body[0]  # (the front right corner)
        cv.circle(nose[0], nose[1], 0.18, fill=BOOST if c["boosting"] else INK)
    b = st["ball"]
    cv.circle(b["x"], b["y"], b["radius"], fill=WHITE, outline=INK, width=0.06)
    return cv


def _shooter(st: dict, size: int) -> Canvas:
    h = st["arena_half"]
    cv = Canvas(-h - 1.0, h + 1.0, -h - 1.0, h + 1.0, size, background=WALL)
    cv.rect(-h, -h, h, h, fill=FLOOR)
    for box in st["cover"]:
        cv.rect(*box, fill=COVER)
    for p in st["pickups"]:
        if p["available"] > 0.5:
            cv.circle(p["x"], p["y"], 0.35, fill=MED if p["kind"] == "med" else AMMO, outline=INK,
                      width=0.05)
    for x0, y0, x1, y1, seat, _hit in st["shots"]:
        cv.line(x0, y0, x1, y1, fill=SEAT_COLORS[int(seat)], width=0.08)
    r = st["fighter_radius"]
    for seat, f in enumerate(st["fighters"]):
        cv.circle(f["x"], f["y"], r, fill=SEAT_COLORS[seat], outline=INK, width=0.05)
        cv.line(f["x"], f["y"], f["x"] + 1.6 * r * math.cos(f["facing"]), f["y"] + 1.6 * r * math.sin(f["facing"]),
                fill=INK, width=0.15)
        cv.bar(f["x"], f["y"] + r + 0.35, r, f["health"] / st["max_health"], SEAT_COLORS[seat])
    return cv


# per arena family: a variant is drawn as the arena it varies
DRAWERS: dict[str, Callable[[dict, int], Canvas]] = {
    "tank": _tank, "sumo": _sumo, "soccer": _soccer, "shooter": _shooter,
}


def _number(v: float) -> str:
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.2f}"


def draw(arena: Arena, size: int = DEFAULT_SIZE) -> np.ndarray:
    """The arena's current state as an (H, W, 3) uint8 picture, ``size`` px along its longer side.

    The top-left caption gives the clock and the score (seat 0 first), and says when the
    match is in overtime (soccer's sudden death).
    """
    if arena.family not in DRAWERS:
        raise ValueError(f"no drawing for arena {arena.name!r} (arenas with one: {', '.join(sorted(DRAWERS))}): add a "
                         "drawing function to DRAWERS in envs/drawing.py (README: Adding an arena)")
    if arena.end_cause is None and arena.done:
        raise RuntimeError(f"{arena.name}: nothing to draw before the first reset(); call reset() first")
    cv = DRAWERS[arena.family](arena.render_state(), size)
    s0, s1 = arena.score()
    clock = arena.step_count * PHYSICS_DT
    overtime = " overtime" if arena.overtime_left is not None else ""
    text = f"{clock:.1f} s{overtime}   {arena.score_name} {_number(s0)} : {_number(s1)}"
    if arena.done:
        who = "draw" if arena.winner is None else f"seat {arena.winner} wins"
        text += f"   {who} ({arena.end_cause})"
    cv.caption(text)
    return np.asarray(cv.image, dtype=np.uint8)


class Filmstrip:
    """Pictures of a match every ``every`` physics steps, saved as an animated GIF.

    Pass it as ``play_game``'s ``observer``: it films the first match it sees, to its end
    (or to its last picture, when a bot's forfeit ends it), and ignores later ones. The
    default, every 4th step of 1/60 s, is 15 pictures a second, played back in real time.
    Pictures are kept as compressed palette images (a few KB each), not as RGB.
    """

    def __init__(self, size: int = 320, every: int = 4):
        if int(every) < 1:
            raise ValueError(f"every must be at least 1 physics step, got {every!r}")
        self.size, self.every = size, int(every)
        self.frames: list[bytes] = []  # zlib-compressed palette indices, one per picture
        self._palette: Image.Image | None = None
        self._shape: tuple[int, int] = (0, 0)
        self.finished = False  # the filmed match ended (or another began)

    def __call__(self, arena: Arena) -> None:
        if self.finished:
            return
        if self.frames and arena.step_count == 0:  # a new match: the filmed one ended by a forfeit
            self.finished = True
            return
        if arena.step_count % self.every == 0 or arena.done:
            self._keep(Image.fromarray(draw(arena, self.size)))
        self.finished = arena.done

    def _keep(self, picture: Image.Image) -> None:
        if self._palette is None:  # the film's palette: the first picture with every colour drawn
            swatch = Image.new("RGB", (len(PALETTE_COLORS), 1))
            swatch.putdata(list(PALETTE_COLORS))
            montage = Image.new("RGB", (picture.width, picture.height + 1))
            montage.paste(picture, (0, 0))
            montage.paste(swatch, (0, picture.height))
            self._palette = montage.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
            self._shape = picture.size
        indexed = picture.quantize(palette=self._palette, dither=Image.Dither.NONE)
        self.frames.append(zlib.compress(indexed.tobytes(), 1))

    def durations(self) -> list[int]:
        """Milliseconds per picture in the GIF's 10 ms steps, rounded so that they add up to
        real time (15 pictures a second: 70, 70, 60, ...); the last (the outcome) stays 2 s."""
        step_ms = 1000.0 * self.every * PHYSICS_DT
        ends = [10 * round(k * step_ms / 10) for k in range(len(self.frames))]
        return [b - a for a, b in zip(ends, ends[1:])] + [2000]

    def save(self, path) -> None:
        """Write the GIF."""
        if not self.frames:
            raise ValueError("no pictures to save: the filmstrip saw no match")
        images = []
        for data in self.frames:
            im = Image.frombytes("P", self._shape, zlib.decompress(data))
            im.putpalette(self._palette.getpalette())
            images.append(im)
        first, *rest = images
        first.save(path, save_all=True, append_images=rest, duration=self.durations(), loop=0, optimize=False)
