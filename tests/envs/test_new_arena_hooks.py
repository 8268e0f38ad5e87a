"""A newly registered arena that has none of the per-arena hooks yet: each command that needs one
says which file and table it goes in (README: Adding an arena), and the rest still works."""

from __future__ import annotations


import pytest

from envs import registry
from envs.tank import TankArena


class NewGameArena(TankArena):
    """A new arena under development: the tank's rules under a name of its own, no hooks yet."""

    name = "newgame"  # (no family declared: its own, so no family-keyed table knows it)


@pytest.fixture
def new_arena(monkeypatch):
    monkeypatch.setitem(registry.ARENAS, "newgame", f"{__name__}:NewGameArena")
    return "newgame"


def test_the_gym_id_is_derived_from_the_name():
    assert registry.gym_id("soccer-sudden-death") == "playground/SoccerSuddenDeath-v0"
    assert registry.gym_id("newgame") == "playground/Newgame-v0"


def test_a_new_arena_without_hooks_gets_errors_that_say_where_each_goes(new_arena):
    from agents.rewards import parse_reward
    from agents.specs import PolicySpecError, make_policy
    from envs.drawing import draw
    from playground.scene import ArenaScene

    with pytest.raises(PolicySpecError, match=r"no scripted bot: .*HEURISTICS in agents/specs.py"):
        make_policy("heuristic:3", new_arena)
    with pytest.raises(ValueError, match=r"TERMS and REWARD_SETS in agents/rewards.py"):
        parse_reward(new_arena, "default")
    arena = registry.make_arena(new_arena)
    arena.reset(0)
    with pytest.raises(ValueError, match=r"DRAWERS in envs/drawing.py"):
        draw(arena)
    with pytest.raises(ValueError, match=r"DRAWERS in playground/scene/__init__.py"):
        ArenaScene(None, new_arena)
    assert make_policy("random", new_arena).act(arena.observe(0)) is not None  # what needs no hook plays


def test_arenas_shows_a_new_arena_without_a_scripted_bot(new_arena, capsys):
    from playground.cli import main

    assert main(["arenas", new_arena]) == 0
    assert "features" in capsys.readouterr().out.lower()


def test_the_web_ui_names_an_arena_it_leaves_out_because_it_does_not_load(monkeypatch, capsys):
    from playground import app
    from playground.app import available_arenas

    monkeypatch.setattr(app, "_SAID_BROKEN", set())  # (what earlier tests had said)
    monkeypatch.setitem(registry.ARENAS, "broken", "envs.no_such_module:Nothing")
    assert "broken" not in available_arenas() and "tank" in available_arenas()
    assert capsys.readouterr().err.count("arena broken is left out of the list: it does not load") == 1  # said once
