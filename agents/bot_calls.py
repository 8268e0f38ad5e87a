"""Around each call into a user's ``py:`` bot: whose code a frame is, where its prints go,
and a watch that names a call that does not return.

- ``is_users_code`` / ``stuck_at``: a traceback frame is the user's when it is neither ours
  nor Python's or an installed package's; the line a stuck call is on is the user's innermost.
- ``prints_to_stderr``: what a bot prints goes to stderr, so a command's output (``--json``)
  stays what it promises. Thread-safe: other threads' prints stay on stdout.
- ``watched`` / ``watch_stuck_bots``: Python cannot stop a call from outside; the command
  line (and its worker processes) says which bot is stuck where, as the web UI's
  ``playground.stall_watch`` does for a tab.
"""

from __future__ import annotations

import os
import sys
import sysconfig
import threading
import time
import traceback
from pathlib import Path

from envs.arena import DECISION_INTERVAL, PHYSICS_DT

# our own packages: their frames are never "the user's line", even for a bot kept in the repository
OURS = tuple(str(Path(__file__).resolve().parent.parent / d) + "/" for d in ("agents", "envs", "playground"))
_INSTALLED = tuple({p for key in ("stdlib", "platstdlib", "purelib", "platlib")
                    if (p := sysconfig.get_paths().get(key))} | {sys.base_prefix + "/lib", sys.prefix + "/lib"})
WATCH_THREAD = "stuck-bot-watch"  # (playground.evaluate's fork check does not count it)


def installed_or_ours(file: Path | str) -> bool:
    """Python's own library, an installed package, or the playground: never a user's bot code."""
    text = str(file)
    return ("site-packages" in text or "dist-packages" in text or "/lib/python3." in text
            or text.startswith(OURS) or text.startswith(_INSTALLED))


def is_users_code(filename: str) -> bool:
    """A traceback frame's file that the user wrote (not ours, not installed, not ``<string>``)."""
    return not filename.startswith("<") and not installed_or_ours(filename)


def stuck_at(stack: list[traceback.FrameSummary]) -> str:
    """``mybot.py line 12 (act)``: the user's innermost frame, else the innermost of all."""
    users = [f for f in stack if is_users_code(f.filename)]
    f = (users or stack or [None])[-1]
    return "an unknown place" if f is None else f"{Path(f.filename).name} line {f.lineno} ({f.name})"


# ---------------------------------------------------------------------- a bot's prints
MUTE_ENV = "PLAYGROUND_MUTE_BOTS"  # set (``--mute-bots``): bots' prints are dropped, in worker processes too


def mute_bot_prints() -> None:
    """Drop what bots print from here on, in this process and the workers it starts (a class's
    chatty bot buried a tournament's progress under 3,000 lines)."""
    os.environ[MUTE_ENV] = "1"


class _Dropped:
    def write(self, text):
        return len(text)

    def writelines(self, lines):
        pass


_DROPPED = _Dropped()


class _StdoutRouter:
    """Stands in for sys.stdout while bots run: what a bot's own call writes (its thread is
    inside ``prints_to_stderr``) goes to stderr (or nowhere, muted), anything else to the
    stream it replaced."""

    def __init__(self, real):
        self.real = real

    def _target(self):
        if not getattr(_IN_BOT, "depth", 0):
            return self.real
        return _DROPPED if os.environ.get(MUTE_ENV) else sys.stderr

    def write(self, text):
        return self._target().write(text)

    def writelines(self, lines):
        return self._target().writelines(lines)

    def __getattr__(self, name):  # flush, fileno, encoding, isatty...: the real stream's
        return getattr(self.real, name)


_IN_BOT = threading.local()
_ROUTING = threading.Lock()
_routed = 0  # bot calls under way in every thread: the router stays while any is
# one router per stream it stood in for, kept for good: CPython 3.11's print() holds sys.stdout
# without a reference of its own while it writes, so a router swapped out (a bot's call ending)
# while another thread prints through it must never be freed. Freed, it crashed the server (a
# segfault in the stall watch's print as a stopped bot's call ended).
_ROUTERS: dict[int, _StdoutRouter] = {}


def _router_for(real) -> _StdoutRouter:
    router = _ROUTERS.get(id(real))  # (the router holds ``real``, so its id is not reused)
    if router is None:
        router = _ROUTERS[id(real)] = _StdoutRouter(real)
    return router


class prints_to_stderr:
    """``with prints_to_stderr():`` a bot's call, so its print() does not land in stdout.
    The router is installed around the first call under way and removed after the last
    (never when someone else has replaced sys.stdout meanwhile)."""

    def __enter__(self):
        global _routed
        with _ROUTING:
            if _routed == 0 and not isinstance(sys.stdout, _StdoutRouter):
                sys.stdout = _router_for(sys.stdout)
            _routed += 1
        _IN_BOT.depth = getattr(_IN_BOT, "depth", 0) + 1
        return self

    def __exit__(self, *exc):
        _IN_BOT.depth -= 1
        _unroute(1)
        return False


def _unroute(calls: int) -> None:
    """``calls`` bot calls are over: the router goes once none is under way in any thread."""
    global _routed
    with _ROUTING:
        _routed = max(0, _routed - calls)
        if _routed == 0 and isinstance(sys.stdout, _StdoutRouter):
            sys.stdout = sys.stdout.real


def print_depth() -> int:
    """How many ``prints_to_stderr`` blocks this thread is inside."""
    return getattr(_IN_BOT, "depth", 0)


def repair_after_stop(depth: int) -> None:
    """A stop raised in a bot's call (``agents.stoppable_calls``) can go off inside the wrappers
    around it, skipping the end of their exits: put this thread's routing back to ``depth`` (what
    it was before the call) and forget its call as under way."""
    extra = print_depth() - depth
    if extra > 0:
        _IN_BOT.depth = depth
        _unroute(extra)
    _BUSY.pop(threading.get_ident(), None)


# ---------------------------------------------------------------------- a call that does not return
_BUSY: dict[int, tuple[str, str, float]] = {}  # thread id -> (spec, method, since) of a bot call under way
_watching_pid: int | None = None  # the process whose watch runs (a forked worker starts its own)
_clock_limit: float | None = None  # a move clock's limit while one runs (agents.move_clock): it stops the call


def set_clock_limit(seconds: float | None) -> None:
    global _clock_limit
    _clock_limit = seconds


DECISION_SECONDS = DECISION_INTERVAL * PHYSICS_DT
SLOW_CALL_SECONDS = 0.25  # an act this slow makes a game of thousands of decisions take many minutes
_told_slow: set[str] = set()  # specs whose slowness was said (once per process)


class watched:
    """Marks a bot's call as under way in this thread, for ``watch_stuck_bots``; where that
    watch runs (headless commands), a first ``act`` slower than ``SLOW_CALL_SECONDS`` is said
    once, so a slow bot is not taken for a hang."""

    def __init__(self, spec: str, method: str):
        self.spec, self.method = spec, method

    def __enter__(self):
        _BUSY[threading.get_ident()] = (self.spec, self.method, time.monotonic())

    def __exit__(self, *exc):
        busy = _BUSY.pop(threading.get_ident(), None)
        took = time.monotonic() - busy[2] if busy else 0.0
        if (exc[0] is None and took > SLOW_CALL_SECONDS and self.method == "act" and _watching_pid == os.getpid()
                and self.spec not in _told_slow):  # (a call that returned: not one stopped, stuck or raising)
            _told_slow.add(self.spec)
            stop = ("" if _clock_limit is not None else
                    "; --move-time S makes a decision slower than S lose its game")
            print(f"\nplayground: {self.spec}: one decision took {took:.2f} s, and a game is a decision every "
                  f"{DECISION_SECONDS:.3f} s of play (a 60 s round: {round(60 / DECISION_SECONDS):,}), so its games "
                  f"will take a while{stop}", file=sys.stderr, flush=True)
        return False


def watch_stuck_bots(seconds: float = 3.0, period: float = 0.5) -> None:
    """Say on stderr, once per call, when a ``py:`` bot's act or reset has run for more than
    ``seconds``, naming the line of the bot's file it is on. Starts once per process."""
    global _watching_pid
    if _watching_pid == os.getpid():
        return
    _watching_pid = os.getpid()

    def run():
        told: set[tuple[int, float]] = set()
        while True:
            time.sleep(period)
            now = time.monotonic()
            for tid, (spec, method, since) in list(_BUSY.items()):
                if now - since < seconds or (tid, since) in told:
                    continue
                told.add((tid, since))
                frame = sys._current_frames().get(tid)
                where = stuck_at(traceback.extract_stack(frame)) if frame is not None else "an unknown place"
                # (a new line first: a progress bar may be on this one)
                limit = _clock_limit
                stop = (f"the move clock stops it at {limit:g} s (--move-time)" if limit is not None
                        else "Python cannot stop it: Ctrl-C ends the run, and --move-time S would stop it")
                print(f"\nplayground: {spec}: {method} has run for more than {seconds:g} s, in {where}, and may "
                      f"never return (an endless loop?); {stop}", file=sys.stderr, flush=True)

    threading.Thread(target=run, name=WATCH_THREAD, daemon=True).start()
