"""``playground serve``: the web UI. Also what ``playground`` with no arguments runs."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import socket
import sys
import threading
import warnings
from pathlib import Path

from envs.registry import ARENAS, arena_class
from playground import argtypes
from playground.errors import CliError, first_line
from playground.lighting import LIGHTING_MODES
from playground.session import SIDES
from playground.stall_watch import STOP_SECONDS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="start the web UI: pilot an agent in the browser against a bot",
        description=(
            "Start the viser web UI and print its address. Every browser tab gets its own "
            "match (best-of-N rounds against a bot, switchable live) and the win-rate tallies, "
            "kept in a SQLite file that survives restarts."
        ),
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=8080, help="HTTP port of the UI (default: 8080)")
    p.add_argument("--arena", default=None, help=f"arena new tabs start in: {', '.join(ARENAS)} (default: tank; "
                   "with neither --arena nor --opponent given, a tab reopens the arena and bot its browser last picked)")
    p.add_argument("--opponent", action="append", default=None, metavar="SPEC",
                   help="opponent new tabs start against (default: heuristic:3, or the browser's last pick as for "
                        "--arena); give it again to list more bots: every one named is in each tab's Opponent list, "
                        "e.g. a checkpoint kept elsewhere or a bot written in Python (py:mybot.py, which "
                        "reloads when the file changes: the next round plays the new version)")
    p.add_argument("--db", type=Path, default=None, help="tallies database file (default: in the user's data folder)")
    p.add_argument("--best-of", type=int, default=5, help="rounds per match (default: 5)")
    p.add_argument("--play-all", action="store_true",
                   help="play all --best-of rounds even once one side has won the match, as a fixed series "
                        "(003_'s 10-game human matchups: --best-of 10 --play-all)")
    p.add_argument("--rematch-by-button", action="store_true",
                   help="after a match only the Rematch button starts the next one, not any key: a study's "
                        "participant plays one series, and a stray key after it plays no more")
    p.add_argument("--sides", choices=SIDES, default=None,
                   help="the seat a person plays: swap (their rounds alternate seats, in pairs on one seed, so the "
                        "tallies are fair in arenas whose seats are not alike), 0 or 1 (always that seat); each tab can "
                        "change it under Match, and a reload keeps its pick unless --sides was given (default: swap)")
    p.add_argument("--round-seconds", type=argtypes.seconds, default=None, help="length of a round in seconds (default: the arena's)")
    p.add_argument("--countdown", type=argtypes.pause_seconds, default=3.0, help="seconds of countdown before each round (default: 3)")
    p.add_argument("--result-seconds", type=argtypes.pause_seconds, default=2.5, help="seconds the round result shows before the next round (default: 2.5)")
    p.add_argument("--start-at-once", action="store_true",
                   help="start a new tab's first round right away, and count rounds nobody played; by default "
                        "the first round waits for the player's first key, stick or touch, and a round with no input "
                        "at all is left out of the match, tallies and recording and waits for a key to be played "
                        "again, so rounds nobody played stay out of the tallies")
    p.add_argument("--stop-stuck-bots", type=argtypes.pause_seconds, default=STOP_SECONDS, metavar="SECONDS",
                   help="stop a bot's act, reset or reload that has run this long without returning (an endless "
                        "loop in a py: bot would hold its tab's game and a core until a restart); a built-in bot "
                        f"takes its seat and the tab says where it was stuck. 0 never stops one (default: {STOP_SECONDS:g})")
    p.add_argument("--mute-bots", action="store_true", help="drop what py: bots print (by default it goes to the terminal's stderr)")
    p.add_argument("--demos-root", "--demos-dir", dest="demos_dir", metavar="DIR", type=Path, default=None,
                   help="datasets root recorded demonstrations go to, as train, eval and demos --root take it "
                        "(default: $XDG_DATA_HOME/arena-playground/datasets)")
    p.add_argument("--lighting", choices=LIGHTING_MODES, default="auto",
                   help="how the arena is lit: full (viser's environment map and shadows), simple (flat lights: "
                        "2.6 times the frame rate measured on software WebGL), or auto (default: simple where the "
                        "browser renders WebGL on the CPU, full on a GPU)")
    p.add_argument("--test-hooks", action="store_true", help=argparse.SUPPRESS)  # /state and /command on the input port
    p.set_defaults(func=run)


def _check_demos_root(root: Path) -> None:
    """A --demos-root that recording could never write to is refused now, not at the end of the
    first recorded round: its nearest existing folder must be a folder, and writable."""
    root = root.expanduser()  # (as the recorder reads it)
    at = root
    try:
        while not at.exists() and at != at.parent:
            at = at.parent
    except OSError as exc:  # a folder on the way that cannot be entered
        raise CliError(f"--demos-root {root}: cannot reach {at}: {exc.strerror}; give a folder you can write to") from None
    if not at.is_dir():
        raise CliError(f"--demos-root {root}: {at} is a file, not a folder; give a folder (it is created if missing)")
    if not os.access(at, os.W_OK | os.X_OK):
        raise CliError(f"--demos-root {root}: cannot write in {at}; give a folder you can write to")


def _check_address(host: str, port: int) -> None:
    """Bind to host:port once now; a failure is a one-line error with its real reason."""
    try:  # the same lookup a server does: an unknown name fails here, not as a "port in use"
        infos = socket.getaddrinfo(host, port, socket.AF_INET6 if ":" in host else socket.AF_UNSPEC,
                                   socket.SOCK_STREAM, 0, socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise CliError(f"--host {host}: unknown host ({exc.strerror})") from None
    family, _, _, _, addr = next((i for i in infos if i[0] == socket.AF_INET), infos[0])
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise CliError(f"port {port} on {host} is already in use; pick another with --port") from None
            if exc.errno == errno.EADDRNOTAVAIL:
                raise CliError(f"--host {host}: not an address of this machine; use 127.0.0.1, 0.0.0.0 "
                               "or one of its own addresses") from None
            raise CliError(f"cannot listen on {host} port {port}: {exc.strerror or exc}") from None


def _arenas_it_plays(spec: str, start_arena: str) -> tuple[str, ...]:
    """The arenas the bot ``spec`` builds for; none is an error with the start arena's reason."""
    from agents.specs import make_policy

    plays, reasons = [], {}
    for arena in ARENAS:
        try:
            make_policy(spec, arena)
            plays.append(arena)
        except Exception as exc:  # noqa: BLE001 - whatever it is, it is the reason it cannot play there
            reasons[arena] = exc
    if not plays:
        # a bot made for one arena fails the others on their shapes alone: the arena where it fails
        # for another reason (an SB3 algorithm the loader cannot rebuild) has the reason worth saying
        telling = [a for a, exc in reasons.items() if not _made_for_another_arena(exc)]
        where = start_arena if start_arena in telling or not telling else telling[0]
        raise CliError(f"--opponent {spec}: plays no arena; in {where}: {reasons[where]}")
    return tuple(plays)


def _made_for_another_arena(exc: Exception) -> bool:
    """Whether ``exc`` says only that a bot is shaped for another arena (its features, actions)."""
    from agents.checkpoint import OtherArenaError

    text = str(exc)
    return isinstance(exc, OtherArenaError) or "does not match" in text or "another arena" in text


def run(args: argparse.Namespace) -> int:
    # a tab's frame can be on its way while its page closes (a reload): viser then warns that
    # the update went to a closed connection, which is no fault and nothing a user can act on
    warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection", category=UserWarning)
    if not 0 < args.port < 65536:
        raise CliError(f"--port must be between 1 and 65535, got {args.port}")
    if args.best_of < 1:
        raise CliError(f"--best-of must be at least 1, got {args.best_of}")
    # with neither given, a tab reopens the arena and bot its browser last picked (a reload keeps them)
    restore_choices = args.arena is None and args.opponent is None
    opponents = args.opponent or ["heuristic:3"]
    if args.arena is not None:
        arena_class(args.arena)  # unknown arena: one-line error listing the valid ones
    # every bot named is listed in the arenas it can play (a sumo-only py: bot not under tank)
    listed = {spec: _arenas_it_plays(spec, args.arena or "tank") for spec in opponents}
    first = listed[opponents[0]]  # the bot new tabs meet must play the start arena
    if args.arena is None:  # tank, unless the first bot named plays only other arenas: then its first
        args.arena = "tank" if "tank" in first else first[0]
        if args.arena != "tank":
            print(f"playground serve: starting in {args.arena}, the arena {opponents[0]} plays (--arena picks another)",
                  flush=True)
    elif args.arena not in first:
        from agents.specs import make_policy

        try:  # (only for its reason)
            make_policy(opponents[0], args.arena)
        except Exception as exc:  # noqa: BLE001 - any reason it cannot: said in a line, with the arenas it plays
            raise CliError(f"--opponent {opponents[0]} cannot play {args.arena}: {first_line(exc)}; it "
                           f"plays {', '.join(first)}: start there with --arena {first[0]}") from None
    if args.demos_dir is not None:
        _check_demos_root(args.demos_dir)
    _check_address(args.host, args.port)

    from playground.store import Store, StoreError, default_db_path

    from playground.commands.eval import db_path

    try:
        db = db_path(args.db) if args.db is not None else default_db_path()
    except StoreError as exc:  # (the data folder cannot be made: a read-only home, say)
        raise CliError(str(exc)) from None
    try:
        db.parent.mkdir(parents=True, exist_ok=True)
        store = Store(db)
    except Exception as exc:
        raise CliError(f"cannot open the tallies database {db}: {exc}") from None

    import viser

    from playground.app import PlaygroundApp
    from playground.pilot import InputServer

    # 60 Hz loops share the GIL with viser's and the input server's threads: hand it over
    # every 1 ms instead of every 5 ms so a tick is not kept waiting behind serialisation
    sys.setswitchinterval(0.001)
    server = viser.ViserServer(host=args.host, port=args.port, label="Arena Playground", verbose=False)
    if server.get_port() != args.port:  # viser moves to the next free port on a race; we do not
        server.stop()
        store.close()
        raise CliError(f"port {args.port} on {args.host} is already in use; pick another with --port")
    app_ref: dict = {}
    inputs = InputServer(
        host=args.host,
        allowed_port=args.port,
        state_provider=(lambda: app_ref["app"].test_state()) if args.test_hooks else None,
        command_handler=(lambda q: app_ref["app"].test_command(q)) if args.test_hooks else None,
    )
    try:
        inputs.start()
    except Exception as exc:
        server.stop()
        store.close()
        raise CliError(f"cannot start the pilot input server on {args.host}: {exc}") from None
    app = PlaygroundApp(
        server, inputs, store, arena=args.arena, opponent=opponents[0], extra_opponents=listed,
        best_of=args.best_of, play_all=getattr(args, "play_all", False),
        rematch_on_key=not getattr(args, "rematch_by_button", False),
        round_seconds=args.round_seconds, countdown=args.countdown, result_seconds=args.result_seconds,
        demos_root=args.demos_dir, initial_replay=getattr(args, "replay", None),
        wait_for_input=not getattr(args, "start_at_once", False), restore_choices=restore_choices,
        lighting=getattr(args, "lighting", "auto"),
        stop_stuck_bots=getattr(args, "stop_stuck_bots", STOP_SECONDS), sides=getattr(args, "sides", None) or "swap",
        restore_sides=getattr(args, "sides", None) is None,
    )
    app_ref["app"] = app

    shown = "127.0.0.1" if args.host in ("0.0.0.0", "::") else args.host
    print(f"Arena Playground: open http://{shown}:{args.port}/ in a browser  (tallies: {db})", flush=True)
    if args.host in ("0.0.0.0", "::"):
        print(
            "warning: serving on every network interface; anyone who can reach this machine "
            "can play and read the tallies",
            file=sys.stderr, flush=True,
        )
    if args.test_hooks:
        import faulthandler

        faulthandler.register(signal.SIGUSR1)  # `kill -USR1 <pid>` dumps every thread's stack
        print(f"test hooks: http://127.0.0.1:{inputs.port}/state", flush=True)

    done = threading.Event()

    def stop(*_):
        done.set()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        while not done.wait(0.5):
            pass
    finally:
        app.close()  # rounds in progress are recorded as abandoned
        inputs.stop()
        server.stop()
        store.close()
        print("Arena Playground stopped", flush=True)
    return 0
