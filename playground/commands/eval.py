"""``playground eval``: A against B over seeded side-swapped pairs, with intervals, Elo and SPRT."""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

from agents.interrupts import deferred_interrupts
from agents.specs import make_policy, valid_spec_help
from envs.registry import ARENAS, arena_class
from playground import stats
from playground.bot_versions import file_version
from playground.errors import CliError, first_line
from playground.evaluate import (BACKENDS, BackendUnavailable, EvalRun, SprtSpec, check_backend, evaluate, forfeit_lines,
                                 games_per_second)
from playground import argtypes

MAX_WORKERS = max(64, 4 * (os.cpu_count() or 1))
SPRT_EXIT = {"H1": 0, "H0": 1, "inconclusive": 3}  # 2 stays the usage error
PROGRESS_LINE_SECONDS = 10.0  # how often a log or a pipe gets a progress line
STYLE_SEED_OFFSET = 10_000  # --style games play on seeds of their own, clear of the scored pairs


NEW_SEED_HELP = ("seed of the first pair (default: the seed after the last one the store holds for these bots, "
                 "so a rerun plays new games rather than copies the tallies would count twice; 0 on a fresh store "
                 "or with --no-db. Give --seed 0 to replay a documented run)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="head-to-head evaluation of two bots: score interval, Elo, SPRT",
        description=(
            "Play A against B in seeded pairs of games with seats swapped (pair i uses seed "
            "SEED+i) and report A's score with a Wilson 95% interval (draws as half wins; with "
            "draws, also the interval over the pairs, which the Elo's is), the Elo difference with "
            "its 95% margin, LOS, pentanomial pair counts and, with --sprt, a sequential test "
            "that stops as soon as it is decided. Exit status with --sprt: 0 H1 accepted "
            "(the games favour elo = ELO1 over elo = ELO0 at the error rates --alpha and --beta; "
            "the estimate itself may lie between the two), 1 H0 accepted, 3 inconclusive after --games. "
            "Results are recorded in the store (--db)."
        ),
    )
    p.add_argument("arena", help=f"arena to play ({', '.join(ARENAS)})")
    p.add_argument("a", metavar="A", help=f"policy spec of side A ({', '.join(valid_spec_help())})")
    p.add_argument("b", metavar="B", help="policy spec of side B")
    p.add_argument("--games", type=int, default=200, help="games to play, rounded up to pairs; the maximum with --sprt (default: 200)")
    p.add_argument("--sprt", metavar="ELO0,ELO1", default=None,
                   help="run an SPRT of H0: elo=ELO0 against H1: elo=ELO1 (logistic Elo), e.g. 0,50; "
                        "write --sprt=-10,10 for a negative ELO0")
    p.add_argument("--alpha", type=float, default=None, help="with --sprt: false-positive rate (default: 0.05)")
    p.add_argument("--beta", type=float, default=None, help="with --sprt: false-negative rate (default: 0.05)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1, in this process)")
    p.add_argument("--backend", default="local", choices=BACKENDS, help="where games run (default: local processes)")
    p.add_argument("--seed", type=argtypes.seed, default=None, help=NEW_SEED_HELP)
    p.add_argument("--time-limit", type=argtypes.seconds, default=None, help="seconds of play per game (default: the arena's)")
    p.add_argument("--move-time", type=argtypes.move_seconds, default=None, metavar="SECONDS", help=argtypes.MOVE_TIME_HELP)
    p.add_argument("--json", action="store_true", help="print one JSON object, no progress bar")
    p.add_argument("--mute-bots", action="store_true", help="drop what py: bots print (by default it goes to stderr, beside the progress)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (a terminal gets a bar; a log or a pipe a line every 10 s)")
    p.add_argument("--db", default=None, help="SQLite store to record games in (default: the user data folder)")
    p.add_argument("--no-db", action="store_true", help="do not record the games")
    p.add_argument("--style", nargs="+", metavar="DATASET", default=None,
                   help="also report A's style distance to these recorded datasets (Jensen-Shannon "
                        "divergence of actions within state bins, of action n-grams, of hold lengths); "
                        "A plays --style-games games against B for it")
    p.add_argument("--style-games", type=argtypes.positive_int, default=None, help="games A plays for --style (default: 20)")
    p.add_argument("--demos-root", default=None, help="folder of the --style datasets (default: the user data folder)")
    p.set_defaults(func=run)


def style_reference(args: argparse.Namespace) -> list:
    """The --style datasets' episodes, loaded before any game so a bad dataset wastes no run."""
    from playground.demos import DatasetError, load_demonstrations

    try:
        reference = load_demonstrations(args.style, args.arena, args.demos_root, purpose="as the style reference in")
    except DatasetError as exc:
        raise CliError(str(exc)) from None
    if not reference:
        raise CliError(f"the --style datasets {args.style} hold no episodes")
    return reference


def style_report(args: argparse.Namespace, reference: list) -> dict:
    """A's style distance to the recorded datasets of --style (seed 000_'s human-likeness)."""
    from agents.style import policy_style

    try:
        report = policy_style(args.arena, reference, args.a, args.b, games=args.style_games, seed=args.seed + STYLE_SEED_OFFSET)
    except ValueError as exc:
        raise CliError(f"--style: {exc}") from None
    return report


def parse_sprt(text: str | None, alpha: float, beta: float) -> SprtSpec | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        elo0, elo1 = (float(x) for x in parts)
    except ValueError:
        raise CliError(f"--sprt takes ELO0,ELO1 such as 0,50; got {text!r}") from None
    try:
        return SprtSpec(elo0, elo1, alpha, beta)
    except ValueError as exc:
        raise CliError(f"--sprt: {exc}") from None


def check_workers(workers: int) -> None:
    if not 1 <= workers <= MAX_WORKERS:
        # (train's ppo --workers 0 means env workers in its own process; here 1 is this process)
        in_process = " (1 plays the games in this process)" if workers == 0 else ""
        raise CliError(f"--workers must be between 1 and {MAX_WORKERS}, got {workers}{in_process}")


def check_backend_or_fail(backend: str) -> None:
    try:
        check_backend(backend)
    except BackendUnavailable as exc:
        raise CliError(str(exc)) from None


def open_store(path: str | None, no_db: bool):
    """The store to record into, or None with --no-db; StoreError becomes a one-line CLI error."""
    if no_db and path is not None:
        raise CliError("--db and --no-db contradict each other: give one (--no-db records the games nowhere)")
    if no_db:
        return None
    from playground.store import Store, StoreError, default_db_path

    try:
        return Store(db_path(path) if path is not None else default_db_path())
    except StoreError as exc:
        raise CliError(str(exc)) from None


class GamesAsTheyFinish:
    """A run's games stored as they finish, one store match per pairing (made at its first games),
    so a run killed outright keeps the chunks it finished. ``rest(key, results)`` is what is not
    stored yet: the pairs of a chunk that a stop or an error cut short, stored at the end."""

    def __init__(self, store, arena: str, source: str, conditions: str):
        self.store, self.arena, self.source, self.conditions = store, arena, source, conditions
        self.matches: dict = {}  # pairing key -> its store match id
        self.stored: dict = {}  # pairing key -> games stored

    def add(self, key, a: str, b: str, versions, results) -> None:
        if self.store is None or not results:
            return
        # a stop between the write and the count would store these games again at the end
        with deferred_interrupts():
            if key not in self.matches:
                self.matches[key] = self.store.new_match(arena=self.arena, a=a, b=b, source=self.source)
            self.store.record_games(arena=self.arena, a_spec=a, b_spec=b, results=results, match_id=self.matches[key],
                                    source=self.source, versions=versions, conditions=self.conditions)
            self.stored[key] = self.stored.get(key, 0) + len(results)

    def rest(self, key, results: list) -> list:
        return results[self.stored.get(key, 0):]


def db_path(path: str | Path) -> Path:
    """``--db PATH`` with ``~`` expanded; its folder must exist (a mistyped folder is a
    mistake, not a place to create)."""
    p = Path(path).expanduser()
    if p.is_dir():  # (SQLite says only "unable to open database file")
        raise CliError(f"--db {path} is a folder; give a file in it, e.g. --db {p / 'playground.sqlite3'}")
    if not p.parent.is_dir():
        raise CliError(f"--db {path}: the folder {p.parent} does not exist; create it first or give another path")
    return p


def match_command(arena: str, a: str, b: str, seed: int, time_limit: float | None = None,
                  move_time: float | None = None) -> str:
    """The ``playground match`` that plays the pair on ``seed`` again (quoted for a shell)."""
    limit = f" --time-limit {time_limit:g}" if time_limit is not None else ""
    limit += f" --move-time {move_time:g}" if move_time is not None else ""
    return (f"playground match --arena {arena} --p0 {shlex.quote(a)} --p1 {shlex.quote(b)} --games 2 "
            f"--seed {seed}{limit}")


def run_conditions(args: argparse.Namespace) -> str:
    """This run's games' conditions as the store keeps them (``playground.conditions``)."""
    from playground.conditions import conditions_text

    return conditions_text(args.arena, time_limit=args.time_limit, move_time=args.move_time)


def warn_conditions(args: argparse.Namespace, command: str) -> None:
    """Before games that go into the store: say when they play under other conditions than the
    arena's own (a shorter round, a move clock), which the tallies and the ladder count apart."""
    from playground.conditions import describe

    conditions = run_conditions(args)
    if conditions:
        print(f"playground {command}: note: these games play under {describe(conditions)}, not the arena's own "
              f"conditions; the tallies and the ladder count them apart (`playground tallies --conditions "
              f"{conditions}` and `playground leaderboard {args.arena} --conditions {conditions}` show them)",
              file=sys.stderr)


def _total(x: float) -> str:
    """A scoreboard total as the per-game means are shown: whole counts (goals, health) as integers,
    else two decimals (sumo's metres from the edge), never "40.387" beside "-0.4586"."""
    return f"{x:.0f}" if float(x).is_integer() else f"{x:.2f}"


def first_seed(args: argparse.Namespace, store, pairs_of_bots: list[tuple[str, str]], pairs: int, command: str,
               conditions: str = "", reach: int | None = None) -> int:
    """``--seed``, or without it the seed after every seed the store holds for these pairs of
    bots (their files as they are now, under these conditions), said when it is not 0: bots
    that play a seed alike would play the stored games again, copies the tallies count twice."""
    if args.seed is not None:
        return args.seed
    reach = pairs if reach is None else reach  # (seeds the run plays from its first: eval's --style games go further)
    seed, stored, claimed = 0, None, None
    if store is not None:  # (claimed: a run started alongside, on the same bots, takes the seeds after these)
        seed, stored, claimed = store.claim_new_seeds(args.arena, pairs_of_bots, reach, conditions)
    bots = 'these bots' if len(pairs_of_bots) == 1 else 'these pairings'
    held = (f"the store holds games of {bots} on seeds up to {stored}" if stored is not None else "")
    if claimed is not None and (stored is None or claimed > stored):
        held += (" and " if held else "") + f"a run still going plays {bots} on seeds up to {claimed}"
    if seed + reach - 1 > argtypes.MAX_SEED:  # (seeds end at 2**32 - 1: after a run given such a high --seed)
        raise CliError(f"{held}, and the {reach} seeds this run plays after it would pass the last seed, "
                       f"{argtypes.MAX_SEED}: give --seed S for its first (--seed 0 plays the first seeds again)")
    if seed:
        which = f"seed {seed}" if pairs == 1 else f"seeds {seed}..{seed + pairs - 1}"
        print(f"playground {command}: {which}: {held}, and this run plays new ones (--seed 0 plays the first seeds "
              f"again)", file=sys.stderr, flush=True)
    return seed


def warn_repeated(store, arena: str, pairs_of_bots: list[tuple[str, str]], first: int, last: int,
                  command: str, conditions: str = "") -> int:
    """Before any game: say when the store already holds games of these pairs of bots with seeds
    in ``first..last``. Bots that play a seed alike play those games again, and the tallies (and
    ladder) would count them twice, their intervals narrowing on copies. Returns how many."""
    held, top, repeated = 0, None, []
    for a, b in pairs_of_bots:
        n, t = store.stored_seeds(arena, a, b, first, last, conditions)
        held += n
        if t is not None:
            top = t if top is None else max(top, t)
        if n:
            repeated.append(f"{a} vs {b}")
    if held:
        which = repeated[0] if len(repeated) == 1 else f"{len(repeated)} of the {len(pairs_of_bots)} pairings"
        print(f"playground {command}: the store already holds {held} games of {which} with seeds in {first}..{last}, "
              f"the ones this run plays; its games are recorded too, so a deterministic pair counts them twice in "
              f"the tallies. For new games give --seed {max(top, last) + 1} (after every seed stored now), or --no-db.",
              file=sys.stderr, flush=True)
    return held


def warn_changed_files(specs: list[str], versions, command: str) -> None:
    """Say when a bot's file changed while its games were played: they are stored as the version
    it had at the start, which worker processes that loaded it later may not have played."""
    for spec, version in zip(specs, versions):
        if version is not None and file_version(spec) != version:
            print(f"playground {command}: {spec} changed while its games were played; they are recorded as the "
                  "file it was at the start (games the workers played after the change may be the new one's)",
                  file=sys.stderr)


def progress_bar(total: int, enabled: bool, desc: str):
    """A bar on a terminal; in a log or a pipe, a plain line now and then (a bar there is a
    stream of carriage-return redraws); nothing when not ``enabled``."""
    from tqdm import tqdm

    if enabled and not sys.stderr.isatty():
        return ProgressLines(total, desc)
    # no monitor thread: with a second thread alive the worker pool cannot simply fork and
    # falls back to the slower forkserver start
    tqdm.monitor_interval = 0
    return tqdm(total=total, unit="game", desc=desc, file=sys.stderr, disable=not enabled, leave=False)


class ProgressLines:
    """The bar's twin for logs: ``DESC: 12/200 games, 4.1 games/s`` at the first games, then at
    most every ``every`` seconds and at the end, each a line of its own."""

    def __init__(self, total: int, desc: str, every: float = PROGRESS_LINE_SECONDS):
        self.total, self.desc, self.every = total, desc, every
        self.n, self._start, self._said = 0, time.monotonic(), None

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if self._said is None or now - self._said >= self.every or self.n >= self.total:
            self._said = now
            rate = self.n / max(now - self._start, 1e-9)
            print(f"{self.desc}: {self.n}/{self.total} games, {rate:.1f} games/s", file=sys.stderr, flush=True)

    def write(self, text: str, file=None) -> None:
        print(text, file=file or sys.stderr, flush=True)

    def close(self) -> None:
        pass

    def __enter__(self) -> "ProgressLines":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _refuse_idle_flags(args: argparse.Namespace) -> None:
    """A flag that would do nothing is a mistake worth hearing about (as ``train`` says too)."""
    idle = [f"--{name}: an --sprt option" for name in ("alpha", "beta") if getattr(args, name) is not None and args.sprt is None]
    idle += [f"--{name.replace('_', '-')}: a --style option" for name in ("style_games", "demos_root")
             if getattr(args, name) is not None and not args.style]
    if idle:
        raise CliError("; ".join(idle) + " (drop it, or add what it goes with)")
    args.alpha = 0.05 if args.alpha is None else args.alpha
    args.beta = 0.05 if args.beta is None else args.beta
    args.style_games = 20 if args.style_games is None else args.style_games


def run(args: argparse.Namespace) -> int:
    _refuse_idle_flags(args)
    if args.games < 1:
        raise CliError(f"--games must be at least 1, got {args.games}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise CliError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    check_workers(args.workers)
    check_backend_or_fail(args.backend)
    sprt = parse_sprt(args.sprt, args.alpha, args.beta)
    arena_class(args.arena)  # unknown arena -> error listing the valid ones
    a = make_policy(args.a, args.arena).spec  # unknown spec -> error listing the valid ones
    b = make_policy(args.b, args.arena).spec
    pairs = (args.games + 1) // 2

    def check_seeds(seed: int) -> None:
        argtypes.check_seed_range(seed, pairs)
        if args.style:  # the style games play on their own seeds, from --seed + STYLE_SEED_OFFSET
            argtypes.check_seed_range(seed, (args.style_games + 1) // 2, STYLE_SEED_OFFSET, "pairs of --style games")

    check_seeds(0 if args.seed is None else args.seed)  # before the store and the datasets (a default is known later)
    reference = style_reference(args) if args.style else None
    store = open_store(args.db, args.no_db)
    if a == b and store is not None:  # (a sanity check of the seats, say; the tallies list no side against itself)
        store.close()
        store = None
        print(f"playground eval: A and B are the same bot ({a}): its games are played and reported, not recorded "
              f"(a bot against itself has no tally or rating)", file=sys.stderr)
    versions = (file_version(a), file_version(b))  # as the bots play, before a retrain can rewrite a file
    conditions = run_conditions(args)
    chosen = args.seed is not None  # (a default seed comes after every stored one: it repeats none)
    reach = max(pairs, STYLE_SEED_OFFSET + (args.style_games + 1) // 2) if args.style else pairs
    args.seed = first_seed(args, store, [(a, b)], pairs, "eval", conditions, reach)
    check_seeds(args.seed)
    repeated = (warn_repeated(store, args.arena, [(a, b)], args.seed, args.seed + pairs - 1, "eval", conditions)
                if store and chosen else 0)
    if store is not None:
        warn_conditions(args, "eval")

    recorded = GamesAsTheyFinish(store, args.arena, "eval", conditions)

    def record(results) -> None:
        recorded.add((a, b), a, b, versions, results)

    with progress_bar(2 * pairs, not (args.json or args.no_progress), f"{a} vs {b}") as bar:
        run_ = evaluate(
            args.arena, a, b, pairs=pairs, seed=args.seed, workers=args.workers, backend=args.backend,
            sprt=sprt, time_limit=args.time_limit, move_time=args.move_time, progress=bar.update, on_results=record,
        )
    out = dict(run_.summary)
    out.update(
        seed=args.seed,
        seeds=[args.seed, args.seed + out["pairs"] - 1],
        workers=run_.workers_used,  # (what played: --workers 64 for one chunk is this process)
        workers_asked=args.workers,
        backend=args.backend,
        stopped_early=run_.stopped_early,  # (the SPRT's verdict)
        stopped_by_error=run_.error is not None,  # (a bot's error; "error" says which)
        interrupted=run_.interrupted,
        wall_seconds=run_.wall_seconds,
        games_per_second=games_per_second(out["games"], run_.wall_seconds),
        db=None,
        match_id=None,
    )
    if store is not None:
        try:  # what was not stored as it came: the pairs of a chunk a stop or an error cut short
            record(recorded.rest((a, b), run_.results))
            if recorded.stored:
                out["repeated_games"] = repeated  # (said before the games, so a run can be stopped and re-seeded)
                warn_changed_files([a, b], versions, "eval")
                out.update(db=str(store.path), match_id=recorded.matches[(a, b)])
        finally:
            store.close()
    if run_.error is not None:  # the games before it are reported (and recorded), as after a stop; then the error
        out["error"] = {"message": first_line(run_.error), "seed": run_.error_seed}
        if run_.results:
            print(json.dumps(out) if args.json else format_report(out, run_))
            where = f"recorded in {out['db']}" if out["db"] else "not recorded (--no-db)"
            print(f"playground eval: a bot's error stopped the run after {len(run_.results)} games; the report above "
                  f"is of those, {where}", file=sys.stderr)
        elif args.json:
            print(json.dumps(out))
        if run_.error_seed is not None:
            print(f"playground eval: replay the failing pair: "
                  f"{match_command(args.arena, a, b, run_.error_seed, args.time_limit, args.move_time)}", file=sys.stderr)
        raise run_.error
    if run_.interrupted:  # the pairs played are reported (and recorded); no style games after a Ctrl-C or SIGTERM
        if not run_.results:
            print("playground eval: stopped before a pair of games had finished; nothing played, nothing recorded",
                  file=sys.stderr)
            raise KeyboardInterrupt
        print(json.dumps(out) if args.json else format_report(out, run_))
        return 130
    style = style_report(args, reference) if args.style else None
    if style is not None:
        out["style"] = {"datasets": list(args.style), **style.as_dict()}
    if args.json:
        print(json.dumps(out))
    else:
        print(format_report(out, run_))
        if style is not None:
            print(f"style of {a} against {', '.join(args.style)} ({args.style_games} games vs {b}):")
            print("  " + str(style).replace("\n", "\n  "))
    return SPRT_EXIT[out["sprt"]["verdict"]] if out["sprt"] else 0


def _wdl(d: dict) -> str:
    return f"{d['wins']} / {d['draws']} / {d['losses']}"


def format_report(o: dict, run_: EvalRun | None = None) -> str:
    elo = None if o["elo"] is None else stats.EloEstimate(o["elo"], o["elo_margin"], o["elo_low"], o["elo_high"])
    lines = [
        f"{o['arena']}: {o['a']} (A) vs {o['b']} (B), {o['games']} games = {o['pairs']} pair{'s' * (o['pairs'] != 1)} on seeds "
        f"{o['seeds'][0]}..{o['seeds'][1]}, sides swapped"
        + (" (SPRT stopped early)" if o["stopped_early"] else "")
        + (" (interrupted: the pairs played before the stop)" if o.get("interrupted") else "")
        + (" (stopped by a bot's error: the pairs played before it)" if o.get("error") else ""),
        f"  W / D / L    {_wdl(o)}  (A's view)",
        f"  score        {stats.fmt_pct(o['score'])}  [{stats.fmt_pct(o['score_low'])}, {stats.fmt_pct(o['score_high'])}] Wilson 95%"
        + (f"; [{stats.fmt_pct(o['score_pairs_low'])}, {stats.fmt_pct(o['score_pairs_high'])}] over the pairs, as the Elo"
           if o.get("score_pairs_low") is not None and o["draws"] else ""),
        *([f"  won          {stats.fmt_pct(o['win_rate'])}  [{stats.fmt_pct(o['win_rate_low'])}, "
           f"{stats.fmt_pct(o['win_rate_high'])}] Wilson 95% of all games, a draw no win"] if o["draws"] else []),
        f"  decisive     {stats.fmt_pct(o['decisive_win_rate'])} won of {o['decisive_games']} decisive games",
        f"  Elo          {stats.fmt_elo(elo)}{' (95%, over the pairs)' if elo is not None else ' (a 0% or 100% score, or too few games: no finite Elo)'}"
        f"    LOS {stats.fmt_pct(o['los'])}",
        "  pairs        " + "  ".join(f"{k} {v}" for k, v in zip(("LL", "LD", "DD/WL", "WD", "WW"), o["pentanomial"])),
    ]
    if o["sprt"]:
        s = o["sprt"]
        verdict = {"H1": "H1 accepted", "H0": "H0 accepted", "inconclusive": "inconclusive"}[s["verdict"]]
        lines.append(
            f"  SPRT         elo0 {s['elo0']:g}, elo1 {s['elo1']:g}, alpha {s['alpha']:g}, beta {s['beta']:g}: "
            f"llr {s['llr']:.2f}, bounds [{s['lower']:.2f}, {s['upper']:.2f}] -> {verdict}"
        )
    for seat in (0, 1):
        d = o["by_seat"][f"seat{seat}"]
        lines.append(f"  A in seat {seat}  {_wdl(d)}  score {stats.fmt_pct(d['score'])}")
    ends = ", ".join(f"{k or '?'} {v}" for k, v in o["end_causes"].items())
    draws = ", ".join(f"{k or '?'} {v}" for k, v in o["draws_by_cause"].items()) or "none"
    lines += [
        f"  ends         {ends}; draws by cause: {draws}",
        *(f"  forfeit      {line}" for line in forfeit_lines(o.get("forfeits") or ())),
        f"  scoreboard   {o['score_name']} at the end: A {o['score_means'][0]:.2f} : B {o['score_means'][1]:.2f} per game, "
        f"{_total(o['score_totals'][0])} : {_total(o['score_totals'][1])} in all",
        f"  length       mean {o['mean_game_seconds']:.1f} s of play ({o['mean_game_steps']:.0f} physics steps at 60 Hz)",
        f"  speed        {o['games_per_second']:.1f} games/s, {o['wall_seconds']:.2f} s wall, {o['workers']} worker(s), {o['backend']}",
    ]
    if o["db"]:
        lines.append(f"  recorded in  {o['db']} (match {o['match_id'][:8]})")
    return "\n".join(lines)
