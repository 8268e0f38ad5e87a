"""Where a tab's HUD text is shown: over the arena, and in the panel while that cannot be.

The text itself comes from ``playground.hud`` (or the replay panel). ``static/pilot.js``
draws it over the 3D view, top right, from a message on the pilot stream, so it stays in
sight however far the panel is scrolled or, on a phone, however much of the arena the panel
covers. While the pilot stream is not connected (the page is still starting, or the stream
dropped) the same text shows at the top of the panel instead, and after a few seconds of that
a warning: without the stream no key or gamepad input reaches the game (its port may not be
reachable from the browser, as when only the web UI's port is forwarded).
"""

from __future__ import annotations

import threading
import time

STREAM_GRACE_SECONDS = 5.0  # a page may take this long to open the stream before it is worth a warning


class HudView:
    """Has the ``content`` of a viser markdown handle, so callers set the HUD as they would a
    panel markdown."""

    def __init__(self, panel_markdown, inputs, token: str, pilot):
        self.panel = panel_markdown
        self.inputs, self.token, self.pilot = inputs, token, pilot
        self._text = panel_markdown.content
        self._down_since = time.monotonic()  # when the stream was last seen up (the page starts without it)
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
            self._sync()

    def sync(self) -> None:
        """The panel copy shows only while the overlay cannot (no pilot stream)."""
        with self._lock:
            self._sync()

    def _sync(self) -> None:
        down = not self.pilot.connected
        now = time.monotonic()
        if not down:
            self._down_since = now
        if down:
            warn = now - self._down_since > STREAM_GRACE_SECONDS
            want = (self._warning() + "  \n" if warn else "") + self._text
            if self.panel.content != want:
                self.panel.content = want
        if self.panel.visible != down:
            self.panel.visible = down

    def _warning(self) -> str:
        port = self.inputs.port
        return (f"⚠ **Keys cannot reach the game**: the input stream (port {port}) is not connected. Reload the "
                f"page; if this stays, make port {port} reachable from this browser, beside the page's own port.")
