"""The Demonstrations folder in a real ``PlaygroundApp``: a real viser server and pilot input
server, a real store and Minari datasets, and for each tab's page a websocket client that
speaks viser's protocol (no browser: the server builds the same ``TabUI`` for it). The
notifications a page got are read from the messages the server sent it."""

from __future__ import annotations

import asyncio
import socket
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def _wait(cond, seconds: float, what: str):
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


class _Page:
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
        port = _free_port()
        server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
        inputs = InputServer(host="127.0.0.1", allowed_port=port)
        inputs.start()
        store = Store(tmp_path / f"tallies-{port}.sqlite3")
        app = PlaygroundApp(server, inputs, store, arena=arena, opponent="random", demos_root=tmp_path / "demos",
                            countdown=0.2, result_seconds=0.2, **options)
        app.port = port
        made.append((app, inputs, server, store))
        return app

    yield make
    for app, inputs, server, store in made:
        app.close()
        inputs.stop()
        server.stop()
        store.close()


def _open(app) -> tuple[_Page, object]:
    before = set(app.tabs)
    page = _Page(app.port)
    new = _wait(lambda: sorted(set(app.tabs) - before), 20, "the tab to be built")  # (client ids start at 0)
    return page, app.tabs[new[0]]


def _name(tab, player: str) -> None:
    tab.name_box.value = player  # as typed in the Player name box (viser calls its on_update)
    _wait(lambda: tab.player == player, 5, "the rename")


def _generate(demos: Path, arena: str, player: str, minutes: float = 0.5) -> int:
    subprocess.run([sys.executable, "-m", "playground", "demos", "generate", "--root", str(demos), "--arena", arena,
                    "--teacher", "heuristic:3", "--opponent", "random", "--minutes", str(minutes), "--player", player],
                   cwd=REPO, check=True, capture_output=True, timeout=120)
    from playground.demos import summary

    return summary(f"playground/{arena}/{player}-v0", demos).episodes


def test_a_new_tab_shows_my_recordings_and_trains_from_them_with_recording_off(make_app, tmp_path):
    n = _generate(tmp_path / "demos", "soccer", "gamedev", minutes=2.0)
    assert n >= 2
    app = make_app("soccer")
    page, tab = _open(app)
    try:
        _name(tab, "gamedev")
        demos = tab.demos
        _wait(lambda: f"**{n}** rounds" in demos.md.content, 20, f"the panel to show my {n} rounds")
        assert "recording off" in demos.md.content and not tab.session.recording
        assert "| random |" in demos.md.content, demos.md.content  # the per-opponent table, as when recording
        # its W-D-L holds together in the narrow panel (non-breaking hyphens, as the Tallies')
        assert re.search(r"\| random \| \d+ \| [\d.]+ \| \d+\u2011\d+\u2011\d+ \|", demos.md.content), demos.md.content
        _wait(lambda: not demos.train_btn.disabled, 5, "Train to be enabled with recording off")
        # the dataset is read when asked for, not on every HUD tick
        reads, frames = demos.dataset_reads, tab.frames
        _wait(lambda: tab.frames >= frames + 12 * 6, 20, "a dozen HUD ticks")
        assert demos.dataset_reads == reads
        _name(tab, "nobody")  # another name: their (empty) dataset, and nothing to train on
        _wait(lambda: "**nobody** in soccer: **0** rounds" in demos.md.content, 20, "the other name's dataset")
        _wait(lambda: demos.train_btn.disabled, 5, "Train disabled for an empty dataset")
    finally:
        page.close()


def test_discard_is_enabled_only_while_a_recorded_round_holds_decisions(make_app):
    # before the first key: recording is on, the round waits, nothing to discard
    app = make_app("tank", round_seconds=1.0, best_of=1, wait_for_input=True)
    page, tab = _open(app)
    try:
        tab.rec_box.value = True
        _wait(lambda: tab.session.recording, 10, "recording on")
        frames = tab.frames
        _wait(lambda: tab.frames >= frames + 3 * 6, 10, "a few HUD ticks")
        assert tab.session.snapshot()["waiting"] and tab.demos.discard_btn.disabled
    finally:
        page.close()
    # a round that plays by itself: enabled while it is recorded, disabled at match over
    app = make_app("tank", round_seconds=1.0, best_of=1, wait_for_input=False)
    page, tab = _open(app)
    try:
        tab.rec_box.value = True
        _wait(lambda: tab.session.recording_this_round and tab.session.rec.round_steps > 0, 10, "a recorded decision")
        _wait(lambda: not tab.demos.discard_btn.disabled, 5, "Discard enabled in a recorded round")
        _wait(lambda: tab.session.phase == "match_over", 15, "match over")
        _wait(lambda: tab.demos.discard_btn.disabled, 5, "Discard disabled at match over")
    finally:
        page.close()


def test_a_reloaded_tab_follows_the_training_gets_the_ready_notice_and_the_results(make_app, tmp_path):
    from playground.clone_training import clone_path, previous_clone_path

    _generate(tmp_path / "demos", "tank", "gamedev")
    app = make_app("tank")
    page, tab = _open(app)
    try:
        _name(tab, "gamedev")
        _wait(lambda: not tab.demos.train_btn.disabled, 20, "Train enabled")
        tab.demos.start_training()  # what the button's click runs
        run = tab.demos.training
        assert run is not None and run.running
    finally:
        page.close()  # a reload mid-run
    _wait(lambda: tab.closed, 10, "the old tab closed")
    page, tab = _open(app)
    try:
        _name(tab, "gamedev")
        _wait(lambda: tab.demos.training is run, 10, "the new tab to find the running training")
        assert tab.demos.train_btn.disabled or not run.running  # one run at a time
        shown = set()

        def ready():
            shown.add(tab.demos.train_md.content)
            return page.saw("Your clone is ready")

        _wait(ready, 180, "the ready notice in the new tab")
        assert run.stage == "done", run.status()
        # the stage in the command's words while it ran, not "training (training)"
        assert any(t.startswith("training: fitting") for t in shown), shown
        assert any(t.startswith("training: evaluating: 10 games against each of random") for t in shown), shown
        # the clone's games against the evaluation bots, in the notice and the panel
        assert set(run.results) == {"random", "heuristic:1", "heuristic:5"}, run.results
        assert all(r["wins"] + r["draws"] + r["losses"] == r["games"] == 10 for r in run.results.values())
        assert page.saw("Against the evaluation bots: random "), page.notes  # (weakest first)
        _wait(lambda: "| random |" in tab.demos.train_md.content and "W-D-L" in tab.demos.train_md.content, 5,
              "the results in the panel")
        out = clone_path("gamedev", "tank")
        assert out.exists() and str(out) in tab._opp_by_label.values()
        # training again says which clone it replaces, and keeps that one
        _wait(lambda: "Replaces your clone of" in tab.demos.train_btn.hint, 5, "the button's hint")
        first = out.read_bytes()
        tab.demos.start_training()
        again = tab.demos.training
        assert again is not run and again.replaced == previous_clone_path(out)
        assert previous_clone_path(out).read_bytes() == first
        _wait(lambda: page.saw("It replaces your clone of"), 5, "the notice naming the replaced clone")
        again.cancel()
        assert again.wait(30)
    finally:
        page.close()


def test_a_name_typed_during_a_recorded_round_shows_where_that_round_goes_until_it_ends(make_app):
    """The round stays the old name's (its episode, its tally): the panels say so, then follow."""
    app = make_app("tank", round_seconds=3.0, best_of=3, wait_for_input=False)
    page, tab = _open(app)
    try:
        tab.rec_box.value = True
        _wait(lambda: tab.session.recording_this_round and tab.session.arena.step_count > 30, 10, "a recorded round")
        first_round = tab.session.round_index
        tab.name_box.value = "bob"
        _wait(lambda: tab.player == "bob" and tab.session.pending_player == "bob", 5, "the rename, queued")
        assert tab.playing_as == "guest"
        _wait(lambda: "**guest** in tank" in tab.demos.md.content, 10, "the panel on the round's own dataset")
        assert "**bob**" not in tab.demos.md.content
        _wait(lambda: tab.session.round_index > first_round, 15, "the next round")
        assert tab.session.player == "bob" and tab.playing_as == "bob"
        _wait(lambda: "**bob** in tank" in tab.demos.md.content, 10, "the panel on the new name's dataset")
        _wait(lambda: "**bob**" in tab.tally_md.content, 10, "the tallies on the new name")
    finally:
        page.close()


def test_a_round_recorded_in_one_tab_shows_in_the_counts_of_another_tab_of_that_player(make_app):
    app = make_app("tank", round_seconds=1.0, best_of=3, wait_for_input=False)
    page_a, tab_a = _open(app)
    page_b, tab_b = _open(app)
    try:
        assert tab_a.playing_as == tab_b.playing_as == "guest"
        _wait(lambda: tab_b.demos.dataset_reads >= 1, 10, "the other tab's first read")
        assert "**0** rounds" in tab_b.demos.md.content or "**guest**" not in tab_b.demos.md.content
        tab_a.rec_box.value = True  # only tab A records
        _wait(lambda: tab_a.session.episodes_saved >= 1, 20, "a round saved by tab A")
        assert tab_b.session.episodes_saved == 0 and not tab_b.session.recording
        _wait(lambda: "**guest** in tank: **" in tab_b.demos.md.content
              and "**0** rounds" not in tab_b.demos.md.content, 10, "tab B to show tab A's round")
    finally:
        page_a.close()
        page_b.close()


def test_a_server_stopped_mid_training_stops_the_run_and_keeps_the_clone_it_was_replacing(make_app, tmp_path, capfd):
    from playground.clone_training import clone_path

    _generate(tmp_path / "demos", "tank", "gamedev")
    out = clone_path("gamedev", "tank")  # (the fixture's models folder)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(b"the earlier clone")  # any bytes: the run copies it aside and puts it back
    app = make_app("tank")
    page, tab = _open(app)
    try:
        _name(tab, "gamedev")
        _wait(lambda: not tab.demos.train_btn.disabled, 20, "Train enabled")
        tab.demos.start_training()
        run = tab.demos.training
        _wait(lambda: run.stage in ("training", "evaluating"), 60, "the run to be under way")
    finally:
        page.close()
    app.close()  # what SIGTERM / Ctrl-C to `playground serve` runs
    assert not run.running and run.stage == "failed" and run._proc.poll() is not None
    assert out.read_bytes() == b"the earlier clone"
    assert "stopped the clone training of gamedev in tank" in capfd.readouterr().err
