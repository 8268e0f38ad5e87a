"""Head-to-head evaluation and round-robin tournaments over seeded, side-swapped game pairs.

How it avoids bias
    Every game is half of a **pair**: both games use the same arena seed with the two
    policies swapping seats (``agents.play.play_pair``), so a lucky spawn or a seat
    advantage helps both sides equally. Pair ``i`` of a run uses seed ``seed + i``.
    Results are always reduced in pair order, so the same seeds give the same numbers
    whatever the number of worker processes, and an SPRT stops at the same pair.

How it runs
    Pairs are cut into chunks of ``CHUNK_PAIRS`` (a fixed size, never derived from the
    worker count, so early stopping is reproducible). ``workers=1`` plays in this process;
    more workers use a ``ProcessPoolExecutor`` that forks (when nothing fork-unsafe such
    as torch or another thread is loaded) or else uses the "forkserver" start method (or
    "spawn"), and each worker builds its own policies from their spec strings and keeps
    torch to one thread. The optional Ray backend (``backend="ray"``) runs the same chunks as
    Ray tasks: on a private local instance bound to 127.0.0.1 with ``workers`` CPUs (started
    and shut down by the run), or on the cluster ``RAY_ADDRESS`` names. Either way the results
    are reduced in chunk order, so they are identical to the local backend's. Checkpoint
    specs are paths: on a cluster every node must see them at the same path.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, wait
from dataclasses import dataclass

from agents.bot_calls import WATCH_THREAD, watch_stuck_bots
from agents.child_process import die_with_parent
from agents.play import BOT_ERRORS, DOUBLE_FORFEIT, GameResult, play_pair
from agents.policy import Policy
from agents.specs import make_policy, spec_file
from envs.arena import PHYSICS_DT
from envs.registry import arena_class
from playground import stats

CHUNK_PAIRS = 8  # pairs per unit of work: ~16 games, a few ms to a few s of CPU
BACKENDS = ("local", "ray")
RAY_INSTALL_HINT = 'pip install -c constraints.txt -e ".[ray]"'
RAY_OBJECT_STORE_BYTES = 128 * 1024**2  # results are a few kB per chunk; keeps /dev/shm use small


class BackendUnavailable(RuntimeError):
    """The requested backend cannot run here; the message says how to install it."""


# ---------------------------------------------------------------- units of work


@dataclass(frozen=True)
class Chunk:
    """Consecutive pairs of one matchup; only plain data, so it pickles cheaply."""

    index: int  # position in the run: results are reduced in this order
    arena: str
    a_spec: str
    b_spec: str
    seeds: tuple[int, ...]  # one per pair
    time_limit: float | None = None
    matchup: int = 0  # which pairing of a tournament this chunk belongs to
    forfeit: bool = False  # a bot's error loses it the game instead of ending the run
    move_time: float | None = None  # seconds per decision; a bot over it loses that game on time


def make_chunks(
    arena: str, a_spec: str, b_spec: str, seed: int, pairs: int, *,
    time_limit: float | None = None, matchup: int = 0, start_index: int = 0, chunk_pairs: int = CHUNK_PAIRS,
    forfeit: bool = False, move_time: float | None = None,
) -> list[Chunk]:
    seeds = list(range(seed, seed + pairs))
    return [
        Chunk(start_index + k, arena, a_spec, b_spec, tuple(seeds[i : i + chunk_pairs]), time_limit, matchup, forfeit,
              move_time)
        for k, i in enumerate(range(0, pairs, chunk_pairs))
    ]


# per process: built once, reset before every game; keyed by side so A and B are separate
# objects even when they are the same spec (one shared object would share its RNG and state),
# and by file time so an overwritten checkpoint is reloaded
_POLICIES: dict[tuple, Policy] = {}
_TORCH_LIMITED = False


def _limit_torch_threads() -> None:
    """One intra-op thread per worker: K workers must not start K x cores torch threads."""
    global _TORCH_LIMITED
    if not _TORCH_LIMITED and "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
        _TORCH_LIMITED = True


def _init_worker() -> None:
    die_with_parent()  # a parent killed with -9 runs no shutdown: the kernel ends the workers
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _limit_torch_threads()
    watch_stuck_bots()  # a py: bot stuck in act is named, not just a frozen progress bar


def _policy(spec: str, arena: str, side: str) -> Policy:
    found = spec_file(spec)  # (any kind: eps:, markov:...:norules and py: name their file apart)
    mtime = found.stat().st_mtime_ns if found is not None else None
    key = (arena, spec, side, mtime)
    if key not in _POLICIES:
        _POLICIES[key] = make_policy(spec, arena)
        _limit_torch_threads()
    return _POLICIES[key]


class ChunkError(Exception):
    """A bot's own error stopped a chunk (no forfeits asked for): ``error`` is it, ``partial``
    the chunk's whole pairs played before it, ``seed`` the pair it happened in. Pickles with
    its arguments, so a worker process hands back what it played."""

    def __init__(self, error: Exception, partial: list[GameResult], seed: int):
        super().__init__(error, partial, seed)
        self.error, self.partial, self.seed = error, partial, seed


def play_chunk(chunk: Chunk, on_pair: Callable[[list[GameResult]], None] | None = None) -> list[GameResult]:
    """Play a chunk's pairs (two games per seed, A in seat 0 then seat 1); ``on_pair`` hears of
    each pair as it ends. A Ctrl-C (or SIGTERM) leaves with the chunk's whole pairs played so far
    on the exception (``partial``, with ``chunk``): a stop keeps every game that had finished."""
    a = _policy(chunk.a_spec, chunk.arena, "A")
    b = _policy(chunk.b_spec, chunk.arena, "B")
    out: list[GameResult] = []
    try:
        for seed in chunk.seeds:
            try:
                pair = play_pair(chunk.arena, a, b, seed, time_limit=chunk.time_limit, forfeit=chunk.forfeit,
                                 move_time=chunk.move_time)
            except BOT_ERRORS as exc:
                raise ChunkError(exc, out, seed) from None
            out.extend(pair)
            if on_pair is not None:  # (a progress bar: a Ctrl-C often lands while it draws)
                on_pair(pair)
    except KeyboardInterrupt as exc:
        exc.partial, exc.chunk = list(out), chunk
        raise
    return out


# ---------------------------------------------------------------- running chunks in order

OnChunk = Callable[[Chunk, list[GameResult]], bool]  # return True to stop early
OnPair = Callable[[list[GameResult]], None]  # a pair just played (in-process runs only: progress, not results)


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    # the stuck-bot watch only sleeps and prints: it does not make forking unsafe
    others = [t for t in threading.enumerate() if t is not threading.current_thread() and t.name != WATCH_THREAD]
    if "fork" in methods and "torch" not in sys.modules and not others:
        # nothing fork-unsafe loaded yet (no torch thread pools, no other threads): forking
        # starts workers in milliseconds instead of the ~0.5 s a fresh interpreter needs
        return multiprocessing.get_context("fork")
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        # workers fork from a server that already imported the game code: fast start-up
        ctx.set_forkserver_preload(["agents.play", "agents.specs", "playground.evaluate"])
        return ctx
    return multiprocessing.get_context("spawn")


def _window(workers: int) -> int:
    return 2 * workers  # chunks in flight: keeps every worker busy while we wait on the oldest


def _run_local(chunks: Sequence[Chunk], workers: int, on_chunk: OnChunk, on_pair: OnPair | None = None) -> None:
    if workers == 1 or len(chunks) == 1:  # one chunk: starting processes could only slow it down
        watch_stuck_bots()  # the games run here (a worker watches its own)
        for chunk in chunks:
            if on_chunk(chunk, play_chunk(chunk, on_pair)):
                return
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=_init_worker)
    pending: dict[int, Future] = {}
    try:
        submitted = 0
        for k in range(len(chunks)):
            while submitted < len(chunks) and len(pending) < _window(workers):
                pending[submitted] = pool.submit(play_chunk, chunks[submitted])
                submitted += 1
            results = pending[k].result()
            del pending[k]
            if on_chunk(chunks[k], results):
                return
    except KeyboardInterrupt as stop:  # keep the chunks that had finished, in order, and an interrupted one's pairs
        if pending:  # a terminal's Ctrl-C reaches the workers too: give the oldest a moment to send what it kept
            wait([pending[min(pending)]], timeout=1.0)
        for k in sorted(pending):
            fut = pending[k]
            if not fut.done() or fut.cancelled():
                break
            exc = fut.exception()
            if exc is None:
                del pending[k]
                if on_chunk(chunks[k], fut.result()):
                    break
                continue
            if isinstance(exc, KeyboardInterrupt) and getattr(exc, "partial", None) is not None:
                stop.partial, stop.chunk = exc.partial, chunks[k]  # (a worker's Ctrl-C: the same terminal's)
            break
        raise
    finally:  # an early stop, Ctrl-C, SIGTERM, a bot's error: the chunks still under way are not wanted
        for fut in pending.values():
            fut.cancel()
        if pending:
            _end_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's processes: a worker stuck in a bot's endless loop would otherwise
    keep ``shutdown`` waiting for ever. (``terminate_workers`` comes only in Python 3.14.)"""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        try:
            proc.terminate()
        except (OSError, AttributeError):
            pass


def _ray_play_chunk(chunk: Chunk) -> list[GameResult]:
    """The Ray task: a Ray worker is a long-lived process like a pool worker, so limit torch first."""
    _init_worker()
    return play_chunk(chunk)


def _start_ray(ray, workers: int) -> bool:
    """Connect to Ray; return True if this call started it (and so must shut it down).

    With ``RAY_ADDRESS`` set, join that cluster. Otherwise start a private single-node
    instance on loopback with ``workers`` CPUs, no dashboard and no usage reporting.
    """
    if ray.is_initialized():
        return False
    if os.environ.get("RAY_ADDRESS"):
        ray.init(log_to_driver=False, logging_level="warning")
        return True
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(
        address="local",
        num_cpus=workers,
        include_dashboard=False,
        log_to_driver=False,
        logging_level="warning",
        _node_ip_address="127.0.0.1",
        object_store_memory=RAY_OBJECT_STORE_BYTES,
    )
    return True


def _run_ray(chunks: Sequence[Chunk], workers: int, on_chunk: OnChunk) -> None:
    """Chunks as Ray tasks (one CPU each), reduced in chunk order like the local backend.

    Tasks carry only the chunk's plain data (spec strings, seeds); every worker builds its
    own policies, so the results are the same as the local backend's for the same seeds.
    On a private instance ``workers`` tasks run at once; on a cluster as many as it has CPUs.
    """
    ray = _import_ray()
    started = _start_ray(ray, workers)
    pending: dict[int, object] = {}
    try:
        cpus = int(ray.cluster_resources().get("CPU", workers))
        window = _window(max(workers, cpus))
        remote = ray.remote(num_cpus=1)(_ray_play_chunk)  # deterministic: a retried chunk gives the same games
        submitted = 0
        for k in range(len(chunks)):
            while submitted < len(chunks) and len(pending) < window:
                pending[submitted] = remote.remote(chunks[submitted])
                submitted += 1
            if on_chunk(chunks[k], ray.get(pending.pop(k))):
                return
    finally:
        for ref in pending.values():
            ray.cancel(ref)
        if started:
            ray.shutdown()


def _import_ray():
    try:
        import ray  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise BackendUnavailable(f"the ray backend needs Ray, which is not installed: {RAY_INSTALL_HINT}") from None
    return ray


def check_backend(backend: str) -> None:
    """Raise BackendUnavailable (with the install command) or ValueError for an unknown backend."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of: {', '.join(BACKENDS)}")
    if backend == "ray":
        _import_ray()


def run_chunks(chunks: Sequence[Chunk], on_chunk: OnChunk, *, workers: int = 1, backend: str = "local",
               on_pair: OnPair | None = None) -> None:
    """Play ``chunks`` and hand each chunk's results to ``on_chunk`` in chunk order.

    Stops (cancelling the work still queued) as soon as ``on_chunk`` returns True; results
    of chunks that finished after the stopping one are discarded, so what is reported
    never depends on the worker count. ``on_pair`` hears of each pair as it ends when the
    games run in this process (for a progress bar; the results still come by ``on_chunk``).
    A KeyboardInterrupt leaves with the whole pairs of the chunk it cut short (``partial``
    and ``chunk`` on it, when there are any), after the chunks before it reached ``on_chunk``.
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    check_backend(backend)
    if backend == "ray":
        _run_ray(chunks, workers, on_chunk)
    else:
        _run_local(chunks, workers, on_chunk, on_pair)


# ---------------------------------------------------------------- head to head


def game_score(r: GameResult) -> float:
    """A's score in one game: 1 win, 0.5 draw, 0 loss."""
    return 1.0 if r.winner == "A" else 0.5 if r.winner is None else 0.0


def pair_scores(results: Sequence[GameResult]) -> list[float]:
    """A's score over each pair (results come as consecutive pairs on one seed)."""
    if len(results) % 2:
        raise ValueError("results must come in whole pairs")
    return [game_score(results[i]) + game_score(results[i + 1]) for i in range(0, len(results), 2)]


def score_totals(results: Sequence[GameResult]) -> list[float]:
    """The arena's final scoreboard (goals, health left, ...) summed over the games, A's then B's."""
    return [sum(r.score[k] for r in results) for k in (0, 1)]


def failed_sides(r: GameResult) -> list[tuple[str, str]]:
    """The sides ("A", "B") that lost ``r`` by their own error or on time, each with its error:
    one for a forfeit, both for a double forfeit (a draw), none otherwise."""
    if r.end_cause == "forfeit":
        return [("B" if r.winner == "A" else "A", r.error)]
    if r.end_cause == DOUBLE_FORFEIT:
        return [("A", r.side_errors[0]), ("B", r.side_errors[1])]
    return []


def forfeits_of(results: Sequence[GameResult], a: str, b: str) -> list[dict]:
    """Per side that lost games by its own error (over the move time, a ``py:`` bot's bug in a
    tournament): its spec, how many games, and the first such game's seed and error, which
    say what to fix (an end cause alone does not)."""
    out: dict[str, dict] = {}
    for r in results:
        for side, error in failed_sides(r):
            entry = out.setdefault(side, {"side": side, "spec": a if side == "A" else b, "games": 0,
                                          "first_seed": r.seed, "error": error})
            entry["games"] += 1
    return [out[k] for k in sorted(out)]


def forfeit_lines(forfeits: Sequence[dict]) -> list[str]:
    """``forfeits_of``'s entries as a report's lines."""
    return [f"{f['spec']} lost {f['games']} game{'s' * (f['games'] != 1)} by forfeit; the first, on seed "
            f"{f['first_seed']}: {(f['error'] or 'no reason recorded').removeprefix(f['spec'] + ': ')}"
            for f in forfeits]


def _wdl(results: Sequence[GameResult]) -> tuple[int, int, int]:
    w = sum(r.winner == "A" for r in results)
    l = sum(r.winner == "B" for r in results)
    return w, len(results) - w - l, l


@dataclass(frozen=True)
class SprtSpec:
    elo0: float
    elo1: float
    alpha: float = 0.05
    beta: float = 0.05

    def __post_init__(self) -> None:
        stats.check_sprt_args(self.elo0, self.elo1, self.alpha, self.beta)

    def test(self, results: Sequence[GameResult]) -> stats.SprtResult:
        """GSPRT on the pentanomial pair counts (pairs are correlated; games within one are not independent)."""
        return stats.sprt(stats.pentanomial(pair_scores(results)), self.elo0, self.elo1, self.alpha, self.beta)


def summarize(
    results: Sequence[GameResult], *, arena: str, a: str, b: str, sprt: SprtSpec | None = None,
) -> dict:
    """Everything ``playground eval`` reports, as one JSON-ready dict, from A's point of view."""
    w, d, l = _wdl(results)
    n = len(results)
    low, high = stats.wilson_interval(w, d, l)
    penta = stats.pentanomial(pair_scores(results))
    # games come in seeded pairs, not independent: the Elo interval is taken over the pairs (as fishtest)
    elo = stats.elo_estimate_pairs(penta)
    by_seat = {}
    for seat in (0, 1):
        rs = [r for r in results if r.a_seat == seat]
        sw, sd, sl = _wdl(rs)
        by_seat[f"seat{seat}"] = {"games": len(rs), "wins": sw, "draws": sd, "losses": sl, "score": stats.score_of(sw, sd, sl)}
    causes: dict[str, int] = {}
    draw_causes: dict[str, int] = {}
    for r in results:
        causes[r.end_cause] = causes.get(r.end_cause, 0) + 1
        if r.winner is None:
            draw_causes[r.end_cause] = draw_causes.get(r.end_cause, 0) + 1
    steps = sum(r.steps for r in results) / n if n else 0.0
    totals = score_totals(results)
    return {
        "arena": arena,
        "a": a,
        "b": b,
        "games": n,
        "pairs": n // 2,
        "wins": w,
        "draws": d,
        "losses": l,
        "score": stats.score_of(w, d, l),
        "score_low": low,  # Wilson, draws as half wins
        "score_high": high,
        # over the pairs, as the Elo interval: narrower when draws are many
        **dict(zip(("score_pairs_low", "score_pairs_high"), stats.score_interval_pairs(penta) or (None, None))),
        # the share of games won, a draw counting as no win (the bars read so): Wilson on wins vs the rest
        "win_rate": w / n if n else None,
        **dict(zip(("win_rate_low", "win_rate_high"), stats.wilson_interval(w, 0, n - w) if n else (None, None))),
        "decisive_games": w + l,
        "decisive_win_rate": w / (w + l) if w + l else None,
        "elo": None if elo is None else elo.elo,
        "elo_margin": None if elo is None else elo.margin,
        "elo_low": None if elo is None else elo.low,
        "elo_high": None if elo is None else elo.high,
        "elo_method": "pentanomial: the 95% interval's variance is taken over the game pairs",
        "los": stats.los(w, l),
        "pentanomial": penta,
        "sprt": None if sprt is None else sprt.test(results).as_dict(),
        "by_seat": by_seat,
        "end_causes": dict(sorted(causes.items())),
        "forfeits": forfeits_of(results, a, b),
        "draws_by_cause": dict(sorted(draw_causes.items())),
        "score_name": arena_class(arena).score_name,
        "score_totals": totals,
        "score_means": [t / n if n else None for t in totals],
        "mean_game_steps": steps,
        "mean_game_seconds": steps * PHYSICS_DT,
    }


@dataclass
class EvalRun:
    summary: dict
    results: list[GameResult]
    stopped_early: bool
    wall_seconds: float
    interrupted: bool = False  # Ctrl-C: ``results`` are the whole pairs played before it
    error: Exception | None = None  # a bot's own error stopped the run: ``results`` are the pairs before it
    error_seed: int | None = None  # the seed of the pair the error happened in
    workers_used: int = 1  # processes that played: one chunk plays in this process, however many were asked for


class _ProgressCount:
    """Games handed to a ``progress`` callback, none twice: pair by pair as they end in this
    process (``on_pair``), and whatever a chunk from a worker adds (``caught_up_to``)."""

    def __init__(self, progress: Callable[[int], None] | None):
        self.progress, self.reported = progress, 0

    def on_pair(self, rs: list[GameResult]) -> None:
        if self.progress:
            self.reported += len(rs)  # (first: a Ctrl-C inside the bar's update must not have it counted again)
            self.progress(len(rs))

    def caught_up_to(self, total: int) -> None:
        if self.progress and total > self.reported:
            behind, self.reported = total - self.reported, total
            self.progress(behind)


def evaluate(
    arena: str,
    a_spec: str,
    b_spec: str,
    *,
    pairs: int,
    seed: int = 0,
    workers: int = 1,
    backend: str = "local",
    sprt: SprtSpec | None = None,
    time_limit: float | None = None,
    move_time: float | None = None,
    progress: Callable[[int], None] | None = None,
    on_results: Callable[[list[GameResult]], None] | None = None,
) -> EvalRun:
    """Play up to ``pairs`` seeded pairs of A against B; with ``sprt`` stop once a bound is crossed.

    The SPRT is checked after every chunk, in pair order. ``progress`` is called with the
    number of games played since its last call: each pair in this process, each chunk from workers.
    ``on_results`` gets each finished chunk's games in pair order, as they come (``eval`` stores
    them then, so a run killed outright keeps its finished chunks); a stop's or an error's cut
    chunk is in the returned results only.
    """
    if pairs < 1:
        raise ValueError(f"need at least one pair of games, got {pairs}")
    results: list[GameResult] = []
    stopped = False
    shown = _ProgressCount(progress)

    def on_chunk(chunk: Chunk, rs: list[GameResult]) -> bool:
        nonlocal stopped
        results.extend(rs)
        shown.caught_up_to(len(results))
        if on_results is not None:
            on_results(rs)
        if sprt is not None and len(results) < 2 * pairs and sprt.test(results).verdict != "inconclusive":
            stopped = True
        return stopped

    start = time.perf_counter()
    interrupted, error, error_seed = False, None, None
    chunks = make_chunks(arena, a_spec, b_spec, seed, pairs, time_limit=time_limit, move_time=move_time)
    used = 1 if backend == "local" and len(chunks) == 1 else min(workers, len(chunks))
    try:
        run_chunks(chunks, on_chunk, workers=workers, backend=backend, on_pair=shown.on_pair)
    except KeyboardInterrupt as exc:  # keep what was played: chunks arrive in pair order, so it is a prefix,
        interrupted = True  # and the chunk cut short adds its whole pairs
        results.extend(getattr(exc, "partial", None) or [])
        shown.caught_up_to(len(results))
    except ChunkError as exc:  # the same prefix, with the failing chunk's pairs before the error
        results.extend(exc.partial)  # (no SPRT verdict on them: the error is what ended the run)
        shown.caught_up_to(len(results))
        error, error_seed = exc.error, exc.seed
    except BOT_ERRORS as exc:  # (one raised outside a game)
        error = exc
    wall = time.perf_counter() - start
    summary = summarize(results, arena=arena, a=a_spec, b=b_spec, sprt=sprt)
    return EvalRun(summary, results, stopped, wall, interrupted, error, error_seed, max(1, used))


# ---------------------------------------------------------------- round robin


@dataclass
class Tournament:
    arena: str
    specs: list[str]
    matchups: list[tuple[int, int]]  # (i, j), i < j: spec i is side A
    results: dict[tuple[int, int], list[GameResult]]  # pairs in seed order, from A's view
    wall_seconds: float = 0.0
    interrupted: bool = False  # Ctrl-C: later matchups hold fewer games, or none

    def forfeits(self) -> list[dict]:
        """Per spec that lost games by its own error: how many, and the first such game."""
        out: dict[int, dict] = {}
        for (i, j), rs in self.results.items():
            for f in forfeits_of(rs, self.specs[i], self.specs[j]):  # (a double forfeit counts for both)
                loser = i if f["side"] == "A" else j
                entry = out.setdefault(loser, {"spec": self.specs[loser], "games": 0, "first_seed": f["first_seed"],
                                               "opponent": self.specs[i + j - loser], "error": f["error"]})
                entry["games"] += f["games"]
        return [out[k] for k in sorted(out)]

    def points_and_games(self, pair_sample: dict[tuple[int, int], Sequence[float]] | None = None):
        """Matrices points[i][j] (what i scored against j) and games[i][j]."""
        k = len(self.specs)
        points = [[0.0] * k for _ in range(k)]
        games = [[0.0] * k for _ in range(k)]
        for (i, j), rs in self.results.items():
            ps = pair_sample[(i, j)] if pair_sample is not None else pair_scores(rs)
            s = float(sum(ps))
            points[i][j] += s
            points[j][i] += 2 * len(ps) - s
            games[i][j] += 2 * len(ps)
            games[j][i] += 2 * len(ps)
        return points, games

    def crosstable(self) -> list[list[dict | None]]:
        """cell[i][j]: i's W/D/L and score against j (None on the diagonal)."""
        k = len(self.specs)
        table: list[list[dict | None]] = [[None] * k for _ in range(k)]
        for (i, j), rs in self.results.items():
            w, d, l = _wdl(rs)
            table[i][j] = {"wins": w, "draws": d, "losses": l, "games": len(rs), "score": stats.score_of(w, d, l)}
            table[j][i] = {"wins": l, "draws": d, "losses": w, "games": len(rs), "score": stats.score_of(l, d, w)}
        return table

    def totals(self) -> list[dict]:
        out = []
        for i in range(len(self.specs)):
            cells = [c for c in self.crosstable()[i] if c is not None]
            w, d, l = (sum(c[key] for c in cells) for key in ("wins", "draws", "losses"))
            out.append({"wins": w, "draws": d, "losses": l, "games": w + d + l, "score": stats.score_of(w, d, l)})
        return out

    def elo(self, prior_sd_elo: float = 500.0) -> list[float]:
        points, games = self.points_and_games()
        return stats.bradley_terry(points, games, prior_sd_elo)

    def elo_bootstrap(self, samples: int = 200, seed: int = 0, prior_sd_elo: float = 500.0) -> list[tuple[float, float]]:
        """95 % percentile intervals of the Bradley-Terry Elo, resampling game pairs within each matchup.

        Each matchup's pool also holds one even pseudo pair (1 point of 2): where every pair came
        out alike (a bot that sweeps random), plain resampling gives the same table every time and
        the interval shrinks to a point, as if 20 pairs had settled the gap exactly. The pseudo
        pair also pulls every resample toward even, which would leave a strong or weak player's
        estimate at one end of its interval (or outside it); so the interval is the resamples'
        spread around their median, placed around the estimate.
        """
        import numpy as np

        rng = np.random.default_rng(seed)
        pools = {key: np.asarray([*pair_scores(rs), 1.0]) for key, rs in self.results.items()}
        draws = []
        for _ in range(samples):
            # as many pairs as were played, drawn from the played ones and the pseudo pair
            sample = {key: ps[rng.integers(0, len(ps), len(ps) - 1)] for key, ps in pools.items()}
            points, games = self.points_and_games(sample)
            draws.append(stats.bradley_terry(points, games, prior_sd_elo))
        arr = np.asarray(draws)
        elo = self.elo(prior_sd_elo)
        lo, mid, hi = (np.percentile(arr, q, axis=0) for q in (2.5, 50.0, 97.5))
        return [(elo[i] - float(mid[i] - lo[i]), elo[i] + float(hi[i] - mid[i])) for i in range(len(self.specs))]

    def openskill(self) -> list[dict]:
        """Plackett-Luce (openskill) mu, sigma and ordinal (mu - 3 sigma) per spec.

        Games are fed round by round (pair k of every matchup, then pair k+1), so no
        matchup is rated entirely before another.
        """
        from openskill.models import PlackettLuce

        model = PlackettLuce()
        ratings = [model.rating(name=s) for s in self.specs]
        longest = max((len(rs) for rs in self.results.values()), default=0)
        for g in range(longest):
            for (i, j) in self.matchups:
                rs = self.results[(i, j)]
                if g >= len(rs):
                    continue
                r = rs[g]
                ranks = [0, 0] if r.winner is None else ([0, 1] if r.winner == "A" else [1, 0])
                [[ratings[i]], [ratings[j]]] = model.rate([[ratings[i]], [ratings[j]]], ranks=ranks)
        return [{"mu": r.mu, "sigma": r.sigma, "ordinal": r.ordinal()} for r in ratings]


def run_tournament(
    arena: str,
    specs: Sequence[str],
    *,
    pairs: int,
    seed: int = 0,
    workers: int = 1,
    backend: str = "local",
    time_limit: float | None = None,
    move_time: float | None = None,
    progress: Callable[[int], None] | None = None,
    forfeit: bool = True,
    on_forfeit: Callable[[str, GameResult], None] | None = None,
    on_results: Callable[[tuple[int, int], list[GameResult]], None] | None = None,
) -> Tournament:
    """Every spec against every other, ``pairs`` seeded side-swapped pairs per matchup (same seeds for all).

    A bot's error loses it that game (``forfeit``; cause ``"forfeit"``, as a crashing chess
    engine loses its game) and the round robin goes on; ``on_forfeit(spec, result)`` hears
    of each such game as its chunk comes in. ``forfeit=False`` ends the run with the error.
    ``on_results((i, j), games)`` gets each finished chunk's games as they come (``tournament``
    stores them then); a stop's cut chunk is in the returned results only.
    """
    specs = list(specs)
    if len(specs) < 2:
        raise ValueError("a tournament needs at least two specs")
    if len(set(specs)) != len(specs):
        raise ValueError(f"each spec may enter once; got duplicates in {specs}")
    if pairs < 1:
        raise ValueError(f"need at least one pair of games per matchup, got {pairs}")
    matchups = [(i, j) for i in range(len(specs)) for j in range(i + 1, len(specs))]
    chunks: list[Chunk] = []
    for m, (i, j) in enumerate(matchups):
        chunks += make_chunks(arena, specs[i], specs[j], seed, pairs, time_limit=time_limit, move_time=move_time, matchup=m,
                              start_index=len(chunks), forfeit=forfeit)
    results: dict[tuple[int, int], list[GameResult]] = {key: [] for key in matchups}

    shown = _ProgressCount(progress)
    played = 0  # games filed in ``results``

    def on_chunk(chunk: Chunk, rs: list[GameResult], finished: bool = True) -> bool:
        nonlocal played
        results[matchups[chunk.matchup]].extend(rs)
        played += len(rs)
        for r in rs if on_forfeit else ():
            for side, _ in failed_sides(r):
                on_forfeit(chunk.a_spec if side == "A" else chunk.b_spec, r)
        shown.caught_up_to(played)
        if finished and on_results is not None:
            on_results(matchups[chunk.matchup], rs)
        return False

    start = time.perf_counter()
    interrupted = False
    try:
        run_chunks(chunks, on_chunk, workers=workers, backend=backend, on_pair=shown.on_pair)
    except KeyboardInterrupt as exc:  # keep the games played; the caller decides what a partial table is worth
        interrupted = True
        if getattr(exc, "partial", None):  # the whole pairs of the chunk it cut short
            on_chunk(exc.chunk, exc.partial, finished=False)
    except ChunkError as exc:  # forfeit=False: the bot's own error ends the run
        raise exc.error from None
    return Tournament(arena, specs, matchups, results, time.perf_counter() - start, interrupted)


def format_seconds(s: float) -> str:
    return f"{s:.2f} s" if s < 100 else f"{s / 60:.1f} min"


def games_per_second(games: int, wall: float) -> float:
    return games / wall if wall > 0 else math.inf
