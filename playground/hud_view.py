"""Where a tab's HUD text is shown: over the arena, and in the panel while that cannot be.

The text itself comes from ``playground.hud`` (or the replay panel). ``static/pilot.js``
draws it over the 3D view, top right, from a message on the pilot stream, so it stays in
sight however far the panel is scrolled or, on a phone, however much of the arena the panel
covers. While the pilot stream is not connected (the page is still starting, or the stream
dropped) the same text shows at the top of the panel instead.
"""

from __future__ import annotations

import threading


class HudView:
    """Has the ``content`` of a viser markdown handle, so callers set the HUD as they would a
    panel markdown."""

    def __init__(self, panel_markdown, inputs, token: str, pilot):
        self.panel = panel_markdown
        self.inputs, self.token, self.pilot = inputs, token, pilot
        self._text = panel_markdown.content
        # the loop thread and a replay's playback thread both set it (around a replay opening):
        # the text kept for a page that connects later must be the one sent last
        self._lock = threading.Lock()

    @property
    def content(self) -> str:
        return self._text

    @content.setter
    def content(self, text: str) -> None:
        with self._lock:
            if text != self._text:
                self._text = text
                # kept: a page that connects (or reconnects) later is sent the current HUD at once
                self.inputs.send(self.token, {"t": "hud", "md": text}, keep=True)
                if self.panel.visible:
                    self.panel.content = text
            self._sync()

    def sync(self) -> None:
        """The panel copy shows only while the overlay cannot (no pilot stream)."""
        with self._lock:
            self._sync()

    def _sync(self) -> None:
        fallback = not self.pilot.connected
        if self.panel.visible != fallback:
            if fallback:
                self.panel.content = self._text
            self.panel.visible = fallback
