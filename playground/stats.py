"""Head-to-head statistics: score intervals, Elo with error bars, LOS, pentanomial counts, SPRT.

Pure functions over counts, standard library only (``math``), so the store, the CLI and
the web UI all report the same numbers.

Conventions
    * A **score** is ``(wins + draws/2) / games`` from one side's point of view.
    * Elo is logistic Elo: ``score = 1 / (1 + 10 ** (-elo / 400))``.
    * Functions that cannot give a finite answer (a 0 % or 100 % score, too few games)
      return ``None``; ``fmt_elo`` turns that into ``"n/a"`` for printing.
    * Pentanomial counts are over **game pairs** (the same seed with seats swapped), indexed
      by the pair score times two: ``[LL, LD, DD or WL, WD, WW]``. Trinomial counts, where a
      function takes them, are ``[L, D, W]`` in the same ascending order (as fishtest does).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

# the one binomial Wilson interval (here on the score) and the one Bradley-Terry fit live in
# agents/, which may not import playground/
from agents.evaluation import ELO_PER_NAT, bradley_terry, wilson  # noqa: F401

Z95 = 1.959964  # two-sided 95 % quantile of the standard normal
MIN_GAMES_FOR_ELO = 2  # fewer games than this give no Elo at all


def score_of(wins: int, draws: int, losses: int) -> float:
    """(W + D/2) / N, 0.0 when no games."""
    n = wins + draws + losses
    return (wins + 0.5 * draws) / n if n else 0.0


def wilson_interval(wins: int, draws: int, losses: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (95 % by default) for the score.

    Draws count half: the interval is the binomial Wilson interval applied to
    ``p = (W + D/2) / N`` with ``n = N`` games, i.e. as if each draw were half a win and
    half a loss. This is slightly conservative when there are many draws (a draw varies
    less than a coin flip), which is the safe side for a "how sure are we" bar. With no
    games the interval is the whole range [0, 1].

    >>> [round(x, 3) for x in wilson_interval(7, 0, 3)]
    [0.397, 0.892]
    """
    return wilson(wins + 0.5 * draws, wins + draws + losses, z)


def elo_from_score(score: float) -> float | None:
    """Logistic Elo difference for a score in (0, 1); None at 0 or 1 (it is infinite)."""
    if not 0.0 < score < 1.0:
        return None
    return -400.0 * math.log10(1.0 / score - 1.0)


def score_from_elo(elo: float) -> float:
    return 1.0 / (1.0 + 10.0 ** (-elo / 400.0))


@dataclass(frozen=True)
class EloEstimate:
    elo: float  # point estimate from the score
    margin: float | None  # half width of the 95 % interval (cutechess's "+/-"), None if unbounded
    low: float | None  # Elo at the low end of the score interval; None if it reaches 0 %
    high: float | None  # Elo at the high end; None if it reaches 100 %


def elo_estimate(wins: int, draws: int, losses: int, z: float = Z95) -> EloEstimate | None:
    """Elo difference with a 95 % interval from the trinomial W/D/L variance (as cutechess-cli).

    The per-game variance of the score is ``(W(1-mu)^2 + D(1/2-mu)^2 + L(mu)^2) / N``; the
    score interval ``mu +/- z sqrt(var / N)`` is mapped through the Elo curve, and the
    margin is half the width of the mapped interval. Returns None when the score is 0 or 1
    or there are fewer than ``MIN_GAMES_FOR_ELO`` games.
    """
    n = wins + draws + losses
    if n < MIN_GAMES_FOR_ELO:
        return None
    mu = (wins + 0.5 * draws) / n
    elo = elo_from_score(mu)
    if elo is None:
        return None
    var = (wins * (1 - mu) ** 2 + draws * (0.5 - mu) ** 2 + losses * mu**2) / n
    if var > 0:
        sd = math.sqrt(var / n)
        lo_score, hi_score = mu - z * sd, mu + z * sd
    else:  # every game the same result (all draws): no spread to measure, so the score's Wilson interval
        lo_score, hi_score = wilson_interval(wins, draws, losses, z)
    low = elo_from_score(lo_score)
    high = elo_from_score(hi_score)
    margin = (high - low) / 2 if low is not None and high is not None else None
    return EloEstimate(elo + 0.0, margin, low, high)  # (+ 0.0: an even score is 0, not -0)


def score_interval_pairs(counts: Sequence[int], z: float = Z95) -> tuple[float, float] | None:
    """The score's 95 % interval with its variance taken over the seeded pairs (pentanomial
    ``counts``, as ``elo_estimate_pairs``), clipped to [0, 1]: the interval behind the Elo
    interval. Narrower than the Wilson one when draws are many (a draw is not half a coin
    toss). With no spread at all, the Wilson interval over the games; None with no pair."""
    pairs = sum(counts)
    if pairs == 0:
        return None
    mu = sum(k * c for k, c in enumerate(counts)) / (4 * pairs)
    var = sum(c * (k / 4 - mu) ** 2 for k, c in enumerate(counts)) / pairs
    if var <= 0:
        return wilson(mu * 2 * pairs, 2 * pairs, z)
    sd = math.sqrt(var / pairs)
    return max(0.0, mu - z * sd), min(1.0, mu + z * sd)


def elo_estimate_pairs(counts: Sequence[int], z: float = Z95) -> EloEstimate | None:
    """Elo difference with a 95 % interval from the pentanomial pair counts (as fishtest).

    Games come in seeded pairs with seats swapped, and the two games of a pair are not
    independent (one seed favours a side in both), so the variance is taken over pairs: each
    pair's mean score ``k / 4`` (``counts[k]``, k = 0..4 half points), ``var / pairs`` for the
    mean. Pairs that cancel (a win and a loss) then count as the even results they are, and the
    interval is narrower than the per-game (trinomial) one when seeds decide much. None as
    ``elo_estimate``; with no spread at all, the score's Wilson interval over the games.
    """
    pairs = sum(counts)
    if 2 * pairs < MIN_GAMES_FOR_ELO:
        return None
    mu = sum(k * c for k, c in enumerate(counts)) / (4 * pairs)
    elo = elo_from_score(mu)
    if elo is None:
        return None
    lo_score, hi_score = score_interval_pairs(counts, z)
    low, high = elo_from_score(lo_score), elo_from_score(hi_score)
    margin = (high - low) / 2 if low is not None and high is not None else None
    return EloEstimate(elo + 0.0, margin, low, high)


def los(wins: int, losses: int) -> float | None:
    """Likelihood of superiority, ``(1 + erf((W - L) / sqrt(2 (W + L)))) / 2``; draws don't count.

    None when no game was decisive.
    """
    if wins + losses == 0:
        return None
    return 0.5 * (1.0 + math.erf((wins - losses) / math.sqrt(2.0 * (wins + losses))))


def pentanomial(pair_scores: Iterable[float]) -> list[int]:
    """Counts ``[LL, LD, DD or WL, WD, WW]`` from the score of each game pair (0, .5, 1, 1.5, 2)."""
    counts = [0, 0, 0, 0, 0]
    for s in pair_scores:
        k = round(2 * s)
        if not 0 <= k <= 4 or abs(2 * s - k) > 1e-9:
            raise ValueError(f"a pair score is 0, 0.5, 1, 1.5 or 2, got {s!r}")
        counts[k] += 1
    return counts


# ---------------------------------------------------------------- SPRT (GSPRT, as fishtest)


def _regularized_pdf(counts: Sequence[float]) -> tuple[float, list[tuple[float, float]]]:
    """Counts -> (N, [(value, probability)]) with values spread evenly over [0, 1].

    Empty cells get a tiny count (1e-3) so the MLE never needs log(0); fishtest does the same.
    """
    reg = [c if c > 0 else 1e-3 for c in counts]
    n = sum(reg)
    k = len(reg) - 1
    return n, [(i / k, c / n) for i, c in enumerate(reg)]


def _secular_root(pdf: list[tuple[float, float]]) -> float:
    """Solve sum_i p_i a_i / (1 + x a_i) = 0 for x (the a_i straddle 0), by bisection.

    The function decreases strictly in x on the interval where all 1 + x a_i > 0.
    """
    values = [a for a, _ in pdf]
    lo_a, hi_a = min(values), max(values)
    if not lo_a < 0 < hi_a:
        raise ValueError("the target score must lie strictly inside the observed range")
    eps = 1e-12
    lo, hi = -1.0 / hi_a + eps, -1.0 / lo_a - eps

    def f(x: float) -> float:
        return sum(p * a / (1.0 + x * a) for a, p in pdf)

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15 * max(1.0, abs(mid)):
            break
    return 0.5 * (lo + hi)


def _mle_with_mean(pdf: list[tuple[float, float]], s: float) -> list[float]:
    """Maximum-likelihood distribution on the same support with expectation s (fishtest's MLE_expected)."""
    shifted = [(a - s, p) for a, p in pdf]
    x = _secular_root(shifted)
    return [p / (1.0 + x * (a - s)) for a, p in pdf]


def llr(counts: Sequence[float], elo0: float, elo1: float) -> float:
    """Generalized log-likelihood ratio of H1 (Elo = elo1) against H0 (Elo = elo0).

    ``counts`` is trinomial ``[L, D, W]`` or pentanomial ``[LL, LD, DD+WL, WD, WW]``.
    Under each hypothesis the outcome distribution is the maximum-likelihood one whose mean
    score equals ``score_from_elo(elo)``; the LLR is N times the expected log ratio of the two
    under the observed distribution (fishtest's ``LLR_logistic``).
    """
    if len(counts) not in (3, 5):
        raise ValueError(f"counts are [L, D, W] or five pair counts, got {len(counts)} numbers")
    if sum(counts) == 0:
        return 0.0
    s0, s1 = score_from_elo(elo0), score_from_elo(elo1)
    n, pdf = _regularized_pdf(counts)
    p0 = _mle_with_mean(pdf, s0)
    p1 = _mle_with_mean(pdf, s1)
    return n * sum(p * (math.log(q1) - math.log(q0)) for (_, p), q0, q1 in zip(pdf, p0, p1))


@dataclass(frozen=True)
class SprtResult:
    llr: float
    lower: float  # accept H0 at or below this: log(beta / (1 - alpha))
    upper: float  # accept H1 at or above this: log((1 - beta) / alpha)
    verdict: str  # "H1", "H0" or "inconclusive"
    elo0: float
    elo1: float
    alpha: float
    beta: float

    def as_dict(self) -> dict:
        return {
            "llr": self.llr, "lower": self.lower, "upper": self.upper, "verdict": self.verdict,
            "elo0": self.elo0, "elo1": self.elo1, "alpha": self.alpha, "beta": self.beta,
        }


def sprt_bounds(alpha: float, beta: float) -> tuple[float, float]:
    return math.log(beta / (1.0 - alpha)), math.log((1.0 - beta) / alpha)


def check_sprt_args(elo0: float, elo1: float, alpha: float, beta: float) -> None:
    """Raise ValueError with a fix-it message for parameters no test can use."""
    if not (math.isfinite(elo0) and math.isfinite(elo1)) or max(abs(elo0), abs(elo1)) > 2000:
        raise ValueError(f"SPRT Elo bounds must be finite and within +-2000, got {elo0:g},{elo1:g}")
    if not elo0 < elo1:
        raise ValueError(f"SPRT needs ELO0 < ELO1, got {elo0:g},{elo1:g}")
    for name, v in (("alpha", alpha), ("beta", beta)):
        if not 0.0 < v < 0.5:
            raise ValueError(f"{name} must be between 0 and 0.5 (e.g. 0.05), got {v:g}")


def sprt(counts: Sequence[float], elo0: float, elo1: float, alpha: float = 0.05, beta: float = 0.05) -> SprtResult:
    """Sequential probability ratio test of Elo = elo0 (H0) against Elo = elo1 (H1)."""
    check_sprt_args(elo0, elo1, alpha, beta)
    lower, upper = sprt_bounds(alpha, beta)
    value = llr(counts, elo0, elo1)
    verdict = "H1" if value >= upper else "H0" if value <= lower else "inconclusive"
    return SprtResult(value, lower, upper, verdict, elo0, elo1, alpha, beta)


# ---------------------------------------------------------------- formatting


def fmt_elo(est: EloEstimate | None) -> str:
    if est is None:
        return "n/a"
    if est.margin is None:  # one end is unbounded: give the other, the interval is one-sided
        low = "-inf" if est.low is None else f"{est.low:+.1f}"
        high = "+inf" if est.high is None else f"{est.high:+.1f}"
        return f"{est.elo:+.1f} [{low}, {high}]"
    # the interval itself: the score's interval mapped through the Elo curve is lopsided, so a
    # cutechess-style "+/- margin" (its half width) would put both ends in the wrong place
    return f"{est.elo:+.1f} [{est.low:+.1f}, {est.high:+.1f}]"


def fmt_pct(x: float | None, digits: int = 1) -> str:
    return "n/a" if x is None else f"{100 * x:.{digits}f}%"


# ---------------------------------------------------------------- ratings from a round robin

