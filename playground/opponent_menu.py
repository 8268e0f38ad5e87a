"""The bots one browser tab offers, by the labels its dropdowns show.

A tab's Opponent, spectator, "Bot drives me", blind-pick and replay dropdowns all name bots by
one label each. The map from label to spec lives here, under one lock: the checkpoint watch, a
clone training's end and an arena switch re-list it from their own threads while the GUI
callbacks read it. Only what is listed is ever built (a browser can send any value, and a
spec may name code to run).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable

from agents.specs import SHIPPED_PREFIX
from playground.opponents import display_labels, folder_and_name, menu_label


def unused_label(spec: str, taken) -> str:
    """The dropdown label of ``spec`` that no entry has yet: its short name, or for a second
    file of that name its folder too (``v2/bot.py``), primed as a last resort. The browser's
    dropdown refuses duplicate options (and draws a blank page instead)."""
    label = menu_label(spec)
    if label in taken:
        label = folder_and_name(spec)
    while label in taken:
        label += "'"
    return label


class OpponentMenu:
    """Label <-> spec of the bots a tab lists. ``lock`` is held across a read-then-write of the
    dropdowns, so a re-list from another thread cannot land in between."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self._by_label: dict[str, str] = {}

    def relist(self, specs: Iterable[str]) -> list[str]:
        """List ``specs`` afresh (an arena switch, a checkpoint that came or went); their labels."""
        by_label: dict[str, str] = {}  # built aside and swapped in whole: a reader never sees it half filled
        specs = list(specs)
        plain = [menu_label(spec) for spec in specs]
        for spec, label in zip(specs, plain):
            # two files of one name (alice/bot.py, bob/bot.py) are each listed by their folder, not the
            # first one bare; a shipped bot keeps its own label beside a copy of it
            if plain.count(label) > 1 and not spec.startswith(SHIPPED_PREFIX):
                label = folder_and_name(spec)
            while label in by_label:
                label += "'"
            by_label[label] = spec
        with self.lock:
            self._by_label = by_label
        return list(by_label)

    def add_unlisted(self, spec: str) -> str:
        """The label of ``spec``, adding it if it is not listed (e.g. ``--opponent`` names a
        checkpoint outside the listed folders); never a label another bot has."""
        with self.lock:
            label = self.label(spec)
            if label is None:
                label = unused_label(spec, self._by_label)
                self._by_label[label] = spec
            return label

    def spec(self, label: str) -> str | None:
        return self._by_label.get(label)

    def label(self, spec: str | None) -> str | None:
        """The label listing ``spec``, or None."""
        return next((lb for lb, sp in list(self._by_label.items()) if sp == spec), None)

    def offers(self, spec: str) -> bool:
        return spec in self._by_label.values()

    def labels(self) -> list[str]:
        return list(self._by_label)

    def specs(self) -> list[str]:
        return list(self._by_label.values())

    def snapshot(self) -> dict[str, str]:
        """Label -> spec as it is now (a copy)."""
        return dict(self._by_label)

    def table_labels(self, specs: list[str]) -> dict[str, str]:
        """Bot labels for the Tallies and ladder tables: as the dropdown shows them, and two
        files of one name told apart (``models/tank_dqn.safetensors``)."""
        listed = {spec: label for label, spec in self.snapshot().items()}
        return display_labels(specs, listed)
