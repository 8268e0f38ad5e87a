"""The opponents a tab can pick: the built-in bots plus every checkpoint file found.

Checkpoints are looked for in the shipped ``static/bots/`` folder and in the user's models
folder (``$XDG_DATA_HOME/arena-playground/models``, ``~/.local/share/...`` by default).
This module only lists files; building a policy from one is ``agents.specs.make_policy``'s
job, and a file it rejects is reported in the UI while the match carries on.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from agents.specs import SHIPPED_BOTS, SPEC_KINDS, builtin_specs, eps_parts, file_name, locate_file, models_dir
from agents.user_bot import KIND as USER_BOT_KIND
from playground.store import HUMAN_PREFIX

# what the loaders play: safetensors checkpoints and Stable-Baselines3 zips (read without
# unpickling); torch's .pt / .pth / .ckpt pickles can run code when loaded, so they are not listed
CHECKPOINT_SUFFIXES = (".safetensors", ".zip")
MARKOV_SUFFIX = ".markov.json"  # `train ... distill`'s ensemble beside its net: JSON tables, no code


def checkpoint_files(folders: list[Path] | None = None) -> list[Path]:
    """Checkpoint-looking files in the folders (shipped bots first), sorted by name."""
    folders = [SHIPPED_BOTS, models_dir()] if folders is None else folders
    out: list[Path] = []
    for folder in folders:
        try:
            files = sorted(p for p in folder.rglob("*") if p.is_file() and _listed(p))
        except OSError:
            continue
        out.extend(files)
    return out


def _is_markov(path: Path | str) -> bool:
    return str(path).lower().endswith(MARKOV_SUFFIX)


def _listed(path: Path) -> bool:
    return path.suffix.lower() in CHECKPOINT_SUFFIXES or _is_markov(path)


def _trained_on(path: Path, arenas) -> str | None:
    """The arena a checkpoint was trained on, as far as can be told cheaply (None: unknown)."""
    if _is_markov(path):
        try:  # its arena is among the first keys it writes: the head will do, not the tables
            with open(path, "rb") as f:
                head = f.read(4096).decode("utf-8", "replace")
        except OSError:
            return None
        found = re.search(r'"arena"\s*:\s*"([^"]+)"', head)
        return found.group(1) if found else None
    if path.suffix.lower() == ".safetensors":
        from agents.checkpoint import read_metadata

        try:
            return read_metadata(path)["arena"]  # the JSON header only, not the tensors
        except Exception:  # noqa: BLE001 - whatever is wrong with it, it stays listed and says so when picked
            return None
    stem = path.stem.lower()
    named = [a for a in arenas if a in stem]
    # a variant's name holds its family's (tank-stationary_ppo.zip names tank too): the longest, if it holds the rest
    longest = max(named, key=len, default=None)
    return longest if named and all(a in longest for a in named) else None


def opponent_specs(arena: str | None = None, folders: list[Path] | None = None, extra: tuple[str, ...] = ()) -> list[str]:
    """Dropdown entries: ``random``, ``heuristic:1..5``, then checkpoint paths, then ``extra``
    (the bots ``serve --opponent`` named: a checkpoint kept elsewhere, a ``py:`` bot).

    When ``arena`` is given, checkpoints of another arena are left out: a safetensors file by
    the arena its metadata names, a zip by its file name (``sumo_lstm.zip`` while playing tank).
    A file whose metadata cannot be read stays, so picking it says what is wrong with it; so
    does a ``py:`` bot, whose arenas only running its code would tell.
    """
    from envs.registry import ARENAS

    specs = list(builtin_specs())
    for path in checkpoint_files(folders):
        if arena is not None and _trained_on(path, ARENAS) not in (None, arena):
            continue
        # a Stable-Baselines3 file (`train ... --lstm` writes one) plays through the sb3: loader;
        # a shipped bot as static/bots/NAME, the name its tallies have in every checkout
        name = file_name(path.resolve())
        kind = "sb3:" if path.suffix.lower() == ".zip" else "markov:" if _is_markov(path) else ""
        specs.append(kind + name)
    for spec in extra:
        path = listed_file(spec)
        if spec in specs or (arena is not None and path is not None and _trained_on(path, ARENAS) not in (None, arena)):
            continue
        specs.append(spec)
    return specs


def listed_file(spec: str) -> Path | None:
    """The file a checkpoint spec (``PATH.safetensors``, ``dqn:``/``sb3:``… PATH) names, else None."""
    kind, sep, rest = spec.partition(":")
    if kind == "eps" and sep:  # eps:EPS:SPEC plays SPEC's file
        return listed_file(eps_parts(rest)[1])
    path = rest if sep and kind in SPEC_KINDS and kind not in ("random", "heuristic", USER_BOT_KIND) else spec
    return Path(path) if path.endswith(CHECKPOINT_SUFFIXES) or _is_markov(path) else None


def _eps_of(spec: str) -> tuple[float, str] | None:
    """An ``eps:EPS:SPEC`` bot's (EPS, SPEC), else None."""
    kind, sep, rest = spec.partition(":")
    eps, inner = eps_parts(rest) if kind == "eps" and sep else (None, "")
    return None if eps is None else (eps, inner)


def short_name(spec: str) -> str:
    """What the dropdown shows for a spec: checkpoint paths by their file name; a person
    opponent (the store's ``human:NAME``) as ``NAME (person)``."""
    if spec.startswith(HUMAN_PREFIX):
        return f"{spec[len(HUMAN_PREFIX):]} (person)"
    if (eps := _eps_of(spec)) is not None:  # eps:0.05:/abs/run.safetensors -> run.safetensors at ε 0.05
        return f"{short_name(eps[1])} at ε {eps[0]:g}"
    if spec.startswith(USER_BOT_KIND + ":") and os.sep in spec:  # py:/abs/dir/mybot.py:Charger -> mybot.py:Charger
        return spec[spec.rindex(os.sep) + 1:]
    if os.sep in spec or spec.endswith(CHECKPOINT_SUFFIXES):
        return Path(spec).name
    return spec


TABLE_NAME_CHARS = 32  # a name longer than this, one unbreakable word, squeezed the side panel's tables


def clipped(label: str, limit: int = TABLE_NAME_CHARS) -> str:
    """``label`` cut in the middle to ``limit`` characters, for a narrow table or HUD line:
    its start and its end (the run's number, the file type) are what tell two bots apart."""
    if len(label) <= limit:
        return label
    if limit < 3:
        return label[:limit]
    # a menu label, "Tank DQN (tank_dqn.safetensors)", perhaps played at an ε ("... at ε 0.05", kept whole)
    named = re.fullmatch(r"(.+) \((.+)\)( at ε [\d.]+)?", label)
    if named and limit >= 16 + len(named.group(3) or ""):  # each part clipped on its own, so the brackets stay paired
        name, inner, eps = named.group(1), named.group(2), named.group(3) or ""
        room = limit - 3 - len(eps)
        if len(name) + len(inner) > room and "." in inner:  # a file's type tells no two bots apart: drop it first
            inner = inner.rsplit(".", 1)[0]
        inner_room = min(len(inner), max(room - len(name), 11))
        return f"{clipped(name, room - inner_room)} ({clipped(inner, inner_room)}){eps}"
    tail = (limit - 1) // 2
    return label[:limit - 1 - tail] + "…" + label[-tail:]


def menu_label(spec: str) -> str:
    """The Opponent list's entry: a checkpoint with a friendly name in its metadata (``train
    --name``, the shipped bots') as ``Tank DQN (tank_dqn.safetensors)``, the file name kept so
    two runs of one recipe stay apart; anything else by its ``short_name``."""
    if (eps := _eps_of(spec)) is not None:
        return f"{menu_label(eps[1])} at ε {eps[0]:g}"
    label = short_name(spec)
    path = listed_file(spec)
    if path is None or path.suffix.lower() != ".safetensors":
        return label
    name = _friendly_name(locate_file(str(path)) or path)  # (static/bots/NAME is ours from any working folder)
    return f"{name} ({label})" if name and name != path.stem else label


def _friendly_name(path: Path) -> str | None:
    from agents.checkpoint import read_metadata

    try:
        name = read_metadata(path).get("name")  # the JSON header only, not the tensors
    except Exception:  # noqa: BLE001 - a file it cannot read is listed by its file name, and says why when picked
        return None
    return " ".join(str(name).split())[:60] if name else None  # (one line, short: it is a menu entry)


def folder_and_name(spec: str) -> str:
    """``short_name`` with the file's folder in front (``v2/bot.py``): two files of one name told apart."""
    name = short_name(spec)
    if os.sep not in spec:
        return name
    head = spec[: len(spec) - len(name)].rstrip(os.sep)  # everything before the short name
    folder = head.rsplit(os.sep, 1)[-1]
    return f"{folder}/{name}" if folder and ":" not in folder else name


def display_labels(specs, listed: dict[str, str] | None = None) -> dict[str, str]:
    """A label for each spec in a table (Tallies, the ladder): the Opponent list's own label
    where it lists the spec (``listed``: spec -> label), else its short name, with its folder
    in front where two specs would read alike (a models-folder ``tank_dqn.safetensors`` beside
    the shipped one)."""
    listed = listed or {}
    specs = list(dict.fromkeys(specs))
    out = {spec: listed[spec] for spec in specs if spec in listed}
    taken = set(listed.values())
    shorts = [short_name(s) for s in specs]
    for spec, label in zip(specs, shorts):
        if spec in out:
            continue
        if label in taken or shorts.count(label) > 1:
            label = folder_and_name(spec)
        while label in taken:
            label += "'"
        out[spec] = label
        taken.add(label)
    return out
