"""How to fix a command line that put the arena, or an option, where another command has it.

``eval``, ``tournament``, ``leaderboard``, ``train`` and ``arenas`` take the arena as their first
argument; ``match``, ``tallies``, ``bench``, ``serve`` and ``demos generate`` take it as ``--arena``.
Moving between them, people carry one habit into the other, so these hints name how this command
takes it and print the command line that does. They only add to an error already found (a parse
that failed, an arena that is not one), so a line argparse accepts is never refused here.
"""

from __future__ import annotations

import argparse
import difflib
import re
import shlex

from envs.registry import ARENAS
from playground.errors import CliError, did_you_mean


def unknown_arena(name: str) -> str:
    """The one wording of an unknown arena, for every command."""
    return f"unknown arena {name!r}; choose one of: {', '.join(ARENAS)}{did_you_mean(name, ARENAS)}"


def command_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The innermost (sub)parser that read ``args``: ``demos generate``'s, not ``demos``'."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            chosen = action.choices.get(getattr(args, action.dest, None))
            return parser if chosen is None else command_parser(chosen, args)
    return parser


def argument_indices(parser: argparse.ArgumentParser, tokens: list[str]) -> list[int]:
    """Indices of the tokens ``parser`` reads as arguments rather than as options or their values.
    Near enough for a hint: an option it does not know (or abbreviated) counts as a flag."""
    indices, i = [], 0
    while i < len(tokens):
        token = tokens[i]
        if token == "--":
            return indices + list(range(i + 1, len(tokens)))
        # (a mistyped option likely takes what the one it meant takes; --opt=value carries its own)
        action = parser._option_string_actions.get(token) or ("=" not in token and _nearest_option(parser, token) or None)
        if not token.startswith("-") or token == "-":
            indices.append(i)
        elif action is not None and action.nargs in ("+", "*"):
            while i + 1 < len(tokens) and not tokens[i + 1].startswith("-"):
                i += 1
        elif action is not None and action.nargs != 0:
            i += action.nargs if isinstance(action.nargs, int) else 1
        i += 1
    return indices


def _arena_action(parser: argparse.ArgumentParser) -> argparse.Action | None:
    return next((a for a in parser._actions if a.dest == "arena"), None)


def _name(parser: argparse.ArgumentParser) -> str:
    return parser.prog.split(" ", 1)[-1]  # "playground demos generate" -> "demos generate"


def _line(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    return f"{parser.prog} {shlex.join(tokens)}"


def takes_as_options(parser: argparse.ArgumentParser, what: str, *options: str) -> None:
    """Declare the options that stand, in order, for the arguments other commands take (match's
    --arena --p0 --p1 for eval's ARENA A B), so the hint rewrites all of them."""
    parser.arguments_as_options = (what, options)


def arena_form_hint(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    """`` (eval takes the arena as ...: CORRECTED LINE)`` when ``tokens`` give the arena in the
    form the other commands use, else ""."""
    action = _arena_action(parser)
    if action is None:
        return ""
    if not action.option_strings:
        return _arena_option_for_argument(parser, tokens) or _players_as_arguments(parser, tokens)
    if all(a.option_strings for a in parser._actions):  # with no arguments of its own, every word is a stray
        return _arguments_for_options(parser, tokens)
    return ""


def dash_value_hint(message: str, tokens: list[str]) -> str:
    """argparse reads ``--sprt -10,10``'s value as an option and says only "expected one
    argument": name the spelling that works."""
    found = re.match(r"argument (--[\w-]+)(?:/\S+)?: expected one argument", message)
    if not found:
        return ""
    option = found.group(1)
    at = next((i for i, t in enumerate(tokens) if t == option), None)
    if at is None or at + 1 >= len(tokens) or not re.fullmatch(r"-[\d.][^ ]*", tokens[at + 1]):
        return ""
    return f" (a value that starts with '-' goes after '=': {option}={tokens[at + 1]})"


def _nearest_option(parser: argparse.ArgumentParser, token: str) -> argparse.Action | None:
    """The option a mistyped ``--gmes`` (or ``--gmes=10``) most likely meant, if one is near."""
    if not token.startswith("--"):
        return None
    near = difflib.get_close_matches(token.partition("=")[0], [o for o in parser._option_string_actions
                                                               if o.startswith("--")], n=1, cutoff=0.7)
    return parser._option_string_actions[near[0]] if near else None


def unknown_options(parser: argparse.ArgumentParser, extra: list[str]) -> str:
    """``unrecognized arguments: --gmes 10; did you mean --games?``: the nearest option this
    command has for each mistyped one, since argparse names none."""
    pairs = []
    for token in extra:
        name = token.partition("=")[0]
        action = None if name in parser._option_string_actions else _nearest_option(parser, name)
        if action is not None:
            meant = difflib.get_close_matches(name, action.option_strings, n=1, cutoff=0) or action.option_strings
            pairs.append((name, meant[0]))
    if len(pairs) == 1:
        return f"; did you mean {pairs[0][1]}?"
    return f"; did you mean {', '.join(f'{meant} for {name}' for name, meant in pairs)}?" if pairs else ""


def _arena_option_for_argument(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    """eval's hint for ``eval --arena sumo A B``: the arena is its first argument."""
    at = next((i for i, t in enumerate(tokens) if t == "--arena" or t.startswith("--arena=")), None)
    if at is None:
        return ""
    said = f"{_name(parser)} takes the arena as its first argument, not as --arena"
    _, _, value = tokens[at].partition("=")
    rest = tokens[:at] + tokens[at + 1:]
    if not value and at < len(rest) and not rest[at].startswith("-"):
        value = rest.pop(at)
    return f" ({said}: {_line(parser, [value, *rest])})" if value else f" ({said})"


def _players_as_arguments(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    """eval's hint for ``eval sumo --p0 A --p1 B`` (match's form): the bots are its arguments."""
    given = {}
    rest = []
    it = iter(range(len(tokens)))
    for i in it:
        name, eq, value = tokens[i].partition("=")
        if name in ("--p0", "--p1") and name not in parser._option_string_actions:
            if not eq and i + 1 < len(tokens):
                value = tokens[next(it)]
            given[name] = value
        else:
            rest.append(tokens[i])
    if not given:
        return ""
    said = f"{_name(parser)} takes the two bots as its arguments A B, not as --p0 / --p1"
    if len(given) < 2 or not rest or rest[0] not in ARENAS:
        return f" ({said})"
    return f" ({said}: {_line(parser, [rest[0], given['--p0'], given['--p1'], *rest[1:]])})"


def _arguments_for_options(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    """match's hint for ``match sumo A B``: the arena (and players) are options."""
    strays = argument_indices(parser, tokens)
    if not strays:
        return ""
    declared = getattr(parser, "arguments_as_options", None)
    if declared is None and tokens[strays[0]] not in ARENAS:  # a stray word that is no arena: some other slip
        return ""
    what, options = declared or ("the arena", ("--arena",))
    if all(o in tokens for o in options):  # the form is right: the stray word is some other slip
        return ""
    said = f"{_name(parser)} takes {what} as {'options' if len(options) > 1 else 'an option'}"
    if tokens[strays[0]] not in ARENAS or len(strays) > len(options):  # no line to build: the form alone
        return f" ({said}: {_usage(parser, options)})"
    pairs = [part for option, i in zip(options, strays) for part in (option, tokens[i])]
    rest = [t for i, t in enumerate(tokens) if i not in strays]
    return f" ({said}: {_line(parser, [*pairs, *rest])})"


def _usage(parser: argparse.ArgumentParser, options: tuple[str, ...]) -> str:
    """``--arena ARENA --p0 SPEC``: the options with their metavars, as --help shows them."""
    actions = parser._option_string_actions
    return " ".join(f"{o} {actions[o].metavar or actions[o].dest.upper()}" for o in options)


def check_arenas(parser: argparse.ArgumentParser, tokens: list[str], args: argparse.Namespace) -> None:
    """Refuse an unknown arena in one line; when the first argument is not an arena but a later
    one is (``eval random heuristic:1 sumo``), say the arena comes first and show that line."""
    action = _arena_action(parser)
    given = getattr(args, "arena", None) if action is not None else None
    for name in given if isinstance(given, list) else [given]:  # (bench's --arena repeats)
        if name is None or name in ARENAS:
            continue
        if not action.option_strings:
            reordered = _arena_first(tokens, argument_indices(parser, tokens))
            if reordered:
                raise CliError(f"{name!r} is not an arena; the arena comes first: {_line(parser, reordered)}")
        raise CliError(unknown_arena(name))


def _arena_first(tokens: list[str], arguments: list[int]) -> list[str] | None:
    """``tokens`` with the first argument that names an arena moved to the first argument's place."""
    later = next((i for i in arguments[1:] if tokens[i] in ARENAS), None)
    if later is None:
        return None
    rest = tokens[:later] + tokens[later + 1:]
    return rest[:arguments[0]] + [tokens[later]] + rest[arguments[0]:]


def arena_as_command(parser: argparse.ArgumentParser, tokens: list[str]) -> str:
    """``playground sumo`` names an arena where the command goes: say it is one, with the line
    that plays it in the browser when the rest are serve's options, else where the command goes
    (``playground tank dqn`` is ``playground train tank dqn``)."""
    at = next(i for i, t in enumerate(tokens) if t in ARENAS)
    arena, rest = tokens[at], tokens[:at] + tokens[at + 1:]
    said = f"; {arena!r} is an arena, not a command"
    serve = subcommand(parser, ["serve"])
    words = [rest[i] for i in argument_indices(serve, rest)]  # what serve would not take as its options
    if serve is not parser and not words:
        return f"{said}: to play it in the browser, playground {shlex.join(['serve', '--arena', arena, *rest])}"
    from playground.commands.train import TRAINERS

    if words and words[0] in TRAINERS:
        return f"{said}: to train a bot there, playground {shlex.join(['train', arena, *rest])}"
    return (f"{said}: the command comes first (eval, tournament, leaderboard, train and arenas then take the arena, "
            f"e.g. playground eval {arena} A B; serve, match, tallies and bench take --arena {arena})")


def subcommand(parser: argparse.ArgumentParser, names: list[str]) -> argparse.ArgumentParser:
    """The parser of the (nested) command ``names`` begins with: ``blind report``'s for
    ``["blind", "report", "--db", "X"]``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and names and names[0] in action.choices:
            return subcommand(action.choices[names[0]], names[1:])
    return parser


def command_after_options(parser: argparse.ArgumentParser, fallback: argparse.ArgumentParser,
                          argv: list[str]) -> int | None:
    """Where ``argv`` names a command after options (``--db X tallies``), or None. ``fallback``
    is the command a line of options alone runs (serve, which takes no arguments), read so that an
    option's value is not taken for a command."""
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    return next((i for i in argument_indices(fallback, argv) if argv[i] in commands), None)


def options_go_after(command: argparse.ArgumentParser, argv: list[str], at: int) -> str:
    """``--db goes after the command: playground tallies --db X`` for ``argv`` naming ``command``
    at ``at``; no line to copy when the command has no such option (it would fail again)."""
    options = [t.partition("=")[0] for t in argv[:at] if t.startswith("-")]
    said = f"{_and(options)} {'goes' if len(options) == 1 else 'go'} after the command"
    unknown = [o for o in options if o not in command._option_string_actions]
    if unknown:
        return f"{said}, and {_name(command)} has no {_and(unknown)}"
    return f"{said}: playground {shlex.join(argv[at:] + argv[:at])}"


def _and(words: list[str]) -> str:
    return " and ".join(filter(None, [", ".join(words[:-1]), words[-1]]))
