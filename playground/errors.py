"""Errors the CLI and UI report to the user in one line, without a traceback."""

import difflib
import sys


class CliError(Exception):
    """A user mistake on the command line; the message says how to fix it."""


def did_you_mean(word: str, names) -> str:
    """``"; did you mean 'x'?"`` for the name nearest a mistyped ``word``, or "" if none is near."""
    near = difflib.get_close_matches(word, list(names), n=1)
    return f"; did you mean {near[0]!r}?" if near else ""


def first_line(exc: BaseException) -> str:
    """An error's first line for a one-line message; its kind when it says nothing (``raise RuntimeError()``)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def log(*parts, **kw) -> None:
    """``print`` for the server's own messages from its threads. It hands print ``sys.stdout``
    itself, which the call then holds: CPython 3.11's print writes through sys.stdout without a
    reference of its own, so a bot that swaps sys.stdout meanwhile could free it mid-write (a crash)."""
    print(*parts, file=sys.stdout, **kw)
