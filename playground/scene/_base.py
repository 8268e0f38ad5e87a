"""What every arena drawer provides to ``ArenaScene``."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, Hashable

import viser

import numpy as np

from playground.scene._kit import Batch, Color, Mesh, NEUTRAL, seat_colors


class Drawer(ABC):
    """Draws one arena under a scene-tree prefix from its ``render_state()`` dicts.

    ``__init__`` builds the static geometry from a first state; ``update`` moves the
    dynamic batches. ``layout(state)`` names what the static geometry depends on:
    when it changes (a seeded cover layout, say) ``ArenaScene`` rebuilds the drawer.

    ``own_seat``: the seat drawn in the first seat colour (green), the person's own; the other
    seat gets the second (red). Seat 0 by default, as for two bots.
    """

    arena: ClassVar[str]
    #: chase camera: distance behind the followed entity, height, look-ahead distance (m)
    chase: ClassVar[tuple[float, float, float]] = (6.0, 4.5, 4.0)
    #: height (m) of the tallest thing near the arena's edge; the top view keeps it in frame
    tallest: ClassVar[float] = 1.5

    def __init__(self, scene: viser.SceneApi, prefix: str, state: dict[str, Any], own_seat: int = 0):
        self.scene = scene
        self.prefix = prefix
        self.own_seat = own_seat
        self.batches: dict[str, Batch] = {}
        self.build(state)

    # ------------------------------------------------------------------ helpers
    def colors(self, seats, factor: float = 1.0) -> np.ndarray:
        """(N, 3) colours of these seats' things: ``own_seat``'s in green, the other's in red."""
        return seat_colors(np.asarray(seats, dtype=np.int64) ^ self.own_seat, factor)

    def batch(self, key: str, mesh: Mesh, color: Color = NEUTRAL, **kw) -> Batch:
        b = Batch(self.scene, f"{self.prefix}/{key}", mesh, color, **kw)
        self.batches[key] = b
        return b

    def static(self, key: str, mesh: Mesh, positions, color: Color = NEUTRAL, *, wxyzs=None,
               scales=None, colors=None, **kw) -> Batch:
        """A batch set once: walls, lines, posts."""
        b = self.batch(key, mesh, color, scaled=scales is not None,
                       per_instance_colors=colors is not None, **kw)
        b.set(positions, wxyzs, scales, colors)
        return b

    def repaint(self, own_seat: int) -> None:
        """Draw ``own_seat`` green from now on: the static seat-coloured things at once, the
        moving ones from the next ``update``."""
        self.own_seat = own_seat
        self.recolor_static()

    # ------------------------------------------------------------------ what drawers provide
    def recolor_static(self) -> None:
        """Colour the static seat-coloured batches (soccer's goals) for ``own_seat``; most arenas have none."""

    @abstractmethod
    def build(self, state: dict[str, Any]) -> None:
        """Create every batch (static ones filled in) under ``self.prefix``."""

    @abstractmethod
    def update(self, state: dict[str, Any]) -> None:
        """Move the dynamic batches to ``state``."""

    @abstractmethod
    def layout(self, state: dict[str, Any]) -> Hashable:
        """The part of a state the static geometry was built from."""

    @abstractmethod
    def extent(self) -> tuple[float, float]:
        """Half extents (x, y) in metres of everything the top view must show."""

    @abstractmethod
    def entity_xy(self, state: dict[str, Any], seat: int) -> tuple[float, float]:
        """Where the seat's own entity (tank, ball, car, fighter) is."""

    def entity_radius(self, state: dict[str, Any]) -> float:
        """How far (m) an entity reaches from its centre, about: the "you" label keeps clear of it."""
        return 0.5

    def entity_heading(self, state: dict[str, Any], seat: int) -> float | None:
        """The way the seat's entity points, if a chase camera should follow it (cars do)."""
        return None
