"""Notes a closing page leaves for its browser's next page: what the close cut short.

A reload or a closed tab ends what that page was doing (a blind session, a round under way),
and the page that goes can no longer say so. So the closing tab leaves a note under whose it
was (its browser's localStorage id, or failing that its player's name), and that browser's next
page says each note once, if it opens within ``TOLD_WITHIN`` seconds.
"""

from __future__ import annotations

import threading
import time

TOLD_WITHIN = 600.0  # s: a page opened later than this after the close is told nothing

# whose -> [(when, title, text, seconds the toast stays: None until closed)]
_notes: dict[str, list[tuple[float, str, str, float | None]]] = {}
_lock = threading.Lock()


def leave(whose: str, title: str, text: str, seconds: float | None = 10.0) -> None:
    """A note for ``whose`` next page."""
    with _lock:
        _notes.setdefault(whose, []).append((time.monotonic(), title, text, seconds))


def take(whose: str) -> list[tuple[str, str, float | None]]:
    """The notes for ``whose`` (title, text, seconds), oldest first; each is given once."""
    with _lock:
        notes = _notes.pop(whose, [])
    now = time.monotonic()
    return [(title, text, seconds) for when, title, text, seconds in notes if now - when < TOLD_WITHIN]
