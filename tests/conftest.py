import importlib.util
import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _own_data_folder(tmp_path_factory):
    """The tests' store, datasets and models folder are their own: a command run with its
    defaults (``train`` writes to the models folder) must not touch the user's."""
    saved = os.environ.get("XDG_DATA_HOME")
    os.environ["XDG_DATA_HOME"] = str(tmp_path_factory.mktemp("xdg_data"))
    yield
    if saved is None:
        os.environ.pop("XDG_DATA_HOME", None)
    else:
        os.environ["XDG_DATA_HOME"] = saved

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
