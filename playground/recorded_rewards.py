"""A reward set scored on recorded rounds: what each round would have paid, term by term.

Before training a Q-network on recordings (seed 002_ section 4 does, with hand-shaped rewards)
a researcher wants to see what the reward makes of the play it will learn from: which terms
dominate, whether wins pay more than losses, whether a dense term outweighs the outcome. Each
round is re-simulated from its replay log (``playground.recorded_transitions.replay_decisions``,
the walk the DQN transitions come from) and the set is scored at every decision, dense terms
at full weight, every decision counted (the pilot's, a bot's, off-table ones alike: all of them
happened and paid).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from agents.rewards import score, weighted_terms
from playground.demos import load_demonstrations
from playground.recorded_transitions import REPLAY_FAILURES, Skipped, replay_decisions, replay_failure
from playground.replay import open_round


@dataclasses.dataclass
class RoundReward:
    episode: int
    decisions: int
    result: str  # won / lost / draw from the recorded seat's side; unfinished for a round cut short
    terms: dict[str, float]  # each term's sum over the round (zero-sum terms included, as 0)

    @property
    def total(self) -> float:
        return sum(self.terms.values())

    def as_dict(self) -> dict:
        return {"episode": self.episode, "decisions": self.decisions, "result": self.result, "return": self.total,
                "terms": dict(self.terms)}


@dataclasses.dataclass
class DatasetReward:
    dataset_id: str
    arena: str
    weights: dict[str, float]
    rounds: list[RoundReward]
    skipped: dict[int, str]  # episode -> why it could not be scored

    def mean_terms(self) -> dict[str, float]:
        n = max(1, len(self.rounds))
        return {t: sum(r.terms[t] for r in self.rounds) / n for t in self.weights if self.weights[t] != 0.0}

    def as_dict(self) -> dict:
        return {"dataset_id": self.dataset_id, "arena": self.arena, "weights": self.weights,
                "rounds": [r.as_dict() for r in self.rounds], "mean_terms": self.mean_terms(),
                "skipped": {str(k): v for k, v in self.skipped.items()}}


def score_dataset(dataset: str | Path, arena: str, weights: dict[str, float], root: Path | str | None = None,
                  episodes: list[int] | None = None) -> DatasetReward:
    """Score ``weights`` (a parsed reward set of ``arena``) on the rounds ``episodes`` (all when
    None) of a dataset. A round that cannot be re-simulated is named in ``skipped``, not raised;
    a dataset that cannot be read or is another arena's raises ``DatasetError``."""
    terms = weighted_terms(arena, weights)
    demos = load_demonstrations([dataset], arena, root, purpose="to score a reward of")
    wanted = set(range(len(demos))) if episodes is None else set(episodes)
    rounds, skipped = [], {}
    for d in demos:
        if d.episode_id not in wanted:
            continue
        sums = {name: 0.0 for name, *_ in terms}
        try:
            rnd = open_round(dataset, d.episode_id, root)
            last = None
            for last in replay_decisions(rnd, d, Skipped()):
                for name, share in score(terms, last.ctx).items():
                    sums[name] += share
        except REPLAY_FAILURES as exc:
            skipped[d.episode_id] = replay_failure(exc)
            continue
        result = "unfinished"
        if last is not None and last.done:
            winner = last.ctx.winner
            result = "draw" if winner is None else "won" if winner == last.ctx.seat else "lost"
        rounds.append(RoundReward(d.episode_id, len(d), result, sums))
    did = demos[0].dataset_id if demos else str(dataset)
    return DatasetReward(did, arena, {k: float(w) for k, w in weights.items() if w != 0.0}, rounds, skipped)
