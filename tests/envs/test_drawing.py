"""The top-down pictures (``envs.drawing``): every arena draws, the picture follows the match."""

from __future__ import annotations

import numpy as np
import pytest

from agents.specs import make_policy
from envs.drawing import SEAT_COLORS, draw
from envs.registry import ARENAS, arena_class


def _played(name: str, steps: int):
    a = arena_class(name)()
    a.reset(3)
    p0, p1 = make_policy("heuristic:3", name), make_policy("heuristic:3", name)
    p0.reset(1)
    p1.reset(2)
    for _ in range(steps):
        if a.done:
            break
        a.step(p0.act(a.observe(0)), p1.act(a.observe(1)))
    return a


@pytest.mark.parametrize("name", ARENAS)
def test_every_arena_draws_both_seats_and_the_picture_changes_as_they_move(name):
    a = _played(name, 0)
    start = draw(a)
    assert start.dtype == np.uint8 and start.ndim == 3 and max(start.shape[:2]) == 400
    for color in SEAT_COLORS:  # both seats are on the picture
        assert (start == np.array(color, np.uint8)).all(axis=2).sum() > 50, (name, color)
    mover = make_policy("heuristic:3", name)
    mover.reset(0)
    for _ in range(90):
        a.step(mover.act(a.observe(0)), a.controller.neutral())
        if a.done:
            break
    assert not np.array_equal(start, draw(a))


def test_size_sets_the_longer_side_and_a_bad_size_or_an_unstarted_arena_is_refused():
    a = _played("soccer", 10)
    pic = draw(a, size=200)
    assert max(pic.shape[:2]) == 200 and pic.shape[0] > pic.shape[1]  # the pitch is taller than wide
    with pytest.raises(ValueError, match="size must be a whole number of pixels"):
        draw(a, size=5)
    with pytest.raises(RuntimeError, match="call reset"):
        draw(arena_class("tank")())
