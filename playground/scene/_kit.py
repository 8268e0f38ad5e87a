"""Building blocks of the arena drawers: meshes, colours, rotations and ``Batch``.

A ``Batch`` is one ``add_batched_meshes_simple`` node holding every instance of one
entity type (all bullets, both hulls, every wall). Per tick a drawer hands it
arrays of positions, and orientations / scales / colours where they vary; the batch
sets them together so the instance arrays always agree in length, and hides the
node when there are no instances (the client then keeps drawing nothing, and no
empty buffers are ever sent).
"""

from __future__ import annotations

import functools

import math
from typing import Sequence

import numpy as np
import trimesh
import viser

# ---------------------------------------------------------------------- colours
from envs.drawing import SEAT_COLORS  # green, red: Drawer.colors gives the person's seat the first (flat pictures: seat 0)
NEUTRAL = (236, 236, 230)
DARK = (52, 56, 62)
# m of floor beyond the arena on each side: a top view that moves the arena aside for the HUD
# (or a wide window) still looks down on floor, not on the dark background
GROUND_MARGIN = 40.0
LINE_WHITE = (245, 245, 240)

Color = tuple[int, int, int]


def _srgb_to_linear_table() -> np.ndarray:
    c = np.arange(256) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(lin * 255.0).astype(np.uint8)


#: viser's client reads batched colours as linear RGB (three.js working colour space);
#: the palette here is sRGB, as people pick colours. Batch converts through this table.
SRGB_TO_LINEAR = _srgb_to_linear_table()


def shade(color: Sequence[int], factor: float) -> Color:
    """Darker (factor < 1) or lighter towards white (factor > 1) version of a colour."""
    if factor <= 1.0:
        return tuple(int(round(c * factor)) for c in color)  # type: ignore[return-value]
    t = min(factor - 1.0, 1.0)
    return tuple(int(round(c + (255 - c) * t)) for c in color)  # type: ignore[return-value]


@functools.lru_cache(maxsize=32)
def _seat_table(factor: float) -> np.ndarray:
    """The two seat colours at one shade; made once per shade (the drawers ask every tick)."""
    table = np.array([shade(SEAT_COLORS[0], factor), shade(SEAT_COLORS[1], factor)], np.uint8)
    table.flags.writeable = False  # (shared between calls)
    return table


def seat_colors(seats: np.ndarray, factor: float = 1.0) -> np.ndarray:
    """(N, 3) uint8 colours for an array of seat numbers (0 or 1)."""
    return _seat_table(float(factor))[np.asarray(seats, dtype=np.int64).clip(0, 1)]


# ---------------------------------------------------------------------- rotations
def quat_z(angles) -> np.ndarray:
    """(N, 4) wxyz quaternions of rotations by ``angles`` (radians) about +z."""
    a = np.asarray(angles, dtype=np.float64).reshape(-1) * 0.5
    out = np.zeros((a.shape[0], 4), np.float32)
    out[:, 0] = np.cos(a)
    out[:, 3] = np.sin(a)
    return out


_IDENTITY_CACHE: dict[int, np.ndarray] = {}


def identity_quats(n: int) -> np.ndarray:
    """(n, 4) identity quaternions, cached per count (callers must not mutate them)."""
    q = _IDENTITY_CACHE.get(n)
    if q is None:
        q = np.zeros((n, 4), np.float32)
        q[:, 0] = 1.0
        q.setflags(write=False)
        if n <= 4096:
            _IDENTITY_CACHE[n] = q
    return q


# ---------------------------------------------------------------------- meshes
class Mesh:
    """Vertices (V, 3) float32 and faces (F, 3) uint32 of one instance shape."""

    __slots__ = ("vertices", "faces")

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.asarray(vertices, np.float32)
        self.faces = np.asarray(faces, np.uint32)

    @classmethod
    def of(cls, mesh: trimesh.Trimesh) -> "Mesh":
        return cls(mesh.vertices, mesh.faces)

    def moved(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> "Mesh":
        return Mesh(self.vertices + np.array([dx, dy, dz], np.float32), self.faces)

    def __add__(self, other: "Mesh") -> "Mesh":
        n = self.vertices.shape[0]
        return Mesh(np.vstack([self.vertices, other.vertices]), np.vstack([self.faces, other.faces + n]))


def box(sx: float, sy: float, sz: float, *, z0: float | None = None) -> Mesh:
    """A box of the given size centred on the origin (or with its bottom at ``z0``)."""
    m = Mesh.of(trimesh.creation.box(extents=(sx, sy, sz)))
    return m if z0 is None else m.moved(dz=z0 + sz / 2.0)


def unit_box() -> Mesh:
    """A 1 m cube with its bottom face at z = 0: scale it per instance to any block."""
    return box(1.0, 1.0, 1.0, z0=0.0)


def cylinder(radius: float, height: float, *, z0: float = 0.0, sections: int = 24) -> Mesh:
    """An upright cylinder (axis +z) whose bottom is at ``z0``."""
    m = Mesh.of(trimesh.creation.cylinder(radius=radius, height=height, sections=sections))
    return m.moved(dz=z0 + height / 2.0)


def sphere(radius: float, subdivisions: int = 2) -> Mesh:
    return Mesh.of(trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius))


def ring(r_inner: float, r_outer: float, height: float, *, z0: float = 0.0, sections: int = 64) -> Mesh:
    """A flat annulus (axis +z) whose bottom is at ``z0``."""
    m = Mesh.of(trimesh.creation.annulus(r_min=r_inner, r_max=r_outer, height=height, sections=sections))
    return m.moved(dz=z0 + height / 2.0)


def cone_x(radius: float, length: float, *, backwards: bool = True, sections: int = 12) -> Mesh:
    """A cone lying along x with its base at the origin; the tip at -length when ``backwards``."""
    m = trimesh.creation.cone(radius=radius, height=length, sections=sections)  # base z=0, tip +z
    angle = -math.pi / 2 if backwards else math.pi / 2
    m.apply_transform(trimesh.transformations.rotation_matrix(angle, (0, 1, 0)))
    return Mesh.of(m)


def fan(outline: Sequence[tuple[float, float]], z: float = 0.0) -> Mesh:
    """An upward-facing flat polygon triangulated as a fan from the origin.

    Right for outlines that are star-shaped about the origin (the pitch with its
    goal mouths is).
    """
    pts = np.asarray(outline, np.float32)
    n = pts.shape[0]
    verts = np.zeros((n + 1, 3), np.float32)
    verts[1:, :2] = pts
    verts[:, 2] = z
    faces = [(0, 1 + i, 1 + (i + 1) % n) for i in range(n)]
    faces = np.asarray(faces, np.uint32)
    # keep the faces counter-clockwise seen from above whichever way the outline runs
    signed_area = float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    if signed_area < 0:
        faces = faces[:, ::-1].copy()
    return Mesh(verts, faces)


def segment_blocks(
    segments: Sequence[tuple[tuple[float, float], tuple[float, float]]],
    thickness: float,
    height: float,
    z0: float = 0.0,
    extend: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, orientations and (N, 3) scales of unit-box instances covering 2D segments.

    ``extend`` lengthens each block at both ends (closing gaps at corners).
    """
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    (ax, ay, bx, by) = seg.T
    length = np.hypot(bx - ax, by - ay) + 2.0 * extend
    pos = np.stack([(ax + bx) / 2, (ay + by) / 2, np.full_like(ax, z0)], axis=1).astype(np.float32)
    wxyz = quat_z(np.arctan2(by - ay, bx - ax))
    scales = np.stack([length, np.full_like(ax, thickness), np.full_like(ax, height)], axis=1).astype(np.float32)
    return pos, wxyz, scales


def rect_outline_segments(cx: float, cy: float, hx: float, hy: float):
    """The four sides of an axis-aligned rectangle as segments."""
    a, b, c, d = (cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)
    return [(a, b), (b, c), (c, d), (d, a)]


# ---------------------------------------------------------------------- the batch
class Batch:
    """One batched-mesh node for every instance of one entity type.

    Colours are given in sRGB (0-255) and sent as the linear values viser expects.

    ``per_instance_colors`` / ``scaled``: whether each ``set`` call carries (N, 3)
    colours / scales. Without them the batch has one colour and unit scale, and a
    change of instance count needs only positions and orientations.
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        name: str,
        mesh: Mesh,
        color: Color = NEUTRAL,
        *,
        per_instance_colors: bool = False,
        scaled: bool = False,
        opacity: float | None = None,
        flat_shading: bool = False,
        cast_shadow: bool = True,
        receive_shadow: bool = True,
        side: str = "front",
    ):
        self.name = name
        self.per_instance_colors = per_instance_colors
        self.scaled = scaled
        self.count = 0
        parked = np.array([[0.0, 0.0, -1000.0]], np.float32)
        self.handle = scene.add_batched_meshes_simple(
            name,
            mesh.vertices,
            mesh.faces,
            batched_wxyzs=identity_quats(1),
            batched_positions=parked,
            batched_scales=np.ones((1, 3), np.float32) if scaled else None,
            batched_colors=SRGB_TO_LINEAR[np.array([color] if per_instance_colors else color, np.uint8)],
            opacity=opacity,
            flat_shading=flat_shading,
            cast_shadow=cast_shadow,
            receive_shadow=receive_shadow,
            side=side,  # type: ignore[arg-type]
            lod="off",  # tiny meshes: level-of-detail buys nothing and costs client work
            visible=False,
        )

    def set(
        self,
        positions: np.ndarray,
        wxyzs: np.ndarray | None = None,
        scales: np.ndarray | None = None,
        colors: np.ndarray | None = None,
    ) -> None:
        """Show exactly these instances (positions (N, 3); wxyzs (N, 4) or identity)."""
        positions = np.asarray(positions, np.float32).reshape(-1, 3)
        n = positions.shape[0]
        h = self.handle
        if n == 0:
            if self.count:
                h.visible = False
                self.count = 0
            return
        if wxyzs is None:
            wxyzs = identity_quats(n)
        elif wxyzs.shape != (n, 4):
            raise ValueError(f"{self.name}: {n} positions but wxyzs of shape {wxyzs.shape}")
        if self.scaled:
            if scales is None or scales.shape[0] != n:
                raise ValueError(f"{self.name}: a scaled batch needs {n} scales per set()")
            h.batched_scales = scales
        if self.per_instance_colors:
            if colors is None or colors.shape != (n, 3):
                raise ValueError(f"{self.name}: needs (N, 3) colours per set(), N = {n}")
            h.batched_colors = SRGB_TO_LINEAR[np.asarray(colors, np.uint8)]
        h.batched_positions = positions
        h.batched_wxyzs = wxyzs
        if not self.count:
            h.visible = True
        self.count = n

    def recolor(self, colors: np.ndarray) -> None:
        """New (N, 3) colours for the instances shown, which stay where they are."""
        if not self.per_instance_colors or np.shape(colors) != (self.count, 3):
            raise ValueError(f"{self.name}: recolor needs (N, 3) colours of a per-instance batch, N = {self.count}")
        self.handle.batched_colors = SRGB_TO_LINEAR[np.asarray(colors, np.uint8)]
