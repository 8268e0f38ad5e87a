"""The demonstrations' own action table, and the action history an imitation net reads.

Seed 000_ (Action Space): "we extract only those combinations [of controller inputs] that
occur in organic gameplay and encode them as one hot". The arena's fixed table
(``envs.<arena>.ACTIONS``) is a designer's guess; a teacher who turns while moving, or a
person who sprints diagonally, plays combinations it does not have, and snapping them to
its nearest row loses the turn or the sprint. Here:

- ``extract_table(arena, actions)``: quantise every recorded controller vector (each axis
  to ``axis_levels`` evenly spaced levels in [-1, 1], odd so that 0 is one, e.g. 3 -> -1, 0, 1; each button to
  0/1), count the distinct combinations, keep those seen at least ``min_count`` times and
  in at least ``min_share`` of the decisions (plus the neutral row, which the rules and a
  fresh history need, and, for a button or axis direction used only in rare combinations,
  its commonest one: a reload pressed once per magazine must stay playable), and return them, most frequent first, as an ``envs.controls.ActionTable``.
  Rare combinations are later labelled with their nearest kept row (``label_actions``).
- ``table_doc(table, ...)`` / ``table_from_doc(arena, doc)``: the table as a JSON document,
  stored in checkpoint metadata (``"action_table"``) and Markov ensemble files, so a loaded
  bot acts over the rows it was trained on. ``table_of(arena, meta)``: the stored table, or
  the arena's fixed one when the metadata has none (every checkpoint written before).
- ``check_expressible(arena, table, actions, max_share)``: when a fixed table is requested,
  a clear error if more than ``max_share`` of the recorded decisions play combinations
  that no row expresses (listing the most common ones).
- ``previous_actions(labels, starts, n)`` / ``history_features(prev, k)``: the last ``n``
  action rows before each decision (-1 before an episode's first) and their one-hot
  encoding, the extra input of a history-reading net (seed 000_: "the history of N recent
  actions as part of the state space").

Agents never import playground: actions come in as numpy arrays.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from envs.controls import ActionTable, Controller
from envs.registry import arena_class

DEFAULT_AXIS_LEVELS = 3
DEFAULT_MIN_COUNT = 3
DEFAULT_MIN_SHARE = 0.002  # 0.2 % of the decisions: ~18 of 5 minutes at 30 decisions/s
TABLE_SOURCES = ("fixed", "extracted")


class ActionTableError(ValueError):
    """Recorded actions a requested table cannot express, or a malformed stored table."""


# ---------------------------------------------------------------------- quantising
def quantise_controls(controller: Controller, actions: np.ndarray, axis_levels: int = DEFAULT_AXIS_LEVELS) -> np.ndarray:
    """Controller vectors on the grid: axes rounded to ``axis_levels`` levels over [-1, 1],
    buttons to 0/1 (pressed above 0.5). float32 ``[N, C]``."""
    if not (isinstance(axis_levels, (int, np.integer)) and axis_levels >= 3 and axis_levels % 2 == 1):
        # an even count has no level at 0: the neutral row (and every "axis at rest") would be off the grid
        raise ActionTableError(f"axis_levels must be an odd whole number >= 3 (so 0 is a level), got {axis_levels!r}")
    a = np.asarray(actions, np.float32).reshape(-1, controller.size)
    n_ax = len(controller.axes)
    step = 2.0 / (axis_levels - 1)
    axes = np.clip(np.round((a[:, :n_ax] + 1.0) / step) * step - 1.0, -1.0, 1.0)
    axes[np.abs(axes) < 1e-6] = 0.0  # no -0.0 in names or keys
    buttons = (a[:, n_ax:] > 0.5).astype(np.float32)
    return np.concatenate([axes, buttons], axis=1).astype(np.float32)


def row_name(controller: Controller, row: np.ndarray) -> str:
    """A readable, unique name for a grid row: ``move_x+1 turn-0.5 fire``; ``idle`` for neutral."""
    parts = []
    for name, v in zip(controller.names, np.asarray(row, np.float64)):
        if name in controller.buttons:
            if v > 0.5:
                parts.append(name)
        elif v != 0.0:
            parts.append(f"{name}{v:+g}")
    return " ".join(parts) or "idle"


def extract_table(
    arena: str,
    actions: np.ndarray,
    *,
    axis_levels: int = DEFAULT_AXIS_LEVELS,
    min_count: int = DEFAULT_MIN_COUNT,
    min_share: float = DEFAULT_MIN_SHARE,
) -> ActionTable:
    """The combinations that occur in ``actions`` ``[N, C]`` (see the module doc), most
    frequent first; the neutral row is always included. Raises ``ActionTableError`` for no data."""
    cls = arena_class(arena)
    a = np.asarray(actions, np.float32)
    if a.ndim != 2 or len(a) == 0 or a.shape[1] != cls.controller.size:
        raise ActionTableError(f"no actions to extract a table from: shape {a.shape}, need (N > 0, {cls.controller.size})")
    q = quantise_controls(cls.controller, a, axis_levels)
    counts = Counter(map(tuple, q.tolist()))
    need = max(int(min_count), int(np.ceil(float(min_share) * len(a))))
    ranked = [row for row, _ in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]
    kept = [row for row in ranked if counts[row] >= need]
    # a control used at all stays playable: a button pressed (or an axis pushed one way) only
    # in rare combinations keeps its commonest one (a reload pressed once per magazine)
    for j in range(cls.controller.size):
        for sign in (1.0, -1.0) if j < len(cls.controller.axes) else (1.0,):
            if not any(np.sign(r[j]) == sign for r in kept):
                kept += [r for r in ranked if np.sign(r[j]) == sign][:1]
    neutral = tuple(cls.controller.neutral().tolist())
    if neutral not in kept:
        kept.append(neutral)
    return ActionTable(cls.controller, [(row_name(cls.controller, r), _values(cls.controller, r)) for r in kept])


def _values(controller: Controller, row) -> dict[str, float]:
    return {n: float(v) for n, v in zip(controller.names, row) if v != 0.0}


def label_actions(table: ActionTable, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest row (L1) of each controller vector: (indices int64[N], distance float32[N])."""
    a = np.asarray(actions, np.float32).reshape(-1, table.table.shape[1])
    d = np.abs(a[:, None, :] - table.table[None, :, :]).sum(axis=2)
    idx = np.argmin(d, axis=1)
    return idx.astype(np.int64), d[np.arange(len(a)), idx].astype(np.float32)


def check_expressible(
    arena: str, table: ActionTable, actions: np.ndarray, max_share: float, *, axis_levels: int = DEFAULT_AXIS_LEVELS,
    what: str | None = None, subject: str = "recorded decisions", remedy: str | None = None,
) -> float:
    """The share of decisions whose quantised combination is no row of ``table``; raise
    ``ActionTableError`` (naming the commonest such combinations) when it exceeds ``max_share``.
    ``what`` names the table (default: the arena's fixed one), ``subject`` the decisions and
    ``remedy`` what to do instead (default: the CLI's table flags)."""
    cls = arena_class(arena)
    what = what or f"{cls.name}'s fixed action table"
    q = quantise_controls(cls.controller, actions, axis_levels)
    rows = {tuple(r) for r in quantise_controls(cls.controller, table.table, axis_levels).tolist()}
    missing = Counter(t for t in map(tuple, q.tolist()) if t not in rows)
    share = sum(missing.values()) / max(1, len(q))
    if share > max_share:
        top = ", ".join(f"{row_name(cls.controller, r)!r} x{c}" for r, c in missing.most_common(4))
        snap = f"(--max-unexpressed {min(1.0, np.ceil(share * 100) / 100):g})"
        raise ActionTableError(
            f"{100 * share:.1f}% of the {len(q)} {subject} play control combinations that "
            f"{what} cannot express (e.g. {top}); "
            + (f"{remedy} {snap}" if remedy else
               f"use the demonstrations' own table (--action-table extracted) or accept snapping them to the nearest row {snap}")
        )
    return share


def resolve_table(
    arena: str,
    actions: np.ndarray,
    choice: str | ActionTable = "fixed",
    *,
    axis_levels: int = DEFAULT_AXIS_LEVELS,
    max_unexpressed: float = 1.0,
    min_count: int = DEFAULT_MIN_COUNT,
    min_share: float = DEFAULT_MIN_SHARE,
) -> tuple[ActionTable, str]:
    """(table, source) a trainer acts over: ``"fixed"`` (the arena's table; refused by
    ``check_expressible`` when more than ``max_unexpressed`` of ``actions`` need another
    row), ``"extracted"`` (``extract_table`` of ``actions``) or a given table."""
    if isinstance(choice, ActionTable):
        return choice, "given"
    if choice == "fixed":
        table = arena_class(arena).actions
        check_expressible(arena, table, actions, max_unexpressed, axis_levels=axis_levels)
        return table, "fixed"
    if choice == "extracted":
        return extract_table(arena, actions, axis_levels=axis_levels, min_count=min_count, min_share=min_share), "extracted"
    raise ActionTableError(f"unknown action table {choice!r}; choose one of {', '.join(TABLE_SOURCES)}")


# ---------------------------------------------------------------------- storing
def table_doc(table: ActionTable, source: str, **info: Any) -> dict[str, Any]:
    """JSON document of a table (metadata key ``"action_table"``)."""
    return {"source": source, "controls": list(table.controller.names), "names": list(table.names),
            "rows": np.asarray(table.table, np.float64).round(6).tolist(), **info}


def table_from_doc(arena: str, doc: Any, where: str = "action table") -> ActionTable:
    """Rebuild a stored table, checking it against ``arena``'s controller."""
    cls = arena_class(arena)
    c = cls.controller
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list) or not isinstance(doc.get("names"), list):
        raise ActionTableError(f"{where}: the stored action table is malformed (needs names and rows)")
    if not isinstance(doc.get("controls"), list) or list(doc["controls"]) != list(c.names):
        raise ActionTableError(f"{where}: its action table is over controls {doc.get('controls')}, "
                               f"{cls.name} has {list(c.names)}")
    try:
        rows = np.asarray(doc["rows"], np.float32)
    except (TypeError, ValueError):
        raise ActionTableError(f"{where}: the stored action table rows are not numbers") from None
    names = [str(n) for n in doc["names"]]
    if rows.ndim != 2 or rows.shape != (len(names), c.size) or not len(names):
        raise ActionTableError(f"{where}: the stored action table has {len(names)} names for rows of shape {rows.shape}")
    if len(set(names)) != len(names):
        raise ActionTableError(f"{where}: the stored action table repeats a row name")
    if not np.all(np.isfinite(rows)) or np.any(rows < c.low - 1e-6) or np.any(rows > c.high + 1e-6):
        raise ActionTableError(f"{where}: the stored action table has values outside {cls.name}'s control ranges")
    n_ax = len(c.axes)
    if not np.all((rows[:, n_ax:] == 0.0) | (rows[:, n_ax:] == 1.0)):
        raise ActionTableError(f"{where}: the stored action table has button values other than 0 and 1")
    if len({tuple(r) for r in rows.tolist()}) != len(rows):
        raise ActionTableError(f"{where}: the stored action table repeats a row (two names for one action)")
    return ActionTable(c, [(n, _values(c, r)) for n, r in zip(names, rows.tolist())])


def table_of(arena: str, meta: dict[str, Any] | None, where: str = "checkpoint") -> ActionTable:
    """The table a checkpoint / ensemble acts over: its stored one, else the arena's fixed table."""
    doc = (meta or {}).get("action_table")
    return arena_class(arena).actions if doc is None else table_from_doc(arena, doc, where)


# ---------------------------------------------------------------------- history
def previous_actions(labels: np.ndarray, starts: np.ndarray | None, n: int) -> np.ndarray:
    """``[N, n]`` int64: the row taken 1..n decisions before each one (column 0 = the last),
    -1 before the start of its episode (``starts[i]``: decision i begins an episode)."""
    lab = np.asarray(labels, np.int64)
    out = np.full((len(lab), n), -1, np.int64)
    if n == 0 or len(lab) == 0:
        return out
    st = np.zeros(len(lab), bool) if starts is None else np.asarray(starts, bool).copy()
    st[0] = True
    ep = np.cumsum(st)  # episode number of every decision
    for k in range(1, n + 1):
        shifted = np.full(len(lab), -1, np.int64)
        shifted[k:] = lab[:-k]
        same = np.zeros(len(lab), bool)
        same[k:] = ep[k:] == ep[:-k]
        out[:, k - 1] = np.where(same, shifted, -1)
    return out


def history_features(prev: np.ndarray, n_actions: int) -> np.ndarray:
    """One-hot ``[N, n * n_actions]`` float32 of ``previous_actions`` output (-1 -> all zero)."""
    prev = np.asarray(prev, np.int64)
    n, h = prev.shape
    out = np.zeros((n, h, n_actions), np.float32)
    rows, cols = np.nonzero(prev >= 0)
    out[rows, cols, prev[rows, cols]] = 1.0
    return out.reshape(n, h * n_actions)
