import importlib.util

import pytest

from envs.registry import ARENAS


def available_arenas() -> list[str]:
    """Arenas whose module exists in this checkout (all four once they have landed)."""
    out = []
    for name, target in ARENAS.items():
        if importlib.util.find_spec(target.split(":")[0]) is not None:
            out.append(name)
    return out


@pytest.fixture(params=available_arenas())
def arena_name(request) -> str:
    return request.param
