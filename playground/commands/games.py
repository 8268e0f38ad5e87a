"""``playground games``: every stored game, one row each (or one per match), to read or export.

The tallies and the ladder sum games up; a study needs the games themselves: which series
(match) each round belonged to, whether it was played blind, the seed, how it ended, how long it
took and which version of a bot's file played it. This lists them, filtered, as a table, CSV or
JSON, from the store the web UI, eval and tournament record into. It reads the store without
changing it.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import io
import json
import sqlite3
from pathlib import Path

from envs.arena import PHYSICS_DT
from playground import argtypes
from playground.commands.tallies import (
    aligned,
    as_stored,
    conditions_arg,
    nothing_yet,
    open_to_read,
    since_time,
    stored_name,
)
from playground.errors import CliError, did_you_mean
from playground.output_paths import output_file
from playground.stats import wilson_interval
from playground.store import HUMAN_PREFIX

FORMATS = ("table", "csv", "json")
BLIND_CHOICES = ("include", "only", "exclude")
_FLIP = {"win": "loss", "loss": "win", "draw": "draw", "abandoned": "abandoned"}
_KIND = {"player": "person", "policy": "bot"}
GAME_COLUMNS = ("game", "time", "arena", "match", "source", "blind", "conditions", "player", "player_kind",
                "player_version", "opponent", "opponent_kind", "opponent_version", "player_seat", "outcome", "counted",
                "seed", "physics_steps", "seconds", "end_cause")
MATCH_COLUMNS = ("match", "started", "arena", "source", "blind", "conditions", "player", "opponent", "games", "wins",
                 "draws", "losses", "abandoned", "not_counted", "score", "wilson_low", "wilson_high", "seat0_games",
                 "seat1_games", "best_of", "play_all")
COLUMN_DOCS = (
    "Columns: game (the store's row id), time (when it was stored, local ISO 8601), match (the series it "
    "belongs to: a best-of-N match in the web UI, one eval or tournament pairing), source (ui, eval, "
    "tournament), blind (the blind session's id, empty if not blind), conditions (empty for the arena's own, "
    "else what changed the game: time_limit=15 for a shorter round, move_time=0.05 for a move clock), "
    "player / opponent with their kind "
    "(person, bot) and version (the digest of a file bot's file as it played; empty for people and "
    "built-in bots), player_seat (0 or 1), outcome from the player's side (win, draw, loss, abandoned), "
    "counted (whether the tallies and the ladder of its conditions count it: not an abandoned round, nor a "
    "game of a file bot's earlier version), seed, physics_steps (at 60 Hz) and seconds of play, end_cause. "
    "Without --player or --opponent, player is the side stored first (a person in their own rounds, "
    "an eval's first bot)."
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "games",
        help="every stored game (or match), one row each, as a table, CSV or JSON: a study's raw data",
        description=(
            "One row per stored game, oldest first, or with --per-match one row per match (series) with its "
            "W-D-L, score and Wilson 95% interval, as `tallies` counts them. " + COLUMN_DOCS
            + " Reads the store without changing it."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            "examples:\n"
            "  playground games --player alice --arena tank               alice's rounds, from her side\n"
            "  playground games --player alice --per-match                each series she played: won X of N\n"
            "  playground games --player alice --blind exclude --format csv --out alice.csv\n"
            "  playground games --match 3f2a9c1d                          one series, game by game\n"
            "  playground games --film 313 --gif lost.gif                 watch bot-vs-bot game 313, played again"
        ),
    )
    p.add_argument("--db", default=None, metavar="PATH", help="the store (default: the user data folder's, as serve/eval use)")
    p.add_argument("--arena", default=None, help="only this arena")
    p.add_argument("--player", default=None, metavar="NAME",
                   help="only games of this person (or bot spec), each from their side")
    p.add_argument("--opponent", default=None, metavar="SPEC",
                   help="only games against this bot spec (or human:NAME for a person)")
    p.add_argument("--since", type=argtypes.day, default=None, metavar="YYYY-MM-DD",
                   help="only games recorded on or after that day (from local midnight)")
    p.add_argument("--source", choices=("ui", "eval", "tournament"), default=None,
                   help="only games from the web UI, eval or tournament")
    p.add_argument("--match", default=None, metavar="ID",
                   help="only this match (its id, or the first 8 or more characters the table shows)")
    p.add_argument("--blind", choices=BLIND_CHOICES, default="include",
                   help="blind-session games: include them (default), only them, or exclude them")
    p.add_argument("--conditions", type=conditions_arg, default=None, metavar="KEY=VALUE,...",
                   help="only games played under these conditions (time_limit=15,move_time=0.05; own: the arena's "
                        "own); default: every game, its conditions in a column")
    p.add_argument("--per-match", action="store_true",
                   help="one row per match (series) instead of per game: W-D-L, score and its interval, and "
                        "its counted games (of the series' planned length: 7 of 10, 3, best of 5) and those in each "
                        "seat (seats 0/1: the web UI swaps a person's seat)")
    p.add_argument("--format", choices=FORMATS, default="table", help="table (default), csv or json")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="write to FILE instead of the terminal (missing folders are made)")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    film = p.add_argument_group("watching a game (bot-vs-bot games: eval, tournament)")
    film.add_argument("--film", type=argtypes.positive_int, default=None, metavar="GAME",
                      help="play stored game GAME again (its seed, seats and conditions) and film it to --gif; "
                           "says whether the replay is the stored game (bots that play a seed alike replay it)")
    film.add_argument("--gif", type=Path, default=None, metavar="FILE.gif", help="with --film: where the film goes")
    film.add_argument("--gif-size", type=argtypes.positive_int, default=320, metavar="PX",
                      help="with --film: the picture's larger side (default: 320)")
    p.set_defaults(func=run)


def _local_time(stamp: float) -> str:
    return dt.datetime.fromtimestamp(stamp).astimezone().isoformat(timespec="seconds")


def _oriented(g: dict, player: str | None, opponent: str | None) -> dict | None:
    """The game from the asked-for side (``player`` as player, ``opponent`` as opponent), None
    when it is not one of theirs. Without either, the side stored first is the player."""
    a, b = g["a_name"], g["b_name"]
    flip = (player is not None and b == player and a != player) or (player is None and opponent is not None and a == opponent)
    if flip and g["a_kind"] == g["b_kind"] == "player":
        return None  # a round between two people: each person's own row says it, turned round it would count twice
    me, them = ("b", "a") if flip else ("a", "b")
    if player is not None and g[f"{me}_name"] != player:
        return None
    if opponent is not None and g[f"{them}_name"] != opponent:
        return None
    return {"me": me, "them": them, "outcome": _FLIP[g["outcome"]] if flip else g["outcome"],
            "seat": 1 - g["a_seat"] if flip else g["a_seat"]}


def game_rows(store, *, arena=None, player=None, opponent=None, since=None, source=None, match=None,
              blind="include", conditions=None) -> list[dict]:
    """The stored games the filters ask for, as rows of ``GAME_COLUMNS``, oldest first
    (``conditions``: only those played under them, in each game's arena's terms)."""
    from playground.conditions import parse_conditions

    games = store.games(arena=arena, source=source)
    wanted: dict[str, str] = {}  # --conditions in each arena's own terms (its own round length is its own)
    counted_ids = {g["id"] for g in store.games(arena=arena, source=source, current_versions=True)}
    blind_of = store.blind_sessions_of_games()
    out = []
    for g in games:
        if since is not None and g["created_at"] < since:
            continue
        if match is not None and g["match_id"] != match:
            continue
        if conditions is not None:
            if g["arena"] not in wanted:
                wanted[g["arena"]] = parse_conditions(conditions, g["arena"])
            if g["conditions"] != wanted[g["arena"]]:
                continue
        in_blind = blind_of.get(g["id"], "")
        if (blind == "only" and not in_blind) or (blind == "exclude" and in_blind):
            continue
        side = _oriented(g, player, opponent)
        if side is None:
            continue
        me, them = side["me"], side["them"]
        out.append({
            "game": g["id"], "time": _local_time(g["created_at"]), "arena": g["arena"], "match": g["match_id"] or "",
            "source": g["source"], "blind": in_blind, "conditions": g["conditions"],
            "player": g[f"{me}_name"], "player_kind": _KIND[g[f"{me}_kind"]], "player_version": g.get(f"{me}_version") or "",
            "opponent": g[f"{them}_name"], "opponent_kind": _KIND[g[f"{them}_kind"]],
            "opponent_version": g.get(f"{them}_version") or "",
            "player_seat": side["seat"], "outcome": side["outcome"],
            "counted": side["outcome"] != "abandoned" and g["id"] in counted_ids,
            "seed": g["seed"], "physics_steps": g["steps"], "seconds": round(g["steps"] * PHYSICS_DT, 2),
            "end_cause": g["end_cause"],
        })
    return out


def match_rows(games: list[dict], plans: dict[str, tuple[int, bool]] | None = None) -> list[dict]:
    """One row of ``MATCH_COLUMNS`` per match of ``games`` (a game stored without a match is its
    own), in the order of their first game; W-D-L from the player's side, counted games only.
    ``plans``: a web UI series' planned length by match id (``Store.match_plans``)."""
    by_match: dict[tuple, list[dict]] = {}
    for g in games:  # (a match between two people holds each one's rows: one row per side)
        by_match.setdefault((g["match"] or f"game {g['game']}", g["player"]), []).append(g)
    out = []
    for key, gs in by_match.items():
        counted = [g["outcome"] for g in gs if g["counted"]]
        seats = [g["player_seat"] for g in gs if g["counted"]]  # (the web UI swaps a person's seat: a series' balance)
        w, d, l = (counted.count(o) for o in ("win", "draw", "loss"))
        n = w + d + l
        low, high = wilson_interval(w, d, l)
        first = gs[0]
        out.append({
            "match": first["match"], "started": first["time"], "arena": first["arena"], "source": first["source"],
            "blind": first["blind"], "conditions": first["conditions"], "player": first["player"], "opponent": " / ".join(dict.fromkeys(g["opponent"] for g in gs)),
            "games": n, "wins": w, "draws": d, "losses": l,
            "abandoned": sum(g["outcome"] == "abandoned" for g in gs),
            "not_counted": sum(not g["counted"] and g["outcome"] != "abandoned" for g in gs),
            "score": round((w + 0.5 * d) / n, 4) if n else None,
            "wilson_low": round(low, 4) if n else None, "wilson_high": round(high, 4) if n else None,
            "seat0_games": seats.count(0), "seat1_games": seats.count(1),
            # the series as planned: a study's 10-game matchup reads "of 10" (None: an eval, a blind session)
            "best_of": (plans or {}).get(first["match"], (None, None))[0],
            "play_all": (plans or {}).get(first["match"], (None, None))[1],
        })
    return out


def _match_id(store, given: str | None) -> str | None:
    """The full match id of ``--match`` (a unique prefix of 8 or more characters will do)."""
    if given is None:
        return None
    ids = {g["match_id"] for g in store.games() if g["match_id"]}
    if given in ids:
        return given
    found = sorted(i for i in ids if len(given) >= 8 and i.startswith(given))
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise CliError(f"--match {given}: {len(found)} matches start so ({', '.join(f[:12] for f in found[:3])}...); "
                       "give more of the id")
    raise CliError(f"--match {given}: no match of that id in {store.path}"
                   + ("" if len(given) >= 8 else " (a shortened id needs at least its first 8 characters)")
                   + "; `playground games --per-match` lists them")


def _labels(rows: list[dict]) -> dict[str, str]:
    """Each side's label in the table: a bot by its short name (the file's, not its path), with
    its folder in front where two bots' files share a name (as the ladder shows them)."""
    from playground.opponents import display_labels

    return display_labels(n for r in rows for side in ("player", "opponent") for n in r[side].split(" / "))


def _table(rows: list[dict], per_match: bool) -> str:
    """The rows as columns; a conditions column only when some row was played under other conditions."""
    apart = any(r["conditions"] for r in rows)
    labels = _labels(rows)

    def _short(name: str, width: int = 28) -> str:
        text = " / ".join(labels[n] for n in name.split(" / "))
        return text if len(text) <= width else text[: width - 1] + "…"
    if per_match:
        head = ("match", "started", "arena", "player", "opponent", "W-D-L", "games", "seats 0/1", "score", "95% CI",
                "abandoned", "note")
        body = [(r["match"][:8], r["started"][:16].replace("T", " "), r["arena"], _short(r["player"]), _short(r["opponent"]),
                 f"{r['wins']}-{r['draws']}-{r['losses']}", _games_of(r), f"{r['seat0_games']}/{r['seat1_games']}",
                 "–" if r["score"] is None else f"{100 * r['score']:.1f}%",
                 "–" if r["score"] is None else f"{100 * r['wilson_low']:.1f}%–{100 * r['wilson_high']:.1f}%",
                 str(r["abandoned"]), "blind" if r["blind"] else "")
                for r in rows]
        return aligned(*_with_conditions(head, body, rows, apart, at=3),
                       right={6, 7, 8, 9, 10, 11} if apart else {5, 6, 7, 8, 9, 10})
    head = ("game", "time", "arena", "match", "player", "opponent", "seat", "outcome", "seed", "seconds", "end cause", "note")
    body = [(str(r["game"]), r["time"][:19].replace("T", " "), r["arena"], r["match"][:8], _short(r["player"]),
             _short(r["opponent"]), str(r["player_seat"]), r["outcome"], "" if r["seed"] is None else str(r["seed"]),
             f"{r['seconds']:.1f}", r["end_cause"],
             ("blind " if r["blind"] else "") + ("" if r["counted"] or r["outcome"] == "abandoned" else "not counted"))
            for r in rows]
    return aligned(*_with_conditions(head, body, rows, apart, at=3), right={0, 7, 9, 10} if apart else {0, 6, 8, 9})


def _games_of(row: dict) -> str:
    """A series' counted games beside its plan: "7 of 10" (every round played), "3, best of 5"."""
    n, planned = str(row["games"]), row.get("best_of")
    if planned is None:
        return n
    return f"{n} of {planned}" if row.get("play_all") else f"{n}, best of {planned}"


def _with_conditions(head: tuple, body: list[tuple], rows: list[dict], apart: bool, at: int) -> tuple[tuple, list[tuple]]:
    """``head`` and ``body`` with a conditions column at ``at`` ("own" for the arena's own), if ``apart``."""
    if not apart:
        return head, body
    return (head[:at] + ("conditions",) + head[at:],
            [cells[:at] + (r["conditions"] or "own",) + cells[at:] for cells, r in zip(body, rows)])


def _csv(rows: list[dict], columns: tuple[str, ...]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if r[k] is None else r[k]) for k in columns})
    return buf.getvalue()


def _write(out: Path, text: str) -> None:
    try:
        out.write_text(text)
    except OSError as exc:
        raise CliError(f"cannot write --out {out}: {exc.strerror or exc}") from None


def run(args: argparse.Namespace) -> int:
    if args.film is not None or args.gif is not None:
        return _film(args)
    player, opponent = stored_name(args.player), stored_name(args.opponent)
    if player is not None and player.startswith(HUMAN_PREFIX):  # a person's own rows name them bare
        player = player[len(HUMAN_PREFIX):]
    if args.out is not None:  # before the reading: a bad path fails first
        output_file(args.out, "--out", args.force)
    with open_to_read(args.db) as store:
        try:
            match = _match_id(store, args.match)
            everything = store.games()
            stored = {n for g in everything for n in (g["a_name"], g["b_name"])}
            player, opponent = as_stored(player, stored, "--player"), as_stored(opponent, stored, "--opponent")
            rows = game_rows(store, arena=args.arena, player=player, opponent=opponent, since=since_time(args.since),
                             source=args.source, match=match, blind=args.blind, conditions=args.conditions)
            plans = store.match_plans() if args.per_match else {}
        except sqlite3.DatabaseError as exc:  # damaged past its header, or a games table of another shape
            raise CliError(f"cannot read the games in {store.path}: {exc}") from None
        path = store.path
    if args.per_match:
        rows, columns = match_rows(rows, plans), MATCH_COLUMNS
    else:
        columns = GAME_COLUMNS
    if args.format == "json":
        text = json.dumps({"db": str(path), "per_match": args.per_match, "rows": rows}) + "\n"
    elif args.format == "csv":
        text = _csv(rows, columns)
    elif not everything:
        text = nothing_yet(path) + "\n"
    elif not rows:
        hints = "".join(did_you_mean(n, stored) for n in (player, opponent) if n is not None and n not in stored)
        text = f"no games in {path} match these filters{hints}\n"
    else:
        what = f"{len(rows)} match{'es' * (len(rows) != 1)}" if args.per_match else f"{len(rows)} game{'s' * (len(rows) != 1)}"
        note = ("W-D-L, games and score as the tallies count them: no abandoned round, no earlier version's game"
                if args.per_match else "outcome from the player's side; seconds of play")
        text = f"{what} from {path} ({note})\n{_table(rows, args.per_match)}\n"
    if args.out is not None:
        _write(args.out, text)
        print(f"wrote {len(rows)} row{'s' * (len(rows) != 1)} to {args.out}")
    else:
        print(text, end="")
    return 0


def _film(args: argparse.Namespace) -> int:
    from playground.game_film import film_report, film_stored_game

    if args.film is None or args.gif is None:
        raise CliError("--film GAME and --gif FILE.gif go together: the game to play again and where its film goes")
    if args.per_match or args.out is not None:
        raise CliError("--film plays one game: leave out --per-match and --out (the film goes to --gif)")
    with open_to_read(args.db) as store:
        report = film_stored_game(store, args.film, args.gif, args.gif_size)
    print(json.dumps(report) if args.format == "json" else film_report(report))
    return 0
