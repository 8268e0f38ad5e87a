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


def test_a_filmstrip_keeps_the_first_game_only_even_when_a_forfeit_ends_it_and_plays_in_real_time():
    from agents.play import play_pair
    from envs.drawing import Filmstrip

    class Broken:  # its first decision has the wrong shape: the game is forfeited at step 0
        spec = "broken"

        def reset(self, seed=None):
            pass

        def act(self, obs):
            return np.zeros(9, np.float32)

    film = Filmstrip(size=64)
    first, second = play_pair("tank", Broken(), "random", 0, forfeit=True, observer=film)
    assert first.end_cause == second.end_cause == "forfeit"
    assert len(film.frames) == 1 and film.finished  # the reset's picture; the second game is not spliced on
    film = Filmstrip(size=64)
    from agents.play import play_game

    steps = play_game("tank", "heuristic:5", "random", 1, observer=film)[2]
    d = film.durations()
    assert d[-1] == 2000 and all(x % 10 == 0 for x in d)  # GIF delays are in 10 ms steps
    assert abs(sum(d[:-1]) - (len(d) - 1) * 4000 / 60) <= 10  # 15 pictures a second add up to real time
    assert len(film.frames) == steps // 4 + 1 + (steps % 4 != 0)


def test_the_caption_says_when_a_match_is_in_overtime(monkeypatch):
    from envs import drawing

    captions = []
    monkeypatch.setattr(drawing.Canvas, "caption", lambda self, text: captions.append(text))
    a = arena_class("soccer-sudden-death")(time_limit=0.5)
    a.reset(0)
    idle = a.controller.neutral()
    for _ in range(40):  # 30 steps of regular time, 10 of overtime (nobody scores standing still)
        a.step(idle, idle)
        if a.step_count in (20, 40):
            drawing.draw(a, 64)
    assert captions == ["0.3 s   goals 0 : 0", "0.7 s overtime   goals 0 : 0"]
