"""Statistics against known values and independent re-derivations (no shared code paths)."""

from __future__ import annotations

import math

import pytest

from playground import stats


def test_wilson_seven_of_ten_matches_the_textbook_interval():
    low, high = stats.wilson_interval(7, 0, 3)
    assert (round(low, 3), round(high, 3)) == (0.397, 0.892)


def test_wilson_counts_a_draw_as_half_a_win():
    # 5 W + 4 D + 1 L scores 7/10, so it gets the same interval as 7 W 3 L
    assert stats.wilson_interval(5, 4, 1) == pytest.approx(stats.wilson_interval(7, 0, 3))


def test_wilson_edges():
    assert stats.wilson_interval(0, 0, 0) == (0.0, 1.0)
    low, high = stats.wilson_interval(10, 0, 0)
    assert high == pytest.approx(1.0) and low == pytest.approx(10 / (10 + stats.Z95**2))  # closed form at p = 1
    low, high = stats.wilson_interval(0, 0, 10)
    assert low == pytest.approx(0.0) and high == pytest.approx(stats.Z95**2 / (10 + stats.Z95**2))


def test_elo_from_a_75_percent_score():
    assert stats.elo_from_score(0.75) == pytest.approx(400 * math.log10(3))  # 190.85
    assert stats.elo_from_score(0.75) == pytest.approx(190.8, abs=0.1)
    assert stats.elo_from_score(0.5) == 0.0
    assert stats.elo_from_score(0.0) is None and stats.elo_from_score(1.0) is None
    assert stats.score_from_elo(stats.elo_from_score(0.3)) == pytest.approx(0.3)


def test_elo_interval_from_the_trinomial_variance():
    # 60 W 20 D 20 L: mu 0.7, per-game variance (60*.09 + 20*.04 + 20*.49)/100 = 0.16,
    # sd of the mean 0.04, score interval 0.7 -/+ 1.96*0.04 = [0.62160, 0.77840]
    est = stats.elo_estimate(60, 20, 20)
    lo_s, hi_s = 0.7 - 1.959964 * 0.04, 0.7 + 1.959964 * 0.04
    assert est.elo == pytest.approx(-400 * math.log10(1 / 0.7 - 1))  # 147.19
    assert est.low == pytest.approx(-400 * math.log10(1 / lo_s - 1))  # 86.2
    assert est.high == pytest.approx(-400 * math.log10(1 / hi_s - 1))  # 218.3
    assert est.margin == pytest.approx(66.0, abs=0.05)


def test_elo_interval_from_the_pentanomial_pair_variance():
    # 50 pairs [LL 5, LD 5, even 20, WD 10, WW 10]: pair means k/4, mu = (0*5 + 1*5 + 2*20 + 3*10 + 4*10)/200
    counts = [5, 5, 20, 10, 10]
    mu = (5 + 40 + 30 + 40) / 200  # 0.575
    var = sum(c * (k / 4 - mu) ** 2 for k, c in enumerate(counts)) / 50
    lo_s, hi_s = mu - 1.959964 * math.sqrt(var / 50), mu + 1.959964 * math.sqrt(var / 50)
    est = stats.elo_estimate_pairs(counts)
    assert est.elo == pytest.approx(-400 * math.log10(1 / mu - 1))
    assert (est.low, est.high) == pytest.approx((-400 * math.log10(1 / lo_s - 1), -400 * math.log10(1 / hi_s - 1)))
    # pairs that cancel (each a win and a loss: seeds that favour one seat) are even results, not coin
    # flips: the pair interval is the narrower, where the per-game one sees 50 wins and 50 losses
    seat_bias = stats.elo_estimate_pairs([10, 0, 30, 0, 10])
    per_game = stats.elo_estimate(40, 0, 40)
    assert seat_bias.elo == per_game.elo == 0.0 and seat_bias.margin < per_game.margin
    # every pair alike: no spread to measure, so the score's Wilson interval, not a zero width
    alike = stats.elo_estimate_pairs([0, 0, 20, 0, 0])
    assert alike.elo == 0.0 and alike.margin > 50
    assert stats.elo_estimate_pairs([0, 0, 0, 0, 9]) is None  # a sweep: no finite Elo


def test_the_score_interval_over_the_pairs_is_the_one_behind_the_elo_and_narrower_with_draws():
    counts = [5, 5, 20, 10, 10]  # as above: mu 0.575 over 50 pairs
    mu = 0.575
    var = sum(c * (k / 4 - mu) ** 2 for k, c in enumerate(counts)) / 50
    half = 1.959964 * math.sqrt(var / 50)
    assert stats.score_interval_pairs(counts) == pytest.approx((mu - half, mu + half))
    # draw-heavy sumo, 20 pairs [WD 11, DD/WL 4, WW 5]: 21 W 19 D 0 L, where Wilson (draws as half wins) is far wider
    lo, hi = stats.score_interval_pairs([0, 0, 4, 11, 5])
    w_lo, w_hi = stats.wilson_interval(21, 19, 0)
    assert w_lo < lo < 0.7625 < hi < w_hi
    assert stats.score_interval_pairs([0, 0, 0, 0, 0]) is None
    assert stats.score_interval_pairs([0, 0, 0, 0, 9])[1] == 1.0  # clipped: a score is at most 100%


def test_elo_is_none_when_it_is_infinite_or_unknown():
    assert stats.elo_estimate(10, 0, 0) is None
    assert stats.elo_estimate(0, 0, 7) is None
    assert stats.elo_estimate(0, 0, 0) is None
    assert stats.elo_estimate(1, 0, 0) is None
    assert stats.fmt_elo(None) == "n/a"
    # 9-1: the high end of the score interval passes 100 %, so no margin
    est = stats.elo_estimate(9, 0, 1)
    assert est is not None and est.high is None and est.margin is None
    assert stats.fmt_elo(est) == f"{est.elo:+.1f} [{est.low:+.1f}, +inf]"  # the bound that exists is shown
    lopsided = stats.elo_estimate(30, 5, 5)  # the Elo curve stretches the upper end: the interval as it is
    assert lopsided.high - lopsided.elo > lopsided.elo - lopsided.low
    assert stats.fmt_elo(lopsided) == f"{lopsided.elo:+.1f} [{lopsided.low:+.1f}, {lopsided.high:+.1f}]"


def test_los():
    assert stats.los(5, 5) == 0.5
    assert stats.los(10, 0) == pytest.approx(0.5 * (1 + math.erf(10 / math.sqrt(20))))  # 0.99922
    assert stats.los(10, 0) == pytest.approx(0.99922, abs=1e-5)
    assert stats.los(3, 7) == pytest.approx(1 - stats.los(7, 3))
    assert stats.los(0, 0) is None


def test_pentanomial_counts_pair_scores():
    # LL, LD, DD, WL, WD, WW, WW
    assert stats.pentanomial([0, 0.5, 1, 1, 1.5, 2, 2]) == [1, 1, 2, 1, 2]
    with pytest.raises(ValueError):
        stats.pentanomial([0.7])
    with pytest.raises(ValueError):
        stats.pentanomial([2.5])


def _brute_force_trinomial_llr(counts, elo0, elo1):
    """Maximise the likelihood over {pL, pD, pW} with a fixed mean by golden-section search."""
    reg = [c if c > 0 else 1e-3 for c in counts]
    n = sum(reg)

    def best_loglik(s):
        # pW = s - pD/2, pL = 1 - s - pD/2, pD in (0, 2 min(s, 1-s)); concave in pD
        def ll(pd):
            pw, pl = s - pd / 2, 1 - s - pd / 2
            return reg[0] * math.log(pl) + reg[1] * math.log(pd) + reg[2] * math.log(pw)

        a, b = 1e-12, 2 * min(s, 1 - s) - 1e-12
        g = (math.sqrt(5) - 1) / 2
        for _ in range(300):
            c, d = b - g * (b - a), a + g * (b - a)
            if ll(c) > ll(d):
                b = d
            else:
                a = c
        return ll((a + b) / 2)

    s0, s1 = (1 / (1 + 10 ** (-e / 400)) for e in (elo0, elo1))
    assert n > 0
    return best_loglik(s1) - best_loglik(s0)


@pytest.mark.parametrize(
    "counts, elo0, elo1",
    [([20, 30, 50], 0, 10), ([100, 200, 120], -5, 5), ([3, 0, 12], 0, 50), ([40, 10, 30], 0, 20)],
)
def test_trinomial_llr_is_the_constrained_maximum_likelihood_ratio(counts, elo0, elo1):
    assert stats.llr(counts, elo0, elo1) == pytest.approx(_brute_force_trinomial_llr(counts, elo0, elo1), abs=1e-6)


def test_pentanomial_llr_agrees_with_the_brownian_approximation_for_narrow_bounds():
    # fishtest's GSPRT_approximation: LLR ~ N (s1-s0)(2s - s0 - s1) / (2 var), pair scores in [0, 1]
    counts = [30, 150, 400, 180, 40]
    n = sum(counts)
    values = [i / 4 for i in range(5)]
    s = sum(c * v for c, v in zip(counts, values)) / n
    var = sum(c * (v - s) ** 2 for c, v in zip(counts, values)) / n
    s0, s1 = stats.score_from_elo(0), stats.score_from_elo(5)
    approx = n * (s1 - s0) * (2 * s - s0 - s1) / var / 2
    assert stats.llr(counts, 0, 5) == pytest.approx(approx, rel=0.01)


def test_sprt_bounds_and_verdicts():
    lower, upper = stats.sprt_bounds(0.05, 0.05)
    assert lower == pytest.approx(math.log(0.05 / 0.95)) and upper == pytest.approx(math.log(0.95 / 0.05))
    strong = stats.sprt([2, 10, 40, 80, 100], 0, 50)  # a clearly stronger side
    assert strong.verdict == "H1" and strong.llr >= strong.upper
    weak = stats.sprt([100, 80, 40, 10, 2], 0, 50)
    assert weak.verdict == "H0" and weak.llr <= weak.lower
    even = stats.sprt([1, 2, 3], 0, 50)
    assert even.verdict == "inconclusive"
    assert stats.sprt([0, 0, 0, 0, 0], 0, 50).llr == 0.0


def test_sprt_rejects_bad_parameters():
    with pytest.raises(ValueError, match="ELO0 < ELO1"):
        stats.sprt([1, 1, 1], 10, 0)
    with pytest.raises(ValueError, match="alpha"):
        stats.sprt([1, 1, 1], 0, 10, alpha=0.7)


def test_an_all_drawn_match_gets_the_scores_interval_not_a_point():
    est = stats.elo_estimate(0, 40, 0)  # no spread in the results: the sample variance is 0
    low, high = stats.wilson_interval(0, 40, 0)
    assert est.elo == 0.0 and str(est.elo) == "0.0"  # not -0.0
    assert est.low == pytest.approx(stats.elo_from_score(low)) and est.high == pytest.approx(stats.elo_from_score(high))
    assert est.low < -100 < 100 < est.high
    assert stats.fmt_elo(est) == "+0.0 [-106.0, +106.0]"
