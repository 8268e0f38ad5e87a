"""The HUD's per-seat status line: each arena's numbers, readable."""

from __future__ import annotations

import pytest

from envs.registry import arena_class
from playground.app import _status_text


@pytest.mark.parametrize("arena,expect", [("tank", "❤ 3/3"), ("soccer", "⚽ 0"), ("sumo", "edge "), ("shooter", "❤ ")])
def test_every_arenas_status_reads_at_the_start(arena, expect):
    a = arena_class(arena)()
    a.reset(0)
    assert expect in _status_text(a.seat_status(0))


def test_sumo_edge_reads_in_tenths_and_a_ball_over_the_edge_is_out():
    assert _status_text({"edge_distance": 1.73238}) == "edge 1.7 m"
    assert _status_text({"edge_distance": -0.00427}) == "out"


def test_soccer_goals_show():
    assert _status_text({"boost": 0.5, "goals": 2.0}) == "⚽ 2 · boost 50%"
