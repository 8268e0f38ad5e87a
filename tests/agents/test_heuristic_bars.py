"""Issue bar: heuristic:5 wins >= 95% of 200 seeded games vs random and >= 80% vs heuristic:1."""

from __future__ import annotations

import pytest

from agents.play import play_pair
from agents.specs import make_policy
from envs.registry import ARENAS


def _win_share(arena: str, a_spec: str, b_spec: str, games: int, workers: int = 1) -> tuple[float, int]:
    """A's share of ``games`` seeded, side-swapped games (pairs on seeds 0, 1, ...); ``workers``
    processes play them, as ``playground eval --workers`` does (the same games either way)."""
    if workers > 1:
        from playground.evaluate import evaluate

        run = evaluate(arena, a_spec, b_spec, pairs=games // 2, seed=0, workers=workers)
        wins = sum(r.winner == "A" for r in run.results)
        return wins / games, wins
    a, b = make_policy(a_spec, arena), make_policy(b_spec, arena)
    wins = 0
    for seed in range(games // 2):
        for r in play_pair(arena, a, b, seed):
            wins += r.winner == "A"
    return wins / games, wins


# soccer-sudden-death is soccer until the clock ends level, and only then plays on: its bars would
# repeat soccer's (the same bot, the same games, a draw at most turned into a result) at twice the time
SAME_GAMES_AS_FAMILY = {"soccer-sudden-death": "soccer"}


# (a parametrize of the conftest's arena_name: the left-out arena is not collected, rather than skipped)
BAR_ARENAS = pytest.mark.parametrize("arena_name", [a for a in ARENAS if a not in SAME_GAMES_AS_FAMILY])


@pytest.mark.slow
@BAR_ARENAS
@pytest.mark.parametrize("rival,bar", [("random", 0.95), ("heuristic:1", 0.80)])
def test_heuristic5_bar_200_games(arena_name, rival, bar):
    share, wins = _win_share(arena_name, "heuristic:5", rival, 200, workers=2)  # the suite runs on one core: use both
    assert share >= bar, f"{arena_name}: heuristic:5 won {wins}/200 vs {rival}"


@BAR_ARENAS
def test_heuristic5_beats_random_quick(arena_name):
    share, wins = _win_share(arena_name, "heuristic:5", "random", 20)
    assert share >= 0.8, f"{arena_name}: heuristic:5 won only {wins}/20 vs random"


def test_workers_play_the_same_games():
    assert _win_share("sumo", "heuristic:3", "random", 8, workers=2) == _win_share("sumo", "heuristic:3", "random", 8)
