"""The opponents a tab can pick: the built-in bots plus every checkpoint file found.

Checkpoints are looked for in the shipped ``static/bots/`` folder and in the user's models
folder (``$XDG_DATA_HOME/arena-playground/models``, ``~/.local/share/...`` by default).
This module only lists files; building a policy from one is ``agents.specs.make_policy``'s
job, and a file it rejects is reported in the UI while the match carries on.
"""

from __future__ import annotations

import os
from pathlib import Path

from agents.specs import builtin_specs
from playground.store import HUMAN_PREFIX

STATIC_BOTS = Path(__file__).resolve().parent.parent / "static" / "bots"
CHECKPOINT_SUFFIXES = (".safetensors", ".pt", ".pth", ".ckpt", ".zip")


def models_dir() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "arena-playground" / "models"


def checkpoint_files(folders: list[Path] | None = None) -> list[Path]:
    """Checkpoint-looking files in the folders (shipped bots first), sorted by name."""
    folders = [STATIC_BOTS, models_dir()] if folders is None else folders
    out: list[Path] = []
    for folder in folders:
        try:
            files = sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in CHECKPOINT_SUFFIXES)
        except OSError:
            continue
        out.extend(files)
    return out


def opponent_specs(arena: str | None = None, folders: list[Path] | None = None) -> list[str]:
    """Dropdown entries: ``random``, ``heuristic:1..5``, then checkpoint paths.

    When ``arena`` is given, checkpoints whose file name names another arena (for example
    ``sumo_ppo.pt`` while playing tank) are left out; files naming no arena are kept.
    """
    from envs.registry import ARENAS

    specs = list(builtin_specs())
    for path in checkpoint_files(folders):
        if arena is not None:
            stem = path.stem.lower()
            others = [a for a in ARENAS if a != arena and a in stem]
            if others and arena not in stem:
                continue
        # a Stable-Baselines3 file (`train ... --lstm` writes one) plays through the sb3: loader
        specs.append(f"sb3:{path}" if path.suffix.lower() == ".zip" else str(path))
    return specs


def short_name(spec: str) -> str:
    """What the dropdown shows for a spec: checkpoint paths by their file name; a person
    opponent (the store's ``human:NAME``) as ``NAME (person)``."""
    if spec.startswith(HUMAN_PREFIX):
        return f"{spec[len(HUMAN_PREFIX):]} (person)"
    if os.sep in spec or spec.endswith(CHECKPOINT_SUFFIXES):
        return Path(spec).name
    return spec
