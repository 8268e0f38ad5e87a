"""Policy spec strings, parsed in one place.

A spec names a policy everywhere (CLI, UI dropdown, store, config):

- ``random``           uniformly random rows of the arena's action table
- ``heuristic:L``      the arena's scripted bot at skill level L (1..5)
- ``heuristic:L:NAME=LO-HI,...``  the same bot with its per-episode style drawn from
  narrower ranges (sumo: ``push_alignment``, ``middle_radius``, ``reflex``)
- ``PATH.safetensors`` or ``dqn:PATH``   a trained checkpoint, acting greedily
- ``bc:PATH`` / ``distilled:PATH``       an imitation checkpoint, sampling its softmax
- ``markov:PATH.json[:norules|:nooverrides]``  a Markov ensemble + rules (seed 000_…), or an ablation
- ``rules``                              those rules alone, no ensemble (tank, shooter)
- ``sb3:PATH.zip``                       a Stable-Baselines3 PPO / DQN / RecurrentPPO file,
  acting greedily; read without unpickling (``agents.sb3_policy``)
- ``py:FILE.py[:NAME]`` / ``py:module:NAME``  a bot written in Python (``agents.user_bot``);
  this one runs the file's code, so the web UI offers it only when started with it
- ``eps:EPS:SPEC``                       SPEC with a random action a share EPS of its decisions
  (a DQN's test-time ε); its file, version and label are SPEC's

Other kinds (checkpoints, Stable-Baselines3 files, Markov ensembles) register a
factory in ``SPEC_KINDS`` under their prefix.

A bot has one name, its **canonical spec**, whatever spelling built it: tallies, the ladder
and the Opponent list know it by that. A file is named by its absolute path, except the
shipped bots, which are ``static/bots/NAME`` wherever the checkout lives; a shipped bot's
``static/bots/NAME`` (or bare ``NAME``) finds it from any working folder.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from pathlib import Path

from agents.heuristics.base import LEVELS, StyleError
from agents.policy import Policy, RandomPolicy
from envs.registry import arena_class, arena_family

# per arena family: a variant (tank-stationary) plays its family's scripted bot
HEURISTICS: dict[str, str] = {
    "tank": "agents.heuristics.tank:TankHeuristic",
    "sumo": "agents.heuristics.sumo:SumoHeuristic",
    "soccer": "agents.heuristics.soccer:SoccerHeuristic",
    "shooter": "agents.heuristics.shooter:ShooterHeuristic",
}


class PolicySpecError(ValueError):
    """A spec string that names no policy for this arena."""


def heuristic_target(arena: str) -> str:
    """``module:Class`` of the arena's scripted bot (its family's), or an error saying where one goes."""
    family = arena_family(arena)  # (an unknown arena: its own error, listing the arenas)
    try:
        return HEURISTICS[family]
    except KeyError:
        raise PolicySpecError(f"arena {arena!r} has no scripted bot: write a HeuristicPolicy in agents/heuristics/ and "
                              "add it to HEURISTICS in agents/specs.py (README: Adding an arena)") from None


def _load(target: str):
    module, name = target.split(":")
    return getattr(importlib.import_module(module), name)


def _random(arena: str, arg: str | None, spec: str) -> Policy:
    if arg:
        raise PolicySpecError(f"'random' takes no argument, got {spec!r}; for a scripted bot use heuristic:1..5")
    return RandomPolicy(arena_class(arena), spec="random")


def _heuristic(arena: str, arg: str | None, spec: str) -> Policy:
    level_text, _, style = arg.partition(":") if arg is not None else ("5", "", "")
    try:
        level = int(level_text)
    except ValueError:
        level = -1
    if level not in LEVELS:
        raise PolicySpecError(
            f"bad heuristic level in {spec!r}: use heuristic:1 .. heuristic:5 (5 is strongest)"
        )
    policy = _load(heuristic_target(arena))(arena_class(arena), level)
    if style:
        try:
            policy.pin_style(_style_ranges(style, spec))
        except StyleError as exc:
            raise PolicySpecError(f"{spec!r}: {exc}") from None
        policy.spec = spec
    return policy


def _style_ranges(text: str, spec: str) -> dict[str, tuple[float, float]]:
    """``reflex=0.85-1,middle_radius=1.2`` -> {"reflex": (0.85, 1.0), "middle_radius": (1.2, 1.2)}."""
    ranges = {}
    for item in text.split(","):
        name, eq, span = item.strip().partition("=")
        lo, _, hi = span.partition("-")
        try:
            if not (eq and name):
                raise ValueError(item)
            ranges[name] = (float(lo), float(hi or lo))
        except ValueError:
            raise PolicySpecError(f"bad style {item!r} in {spec!r}: use NAME=LOW-HIGH or NAME=VALUE, "
                                  f"e.g. heuristic:5:reflex=0.85-1") from None
    return ranges


def _epsilon(arena: str, arg: str | None, spec: str) -> Policy:
    """``eps:EPS:SPEC``: SPEC with a random action table row a share EPS of its decisions."""
    from agents.policy import EpsilonGreedy

    eps, inner = eps_parts(arg or "")
    if eps is None:
        raise PolicySpecError(f"bad {spec!r}: use eps:EPS:SPEC with EPS from 0 to 1, e.g. "
                              f"eps:0.05:PATH.safetensors (a DQN at seed 003_'s test ε)")
    if inner.partition(":")[0] == "eps":
        raise PolicySpecError(f"{spec!r} wraps an eps: spec in another: give one eps:EPS with the whole share")
    policy = make_policy(inner, arena)
    return EpsilonGreedy(policy, eps, arena_class(arena), f"eps:{eps:g}:{policy.spec}")


def eps_parts(arg: str) -> tuple[float | None, str]:
    """``eps:``'s argument ``EPS:SPEC`` -> (EPS, SPEC), EPS None unless a number from 0 to 1
    with a SPEC after it."""
    eps_text, _, inner = arg.partition(":")
    try:
        eps = float(eps_text)
    except ValueError:
        return None, inner
    return (eps if 0.0 <= eps <= 1.0 and inner else None), inner


def _checkpoint(arena: str, arg: str | None, spec: str) -> Policy:
    return _load("agents.checkpoint:policy_from_spec")(arena, arg, spec)


def _lazy(target: str) -> Callable[[str, str | None, str], Policy]:
    """A factory that imports its module on first use (torch stays unloaded for plain specs)."""

    def factory(arena: str, arg: str | None, spec: str) -> Policy:
        return _load(target)(arena, arg, spec)

    return factory


# prefix -> factory(arena_name, argument_or_None, full_spec)
SPEC_KINDS: dict[str, Callable[[str, str | None, str], Policy]] = {
    "random": _random,
    "heuristic": _heuristic,
    "dqn": _checkpoint,  # dqn:PATH.safetensors (a bare PATH.safetensors works too)
    "bc": _lazy("agents.bc:sampling_policy_from_spec"),  # bc:PATH, a behavioural clone, sampled
    "distilled": _lazy("agents.bc:sampling_policy_from_spec"),  # distilled:PATH, the 000_ DNN, sampled
    "markov": _lazy("agents.markov:markov_policy_from_spec"),  # markov:PATH.json, ensemble + rules
    "rules": _lazy("agents.markov:rules_policy_from_spec"),  # the ensemble's rules alone
    "sb3": _lazy("agents.sb3_policy:sb3_policy_from_spec"),  # sb3:PATH.zip, a Stable-Baselines3 model file
    "py": _lazy("agents.user_bot:user_bot_from_spec"),  # py:FILE.py[:NAME], a bot written in Python
    "eps": _epsilon,  # eps:EPS:SPEC, SPEC with test-time random actions (003_'s ε 0.05)
}
CHECKPOINT_SUFFIX = ".safetensors"
SB3_SUFFIX = ".zip"  # what Stable-Baselines3's model.save writes
SB3_ENTRIES = ("data", "policy.pth")  # the entries of its zip that the sb3: loader reads
# prefixes a user might guess for an SB3 file (algorithm names, lowercased without - and _): all mean sb3:
SB3_GUESSES = ("ppo", "a2c", "sac", "td3", "ddpg", "trpo", "ars", "tqc", "crossq", "qrdqn", "recurrentppo",
               "maskableppo", "lstm", "sb", "sb3contrib", "stablebaselines", "stablebaselines3", "zip")
PICKLE_SUFFIXES = (".pt", ".pth", ".pkl", ".pickle", ".ckpt", ".bin")  # torch.save's and pickle's usual names
FILE_KINDS = ("dqn", "bc", "distilled", "markov", "sb3")  # kinds whose argument is a file path
REPO_ROOT = Path(__file__).resolve().parent.parent
SHIPPED_BOTS = REPO_ROOT / "static" / "bots"
SHIPPED_PREFIX = "static/bots/"  # a shipped bot's name, the same for every checkout


def models_dir() -> Path:
    """Where ``playground train`` writes by default and the web UI lists a person's own bots."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "arena-playground" / "models"


def builtin_specs() -> list[str]:
    """The specs every arena always offers, in dropdown order."""
    return ["random"] + [f"heuristic:{lv}" for lv in LEVELS]


def make_policy(spec: str, arena: str) -> Policy:
    """Build the policy a spec names, for the given arena; raise PolicySpecError if none.

    The policy's ``spec`` is the canonical one (``canonical_spec``) for a file-backed kind.
    """
    arena_class(arena)  # unknown arena -> error listing the valid ones
    if not isinstance(spec, str) or not spec.strip():
        raise PolicySpecError(f"empty policy spec; valid: {', '.join(valid_spec_help())}")
    spec = spec.strip()
    kind, sep, arg = spec.partition(":")
    factory = SPEC_KINDS.get(kind)
    if factory is None and spec.endswith(CHECKPOINT_SUFFIX):  # a bare checkpoint path
        found = locate_file(spec)
        if found is None and sep and _sb3_guess(kind):  # ppo:PATH.safetensors: a prefix, not a path
            raise PolicySpecError(f"unknown policy spec {spec!r}{_spec_hint(spec, kind, arg)}")
        if found is None:
            return _checkpoint(arena, None, spec)  # (which says what is missing)
        policy = _checkpoint(arena, None, str(found))
        policy.spec = file_name(found)
        return policy
    if factory is None:
        raise PolicySpecError(f"unknown policy spec {spec!r}{_spec_hint(spec, kind, arg)}; valid: {', '.join(valid_spec_help())}")
    found = locate_file(arg) if kind in FILE_KINDS and arg else None
    if found is None:
        return factory(arena, arg if sep else None, spec)
    policy = factory(arena, str(found), f"{kind}:{found}")
    policy.spec = kind_prefix(kind, found) + file_name(found)
    return policy


def sb3_hint(path: str) -> str:
    """How a Stable-Baselines3 file is played, the one wording every refusal of one under
    another name (a bare ``PATH.zip``, ``ppo:PATH``, ``dqn:PATH.zip``) gives."""
    return f"a Stable-Baselines3 model file is played as sb3:{path}"


def _sb3_guess(kind: str) -> bool:
    """Whether a prefix that is no kind is an algorithm's name, ``ppo`` or ``RecurrentPPO``: a guess at ``sb3``."""
    return kind.lower().replace("-", "").replace("_", "") in SB3_GUESSES


def _spec_hint(spec: str, kind: str, arg: str) -> str:
    """What an unknown spec was likely meant to be: a Python file without its ``py:``, an SB3
    ``.zip`` without its ``sb3:`` (or under an algorithm's name, ``ppo:PATH``), or the nearest
    kind to a mistyped one (``heurstic:3``)."""
    import difflib

    if spec.endswith(".py") and Path(spec).expanduser().is_file():
        return f" (a Python bot: did you mean 'py:{spec}'?)"
    guessed = arg and _sb3_guess(kind)  # ppo:PATH, RecurrentPPO:PATH
    path = arg if guessed else spec  # else a bare PATH.zip (the whole spec: a path may hold a ':')
    if guessed or spec.lower().endswith(SB3_SUFFIX):
        missing = "" if locate_file(path) else "no such file; "
        if guessed and arg.lower().endswith(CHECKPOINT_SUFFIX):  # `train ... ppo` writes one, played by its path
            return f" ({missing}a {CHECKPOINT_SUFFIX} checkpoint is played by its path alone: {arg})"
        return f" ({missing}{sb3_hint(path)})"
    if Path(spec).suffix.lower() in PICKLE_SUFFIXES:  # a torch.save / pickle file: never loaded
        missing = "" if locate_file(spec) is not None else "no such file; "
        return (f" ({missing}{Path(spec).suffix} files are Python pickles, which can run code when loaded, so none "
                f"is ever loaded: save the weights as .safetensors (agents.checkpoint.save_checkpoint, or "
                f"`playground train`) or a Stable-Baselines3 model as .zip and play it as sb3:PATH.zip)")
    if spec.endswith(".json") and Path(spec).expanduser().is_file():
        try:
            ensemble = b'"markov_ensemble"' in Path(spec).expanduser().read_bytes()[:4096]
        except OSError:
            ensemble = False
        if ensemble:
            return f" (a Markov ensemble that `train ... distill` wrote: did you mean 'markov:{spec}'?)"
    if ":" not in spec and Path(spec).suffix.lower() != CHECKPOINT_SUFFIX and locate_file(spec) is None:
        # the suffix left off (tank_dqn, run.v2) or mistyped (tank_dqn.safetensor): the file that is there
        typed = Path(spec).suffix.lower()
        mistyped = difflib.SequenceMatcher(None, typed, CHECKPOINT_SUFFIX).ratio() >= 0.7
        for meant in [spec + CHECKPOINT_SUFFIX] + ([str(Path(spec).with_suffix(CHECKPOINT_SUFFIX))] if mistyped else []):
            if locate_file(meant) is not None:
                return f" (no such file; did you mean {meant!r}?)"
    near = difflib.get_close_matches(kind.lower(), list(SPEC_KINDS), n=1)
    if near:
        return f" (did you mean {near[0] + (':' + arg if arg else '')!r}?)"
    return ""


def kind_prefix(kind: str, found: Path) -> str:
    """The ``kind:`` a canonical spec keeps: none where the bare path plays the same way
    (``dqn:`` on a greedy net, ``bc:`` / ``distilled:`` on an imitation net), so one bot is
    not two in the store."""
    if kind in ("dqn", "bc", "distilled") and found.suffix == CHECKPOINT_SUFFIX:
        from agents.checkpoint import SAMPLED_ALGORITHMS, read_metadata  # (checkpoint imports this module)

        try:
            sampled = read_metadata(found).get("algorithm") in SAMPLED_ALGORITHMS
        except Exception:  # noqa: BLE001 - an unreadable file keeps its spelling; loading it says what is wrong
            return f"{kind}:"
        if sampled != (kind == "dqn"):
            return ""
    return f"{kind}:"


def locate_file(path: str) -> Path | None:
    """The file (resolved) a spec's path names, None if there is none. ``static/bots/NAME`` is
    a shipped bot's name, ours whatever the working folder holds (a folder's own copy is
    ``./static/bots/NAME``); any other path is read from the working folder, and a bare
    ``NAME`` found nowhere there is a shipped bot's or else one in the models folder (where
    ``train`` writes, and the UI lists it by that name)."""
    try:
        shipped = REPO_ROOT / path
        if path.startswith(SHIPPED_PREFIX) and shipped.is_file() and shipped.resolve().is_relative_to(SHIPPED_BOTS):
            return shipped.resolve()
        p = Path(path).expanduser()
        if p.is_file():
            return p.resolve()
        if p.is_absolute() or p.parent != Path("."):
            return None
        for folder in (SHIPPED_BOTS, models_dir()):
            if (folder / p).is_file():
                return (folder / p).resolve()
        return None
    except (OSError, RuntimeError):  # a name too long, a ~user with no home: no such file, said by the loader
        return None


def file_name(path: Path) -> str:
    """How a resolved file is named in a canonical spec: ``static/bots/NAME`` for a shipped
    bot (the same in every checkout, so its tallies survive a move), else its absolute path."""
    if path.is_relative_to(SHIPPED_BOTS):
        return SHIPPED_PREFIX + path.relative_to(SHIPPED_BOTS).as_posix()
    return str(path)


def canonical_spec(spec: str) -> str:
    """The one name of the bot ``spec`` builds, without building it: ``./static/bots/x``, this
    checkout's ``/.../static/bots/x`` and a bare ``x`` (a shipped bot) are all ``static/bots/x``;
    another file is its absolute path; a ``py:`` file is its absolute path (and ``:NAME`` if
    named); a kind prefix stays where it changes how the bot plays; a spec naming no existing
    file, and every other kind, is itself. (A store's names from other checkouts are mapped
    once, by ``playground.store``'s schema-2 migration.)"""
    spec = spec.strip()
    kind, sep, rest = spec.partition(":")
    if kind == "eps" and sep:  # the wrapped bot's name, behind the share spelled one way
        eps, inner = eps_parts(rest)
        return spec if eps is None else f"eps:{eps:g}:{canonical_spec(inner)}"
    if kind == "py" and sep:
        from agents.user_bot import file_spec  # (user_bot imports this module)

        found = _py_file(rest, spec)
        return spec if found is None else file_spec(found[0].resolve(), found[1], found[2])
    found = spec_file(spec)
    if found is None:
        return spec
    return (kind_prefix(kind, found) if sep else "") + file_name(found)


def _py_file(rest: str, spec: str, modules: bool = False) -> tuple[Path, str, bool] | None:
    """A ``py:`` spec's bot file, its NAME and whether NAME was given; None for a file that is
    not there, and for a module named by import path unless ``modules`` (then the file it would
    import from, found without running any of its code)."""
    from agents.user_bot import parse_spec  # (user_bot imports this module)

    try:
        target, name, named = parse_spec(rest, spec)
    except PolicySpecError:
        return None
    if not target.endswith(".py"):
        found = _module_file(target) if modules else None
        return None if found is None else (found, name, named)
    path = Path(target).expanduser()
    return (path, name, named) if path.is_file() else None


def _module_file(dotted: str) -> Path | None:
    """The ``.py`` file ``import dotted`` would run, found on ``sys.path`` package by package
    (``PathFinder``: nothing is imported, so no package's ``__init__`` runs); None if not found."""
    from importlib.machinery import PathFinder

    parts, where, found = dotted.split("."), None, None
    try:
        for k in range(1, len(parts) + 1):
            found = PathFinder.find_spec(".".join(parts[:k]), where)
            if found is None:
                return None
            where = found.submodule_search_locations
    except (ImportError, ValueError, OSError):
        return None
    origin = getattr(found, "origin", None)
    return Path(origin) if origin and origin.endswith(".py") and Path(origin).is_file() else None


def spec_file(spec: str) -> Path | None:
    """The file a bot spec plays from (as ``locate_file`` finds it; a ``py:`` module's own
    file), None for a built-in bot or a file that is not there."""
    spec = spec.strip()
    kind, sep, rest = spec.partition(":")
    if kind == "eps" and sep:
        return spec_file(eps_parts(rest)[1])
    if kind == "py" and sep:  # (a module: its file, so an edit counts afresh; its name stays the spec's)
        found = _py_file(rest, spec, modules=True)
        return None if found is None else found[0]
    if sep and kind in FILE_KINDS:
        found = locate_file(rest)
        path, _, option = rest.rpartition(":")
        if found is None and kind == "markov" and path:  # an ablation (markov:PATH.json:norules) plays PATH
            from agents.markov import MARKOV_OPTIONS

            return locate_file(path) if option in MARKOV_OPTIONS else None
        return found
    if not sep and spec.endswith(CHECKPOINT_SUFFIX):
        return locate_file(spec)
    return None


def valid_spec_help() -> list[str]:
    bare = ("random", "rules")  # kinds that take no argument
    return (["random", "heuristic:1..5 (heuristic:5:NAME=LO-HI pins a style)", "rules"]
            + [f"{k}:..." for k in SPEC_KINDS if k not in (*bare, "heuristic")] + [f"PATH{CHECKPOINT_SUFFIX}"])
