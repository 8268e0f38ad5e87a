"""The words a player reads: the HUD (one session snapshot, seen from one seat, as a few
lines of markdown) and the Tallies table. Only symbols that plain text fonts carry (no colour
emoji: a browser without an emoji font shows those as empty boxes).

Kept apart from the viser wiring (``playground.app``) so they can be tested on a real
``Session.snapshot()`` and real store tallies without a browser.
"""

from __future__ import annotations

import math

from envs.arena import PHYSICS_DT
from envs.drawing import SEAT_COLOR_NAMES
from playground.opponents import clipped, short_name

GO_SECONDS = 1.0  # the HUD says GO! this long into a round
GOAL_SECONDS = 2.0  # and GOAL this long after one (of game time)


# how a round ended (the arenas' end causes), in words for the round's toast
CAUSE_TEXT = {
    "kill": "knocked out: no health left",
    "double_kill": "both knocked out at once",
    "ring_out": "off the ring",
    "ring_out:pushed": "pushed off the ring",
    "ring_out:fell": "off the ring, nobody pushed",  # (no touch in the last 2 s: it drove off by itself)
    "double_ring_out": "both off the ring at once",
    "goals": "time up, more goals wins",
    "stalemate": "time up, both still on the ring",
    "timeout": "time up",
    "sudden_death": "level at full time, then the next goal won",
    "overtime_draw": "level at full time, no goal in overtime",
    "double_forfeit": "both bots failed on one decision: a draw",
}


def cause_text(cause: str, end_causes: dict[str, str] | None = None, detail: str = "") -> str:
    """How a round ended, in words: ours above (for ``CAUSE:DETAIL`` first, the detail of the event
    that ended it: a sumo ring-out "pushed" or "fell"), else the arena's own ``end_causes`` entry (an
    arena added since), else the cause's name."""
    return (CAUSE_TEXT.get(f"{cause}:{detail}") or CAUSE_TEXT.get(cause) or (end_causes or {}).get(cause)
            or cause.replace("_", " "))


def status_text(st: dict[str, float]) -> str:
    """One seat's arena numbers (health, ammo, goals, boost, edge distance), readable."""
    parts = []
    if "health" in st:
        mx = st.get("max_health", st["health"])
        parts.append(f"❤ {st['health']:g}/{mx:g}")
    if "ammo" in st:
        parts.append(f"ammo {st['ammo']:g}" + (f" (+{st['reserve']:g})" if "reserve" in st else ""))
        if st.get("reloading"):
            parts.append("reloading")
    if "goals" in st:
        parts.append(f"goals {st['goals']:g}")
    if "boost" in st:
        parts.append(f"boost {st['boost']:.0%}")
    if "edge_distance" in st:
        d = st["edge_distance"]
        parts.append(f"edge {d:.1f} m" if d >= 0.0 else "out")  # not "-0.0 m" for a ball just over
    return " · ".join(parts) or "–"


def mm_ss(seconds: float) -> str:
    """m:ss.s, rounded to the tenth before it is split: 59.96 s reads 1:00.0, not 0:60.0."""
    tenths = round(max(0.0, seconds) * 10)
    return f"{tenths // 600}:{tenths % 600 / 10:04.1f}"


def reload_hint(st: dict[str, float]) -> str:
    """For the person's own line: an empty magazine with rounds in reserve does not reload by itself."""
    if st.get("ammo", 1) == 0 and st.get("reserve", 0) > 0 and not st.get("reloading"):
        from playground.pilot import KEY_BINDINGS

        keys = [b.label for bindings in KEY_BINDINGS.values() for b in bindings if b.control == "reload"]
        return f" · **empty: press {keys[0]} to reload**" if keys else ""
    return ""


def _labels(snap: dict, label=short_name) -> list[str]:
    """The seats' names as the HUD shows them; one bot against itself gets its seat numbers."""
    names = [clipped(label(s["name"])) for s in snap["seats"]]
    if snap["spectating"] and names[0] == names[1]:
        names = [f"{n} (seat {i})" for i, n in enumerate(names)]
    return names


def _round_result(w: int | None, me: int, names: list[str], spectating: bool) -> str:
    if w is None:
        return "Round draw"
    if spectating:  # two bots play: name the winner, nobody here won or lost
        return f"Round to **{names[w]}**"
    return "**Round won**" if w == me else "Round lost"


def _banner(snap: dict, me: int, names: list[str], spectating: bool, guest: bool) -> str:
    phase = snap["phase"]
    if snap["waiting"] and snap.get("idle_paused"):
        return "**Paused: nobody played that round**, so it does not count — press a key to play it again"
    if snap["waiting"]:
        return "**Press a key to start** (or move a stick, or touch a button): the first round waits for you"
    if snap["paused"] and snap.get("paused_by") == "sheet":  # (a phone's open panel: folding it plays on)
        return "❚❚ **PAUSED** while the panel is open — fold it to play on"
    if snap["paused"]:
        return "❚❚ **PAUSED** — press Resume"
    if phase == "countdown":
        count = f"## {math.ceil(snap['countdown'])}…"
        # (seats swap each round; not for a blind session's joined person while a hidden bot plays their seat)
        if snap.get("sides") == "swap" and not spectating and not snap.get("branched") and not snap.get("hidden_bot_seat"):
            count += f" you are **{SEAT_COLOR_NAMES[0]}** (seat {me})"  # (a tab paints its person green)
        return count
    if snap.get("hidden_bot_seat") and phase in ("countdown", "playing", "round_over"):
        # a blind session's person, in a round a hidden bot plays for them: nothing of it is theirs
        return "A hidden bot plays your seat this round (you watch)" if phase != "round_over" else "Round over"
    if phase == "playing":
        goal = snap.get("goal")
        if goal is not None and 0 <= goal["ago"] < GOAL_SECONDS:  # play is back at kick-off already
            if spectating:
                return f"## GOAL for {names[goal['seat']]}"
            return "## GOAL! You scored" if goal["seat"] == me else "## Goal against you"
        return "**GO!**" if snap["step"] * PHYSICS_DT < GO_SECONDS else "▶ in play"
    if phase == "round_over":
        if snap.get("round_abandoned"):  # not played out: the person left
            return "Round abandoned (not counted)"
        blind = snap.get("blind") or {}
        if blind.get("waiting") and not blind.get("results"):  # nothing played yet: not "Round draw"
            return "Blind session: waiting to start"
        return _round_result(snap["winner"], me, names, spectating)
    if snap.get("branched"):  # one round played on from a replay: no match was won or lost
        return _round_result(snap["winner"], me, names, spectating) + " — press Rematch (or any key) for a new match"
    if snap.get("blind_over") and guest:  # the person who joined: the reveal is the host's
        return "**Blind session over** — thank you for playing; your host's reveal names who played"
    if snap.get("blind_over") and snap.get("blind_question"):  # the reveal waits for the last answer
        return "**All rounds played** — answer the last question, then the reveal names who played"
    if snap.get("blind_over"):  # the hidden opponents are gone; the reveal names them
        after = ("who is still in this match" if snap["seats"][1 - me]["kind"] == "pilot"  # the person stayed
                 else "your opponent from before the session")
        return f"**Blind session over** — the reveal names who played; press Rematch to play {names[1 - me]}, {after}"
    w = snap["match_winner"]
    if w is None:
        banner = "**Match drawn**"
    elif spectating:
        banner = f"★ Match to **{names[w]}**"
    else:
        banner = "★ **Match won!**" if w == me else "**Match lost**"
    if spectating or not snap.get("rematch_on_key", True):
        return banner + " — press Rematch" + ("" if spectating else " to play again")
    return banner + " — press Rematch, or any key or button, to play again"


def hud_markdown(snap: dict, me: int, takeover: bool = False, extra: list[str] = (), label=short_name,
                 guest: bool = False) -> str:
    """The HUD for the player in seat ``me``; ``takeover``: they hold T while a bot drives
    their seat; ``extra``: lines another panel adds (the blind session's); ``label`` names a
    bot (the tab passes its Opponent list's label, so one bot has one name on the page);
    ``guest``: they joined another tab's match."""
    other = 1 - me
    full = [s["name"] for s in snap["seats"]]
    names = _labels(snap, label)
    wins = snap["round_wins"]
    spectating = bool(snap["spectating"])  # a bot drives my seat, so "you" would be wrong
    mine, theirs = (names[me], names[other]) if spectating else ("you", "them")
    clock = snap["time_left"]
    head = _banner(snap, me, names, spectating, guest)
    if snap["recording"] and not snap.get("branched"):  # a branched round is not recorded
        # (between rounds the next one records: "from the next round" would read as "that one was not")
        between = snap["phase"] in ("round_over", "match_over") and not snap["spectating"]
        head += " · ● REC" if snap["rec_this_round"] or between else " · ● REC on: records from the next round"
    if snap["assist"]:
        head += " · TAKEOVER (you drive)" if takeover else f" · bot {clipped(label(snap['assist']))} drives (hold T)"
    if snap.get("bot_drove") and not snap.get("branched"):
        head += " · not tallied (a bot drove)"
    if snap.get("branched"):
        head += " · ⑂ from replay (not tallied)"
    me_line = (f"**{clipped(label(full[me]))}** (seat {me}): {status_text(snap['status'][me])}" if spectating
               else f"**You** ({clipped(full[me])}, {SEAT_COLOR_NAMES[0]}): {status_text(snap['status'][me])}"
               + reload_hint(snap["status"][me]))
    overtime = snap.get("overtime_left")  # soccer's sudden death: the clock has run out, the cap has not
    if overtime is not None and snap["phase"] in ("round_over", "match_over"):  # decided: the banner says how
        clock_text = "after overtime"
    elif overtime is not None:
        clock_text = f"**OVERTIME**, next goal wins · {mm_ss(overtime)} left"
    else:
        clock_text = f"clock\u00a0{mm_ss(clock)}"  # (a no-break space: the time wrapped alone onto its own line)
    if spectating:  # (the speed on the round's line: beside seat 0's numbers it read as one of them)
        clock_text += f" · {snap['speed']}×\u00a0speed"
    if snap.get("blind_over"):  # the score is the hidden opponents', whoever plays the other side now
        # (the person who joined played only some of the rounds, beside a hidden bot: no score of theirs)
        score = (f" · rounds won: {mine} {wins[me]}, the hidden opponents {wins[other]}"
                 if wins is not None and not guest else "")
        round_line = f"Blind session: {snap['round']} of {snap['best_of']} rounds played{score}"
        other_line = f"**the last round's opponent**: {status_text(snap['status'][other])}"
    else:
        round_line = (f"One round from a replay · {clock_text}" if snap.get("branched") else
                      f"Round **{snap['round']}** of {snap['best_of']} · "
                      + (f"rounds won: {mine} {wins[me]}, {theirs} {wins[other]} · " if wins is not None else "") + clock_text)
        other_line = f"**{names[other]}**: {status_text(snap['status'][other])}"
    # each arena's score is already in its status (health, goals, edge distance)
    lines = [head, round_line, me_line, other_line]
    if snap["pending_opponent"]:
        lines.append(f"_next round: {clipped(label(snap['pending_opponent']))}, in a new match_")
    lines += list(extra)
    return "  \n".join(lines)


NB_HYPHEN = "\u2011"  # a hyphen the narrow side panel will not break a W-D-L line at
NBSP = "\u00a0"  # a space the narrow side panel will not break a header at


def tallies_markdown(player: str, arena: str, rows: list, label=short_name, conditions: str = "") -> str:
    """The Tallies table: ``rows`` are ``Store.tallies(player, arena)``'s per-opponent tallies;
    ``label`` names an opponent (``opponents.display_labels`` tells same-named files apart);
    ``conditions``: the server's, when its rounds are not the arena's own (counted apart)."""
    from playground.conditions import describe

    apart = f" (tallied apart: {describe(conditions)})" if conditions else ""
    rows = [t for t in rows if t.played_here]
    if not rows:
        return f"_no rounds yet for **{player}** in {arena}{apart}_"
    # five columns, not seven: the side panel is narrow, and W / D / L one per column wrapped
    wdl = NB_HYPHEN.join("WDL")
    md = [f"**{player}** in {arena}{apart}", "", f"| opponent | {wdl} | score | 95%{NBSP}CI | last{NBSP}10 |", "|---|---|---|---|---|"]
    abandoned, earlier = [], []
    for t in rows:
        badge = " ⚠ few games" if t.few_games and t.games else ""  # (none counted: the dashes say it)
        if t.abandoned:
            abandoned.append(f"{label(t.opponent)} {t.abandoned}")
        if t.earlier_versions:
            earlier.append(f"{label(t.opponent)} {t.earlier_versions}")
        # only abandoned rounds: no counted game, so no score to show (not "0%")
        score = f"{100 * t.score:.0f}%" if t.games else "–"
        interval = f"{100 * t.wilson_low:.0f}{NB_HYPHEN}{100 * t.wilson_high:.0f}%" if t.games else "–"  # never split
        counts = NB_HYPHEN.join(str(n) for n in (t.wins, t.draws, t.losses))
        # (ten letters in one word overflowed the narrow panel: a space after the fifth lets it wrap there)
        last = t.last10 if len(t.last10) <= 5 else f"{t.last10[:-5]} {t.last10[-5:]}"
        md.append(f"| {clipped(label(t.opponent))}{badge} | {counts} | {score} | {interval} | {last or '–'} |")
    md += ["", "_last 10: oldest first, the newest on the right_"]
    if abandoned:  # left mid-round: not in the counts, but not hidden either
        md += ["", f"_abandoned rounds (not counted): {', '.join(abandoned)}_"]
    if earlier:  # the bot's file was retrained or edited since: those rounds rate another bot
        md += ["", f"_rounds against an earlier version of the file (not counted): {', '.join(earlier)}_"]
    return "\n".join(md)

