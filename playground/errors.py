"""Errors the CLI and UI report to the user in one line, without a traceback."""


class CliError(Exception):
    """A user mistake on the command line; the message says how to fix it."""
