"""The arenas drawn in 3D in viser, from their ``render_state()`` dicts.

One ``ArenaScene`` per browser tab draws one arena into that tab's scene
(``client.scene``): static geometry (floor, walls, pitch lines, goals, cover,
platform) once, then one batched mesh per entity type (hulls, turrets, bullets,
balls, cars, flames, fighters, pickups, tracers) moved every tick. Arenas are 2D in
metres (x, y); they are drawn on the ground plane with z up.

Per-tick cost: ``update`` sets a handful of instance arrays, whatever the number
of bullets, so a tick costs well under 2 ms of server CPU per tab
(``tests/playground/bench_scene.py`` measures it).

Usage (a session's loop)::

    scene = ArenaScene(client.scene, "tank")
    scene.set_view(client, "top", seat=0)
    ...
    with server.atomic():
        scene.update(arena.render_state())

``update`` also enters the owning client's own ``atomic()`` block: a per-client
scene's messages go through that client's buffer, which ``server.atomic()`` alone
does not group.
"""

from __future__ import annotations

import contextlib
import math
import threading
from typing import Any, Callable, ContextManager

import numpy as np
import viser

from envs.registry import arena_class, make_arena
from playground.scene._base import Drawer
from playground.scene.shooter import ShooterDrawer
from playground.scene.soccer import SoccerDrawer
from playground.scene.sumo import SumoDrawer
from playground.scene.tank import TankDrawer

VIEWS = ("top", "chase")

# per arena family: a variant (tank-stationary) is drawn as the arena it varies
DRAWERS: dict[str, type[Drawer]] = {
    d.arena: d for d in (TankDrawer, SumoDrawer, SoccerDrawer, ShooterDrawer)
}

#: top view: how much room to leave around the arena, as a factor of its extent
TOP_MARGIN = 1.06
#: top view: the camera leans this far (radians) off vertical so "up" on screen is defined
TOP_TILT = 1e-3
#: chase view: share of the gap to the entity's heading the camera turns per call
CHASE_EASE = 0.2
#: the "you" label: this high (m) over the ground, this far (m) clear of the person's entity's edge, to
#: its right on their screen (up their screen it hid a tank's barrel aimed at the rival), or to its left
#: within this far (m) of the arena's right edge (where a narrow window's panel cut it off); moved once it
#: is this far (m) off
YOU_HEIGHT, YOU_GAP, YOU_ROOM, YOU_STEP = 1.2, 0.35, 2.5, 0.03


class ArenaScene:
    """One arena drawn in one viser scene under ``prefix``.

    ``scene`` is normally a tab's ``client.scene``; ``server.scene`` (shared by all
    tabs) works too. The static geometry is sized from a freshly reset arena's
    ``render_state()``; if a later state has a different layout (a new seeded
    cover layout, say) the static geometry is rebuilt on that ``update``.
    """

    def __init__(self, scene: viser.SceneApi, arena_name: str, prefix: str = "/arena"):
        try:
            drawer_cls = DRAWERS[arena_class(arena_name).family]
        except KeyError:
            raise ValueError(
                f"no scene drawer for arena {arena_name!r} (drawers exist for: {', '.join(DRAWERS)}): add a Drawer in "
                "playground/scene/ and list it in DRAWERS in playground/scene/__init__.py (README: Adding an arena)"
            ) from None
        self.arena_name = arena_name
        self.prefix = "/" + prefix.strip("/")
        self.scene = scene
        self._atomic = _atomic_of(scene)
        probe = make_arena(arena_name)
        probe.reset(seed=0)
        state = probe.render_state()
        self._removed = False
        self._lock = threading.Lock()  # a tab closing (remove) may race the game loop (update)
        self._state: dict[str, Any] | None = None
        self._heading: float | None = None  # eased entity heading of the chase view
        self._you = None  # the "you" label over the person's own entity (``mark``), made on first use
        self._you_at: tuple[float, float] | None = None
        with self._atomic():
            self._root = scene.add_frame(self.prefix, show_axes=False)
            self._drawer = drawer_cls(scene, self.prefix, state)
        self._layout = self._drawer.layout(state)

    # ------------------------------------------------------------------ per tick
    def update(self, state: dict[str, Any]) -> None:
        """Move the dynamic things to ``state`` (an ``arena.render_state()``).

        A no-op after ``remove()``; ``update`` and ``remove`` hold one lock, so a game
        loop racing a closing tab is harmless.
        """
        with self._lock:
            if self._removed:
                return
            with self._atomic():
                layout = self._drawer.layout(state)
                if layout != self._layout:
                    self._rebuild(state, layout)
                self._drawer.update(state)
            self._state = state

    def _rebuild(self, state: dict[str, Any], layout) -> None:
        for b in self._drawer.batches.values():
            b.handle.remove()
        self._drawer = type(self._drawer)(self.scene, self.prefix, state, own_seat=self._drawer.own_seat)
        self._layout = layout

    def paint(self, own_seat: int | None) -> None:
        """Draw ``own_seat``'s things (body, bullets, halos, the goal it defends) green and the
        other seat's red; None: seat 0 green, as when two bots play. A person's seat swaps
        between rounds and their colour stays: the one they steer is green in every round.
        A change (between rounds) sends the new colours only, no geometry: rebuilding the
        meshes held up a software-rendered page for seconds. Else it sends nothing."""
        own = 0 if own_seat is None else own_seat
        if own not in (0, 1):
            raise ValueError(f"own_seat must be 0, 1 or None, got {own_seat!r}")
        with self._lock:
            if self._removed or own == self._drawer.own_seat:
                return
            with self._atomic():
                self._drawer.repaint(own)
                if self._state is not None:
                    self._drawer.update(self._state)

    @property
    def own_seat(self) -> int:
        """The seat drawn green (``paint``)."""
        return self._drawer.own_seat

    def mark(self, seat: int | None) -> None:
        """Label ``seat``'s own entity "you" in the last state drawn (None hides the label: two
        bots play). Sends nothing while the entity stays within ``YOU_STEP``."""
        with self._lock:
            if self._removed or self._state is None:
                return
            if seat is None:
                if self._you is not None and self._you.visible:
                    with self._atomic():
                        self._you.visible = False
                return
            x, y = (float(v) for v in self._drawer.entity_xy(self._state, seat))
            right = 1.0 if seat == 0 else -1.0  # screen right, in world x: seat 1's view is turned
            side = -right if right * x > self._drawer.extent()[0] - YOU_ROOM else right
            # (on the left the label's box lands nearer its point: measured 10-13 px, so a second gap there)
            x += side * (self._drawer.entity_radius(self._state) + YOU_GAP * (1 if side == right else 2))
            anchor = "center-left" if side == right else "center-right"  # (it reads away from the entity)
            with self._atomic():
                if self._you is None:
                    self._you = self.scene.add_label(self.prefix + "/you", "you", position=(x, y, YOU_HEIGHT),
                                                     anchor=anchor, font_screen_scale=1.2)
                elif self._you_at is None or math.dist(self._you_at, (x, y)) > YOU_STEP:
                    self._you.position = (x, y, YOU_HEIGHT)
                else:
                    x, y = self._you_at
                if self._you.anchor != anchor:
                    self._you.anchor = anchor
                if not self._you.visible:
                    self._you.visible = True
            self._you_at = (x, y)

    @property
    def marked(self) -> tuple[float, float] | None:
        """Where the "you" label stands (x, y: beside its entity, ``YOU_GAP`` clear of it),
        None when hidden or not made: for tests and tools."""
        return self._you_at if self._you is not None and self._you.visible else None

    @property
    def batches(self):
        """The drawer's batches by key (``"bullets"``, ``"hulls"``, ...), for tests and tools."""
        return self._drawer.batches

    # ------------------------------------------------------------------ camera
    def set_view(
        self,
        client: viser.ClientHandle,
        view: str,
        follow: tuple[float, float] | None = None,
        heading: float | None = None,
        seat: int = 0,
        frame: dict[str, Any] | None = None,
    ) -> None:
        """Point ``client``'s camera.

        ``"top"``: straight above the arena centre, far enough up to fit the whole
        arena in the tab's window; seat 1 sees it rotated by 180 degrees so its own
        side is at the bottom of the screen, like seat 0. ``frame`` (what the page's
        pilot.js reports, see ``top_pose``) keeps the arena clear of the HUD, the touch
        pad and a phone's panel.

        ``"chase"``: behind and above ``follow``, looking along ``heading`` (radians,
        world frame) or, without one, towards the arena centre. Without ``follow`` it
        follows the seat's own entity in the last state drawn, and an entity that has
        a heading of its own (a soccer car) sets the heading, eased a little per call.
        Call it every tick to keep following.

        A client that has not reported its camera yet (it does so before
        ``on_client_connect`` fires) is left alone.
        """
        if view not in VIEWS:
            raise ValueError(f"unknown view {view!r}; choose one of: {', '.join(VIEWS)}")
        if seat not in (0, 1):
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        if self._removed:
            return
        camera = client.camera
        if camera._state.update_timestamp == 0.0:  # no camera message from the browser yet
            return
        position, look_at = (
            self.top_pose(camera.fov, camera.aspect, seat, frame)
            if view == "top"
            else self.chase_pose(follow, heading, seat)
        )
        with client.atomic():
            camera.up_direction = (0.0, 0.0, 1.0)
            camera.position = position  # moves look_at along with it ...
            camera.look_at = look_at  # ... so set look_at second

    def top_pose(self, fov: float, aspect: float, seat: int = 0,
                 frame: dict[str, Any] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Camera position and look-at point of the top view for a window of this fov/aspect.

        ``frame``: ``{"fit": [rect, ...], "avoid": [rect, ...]}``, rects ``[x0, y0, x1, y1]``
        as fractions of the canvas (y down). The arena goes in the whole canvas or in one
        of the ``fit`` rects, whichever shows it largest without any ``avoid`` rect (the
        HUD, the touch pad, a phone's panel) over it; the whole canvas wins ties.
        """
        ex, ey = self._drawer.extent()
        aspect = aspect if aspect > 0 else 16 / 9
        tan_half = math.tan(0.5 * (fov if 0.05 < fov < 3.0 else math.radians(75.0)))
        avoid = (frame or {}).get("avoid") or ()
        best = None
        for x0, y0, x1, y1 in [(0.0, 0.0, 1.0, 1.0), *((frame or {}).get("fit") or ())]:
            rw, rh = x1 - x0, y1 - y0
            if rw < 0.2 or rh < 0.2:
                continue
            # things of height z at the edge are nearer the lens: lift the camera by that much
            height = TOP_MARGIN * max(ey / rh, ex / (aspect * rw)) / tan_half + self._drawer.tallest
            hw, hh = 0.5 * ex / (height * tan_half * aspect), 0.5 * ey / (height * tan_half)  # arena half size, canvas fractions
            # as near the canvas centre as the rect allows: a small HUD moves the arena a little
            mx, my = min(max(0.5, x0 + hw), x1 - hw), min(max(0.5, y0 + hh), y1 - hh)
            if any(mx - hw < a[2] and a[0] < mx + hw and my - hh < a[3] and a[1] < my + hh for a in avoid):
                continue
            if best is None or height < best[0] * 0.97:  # a rect must show it clearly larger to win
                best = (height, 2.0 * mx - 1.0, 1.0 - 2.0 * my)  # where its centre goes, in device coordinates
        if best is None:  # nothing fits clear of everything: the whole canvas, as before
            best = (TOP_MARGIN * max(ey, ex / aspect) / tan_half + self._drawer.tallest, 0.0, 0.0)
        height, cx, cy = best
        toward_far_side = 1.0 if seat == 0 else -1.0  # screen "up" is +y for seat 0, -y for seat 1
        # a camera looking straight down moves the picture with it: shift so the arena
        # centre lands on the rect's centre (seat 1 sees the world turned by 180 degrees)
        shift = -toward_far_side * np.array([cx * height * tan_half * aspect, cy * height * tan_half, 0.0])
        look_at = shift
        position = shift + np.array([0.0, -toward_far_side * TOP_TILT * height, height])
        return position, look_at

    def chase_pose(
        self, follow: tuple[float, float] | None, heading: float | None, seat: int = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera position and look-at point of the chase view."""
        if follow is None:
            if self._state is not None:
                follow = self._drawer.entity_xy(self._state, seat)
                if heading is None:
                    heading = self._smoothed_heading(self._drawer.entity_heading(self._state, seat))
            else:  # nothing drawn yet: stand on the seat's own side of the arena
                ey = self._drawer.extent()[1]
                follow = (0.0, -0.6 * ey if seat == 0 else 0.6 * ey)
        fx, fy = float(follow[0]), float(follow[1])
        if heading is not None:  # a car steers by its heading: the camera rides behind it
            dx, dy = math.cos(heading), math.sin(heading)
        else:
            # keys move along the seat's own axes (W: towards the rival's side), so the camera
            # looks that way from behind, whatever the position: W is "away from me" on screen.
            # (Looking at the centre turned W sideways or backwards, and whipped round there.)
            dx, dy = (0.0, 1.0) if seat == 0 else (0.0, -1.0)
        back, height, ahead = self._drawer.chase
        position = np.array([fx - dx * back, fy - dy * back, height])
        look_at = np.array([fx + dx * ahead, fy + dy * ahead, 0.3])
        return position, look_at

    def _smoothed_heading(self, target: float | None) -> float | None:
        """The entity's own heading, eased so a spinning car does not whip the camera round."""
        if target is None:
            self._heading = None
            return None
        if self._heading is None:
            self._heading = target
        else:
            error = math.remainder(target - self._heading, math.tau)
            self._heading = math.remainder(self._heading + CHASE_EASE * error, math.tau)
        return self._heading

    # ------------------------------------------------------------------ teardown
    def remove(self) -> None:
        """Remove every node this scene added. Idempotent."""
        with self._lock:
            if self._removed:
                return
            self._removed = True
            with self._atomic():
                self._root.remove()


def _atomic_of(scene: viser.SceneApi) -> Callable[[], ContextManager[None]]:
    """The ``atomic()`` of whoever owns ``scene``: the client for ``client.scene``."""
    owner = getattr(scene, "_owner", None)
    atomic = getattr(owner, "atomic", None)
    return atomic if callable(atomic) else contextlib.nullcontext


__all__ = ["ArenaScene", "VIEWS", "DRAWERS"]
