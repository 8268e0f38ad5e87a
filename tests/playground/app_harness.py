"""A real ``PlaygroundApp`` for tests without a browser: a real viser server and pilot input
server, a real store and Minari datasets, and for each tab's page a websocket client that
speaks viser's protocol (the server builds the same ``TabUI`` for it). The notifications a
page got are read from the messages the server sent it. ``make_app`` is the fixture
(``conftest.py`` offers it); ``open_tab``, ``wait_for`` and ``name_player`` drive a tab."""

from __future__ import annotations

import asyncio
import socket
import threading
import time

import pytest


def free_port() -> int:
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def wait_for(cond, seconds: float, what: str):
    end = time.monotonic() + seconds
    while True:
        got = cond()
        if got:
            return got
        assert time.monotonic() < end, f"timed out after {seconds:.0f} s waiting for {what}"
        time.sleep(0.05)


def _camera_message() -> bytes:
    import msgspec
    from viser import _messages

    camera = _messages.ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 10.0), fov=1.0, near=0.01,
                                           far=100.0, image_height=400, image_width=640, look_at=(0.0, 0.0, 0.0),
                                           up_direction=(0.0, 0.0, 1.0))
    return msgspec.msgpack.encode(camera.as_serializable_dict())


def _messages_in(frame: bytes) -> list[dict]:
    """viser's wire format: msgpack size, zstd size, the zstd-compressed msgpack, raw buffers."""
    import msgspec
    import zstandard

    size, packed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + packed], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


class Page:
    """A tab's page: a websocket to the viser server that keeps the notifications it is sent."""

    def __init__(self, port: int):
        import viser
        import websockets

        self.notes: list[str] = []  # "title: body" of every notification shown
        self._loop = asyncio.new_event_loop()
        self._ws = None
        opened = threading.Event()

        async def talk() -> None:
            async with websockets.connect(f"ws://127.0.0.1:{port}/", subprotocols=[f"viser-v{viser.__version__}"],
                                          max_size=None, compression=None) as ws:
                self._ws = ws
                await ws.send(_camera_message())  # viser counts a page as connected from its first camera report
                opened.set()
                try:
                    async for frame in ws:
                        for m in _messages_in(frame):
                            if m.get("type") == "NotificationShowMessage":
                                self.notes.append(f"{m['props']['title']}: {m['props']['body']}")
                except websockets.ConnectionClosed:
                    pass

        self._thread = threading.Thread(target=self._loop.run_until_complete, args=(talk(),), daemon=True)
        self._thread.start()
        assert opened.wait(10), "the page did not connect"

    def pick(self, handle, value) -> None:
        """Set a GUI control from the page, as a person's click does (viser calls back with this client)."""
        import msgspec
        from viser import _messages

        message = _messages.GuiUpdateMessage(uuid=handle._impl.uuid, updates={"value": value})
        data = msgspec.msgpack.encode(message.as_serializable_dict())
        asyncio.run_coroutine_threadsafe(self._ws.send(data), self._loop).result(10)

    def saw(self, text: str) -> bool:
        """A notification (title or body) holding ``text`` was shown."""
        return any(text in note for note in list(self.notes))

    def close(self) -> None:
        """Close the page (as a reload does): the server closes its tab."""
        if self._ws is not None and self._thread.is_alive():
            asyncio.run_coroutine_threadsafe(self._ws.close(), self._loop)  # (its loop ends with the socket)
        self._thread.join(10)
        assert not self._thread.is_alive(), "the page's socket did not close"


@pytest.fixture
def make_app(tmp_path, monkeypatch):
    """``make_app(arena, **PlaygroundApp options)``: a server as ``playground serve`` builds it."""
    import viser

    from playground.app import PlaygroundApp
    from playground.pilot import InputServer
    from playground.store import Store

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))  # the models folder the clone goes to
    made = []

    def make(arena: str, **options):
        port = free_port()
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        inputs = InputServer(host="127.0.0.1", allowed_port=port)
        inputs.start()
        store = Store(tmp_path / f"tallies-{port}.sqlite3")
        options = {"opponent": "random", "demos_root": tmp_path / "demos", "countdown": 0.2, "result_seconds": 0.2,
                   **options}
        app = PlaygroundApp(server, inputs, store, arena=arena, **options)
        app.port = port
        made.append((app, inputs, server, store))
        return app

    yield make
    for app, inputs, server, store in made:
        app.close()
        inputs.stop()
        server.stop()
        store.close()


def open_tab(app) -> tuple[Page, object]:
    before = set(app.tabs)
    page = Page(app.port)
    new = wait_for(lambda: sorted(set(app.tabs) - before), 20, "the tab to be built")  # (client ids start at 0)
    return page, app.tabs[new[0]]


def name_player(tab, player: str) -> None:
    tab.name_box.value = player  # as typed in the Player name box (viser calls its on_update)
    wait_for(lambda: tab.player == player, 5, "the rename")
