"""Pilot input: held keys, gamepad axes and on-screen buttons turned into controller values.

The browser side is ``static/pilot.js``. It is injected into each viser tab and reports
key down / key up (physical ``KeyboardEvent.code`` values, auto-repeat ignored) and
gamepad state over a small websocket server (``InputServer``) that lives in the same
process as viser. Each tab gets a random token; a connection that does not present a
known token, or whose ``Origin`` is not the viser page, is closed.

Per arena a ``KeyMap`` lists the bindings (keys -> control name and value). The held
keys are turned into a controller vector on every change, so the match loop only reads
the newest vector each physics tick (``PilotInput.controls``): input latency is the
websocket hop plus at most one tick.

Wire format (JSON text frames, browser -> server):

- ``{"t": "hello", "token": T}``                      first frame, binds the stream to a tab
- ``{"t": "k", "c": "KeyW", "d": 1, "ts": ms}``       key down (d=1) / up (d=0); ts = epoch ms
- ``{"t": "rel", "ts": ms}``                          release everything (window blur)
- ``{"t": "pad", "ax": [...], "bt": [...], "ts": ms}`` gamepad axes and button values, or
  ``"ax": null`` when the pad went away
- ``{"t": "gl", "r": "SwiftShader ..."}``              the page's WebGL renderer, after hello

Server -> browser: ``{"t": "keys", "codes": [...]}`` (which keys to capture) after hello and
whenever the arena changes.
"""

from __future__ import annotations

import asyncio
import http
import json
import secrets
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np

from envs.controls import Controller
from envs.registry import arena_family

PILOT_JS = Path(__file__).resolve().parent.parent / "static" / "pilot.js"

# ----------------------------------------------------------------------------- key maps


@dataclass(frozen=True)
class Binding:
    """Keys that push one control to a value while held (axes add up and clip, buttons OR)."""

    codes: tuple[str, ...]
    control: str
    value: float
    label: str  # what the controls panel shows, e.g. "W / ↑"
    action: str  # in the game's words, e.g. "forward"


def _b(codes: str, control: str, value: float, label: str, action: str) -> Binding:
    return Binding(tuple(codes.split()), control, value, label, action)


# Key maps per arena family (a variant's controls are its family's, or fewer: the bindings of
# controls it lacks are dropped). Egocentric: "up" is away from the seat's own side; the arena mirrors.
KEY_BINDINGS: dict[str, list[Binding]] = {
    "tank": [
        _b("KeyW ArrowUp", "move_y", 1.0, "W / ↑", "move up"),
        _b("KeyS ArrowDown", "move_y", -1.0, "S / ↓", "move down"),
        _b("KeyA ArrowLeft", "move_x", -1.0, "A / ←", "move left"),
        _b("KeyD ArrowRight", "move_x", 1.0, "D / →", "move right"),
        _b("KeyQ", "turret", 1.0, "Q", "turret left (ccw)"),
        _b("KeyE", "turret", -1.0, "E", "turret right (cw)"),
        _b("Space", "fire", 1.0, "Space", "fire"),
    ],
    "sumo": [
        _b("KeyW ArrowUp", "force_y", 1.0, "W / ↑", "push up"),
        _b("KeyS ArrowDown", "force_y", -1.0, "S / ↓", "push down"),
        _b("KeyA ArrowLeft", "force_x", -1.0, "A / ←", "push left"),
        _b("KeyD ArrowRight", "force_x", 1.0, "D / →", "push right"),
        _b("Space ShiftLeft ShiftRight", "shove", 1.0, "Space / Shift", "shove"),
    ],
    "soccer": [
        _b("KeyW ArrowUp", "throttle", 1.0, "W / ↑", "throttle"),
        _b("KeyS ArrowDown", "throttle", -1.0, "S / ↓", "brake / reverse"),
        _b("KeyA ArrowLeft", "steer", -1.0, "A / ←", "steer left"),
        _b("KeyD ArrowRight", "steer", 1.0, "D / →", "steer right"),
        _b("ShiftLeft ShiftRight Space", "boost", 1.0, "Shift / Space", "boost"),
    ],
    "shooter": [
        # (↑ / ↓ move as in the other arenas; ← / → turn, the aim, as the stick's right axis)
        _b("KeyW ArrowUp", "move_y", 1.0, "W / ↑", "move up"),
        _b("KeyS ArrowDown", "move_y", -1.0, "S / ↓", "move down"),
        _b("KeyA", "move_x", -1.0, "A", "move left"),
        _b("KeyD", "move_x", 1.0, "D", "move right"),
        _b("KeyQ ArrowLeft", "turn", 1.0, "Q / ←", "turn left"),
        _b("KeyE ArrowRight", "turn", -1.0, "E / →", "turn right"),
        _b("Space", "fire", 1.0, "Space", "fire"),
        _b("ShiftLeft ShiftRight", "sprint", 1.0, "Shift", "sprint"),
        _b("KeyR", "reload", 1.0, "R", "reload"),
    ],
}

# Gamepad (standard mapping): axes 0,1 left stick, 2,3 right stick (y down);
# buttons 0 A, 1 B, 2 X, 3 Y, 4 LB, 5 RB, 6 LT, 7 RT (analog values).
# Each entry: control -> list of (source, scale); source "a<i>" axis, "b<i>" button.
PAD_BINDINGS: dict[str, dict[str, list[tuple[str, float]]]] = {
    "tank": {"move_x": [("a0", 1)], "move_y": [("a1", -1)], "turret": [("a2", -1)], "fire": [("b7", 1), ("b0", 1)]},
    "sumo": {"force_x": [("a0", 1)], "force_y": [("a1", -1)], "shove": [("b7", 1), ("b0", 1)]},
    "soccer": {"steer": [("a0", 1)], "throttle": [("b7", 1), ("b6", -1)], "boost": [("b0", 1), ("b5", 1)]},
    "shooter": {
        "move_x": [("a0", 1)], "move_y": [("a1", -1)], "turn": [("a2", -1)],
        "fire": [("b7", 1)], "sprint": [("b6", 1), ("b10", 1)], "reload": [("b2", 1)],
    },
}
PAD_DEADZONE = 0.15
# Keys that drive no control but the UI: held / pressed in every arena (no binding uses them).
TAKEOVER_KEY = "KeyT"  # hold: take my seat over from the bot that drives it ("bot drives me")
DISCARD_KEY = "KeyX"  # press: discard the last DISCARD_SECONDS of the round being recorded
DISCARD_SECONDS = 5.0
UI_KEYS = {TAKEOVER_KEY: ("T (hold)", "take over from the bot driving my seat"),
           DISCARD_KEY: ("X", f"discard the last {DISCARD_SECONDS:g} s of the recording")}
# Touch buttons: (label, control, value) per arena; the GUI shows them as a grid.
TOUCH_BINDINGS: dict[str, list[tuple[str, str, float]]] = {
    name: [(b.action, b.control, b.value) for b in bindings]
    for name, bindings in KEY_BINDINGS.items()
}


class KeyMap:
    """Bindings of one arena, checked against its controller (unknown controls are dropped)."""

    def __init__(self, arena_name: str, controller: Controller):
        self.arena_name = arena_name
        self.controller = controller
        names = controller.names
        family = arena_family(arena_name)
        self.bindings = [b for b in KEY_BINDINGS.get(family, []) if b.control in names]
        if not self.bindings:  # an arena without a curated map: WASD on the first two axes
            axes = controller.axes
            generic = []
            if len(axes) >= 1:
                generic += [_b("KeyA ArrowLeft", axes[0], -1, "A / ←", f"{axes[0]} -"), _b("KeyD ArrowRight", axes[0], 1, "D / →", f"{axes[0]} +")]
            if len(axes) >= 2:
                generic += [_b("KeyS ArrowDown", axes[1], -1, "S / ↓", f"{axes[1]} -"), _b("KeyW ArrowUp", axes[1], 1, "W / ↑", f"{axes[1]} +")]
            for i, btn in enumerate(controller.buttons[:2]):
                generic.append(_b(("Space", "ShiftLeft")[i], btn, 1, ("Space", "Shift")[i], btn))
            self.bindings = generic
        taken = {c for b in self.bindings for c in b.codes}
        bound = {b.control for b in self.bindings}
        spare = [c for c in ("Space", "ShiftLeft", "KeyF", "KeyR", "KeyG") if c not in taken]
        for btn in controller.buttons:  # a button the curated map does not know still gets a key
            if btn not in bound and spare:
                code = spare.pop(0)
                self.bindings.append(_b(code, btn, 1.0, code.replace("Key", "").replace("Left", ""), btn))
        self._index = {n: i for i, n in enumerate(names)}
        self._n_axes = len(controller.axes)
        self.by_code: dict[str, list[tuple[int, float]]] = {}
        for b in self.bindings:
            for code in b.codes:
                self.by_code.setdefault(code, []).append((self._index[b.control], b.value))
        self.ui_keys = {c: v for c, v in UI_KEYS.items() if c not in self.by_code}
        # the family's keys for controls this variant lacks (tank-stationary's W/A/S/D): captured and
        # driving nothing, so W neither types into the focused dropdown nor fails to start a round
        self.inert = {c for b in KEY_BINDINGS.get(family, []) for c in b.codes} - set(self.by_code) - set(self.ui_keys)
        self.codes: list[str] = sorted(set(self.by_code) | set(self.ui_keys) | self.inert)
        self.pad = {c: srcs for c, srcs in PAD_BINDINGS.get(family, {}).items() if c in names}
        self.touch = [t for t in TOUCH_BINDINGS.get(family, []) if t[1] in names]

    def controls(self, held: Iterable[str], extra: dict[int, float] | None = None) -> np.ndarray:
        """Controller vector for a set of held key codes (plus touch values by index)."""
        out = np.zeros(self.controller.size, np.float32)
        for code in held:
            for i, v in self.by_code.get(code, ()):
                out[i] += v
        if extra:
            for i, v in extra.items():
                out[i] += v
        np.clip(out, self.controller.low, self.controller.high, out=out)
        out[self._n_axes:] = (out[self._n_axes:] > 0.5).astype(np.float32)
        return out

    def pad_controls(self, axes: list[float], buttons: list[float]) -> np.ndarray | None:
        """Controller vector from a gamepad, or None when every input is inside the dead zone."""
        out = np.zeros(self.controller.size, np.float32)
        active = False
        for control, sources in self.pad.items():
            i = self._index[control]
            total = 0.0
            for src, scale in sources:
                k = int(src[1:])
                vals = axes if src[0] == "a" else buttons
                v = float(vals[k]) if k < len(vals) else 0.0
                if not np.isfinite(v):
                    continue
                if abs(v) < PAD_DEADZONE:
                    v = 0.0
                total += v * scale
            if i >= self._n_axes:
                total = 1.0 if total > 0.5 else 0.0
            if total != 0.0:
                active = True
            out[i] = total
        np.clip(out, self.controller.low, self.controller.high, out=out)
        return out if active else None

    def pad_buttons(self) -> list[list[str]]:
        """The on-screen touch pad pilot.js draws on a touch screen: [key code, action] per
        binding; a button press is sent as that key, so touches take the keys' path."""
        return [[b.codes[0], b.action] for b in self.bindings]

    def markdown(self) -> str:
        rows = ["| keys | action |", "|---|---|"]
        rows += [f"| {b.label} | {b.action} |" for b in self.bindings]
        rows += [f"| {label} | {action} |" for label, action in self.ui_keys.values()]
        pad = ", ".join(f"{c}: " + "/".join(_pad_name(s) for s, _ in srcs) for c, srcs in self.pad.items())
        if pad:
            rows.append(f"\nGamepad — {pad}")
        return "\n".join(rows)


_PAD_NAMES = {"a0": "left stick x", "a1": "left stick y", "a2": "right stick x", "a3": "right stick y",
              "b0": "A", "b1": "B", "b2": "X", "b3": "Y", "b4": "LB", "b5": "RB", "b6": "LT", "b7": "RT", "b10": "L3"}


def _pad_name(src: str) -> str:
    return _PAD_NAMES.get(src, src)


# ----------------------------------------------------------------------------- one tab's input


@dataclass
class LatencySample:
    """A key event and when the tick that applied it ran (both epoch seconds)."""

    event_ts: float  # the browser created the key event
    handled: float  # pilot.js's listener ran (after any main-thread queueing in the page)
    received: float  # the server read it off the websocket
    applied: float = 0.0  # the physics tick that used it started


class PilotInput:
    """The input state of one tab: held keys, gamepad, touch. Thread-safe; cheap to read.

    The websocket thread writes; the match loop calls ``controls()`` once per physics tick.
    """

    def __init__(self, keymap: KeyMap):
        self._lock = threading.Lock()
        self.keymap = keymap
        self.held: set[str] = set()
        self._pad: np.ndarray | None = None
        self._touch: dict[int, tuple[float, float]] = {}  # index -> (value, expires at)
        self._vector = keymap.controller.neutral()
        self._pending: list[LatencySample] = []
        self.samples: list[LatencySample] = []  # applied key events (bounded)
        self.connected = False
        self.events_received = 0
        self.presses = 0  # key downs, touches and stick moves: a tap shorter than a tick still counts
        self._by_device: dict[str, int] = {}  # presses per input device since take_devices()
        self._last_device: str | None = None
        self.last_event_at = 0.0
        self.on_press: Callable[[str], None] | None = None  # UI keys (e.g. discard) pressed, called off the lock
        self.takeover_pad = False  # a bot drives this seat: the touch pad gets a hold-to-take-over button
        # what pilot.js reports of the page's layout: where the top view may put the arena
        # ({"fit": [...], "avoid": [...]}, see ArenaScene.top_pose) and whether it is a phone
        self.view: dict | None = None
        self.small_screen = False
        self.sheet_open = False
        self.renderer: str | None = None  # the page's WebGL renderer, once pilot.js reports it
        self.on_renderer: Callable[[str], None] | None = None  # called (off the lock) with each report

    def pad_buttons(self) -> list[list[str]]:
        """The touch pad's buttons: the arena's bindings, and the takeover key while a bot drives."""
        extra = [[TAKEOVER_KEY, "take over (hold)"]] if self.takeover_pad else []
        return self.keymap.pad_buttons() + extra

    def set_view(self, fit, avoid, small, sheet=False) -> None:
        def rects(v) -> list[list[float]]:
            out = []
            for r in list(v or [])[:6]:
                x0, y0, x1, y1 = (min(max(float(c), 0.0), 1.0) for c in r)
                if x1 > x0 and y1 > y0:
                    out.append([x0, y0, x1, y1])
            return out

        self.view = {"fit": rects(fit), "avoid": rects(avoid)}  # one assignment: readers see old or new
        self.small_screen = bool(small)
        self.sheet_open = bool(sheet)  # a touch device's panel sheet is open over the arena and its pad

    def set_renderer(self, renderer) -> None:
        self.renderer = str(renderer or "")[:200]
        if self.on_renderer is not None:
            self.on_renderer(self.renderer)

    @property
    def takeover(self) -> bool:
        """The takeover key is held: my keys drive my seat even while a bot is driving it."""
        return TAKEOVER_KEY in self.held

    def set_keymap(self, keymap: KeyMap) -> None:
        with self._lock:
            self.keymap = keymap
            self.held.clear()
            self._pad = None
            self._touch.clear()
            self._vector = keymap.controller.neutral()

    def _recompute(self) -> None:
        now = time.monotonic()
        touch = {i: v for i, (v, exp) in self._touch.items() if exp > now}
        vec = self.keymap.controls(self.held, touch)
        if self._pad is not None:
            vec = np.clip(vec + self._pad, self.keymap.controller.low, self.keymap.controller.high).astype(np.float32)
        self._vector = vec

    def key(self, code: str, down: bool, ts_ms: float | None = None, handled_ms: float | None = None,
            device: str = "keyboard") -> None:
        """A key went down or up; ``device`` "touch" for the touch pad's buttons (sent as keys)."""
        pressed = self._key(code, down, ts_ms, handled_ms, device)
        if pressed and code in self.keymap.ui_keys and self.on_press is not None:
            try:
                self.on_press(code)
            except Exception as exc:  # a UI callback must not break the input stream
                print(f"playground: key handler error for {code}: {exc!r}")

    def _key(self, code: str, down: bool, ts_ms: float | None, handled_ms: float | None, device: str) -> bool:
        """Update the held set; True when ``code`` went down just now."""
        with self._lock:
            self.events_received += 1
            self.last_event_at = time.time()
            if down:
                if code in self.held:
                    return False
                self.held.add(code)
            else:
                if code not in self.held:
                    return False
                self.held.discard(code)
            if code in self.keymap.by_code or code in self.keymap.inert:  # (an inert key starts a round too)
                self.presses += down
                if down:
                    self._used(device)
                self._recompute()
                if ts_ms is not None and len(self._pending) < 256:
                    ts = float(ts_ms) / 1000.0
                    handled = float(handled_ms) / 1000.0 if handled_ms is not None else ts
                    self._pending.append(LatencySample(ts, handled, time.time()))
            return down

    def release_all(self) -> None:
        with self._lock:
            self.held.clear()
            self._pad = None
            self._touch.clear()
            self._recompute()

    def gamepad(self, axes: list[float] | None, buttons: list[float] | None) -> None:
        with self._lock:
            was_moved = self._pad is not None and not np.array_equal(self._pad, self.keymap.controller.neutral())
            self._pad = None if axes is None else self.keymap.pad_controls(list(axes), list(buttons or []))
            moved = self._pad is not None and not np.array_equal(self._pad, self.keymap.controller.neutral())
            if moved and not was_moved:  # a press is the stick leaving neutral, not every report while held
                self.presses += 1
                self._used("gamepad")
            self._recompute()

    def touch(self, control: str, value: float, hold_seconds: float = 0.2) -> None:
        """An on-screen button is held: keep ``control`` at ``value`` for a little while."""
        with self._lock:
            names = self.keymap.controller.names
            if control not in names:
                return
            i, now = names.index(control), time.monotonic()
            held = i in self._touch and self._touch[i][1] > now  # a held button repeats: one press, not many
            self._touch[i] = (float(value), now + hold_seconds)
            if not held:
                self.presses += 1
                self._used("touch")
            self._recompute()

    def _used(self, device: str) -> None:  # (under the lock)
        self._by_device[device] = self._by_device.get(device, 0) + 1
        self._last_device = device

    def take_devices(self) -> str | None:
        """The input devices pressed since the last call, most used first ("keyboard", "gamepad+keyboard",
        "touch"); with no press since (a button held from before), the last one pressed; None if
        none ever was. Starts the count again: a recorded round's ``input_device``."""
        with self._lock:
            counts, self._by_device = self._by_device, {}
            last = self._last_device
        return "+".join(sorted(counts, key=lambda d: (-counts[d], d))) or last

    def controls(self) -> np.ndarray:
        """The controller vector to apply this tick (marks pending key events as applied)."""
        vec = self.peek()
        if self._pending:
            with self._lock:
                now = time.time()
                for s in self._pending:
                    s.applied = now
                self.samples.extend(self._pending)
                del self.samples[:-2000]
                self._pending.clear()
        return vec

    def peek(self) -> np.ndarray:
        """The controller vector as of now, without marking key events applied (test hooks:
        a look must not stamp latencies that only the match loop's tick should)."""
        if self._touch:  # held on-screen buttons expire with time
            with self._lock:
                self._recompute()
        return self._vector

    def latency_ms(self) -> list[float]:
        """Per applied key event: browser key event -> the tick that applied it, in ms."""
        with self._lock:
            return [1000.0 * (s.applied - s.event_ts) for s in self.samples]

    def latency_split_ms(self) -> dict[str, list[float]]:
        """Per applied key event, in ms: page queueing (event -> listener), websocket hop
        (listener -> server), and wait for the tick (server -> applying tick)."""
        with self._lock:
            return {
                "page": [1000.0 * (s.handled - s.event_ts) for s in self.samples],
                "socket": [1000.0 * (s.received - s.handled) for s in self.samples],
                "tick": [1000.0 * (s.applied - s.received) for s in self.samples],
            }


# ----------------------------------------------------------------------------- the websocket server


@dataclass
class _Client:
    token: str
    pilot: PilotInput
    conns: set = field(default_factory=set)
    kept: dict = field(default_factory=dict)  # message type -> the last such message, re-sent on (re)connect


class InputServer:
    """A tiny websocket server for pilot input, in its own thread, beside viser.

    ``allowed_port`` is viser's HTTP port: only pages served from it may connect (Origin
    check). ``state_provider`` (test hooks only) answers ``GET /state`` with JSON.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        allowed_port: int = 8080,
        state_provider: Callable[[], dict] | None = None,
        command_handler: Callable[[dict], dict] | None = None,
    ):
        self.host = host
        self.allowed_port = allowed_port
        self.state_provider = state_provider
        self.command_handler = command_handler
        self.port = 0
        self._clients: dict[str, _Client] = {}
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.rejected = 0

    # -- tokens
    def register(self, pilot: PilotInput) -> str:
        token = secrets.token_urlsafe(18)
        with self._lock:
            self._clients[token] = _Client(token, pilot)
        return token

    def unregister(self, token: str) -> None:
        with self._lock:
            c = self._clients.pop(token, None)
        if c is not None and self._loop is not None:
            for ws in list(c.conns):
                asyncio.run_coroutine_threadsafe(ws.close(4000, "tab closed"), self._loop)

    def send(self, token: str, message: dict, keep: bool = False) -> None:
        """Send a message to the tab's pilot script (if connected). ``keep``: the latest
        message of its type is also sent to a script that connects later (the HUD's text)."""
        text = json.dumps(message)
        with self._lock:
            c = self._clients.get(token)
            conns = list(c.conns) if c else []
            if keep and c is not None:
                c.kept[message["t"]] = text
        if self._loop is None:
            return
        for ws in conns:
            asyncio.run_coroutine_threadsafe(_safe_send(ws, text), self._loop)

    # -- lifecycle
    def start(self) -> int:
        self._thread = threading.Thread(target=self._run, name="pilot-input", daemon=True)
        self._thread.start()
        if not self._ready.wait(10.0):
            raise RuntimeError("the pilot input server did not start within 10 s")
        if self._error is not None:
            raise self._error
        return self.port

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(5.0)

    def _origin_ok(self, origin: str | None) -> bool:
        if not origin:
            return False
        try:
            parts = urlsplit(origin)
        except ValueError:
            return False
        if parts.scheme not in ("http", "https") or parts.port != self.allowed_port:
            return False
        if self.host in ("127.0.0.1", "localhost", "::1"):
            return parts.hostname in ("127.0.0.1", "localhost", "::1")
        return True  # served on the network: any host name of ours, same port; the token does the rest

    def _run(self) -> None:
        import websockets.asyncio.server as wss
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        async def process_request(connection, request):
            path = urlsplit(request.path)
            if request.headers.get("Upgrade", "").lower() == "websocket":
                if not self._origin_ok(request.headers.get("Origin")):
                    self.rejected += 1
                    return connection.respond(http.HTTPStatus.FORBIDDEN, "bad origin\n")
                return None
            if self.state_provider is not None and path.path == "/state":
                # in a thread: the hook takes every session's lock, and key frames share this loop
                body = json.dumps(await asyncio.to_thread(self.state_provider)).encode()
                return Response(200, "OK", Headers({"Content-Type": "application/json", "Content-Length": str(len(body))}), body)
            if self.command_handler is not None and path.path == "/command":
                query = {k: v[0] for k, v in parse_qs(path.query).items()}
                body = json.dumps(await asyncio.to_thread(self.command_handler, query)).encode()
                return Response(200, "OK", Headers({"Content-Type": "application/json", "Content-Length": str(len(body))}), body)
            return connection.respond(http.HTTPStatus.NOT_FOUND, "not found\n")

        async def handler(ws):
            client: _Client | None = None
            try:
                first = await asyncio.wait_for(ws.recv(), 10.0)
                msg = json.loads(first)
                with self._lock:
                    client = self._clients.get(str(msg.get("token"))) if msg.get("t") == "hello" else None
                    if client is not None:
                        client.conns.add(ws)
                if client is None:
                    self.rejected += 1
                    await ws.close(4001, "unknown token")
                    return
                client.pilot.connected = True
                await ws.send(json.dumps({"t": "keys", "codes": client.pilot.keymap.codes, "pad": client.pilot.pad_buttons()}))
                with self._lock:
                    kept = list(client.kept.values())
                for text in kept:
                    await ws.send(text)
                async for raw in ws:
                    try:
                        msg = json.loads(raw)
                        kind = msg.get("t")
                        if kind == "k":
                            client.pilot.key(str(msg["c"]), bool(msg["d"]), msg.get("ts"), msg.get("h"),
                                             "touch" if msg.get("s") == "touch" else "keyboard")
                        elif kind == "rel":
                            client.pilot.release_all()
                        elif kind == "pad":
                            client.pilot.gamepad(msg.get("ax"), msg.get("bt"))
                        elif kind == "view":
                            client.pilot.set_view(msg.get("fit"), msg.get("avoid"), msg.get("small"), msg.get("sheet"))
                        elif kind == "gl":
                            client.pilot.set_renderer(msg.get("r"))
                    except (ValueError, KeyError, TypeError, AttributeError):
                        continue  # a malformed frame is ignored, the stream stays up
            except (asyncio.TimeoutError, ValueError, AttributeError):
                pass
            except Exception:  # connection closed or reset
                pass
            finally:
                if client is not None:
                    with self._lock:
                        client.conns.discard(ws)
                        still = bool(client.conns)
                    if not still:
                        client.pilot.connected = False
                        client.pilot.release_all()

        async def main():
            self._loop = asyncio.get_running_loop()
            self._stop = asyncio.Event()
            try:
                server = await wss.serve(handler, self.host, 0, process_request=process_request, compression=None, max_size=1 << 16)
            except OSError as exc:
                self._error = exc
                self._ready.set()
                return
            self.port = server.sockets[0].getsockname()[1]
            self._ready.set()
            await self._stop.wait()
            server.close()
            await server.wait_closed()

        try:
            asyncio.run(main())
        except BaseException as exc:  # noqa: BLE001 - reported to start()
            self._error = exc
            self._ready.set()


async def _safe_send(ws, text: str) -> None:
    try:
        await ws.send(text)
    except Exception:
        pass


def pilot_script(port: int, token: str, codes: list[str], **extra) -> str:
    """The JavaScript injected into a tab: config, then ``static/pilot.js`` (idempotent)."""
    cfg = json.dumps({"port": port, "token": token, "codes": codes, **extra})
    return f"window.__arenaPilotConfig = {cfg};\n" + PILOT_JS.read_text(encoding="utf-8")
