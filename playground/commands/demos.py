"""``playground demos``: list, show, score, export, delete, repair, replay and generate demonstration datasets."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from agents.specs import valid_spec_help
from envs.registry import ARENAS, arena_class
from playground.errors import CliError
from playground.recorder import RecorderError, resolve_root
from playground import argtypes


ID_HELP = "a dataset id as `playground demos list` shows it (e.g. playground/tank/guest-v0), or a dataset folder"

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demos",
        help="list, show, score, export, delete, repair, replay or generate recorded demonstrations (Minari datasets)",
        description=(
            "Demonstrations are Minari datasets (HDF5), one per arena and player, id "
            "playground/<arena>/<player>-v<N>, under the datasets root (default "
            "$XDG_DATA_HOME/arena-playground/datasets). Set MINARI_DATASETS_PATH to the root "
            "to open them with minari.load_dataset(id)."
        ),
    )
    p.set_defaults(func=lambda args: p.print_help() or 0)
    root_help = ("datasets root (default: $XDG_DATA_HOME/arena-playground/datasets); "
                 "--demos-root is the same flag, as train and eval spell it")
    # before the action too (`demos --root X list`); given after it, the action's own wins (its
    # default is SUPPRESS, so an action given none keeps what came before)
    p.add_argument("--root", "--demos-root", dest="root", default=None, help=root_help)
    actions = p.add_subparsers(dest="demos_command", metavar="ACTION", title="actions")

    def add(name: str, help_: str, **kw) -> argparse.ArgumentParser:
        a = actions.add_parser(name, help=help_, description=kw.pop("description", help_))
        a.add_argument("--root", "--demos-root", dest="root", default=argparse.SUPPRESS, help=root_help)
        return a

    a = add("list", "datasets with episodes, minutes and a per-opponent breakdown; broken ones with the reason")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run_list)

    a = add("show", "one dataset: metadata and a line per episode")
    a.add_argument("dataset_id", metavar="ID", help=ID_HELP)
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run_show)

    a = add(
        "score",
        "score a reward set on a dataset's rounds: each round's return and each term's share",
        description=(
            "Re-simulate each round from its replay log and score the reward set at every decision, as "
            "`train ARENA dqn --demos ID --reward NAME` would (dense terms at full weight): a line per round "
            "with its result and return, then each term's mean per round and the mean return by result. "
            "For seeing what a reward makes of the play before training on it. Rounds without a usable "
            "replay log are named and left out."
        ),
    )
    a.add_argument("dataset_id", metavar="ID", help=ID_HELP)
    a.add_argument("--reward", default="default", metavar="NAME",
                   help="reward set, NAME or NAME:term=w,... (default: default; `playground arenas ARENA` lists "
                        "each arena's sets)")
    a.add_argument("--episode", default="all", metavar="N", help="one episode, or 'all' (default)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run_score)

    a = add("export", "write a dataset as npz (flat arrays) or csv (a row per decision)")
    a.add_argument("dataset_id", metavar="ID", help=ID_HELP)
    a.add_argument("--format", choices=("npz", "csv"), default=None,
                   help="output format (default: from --out's ending, .csv or .npz; npz for any other)")
    a.add_argument("--out", required=True, help="output file (.npz is added for npz when it has another ending)")
    a.add_argument("--force", action="store_true", help="replace --out if it exists")
    a.set_defaults(func=run_export)

    a = add("delete", "delete a dataset (broken ones too)")
    a.add_argument("dataset_id", metavar="ID", help=ID_HELP)
    a.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    a.set_defaults(func=run_delete)

    a = add(
        "repair",
        "set unreadable rounds of a dataset aside (into data/broken/) and keep every readable one",
        description=(
            "Read every round's file of the dataset in full. Unreadable ones (a truncated copy, a "
            "disk error) are moved, never deleted, with their replay logs to a folder of this "
            "repair's own, <dataset>/data/broken/<time>/, beside a copy of the old index; the "
            "readable ones are renumbered 0, 1, 2, ... in their recorded order, and the dataset's "
            "links and counts are rewritten, so it loads again. An unreadable or missing metadata.json "
            "is set aside and written anew from the round files (their arena, version and player), "
            "as long as this playground's arena is the version they were recorded with. A dataset that loads fine is left "
            "as it is; one the playground did not record is refused. A repair killed midway "
            "finishes on its next run. Stop `playground serve` first: its Replay listing would "
            "keep the old episode numbers."
        ),
    )
    a.add_argument("dataset_id", metavar="ID", help=ID_HELP)
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run_repair)

    a = add(
        "replay",
        "replay a recorded round in the browser (timeline, play from here), or --check it headless",
        description=(
            "Open the web UI at a recorded round's replay: a timeline to play, pause, scrub and "
            "change speed, and 'Play from here' to continue the match live against a bot from "
            "any frame. The round is re-simulated from its replay log (the seed and both seats' "
            "executed controls, kept beside each episode). With --check, re-simulate headless "
            "instead and compare every recorded observation row, the winner and the score with "
            "the recording. Rounds recorded before replays existed have no log: with --episode "
            "all they are reported as 'no replay log' and the others are checked. Exit codes "
            "with --check: 0 every checked round matches; 1 a round differs or its log is "
            "broken; 2 nothing could be checked (bad arguments, unknown or broken dataset or "
            "episode, the round has no usable log). --json prints one JSON object, errors too."
        ),
    )
    a.add_argument("dataset_id", metavar="DATASET", help="dataset id (see `playground demos list`), folder or HDF5 file")
    a.add_argument("--episode", default=None, metavar="N",
                   help="episode to replay (default: the newest); with --check also 'all'")
    a.add_argument("--check", action="store_true", help="re-simulate headless and report whether it matches the recording")
    a.add_argument("--json", action="store_true", help="with --check: print one JSON object")
    a.add_argument("--gif", type=Path, default=None, metavar="FILE.gif",
                   help="write the round as an animated top-down GIF (15 pictures a second, in real time) instead of "
                        "opening the browser: a person's round for a paper, a README or a bug report")
    a.add_argument("--gif-size", type=argtypes.positive_int, default=320, metavar="PX",
                   help="with --gif: the GIF's longer side in pixels, 32..800 (default: 320)")
    a.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1)")
    a.add_argument("--port", type=int, default=8080, help="HTTP port of the UI (default: 8080)")
    a.add_argument("--db", type=Path, default=None, help="tallies database file (default: in the user's data folder)")
    a.add_argument("--test-hooks", action="store_true", help=argparse.SUPPRESS)
    a.set_defaults(func=run_replay)

    a = add(
        "generate",
        "record a scripted teacher playing headless, through the same recorder as live play",
        description=(
            "Play TEACHER against OPPONENT headless until MINUTES of game time are recorded "
            "(whole rounds; round i uses seed SEED+i, the teacher in seat SEED+i mod 2; a seed the dataset "
            "already holds with the same teacher, opponent and noise is refused, as its round would be a copy) and record "
            "the teacher's rounds into the player's dataset. With --dart, noise of that level is "
            "added to the executed controls while the clean teacher controls are recorded (after DART, "
            "Laskey et al. 2017, at a fixed level: DART itself fits the noise to the learner's errors, round by "
            "round); with --dart-switch S, control swaps every S seconds between the "
            "teacher and random actions (seed 002's variant), the teacher's own controls recorded "
            "throughout, so its recoveries from unusual states are in the data."
        ),
    )
    a.add_argument("--arena", default="tank", help=f"arena: {', '.join(ARENAS)} (default: tank)")
    a.add_argument("--teacher", default="heuristic:5",
                   help=f"teacher policy spec (default: heuristic:5; {', '.join(valid_spec_help())})")
    a.add_argument("--opponent", default="heuristic:3", help="opponent policy spec (default: heuristic:3)")
    a.add_argument("--minutes", type=argtypes.minutes, default=5.0, help="minutes of game time to record (default: 5)")
    a.add_argument("--player", default=None, help="dataset player name (default: script-<teacher>)")
    a.add_argument("--dart", type=float, default=0.0, help="DART noise level, 0..1 (default: 0)")
    a.add_argument("--dart-switch", type=float, default=0.0, metavar="SECONDS",
                   help="swap control between the teacher and random actions every SECONDS (seed 002 uses 5; default: 0, off)")
    a.add_argument("--seed", type=argtypes.seed, default=None,
                   help="seed of the first round (default: one past the highest seed the dataset already holds, "
                        "so running generate again records new rounds rather than copies)")
    a.add_argument("--time-limit", type=argtypes.seconds, default=None, help="seconds per round (default: the arena's)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=run_generate)


def _guard(fn):
    """Dataset and recorder errors are user-facing: one line naming the file."""

    def wrapped(args: argparse.Namespace) -> int:
        from playground.demos import DatasetError

        try:
            return fn(args)
        except (DatasetError, RecorderError) as exc:
            raise CliError(str(exc)) from None

    wrapped.__name__ = fn.__name__
    return wrapped


def _breakdown(opponents: dict) -> str:
    parts = []
    for spec, o in sorted(opponents.items(), key=lambda kv: -kv[1]["episodes"]):
        parts.append(f"{spec} {o['episodes']} ({o['minutes']:.1f} min, {o['win']}W {o['draw']}D {o['loss']}L)")
    return ", ".join(parts)


@_guard
def run_list(args: argparse.Namespace) -> int:
    from playground.demos import round_totals, scan

    root = resolve_root(args.root)
    if root.exists() and not root.is_dir():
        raise CliError(f"the datasets root {root} is not a folder")
    if args.root is not None and not root.exists():  # a missing default root is just a fresh machine
        raise CliError(f"--root {root} does not exist")
    found = scan(root)
    if args.json:
        print(json.dumps({"root": str(root), "datasets": [s.as_dict() for s in found]}))
        return 0
    good = [s for s in found if s.ok]
    bad = [s for s in found if not s.ok]
    print(f"datasets in {root}  (for minari: MINARI_DATASETS_PATH={root})")
    if not found:
        print("  none yet: play with recording on, or run `playground demos generate`")
    for s in good:
        print(f"  {s.dataset_id:<40} {s.episodes:5d} {'episode ' if s.episodes == 1 else 'episodes'} {s.seconds / 60:7.1f} min   {_breakdown(s.opponents)}")
    if bad:
        print(f"{len(bad)} could not be loaded:")
        for s in bad:
            if s.readable:  # the rounds still there, beside what is wrong with the others
                _, _, seconds, _, _ = round_totals(s.readable.values())
                print(f"  {s.dataset_id:<40} {len(s.readable):5d} readable, {len(s.unreadable)} not, "
                      f"{seconds / 60:7.1f} min")
            print(f"  {s.error}")
    return 0


@_guard
def run_show(args: argparse.Namespace) -> int:
    from playground.demos import DatasetError, checked

    s = checked(args.dataset_id, args.root)
    if s.error and not (s.readable and not args.json):
        raise DatasetError(s.error_path or s.path, s.error_reason)
    if s.error:  # some rounds cannot be read: list the others, then say what is wrong and how to repair it
        _print_show(s, sorted([*s.readable.items(), *((i, None) for i in s.unreadable)], key=lambda r: r[0]))
        print(f"  ({len(s.unreadable)} of {len(s.readable) + len(s.unreadable)} rounds cannot be read)")
        raise DatasetError(s.error_path or s.path, s.error_reason)
    if args.json:
        d = s.as_dict()
        d["info"] = s.info
        d["episodes_meta"] = s.episode_meta
        print(json.dumps(d, default=str))
        return 0
    _print_show(s, list(enumerate(s.episode_meta)))
    return 0


def _print_show(s, rounds: list[tuple[int, dict | None]]) -> None:
    """``demos show``'s text: the dataset, then a line per round (None: a round that cannot be read)."""
    from playground.demos import round_totals

    info = s.info
    episodes, steps, seconds, player, opponents = round_totals(m for _, m in rounds if m is not None)
    minutes = seconds / 60
    print(f"{s.dataset_id}   {s.path / 'main_data.hdf5'}")
    print(f"  arena {info.get('arena')} v{info.get('arena_version')}, player {player!r}, "
          f"{episodes} episode{'s' * (episodes != 1)}, {steps} decisions, {minutes:.1f} min")
    print(f"  features ({len(info.get('feature_names', []))}): {', '.join(info.get('feature_names', []))}")
    print(f"  controls: {', '.join(info.get('controls', []))}; actions: {', '.join(info.get('action_names', []))}")
    print(f"  opponents: {_breakdown(opponents)}")
    from playground.commands.tallies import aligned
    from playground.opponents import display_labels

    labels = display_labels(str(m.get("opponent", "?")) for _, m in rounds if m is not None)  # (a bot by its file's name)
    head = ("ep", "seconds", "decisions", "seat", "opponent", "outcome", "cause", "dart", "takeover", "bot", "device", "tags")
    body = []
    for i, m in rounds:
        if m is None:
            body.append((str(i), "", "", "", "cannot be read", *[""] * 7))
            continue
        dart = m.get("dart_level", 0.0)
        if (m.get("extra") or {}).get("dart_switch"):  # seed 002_'s variant: random spells, no per-step noise
            dart_text = f"sw{float(m['extra']['dart_switch']):g}"
        else:
            dart_text = f"{dart if not math.isnan(dart) else 0:.2f}"
        body.append((str(i), f"{m.get('duration_s', 0):.1f}", str(m.get("total_steps", 0)), str(m.get("seat", "?")),
                     labels[str(m.get("opponent", "?"))], str(m.get("outcome", "?")), str(m.get("end_cause", "")),
                     dart_text, str(m.get("takeover_steps", 0)), str(m.get("assisted_steps", 0)),
                     str(m.get("input_device", "")), ",".join(m.get("tags", []))))
    for line in aligned(head, body, right={0, 1, 2, 3, 7, 8, 9}).splitlines():
        print("  " + line)
    print("  (dart: noise level, or swN: --dart-switch N s; takeover: decisions you took over; bot: decisions a bot "
          "drove for you)")


@_guard
def run_score(args: argparse.Namespace) -> int:
    from agents.rewards import RewardError, parse_reward
    from playground.demos import summary
    from playground.recorded_rewards import score_dataset

    s = summary(args.dataset_id, args.root)
    try:
        weights = parse_reward(s.arena, args.reward)
    except RewardError as exc:
        raise CliError(f"--reward: {exc}") from None
    episodes = None if args.episode == "all" else _episodes(args.episode, s.episodes, allow_all=False)
    scored = score_dataset(args.dataset_id, s.arena, weights, args.root, episodes)
    if args.json:
        print(json.dumps({**scored.as_dict(), "reward": args.reward}, indent=1))
        return 0 if scored.rounds else 1
    terms = [t for t, w in scored.weights.items()]
    print(f"{scored.dataset_id} ({s.arena}), reward {args.reward}: "
          + ", ".join(f"{t}={w:g}" for t, w in scored.weights.items()) + " (dense terms at full weight)")
    rows = [[str(r.episode), f"{r.decisions:,}", r.result, f"{r.total:.4g}"] for r in scored.rounds]
    for line in _table(rows, ["episode", "decisions", "result", "return"]):
        print(line)
    for episode, why in sorted(scored.skipped.items()):
        print(f"  episode {episode}: not scored: {why}")
    if not scored.rounds:
        print("no round could be scored: they need replay logs (rounds recorded before replays existed have none)")
        return 1
    n = len(scored.rounds)
    mean = scored.mean_terms()
    total = sum(abs(v) for v in mean.values()) or 1.0
    print(f"\nper term, mean per round over {n} round{'s' if n != 1 else ''}:")
    for line in _table([[t, f"{scored.weights[t]:g}", f"{mean[t]:.4g}", f"{100 * abs(mean[t]) / total:.0f}%"]
                        for t in sorted(terms, key=lambda t: -abs(mean[t]))],
                       ["term", "weight", "mean", "share of |sum|"]):
        print(line)
    by_result = {}
    for r in scored.rounds:
        by_result.setdefault(r.result, []).append(r.total)
    print("mean return by result: " + ", ".join(f"{k} {sum(v) / len(v):.4g} ({len(v)})"
                                                for k, v in sorted(by_result.items())))
    return 0


def _table(rows: list[list[str]], header: list[str]) -> list[str]:
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    return ["  " + "  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in [header, *rows]]


@_guard
def run_export(args: argparse.Namespace) -> int:
    from playground.demos import export

    ending = Path(args.out).suffix.lower()
    fmt = args.format or ("csv" if ending == ".csv" else "npz")
    if ending in (".csv", ".npz") and ending != f".{fmt}":  # csv text in x.npz would not load as npz
        raise CliError(f"--out {args.out} ends in {ending}, but --format is {fmt}: give an --out ending in .{fmt}, "
                       f"or leave --format out (it follows the ending)")
    path, rows = export(args.dataset_id, fmt, args.out, args.root, force=args.force)
    print(f"wrote {rows} decisions of {args.dataset_id} to {path}")
    return 0


@_guard
def run_delete(args: argparse.Namespace) -> int:
    from playground.demos import delete

    root = resolve_root(args.root)
    if not args.yes:
        if not sys.stdin.isatty():
            raise CliError(f"refusing to delete {args.dataset_id} without confirmation; pass --yes")
        answer = input(f"delete {root / args.dataset_id}? [y/N] ").strip().lower()
        if answer not in ("y", "yes"):
            print("kept")
            return 1
    folder = delete(args.dataset_id, root)
    print(f"deleted {folder}")
    return 0


@_guard
def run_repair(args: argparse.Namespace) -> int:
    from playground.dataset_repair import RepairError, repair
    from playground.demos import resolve

    dataset_id, data = resolve(args.dataset_id, args.root)
    try:
        r = repair(data.parent)
    except RepairError as exc:
        raise CliError(str(exc)) from None
    if args.json:
        print(json.dumps({"dataset_id": dataset_id, "changed": r.changed, "kept": r.kept, "steps": r.steps,
                          "renumbered": r.renumbered, "missing": r.missing, "adopted": r.adopted,
                          "aside": None if r.aside is None else str(r.aside), "resumed": r.resumed,
                          "rebuilt_metadata": r.rebuilt_metadata,
                          "moved": [{"file": f, "reason": why} for f, why in r.moved]}))
        return 0
    if not r.changed:
        print(f"{dataset_id}: all {r.kept} rounds read back whole; nothing to repair")
        return 0
    if r.resumed:
        print(f"{dataset_id}: finished a repair that was stopped midway")
    for name, why in r.moved:
        print(f"  set aside: {name} ({why})")
    if r.rebuilt_metadata:
        print("  metadata.json: written anew from the round files")
    for n in r.missing:
        print(f"  episode {n}: its round file was already gone")
    for n in r.adopted:
        print(f"  episode {n}: a complete round a killed recording never linked; kept")
    print(f"{dataset_id}: kept {r.kept} rounds ({r.steps:,} decisions)"
          + (f", renumbered {r.renumbered}" if r.renumbered else "")
          + "; links and counts rewritten"
          + (f"; the old index and anything set aside are in {r.aside}" if r.aside else ""))
    return 0


def _episodes(arg: str | None, n: int, allow_all: bool) -> list[int]:
    if n == 0:
        raise CliError("the dataset holds no episodes")
    if arg is None:
        return [n - 1]
    if arg == "all":
        if not allow_all:
            raise CliError("--episode all works with --check only; the browser opens one round")
        return list(range(n))
    try:
        ep = int(arg)
    except ValueError:
        raise CliError(f"--episode must be an episode number or 'all', got {arg!r}") from None
    if not 0 <= ep < n:
        raise CliError(f"--episode {ep}: the dataset holds episodes 0..{n - 1}")
    return [ep]


def run_replay(args: argparse.Namespace) -> int:
    if args.gif is not None and args.check:
        raise CliError("--gif and --check are two ways to use the round: give one")
    if args.json and not args.check:
        raise CliError("--json works with --check only (the browser replay prints no report)")
    if not args.json:
        return _replay(args)
    try:
        return _replay(args)
    except CliError as exc:  # --json: the error is JSON too (and still the usual line and exit 2)
        print(json.dumps({"dataset_id": args.dataset_id, "ok": False, "error": str(exc), "rounds": []}))
        raise


def _held_now(args: argparse.Namespace) -> str:
    """How many rounds the dataset ``generate`` wrote to holds now (for its Ctrl-C line)."""
    from playground.demos import DatasetError, summary
    from playground.recorder import dataset_id_for

    did = dataset_id_for(args.arena, args.player or f"script-{args.teacher}")
    try:
        s = summary(did, args.root)
    except (DatasetError, OSError):
        return ""
    return f" ({did} holds {s.episodes} rounds)" if s is not None else ""


def _replay_gif(args: argparse.Namespace, s, episode: int) -> int:
    """The round re-simulated from its replay log, filmed as ``match --gif`` films a game."""
    from playground.commands.match import filmstrip_for
    from playground.replay import ReplayError, Replayer, open_round

    film = filmstrip_for(args.gif, args.gif_size)
    try:
        rnd = open_round(s.path, episode, args.root)
        replayer = Replayer(rnd.log, rnd.log_path)
    except ReplayError as exc:
        raise CliError(str(exc)) from None
    a = replayer.start()
    film(a)
    c = replayer.log.controls
    for i in range(replayer.steps):
        if a.done:
            break
        a.step_trusted(c[i, 0], c[i, 1])
        film(a)
    film.save(args.gif)
    print(f"{rnd.label} ({rnd.meta.get('opponent', '?')}, {rnd.meta.get('outcome', '?')}, {rnd.log.seconds:.1f} s): "
          f"{len(film.frames)} pictures written to {args.gif}")
    return 0


@_guard
def _replay(args: argparse.Namespace) -> int:
    from playground.demos import summary
    from playground.replay import MissingLogError, ReplayError, check, open_round

    s = summary(args.dataset_id, args.root)
    episodes = _episodes(args.episode, s.episodes, args.check)
    if args.gif is not None:
        return _replay_gif(args, s, episodes[0])
    if not args.check:
        from playground.commands import serve

        if not 0 < args.port < 65536:  # before the "every tab opens at it" line, which would mislead
            raise CliError(f"--port must be between 1 and 65535, got {args.port}")
        try:
            rnd = open_round(s.path, episodes[0], args.root)
        except ReplayError as exc:
            raise CliError(str(exc)) from None
        print(f"replay of {rnd.label} ({rnd.meta.get('opponent', '?')}, {rnd.meta.get('outcome', '?')}, "
              f"{rnd.log.seconds:.1f} s): every tab opens at it", flush=True)
        ns = argparse.Namespace(
            host=args.host, port=args.port, arena=s.arena, opponent=["heuristic:3"], db=args.db, best_of=5,
            round_seconds=None, countdown=3.0, result_seconds=2.5,
            demos_dir=None if args.root is None else Path(args.root),  # (serve checks a Path, as its --demos-root)
            test_hooks=args.test_hooks,
            replay=(str(s.path.resolve()), rnd.episode_id),  # the data folder: tabs open it by path, not by id under the root
        )
        return serve.run(ns)
    rows: list[dict] = []  # per episode: a check report, or why it could not be checked
    for ep in episodes:
        try:
            r = check(open_round(s.path, ep, args.root))
            rows.append({**r.as_dict(), "episode": ep, "status": "match" if r.ok else "differs"})
        except MissingLogError as exc:
            rows.append({"episode": ep, "label": f"{s.dataset_id} episode {ep}", "ok": None, "status": "no replay log",
                         "error": str(exc)})
        except ReplayError as exc:
            rows.append({"episode": ep, "label": f"{s.dataset_id} episode {ep}", "ok": False, "status": "broken log",
                         "error": str(exc)})
    checked = [r for r in rows if r["ok"] is not None]
    if len(rows) == 1 and rows[0]["status"] == "no replay log":
        raise CliError(rows[0]["error"])  # the one round asked for cannot be checked (a broken log is a 1)
    if not checked:
        raise CliError(f"none of the {len(rows)} rounds of {s.dataset_id} has a replay log")
    bad = [r for r in checked if not r["ok"]]
    if args.json:
        print(json.dumps({"dataset_id": s.dataset_id, "ok": not bad, "rounds": rows}))
    else:
        score_name = arena_class(s.arena).score_name
        for r in rows:
            if r["status"] in ("no replay log", "broken log"):
                print(f"{r['label']}: {r['status']}: {r['error']}")
                continue
            verdict = "matches the recording" if r["ok"] else "DIFFERS: " + "; ".join(r["problems"])
            # the score is kept from the recorded player's side, so say the result from there too
            result = "drew" if r["winner"] is None else ("won" if r["winner"] == r["seat"] else "lost")
            # (the arena names what its score counts: "3-0" in tank is health left, not hits)
            print(f"{r['label']}: {r['steps']} physics steps, {r['rows']} observation rows, the player (seat {r['seat']}) "
                  f"{result} ({score_name} {r['score'][0]:g} : {r['score'][1]:g}): {verdict}  "
                  f"({r['steps'] / max(r['seconds'], 1e-9):,.0f} steps/s)")
        if len(rows) > 1:
            skipped = len(rows) - len(checked)
            print(f"{len(checked) - len(bad)} of {len(checked)} rounds match"
                  + (f"; {skipped} without a replay log not checked" if skipped else ""))
    return 1 if bad else 0


@_guard
def run_generate(args: argparse.Namespace) -> int:
    from playground.dataset_files import DatasetBusy
    from playground.demos import DatasetError, generate, summary

    if not args.minutes > 0:
        raise CliError(f"--minutes must be positive, got {args.minutes}")
    if not 0 <= args.dart <= 1:
        raise CliError(f"--dart must be between 0 and 1, got {args.dart}")
    if not (args.dart_switch >= 0 and math.isfinite(args.dart_switch)):
        raise CliError(f"--dart-switch must be 0 (off) or a positive number of seconds, got {args.dart_switch}")
    if args.dart and args.dart_switch:  # two kinds of disturbance; a dataset's listing shows one per round
        raise CliError("--dart (noise on every decision) and --dart-switch (spells of random actions, seed 002_'s) "
                       "are two ways to disturb the teacher: give one")
    if args.time_limit is not None and not args.time_limit > 0:
        raise CliError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    arena_class(args.arena)
    try:
        r = generate(
            args.arena, args.teacher, args.opponent, args.minutes, root=args.root, player=args.player,
            dart=args.dart, dart_switch=args.dart_switch, seed=args.seed, time_limit=args.time_limit,
            progress=False if args.json else None,
        )
    except (DatasetError, DatasetBusy) as exc:  # a damaged dataset whose seeds cannot be read; another run in it
        raise CliError(str(exc)) from None
    except KeyboardInterrupt:  # each round is committed as it ends: say what a Ctrl-C kept
        print(f"playground demos generate: interrupted; the rounds finished before it are kept"
              f"{_held_now(args)}, the one in progress is not", file=sys.stderr)
        return 130
    if args.player is not None and r.dataset_id.rsplit("/", 1)[-1] != f"{args.player}-v{r.dataset_id.rsplit('-v', 1)[-1]}":
        print(f"playground demos generate: note: --player {args.player!r} is stored as {r.dataset_id!r} (dataset names "
              "keep lower-case letters, digits, - and _): name it that way in --demos", file=sys.stderr)
    try:  # the new rounds are safe in their own files, but an older damaged one blocks loading
        summary(r.dataset_id, args.root)
    except DatasetError as exc:
        print(f"playground demos generate: warning: the dataset does not load: {exc}", file=sys.stderr)
    if args.json:
        print(json.dumps({k: str(v) if k == "path" else v for k, v in r.__dict__.items()}))
        return 0
    print(
        f"{r.dataset_id}: recorded {r.rounds} round{'s' if r.rounds != 1 else ''}, {r.seconds / 60:.1f} min of play "
        f"(the teacher {args.teacher} {r.wins}W {r.draws}D {r.losses}L against {args.opponent}, "
        f"seeds {r.first_seed}..{r.first_seed + r.rounds - 1}) "
        f"in {r.wall_seconds:.1f} s -> {r.path}"
    )
    if r.stopped_at_copy is not None:
        print(f"  stopped before seed {r.stopped_at_copy}: the dataset holds that round already (same teacher, opponent "
              "and noise), and the ones after it; leave --seed out to record new rounds")
    if r.other_time_limits:  # one dataset, rounds of two lengths: a model trained on it learns from both
        print(f"  note: the dataset also holds rounds with a time limit of "
              f"{', '.join(f'{t:g}' for t in r.other_time_limits)} s, these {r.time_limit:g} s: training on it mixes "
              f"them (give --player NAME to keep rounds of another length in a dataset of their own)")
    if r.rounds_before:  # the same player name: a model trained on it before saw fewer rounds
        print(f"  appended to the {r.rounds_before} rounds it held ({r.rounds_before} -> {r.rounds_before + r.rounds}); "
              "--player NAME starts a dataset of its own")
    return 0
