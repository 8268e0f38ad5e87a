"""Key maps, gamepad mapping, and the input websocket server (tokens, Origin check)."""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest
import websockets

from envs.registry import arena_class
from playground.pilot import InputServer, KeyMap, PilotInput, pilot_script


def km(name: str) -> KeyMap:
    return KeyMap(name, arena_class(name).controller)


def test_every_arena_has_a_complete_key_map(arena_name):
    m = km(arena_name)
    bound = {b.control for b in m.bindings}
    assert bound == set(arena_class(arena_name).controller.names), "every control has a key"
    assert "|" in m.markdown()


def test_tank_keys_to_controls():
    m = km("tank")
    assert m.controls({"KeyW"}).tolist() == [0, 1, 0, 0]
    assert m.controls({"ArrowLeft", "KeyQ", "Space"}).tolist() == [-1, 0, 1, 1]
    assert m.controls({"KeyW", "KeyS"}).tolist() == [0, 0, 0, 0]  # opposite keys cancel
    assert m.controls({"KeyW", "ArrowUp"}).tolist() == [0, 1, 0, 0]  # clipped, not 2
    assert m.controls({"KeyZ"}).tolist() == [0, 0, 0, 0]


def test_soccer_and_shooter_maps():
    s = km("soccer")
    names = s.controller.names
    c = s.controls({"KeyW", "KeyA", "ShiftLeft"})
    assert c[names.index("throttle")] == 1 and c[names.index("steer")] == -1 and c[names.index("boost")] == 1
    # shooter: the arrows up and down move as in every other arena, left and right turn
    sh = km("shooter")
    names = sh.controller.names
    c = sh.controls({"ArrowUp", "ArrowLeft"})
    assert c[names.index("move_y")] == 1 and c[names.index("turn")] == 1 and c[names.index("move_x")] == 0
    assert sh.controls({"ArrowDown"})[names.index("move_y")] == -1


def test_gamepad_axes():
    m = km("tank")
    axes = [0.5, -1.0, 0.8, 0.0]
    buttons = [0.0] * 8
    buttons[7] = 1.0
    c = m.pad_controls(axes, buttons)
    assert c.tolist() == pytest.approx([0.5, 1.0, -0.8, 1.0])  # stick up is -y; right stick right turns cw
    assert m.pad_controls([0.05, -0.1, 0, 0], [0] * 8) is None  # dead zone


def test_pilot_input_tracks_held_keys_and_latency():
    p = PilotInput(km("tank"))
    p.key("KeyD", True, ts_ms=time.time() * 1000)
    p.key("KeyD", True, ts_ms=time.time() * 1000)  # a repeat is ignored
    assert p.controls().tolist() == [1, 0, 0, 0]
    p.key("KeyD", False, ts_ms=time.time() * 1000)
    assert p.controls().tolist() == [0, 0, 0, 0]
    lat = p.latency_ms()
    assert len(lat) == 2 and all(0 <= v < 50 for v in lat)
    p.key("Space", True)
    p.release_all()
    assert p.controls().tolist() == [0, 0, 0, 0] and not p.held


def test_peek_reads_the_controls_without_stamping_latency():
    p = PilotInput(km("tank"))
    p.key("KeyD", True, ts_ms=time.time() * 1000)
    assert p.peek().tolist() == [1, 0, 0, 0]
    assert p.latency_ms() == []  # a look (a test hook) is not the tick that applies the key
    assert p.controls().tolist() == [1, 0, 0, 0] and len(p.latency_ms()) == 1


def test_touch_holds_briefly():
    p = PilotInput(km("tank"))
    p.touch("fire", 1.0, hold_seconds=0.5)  # long enough that a busy machine still reads it held
    assert p.controls()[3] == 1
    time.sleep(0.7)
    assert p.controls()[3] == 0


def test_pilot_script_carries_config():
    src = pilot_script(1234, "tok", ["KeyW"], client_id=7)
    assert '"port": 1234' in src and '"client_id": 7' in src and "__arenaPilot" in src


@pytest.fixture
def server():
    s = InputServer("127.0.0.1", allowed_port=8080)
    s.start()
    yield s
    s.stop()


async def _talk(port, origin, frames, wait=0.2):
    async with websockets.connect(f"ws://127.0.0.1:{port}/", origin=origin) as ws:
        for f in frames:
            await ws.send(json.dumps(f))
        await asyncio.sleep(wait)
        try:
            return json.loads(await asyncio.wait_for(ws.recv(), 1.0))
        except Exception:
            return None


def test_server_accepts_a_known_token(server):
    p = PilotInput(km("tank"))
    token = server.register(p)
    hello = asyncio.run(_talk(server.port, "http://127.0.0.1:8080",
                              [{"t": "hello", "token": token}, {"t": "k", "c": "KeyW", "d": 1, "ts": time.time() * 1000}]))
    assert hello["t"] == "keys" and "KeyW" in hello["codes"]
    # the stream closed: everything released
    deadline = time.time() + 2
    while p.connected and time.time() < deadline:
        time.sleep(0.02)
    assert p.events_received == 1 and not p.held


def test_the_page_reports_its_webgl_renderer_to_the_tab(server):
    p = PilotInput(km("tank"))
    seen = []
    p.on_renderer = seen.append
    token = server.register(p)
    renderer = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)"
    asyncio.run(_talk(server.port, "http://127.0.0.1:8080", [{"t": "hello", "token": token}, {"t": "gl", "r": renderer}]))
    assert p.renderer == renderer and seen == [renderer]


def test_server_rejects_unknown_token_and_foreign_origin(server):
    p = PilotInput(km("tank"))
    server.register(p)
    asyncio.run(_talk(server.port, "http://127.0.0.1:8080", [{"t": "hello", "token": "guess"}, {"t": "k", "c": "KeyW", "d": 1}]))
    assert p.events_received == 0
    with pytest.raises(Exception):
        asyncio.run(_talk(server.port, "http://evil.example:8080", [{"t": "hello", "token": "x"}]))
    with pytest.raises(Exception):
        asyncio.run(_talk(server.port, "http://127.0.0.1:9999", [{"t": "hello", "token": "x"}]))
    assert server.rejected >= 3


def test_malformed_frames_are_ignored(server):
    p = PilotInput(km("tank"))
    token = server.register(p)
    asyncio.run(_talk(server.port, "http://localhost:8080",
                      [{"t": "hello", "token": token}, {"t": "k"}, {"t": "pad", "ax": "x"}, {"t": "k", "c": "Space", "d": 1}], wait=0.3))
    assert p.events_received >= 1


def test_a_kept_message_reaches_a_page_that_connects_later_and_only_the_latest(server):
    p = PilotInput(km("tank"))
    token = server.register(p)
    server.send(token, {"t": "hud", "md": "old"}, keep=True)
    server.send(token, {"t": "hud", "md": "**Round 1** of 5"}, keep=True)  # replaces the first
    server.send(token, {"t": "note", "md": "not kept"})

    async def first_two():
        async with websockets.connect(f"ws://127.0.0.1:{server.port}/", origin="http://127.0.0.1:8080") as ws:
            await ws.send(json.dumps({"t": "hello", "token": token}))
            got = [json.loads(await asyncio.wait_for(ws.recv(), 2.0)) for _ in range(2)]
            try:
                got.append(json.loads(await asyncio.wait_for(ws.recv(), 0.3)))
            except asyncio.TimeoutError:
                pass
            return got

    got = asyncio.run(first_two())
    assert [m["t"] for m in got] == ["keys", "hud"] and got[1]["md"] == "**Round 1** of 5"


def test_the_hud_shows_in_the_panel_only_while_the_pilot_stream_is_down(server):
    import viser

    from playground.hud_view import HudView

    gui_server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        p = PilotInput(km("tank"))
        token = server.register(p)
        panel = gui_server.gui.add_markdown("connecting…")
        hud = HudView(panel, server, token, p)
        hud.content = "**Round 1** of 5"
        assert panel.visible and panel.content == "**Round 1** of 5"  # no stream yet: the panel shows it
        p.connected = True
        hud.content = "**Round 1** of 5 · clock 0:59.0"
        assert not panel.visible  # the overlay has it now
        p.connected = False  # the stream dropped: the panel again, with the current text
        hud.sync()
        assert panel.visible and panel.content == "**Round 1** of 5 · clock 0:59.0"
        hud._down_since -= 10  # still down after the grace: the panel says why no key works
        hud.sync()
        assert panel.content.startswith("⚠ **Keys cannot reach the game**") and panel.content.endswith("clock 0:59.0")
        assert f"port {server.port}" in panel.content
    finally:
        gui_server.stop()


def test_take_devices_names_what_drove_since_the_last_look_most_used_first():
    p = PilotInput(KeyMap("tank", arena_class("tank").controller))
    assert p.take_devices() is None  # nothing pressed yet
    p.key("KeyW", True)
    p.key("KeyW", False)
    p.key("KeyA", True)
    p.gamepad([0.9, 0.0, 0.0, 0.0], [])
    assert p.take_devices() == "keyboard+gamepad"
    p.key("KeyZ", True)  # not a control key: no press
    assert p.take_devices() == "gamepad"  # nothing since: the last device pressed
    p.touch("fire", 1.0)
    p.key("Space", True, device="touch")  # the touch pad's buttons come as keys, marked
    assert p.take_devices() == "touch"


def test_a_variant_captures_its_familys_keys_for_controls_it_lacks_and_they_drive_nothing():
    """tank-stationary has no hull: W/A/S/D must still be captured (not typed into a focused
    dropdown) and still count as a first key, but move nothing."""
    km = KeyMap("tank-stationary", arena_class("tank-stationary").controller)
    assert {"KeyW", "KeyA", "ArrowUp"} <= km.inert and {"KeyW", "KeyQ", "Space"} <= set(km.codes)
    assert "KeyQ" not in km.inert and KeyMap("tank", arena_class("tank").controller).inert == set()
    p = PilotInput(km)
    p.key("KeyW", True)
    assert p.presses == 1 and not np.any(p.controls())  # a press that starts a round, and no control moves
    p.key("KeyQ", True)
    assert p.controls()[km.controller.names.index("turret")] == 1.0
