"""Blind sessions: face a set of opponents without knowing which one, and say "human or bot?".

A Turing-test-style / blind A/B study in the web UI. The player picks two or more entries
(bot specs from the opponent list, and optionally ``PERSON``: whoever joined this tab's
match with its join code), a number of rounds per entry, and starts. A ``BlindRun`` then
decides who plays the other side before every round (``Session.start_blind`` hands it the match);
everything the player sees names the opponent only by a neutral label ("Opponent A", "B",
...), given in the order opponents first appear, so the label says nothing about the pick.

Counterbalanced order (``schedule``)
    The rounds come in blocks; a block plays every entry once, in the order of one row of a
    **Williams design**: a Latin square whose row 0 is ``0, 1, n-1, 2, n-2, 3, ...`` and
    whose row ``i`` adds ``i`` (mod n) to it. For an even number of entries its ``n`` rows
    put every entry in every block position once and, within blocks, let every entry
    directly follow every other entry once (first-order carry-over balance; the seam between
    two blocks is not balanced); for an odd number the mirrored rows are added (``2n``
    rows) to get the same balance. With two entries the rows are AB, BA,
    i.e. the classic ABBA order. ``rounds_per_opponent`` blocks are played: rows are taken
    in a seeded shuffled order, reshuffled after each full pass over the square, and the
    seed also decides which entry plays which symbol. So every entry plays exactly
    ``rounds_per_opponent`` rounds, and when that is a multiple of the square's row count
    (n even: n, n odd: 2n) every entry also sits in every block position equally often.

Answers and the summary
    After each finished round (abandoned rounds do not count and are played again) the
    player is asked "Human or bot?". Every finished round is stored (``Store.record_blind_round``)
    with the truth, the label, the player, the round number and the ``games`` row of the
    round itself, which is recorded as usual under the true opponent, so tallies and the
    ladder stay real; ``blind_games`` (and the link from ``blind_rounds``) is what flags a
    game as blind, abandoned ones included. A run ends ``complete`` (the schedule played),
    ``stopped`` (``close``: the open question goes and no answer is taken any more) or
    ``abandoned`` (the tab went away); the store keeps which. ``summarize`` reports the share of answered bot rounds in which the bot was taken
    for a person, with its Wilson 95 % interval (``agents.evaluation.wilson``), overall and
    per opponent, and the accuracy on person rounds when there were any.
"""

from __future__ import annotations

import random
import re
import secrets
import threading
import uuid
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

from agents.evaluation import wilson
from agents.specs import make_policy
from playground.bot_versions import file_version
from playground.opponents import menu_label, short_name
from playground.stats import wilson_interval

PERSON = "person"  # schedule entry: the person who joined this tab's match with its join code
GUESSES = ("human", "bot")
MAX_ENTRIES = 26  # one letter each
MAX_ROUNDS_PER_OPPONENT = 50


class BlindError(ValueError):
    """A blind session cannot be set up or answered as asked; the message says why."""


# ---------------------------------------------------------------- the counterbalanced order


def williams_square(n: int) -> list[list[int]]:
    """Rows of a Williams design over ``0..n-1`` (``n`` rows for even n, ``2n`` for odd n)."""
    if n < 1:
        raise BlindError(f"a Williams square needs at least one symbol, got {n}")
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:  # 0, 1, n-1, 2, n-2, ...
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(s + i) % n for s in first] for i in range(n)]
    if n % 2:  # odd: the mirrored rows restore carry-over balance
        rows += [list(reversed(r)) for r in rows]
    return rows


def schedule(entries: Sequence[str], rounds_per_opponent: int, seed: int) -> list[str]:
    """The seeded counterbalanced order of rounds (see the module docstring)."""
    entries = list(entries)
    if len(entries) < 2:
        raise BlindError(f"a blind session needs at least 2 opponents, got {len(entries)}")
    if len(set(entries)) != len(entries):
        dup = sorted({e for e in entries if entries.count(e) > 1})
        raise BlindError(f"each opponent can be picked once; repeated: {', '.join(dup)}")
    if len(entries) > MAX_ENTRIES:
        raise BlindError(f"at most {MAX_ENTRIES} opponents, got {len(entries)}")
    if not 1 <= rounds_per_opponent <= MAX_ROUNDS_PER_OPPONENT:
        raise BlindError(f"rounds per opponent must be 1..{MAX_ROUNDS_PER_OPPONENT}, got {rounds_per_opponent}")
    rng = random.Random(seed)
    symbols = entries[:]
    rng.shuffle(symbols)  # which entry plays symbol 0, 1, ...
    rows = williams_square(len(entries))
    order: list[int] = []
    while len(order) < rounds_per_opponent:
        passes = list(range(len(rows)))
        rng.shuffle(passes)
        order += passes
    return [symbols[s] for r in order[:rounds_per_opponent] for s in rows[r]]


def neutral_labels(plan: Sequence[str]) -> dict[str, str]:
    """Entry -> "Opponent A", "Opponent B", ... in the order entries first appear in ``plan``."""
    out: dict[str, str] = {}
    for e in plan:
        if e not in out:
            out[e] = f"Opponent {chr(ord('A') + len(out))}"
    return out


# ---------------------------------------------------------------- a run in a session


class BlindRun:
    """One blind session of one player: the schedule, the other side per round, the answers.

    The loop-thread side (``ready``, ``seat``, ``finish_round``) is called by ``Session``
    under its lock; ``answer`` comes from a GUI thread. Bots are built up front, so a bad
    spec fails at the start, naming it, before anything is played.
    """

    def __init__(
        self,
        entries: Sequence[str],
        rounds_per_opponent: int,
        *,
        arena: str,
        player: str,
        store=None,
        seed: int | None = None,
        ask: bool = True,
        policy_factory: Callable = make_policy,
    ):
        self.seed = secrets.randbelow(2**31) if seed is None else int(seed)
        self.plan = schedule(entries, rounds_per_opponent, self.seed)
        self.labels = neutral_labels(self.plan)
        self.arena, self.player, self.store, self.ask = arena, player, store, bool(ask)
        self.rounds_per_opponent = int(rounds_per_opponent)
        self.policies = {}
        self.versions: dict[str, str | None] = {}  # each bot's file digest as loaded
        for e in entries:
            if e == PERSON:
                continue
            try:
                self.policies[e] = policy_factory(e, arena)
                self.versions[e] = file_version(self.policies[e].spec)
            except Exception as exc:
                raise BlindError(f"cannot use opponent {e!r} in {arena}: {exc}") from None
        self.id = uuid.uuid4().hex
        self._match_ids = {e: uuid.uuid4().hex for e in self.labels}  # one store match per opponent
        self.position = 0  # finished rounds
        self._pair_seeds: dict[tuple[str, int], int] = {}  # (entry, pair number) -> its seed (``round_seed``)
        self.question: int | None = None  # the round whose "human or bot?" is unanswered
        self.shown = 0  # index in ``plan`` of the round on screen: the last finished one until the next starts
        self.closed = False  # stopped or dropped: no more answers (its reveal is up)
        self.guest = None  # (pilot, name) of the person who joined, for PERSON rounds
        self._rows: list[dict] = []  # per finished round, with the truth: never shown while the run is on
        self._lock = threading.Lock()
        if store is not None:
            store.new_blind_session(
                blind_id=self.id, player=player, arena=arena, seed=self.seed,
                rounds_per_opponent=self.rounds_per_opponent, labels=self.labels, plan=self.plan,
            )

    # ------------------------------------------------------------ reading
    @property
    def rounds(self) -> int:
        return len(self.plan)

    @property
    def complete(self) -> bool:
        return self.position >= len(self.plan)

    @property
    def entry(self) -> str:
        """Who plays the current (or next) round."""
        return self.plan[min(self.position, len(self.plan) - 1)]

    @property
    def label(self) -> str:
        return self.labels[self.entry]

    @property
    def has_person(self) -> bool:
        return PERSON in self.labels

    def waiting(self) -> str | None:
        """Why the next round cannot start yet, or None."""
        if self.complete or self.closed:
            return None
        if self.ask and self.question is not None:
            return f"answer the question about round {self.question}"
        if self.entry == PERSON and self.guest is None:
            return "waiting for the other person: they open Play a friend in their tab and enter your join code"
        return None

    def ready(self) -> bool:
        return self.waiting() is None

    def names(self) -> list[str]:
        """Every way the app could name a hidden opponent (specs and their short names)."""
        out = []
        for e in self.labels:
            if e == PERSON:
                if self.guest is not None:
                    out.append(self.guest[1])
                continue
            out += [n for s in (e, self.policies[e].spec) for n in (s, short_name(s), menu_label(s))]
        return sorted({n for n in out if n}, key=len, reverse=True)

    def scrub(self, text: str) -> str:
        """``text`` with every hidden opponent's name replaced by its label (for messages).

        Whole names only (``heuristic:1`` is not touched inside ``heuristic:12`` or a path); a
        name two entries share (two checkpoints with one file name) becomes "a hidden
        opponent"; the person's name is left alone when it is the player's own (every message
        about the player would otherwise name them by the person's label)."""
        owners: dict[str, set[str]] = {}
        for e in self.labels:
            if e != PERSON:
                for n in {n for s in (e, self.policies[e].spec) for n in (s, short_name(s), menu_label(s))}:
                    owners.setdefault(n, set()).add(self.labels[e])
        if self.guest is not None and self.guest[1] and PERSON in self.labels and self.guest[1] != self.player:
            owners.setdefault(self.guest[1], set()).add(self.labels[PERSON])
        owners = {n: lbs for n, lbs in owners.items() if n}
        if not owners:
            return text
        alternatives = "|".join(re.escape(n) for n in sorted(owners, key=len, reverse=True))
        pattern = re.compile(rf"(?<![\w:/.])(?:{alternatives})(?![\w:/]|\.\w)")

        def label(m: re.Match) -> str:
            lbs = owners[m.group(0)]
            return next(iter(lbs)) if len(lbs) == 1 else "a hidden opponent"

        return pattern.sub(label, text)

    def public(self) -> dict:
        """What may be shown while the run is on: nothing that names the opponent."""
        shown = min(self.shown, self.rounds - 1)  # round over: still the round just finished
        return {
            "id": self.id, "round": shown + 1, "rounds": self.rounds,
            "label": self.labels[self.plan[shown]], "question": self.question if self.ask else None,
            "waiting": self.waiting(), "complete": self.complete,
            "results": [{k: r[k] for k in ("round", "label", "outcome", "guess")} for r in self._rows],
        }

    # ------------------------------------------------------------ the loop side
    def round_seed(self, fresh: int) -> int:
        """The current round's seed when seats swap: an opponent's two rounds in a row of its own
        (its first and second, third and fourth...) share one, as a headless pair does, so each
        start is played from both seats against it; ``fresh`` for the first of a pair. A round
        played again (the person had left) keeps its seed."""
        e = self.entry
        key = (e, self.plan[: self.position].count(e) // 2)
        return self._pair_seeds.setdefault(key, fresh)

    def person_seat(self) -> int:
        """The seat the player takes in the current round when seats swap: each opponent's rounds
        alternate seats, the opponents starting on alternate seats in the order they first play,
        so no opponent meets the player in one seat more than once more than in the other."""
        e = self.entry
        first = list(dict.fromkeys(self.plan))
        return (self.plan[: self.position].count(e) + first.index(e)) % 2

    def seat(self):
        """The other side of the current round: a bot's ``Seat``, or the guest's pilot (the player's own seat: ``person_seat``)."""
        from playground.session import Seat  # here: the session imports nothing of this module

        e = self.entry
        self.shown = self.position  # the new round is on screen from now
        if e == PERSON:
            pilot, name = self.guest
            return Seat("pilot", name, pilot=pilot), self._match_ids[e]
        p = self.policies[e]
        seat = Seat("bot", p.spec, policy=p)
        seat.version = self.versions[e]  # the file as this bot was loaded, not as it is now: the rounds say what played
        return seat, self._match_ids[e]

    def reloaded(self, old, new, version: str | None) -> None:
        """The session loaded a bot's changed file (``Session._reload_changed_file``): the
        schedule's later rounds play the new one."""
        for e, p in self.policies.items():
            if p is old:
                self.policies[e], self.versions[e] = new, version

    def finish_round(self, *, outcome: str, player: str, game_id: int | None) -> None:
        """A round of the schedule was played to its end: store it and move on."""
        e = self.entry
        number = self.position + 1
        truth_kind = "human" if e == PERSON else "bot"
        truth_name = self.guest[1] if e == PERSON else self.policies[e].spec
        if self.store is not None:
            self.store.record_blind_round(
                blind_id=self.id, round=number, player=player, label=self.labels[e],
                truth_kind=truth_kind, truth_name=truth_name, game_id=game_id, outcome=outcome,
            )
        with self._lock:
            self._rows.append({"round": number, "label": self.labels[e], "truth_kind": truth_kind,
                               "truth_name": truth_name, "outcome": outcome, "guess": None})
            self.position += 1
            self.question = number if self.ask else None
        if self.complete:
            self._end("complete")

    # ------------------------------------------------------------ the player's side
    def answer(self, round_number: int, guess: str) -> None:
        """The player's "human or bot?" for a finished round. Any thread."""
        if guess not in GUESSES:
            raise BlindError(f"the answer must be one of {', '.join(GUESSES)}; got {guess!r}")
        with self._lock:
            if self.closed:
                raise BlindError("this blind session was stopped: answers are no longer taken")
            row = next((r for r in self._rows if r["round"] == round_number), None)
            if row is None:
                raise BlindError(f"round {round_number} of this blind session has not been played")
            if row["guess"] is not None:
                raise BlindError(f"round {round_number} is already answered ({row['guess']})")
            if self.store is not None:
                self.store.answer_blind_round(self.id, round_number, guess)
            row["guess"] = guess
            if self.question == round_number:
                self.question = None

    def close(self, state: str = "stopped") -> None:
        """Stopped, dropped or its tab gone ('abandoned'): the open question goes away, no answer
        is taken any more, and the store says how it ended (a run already complete stays so)."""
        with self._lock:
            self.closed, self.question = True, None
        self._end(state)

    def _end(self, state: str) -> None:
        if self.store is None:
            return
        try:
            self.store.end_blind_session(self.id, state)
        except Exception as exc:  # the rounds are stored already; only the end mark is missing
            print(f"playground: could not mark blind session {self.id[:8]} {state}: {exc!r}")

    def link_games(self, game_ids: Sequence[int]) -> None:
        """Every ``games`` row written while this run is on (abandoned ones, each person's) is blind."""
        if self.store is not None and game_ids:
            self.store.link_blind_games(self.id, game_ids)

    def summary(self) -> BlindSummary:
        """The summary with the reveal, from the store (or from memory without one)."""
        rows = self.store.blind_rounds(self.id) if self.store is not None else self._rows
        return summarize(rows, blind_id=self.id, labels=self.labels)


# ---------------------------------------------------------------- the summary


@dataclass(frozen=True)
class Share:
    """``k`` of ``n`` with the Wilson 95 % interval."""

    k: int
    n: int
    low: float
    high: float

    @property
    def share(self) -> float:
        return self.k / self.n if self.n else 0.0

    def text(self) -> str:
        if not self.n:
            return "no answered rounds"
        return f"{self.k} of {self.n} ({100 * self.share:.0f}%, 95% CI {100 * self.low:.0f}–{100 * self.high:.0f}%)"


def share(k: int, n: int) -> Share:
    lo, hi = wilson(k, n)
    return Share(k, n, lo, hi)


@dataclass(frozen=True)
class OpponentSummary:
    label: str
    truth_kind: str  # 'bot' | 'human'
    truth_name: str
    rounds: int
    answered: int
    said_human: int
    wins: int
    draws: int
    losses: int
    bot_taken_for_person: Share | None  # bots only
    accuracy: Share  # answers that got the truth right


@dataclass(frozen=True)
class BlindSummary:
    blind_id: str
    rounds: int
    answered: int
    bot_taken_for_person: Share  # over answered bot rounds
    human_accuracy: Share | None  # over answered person rounds; None when there were none
    accuracy: Share  # over every answered round
    opponents: list[OpponentSummary] = field(default_factory=list)

    def as_dict(self) -> dict:
        d = asdict(self)
        for key in ("bot_taken_for_person", "human_accuracy", "accuracy"):
            if d[key] is not None:
                d[key]["share"] = getattr(self, key).share
        for o, src in zip(d["opponents"], self.opponents):
            for key in ("bot_taken_for_person", "accuracy"):
                if o[key] is not None:
                    o[key]["share"] = getattr(src, key).share
        return d


def summarize(rows: Sequence[dict], *, blind_id: str = "", labels: dict[str, str] | None = None) -> BlindSummary:
    """Summary of stored blind rounds (dicts with label, truth_kind, truth_name, outcome, guess).

    Unanswered rounds count as played but not in any share. ``labels`` (entry -> label)
    orders the per-opponent lines; without it they come in label order.
    """
    by_label: dict[str, list[dict]] = {}
    for r in rows:
        by_label.setdefault(r["label"], []).append(r)
    order = sorted(by_label) if labels is None else list(labels.values())
    entry_of = {lb: e for e, lb in (labels or {}).items()}
    answered = [r for r in rows if r["guess"] is not None]
    bots = [r for r in answered if r["truth_kind"] == "bot"]
    people = [r for r in answered if r["truth_kind"] == "human"]
    opps = []
    for lb in order:
        if lb not in by_label:  # scheduled but never played (stopped early): still revealed
            e = entry_of[lb]
            kind = "human" if e == PERSON else "bot"
            opps.append(OpponentSummary(lb, kind, "" if e == PERSON else e, 0, 0, 0, 0, 0, 0,
                                        share(0, 0) if kind == "bot" else None, share(0, 0)))
            continue
        rs = by_label[lb]
        ans = [r for r in rs if r["guess"] is not None]
        kind = rs[0]["truth_kind"]
        said_human = sum(r["guess"] == "human" for r in ans)
        opps.append(OpponentSummary(
            lb, kind, rs[-1]["truth_name"], len(rs), len(ans), said_human,
            sum(r["outcome"] == "win" for r in rs), sum(r["outcome"] == "draw" for r in rs),
            sum(r["outcome"] == "loss" for r in rs),
            share(said_human, len(ans)) if kind == "bot" else None,
            share(sum(_right(r) for r in ans), len(ans)),
        ))
    return BlindSummary(
        blind_id, len(rows), len(answered),
        share(sum(r["guess"] == "human" for r in bots), len(bots)),
        share(sum(r["guess"] == "human" for r in people), len(people)) if people else None,
        share(sum(_right(r) for r in answered), len(answered)),
        opps,
    )


def _right(r: dict) -> bool:
    return r["guess"] == r["truth_kind"]


def summary_markdown(s: BlindSummary, label=short_name) -> str:
    """The reveal: who each opponent was, and the shares. A session that asked nothing (the
    question was off: an A/B comparison) shows each opponent's score and interval instead."""
    plural = "s" if s.rounds != 1 else ""
    if not s.answered:
        lines = [f"**Blind session over** — {s.rounds} round{plural} (no human-or-bot answers)", "",
                 "| opponent | was | rounds | W-D-L | your score (95% CI) |", "|---|---|---|---|---|"]
        for o in s.opponents:
            lines.append(f"| {o.label} | {_was(o, label)} | {o.rounds} | {o.wins}-{o.draws}-{o.losses} | {score_text(o)} |")
        return "\n".join(lines)
    lines = [f"**Blind session over** — {s.rounds} round{plural}, {s.answered} answered", "",
             f"Bot taken for a person: **{s.bot_taken_for_person.text()}**", ""]
    if s.human_accuracy is not None:
        lines += [f"Person taken for a person: **{s.human_accuracy.text()}**", ""]
    lines += [f"Answers right: {s.accuracy.text()}", "",
              "| opponent | was | rounds | W-D-L | said human |", "|---|---|---|---|---|"]
    for o in s.opponents:
        lines.append(f"| {o.label} | {_was(o, label)} | {o.rounds} | {o.wins}-{o.draws}-{o.losses} | {o.said_human} of {o.answered} |")
    return "\n".join(lines)


def _was(o: OpponentSummary, label) -> str:
    if o.truth_kind == "human":
        return f"person ({o.truth_name})" if o.truth_name else "person"
    return label(o.truth_name)


def score_text(o: OpponentSummary) -> str:
    """The player's score against one opponent with its Wilson 95% interval ("58% (31–81%)")."""
    n = o.wins + o.draws + o.losses
    if not n:
        return "no rounds"
    low, high = wilson_interval(o.wins, o.draws, o.losses)
    return f"{100 * (o.wins + 0.5 * o.draws) / n:.0f}% ({100 * low:.0f}–{100 * high:.0f}%)"
