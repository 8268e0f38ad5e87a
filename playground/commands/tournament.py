"""``playground tournament``: a round robin with crosstable, Bradley-Terry Elo, openskill and a report."""

from __future__ import annotations

import argparse
import datetime as dt
import html
import json
import shlex
import sys
from pathlib import Path

from agents.specs import SPEC_KINDS, make_policy, valid_spec_help
from envs.registry import ARENAS, arena_class
from playground.bot_versions import file_version
from playground.commands.eval import (NEW_SEED_HELP, GamesAsTheyFinish, check_backend_or_fail, check_workers, first_seed,
                                      match_command, open_store, progress_bar, run_conditions, warn_changed_files,
                                      warn_conditions, warn_repeated)
from playground.errors import CliError, first_line
from playground.evaluate import BACKENDS, Tournament, games_per_second, run_tournament
from playground import argtypes

PRIOR_SD_ELO = 500.0  # Gaussian prior on each rating: keeps a 100 % score finite, barely moves the rest


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tournament",
        help="round robin between bots: crosstable, Elo, openskill, HTML report",
        description=(
            "Play every SPEC against every other, GAMES games per pairing in seeded pairs with "
            "seats swapped (every pairing uses the same seeds). Prints the crosstable and "
            "ratings: Bradley-Terry Elo (draws as half wins, mean 0) with bootstrap 95% "
            "intervals over game pairs, and the openskill (Plackett-Luce) ordinal. Writes "
            "report.html, heatmap.png and results.json to --out, and records the games in the store. "
            "A bot's own error (a py: bot that raises, any bot's controls out of range) loses that game by forfeit and "
            "the round robin goes on; the report lists each bot's forfeits with its first error "
            "(the exit status stays 0: a forfeit is a result; results.json's forfeits lists them)."
        ),
    )
    p.add_argument("arena", help=f"arena to play ({', '.join(ARENAS)})")
    p.add_argument("specs", metavar="SPEC", nargs="+",
                   help=f"two or more policy specs ({', '.join(valid_spec_help())}); a file spec with a wildcard, "
                        f"quoted ('py:class/*/bot.py'), enters every file it matches")
    p.add_argument("--games", type=int, default=20, help="games per pairing, rounded up to pairs (default: 20)")
    p.add_argument("--out", default=None, help="report folder (default: ./tournament-ARENA-TIMESTAMP)")
    p.add_argument("--force", action="store_true", help="write into an --out folder that already holds a report")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default: 1, in this process)")
    p.add_argument("--backend", default="local", choices=BACKENDS, help="where games run (default: local processes)")
    p.add_argument("--seed", type=argtypes.seed, default=None, help=NEW_SEED_HELP.replace("these bots", "these pairings"))
    p.add_argument("--time-limit", type=argtypes.seconds, default=None, help="seconds of play per game (default: the arena's)")
    p.add_argument("--move-time", type=argtypes.move_seconds, default=None, metavar="SECONDS", help=argtypes.MOVE_TIME_HELP)
    p.add_argument("--skip-broken", action="store_true",
                   help="leave out the bots that cannot be built (a py: file with a syntax error or a failing import, "
                        "a missing or damaged file) and play the rest; the report names them. Without it every such "
                        "bot is named and nothing is played")
    p.add_argument("--bootstrap", type=int, default=200, help="bootstrap resamples for the Elo intervals (default: 200)")
    p.add_argument("--mute-bots", action="store_true", help="drop what py: bots print (by default it goes to stderr, beside the progress)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object instead of tables (specs, players and crosstable in rank order, "
                        "best first; entered_as lists the specs as given)")
    p.add_argument("--db", default=None, help="SQLite store to record games in (default: the user data folder)")
    p.add_argument("--no-db", action="store_true", help="do not record the games")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar (a terminal gets a bar; a log or a pipe a line every 10 s)")
    p.set_defaults(func=run)


def _identity(spec: str, policy) -> tuple:
    """What makes two specs the same bot: a built-in's own spec, or the policy class and the
    resolved file of a file-backed one (``kind:PATH`` or a bare ``PATH.safetensors``)."""
    kind, sep, arg = spec.partition(":")
    if kind in ("random", "heuristic"):
        return (spec,)
    path = arg if sep and kind in SPEC_KINDS else spec
    return (type(policy).__name__, str(Path(path).expanduser().resolve()))


def _expanded(specs: list[str]) -> list[str]:
    """Specs with a wildcard in their file (``'py:class/*/bot.py'``, quoted so the shell leaves it)
    as one spec per matching file, in order; the others as given."""
    import glob

    out = []
    for spec in specs:
        kind, sep, rest = spec.partition(":")
        prefix, path = (f"{kind}:", rest) if sep and kind in SPEC_KINDS else ("", spec)
        if not any(c in path for c in "*?[") or not path.endswith((".py", ".safetensors", ".zip", ".json")):
            out.append(spec)
            continue
        found = sorted(glob.glob(str(Path(path).expanduser()), recursive=True))
        if not found:
            raise CliError(f"{spec}: no file matches {path}")
        out += [prefix + f for f in found]
    return out


def _built(args: argparse.Namespace) -> tuple[list, list[dict]]:
    """Every SPEC built for the arena, and the ones that cannot be (``--skip-broken``: left out and
    said; without it, a class's five broken bots are named at once, not one per run)."""
    policies, broken = [], []
    for spec in _expanded(args.specs):
        try:
            policies.append(make_policy(spec, args.arena))
        except Exception as exc:  # noqa: BLE001 - whatever stops a bot being built is its reason
            broken.append((spec, exc))

    def reason(spec: str, exc: Exception) -> str:
        text = first_line(exc)  # (most begin with the spec, which the list gives already)
        return text[len(repr(spec)) + 2:] if text.startswith(f"{spec!r}: ") else text

    if broken and not args.skip_broken:
        if len(broken) == 1:  # (its own message, as any command gives it)
            print("playground tournament: --skip-broken plays the other bots without it", file=sys.stderr)
            raise broken[0][1]
        raise CliError(f"{len(broken)} bots cannot play {args.arena} (--skip-broken plays the others):\n"
                       + "\n".join(f"  {spec}: {reason(spec, exc)}" for spec, exc in broken))
    left_out = [{"spec": spec, "reason": reason(spec, exc)} for spec, exc in broken]
    for item in left_out:
        print(f"playground tournament: left out {item['spec']}: {item['reason']}", file=sys.stderr)
    return policies, left_out


def run(args: argparse.Namespace) -> int:
    if args.games < 1:
        raise CliError(f"--games must be at least 1, got {args.games}")
    if args.bootstrap < 0:
        raise CliError(f"--bootstrap must be 0 or more, got {args.bootstrap}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise CliError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    check_workers(args.workers)
    check_backend_or_fail(args.backend)
    arena_class(args.arena)
    policies, left_out = _built(args)
    specs = [p.spec for p in policies]
    if len(specs) < 2:
        raise CliError("a tournament needs at least two specs" + (" that can play" if left_out else ""))
    same: dict[tuple, list[str]] = {}  # one bot under two spellings (PATH, dqn:PATH, ./PATH) is still one bot
    for spec, policy in zip(specs, policies):
        same.setdefault(_identity(spec, policy), []).append(spec)
    dupes = [" = ".join(dict.fromkeys(group)) for group in same.values() if len(group) > 1]
    if dupes:
        raise CliError(f"each spec may enter once; repeated: {', '.join(dupes)}")
    out_dir = Path(args.out) if args.out else Path(f"tournament-{args.arena}-{dt.datetime.now():%Y%m%d-%H%M%S}")
    if (out_dir / "results.json").exists() and not args.force:  # before the games: nothing is lost either way
        raise CliError(f"{out_dir} already holds a tournament report; pick another --out or pass --force to replace it")
    # before the report folder is made (a default seed is known once the store is open: checked again then)
    argtypes.check_seed_range(0 if args.seed is None else args.seed, (args.games + 1) // 2)
    if out_dir.exists() and not out_dir.is_dir():
        raise CliError(f"--out {out_dir} is a file; the report is a folder (results, heatmap, ratings): pick another --out")
    store = open_store(args.db, args.no_db)
    versions = [file_version(s) for s in specs]  # as the bots play, before a retrain can rewrite a file
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"cannot create the report folder {out_dir}: {exc.strerror}") from None
    pairs = (args.games + 1) // 2
    n_matchups = len(specs) * (len(specs) - 1) // 2
    conditions = run_conditions(args)
    pairings = [(specs[i], specs[j]) for i in range(len(specs)) for j in range(i + 1, len(specs))]
    chosen = args.seed is not None  # (a default seed comes after every stored one: it repeats none)
    args.seed = first_seed(args, store, pairings, pairs, "tournament", conditions)
    argtypes.check_seed_range(args.seed, pairs)
    if store is not None:
        warn_conditions(args, "tournament")
        if chosen:
            warn_repeated(store, args.arena, pairings, args.seed, args.seed + pairs - 1, "tournament", conditions)

    with progress_bar(2 * pairs * n_matchups, not (args.json or args.no_progress), f"{args.arena} round robin") as bar:
        warned: set[str] = set()

        def on_forfeit(spec: str, r) -> None:  # the first one at once: a long run can be stopped and the bot fixed
            if spec not in warned:
                warned.add(spec)
                bar.write(f"playground tournament: {spec} lost a game by its own error{' or on time' * bool(args.move_time)}; "
                          f"it forfeits every game it fails and the round robin goes on.\n{r.error}", file=sys.stderr)

        recorded = GamesAsTheyFinish(store, args.arena, "tournament", conditions)

        def record(key: tuple[int, int], rs) -> None:
            i, j = key
            recorded.add(key, specs[i], specs[j], (versions[i], versions[j]), rs)

        t = run_tournament(args.arena, specs, pairs=pairs, seed=args.seed, workers=args.workers,
                           backend=args.backend, time_limit=args.time_limit, move_time=args.move_time, progress=bar.update,
                           on_forfeit=on_forfeit, on_results=record)
    if store is not None:  # the games first: a Ctrl-C must not lose those played
        try:  # what was not stored as it came: the pairs of a chunk a stop cut short
            for key, rs in t.results.items():
                record(key, recorded.rest(key, rs))
            warn_changed_files(specs, versions, "tournament")
        finally:
            store.close()
    if t.interrupted:
        played = sum(len(rs) for rs in t.results.values())
        if created and out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()
        kept = f"; they are recorded in {store.path}" if store is not None and played else ""
        rows = partial_pairings(t, 2 * pairs)
        if not rows:
            why = "nothing to report."
        elif n_matchups == 1 or len({r["games"] for r in rows}) == 1 and len(rows) == n_matchups:
            why = "no table or ratings for a round robin cut short; the games played follow."
        else:  # ranking bots on unequal numbers of games would mislead
            why = "no table or ratings: the pairings played unequal numbers of games; each pairing's own results follow."
        print(f"playground tournament: interrupted after {played} of {2 * pairs * n_matchups} games{kept}; {why}",
              file=sys.stderr)
        if args.json:
            print(json.dumps({"arena": args.arena, "interrupted": True, "pairings": rows}))
        elif rows:
            print(f"{args.arena} round robin, stopped: each pairing's games so far (W-D-L from the first's view)")
            width = max(len(f"{r['a']} vs {r['b']}") for r in rows)
            for r in rows:
                done = "complete" if r["complete"] else f"{r['games']} of {r['of']} games"
                print(f"  {(r['a'] + ' vs ' + r['b']).ljust(width)}  {r['wins']}-{r['draws']}-{r['losses']}  ({done})")
        return 130
    report = build_report(t, bootstrap=args.bootstrap, seed=args.seed)
    report.update(seeds=[args.seed, args.seed + pairs - 1], workers=args.workers, out=str(out_dir),
                  time_limit=args.time_limit, move_time=args.move_time,
                  db=None if store is None else str(store.path), left_out=left_out)
    write_report(report, out_dir)
    if args.json:
        print(json.dumps(report))
    else:
        print(format_text(report))
    return 0


def replay_command(rep: dict, f: dict) -> str:
    """The ``playground match`` that plays a forfeit's pair again, and stops at the error with its traceback
    (one lost on time loses it again there, as the clock is a result, not an error)."""
    return match_command(rep["arena"], f["spec"], f["opponent"], f["first_seed"], rep.get("time_limit"),
                         rep.get("move_time"))


def partial_pairings(t: Tournament, games_each: int) -> list[dict]:
    """Each pairing that played a game: its W-D-L from the first spec's view (what a stopped
    round robin can still say without ranking bots on unequal numbers of games)."""
    rows = []
    for (i, j), rs in t.results.items():
        if rs:
            wins, losses = sum(r.winner == "A" for r in rs), sum(r.winner == "B" for r in rs)
            rows.append({"a": t.specs[i], "b": t.specs[j], "wins": wins, "draws": len(rs) - wins - losses,
                         "losses": losses, "games": len(rs), "of": games_each, "complete": len(rs) == games_each})
    return rows


def forfeit_lines(rep: dict) -> list[str]:
    """One line per bot that forfeited: how many games, its first error, how to replay it."""
    how = "by its own error or on time (--move-time)" if rep.get("move_time") else "by its own error"
    return [f"{f['spec']}: forfeited {f['games']} game{'s' * (f['games'] != 1)} {how}, first "
            f"{f['error'].partition(chr(10))[0]}; replay that pair with a fresh bot: {replay_command(rep, f)}"
            for f in rep["forfeits"]]


def build_report(t: Tournament, *, bootstrap: int = 200, seed: int = 0) -> dict:
    """Crosstable and ratings as one JSON-ready dict; players listed strongest first."""
    elo = t.elo(PRIOR_SD_ELO)
    intervals = t.elo_bootstrap(bootstrap, seed=seed, prior_sd_elo=PRIOR_SD_ELO) if bootstrap else [(None, None)] * len(t.specs)
    skill = t.openskill()
    totals = t.totals()
    cross = t.crosstable()
    order = sorted(range(len(t.specs)), key=lambda i: -elo[i])
    games = sum(len(rs) for rs in t.results.values())
    players = [
        {
            "rank": r + 1,
            "spec": t.specs[i],
            "elo": elo[i],
            "elo_low": intervals[i][0],
            "elo_high": intervals[i][1],
            "openskill_mu": skill[i]["mu"],
            "openskill_sigma": skill[i]["sigma"],
            "openskill_ordinal": skill[i]["ordinal"],
            **{k: totals[i][k] for k in ("wins", "draws", "losses", "games", "score")},
            # won or lost every game: the likelihood alone would put this rating at +/- infinity
            "prior_bound": totals[i]["score"] in (0.0, 1.0),
        }
        for r, i in enumerate(order)
    ]
    return {
        "arena": t.arena,
        "specs": [t.specs[i] for i in order],  # ranked, best first; entered_as keeps the command line's order
        "entered_as": list(t.specs),
        "games": games,
        "games_per_pairing": len(next(iter(t.results.values()))),
        "players": players,
        # crosstable[r][c]: the r-th ranked spec's result against the c-th (None on the diagonal)
        "crosstable": [[cross[i][j] for j in order] for i in order],
        "elo_method": f"Bradley-Terry MAP, draws as half wins, Gaussian prior sd {PRIOR_SD_ELO:g} Elo, mean 0; "
                      + (f"95% intervals from {bootstrap} bootstrap resamples of game pairs "
                         "(each pairing's pool holds one even pseudo pair, so a sweep keeps some doubt)"
                         if bootstrap else "no intervals (--bootstrap 0)"),
        "written": dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "wall_seconds": t.wall_seconds,
        "games_per_second": games_per_second(games, t.wall_seconds),
        # games a bot lost by raising (counted as losses above), with its first error in full
        "forfeits": t.forfeits(),
    }


def _cell_text(c: dict | None) -> str:
    return "-" if c is None else f"{100 * c['score']:.0f}% {c['wins']}-{c['draws']}-{c['losses']}"


def _interval(p: dict) -> str:
    if p["elo_low"] is None:
        return "-"  # --bootstrap 0
    return f"[{p['elo_low']:+.0f}, {p['elo_high']:+.0f}]" + ("*" if p["prior_bound"] else "")


PRIOR_NOTE = "* won or lost every game: the data put no limit on this rating; its value and interval come from the prior"


def format_text(rep: dict) -> str:
    specs = rep["specs"]
    width = max(14, *(len(s) for s in specs))
    cells = [[_cell_text(c) for c in row] for row in rep["crosstable"]]
    cw = max(12, *(len(x) for row in cells for x in row))
    lines = [
        f"{rep['arena']} round robin: {len(specs)} specs, {rep['games_per_pairing']} games per pairing "
        f"(seeds {rep['seeds'][0]}..{rep['seeds'][1]}, sides swapped), {rep['games']} games",
        "",
        " " * (width + 4) + "".join(f"{i + 1:>{cw}}" for i in range(len(specs))) + f"{'score':>9}",
    ]
    for r, (p, row) in enumerate(zip(rep["players"], cells)):
        lines.append(f"{r + 1:>2}. {p['spec']:<{width}}" + "".join(f"{x:>{cw}}" for x in row) + f"{100 * p['score']:>8.1f}%")
    lines += ["", f"{'':4}{'spec':<{width}}{'Elo':>8}  {'95% (bootstrap)':<18}{'openskill':>10}  W-D-L"]
    for p in rep["players"]:
        lines.append(
            f"{p['rank']:>2}. {p['spec']:<{width}}{p['elo']:>+8.0f}  {_interval(p):<18}{p['openskill_ordinal']:>10.2f}"
            f"  {p['wins']}-{p['draws']}-{p['losses']}"
        )
    lines += [
        "",
        f"Ranked by Elo. Elo: {rep['elo_method']}. openskill: Plackett-Luce ordinal (mu - 3 sigma), the number "
        f"`playground leaderboard` sorts by, so the two orders can differ.",
        *([PRIOR_NOTE] if any(p["prior_bound"] for p in rep["players"]) else []),
        *(["", "Forfeits (each counted as a loss above):", *forfeit_lines(rep), ""] if rep["forfeits"] else []),
        *(["", "Left out (could not be built, --skip-broken):", *(f"  {b['spec']}: {b['reason']}" for b in rep["left_out"]),
           ""] if rep.get("left_out") else []),
        f"{rep['games_per_second']:.1f} games/s, {rep['wall_seconds']:.2f} s wall; report in {rep['out']}/report.html"
        + (f"; recorded in {rep['db']}" if rep["db"] else ""),
        f"play the winner in the browser: playground serve --arena {rep['arena']} --opponent {shlex.quote(specs[0])}",
    ]
    return "\n".join(lines)


def write_heatmap(rep: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    specs = rep["specs"]
    k = len(specs)
    m = np.full((k, k), np.nan)
    for i, row in enumerate(rep["crosstable"]):
        for j, c in enumerate(row):
            if c is not None:
                m[i, j] = 100 * c["score"]
    from playground.opponents import display_labels

    # checkpoints by file name (the report's tables give the full specs), numbered like the tables
    names = display_labels(specs)  # (two students' bot.py read alice/bot.py and bob/bot.py)
    labels = [f"{n}. {names[spec]}" for n, spec in enumerate(specs, 1)]
    size = 2.0 + 0.9 * k
    fig, ax = plt.subplots(figsize=(size + 2.0, size + 0.5))
    im = ax.imshow(m, cmap="RdYlGn", vmin=0, vmax=100)
    ax.set_xticks(range(k), labels, rotation=35, ha="right")
    ax.set_yticks(range(k), labels)
    ax.set_xlabel("opponent")
    ax.set_ylabel("player (row's score\nagainst column)")
    for i in range(k):
        for j in range(k):
            if not np.isnan(m[i, j]):
                # white on the dark ends of the colour map (near 0% and 100%), black in between
                dark = m[i, j] < 20 or m[i, j] > 80
                ax.text(j, i, f"{m[i, j]:.0f}", ha="center", va="center", fontsize=9, color="white" if dark else "black")
    fig.colorbar(im, ax=ax, label="score %")
    ax.set_title(f"{rep['arena']}: pairwise score\n{rep['games_per_pairing']} games per pairing")
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # long labels and the colour bar's stay inside
    plt.close(fig)


def write_html(rep: dict, path: Path, image: str) -> None:
    e = html.escape
    head = "".join(f"<th>{r + 1}</th>" for r in range(len(rep["specs"])))
    cross_rows = "".join(
        f"<tr><th>{r + 1}. {e(spec)}</th>"
        + "".join(f"<td>{e(_cell_text(c))}</td>" for c in row)
        + f"<td>{100 * p['score']:.1f}%</td></tr>"
        for r, (spec, row, p) in enumerate(zip(rep["specs"], rep["crosstable"], rep["players"]))
    )
    rating_rows = "".join(
        f"<tr><td>{p['rank']}</td><td>{e(p['spec'])}</td><td>{p['elo']:+.0f}</td><td>{e(_interval(p))}</td>"
        f"<td>{p['openskill_ordinal']:.2f}</td><td>{p['openskill_mu']:.2f} &plusmn; {p['openskill_sigma']:.2f}</td>"
        f"<td>{p['wins']}-{p['draws']}-{p['losses']}</td><td>{100 * p['score']:.1f}%</td></tr>"
        for p in rep["players"]
    )
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{e(rep['arena'])} round robin</title>
<style>body{{font-family:system-ui,sans-serif;margin:2em;}} table{{border-collapse:collapse;margin:1em 0;}}
th,td{{border:1px solid #ccc;padding:.3em .6em;text-align:right;}} th{{background:#f4f4f4;}}
td{{white-space:nowrap;}}</style></head>
<body>
<h1>{e(rep['arena'])} round robin</h1>
<p>{len(rep['specs'])} specs, {rep['games_per_pairing']} games per pairing in seeded pairs with seats swapped
(seeds {rep['seeds'][0]}..{rep['seeds'][1]}), {rep['games']} games in all. Written {e(rep.get('written', '?'))}.</p>
<h2>Ratings</h2>
<table><tr><th>#</th><th>spec</th><th>Elo</th><th>95% (bootstrap)</th><th>openskill ordinal</th><th>mu &plusmn; sigma</th><th>W-D-L</th><th>score</th></tr>
{rating_rows}</table>
<p>{e(rep['elo_method'])}. openskill: Plackett-Luce, ordinal = mu &minus; 3 sigma.</p>
{f"<p>{e(PRIOR_NOTE)}</p>" if any(p["prior_bound"] for p in rep["players"]) else ""}
{_left_out_html(rep)}{_forfeits_html(rep)}<h2>Crosstable</h2>
<p>Each cell: the row's score against the column, then its wins-draws-losses.</p>
<table><tr><th></th>{head}<th>score</th></tr>
{cross_rows}</table>
<h2>Pairwise score</h2>
<img src="{e(image)}" alt="heatmap of pairwise score percentages">
</body></html>
"""
    path.write_text(page, encoding="utf-8")


def _left_out_html(rep: dict) -> str:
    if not rep.get("left_out"):
        return ""
    e = html.escape
    items = "".join(f"<li><b>{e(b['spec'])}</b>: {e(b['reason'])}</li>" for b in rep["left_out"])
    return f"<h2>Left out</h2>\n<p>Bots that could not be built (--skip-broken), so they played no game.</p><ul>{items}</ul>\n"


def _forfeits_html(rep: dict) -> str:
    if not rep["forfeits"]:
        return ""
    e = html.escape
    items = "".join(
        f"<li><b>{e(f['spec'])}</b>: {f['games']} game{'s' * (f['games'] != 1)}, first against {e(f['opponent'])} "
        f"on seed {f['first_seed']}. Replay that pair with a fresh bot (what it keeps across games starts empty): <code>{e(replay_command(rep, f))}</code><pre>{e(f['error'])}</pre></li>"
        for f in rep["forfeits"]
    )
    return f"<h2>Forfeits</h2>\n<p>Games a bot lost by its own error; each counts as a loss above.</p><ul>{items}</ul>\n"


def write_report(rep: dict, out_dir: Path) -> None:
    write_heatmap(rep, out_dir / "heatmap.png")
    write_html(rep, out_dir / "report.html", "heatmap.png")
    (out_dir / "results.json").write_text(json.dumps(rep, indent=1), encoding="utf-8")
    print(f"report written to {out_dir / 'report.html'}", file=sys.stderr)
