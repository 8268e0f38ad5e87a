"""``playground blind report``: the stored answers of blind sessions, with the reveal and Wilson shares."""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sqlite3
from collections import Counter
from pathlib import Path

from playground.blind import score_text, summarize
from playground.conditions import describe
from playground.errors import CliError
from playground.opponents import short_name


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "blind",
        help="blind sessions (played in the web UI): stored human-or-bot answers and their summary",
        description=(
            "Blind sessions are played in the web UI (the Blind session folder): opponents are hidden, "
            "come in a counterbalanced order, and after each round the player says whether it was a "
            "human or a bot. This command reads the answers back from the store."
        ),
    )
    p.set_defaults(func=lambda args: p.print_help() or 0)
    actions = p.add_subparsers(dest="blind_command", metavar="ACTION", title="actions")
    r = actions.add_parser(
        "report",
        help="per session: who each opponent was, how often a bot was taken for a person (Wilson 95%%)",
        description=(
            "One block per blind session (oldest first): the reveal, the share of answered bot rounds "
            "in which the bot was taken for a person with its Wilson 95% interval, the accuracy on "
            "person rounds, then the same over all the sessions shown, per true opponent, pooled per arena and game conditions."
        ),
    )
    r.add_argument("--db", type=Path, default=None, help="the store (default: the user data folder's)")
    r.add_argument("--session", default=None, help="only the session whose id starts with this; lists its rounds")
    r.add_argument("--player", default=None, help="only this player's sessions")
    r.add_argument("--complete", action="store_true",
                   help="only sessions that ran to their end (not stopped early or abandoned by a closed page)")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    r.set_defaults(func=run_report)


def _open(db: Path | None):
    """The store, read-only (a report changes nothing in it); StoreError becomes a one-line CLI error."""
    from playground.store import Store, StoreError, default_db_path

    from playground.commands.eval import db_path

    path = db_path(db) if db is not None else default_db_path(make_folder=False)  # (a report makes no folder)
    if not Path(path).is_file():  # a report never creates an empty store
        raise CliError(f"no store at {path}; pass the --db the UI used (playground serve --db)")
    try:
        return Store.open_read_only(path, tables=("blind_sessions", "blind_rounds"))
    except StoreError as exc:
        raise CliError(str(exc)) from None


def run_report(args: argparse.Namespace) -> int:
    with _open(args.db) as store:
        try:
            sessions = store.blind_sessions(player=args.player)
            rows = {s["id"]: store.blind_rounds(s["id"]) for s in sessions}
            played_under = {g["id"]: g["conditions"] for g in store.games()}  # (a short-round server's, say)
        except sqlite3.DatabaseError as exc:  # damaged past its header, or tables of another shape
            raise CliError(f"cannot read the blind sessions in {store.path}: {exc}") from None
        if args.session:
            sessions = [s for s in sessions if s["id"].startswith(args.session)]
            if not sessions:
                raise CliError(f"no blind session id starts with {args.session!r}; `playground blind report` lists them")
            if len(sessions) > 1:
                raise CliError(f"{args.session!r} matches {len(sessions)} sessions; give more of the id")
            rows = {s["id"]: rows[s["id"]] for s in sessions}
        stored = len(sessions)
        if args.complete:
            sessions = [s for s in sessions if s.get("state") == "complete"]
            rows = {s["id"]: rows[s["id"]] for s in sessions}
    out = []
    for s in sessions:
        labels = {entry: label for label, entry in sorted(s["reveal"].items())}
        s["conditions"] = next((played_under.get(r["game_id"], "") for r in rows[s["id"]] if r["game_id"] is not None), "")
        out.append({"session": s, "summary": summarize(rows[s["id"]], blind_id=s["id"], labels=labels), "rounds": rows[s["id"]]})
    pools = _pools(sessions, rows)
    if args.json:
        # "overall" is the one pool (zeros when no session is shown), null when the sessions make several
        if len(pools) > 1:
            one = None
        else:
            one = next(iter(pools.values()))[1] if pools else summarize([])
        print(json.dumps({
            "sessions": [{**o["session"], "summary": o["summary"].as_dict(), "rounds": o["rounds"]} for o in out],
            # sessions pooled only within one arena and one set of conditions
            "pools": [{"arena": arena, "conditions": cond, "sessions": [s["id"] for s in group],
                       "summary": summ.as_dict()} for (arena, cond), (group, summ) in pools.items()],
            "overall": None if one is None else one.as_dict(),
        }))
        return 0
    if not sessions:
        if args.complete and stored:  # sessions are stored, none ran to its end
            print(f"none of the {stored} blind session{'s' * (stored != 1)} shown without --complete ran to its end")
            return 0
        print("no blind sessions stored" + (f" for {args.player}" if args.player else "") + "; start one in the web UI (Blind session folder)")
        return 0
    for o in out:
        s, summ = o["session"], o["summary"]
        when = dt.datetime.fromtimestamp(s["created_at"]).strftime("%Y-%m-%d %H:%M")
        print(f"blind session {s['id'][:8]}  {when}  {s['player']} in {s['arena']}, "
              f"{summ.rounds}/{len(s['schedule'])} rounds played, {summ.answered} answered, "
              f"{s.get('state') or 'not ended'} (seed {s['seed']}"
              + (f"; {describe(s['conditions'])}" if s["conditions"] else "") + ")")
        _print_shares(summ)
        for op in summ.opponents:
            was = f"person {op.truth_name}".strip() if op.truth_kind == "human" else short_name(op.truth_name)
            said = f"  said human {op.said_human} of {op.answered}" if summ.answered else ""
            print(f"    {op.label:<11} was {was:<24} rounds {op.rounds:3d}  W-D-L {op.wins}-{op.draws}-{op.losses}"
                  f"  score {score_text(op)}{said}")
        if args.session:
            for r in o["rounds"]:
                print(f"    round {r['round']:3d}  {r['label']:<11} {r['truth_kind']:<5} {short_name(r['truth_name']):<24}"
                      f" {r['outcome']:<5} guess {r['guess'] or '-'}")
        print()
    for (arena, cond), (group, overall) in pools.items():
        if len(group) < 2:
            continue
        states = Counter(s.get("state") or "not ended" for s in group)
        kinds = ", ".join(f"{n} {state}" for state, n in sorted(states.items()))
        where = f" in {arena}" + (f", {describe(cond)}" if cond else "") if len(pools) > 1 else ""
        print(f"all {len(group)} sessions{where} ({kinds}): {overall.rounds} rounds, {overall.answered} answered"
              + ("" if set(states) == {"complete"} else "; --complete pools only the sessions that ran to their end"))
        _print_shares(overall)
        for op in overall.opponents:
            said = (op.bot_taken_for_person.text() if op.bot_taken_for_person is not None  # k of n, %, interval
                    else f"{op.said_human} of {op.answered}")
            print(f"    {short_name(op.truth_name) if op.truth_kind == 'bot' else 'person ' + op.truth_name:<24}"
                  f" rounds {op.rounds:3d}  said human {said}")
    if len(pools) > 1:
        print("sessions are pooled per arena and conditions: the same bot name plays another game elsewhere")
    return 0


def _pools(sessions: list[dict], rows: dict[str, list[dict]]) -> dict:
    """(arena, conditions) -> (its sessions, their rounds summarized per true opponent): a bot
    under 5-second rounds, or in another arena, is not the opponent it is under the arena's own."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for s in sessions:
        groups.setdefault((s["arena"], s["conditions"]), []).append(s)
    return {key: (group, summarize([{**r, "label": f"{r['truth_kind']}:{r['truth_name']}"}  # labels differ by session
                                    for s in group for r in rows[s["id"]]]))
            for key, group in groups.items()}


def _print_shares(s) -> None:
    if not s.answered:  # the question was off (an A/B comparison): no shares to give
        print("  no human-or-bot answers; scores are the player's, with their Wilson 95% intervals")
        return
    print(f"  bot taken for a person: {s.bot_taken_for_person.text()}")
    if s.human_accuracy is not None:
        print(f"  person taken for a person: {s.human_accuracy.text()}")
    print(f"  answers right: {s.accuracy.text()}")
