"""Errors the CLI and UI report to the user in one line, without a traceback."""

import difflib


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
