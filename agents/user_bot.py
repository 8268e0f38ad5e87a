"""``py:``: a bot written in Python by the user, played like any other policy.

Spec forms:

- ``py:FILE.py``           the file's ``make_bot``
- ``py:FILE.py:NAME``      the file's ``NAME``
- ``py:package.module:NAME``  an importable module's ``NAME`` (``make_bot`` if left out)

``NAME`` is called with the arena's name (``"sumo"``) and returns the bot: any object with
``act(observation) -> controls`` and, optionally, ``reset(seed)``. A class is such a callable,
so ``class Bot: def __init__(self, arena): ...`` works as it stands. A file with no
``make_bot`` but a top-level ``act(observation)`` (and optionally ``reset(seed)``) is a bot too.
What a bot prints goes to stderr, so it never mixes into a command's output (``--json``). ``act`` gets the seat's
egocentric observation (``playground arenas ARENA`` lists its features) and returns either the
arena's controller vector or an ``int``, a row of its action table.

This runs the file's code, as ``python FILE.py`` would: that is the point, and why the web
UI offers a ``py:`` bot only when the server was started with it (``serve --opponent``).
Every mistake surfaces as a :class:`UserBotError` that names the spec and points at the
user's own line, never at ours.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
import threading
import traceback
from pathlib import Path

import numpy as np

from agents.bot_calls import OURS, installed_or_ours, prints_to_stderr, watched
from agents.policy import takes_an_argument
from agents.specs import PolicySpecError
from envs.controls import ControlError
from envs.registry import arena_class

DEFAULT_NAME = "make_bot"
# what a user's code may raise that is theirs to fix: anything but Ctrl-C (and SIGTERM's
# KeyboardInterrupt subclass); a sys.exit() in a bot must not end the server or a tab's loop
_USER_ERRORS = (Exception, SystemExit, GeneratorExit)
_LOADING = threading.RLock()  # one load at a time: loads share sys.path and sys.modules
KIND = "py"



_OBSERVATION_NAMES = {"obs", "observation", "observations", "features", "state"}


def _act_named_hint(factory, spec: str, name: str) -> str:
    """For ``py:FILE.py:act`` (a plain act function named as the bot): NAME is called with the
    arena's name to build the bot, so that act got a string; say how to name it instead."""
    import inspect

    if not inspect.isfunction(factory):
        return ""
    params = list(inspect.signature(factory).parameters)
    if name != "act" and not (params and params[0] in _OBSERVATION_NAMES):
        return ""
    if not spec.endswith(":" + name):  # the file's own make_bot (no :NAME given) takes an observation
        return (f"\n  ({name} is called once with the arena's name to build the bot, and it looks like an "
                f"act(observation) function: rename it act (a file's top-level act is a bot), or make it take "
                f"the arena's name and return the bot)")
    file = spec[:-(len(name) + 1)]
    return (f"\n  (py:...:{name} is called once with the arena's name to build the bot; {name} looks like an "
            f"act(observation) function. A file's top-level act, with no make_bot beside it, plays as {file}; "
            f"or return the function from a make_bot(arena))")

class UserBotError(PolicySpecError):
    """A ``py:`` bot that could not be loaded or that failed while playing; the message names
    the spec, says what went wrong and where in the user's file. (A PolicySpecError, so every
    place that reports a bad spec in a line reports this one too.)"""




def _user_frame_list(exc: BaseException, roots: tuple[str, ...]) -> list[traceback.FrameSummary]:
    return [f for f in traceback.extract_tb(exc.__traceback__)
            if f.filename.startswith(roots) and not f.filename.startswith(OURS)]


def _user_frames(exc: BaseException, roots: tuple[str, ...]) -> str:
    """The traceback lines that lie in the user's own files (``roots``), most recent last."""
    frames = _user_frame_list(exc, roots)
    return "".join(traceback.format_list(frames[-4:])).rstrip() if frames else ""


def _where(exc: BaseException, roots: tuple[str, ...]) -> str:
    """`` (mybot.py line 12)``: the user's innermost frame, or nothing."""
    frames = _user_frame_list(exc, roots)
    return f" ({Path(frames[-1].filename).name} line {frames[-1].lineno})" if frames else ""


def parse_spec(arg: str | None, spec: str) -> tuple[str, str, bool]:
    """``FILE.py[:NAME]`` or ``module[:NAME]`` -> (target, NAME, whether NAME was given)."""
    if not arg:
        raise PolicySpecError(f"{spec!r}: name a Python file or module, e.g. py:mybot.py or py:mybot.py:ChargeBot")
    target, sep, name = arg.rpartition(":")
    if not sep or not name.isidentifier():  # no NAME given (or the colon is part of the path)
        return arg, DEFAULT_NAME, False
    if not target:
        raise PolicySpecError(f"{spec!r}: name a Python file or module before ':{name}'")
    return target, name, True


def file_spec(path: Path, name: str, named: bool) -> str:
    """The one spec of a bot file (absolute path), however it was named: one entry in tallies and ladder."""
    return f"{KIND}:{path}" + (f":{name}" if named else "")


class UserBot:
    """A user's Python bot behind the Policy protocol: validates what it returns, turns its
    exceptions into :class:`UserBotError`, and can reload its code when it changed.

    A bot file's helpers (modules it imports from its own folder) belong to it: each load
    imports them afresh from that folder, so two bot folders with a ``helpers.py`` each get
    their own, and an edit to a helper reloads the bot like an edit to the file itself.
    """

    def __init__(self, arena: str, target: str, name: str, spec: str, explicit_name: bool = True):
        self.arena = arena
        self.target = target
        self.name = name
        self._cls = arena_class(arena)
        self._controller = self._cls.controller
        self._table = self._cls.actions.table
        self.spec = spec
        self.path = self._file_path()
        if self.path is not None:  # one name for one file wherever it was named from (tallies, ladder)
            self.spec = file_spec(self.path, name, explicit_name)
        self._roots = (str(self.path.parent) + "/",) if self.path is not None else ()
        self._sources: list[Path] = []  # the files the last load read: the bot file (or module) and its helpers
        self._stamp = None
        self.bot = self._build(self._load_factory())

    # -------------------------------------------------------------- loading
    def _file_path(self) -> Path | None:
        if not self.target.endswith(".py"):
            return None  # a module name
        path = Path(self.target).expanduser().resolve()
        if not path.is_file():
            raise UserBotError(f"{self.spec!r}: no such file {path}")
        return path

    def _stamps(self) -> tuple:
        out = []
        for path in self._sources:
            try:
                st = path.stat()
                out.append((str(path), st.st_mtime_ns, st.st_size))
            except OSError:
                out.append((str(path), None, None))
        return tuple(out)

    def _load_factory(self, reload: bool = False):
        with _LOADING:
            if self.path is not None:
                # its helpers import afresh, from its own folder (not another bot's); forgotten before
                # the look at what is loaded, so a helper of a name another bot's had counts as its own
                _forget_helpers()
            before = set(sys.modules)
            try:
                module = self._import_module(reload) if self.path is None else self._exec_file()
            except BaseException:  # (a load that fails or is stopped: its helpers are still forgotten next time)
                if self.path is not None:
                    _HELPERS.update(self._new_helpers(before, None))
                raise
            own = _module_file(module)
            helpers = {} if self.path is None else self._new_helpers(before, own)
            _HELPERS.update(helpers)
        self._sources = ([own] if own is not None else []) + sorted(set(helpers.values()))
        self._stamp = self._stamps()
        factory = getattr(module, self.name, None)
        if factory is None and self.name == DEFAULT_NAME and _own_function(module, "act"):
            return lambda arena: _FunctionBot(module.act, getattr(module, "reset", None))  # the file is the bot
        if self.path is None and callable(factory) and getattr(factory, "__module__", None) != module.__name__:
            # py:module:NAME builds the module's own bots, not whatever it imported (py:shutil:rmtree)
            raise UserBotError(f"{self.spec!r}: {self.name} is not defined in {self.target} (it comes from "
                               f"{getattr(factory, '__module__', '?')}); name a bot class or factory defined there")
        if not callable(factory):
            # the callables that could build a bot (act and reset are a bot's methods, not factories)
            mine = sorted(n for n, v in vars(module).items() if n not in ("act", "reset") and _own_function(module, n))
            where = self.path.name if self.path is not None else self.target
            what = "defines no" if factory is None else "has a non-callable"
            fixes = [f"name one of its callables that takes the arena's name "
                     f"({', '.join(f'{KIND}:{self.target}:{n}' for n in mine[:4])})" if mine else
                     f"add `def {self.name}(arena): ...` returning an object with act(observation)"]
            if self.name == DEFAULT_NAME:  # (a name given is what is called: a top-level act is not looked for)
                fixes.append("a top-level `def act(observation): ...`")
            hint = "; " + ", or ".join(fixes)
            raise UserBotError(f"{self.spec!r}: {where} {what} {self.name!r}{hint}")
        return factory

    def _new_helpers(self, before: set[str], own: Path | None) -> dict[str, Path]:
        """The modules of this bot's folder imported since ``before`` (its file ``own`` aside)."""
        return {n: f for n in set(sys.modules) - before
                if (f := _module_file(sys.modules.get(n))) is not None and _is_local(f, self.path.parent) and f != own}

    def _import_module(self, reload: bool):
        try:
            spec = importlib.util.find_spec(self.target)
        except (ImportError, ValueError):
            spec = None
        origin = Path(spec.origin).resolve() if spec is not None and spec.origin not in (None, "built-in", "frozen") else None
        if spec is not None and (origin is None or installed_or_ours(origin)):
            raise UserBotError(f"{self.spec!r}: {self.target} is part of Python, an installed package or the "
                               "playground itself, not a bot; name your own module (or a file: py:mybot.py)")
        if reload:  # the module's file changed: import it afresh (an earlier import is left alone otherwise)
            sys.modules.pop(self.target, None)
        try:
            with prints_to_stderr():
                module = importlib.import_module(self.target)
        except ModuleNotFoundError as exc:
            if exc.name and self.target.startswith(exc.name):
                raise UserBotError(f"{self.spec!r}: no module named {exc.name!r} (a file needs its .py suffix: "
                                   f"py:{self.target.replace('.', '/')}.py; a module must be importable: its folder "
                                   "on PYTHONPATH)") from None
            raise UserBotError(f"{self.spec!r}: importing {self.target} failed: {exc}") from None
        except _USER_ERRORS as exc:  # the user's import-time code can raise anything, sys.exit too
            raise UserBotError(f"{self.spec!r}: importing {self.target} raised {type(exc).__name__}: {exc}") from None
        file = getattr(module, "__file__", None)
        if file:
            self._roots = (str(Path(file).resolve().parent) + "/",)
        return module

    def _exec_file(self):
        path = self.path
        # a fresh module per load: a reload must not see the previous version's globals
        digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
        module_name = f"playground_user_bot_{digest}_{path.stem}"
        folder = path.parent
        if str(folder) in sys.path:
            sys.path.remove(str(folder))
        sys.path.insert(0, str(folder))  # first: its helpers next to it import, as with `python FILE.py`
        try:
            loader_spec = importlib.util.spec_from_file_location(module_name, path)
            module = importlib.util.module_from_spec(loader_spec)
            sys.modules[module_name] = module  # dataclasses and pickling look the module up by name
            with prints_to_stderr():  # its top-level code's prints too
                loader_spec.loader.exec_module(module)
        except SyntaxError as exc:
            sys.modules.pop(module_name, None)
            where = Path(exc.filename).name if exc.filename else path.name
            raise UserBotError(f"{self.spec!r}: {where} line {exc.lineno}: {exc.msg}") from None
        except _USER_ERRORS as exc:  # the file's top-level code can raise anything (argparse's sys.exit too)
            sys.modules.pop(module_name, None)
            raise UserBotError(f"{self.spec!r}: running {path.name} raised {type(exc).__name__}: {exc}"
                               f"{_where(exc, self._roots)}\n{_user_frames(exc, self._roots)}".rstrip()) from None
        return module

    def _build(self, factory):
        try:
            with prints_to_stderr():
                bot = factory(self.arena)
        except _USER_ERRORS as exc:
            raise UserBotError(f"{self.spec!r}: {self.name}({self.arena!r}) raised {type(exc).__name__}: {exc}"
                               f"{_where(exc, self._roots)}{_act_named_hint(factory, self.spec, self.name)}"
                               f"\n{_user_frames(exc, self._roots)}".rstrip()) from None
        if not callable(getattr(bot, "act", None)):
            if callable(bot) and not isinstance(bot, type):  # a plain function of the observation is a bot too
                return _FunctionBot(bot)
            raise UserBotError(f"{self.spec!r}: {self.name}({self.arena!r}) returned {type(bot).__name__}, which has "
                               f"no act(observation) method; return an object that has one (or a function of the "
                               f"observation){_act_named_hint(factory, self.spec, self.name)}")
        reset = getattr(bot, "reset", None)
        if reset is not None and not callable(reset):
            raise UserBotError(f"{self.spec!r}: the bot's reset is not a method")
        return bot

    def reload_if_changed(self) -> tuple[bool, str] | None:
        """Load the code again if the bot's file, a helper it imports from its folder, or (for
        ``py:module:NAME``) its module's file changed since the last load. The web UI calls
        this before each round; headless play never does, so a tournament plays one version.
        Returns None when nothing changed, else (reloaded, a line saying so or why the
        previous version plays on)."""
        stamp = self._stamps()
        if not self._sources or stamp == self._stamp:
            return None
        changed = [Path(a[0]).name for a, b in zip(stamp, self._stamp) if a != b] or [self._sources[0].name]
        what = ", ".join(changed[:3]) + " changed"
        previous = (self._sources, self._stamp)
        try:
            self.bot = self._build(self._load_factory(reload=True))
        except UserBotError as exc:
            self._sources, self._stamp = previous[0], stamp  # said once; the next edit tries again
            first = str(exc).splitlines()[0]
            return False, f"{what} but did not load, so its previous version plays on: {first}"
        return True, f"{what}: reloaded, the new version plays this round"

    # -------------------------------------------------------------- playing
    def reset(self, seed: int | None = None) -> None:
        reset = getattr(self.bot, "reset", None)
        if reset is None:
            return
        try:
            with prints_to_stderr(), watched(self.spec, "reset"):
                if takes_an_argument(reset):
                    reset(seed)
                else:
                    reset()
        except _USER_ERRORS as exc:
            raise UserBotError(self._failed("reset", exc)) from None

    def act(self, observation: np.ndarray) -> np.ndarray:
        try:
            with prints_to_stderr(), watched(self.spec, "act"):
                out = self.bot.act(observation)
        except _USER_ERRORS as exc:
            raise UserBotError(self._failed("act", exc)) from None
        if isinstance(out, np.ndarray) and out.ndim == 0:  # np.argmax(...) and friends: a 0-d array
            out = out.item()
        if isinstance(out, (int, np.integer)) and not isinstance(out, (bool, np.bool_)):
            if not 0 <= int(out) < len(self._table):
                raise UserBotError(f"{self.spec!r}: act returned action row {int(out)}, but {self.arena}'s action "
                                   f"table has rows 0..{len(self._table) - 1} (`playground arenas {self.arena}` lists them)")
            return self._table[int(out)]
        expected = (f"return {self._controller.size} numbers ({', '.join(self._controller.names)}) "
                    "or an int row of the action table")
        if out is None or isinstance(out, (bool, np.bool_, float, np.floating, str)):
            hint = "; an action row must be an int, e.g. int(...)" if isinstance(out, (float, np.floating)) else ""
            raise UserBotError(f"{self.spec!r}: act returned {type(out).__name__} {out!r}{hint}; {expected}")
        try:
            return self._controller.validate(out, f"{self.spec!r}: act's controls")
        except ControlError as exc:
            raise UserBotError(f"{exc}; {expected}") from None

    def _failed(self, method: str, exc: BaseException) -> str:
        return (f"{self.spec!r}: {method} raised {type(exc).__name__}: {exc}{_where(exc, self._roots)}\n"
                f"{_user_frames(exc, self._roots)}").rstrip()


class _FunctionBot:
    """A plain function of the observation (what ``make_bot`` returned, or the file's own
    top-level ``act``) is ``act``; a top-level ``reset`` comes along."""

    def __init__(self, fn, reset=None):
        self.act = fn
        if callable(reset):
            self.reset = reset


def _own_function(module, name: str) -> bool:
    v = getattr(module, name, None)
    return callable(v) and not name.startswith("_") and getattr(v, "__module__", None) == module.__name__


_HELPERS: dict[str, Path] = {}  # module name -> file, of the helpers bot files imported from their folders


def _module_file(module) -> Path | None:
    file = getattr(module, "__file__", None)
    return Path(file).resolve() if file else None


def _is_local(file: Path, folder: Path) -> bool:
    """A file in a bot's folder (or below it) that is the user's code."""
    return file.is_relative_to(folder) and not installed_or_ours(file)


def _forget_helpers() -> None:
    """Drop from ``sys.modules`` the helpers bot files imported (only those: a module the host
    program imported itself stays), so the next import finds this bot's own; bots already
    loaded keep the module objects they hold."""
    for name in list(_HELPERS):
        if _module_file(sys.modules.get(name)) == _HELPERS[name]:
            del sys.modules[name]


def user_bot_from_spec(arena: str, arg: str | None, spec: str) -> UserBot:
    """``SPEC_KINDS`` factory for ``py:FILE.py[:NAME]`` and ``py:module[:NAME]``."""
    target, name, named = parse_spec(arg, spec)
    return UserBot(arena, target, name, spec, explicit_name=named)
