"""The Elo of self-play PPO's snapshots, rated after training (Bradley–Terry fit).

``rate_snapshots`` plays each pool snapshot, greedily, against its predecessor and the
anchors; ``elo_trend`` is the ratings' slope per million training steps; ``plot_elo`` draws
them (the ``_elo.png`` beside a checkpoint) and ``log_snapshot_elo`` writes them to
TensorBoard.

Kept apart from the trainer because it is a measurement of a finished pool, not part of
training: it only needs the pool's snapshots and the scripted anchors.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from agents.evaluation import bradley_terry, label_steps_axis
from agents.policy import Policy
from agents.specs import make_policy

if TYPE_CHECKING:
    from agents.snapshot_pool import OpponentPool


def rate_snapshots(arena: str, pool: OpponentPool, anchors: list[str], games: int = 20, seed: int = 30_000) -> list[tuple[str, int | None, float]]:
    """Elo of each snapshot (played greedily, as shipped) from games against its
    predecessor and the anchors; the ratings' geometric mean is 0.

    Returns ``(tag, training step or None for an anchor, Elo)`` rows, snapshots first.
    """
    from agents.play import play_pair

    snaps = [s.as_greedy() for s in pool.snapshots]
    players: list[Policy] = [*snaps] + [make_policy(s, arena) for s in anchors]
    n = len(players)
    score = np.zeros((n, n))
    played = np.zeros((n, n))
    for i in range(n):
        rivals = [j for j in range(n) if j != i and (j == i - 1 or (j >= len(snaps) and i < len(snaps)))]
        for j in rivals:
            for k in range(max(1, games // 2)):
                for r in play_pair(arena, players[i], players[j], seed + k):
                    s = 1.0 if r.winner == "A" else 0.5 if r.winner is None else 0.0
                    score[i, j] += s
                    score[j, i] += 1.0 - s
                    played[i, j] += 1
                    played[j, i] += 1
    elo = bradley_terry(score, played)  # agents.evaluation: Newton with a Gaussian prior
    return [(p.spec, getattr(p, "step", None) if i < len(snaps) else None, float(e)) for i, (p, e) in enumerate(zip(players, elo))]


MIN_TREND_SNAPSHOTS = 4  # the plot draws a trend through this many snapshots or more


def elo_trend(ratings: list[tuple[str, int | None, float]]) -> float:
    """Least-squares slope of snapshot Elo against training step, in Elo per million steps."""
    pts = [(s, e) for _, s, e in ratings if s is not None]
    if len(pts) < 2:
        return 0.0
    x = np.array([p[0] for p in pts], float) / 1e6
    y = np.array([p[1] for p in pts], float)
    return float(np.polyfit(x, y, 1)[0])


def plot_elo(ratings: list[tuple[str, int | None, float]], path, title: str = "") -> list[str]:
    """Snapshot Elo against training step (anchors as horizontal lines), to a PNG. Returns the
    legend's lines (what the plot claims, for a test to read)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    pts = [(s, e) for _, s, e in ratings if s is not None]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", ms=3, label="snapshots")
        if len(pts) >= MIN_TREND_SNAPSHOTS:
            slope = elo_trend(ratings)
            x = np.array([p[0] for p in pts], float)
            y = np.array([p[1] for p in pts], float)
            fit = np.polyfit(x / 1e6, y, 1)
            ax.plot(x, np.polyval(fit, x / 1e6), ls=":", lw=1.5, color="black", zorder=3,  # (over the anchor lines)
                    label=f"trend {slope:+.0f} Elo / 1M steps")
        else:  # a line through two or three points is no trend, and its slope extrapolates wildly
            ax.plot([], [], ls="", label=f"no trend: {len(pts)} snapshot{'s' if len(pts) != 1 else ''}, "
                                          f"fewer than {MIN_TREND_SNAPSHOTS}")
    # anchors often rate within a few Elo of each other: each its own dash, and its rating in the
    # legend, so a line drawn over another still shows and reads
    dashes = ["--", "-.", (0, (1, 1.5)), (0, (6, 2, 1, 2, 1, 2)), (0, (8, 3))]
    anchors = sorted((r for r in ratings if r[1] is None), key=lambda r: -r[2])  # legend top to bottom as the lines
    for k, (tag, _, e) in enumerate(anchors):
        ax.axhline(e, ls=dashes[k % len(dashes)], lw=2.5 - 1.5 * k / max(1, len(anchors) - 1), color=f"C{k + 1}",
                   label=f"{tag} ({e:+.0f})")
    label_steps_axis(ax)
    ax.set_ylabel("Elo (Bradley-Terry, mean 0)")
    ax.grid(alpha=0.3)
    legend = ax.legend(loc="best", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return [text.get_text() for text in legend.get_texts()]


def log_snapshot_elo(log_dir: str, ratings: list[tuple[str, int | None, float]]) -> None:
    """Each pool snapshot's Elo at its training step (``charts/snapshot_elo``), the TensorBoard
    twin of the ``_elo.png`` plot."""
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir)
    try:
        for _, step, elo in sorted((r for r in ratings if r[1] is not None), key=lambda r: r[1]):
            writer.add_scalar("charts/snapshot_elo", elo, step)
    finally:
        writer.close()
