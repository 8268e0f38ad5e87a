"""One ladder for people and bots: openskill (Plackett-Luce) ratings from the store's games of an arena.

Every counted game of the arena (UI rounds, ``eval`` and ``tournament`` games; abandoned
rounds are skipped) rates both sides. A side is a *human* when the store's kind is
``'player'`` (a ``human:NAME`` opponent is the person NAME) and a *bot* when it is
``'policy'`` (named by its spec); a person and a bot with the same name stay apart.

Anchoring (``anchor_bots=True``, the default): bot-vs-bot games are rated first, fed round
by round across matches (game k of every match, then game k+1, as
``Tournament.openskill`` does) so no matchup is rated entirely before another. Then the
games involving people are fed oldest first; in a person-vs-bot game only the person's
rating moves and the bot keeps its rating, so a few human games cannot drift the bot scale.
Person-vs-person games move both people. A bot with no bot-vs-bot game has nothing to
anchor it, so its games against people move it too (else it would sit at the prior,
ordinal 0, below anyone who ever won a game). With ``anchor_bots=False`` every game is fed
oldest first and moves both sides.

A round between two people is stored once per person, each from their own seat; it is
rated once (the first of the pair, matched by match, seed, length and the two names; rows
without a match are each rated).

``win_probability`` is openskill's own ``PlackettLuce.predict_win`` for two one-player
teams: Φ((μa − μb) / sqrt(2β² + σa² + σb²)) with β = 25/6 (checked against openskill 6.2).
It does not model draws: the two chances sum to 1.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from playground.store import HUMAN_PREFIX

_RANKS = {"win": [0, 1], "loss": [1, 0], "draw": [0, 0]}


@dataclass(frozen=True)
class Rating:
    name: str
    kind: str  # 'human' | 'bot'
    mu: float
    sigma: float
    ordinal: float  # mu - 3 sigma, the conservative estimate the ladder sorts by
    games: int  # counted games (abandoned rounds excluded)
    anchored: bool = False  # a bot rated by bot-vs-bot games, so games against people leave it still


def _model():
    from openskill.models import PlackettLuce

    return PlackettLuce()


def _side(name: str, kind: str) -> tuple[str, str]:
    if kind == "player":
        return ("human", name[len(HUMAN_PREFIX):] if name.startswith(HUMAN_PREFIX) else name)
    return ("bot", name)


def _interleaved(games: list[dict]) -> list[dict]:
    """Game k of every match (matches in order of first appearance), then game k+1, ..."""
    groups: dict[object, list[dict]] = defaultdict(list)
    for g in games:
        key = g["match_id"] if g["match_id"] is not None else (g["a_name"], g["b_name"])
        groups[key].append(g)
    out, k, lists = [], 0, list(groups.values())
    longest = max((len(v) for v in lists), default=0)
    while k < longest:
        out.extend(v[k] for v in lists if k < len(v))
        k += 1
    return out


def _one_row_per_round(rows: list[dict]) -> list[dict]:
    """Drop the second row of each person-vs-person round (each person's seat stores one)."""
    seen, out = set(), []
    for g in rows:
        if g["a_kind"] == "player" and g["b_kind"] == "player" and g["match_id"] is not None:
            names = frozenset((_side(g["a_name"], "player")[1], _side(g["b_name"], "player")[1]))
            key = (g["match_id"], g["seed"], g["steps"], names)
            if key in seen:
                continue
            seen.add(key)
        out.append(g)
    return out


def leaderboard(store, arena: str, anchor_bots: bool = True, conditions: str = "") -> list[Rating]:
    """Ratings of every person and bot with a counted game in ``arena``, best ordinal first (a
    file bot's games from an earlier version of its file are not counted: it is another bot),
    from the games played under ``conditions`` (the arena's own by default: ``playground.conditions``)."""
    games = store.games(arena=arena, current_versions=True, conditions=conditions)
    rows = _one_row_per_round([g for g in games if g["outcome"] in _RANKS])
    if not rows:
        return []
    model = _model()
    ratings: dict[tuple[str, str], object] = {}
    games: dict[tuple[str, str], int] = defaultdict(int)

    def get(side):
        if side not in ratings:
            ratings[side] = model.rating(name=side[1])
        return ratings[side]

    def play(g: dict, keep_bots: bool) -> None:
        a, b = _side(g["a_name"], g["a_kind"]), _side(g["b_name"], g["b_kind"])
        if a == b:
            return
        ra, rb = get(a), get(b)
        [[na], [nb]] = model.rate([[ra], [rb]], ranks=_RANKS[g["outcome"]])
        mixed = keep_bots and (a[0] != b[0])
        if not (mixed and a in anchored):
            ratings[a] = na
        if not (mixed and b in anchored):
            ratings[b] = nb
        games[a] += 1
        games[b] += 1

    anchored: set[tuple[str, str]] = set()  # bots rated by bot-vs-bot games, kept still in games with people
    if anchor_bots:
        bots = [g for g in rows if g["a_kind"] == "policy" and g["b_kind"] == "policy"]
        people = [g for g in rows if not (g["a_kind"] == "policy" and g["b_kind"] == "policy")]
        # (a bot against itself rates nobody, so it anchors nobody either)
        anchored = {_side(g[k + "_name"], "policy") for g in bots for k in ("a", "b") if g["a_name"] != g["b_name"]}
        for g in _interleaved(bots):
            play(g, keep_bots=False)
        for g in people:
            play(g, keep_bots=True)
    else:
        for g in rows:
            play(g, keep_bots=False)

    out = [
        Rating(name, kind, float(r.mu), float(r.sigma), float(r.ordinal()), games[(kind, name)], (kind, name) in anchored)
        for (kind, name), r in ratings.items()
    ]
    out.sort(key=lambda r: (-r.ordinal, -r.games, r.kind, r.name))
    return out


def find(ratings: list[Rating], name: str, kind: str) -> Rating | None:
    """The rating of ``name`` of ``kind`` ('human'|'bot'), or None when they have no games."""
    return next((r for r in ratings if r.name == name and r.kind == kind), None)


def win_probability(a: Rating, b: Rating) -> float:
    """Chance that ``a`` beats ``b`` in the next game: openskill's ``PlackettLuce.predict_win``."""
    model = _model()
    ra = model.rating(mu=a.mu, sigma=a.sigma)
    rb = model.rating(mu=b.mu, sigma=b.sigma)
    return float(model.predict_win([[ra], [rb]])[0])


def default_rating(name: str, kind: str) -> Rating:
    """A newcomer's rating (openskill's prior), for a chance before any game is played."""
    r = _model().rating(name=name)
    return Rating(name, kind, float(r.mu), float(r.sigma), float(r.ordinal()), 0)


def ladder_markdown(
    ratings: list[Rating],
    arena: str,
    player: str,
    opponent: str,
    opponent_kind: str,
    *,
    top: int = 10,
    label=lambda name: name,
    conditions: str = "",
) -> str:
    """The UI's Leaderboard panel: the top ``top`` ratings and ``player``'s chance against ``opponent``
    (``conditions``: the server's, when its rounds are not the arena's own: rated apart).

    ``opponent_kind`` is 'bot' or 'human'; someone without games gets the newcomer prior
    (and the line says so). ``label`` shortens bot specs (checkpoint paths) for display.
    """
    me = find(ratings, player, "human")
    them = find(ratings, opponent, opponent_kind)
    chance = win_probability(me or default_rating(player, "human"), them or default_rating(opponent, opponent_kind))
    unrated = [n for n, r in ((player, me), (label(opponent), them)) if r is None]
    note = f" _(no games yet for {', '.join(unrated)}: newcomer rating)_" if unrated else ""
    # from the two ratings, which every game of both moves: it can differ from the head-to-head tally
    basis = "" if unrated else " _(from both ratings, over all your games and theirs, not only this matchup)_"
    return "\n".join([f"Your chance to win the next game vs **{label(opponent)}**: **{100 * chance:.0f}%**{note}{basis}", "",
                      ladder_table_markdown(ratings, arena, player=player, top=top, label=label, conditions=conditions)])


def ladder_table_markdown(
    ratings: list[Rating], arena: str, *, player: str | None = None, top: int | None = None, label=lambda name: name,
    conditions: str = "",
) -> str:
    """The ladder as a markdown table (the top ``top``, or all), ``player`` marked "(you)";
    a line saying so when nobody is rated yet. ``label`` shortens bot specs for display."""
    from playground.conditions import describe

    apart = f", games under {describe(conditions)} only" if conditions else ""
    if not ratings:
        return f"_no rated games yet in {arena}{apart}_"
    shown = ratings if top is None else ratings[:top]
    lines = [f"Ladder of {arena} (openskill ordinal = μ − 3σ{apart})", "",
             "| # | name | kind | ordinal | games | μ ± σ |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(shown, 1):
        you = " (you)" if r.kind == "human" and r.name == player else ""
        lines.append(f"| {i} | {label(r.name) if r.kind == 'bot' else r.name}{you} | {r.kind} | {r.ordinal:.1f} | {r.games} "
                     f"| {r.mu:.1f} ± {r.sigma:.1f} |")
    if len(ratings) > len(shown):
        lines.append(f"\n_{len(ratings) - len(shown)} more not shown_")
    # (the order surprises without this: one lucky win over a strong bot can rank above many games)
    lines.append("\n_μ − 3σ is a cautious rating: σ narrows as games add up, so a name with few games can still "
                 "move far, up or down._")
    loose = unanchored_bots(ratings)
    if loose:
        lines.append(f"\n_{anchoring_note(loose, arena, label, conditions)}_")
    return "\n".join(lines)


def unanchored_bots(ratings: list[Rating]) -> list[str]:
    """The bots on the ladder that no bot-vs-bot game anchors: their games against people move them."""
    return [r.name for r in ratings if r.kind == "bot" and not r.anchored]


def anchoring_note(bots: list[str], arena: str, label=lambda name: name, conditions: str = "") -> str:
    """Why the bots named are not a fixed scale, and the command that would make them one (under
    the ladder's ``conditions``: games under others would anchor another ladder)."""
    from playground.conditions import settings

    flags = "".join(f" --{k.replace('_', '-')} {v:g}" for k, v in sorted(settings(conditions).items()))
    if len(bots) == 1:
        partner = "heuristic:1" if bots[0] == "random" else "random"  # (a bot against itself anchors nothing)
        return (f"{label(bots[0])} has no games against other bots here, so its games against people move its "
                f"rating too; `playground eval {arena} {bots[0]} {partner}{flags}` anchors it")
    return (f"{len(bots)} bots ({', '.join(label(b) for b in bots[:4])}{', …' if len(bots) > 4 else ''}) have no "
            f"games against other bots here, so their games against people move their ratings too; "
            f"`playground tournament {arena} {' '.join(bots)}{flags}` anchors them")
