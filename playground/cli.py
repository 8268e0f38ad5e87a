"""``playground``: the command line. With no subcommand it serves the web UI."""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import pkgutil
import re
import signal
import sys
import threading
import traceback
import warnings

import playground.commands
from playground import usage_hints
from playground.errors import CliError, did_you_mean
from agents.interrupts import redelivered_interrupts
from agents.specs import PolicySpecError
from envs.controls import ControlError
from envs.registry import ARENAS, UnknownArenaError
from playground.store import StoreError

DESCRIPTION = """\
Arena Playground: pilot an agent in a physics arena against scripted or trained bots,
record demonstrations, train bots, and evaluate them head to head.

Run with no subcommand to start the web UI (same as `playground serve`).

Exit codes:
  0    success
  2    a usage error or a bot's own error (the message says what to fix)
  70   an internal error
  130  interrupted by Ctrl-C, 143 stopped by SIGTERM (`kill`, `timeout`, `docker stop`); either
       way what was finished is kept: a training run's best checkpoint, an evaluation's or a
       tournament's games. `serve` exits 0 instead: Ctrl-C and SIGTERM are how it is stopped,
       and service managers expect 0.
  141  its output pipe closed (`| head`) before it finished; commands that only print what is
       stored (arenas, tallies, leaderboard, demos list / show, blind report) exit 0 then
  1, 3 `playground eval --sprt`: H0 accepted, inconclusive; `playground demos delete`: 1 when
       you answer no."""

INTERNAL_ERROR = 70
INTERRUPTED, TERMINATED, HUNG_UP = 130, 143, 129  # 128 + SIGINT, SIGTERM, SIGHUP
BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell reports for a program whose reader left


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C's KeyboardInterrupt would be: every command already stops
    cleanly on Ctrl-C (keeping what it finished), and ``kill`` deserves the same."""


class HungUp(Terminated):
    """SIGHUP: the terminal closed (an SSH session dropped). A stop like SIGTERM's, so what is
    finished is kept; what would go to the gone terminal goes nowhere, a file or pipe still gets it."""


class Parser(argparse.ArgumentParser):
    """Usage errors in two lines (what is wrong, where the help is), not the whole usage block:
    ``playground train``'s usage alone runs to forty lines and buries the one that matters."""

    tokens: list[str] = []  # what this parser was last given: the hints rebuild the line from it

    def __init__(self, *args, allow_abbrev: bool = False, **kwargs):
        # no abbreviations: `--game 4` read as --games today would change meaning the day an
        # option --game-* is added, so an unknown option is refused (with the nearest one named)
        super().__init__(*args, allow_abbrev=allow_abbrev, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        self.tokens = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str):
        choices = re.match(r"argument \S+: invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if choices and choices.group(1) in ARENAS and self.prog == "playground":  # `playground sumo`
            message += usage_hints.arena_as_command(self, self.tokens)
        elif choices:  # a mistyped command: suggest the nearest
            message += did_you_mean(choices.group(1), [c.strip(" '") for c in choices.group(2).split(",")])
        message += usage_hints.dash_value_hint(message, self.tokens)  # `--sprt -10,10`
        message += usage_hints.arena_form_hint(self, self.tokens)  # eval's arena form in match, or back
        self.exit(2, f"{self.prog}: error: {message}\n  (`{self.prog} --help` lists every option)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="playground", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for info in sorted(pkgutil.iter_modules(playground.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"playground.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        # options alone run serve; options before a command were meant for that command
        at = usage_hints.command_after_options(parser, commands.get("serve", parser), argv)
        if at is not None:
            command = usage_hints.subcommand(parser, argv[at:])
            command.error(usage_hints.options_go_after(command, argv, at))
        argv = ["serve", *argv] if "serve" in commands else argv
    args, extra = parser.parse_known_args(argv)
    used = usage_hints.command_parser(parser, args)  # demos generate's parser, not demos'
    if extra:  # said by the command's own parser, so the hint names the help that lists its options
        used.error(f"unrecognized arguments: {' '.join(extra)}{usage_hints.unknown_options(used, extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    if getattr(args, "mute_bots", False):  # (match, eval, tournament, serve: set before any bot is built)
        from agents.bot_calls import mute_bot_prints

        mute_bot_prints()

    def one_line(message, category, filename, lineno, file=None, line=None):
        # a warning is for the user: say it in a line, without the library source line under it
        print(f"playground {args.command}: warning: {message}", file=sys.stderr if file is None else file)

    stopped_by: list[type] = []  # the interrupt a command caught and returned 130 for

    def stop_on_sigterm(_signum, _frame):
        stopped_by.append(Terminated)
        raise Terminated()

    def stop_on_hangup(_signum, _frame):
        for stream in (sys.stdout, sys.stderr):  # a write to the closed terminal would fail the stop itself
            try:
                on_terminal = os.isatty(stream.fileno())
                stream.flush()
            except (OSError, ValueError):
                on_terminal = True
            if on_terminal:  # (a file or a pipe still takes the report: `eval ... > report.txt`)
                _quiet(stream)
        stopped_by.append(HungUp)
        raise HungUp()

    # (``serve`` installs its own stop instead; a caller off the main thread keeps its own handling)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, stop_on_sigterm) if main_thread else None
    # (under nohup SIGHUP is ignored, and stays so)
    hangup = main_thread and signal.getsignal(signal.SIGHUP) is signal.SIG_DFL
    previous_hup = signal.signal(signal.SIGHUP, stop_on_hangup) if hangup else None
    try:
        with warnings.catch_warnings(), redelivered_interrupts(Terminated):  # no Ctrl-C lost in a pymunk finalizer
            warnings.showwarning = one_line
            usage_hints.check_arenas(used, used.tokens, args)  # one wording for every command, before any work
            code = int(args.func(args) or 0)
            return _stop_code(stopped_by) if code == INTERRUPTED and stopped_by else code
    except (CliError, UnknownArenaError, PolicySpecError, ControlError, StoreError) as exc:
        print(f"playground {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a command may catch the Terminated and raise a plain one of its own
        print(f"playground {args.command}: {'terminated' if stopped_by else 'interrupted'}", file=sys.stderr)
        return _stop_code(stopped_by) if stopped_by else INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        if HungUp in stopped_by:  # (a pipe's reader went with the terminal: `| tee` over SSH; the games are kept)
            _quiet(sys.stderr)
            return HUNG_UP
        if _only_reads(args):  # `playground demos show ID | head`: the reader left, which is no error
            return 0
        # a training run or evaluation cut off by its reader stopped half done: no success to report
        try:
            print(f"playground {args.command}: stopped: the program reading its output (| head?) closed the pipe, "
                  f"so it did not finish", file=sys.stderr, flush=True)
        except BrokenPipeError:  # `2>&1 | head`: stderr went with it (its progress lines were what broke)
            _quiet(sys.stderr)
        return BROKEN_PIPE
    except OSError as exc:
        if exc.errno not in _DISK_ERRORS:
            return _internal_error(args)
        # the machine's state, not a bug: a read-only or full disk, a folder one may not write
        where = f" {exc.filename}" if exc.filename else ""
        print(f"playground {args.command}: error: cannot use{where}: {exc.strerror or exc} "
              f"({_DISK_ERRORS[exc.errno]})", file=sys.stderr)
        return 2
    except Exception:  # a bug, not a user mistake: keep the traceback, but don't exit 1 (SPRT's "H0")
        return _internal_error(args)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
        if hangup:
            signal.signal(signal.SIGHUP, previous_hup)
        try:  # what is still buffered goes now, where a closed pipe can be caught (not at exit)
            sys.stdout.flush()
        except BrokenPipeError:
            _quiet_stdout()


_DISK_ERRORS = {
    errno.EROFS: "a read-only file system: give a writable place (--db, --out, --root, or XDG_DATA_HOME)",
    errno.ENOSPC: "the disk is full: free some space and run it again",
    errno.EDQUOT: "the disk quota is used up: free some space and run it again",
    errno.EACCES: "no permission there: give a place you may use",
}


def _internal_error(args: argparse.Namespace) -> int:
    traceback.print_exc()
    print(f"playground {args.command}: internal error (exit 70); please report it with the traceback above",
          file=sys.stderr)
    return INTERNAL_ERROR


def _stop_code(stopped_by: list[type]) -> int:
    return HUNG_UP if HungUp in stopped_by else TERMINATED


def _only_reads(args: argparse.Namespace) -> bool:
    """The command prints what is stored and changes nothing, so a reader may stop it early."""
    if args.command in ("arenas", "tallies", "leaderboard"):
        return True
    return (args.command, getattr(args, "demos_command", None) or getattr(args, "blind_command", None)) in (
        ("demos", "list"), ("demos", "show"), ("blind", "report"))


def _quiet_stdout() -> None:
    """Point stdout at /dev/null: the interpreter's exit flush must not fail on a closed pipe again."""
    _quiet(sys.stdout)


def _quiet(stream) -> None:
    os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())


if __name__ == "__main__":
    sys.exit(main())
