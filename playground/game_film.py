"""``playground games --film ID --gif FILE``: a stored bot-vs-bot game played again and filmed.

The store keeps each game's outcome, not its moves, so the game is played again: on its seed,
with the seats and the conditions it was played under. Bots that play a seed alike (every
built-in bot and checkpoint, and a ``py:`` bot that draws no random numbers of its own) play the
same game again; the replay is checked against what is stored and says when it is another game
(a bot's file changed since, or a bot that does not play a seed alike).
"""

from __future__ import annotations

from pathlib import Path

from playground.errors import CliError

_CAUSE_WORDS = {"timeout": "on time"}


def film_stored_game(store, game_id: int, gif: Path, size: int) -> dict:
    """Play stored game ``game_id`` again, film it to ``gif``; return what was stored and replayed."""
    from agents.play import play_game
    from agents.specs import make_policy
    from playground.bot_versions import file_version
    from playground.commands.match import filmstrip_for
    from playground.conditions import settings
    from playground.store import earlier_version

    g = next((g for g in store.games() if g["id"] == game_id), None)
    if g is None:
        raise CliError(f"--film {game_id}: no game of that id in {store.path}; `playground games` lists them")
    if g["a_kind"] != "policy" or g["b_kind"] != "policy":
        raise CliError(f"--film {game_id}: a round a person played cannot be played again (a person does not play "
                       "a seed alike); a recorded round replays from its recording: "
                       "`playground demos replay DATASET --episode N --gif FILE`")
    if g["seed"] is None:
        raise CliError(f"--film {game_id}: the store has no seed for this game, so it cannot be played again")
    film = filmstrip_for(gif, size)
    a, b = make_policy(g["a_name"], g["arena"]), make_policy(g["b_name"], g["arena"])
    changed = [g[f"{side}_name"] for side in ("a", "b")
               if earlier_version(g.get(f"{side}_version"), file_version(g[f"{side}_name"]))]
    p0, p1 = (a, b) if g["a_seat"] == 0 else (b, a)
    winner, cause, steps, _, _ = play_game(g["arena"], p0, p1, g["seed"], forfeit=True, observer=film,
                                           **settings(g["conditions"]))
    film.save(gif)
    outcome = "draw" if winner is None else ("win" if winner == g["a_seat"] else "loss")
    return {"game": game_id, "arena": g["arena"], "a": g["a_name"], "b": g["b_name"], "a_seat": g["a_seat"],
            "seed": g["seed"], "conditions": g["conditions"], "gif": str(gif), "pictures": len(film.frames),
            "stored": {"outcome": g["outcome"], "end_cause": g["end_cause"], "physics_steps": g["steps"]},
            "replayed": {"outcome": outcome, "end_cause": cause, "physics_steps": steps},
            "same": (outcome, cause, steps) == (g["outcome"], g["end_cause"], g["steps"]), "changed_files": changed}


def film_report(r: dict) -> str:
    """What ``film_stored_game`` did, in words: the game, the pictures, and whether it is the stored one."""
    from envs.arena import PHYSICS_DT
    from playground.conditions import describe
    from playground.opponents import display_labels

    def told(x: dict) -> str:
        cause = _CAUSE_WORDS.get(x["end_cause"], f"by {x['end_cause']}" if x["end_cause"] else "")
        return f"{label[r['a']]}'s {x['outcome']} {cause} after {x['physics_steps'] * PHYSICS_DT:.1f} s".replace("  ", " ")

    label = display_labels([r["a"], r["b"]])  # (alice/bot.py vs bob/bot.py, not bot.py vs bot.py)
    under = f", {describe(r['conditions'])}" if r["conditions"] else ""
    lines = [f"game {r['game']} ({r['arena']}: {label[r['a']]} in seat {r['a_seat']} vs {label[r['b']]}, "
             f"seed {r['seed']}{under}): {r['pictures']} pictures written to {r['gif']}",
             f"  stored: {told(r['stored'])}"]
    if r["same"]:  # (the store keeps how a game ended, not its moves: this is as far as it can be checked)
        lines.append("  replayed: it ends as the stored game did (outcome, how and when alike)")
    else:
        why = (f"{', '.join(label[n] for n in r['changed_files'])} changed since it was played, and this is the file "
               "as it is now" if r["changed_files"] else
               "a bot here does not play a seed alike (a py: bot drawing random numbers of its own, say)")
        lines.append(f"  replayed: {told(r['replayed'])}: another game than the stored one, as {why}")
    return "\n".join(lines)
