"""The arenas by name: one place to look them up, with an error that lists them."""

from __future__ import annotations

import importlib

from envs.arena import Arena

# name -> "module:ClassName"; imported lazily so a broken arena cannot take the others down
ARENAS: dict[str, str] = {
    "tank": "envs.tank:TankArena",
    "sumo": "envs.sumo:SumoArena",
    "soccer": "envs.soccer:SoccerArena",
    "shooter": "envs.shooter:ShooterArena",
    # variants: the same module as the arena they vary (their family)
    "tank-stationary": "envs.tank:TankStationaryArena",
    "soccer-sudden-death": "envs.soccer:SoccerSuddenDeathArena",
}


class UnknownArenaError(KeyError):
    def __str__(self) -> str:
        return str(self.args[0])


def arena_class(name: str) -> type[Arena]:
    try:
        target = ARENAS[name]
    except KeyError:
        raise UnknownArenaError(
            f"unknown arena {name!r}; choose one of: {', '.join(ARENAS)}"
        ) from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)


def gym_id(name: str) -> str:
    """The Gymnasium id an arena registers as: ``soccer-sudden-death`` -> ``playground/SoccerSuddenDeath-v0``."""
    return "playground/" + "".join(part.capitalize() for part in name.split("-")) + "-v0"


def arena_family(name: str) -> str:
    """The arena ``name`` is a variant of (``tank`` for ``tank-stationary``), or ``name`` itself:
    the key of whatever is written once per kind of arena (scripted bots, reward sets)."""
    return arena_class(name).family


def make_arena(name: str, **kwargs) -> Arena:
    return arena_class(name)(**kwargs)
