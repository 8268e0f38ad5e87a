"""The one store: a SQLite file holding every round people play and every headless game.

Rounds from the web UI (``record_round``), head-to-head evaluations and tournaments
(``record_game`` / ``record_games``) land in the same ``games`` table, so a tally reads the
same way whoever played.

Schema (``PRAGMA user_version`` = ``SCHEMA_VERSION``; 2 renamed the shipped bots, stored by
their absolute path before, to ``static/bots/NAME``: one name in every checkout)
    ``players``   people who pilot in the UI, by name
    ``policies``  policy specs that have played (``random``, ``heuristic:3``, checkpoints)
    ``matches``   a session of rounds or one eval / tournament run: arena, both sides, source
    ``games``     one row per round: arena, side A and side B (name + kind 'player'|'policy'),
                  the seat A sat in, outcome **from A's view** ('win'|'draw'|'loss'|'abandoned'),
                  seed, physics steps, end cause, source ('ui'|'eval'|'tournament'), time,
                  and ``a_version`` / ``b_version``: the digest of a file-backed bot's file as it
                  played (``playground.bot_versions``; NULL for people, built-ins and older rows).
                  A tally counts a file bot's games of the file as it is now; those of an earlier
                  version are listed, not counted, as abandoned rounds are. ``conditions``: ''
                  for the arena's own, else what changed the game (``playground.conditions``:
                  "time_limit=15", a move clock); a tally counts one conditions text at a time.
    ``blind_sessions``  a blind session (``playground.blind``): player, arena, seed, rounds per
                  opponent, the reveal (label -> true entry, JSON), the schedule (JSON list) and
                  how it ended: ``state`` 'complete'|'stopped'|'abandoned' and ``ended_at``
                  (NULL while it runs, or if the process died; added to older files on open)
    ``blind_rounds``    one row per finished blind round: the label shown, the truth (kind
                  'bot'|'human' and name), the ``games`` row of the round (which flags that
                  game as blind), the outcome and the player's guess ('human'|'bot', NULL
                  until answered)
    ``blind_games``     every ``games`` row written during a blind session (abandoned rounds and
                  each person's own row too), so "played blind" is a join, whatever the outcome

A tally for (X, arena, Y) counts games where X was side A against Y and, flipped, games
where Y was side A against X. Names are matched as given, whatever their kind.

Threads: one connection guarded by a lock (the web UI calls from several threads); the file
is in WAL mode with a busy timeout, so a CLI run and the UI can share it.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from playground.bot_versions import file_version
from playground.processes import alive
from playground.stats import wilson_interval

if TYPE_CHECKING:  # pragma: no cover
    from agents.play import GameResult

SCHEMA_VERSION = 2
OUTCOMES = ("win", "draw", "loss", "abandoned")
SOURCES = ("ui", "eval", "tournament")
HUMAN_PREFIX = "human:"  # an opponent named "human:NAME" is the person NAME, not a policy
FEW_GAMES = 10  # below this a tally is flagged as thin
_FLIP = {"win": "loss", "loss": "win", "draw": "draw", "abandoned": "abandoned"}
NOW = object()  # a version argument left out: the file's digest as it is now
EARLIER_VERSION = "earlier version"  # as read: a game of a file bot whose file has changed since
OTHER_CONDITIONS = "other conditions"  # as read: a game played under conditions other than those asked for
_LETTER = {"win": "W", "draw": "D", "loss": "L"}

_SCHEMA = """
CREATE TABLE IF NOT EXISTS players (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS policies (
    id INTEGER PRIMARY KEY,
    spec TEXT NOT NULL UNIQUE,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS matches (
    id TEXT PRIMARY KEY,
    arena TEXT NOT NULL,
    a_name TEXT NOT NULL,
    b_name TEXT NOT NULL,
    source TEXT NOT NULL,
    created_at REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS games (
    id INTEGER PRIMARY KEY,
    match_id TEXT REFERENCES matches(id),
    arena TEXT NOT NULL,
    a_name TEXT NOT NULL,
    a_kind TEXT NOT NULL CHECK (a_kind IN ('player', 'policy')),
    b_name TEXT NOT NULL,
    b_kind TEXT NOT NULL CHECK (b_kind IN ('player', 'policy')),
    a_seat INTEGER NOT NULL CHECK (a_seat IN (0, 1)),
    outcome TEXT NOT NULL CHECK (outcome IN ('win', 'draw', 'loss', 'abandoned')),
    seed INTEGER,
    steps INTEGER NOT NULL DEFAULT 0,
    end_cause TEXT NOT NULL DEFAULT '',
    source TEXT NOT NULL,
    created_at REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS games_by_a ON games (a_name, arena, b_name);
CREATE INDEX IF NOT EXISTS games_by_b ON games (b_name, arena, a_name);
CREATE TABLE IF NOT EXISTS blind_sessions (
    id TEXT PRIMARY KEY,
    player TEXT NOT NULL,
    arena TEXT NOT NULL,
    seed INTEGER NOT NULL,
    rounds_per_opponent INTEGER NOT NULL,
    reveal TEXT NOT NULL,
    schedule TEXT NOT NULL,
    created_at REAL NOT NULL,
    ended_at REAL,
    state TEXT CHECK (state IS NULL OR state IN ('complete', 'stopped', 'abandoned'))
);
CREATE TABLE IF NOT EXISTS blind_rounds (
    id INTEGER PRIMARY KEY,
    blind_id TEXT NOT NULL REFERENCES blind_sessions(id),
    round INTEGER NOT NULL,
    player TEXT NOT NULL,
    label TEXT NOT NULL,
    truth_kind TEXT NOT NULL CHECK (truth_kind IN ('bot', 'human')),
    truth_name TEXT NOT NULL,
    game_id INTEGER REFERENCES games(id),
    outcome TEXT NOT NULL CHECK (outcome IN ('win', 'draw', 'loss')),
    guess TEXT CHECK (guess IS NULL OR guess IN ('human', 'bot')),
    created_at REAL NOT NULL,
    answered_at REAL,
    UNIQUE (blind_id, round)
);
CREATE TABLE IF NOT EXISTS blind_games (
    blind_id TEXT NOT NULL REFERENCES blind_sessions(id),
    game_id INTEGER NOT NULL REFERENCES games(id),
    PRIMARY KEY (blind_id, game_id)
);
CREATE TABLE IF NOT EXISTS seed_claims (
    arena TEXT NOT NULL,
    a_name TEXT NOT NULL,
    b_name TEXT NOT NULL,
    conditions TEXT NOT NULL DEFAULT '',
    first INTEGER NOT NULL,
    last INTEGER NOT NULL,
    pid INTEGER NOT NULL,
    claimed_at REAL NOT NULL
);
"""
CLAIM_HOURS = 24.0  # a seed claim older than this is stale, its process alive or not (a reused pid)
# columns added after a table first shipped: (table, column, declaration), added to older files on open
_ADDED_COLUMNS = (
    ("blind_sessions", "ended_at", "REAL"),
    ("blind_sessions", "state", "TEXT CHECK (state IS NULL OR state IN ('complete', 'stopped', 'abandoned'))"),
    ("games", "a_version", "TEXT"),
    ("games", "b_version", "TEXT"),
    ("games", "conditions", "TEXT NOT NULL DEFAULT ''"),
    ("matches", "best_of", "INTEGER"),  # a web UI series' planned length (NULL: an eval run, a blind session)
    ("matches", "play_all", "INTEGER"),  # 1: every one of best_of rounds is played (a fixed series)
)


def shipped_bot_name(name: str, shipped: set[str]) -> str:
    """A stored schema-1 name as its canonical spec, whatever the working folder:
    - one of the ``shipped`` bots (``static/bots/``-relative file names) in any checkout,
      absolute (``/old/checkout/static/bots/x``) or as the CLI stored it (``./static/bots/x``),
      is ``static/bots/x``; a file still at that absolute path that differs from ours (a
      retrained bot in another checkout, a project's own ``static/bots``) is another bot;
    - another absolute path to a file that exists is that file's canonical spec;
    - a kind prefix stays only where it changes how the bot plays (``dqn:`` on a greedy net goes);
    - anything else (a relative path from an unknown folder, a built-in) as it is."""
    from agents.specs import FILE_KINDS, SHIPPED_BOTS, SHIPPED_PREFIX, canonical_spec, kind_prefix

    kind, sep, rest = name.partition(":")
    prefix, path = (kind + sep, rest) if sep and kind in FILE_KINDS else ("", name)
    there = Path(path)
    if SHIPPED_PREFIX in path:
        head, _, tail = path.rpartition(SHIPPED_PREFIX)
        ours = SHIPPED_BOTS / tail
        if tail in shipped and (head in ("", "./") or (there.is_absolute() and head.endswith("/"))):
            if not (there.is_absolute() and there.is_file() and not _same_bytes(there, ours)):
                return (kind_prefix(kind, ours) if prefix else "") + SHIPPED_PREFIX + tail
    if there.is_absolute() and there.is_file():
        return canonical_spec(name)  # an absolute path: the same whatever the working folder
    return name


def _same_bytes(a: Path, b: Path) -> bool:
    try:
        return a.stat().st_size == b.stat().st_size and a.read_bytes() == b.read_bytes()
    except OSError:
        return False


def _shipped_renames(conn: sqlite3.Connection) -> dict[str, str]:
    """Old name -> canonical name of each shipped bot a schema-1 store names otherwise."""
    from agents.specs import SHIPPED_BOTS

    shipped = {p.relative_to(SHIPPED_BOTS).as_posix() for p in SHIPPED_BOTS.rglob("*") if p.is_file()}
    names: set[str] = set()
    for sql in ("SELECT spec FROM policies", "SELECT a_name FROM games WHERE a_kind = 'policy'",
                "SELECT b_name FROM games WHERE b_kind = 'policy'", "SELECT a_name FROM matches",
                "SELECT b_name FROM matches", "SELECT truth_name FROM blind_rounds WHERE truth_kind = 'bot'"):
        try:
            names.update(n for (n,) in conn.execute(sql))
        except sqlite3.OperationalError:  # an older file without that table (read-only opens take it as it is)
            continue
    return {n: new for n in names if (new := shipped_bot_name(n, shipped)) != n}


def _rename_shipped_bots(conn: sqlite3.Connection) -> None:
    """Schema 1 -> 2: each shipped bot under its one name, so a checkout's games and a moved
    checkout's (or the CLI's relative spelling) are tallied and rated as one bot."""
    renames = _shipped_renames(conn)
    for old, new in renames.items():
        for sql in ("UPDATE games SET a_name = ? WHERE a_name = ? AND a_kind = 'policy'",
                    "UPDATE games SET b_name = ? WHERE b_name = ? AND b_kind = 'policy'",
                    "UPDATE matches SET a_name = ? WHERE a_name = ?", "UPDATE matches SET b_name = ? WHERE b_name = ?",
                    "UPDATE blind_rounds SET truth_name = ? WHERE truth_name = ? AND truth_kind = 'bot'"):
            conn.execute(sql, (new, old))
        if conn.execute("SELECT 1 FROM policies WHERE spec = ?", (new,)).fetchone():
            conn.execute("DELETE FROM policies WHERE spec = ?", (old,))
        else:
            conn.execute("UPDATE policies SET spec = ? WHERE spec = ?", (new, old))
    if renames:
        for blind_id, reveal in conn.execute("SELECT id, reveal FROM blind_sessions").fetchall():
            entries = json.loads(reveal)
            renamed = {label: renames.get(entry, entry) for label, entry in entries.items()}
            if renamed != entries:
                conn.execute("UPDATE blind_sessions SET reveal = ? WHERE id = ?", (json.dumps(renamed, sort_keys=True), blind_id))


class StoreError(Exception):
    """The store file cannot be used; the message names the file and what to do."""


def default_db_path(*, make_folder: bool = True) -> Path:
    """``$XDG_DATA_HOME/arena-playground/playground.sqlite3`` (``~/.local/share`` by default); makes
    the folder unless ``make_folder`` is False (a command that only reads leaves the disk as it is)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    folder = Path(base) / "arena-playground"
    if make_folder:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"cannot make the data folder {folder} ({exc.strerror or exc}); pass --db PATH "
                             "somewhere writable, or set XDG_DATA_HOME") from None
    return folder / "playground.sqlite3"


@dataclass(frozen=True)
class Tally:
    player: str
    arena: str
    opponent: str
    wins: int
    draws: int
    losses: int
    abandoned: int
    games: int  # wins + draws + losses; abandoned rounds are not counted as played
    score: float  # (wins + draws/2) / games, 0.0 when no games
    wilson_low: float
    wilson_high: float
    last10: str  # e.g. "WWDLW", newest last, counted games only
    few_games: bool  # games < 10
    # games against (or by) an earlier version of a file bot's file, not counted (see ``bot_versions``)
    earlier_versions: int = 0
    # games under other conditions than the tally's (``playground.conditions``), not counted
    other_conditions: int = 0

    @property
    def played_here(self) -> bool:
        """Any game under the tally's conditions (counted, abandoned or an earlier version's): a
        matchup played only under others has no row of its own, just a mention."""
        return bool(self.games or self.abandoned or self.earlier_versions)


def _tally(player: str, arena: str, opponent: str, outcomes: list[str]) -> Tally:
    w = outcomes.count("win")
    d = outcomes.count("draw")
    l = outcomes.count("loss")
    ab = outcomes.count("abandoned")
    n = w + d + l
    low, high = wilson_interval(w, d, l)
    counted = [_LETTER[o] for o in outcomes if o in _LETTER]
    return Tally(
        player, arena, opponent, w, d, l, ab, n,
        (w + 0.5 * d) / n if n else 0.0, low, high, "".join(counted[-10:]), n < FEW_GAMES,
        outcomes.count(EARLIER_VERSION), outcomes.count(OTHER_CONDITIONS),
    )


def earlier_version(stored: str | None, now: str | None) -> bool:
    """Whether a game's stored file version is not the file's version now (a row from before
    versions were kept, a built-in bot and a file that is gone compare as the same)."""
    return stored is not None and now is not None and stored != now


def _check_outcome(outcome: str) -> None:
    if outcome not in OUTCOMES:
        raise ValueError(f"outcome must be one of {', '.join(OUTCOMES)}; got {outcome!r}")


def _check_source(source: str) -> None:
    if source not in SOURCES:
        raise ValueError(f"source must be one of {', '.join(SOURCES)}; got {source!r}")


class Store:
    """SQLite store of players, policies, matches and games. Safe to share between threads."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock = threading.RLock()
        self._renames: dict[str, str] = {}  # names as read: only a read-only schema-1 file has any
        self._versioned = True  # games keep the bots' file versions (added to older files on open)
        self._conditioned = True  # games keep their conditions (likewise)
        try:
            if self.path.parent and not self.path.parent.exists():
                self.path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(
                str(self.path), timeout=10.0, check_same_thread=False, isolation_level=None
            )
        except (sqlite3.Error, OSError) as exc:
            raise StoreError(f"cannot open the store {self.path}: {exc}") from None
        try:
            self._conn.execute("PRAGMA busy_timeout = 10000")
            version = self._schema_version()
            self._conn.execute("PRAGMA journal_mode = WAL")
            self._conn.execute("PRAGMA foreign_keys = ON")
            with self._tx():
                for stmt in _SCHEMA.split(";"):
                    if stmt.strip():
                        self._conn.execute(stmt)
                for table, column, decl in _ADDED_COLUMNS:  # CREATE IF NOT EXISTS keeps an older table as it was
                    if column not in {r[1] for r in self._conn.execute(f"PRAGMA table_info({table})")}:
                        self._conn.execute(f"ALTER TABLE {table} ADD COLUMN {column} {decl}")
                if version < 2:
                    _rename_shipped_bots(self._conn)
                if version < SCHEMA_VERSION:
                    self._conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        except StoreError:
            self._conn.close()
            raise
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise self._unusable(exc, writing=True) from None

    @classmethod
    def open_read_only(cls, path: str | Path, *, tables: Iterable[str] = ()) -> Store:
        """The store at ``path`` for reading only: nothing is written, created, migrated or switched to
        WAL (a report must not change the file it reports on), and no side file is left behind. ``tables`` must exist in it, else
        it is "not a playground store" (a foreign SQLite file, or one older than those tables)."""
        self = cls.__new__(cls)
        self.path = Path(path)
        self._lock = threading.RLock()
        try:
            # read-write where the file allows, and nothing written: a read-only connection to a WAL
            # store leaves its -wal / -shm side files behind, which the last writable one removes
            self._conn = None
            for mode in (("rw", "ro") if os.access(self.path, os.W_OK) else ("ro",)):
                try:
                    self._conn = sqlite3.connect(
                        f"{self.path.resolve().as_uri()}?mode={mode}", uri=True, timeout=10.0,
                        check_same_thread=False, isolation_level=None,
                    )
                    break
                except sqlite3.OperationalError:
                    if mode == "ro":
                        raise
        except (sqlite3.Error, OSError) as exc:
            raise StoreError(f"cannot open the store {self.path}: {exc}") from None
        try:
            self._conn.execute("PRAGMA user_version").fetchone()
        except sqlite3.DatabaseError as exc:
            # a WAL store on a read-only disk: reading needs a -shm file that cannot be made there,
            # and on such a disk nobody writes the file meanwhile, so it is read as it stands
            if not (isinstance(exc, sqlite3.OperationalError) and "unable to open" in str(exc)):
                self._conn.close()
                raise self._unusable(exc, writing=False) from None
            self._conn.close()
            self._conn = self._read_in_place_or_copy()
        try:
            self._conn.execute("PRAGMA busy_timeout = 10000")
            # a schema-1 file is not migrated here (a report changes nothing): its names are, as read
            self._renames = _shipped_renames(self._conn) if self._schema_version() < 2 else {}
            have = {n for (n,) in self._conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            columns = {r[1] for r in self._conn.execute("PRAGMA table_info(games)")}
            self._versioned, self._conditioned = "a_version" in columns, "conditions" in columns
            missing = [t for t in tables if t not in have]
            if missing:
                raise StoreError(
                    f"{self.path} is not a playground store (it has no {', '.join(missing)} table); "
                    "pass the --db the UI used (playground serve --db)"
                )
        except StoreError:
            self._conn.close()
            raise
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise self._unusable(exc, writing=False) from None
        return self

    def _read_in_place_or_copy(self) -> sqlite3.Connection:
        """A connection to a store on a read-only disk. Without a write-ahead log beside it the
        file is read as it stands; with one (a writer that never closed), a copy of both is read,
        so the games only the log holds are counted too."""
        wal = self.path.with_name(self.path.name + "-wal")
        if not (wal.is_file() and wal.stat().st_size > 0):
            return sqlite3.connect(f"{self.path.resolve().as_uri()}?mode=ro&immutable=1", uri=True,
                                   check_same_thread=False, isolation_level=None)
        import shutil
        import tempfile

        self._copy_dir = tempfile.TemporaryDirectory(prefix="playground-store-")
        copy = Path(self._copy_dir.name) / self.path.name
        try:
            shutil.copyfile(self.path, copy)
            shutil.copyfile(wal, copy.with_name(copy.name + "-wal"))
        except OSError as exc:
            self._copy_dir.cleanup()
            raise StoreError(f"cannot read the store {self.path} on its read-only disk: its copy to "
                             f"{self._copy_dir.name} failed ({exc.strerror or exc}); set TMPDIR to a folder with room") from None
        return sqlite3.connect(str(copy), check_same_thread=False, isolation_level=None)

    # ------------------------------------------------------------------ plumbing

    def _schema_version(self) -> int:
        version = self._conn.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"the store {self.path} was written by a newer Arena Playground "
                f"(schema {version}, this one reads {SCHEMA_VERSION}); upgrade, or pass another --db"
            )
        return version

    def _unusable(self, exc: sqlite3.DatabaseError, *, writing: bool) -> StoreError:
        """The one-line StoreError for a SQLite error met while opening the file."""
        msg = str(exc)
        if "not a database" in msg or "malformed" in msg:
            return StoreError(f"{self.path} is not a playground SQLite database ({msg}); move it aside or pass another --db")
        if writing and ("readonly" in msg or "unable to open" in msg or "disk I/O" in msg):
            return StoreError(f"the store {self.path} is not writable ({msg})")
        return StoreError(f"cannot use the store {self.path}: {msg}")

    def _cannot_write(self, exc: sqlite3.OperationalError) -> StoreError | None:
        """The one-line StoreError for a write the disk refused (full, or read-only), else None
        (any other error is left as it is: it may be a bug)."""
        msg = str(exc)
        if "disk is full" in msg:
            return StoreError(f"the store {self.path} cannot take more: the disk is full ({msg}); free some space "
                              "and run it again, or pass --db elsewhere")
        if "readonly" in msg or "read-only" in msg:
            return StoreError(f"the store {self.path} is not writable ({msg}); pass --db somewhere writable")
        return None

    def _tx(self):
        store = self

        class _Tx:
            def __enter__(self):
                store._lock.acquire()
                try:
                    store._conn.execute("BEGIN IMMEDIATE")
                except BaseException:
                    store._lock.release()
                    raise

            def __exit__(self, exc_type, exc, tb):
                failed = None
                try:
                    store._conn.execute("COMMIT" if exc_type is None else "ROLLBACK")
                except sqlite3.OperationalError as end_failed:  # a COMMIT that cannot be written (a full disk)
                    failed = end_failed
                    if store._conn.in_transaction:  # (sqlite ends a transaction itself on some errors, not all)
                        try:
                            store._conn.execute("ROLLBACK")
                        except sqlite3.Error:
                            pass
                finally:
                    store._lock.release()
                # the body's error first: its disk-full INSERT explains the ROLLBACK that found nothing to undo
                for error in (exc, failed):
                    mapped = store._cannot_write(error) if isinstance(error, sqlite3.OperationalError) else None
                    if mapped is not None:
                        raise mapped from None
                if failed is not None and exc is None:
                    raise failed
                return False

        return _Tx()

    def _query(self, sql: str, params: tuple = ()) -> list[tuple]:
        with self._lock:
            return self._conn.execute(sql, params).fetchall()

    def _ensure_side(self, name: str, kind: str, now: float) -> None:
        table, col = ("players", "name") if kind == "player" else ("policies", "spec")
        self._conn.execute(f"INSERT OR IGNORE INTO {table} ({col}, created_at) VALUES (?, ?)", (name, now))

    def _ensure_match(self, match_id: str, arena: str, a: str, b: str, source: str, now: float,
                      best_of: int | None = None, play_all: bool = False) -> None:
        self._conn.execute(
            "INSERT OR IGNORE INTO matches (id, arena, a_name, b_name, source, created_at, best_of, play_all)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (match_id, arena, a, b, source, now, best_of, int(bool(play_all)) if best_of is not None else None),
        )

    def _insert_game(self, row: tuple) -> int:
        cur = self._conn.execute(
            "INSERT INTO games (match_id, arena, a_name, a_kind, b_name, b_kind, a_seat, outcome, seed, steps,"
            " end_cause, source, created_at, a_version, b_version, conditions)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            row,
        )
        return int(cur.lastrowid)

    # ------------------------------------------------------------------ writing

    def new_match(self, *, arena: str, a: str, b: str, source: str = "ui") -> str:
        """Start a match (a UI session against one opponent, or one eval run); return its id."""
        _check_source(source)
        match_id = uuid.uuid4().hex
        with self._tx():
            self._ensure_match(match_id, arena, a, b, source, time.time())
        return match_id

    def record_round(
        self,
        *,
        player: str,
        arena: str,
        opponent: str,
        outcome: str,
        seat: int = 0,
        seed: int | None = None,
        steps: int = 0,
        end_cause: str = "",
        match_id: str | None = None,
        source: str = "ui",
        opponent_version: str | None | object = NOW,
        conditions: str = "",
        played_at: float | None = None,
        best_of: int | None = None,
        play_all: bool = False,
    ) -> int:
        """Record one round a person played, outcome from the player's view; return the row id.
        ``best_of`` / ``play_all``: the series the round belongs to, as planned (kept with its match).
        ``conditions``: how the round differed from the arena's own (``playground.conditions``).
        ``played_at``: when it ended (default now; a round stored late, after a full disk, keeps its time).

        ``opponent_version``: the digest of a file bot's file as it played (``bot_versions``);
        by default the file's now, which a caller that loaded the bot earlier should not rely on.

        ``opponent`` is the policy spec the player faced, or ``human:NAME`` for a person. Raises ValueError for an outcome
        outside ``OUTCOMES``, a seat other than 0/1, or an unknown source.
        """
        _check_outcome(outcome)
        _check_source(source)
        if seat not in (0, 1):
            raise ValueError(f"seat must be 0 or 1, got {seat!r}")
        if not player or not opponent:
            raise ValueError("player and opponent names must not be empty")
        now = time.time() if played_at is None else float(played_at)
        # the UI names a human opponent "human:NAME"; anything else is a policy spec
        opp_kind = "player" if opponent.startswith(HUMAN_PREFIX) else "policy"
        if opp_kind == "player":
            opponent_version = None
        elif opponent_version is NOW:  # (outside the write transaction: it may read the file)
            opponent_version = file_version(opponent)
        with self._tx():
            self._ensure_side(player, "player", now)
            self._ensure_side(opponent[len(HUMAN_PREFIX):] if opp_kind == "player" else opponent, opp_kind, now)
            if match_id is not None:
                self._ensure_match(match_id, arena, player, opponent, source, now, best_of, play_all)
            return self._insert_game(
                (match_id, arena, player, "player", opponent, opp_kind, seat, outcome, seed,
                 int(steps), end_cause or "", source, now, None, opponent_version, conditions)
            )

    def record_game(
        self,
        *,
        arena: str,
        a_spec: str,
        b_spec: str,
        outcome: str,
        a_seat: int = 0,
        seed: int | None = None,
        steps: int = 0,
        end_cause: str = "",
        match_id: str | None = None,
        source: str = "eval",
        conditions: str = "",
    ) -> int:
        """Record one headless game between two policies, outcome from A's view; return the row id."""
        return self.record_games(
            arena=arena, a_spec=a_spec, b_spec=b_spec, match_id=match_id, source=source,
            rows=[(outcome, a_seat, seed, steps, end_cause)], conditions=conditions,
        )[0]

    def record_games(
        self,
        *,
        arena: str,
        a_spec: str,
        b_spec: str,
        rows: Iterable[tuple[str, int, int | None, int, str]] = (),
        results: Iterable[GameResult] = (),
        match_id: str | None = None,
        source: str = "eval",
        versions: tuple[str | None, str | None] | None = None,
        conditions: str = "",
    ) -> list[int]:
        """Record many headless games in one transaction; return their row ids.

        Pass ``rows`` of ``(outcome, a_seat, seed, steps, end_cause)`` and/or ``results``
        (``agents.play.GameResult``, whose ``winner`` is "A", "B" or None). ``versions``: A's
        and B's file digests as they played (``bot_versions``; by default the files' now);
        ``conditions``: how the games differed from the arena's own (``playground.conditions``).
        """
        _check_source(source)
        all_rows = [tuple(r) for r in rows]
        for r in results:
            outcome = "draw" if r.winner is None else ("win" if r.winner == "A" else "loss")
            all_rows.append((outcome, r.a_seat, r.seed, r.steps, r.end_cause))
        for outcome, a_seat, *_ in all_rows:
            _check_outcome(outcome)
            if a_seat not in (0, 1):
                raise ValueError(f"a_seat must be 0 or 1, got {a_seat!r}")
        now = time.time()
        ids = []
        a_version, b_version = versions if versions is not None else (file_version(a_spec), file_version(b_spec))
        with self._tx():
            self._ensure_side(a_spec, "policy", now)
            self._ensure_side(b_spec, "policy", now)
            if match_id is not None:
                self._ensure_match(match_id, arena, a_spec, b_spec, source, now)
            for outcome, a_seat, seed, steps, end_cause in all_rows:
                ids.append(self._insert_game(
                    (match_id, arena, a_spec, "policy", b_spec, "policy", int(a_seat), outcome,
                     None if seed is None else int(seed), int(steps), end_cause or "", source, now, a_version, b_version,
                     conditions)
                ))
        return ids

    # ------------------------------------------------------------------ reading

    def _spellings(self, name: str) -> list[str]:
        """``name`` and, in a read-only schema-1 file, the older names it is read as (see ``_renames``)."""
        return [name, *(old for old, new in self._renames.items() if new == name)]

    def _outcomes(self, player: str, arena: str, opponent: str, since: float | None = None,
                  conditions: str = "") -> list[str]:
        """Outcomes from ``player``'s view, oldest first, ``EARLIER_VERSION`` for a game that a
        file bot played from an earlier version of its file and ``OTHER_CONDITIONS`` for one
        played under other ``conditions``; ``since``: only games stored at or after that time."""
        ps, os_ = self._spellings(player), self._spellings(opponent)
        p_in, o_in = ", ".join("?" * len(ps)), ", ".join("?" * len(os_))
        versions = "a_version, b_version" if self._versioned else "NULL, NULL"
        played_under = "conditions" if self._conditioned else "''"
        rows = self._query(
            f"SELECT outcome, a_name IN ({p_in}), {versions}, {played_under} FROM games WHERE arena = ? AND "
            f"((a_name IN ({p_in}) AND b_name IN ({o_in})) OR (a_name IN ({o_in}) AND b_name IN ({p_in})))"
            + (" AND created_at >= ?" if since is not None else "") + " ORDER BY id",
            (*ps, arena, *ps, *os_, *os_, *ps, *(() if since is None else (since,))),
        )
        now = {player: file_version(player), opponent: file_version(opponent)}
        out = []
        for o, is_a, a_version, b_version, under in rows:
            mine, theirs = (a_version, b_version) if is_a else (b_version, a_version)
            if under != conditions:
                out.append(OTHER_CONDITIONS)
            elif o == "abandoned":  # never counted, whichever version played it: not "an earlier version's" game
                out.append(o)
            elif earlier_version(mine, now[player]) or earlier_version(theirs, now[opponent]):
                out.append(EARLIER_VERSION)
            else:
                out.append(o if is_a else _FLIP[o])
        return out

    def tally(self, player: str, arena: str, opponent: str, *, since: float | None = None,
              conditions: str = "") -> Tally:
        """Wins, draws, losses and the score interval of ``player`` against ``opponent``
        (``since``: only games stored at or after that ``time.time()``) under ``conditions``
        (the arena's own by default; the others' are counted apart, in ``other_conditions``)."""
        return _tally(player, arena, opponent, self._outcomes(player, arena, opponent, since, conditions))

    def tallies(self, player: str, arena: str, *, since: float | None = None, conditions: str = "") -> list[Tally]:
        """One tally per opponent ``player`` has met in ``arena``, most games first."""
        out = [self.tally(player, arena, name, since=since, conditions=conditions)
               for name in self.opponents(player, arena, since=since) if name != player]
        out.sort(key=lambda t: (-t.games, -t.abandoned, t.opponent))
        return out

    def opponents(self, player: str, arena: str, *, since: float | None = None) -> list[str]:
        """Everyone ``player`` has a game with in ``arena`` (as read: see ``_renames``), by name."""
        ps = self._spellings(player)
        p_in, when = ", ".join("?" * len(ps)), " AND created_at >= ?" if since is not None else ""
        after = () if since is None else (since,)
        rows = self._query(
            f"SELECT b_name FROM games WHERE a_name IN ({p_in}) AND arena = ?{when} "
            f"UNION SELECT a_name FROM games WHERE b_name IN ({p_in}) AND arena = ?{when}",
            (*ps, arena, *after, *ps, arena, *after),
        )
        return sorted({self._renames.get(n, n) for (n,) in rows})

    def conditions_played(self, arena: str | None = None, between: tuple[str, str] | None = None) -> list[str]:
        """The conditions texts games were played under (in ``arena``; ``between``: only games of
        these two sides, either way round), the arena's own ('') too, sorted."""
        where, params = [], []
        if arena:
            where.append("arena = ?")
            params.append(arena)
        if between is not None:
            where.append("((a_name = ? AND b_name = ?) OR (a_name = ? AND b_name = ?))")
            params += [between[0], between[1], between[1], between[0]]
        found = " FROM games" + (" WHERE " + " AND ".join(where) if where else "")
        if not self._conditioned:
            return [""] if self._query("SELECT 1" + found + " LIMIT 1", tuple(params)) else []
        return sorted(c for (c,) in self._query("SELECT DISTINCT conditions" + found, tuple(params)))

    def matchups(self, *, arena: str | None = None, since: float | None = None) -> list[tuple[str, str, str]]:
        """``(arena, A, B)`` for each pair with a stored game, side A as stored first (a person's
        rounds have the person as A, an eval its A), in order of their first game; a pair stored
        both ways round is listed once, and a side against itself not at all."""
        where = [w for w, v in (("arena = ?", arena), ("created_at >= ?", since)) if v is not None]
        rows = self._query(
            "SELECT arena, a_name, b_name, MIN(id) AS first FROM games"
            + (" WHERE " + " AND ".join(where) if where else "")
            + " GROUP BY arena, a_name, b_name ORDER BY first",
            tuple(v for v in (arena, since) if v is not None),
        )
        seen, out = set(), []
        for arena_, a, b, _ in rows:
            a, b = self._renames.get(a, a), self._renames.get(b, b)
            key = (arena_, frozenset((a, b)))
            if a != b and key not in seen:
                seen.add(key)
                out.append((arena_, a, b))
        return out

    def stored_seeds(self, arena: str, a: str, b: str, first: int, last: int,
                     conditions: str = "") -> tuple[int, int | None]:
        """Bot games between ``a`` and ``b`` (either side A) already stored on seeds ``first..last``:
        ``(how many, the highest seed stored for the pair)``, so an eval about to replay seeds can
        say that deterministic bots would play those games again and the tallies count them twice."""
        rows = self._query(
            f"SELECT seed, a_name = ?, {'a_version, b_version' if self._versioned else 'NULL, NULL'} FROM games "
            "WHERE arena = ? AND a_kind = 'policy' AND b_kind = 'policy' AND seed IS NOT NULL "
            "AND ((a_name = ? AND b_name = ?) OR (a_name = ? AND b_name = ?))"
            + (" AND conditions = ?" if self._conditioned else ""),  # (under other conditions a seed plays another game)
            (a, arena, a, b, b, a, *((conditions,) if self._conditioned else ())),
        )
        now_a, now_b = file_version(a), file_version(b)
        # another version of a bot's file plays other games on the same seeds: those do not repeat
        seeds = [seed for seed, a_first, va, vb in rows
                 if not (earlier_version(va if a_first else vb, now_a) or earlier_version(vb if a_first else va, now_b))]
        return sum(first <= s <= last for s in seeds), max(seeds, default=None)

    def claim_new_seeds(self, arena: str, pairs_of_bots: list[tuple[str, str]], count: int,
                        conditions: str = "") -> tuple[int, int | None, int | None]:
        """The first of ``count`` new seeds for these pairs of bots, claimed for this process:
        after every seed the store holds for them (``stored_seeds``) and every seed a run still
        going in another process has claimed, so two evals started at once play different games
        rather than the same ones twice. ``(first, highest stored, highest claimed by others)``.
        A claim lapses with its process (or after ``CLAIM_HOURS``): its games are stored by then."""
        now = time.time()
        # the stored seeds outside the write transaction (they hash the bots' files): a run storing games
        # meanwhile claimed its seeds first, and the claims are read inside it
        top_stored = None
        for a, b in pairs_of_bots:
            t = self.stored_seeds(arena, a, b, 0, 2**63 - 1, conditions)[1]
            top_stored = t if top_stored is None or (t is not None and t > top_stored) else top_stored
        with self._tx():
            top_claimed = None
            for a, b in pairs_of_bots:
                for last, pid, at in self._conn.execute(
                        "SELECT last, pid, claimed_at FROM seed_claims WHERE arena = ? AND conditions = ? "
                        "AND ((a_name = ? AND b_name = ?) OR (a_name = ? AND b_name = ?))",
                        (arena, conditions, a, b, b, a)).fetchall():
                    if pid != os.getpid() and now - at < CLAIM_HOURS * 3600 and alive(pid):
                        top_claimed = last if top_claimed is None else max(top_claimed, last)
            top = max((t for t in (top_stored, top_claimed) if t is not None), default=None)
            first = 0 if top is None else top + 1
            self._conn.execute("DELETE FROM seed_claims WHERE pid = ? OR claimed_at < ?",
                               (os.getpid(), now - CLAIM_HOURS * 3600))
            self._conn.executemany(
                "INSERT INTO seed_claims (arena, a_name, b_name, conditions, first, last, pid, claimed_at) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                [(arena, a, b, conditions, first, first + count - 1, os.getpid(), now) for a, b in pairs_of_bots])
        return first, top_stored, top_claimed

    def running_score(self, player: str, arena: str, opponent: str, conditions: str = "") -> list[float]:
        """Score in percent (0..100) after each counted game, oldest first, for a plot."""
        out, points, n = [], 0.0, 0
        for o in self._outcomes(player, arena, opponent, conditions=conditions):
            if o not in _LETTER:  # abandoned, an earlier version's, or under other conditions
                continue
            n += 1
            points += 1.0 if o == "win" else 0.5 if o == "draw" else 0.0
            out.append(100.0 * points / n)
        return out

    def match_plans(self) -> dict[str, tuple[int, bool]]:
        """Each web UI series' planned length: match id -> (best_of, play_all). Matches stored
        without one (eval runs, blind sessions, stores from before it was kept) are left out."""
        if "best_of" not in {r[1] for r in self._query("PRAGMA table_info(matches)")}:  # an older file, read only
            return {}
        return {m: (int(n), bool(a)) for m, n, a in self._query(
            "SELECT id, best_of, play_all FROM matches WHERE best_of IS NOT NULL")}

    def games(self, *, match_id: str | None = None, arena: str | None = None, source: str | None = None,
              current_versions: bool = False, conditions: str | None = None) -> list[dict]:
        """Raw game rows as dicts, oldest first, optionally filtered; ``current_versions``: only
        games whose file bots played from their files as they are now (what a rating counts);
        ``conditions``: only games played under these (every row has a ``conditions`` key)."""
        if conditions is not None and not self._conditioned:  # an older file: every game is the arena's own
            if conditions:
                return []
            conditions = None
        where, params = [], []
        for col, val in (("match_id", match_id), ("arena", arena), ("source", source), ("conditions", conditions)):
            if val is not None:
                where.append(f"{col} = ?")
                params.append(val)
        sql = "SELECT * FROM games" + (" WHERE " + " AND ".join(where) if where else "") + " ORDER BY id"
        rows = self._dicts(sql, tuple(params))
        for g in rows:
            g.setdefault("conditions", "")
        if current_versions:
            now: dict[str, str | None] = {}  # each bot's file looked at once per call, not per row

            def earlier(g: dict, side: str) -> bool:
                if g[f"{side}_kind"] != "policy":  # a person: no version (whatever the name)
                    return False
                name = g[f"{side}_name"]
                if name not in now:
                    now[name] = file_version(name)
                return earlier_version(g.get(f"{side}_version"), now[name])

            rows = [g for g in rows if not (earlier(g, "a") or earlier(g, "b"))]
        return rows

    # ------------------------------------------------------------------ blind sessions

    def new_blind_session(
        self, *, blind_id: str, player: str, arena: str, seed: int, rounds_per_opponent: int,
        labels: dict[str, str], plan: list[str],
    ) -> None:
        """Store a blind session's set-up; ``labels`` maps each true entry to the label shown."""
        reveal = json.dumps({label: entry for entry, label in labels.items()}, sort_keys=True)
        with self._tx():
            self._conn.execute(
                "INSERT INTO blind_sessions (id, player, arena, seed, rounds_per_opponent, reveal, schedule, created_at)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (blind_id, player, arena, int(seed), int(rounds_per_opponent), reveal, json.dumps(list(plan)), time.time()),
            )

    def record_blind_round(
        self, *, blind_id: str, round: int, player: str, label: str, truth_kind: str, truth_name: str,
        game_id: int | None, outcome: str,
    ) -> int:
        """Store one finished blind round (its guess comes later with ``answer_blind_round``)."""
        if truth_kind not in ("bot", "human"):
            raise ValueError(f"truth_kind must be 'bot' or 'human', got {truth_kind!r}")
        if outcome not in ("win", "draw", "loss"):
            raise ValueError(f"a blind round's outcome must be win, draw or loss; got {outcome!r}")
        with self._tx():
            cur = self._conn.execute(
                "INSERT INTO blind_rounds (blind_id, round, player, label, truth_kind, truth_name, game_id, outcome,"
                " created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (blind_id, int(round), player, label, truth_kind, truth_name, game_id, outcome, time.time()),
            )
            return int(cur.lastrowid)

    def answer_blind_round(self, blind_id: str, round: int, guess: str) -> None:
        """The player's guess for a stored blind round; a round is answered once."""
        if guess not in ("human", "bot"):
            raise ValueError(f"guess must be 'human' or 'bot', got {guess!r}")
        with self._tx():
            row = self._conn.execute(
                "SELECT guess FROM blind_rounds WHERE blind_id = ? AND round = ?", (blind_id, int(round))
            ).fetchone()
            if row is None:
                raise ValueError(f"no round {round} in blind session {blind_id}")
            if row[0] is not None:
                raise ValueError(f"round {round} of blind session {blind_id} is already answered ({row[0]})")
            self._conn.execute(
                "UPDATE blind_rounds SET guess = ?, answered_at = ? WHERE blind_id = ? AND round = ?",
                (guess, time.time(), blind_id, int(round)),
            )

    def blind_rounds(self, blind_id: str | None = None, *, player: str | None = None) -> list[dict]:
        """Stored blind rounds as dicts (with the truth), by session and round."""
        where, params = [], []
        for col, val in (("blind_id", blind_id), ("player", player)):
            if val is not None:
                where.append(f"{col} = ?")
                params.append(val)
        return self._dicts(
            "SELECT * FROM blind_rounds" + (" WHERE " + " AND ".join(where) if where else "") + " ORDER BY id", tuple(params)
        )

    def blind_sessions(self, *, player: str | None = None) -> list[dict]:
        """Stored blind sessions, oldest first; ``reveal`` and ``schedule`` decoded."""
        rows = self._dicts(
            "SELECT * FROM blind_sessions" + (" WHERE player = ?" if player is not None else "") + " ORDER BY created_at, id",
            (player,) if player is not None else (),
        )
        for r in rows:
            r["reveal"], r["schedule"] = json.loads(r["reveal"]), json.loads(r["schedule"])
            r["reveal"] = {label: self._renames.get(entry, entry) for label, entry in r["reveal"].items()}
        return rows

    def link_blind_games(self, blind_id: str, game_ids: Iterable[int]) -> None:
        """Flag ``games`` rows as played in a blind session: every row it writes (each person's,
        abandoned rounds too), not only the finished rounds ``blind_rounds`` links."""
        with self._tx():
            self._conn.executemany("INSERT OR IGNORE INTO blind_games (blind_id, game_id) VALUES (?, ?)",
                          [(blind_id, int(g)) for g in game_ids])

    def end_blind_session(self, blind_id: str, state: str) -> None:
        """How a blind session ended ('complete'|'stopped'|'abandoned'); the first end counts."""
        if state not in ("complete", "stopped", "abandoned"):
            raise ValueError(f"a blind session ends complete, stopped or abandoned; got {state!r}")
        with self._tx():
            self._conn.execute("UPDATE blind_sessions SET state = ?, ended_at = ? WHERE id = ? AND state IS NULL",
                      (state, time.time(), blind_id))

    def blind_sessions_of_games(self) -> dict[int, str]:
        """``games`` row id -> the blind session it was played in, for the rows played blind."""
        out: dict[int, str] = {}
        for sql in ("SELECT game_id, blind_id FROM blind_rounds WHERE game_id IS NOT NULL",
                    "SELECT game_id, blind_id FROM blind_games"):
            try:
                out.update({int(g): b for g, b in self._query(sql)})
            except sqlite3.OperationalError:  # an older file without that table (read-only opens take it as it is)
                continue
        return out

    def blind_game_ids(self) -> set[int]:
        """Ids of the ``games`` rows played in a blind session."""
        return {g for (g,) in self._query(
            "SELECT game_id FROM blind_rounds WHERE game_id IS NOT NULL UNION SELECT game_id FROM blind_games")}

    def _dicts(self, sql: str, params: tuple = ()) -> list[dict]:
        with self._lock:
            cur = self._conn.execute(sql, params)
            cols = [c[0] for c in cur.description]
            rows = [dict(zip(cols, row)) for row in cur.fetchall()]
        for r in rows if self._renames else ():
            for key in ("a_name", "b_name", "truth_name", "spec"):
                if r.get(key) in self._renames:
                    r[key] = self._renames[r[key]]
        return rows

    def players(self) -> list[str]:
        return [n for (n,) in self._query("SELECT name FROM players ORDER BY name")]

    def policies(self) -> list[str]:
        return [s for (s,) in self._query("SELECT spec FROM policies ORDER BY spec")]

    def close(self) -> None:
        with self._lock:
            self._conn.close()
            copy = getattr(self, "_copy_dir", None)  # (a read-only disk's store read from a copy)
            if copy is not None:
                copy.cleanup()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
