"""Periodic evaluation for trainers: win rates with Wilson intervals, and the learning-curve plot.

How it avoids bias
    Games come in seeded pairs with sides swapped (``agents.play.play_pair``), so a
    lucky spawn helps both policies equally. Trainers evaluate on seeds from
    ``EVAL_SEED_BASE`` upwards, away from the seeds ``playground match`` uses by
    default (0, 1, ...), so picking the best checkpoint on these games does not
    inflate the final measurement. Only the sparse outcome counts: shaping
    rewards never enter an evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from agents.play import play_pair
from agents.policy import Policy
from agents.specs import make_policy

EVAL_SEED_BASE = 1_000_000
REFERENCE_OPPONENTS = ("random", "heuristic:1", "heuristic:5")


def wilson(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% for z = 1.96)."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class EvalResult:
    opponent: str
    games: int
    wins: int
    losses: int
    draws: int

    @property
    def win_rate(self) -> float:
        return self.wins / self.games if self.games else 0.0

    @property
    def score(self) -> float:
        """Points per game, a draw half a point: what ``playground eval`` and the tallies call score."""
        return (self.wins + 0.5 * self.draws) / self.games if self.games else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return wilson(self.wins, self.games)

    def as_dict(self) -> dict:
        lo, hi = self.interval
        return {**asdict(self), "win_rate": self.win_rate, "wilson_low": lo, "wilson_high": hi, "score": self.score}

    def __str__(self) -> str:
        # both named: in draw-heavy sumo a 2% win rate can be a 48% score, which eval and the tallies print
        lo, hi = self.interval
        return (f"{self.opponent}: won {100 * self.win_rate:.0f}% [{100 * lo:.0f}-{100 * hi:.0f}], score {100 * self.score:.0f}% "
                f"({self.wins}W {self.draws}D {self.losses}L)")


# ---------------------------------------------------------------- ratings from a round robin
ELO_PER_NAT = 400.0 / math.log(10.0)  # logistic Elo per unit of log-strength


def bradley_terry(
    points: Sequence[Sequence[float]],
    games: Sequence[Sequence[float]],
    prior_sd_elo: float = 500.0,
    iterations: int = 100,
) -> list[float]:
    """Batch Bradley-Terry Elo ratings, mean 0, from a round robin.

    ``points[i][j]`` is what i scored against j (wins + draws/2, so draws are half wins);
    ``games[i][j]`` how many games they played. A Gaussian prior (sd ``prior_sd_elo``,
    centred on 0) keeps ratings finite when a side won every game; the MAP estimate is
    found by Newton's method, which converges because the prior makes the problem
    strictly concave. Ratings are shifted to mean 0 afterwards.
    """
    w = np.asarray(points, float)
    n = np.asarray(games, float)
    k = len(w)
    if w.shape != (k, k) or n.shape != (k, k):
        raise ValueError("points and games must be square matrices of the same size")
    prec = (ELO_PER_NAT / prior_sd_elo) ** 2  # prior precision on log-strength
    theta = np.zeros(k)
    for _ in range(iterations):
        diff = theta[:, None] - theta[None, :]
        p = 1.0 / (1.0 + np.exp(-diff))
        grad = (w - n * p).sum(axis=1) - prec * theta
        h = n * p * (1.0 - p)
        hess = h - np.diag(h.sum(axis=1)) - prec * np.eye(k)
        step = np.linalg.solve(hess, grad)
        theta = theta - step
        if np.max(np.abs(step)) < 1e-10:
            break
    elo = theta * ELO_PER_NAT
    return [float(x) for x in elo - elo.mean()]


def evaluate(
    arena: str,
    policy: Policy,
    opponent: str | Policy,
    games: int = 40,
    seed: int = EVAL_SEED_BASE,
    progress: Callable[[int], None] | None = None,
) -> EvalResult:
    """Play ``games`` (rounded up to pairs, pair i on seed ``seed + i``) between ``policy`` and
    ``opponent``; count A's wins. ``progress(2)`` is called after every pair (a progress bar's
    ``update``, as ``playground.evaluate.evaluate`` takes it)."""
    rival = make_policy(opponent, arena) if isinstance(opponent, str) else opponent
    wins = losses = n = 0
    for i in range((games + 1) // 2):
        for r in play_pair(arena, policy, rival, seed + i):
            n += 1
            wins += r.winner == "A"
            losses += r.winner == "B"
        if progress is not None:
            progress(2)
    return EvalResult(rival.spec, n, wins, losses, n - wins - losses)


def evaluate_many(
    arena: str,
    policy: Policy,
    opponents: tuple[str, ...] = REFERENCE_OPPONENTS,
    games: int = 40,
    seed: int = EVAL_SEED_BASE,
    progress: Callable[[int], None] | None = None,
) -> dict[str, EvalResult]:
    """``evaluate`` against each opponent, on the same seeds."""
    return {opp: evaluate(arena, policy, opp, games, seed, progress) for opp in opponents}


def overall_score(results: dict[str, EvalResult]) -> float:
    """One number to pick the best checkpoint by: the mean win rate over the opponents."""
    return sum(r.win_rate for r in results.values()) / max(1, len(results))


def label_steps_axis(ax, label: str = "training steps (decisions)") -> None:
    """Training steps on the x axis as 250k / 1.5M: no "1e7" offset to multiply in one's head."""
    from matplotlib.ticker import FuncFormatter

    def short(x: float, _pos) -> str:
        for size, unit in ((1e6, "M"), (1e3, "k")):
            if abs(x) >= size:
                return f"{x / size:g}{unit}"
        return f"{x:g}"

    ax.xaxis.set_major_formatter(FuncFormatter(short))
    ax.set_xlabel(label)


def plot_learning_curve(history: list[dict], path, title: str = "",
                        marks: tuple[tuple[int, str], ...] | list = (),
                        x_label: str = "training steps (decisions)") -> list[str]:
    """Win rate (with Wilson band) against training steps, one line per opponent, to a PNG.

    ``history`` rows: ``{"step": int, "results": {opponent: EvalResult.as_dict()}}``. ``marks``,
    ``(step, opponent)`` pairs, are the curriculum's raises: a dotted line at each, labelled with
    the opponent it moved to. ``x_label``: what a step is (an offline run counts gradient steps).
    Returns the texts the plot shows (legend, then marks) for a test to read.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    opponents = sorted({o for row in history for o in row["results"]})
    drew = False  # some opponent's games had draws: its score (draws half) is drawn too, dotted
    # each opponent its own marker and dash, so lines that coincide (all 100%, all 0%) still show
    # (dots alone are kept for the score lines)
    styles = [("o", "-"), ("s", "--"), ("^", (0, (3, 1, 1, 1, 1, 1))), ("D", "-."), ("v", (0, (5, 1, 1, 1)))]
    for i, opp in enumerate(opponents):
        rows = [(row["step"], row["results"][opp]) for row in history if opp in row["results"]]
        steps = [s for s, _ in rows]
        marker, dash = styles[i % len(styles)]
        wins, low, high = ([100 * r[k] for _, r in rows] for k in ("win_rate", "wilson_low", "wilson_high"))
        last = i == len(opponents) - 1  # later markers are smaller, the earlier ones hollow: nested, all seen
        line, = ax.plot(steps, wins, marker=marker, ms=4 + 2.5 * (len(opponents) - 1 - i), linestyle=dash, label=opp,
                        markerfacecolor=None if last else "none", markeredgewidth=1.5)
        draws = [r.get("draws", 0) for _, r in rows]
        if any(draws) and all("score" in r for _, r in rows):  # a bot that draws shows it: 2% won can be 48% score
            ax.plot(steps, [100 * r["score"] for _, r in rows], color=line.get_color(), lw=1, ls=(0, (1, 2)), alpha=0.9)
            drew = True
        if len(rows) > 1:
            ax.fill_between(steps, low, high, alpha=0.15, color=line.get_color())
        else:  # one evaluation: its interval as an error bar (a band needs two points)
            # (wilson()'s ends are 1 - 1e-16, not 1: a negative length would be refused)
            ax.errorbar(steps, wins, yerr=[[max(0.0, w - lo) for w, lo in zip(wins, low)],
                                           [max(0.0, hi - w) for w, hi in zip(wins, high)]],
                        fmt="none", capsize=4, color=line.get_color())
    mark_texts = []
    for step, level in marks:  # where the training opponent changed: the curve's bends often sit there
        ax.axvline(step, color="grey", ls=":", lw=1)
        text = f"→ {level}"
        ax.annotate(text, (step, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2), textcoords="offset points",
                    rotation=90, ha="left", va="top", fontsize=7, color="dimgrey",
                    bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.8), zorder=5)
        mark_texts.append(text)
    if drew:
        ax.plot([], [], color="grey", lw=1, ls=(0, (1, 2)), label="score % (draws half), dotted")
    if marks:
        ax.plot([], [], color="grey", ls=":", lw=1, label="training opponent raised")
    label_steps_axis(ax, x_label)
    ax.set_ylabel("win rate % (95% Wilson)")
    ax.set_ylim(-3, 103)  # a line at 0% or 100% clear of the frame
    ax.grid(alpha=0.3)
    legend = ax.legend(loc="best") if opponents or marks else None
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return [t.get_text() for t in legend.get_texts()] + mark_texts if legend else mark_texts
