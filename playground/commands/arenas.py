"""``playground arenas [ARENA]``: what a bot sees and how it answers, per arena.

The reference a bot writer (``py:`` bots) or a learner's author needs: the observation's
named features in order with their ranges and meaning, the controller's axes and buttons,
the discrete action table, the round length and decision rate, the styles the
arena's scripted bot can be pinned to, and the reward sets ``train --reward`` names (with
how a set reads its paper where that needs saying: ``agents.rewards.REWARD_NOTES``).
A variant (``tank-stationary``) says which arena it varies; its scripted bot and reward
sets are that family's.
"""

from __future__ import annotations

import argparse
import importlib
import json

from agents.rewards import INERT_TERMS, reward_notes, reward_sets
from agents.specs import HEURISTICS
from envs.arena import DECISION_INTERVAL, PHYSICS_DT
from envs.registry import ARENAS, arena_class

RANGES = {"unit": "[0, 1]", "signed": "[-1, 1]", "squash": "(-1, 1)", "flag": "0 or 1"}
BUTTON_RANGE = "[0, 1], pressed above 0.5"  # every arena reads a button as pressed when > 0.5


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "arenas",
        help="list the arenas, or one arena's observation features, controls and action table",
        description=(
            "Without ARENA: one line per arena. With ARENA: what a policy sees and how it answers "
            "there. The observation is egocentric (each seat sees the arena from its own side) and "
            "every feature is normalised (range column). A policy returns the controller vector "
            "or, for a discrete learner, a row of the action table. Writing a bot in Python: "
            "see `py:` in the README; this listing is its reference."
        ),
    )
    p.add_argument("arena", nargs="?", metavar="ARENA",
                   help=f"one of: {', '.join(ARENAS)} (default: list them all)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(func=run)


def _summary(name: str) -> str:
    """The first line of the arena class's own docstring (a variant has one), else its module's."""
    cls = arena_class(name)
    doc = vars(cls).get("__doc__") or importlib.import_module(cls.__module__).__doc__ or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def describe(name: str) -> dict:
    """The arena's interface as plain data (what ``--json`` prints)."""
    cls = arena_class(name)
    ctl = cls.controller
    target = HEURISTICS.get(cls.family)  # (a new arena may have no scripted bot yet: its interface is still shown)
    heuristic_module, _, heuristic_cls = (target or "").partition(":")
    styles = getattr(getattr(importlib.import_module(heuristic_module), heuristic_cls), "STYLE_RANGES", {}) if target else {}
    return {
        "arena": name,
        "family": cls.family,  # the arena this one is a variant of (itself when it is none)
        "version": cls.version,
        "summary": _summary(name),
        "round_seconds": cls.DEFAULT_TIME_LIMIT,
        # sudden death's cap on play after a level full time (None: the clock ends the match)
        "overtime_seconds": cls.DEFAULT_TIME_LIMIT * cls.overtime_share if hasattr(cls, "overtime_share") else None,
        "decisions_per_second": round(1.0 / (PHYSICS_DT * DECISION_INTERVAL), 6),
        "score": cls.score_name,
        "end_causes": dict(cls.end_causes),
        "features": [{"index": i, "name": f.name, "kind": f.kind, "range": RANGES[f.kind],
                      "low": float(cls.features.low[i]), "high": float(cls.features.high[i]), "doc": f.doc}
                     for i, f in enumerate(cls.features.features)],
        "controls": [{"index": i, "name": n, "kind": "axis" if i < len(ctl.axes) else "button",
                      "range": "[-1, 1]" if i < len(ctl.axes) else BUTTON_RANGE,
                      "low": float(ctl.low[i]), "high": float(ctl.high[i]), "doc": cls.control_docs.get(n, "")}
                     for i, n in enumerate(ctl.names)],
        "actions": [{"index": i, "name": n, "controls": [float(v) for v in cls.actions.table[i]]}
                    for i, n in enumerate(cls.actions.names)],
        "heuristic_styles": {k: [float(lo), float(hi)] for k, (lo, hi) in styles.items()},
        "reward_sets": reward_sets(name),
        "reward_notes": reward_notes(name),  # how a set reads its source, where that needs saying
        "inert_reward_terms": dict(INERT_TERMS.get(name, {})),  # the family's terms this variant's sets leave out
    }


def _table(rows: list[list[str]], header: list[str]) -> list[str]:
    widths = [max(len(str(r[c])) for r in [header, *rows]) for c in range(len(header))]
    return ["  " + "  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip() for r in [header, *rows]]


def run(args: argparse.Namespace) -> int:
    if args.arena is None:
        if args.json:
            print(json.dumps([{"arena": n, "summary": _summary(n)} for n in ARENAS], indent=2))
        else:
            for line in _table([[n, _summary(n)] for n in ARENAS], ["arena", "what it is"]):
                print(line)
            print("\n`playground arenas ARENA` lists one arena's features, controls and actions.")
        return 0
    d = describe(args.arena)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    variant = f", a variant of {d['family']}" if d["family"] != d["arena"] else ""
    print(f"{d['arena']} (version {d['version']}{variant}): {d['summary']}")
    overtime = f" (and up to {d['overtime_seconds']:g} s of sudden death when level)" if d["overtime_seconds"] else ""
    print(f"{d['round_seconds']:g} s rounds{overtime}, {d['decisions_per_second']:g} decisions/s; the score is {d['score']}; "
          "a match ends (its end_cause) by\n" + "\n".join(f"  {k:<16} {v}" for k, v in d["end_causes"].items())
          + "\n  forfeit          (headless games) a bot's own error, or over --move-time\n")
    print(f"Observation: {len(d['features'])} float32 features, egocentric (seat 1 sees the arena rotated)")
    for line in _table([[f["index"], f["name"], f["range"], f["doc"]] for f in d["features"]],
                       ["#", "feature", "range", "meaning"]):
        print(line)
    print(f"\nControls: a float32 vector of {len(d['controls'])}")
    for line in _table([[c["index"], c["name"], c["kind"], c["range"], c["doc"]] for c in d["controls"]],
                       ["#", "control", "kind", "range", "meaning"]):
        print(line)
    names = [c["name"] for c in d["controls"]]
    print(f"\nAction table: {len(d['actions'])} rows (a discrete policy returns a row's index)")

    def nonzero(values: list[float]) -> str:
        return ", ".join(f"{n}={v:g}" for n, v in zip(names, values) if v) or "(all zero)"

    for line in _table([[a["index"], a["name"], nonzero(a["controls"])] for a in d["actions"]],
                       ["#", "action", "controls"]):
        print(line)
    if d["heuristic_styles"]:
        styles = ", ".join(f"{k}={lo:g}-{hi:g}" for k, (lo, hi) in d["heuristic_styles"].items())
        print(f"\nScripted bot styles (drawn per round; pin with heuristic:5:NAME=LO-HI): {styles}")
    if d["reward_sets"]:
        print(f"\nReward sets (train {args.arena} dqn --reward NAME, or NAME:term=w,... to reweigh; "
              "'default' when left out; the evaluation counts only the game's outcome):")
        for line in _table([[k, ", ".join(f"{t}={w:g}" for t, w in v.items())] for k, v in d["reward_sets"].items()],
                           ["set", "terms"]):
            print(line)
        for term, why in d["inert_reward_terms"].items():
            print(f"  ({d['family']}'s {term} is left out: {why})")
        if d["reward_notes"]:
            print("How the sets read their papers:")
        for k, note in d["reward_notes"].items():
            print(f"  {k}: {note}")
    return 0
